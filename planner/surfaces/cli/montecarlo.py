"""``tetherplan montecarlo DIR --uncertainty FILE [--samples N] [--executor serial|process|dask] [--workers N]
[--scheduler ADDR] [--out OUT] [--resume] [--no-progress]``.

Flies the plan of a results folder closed loop in the uncertainty file's truth model, once per
sample, on the sweep executors, and writes ``OUT`` (default ``DIR/montecarlo/``): the sample records,
``samples.csv``, ``montecarlo.json`` and the figures (:mod:`planner.surfaces.montecarlo`). Exit 0
when every sample ran, 1 when some failed (they count as slack), 2 for bad input.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from planner.errors import InputError


def run(args: argparse.Namespace) -> int:
    """Handler of ``tetherplan montecarlo``."""
    from planner.problem.uncertainty import load_uncertainty
    from planner.surfaces import signals
    from planner.surfaces.results_folder import load_summary
    from planner.surfaces.sweep_executors import check_options

    check_options(args.executor, args.workers, args.scheduler)
    if args.samples is not None and args.samples < 1:
        raise InputError(f"--samples must be at least 1, not {args.samples}")
    summary = load_summary(args.dir)
    if not summary.get("verified"):
        status = summary.get("status")
        raise InputError(f"{args.dir} holds no verified plan (status {status}); solve it first")
    unc = load_uncertainty(args.uncertainty, len(summary["masses_kg"]))
    npz = Path(args.dir) / "solution.npz"
    if not npz.is_file():
        raise InputError(f"{args.dir} has no solution.npz; export the plan with tetherplan solve")
    from planner.studies.montecarlo import MonteCarloStudy
    from planner.surfaces.montecarlo import run_montecarlo
    from planner.surfaces.montecarlo_plots import plot_montecarlo

    study = MonteCarloStudy(unc, npz.read_bytes(), json.dumps(summary, sort_keys=True),
                            str(summary.get("problem")))
    samples = args.samples or unc.samples
    out = Path(args.out) if args.out else Path(args.dir) / "montecarlo"
    try:
        result, records, executed = run_montecarlo(
            study, out, samples, executor=args.executor, workers=args.workers, scheduler=args.scheduler,
            resume=args.resume, progress=False if args.no_progress else None)
    except KeyboardInterrupt as exc:
        raise signals.located(exc, f"during the Monte Carlo; finished samples are in {out}/samples "
                                   "(--resume continues)") from None
    for path in plot_montecarlo(records, float(summary["tension_min_N"]),
                                float(summary["duration_s"]) / 86400.0, out / "figures"):
        print(f"figure: {path}")
    lo, hi = result["slack_probability_wilson95"]
    print(f"{study.plan_name} in the {unc.model.name} model: {result['slack_samples']} of "
          f"{result['samples']} "
          f"samples slack (p = {result['slack_probability']:.4g}, 95 % interval [{lo:.4g}, {hi:.4g}]); "
          f"{executed} executed -> {out / 'samples.csv'}")
    return 1 if result["failed_samples"] else 0


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``montecarlo`` sub-command."""
    p = subparsers.add_parser(
        "montecarlo", help="the probability that a plan keeps its tethers taut under uncertainty",
        description="Fly the plan of a results folder closed loop (reel tracking, CM station keeping) "
                    "in a truth model, once per sample of the uncertainty file's perturbations, and report "
                    "the probability of any slack tether with its 95 % Wilson interval and the quantiles of "
                    "the outcomes. Exit 0: every sample ran; 1: some failed; 2: bad input.")
    p.add_argument("dir", metavar="DIR", help="results folder written by tetherplan solve")
    p.add_argument("--uncertainty", required=True, metavar="FILE",
                   help="uncertainty file (TOML), or a shipped one: default, fast-spin, impulsive, planning, "
                        "srp")
    p.add_argument("--samples", type=int, metavar="N", help="number of samples (default: the file's)")
    p.add_argument("--executor", choices=("serial", "process", "dask"), default="process",
                   help="where samples execute (default: a local process pool)")
    p.add_argument("--workers", type=int, metavar="N", help="worker processes (default: CPU count)")
    p.add_argument("--scheduler", metavar="ADDR",
                   help="address of a running Dask scheduler (--executor dask)")
    p.add_argument("--out", metavar="OUT", help="output folder (default DIR/montecarlo/)")
    p.add_argument("--resume", action="store_true", help="keep the samples already stored in OUT")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(handler=run)
