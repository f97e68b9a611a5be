"""``tetherplan sweep``: run a parametric study (sweep file) serially, on a process pool or on Dask.

    tetherplan sweep SPEC [--executor serial|process|dask] [--workers N] [--scheduler ADDRESS]
                          [--out DIR] [--resume] [--plots] [--quiet]

Writes ``DIR/runs/*.json`` as runs finish, then ``DIR/sweep.csv`` (default DIR:
``tetherplan-out/sweeps/NAME``). Exit 0 when every run succeeded, 1 when some run failed (the
table still lists it with its error), 2 for a bad sweep file or option.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from planner.problem.catalog import safe_name
from planner.studies.sweep_spec import EXECUTORS, load_sweep
from planner.surfaces import signals
from planner.surfaces.results_folder import default_out_dir

_HELP = """Run the sweep described by SPEC (a TOML sweep file): every combination of the swept
parameters is simulated under the sweep's reel law or optimized, and the metrics go to a CSV
table with one row per run. Runs are deterministic: every executor gives the same table."""


def register(subparsers: Any) -> None:
    """Add the ``sweep`` sub-command."""
    p = subparsers.add_parser("sweep", help="run a parametric sweep", description=_HELP,
                              epilog="The sweep folder, its records and the columns of sweep.csv: "
                                     "docs/outputs.md.")
    p.add_argument("spec", metavar="SPEC", help="sweep file (TOML)")
    p.add_argument("--executor", choices=EXECUTORS, default="process",
                   help="where runs execute (default: a local process pool)")
    p.add_argument("--workers", type=int, metavar="N", help="worker processes (default: CPU count)")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="address of a running Dask scheduler (with --executor dask; "
                        "default: start a local one on 127.0.0.1)")
    p.add_argument("--out", metavar="DIR", help="output directory (default tetherplan-out/sweeps/NAME)")
    p.add_argument("--resume", action="store_true", help="skip runs already complete in DIR")
    p.add_argument("--plots", action="store_true", help="also draw the sweep's figures into DIR/figures")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--no-progress", dest="quiet", action="store_true", help=argparse.SUPPRESS)  # the old name
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    """Handler of ``tetherplan sweep``."""
    spec = load_sweep(args.spec)
    from planner.surfaces.sweep import run_sweep  # after validation: a bad file fails fast
    out = Path(args.out) if args.out else default_out_dir("sweeps", safe_name(spec.name))
    try:
        result = run_sweep(spec, out, executor=args.executor, workers=args.workers, scheduler=args.scheduler,
                           resume=args.resume, progress=False if args.quiet else None)
    except KeyboardInterrupt as exc:
        raise signals.located(exc, f"during sweep {spec.name} {signals.sweep_where(out, len(spec.runs()))}"
                              ) from None
    failed = [r for r in result.records if r["status"] != "ok"]
    if args.plots:
        from planner.surfaces.sweep_plots import plot_sweep

        for path in plot_sweep(spec, result.records, out / "figures"):
            print(f"figure: {path}")
    print(f"{spec.name}: {len(result.records)} runs ({result.executed} executed, {len(failed)} failed) -> "
          f"{result.table_path}")
    for record in failed:
        print(f"  {record['run_id']} {record['parameters']}: {record['error']}", file=sys.stderr)
    return 1 if failed else 0
