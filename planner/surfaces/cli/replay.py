"""``tetherplan replay DIR --model FILE [--hold-cm] [--out OUT] [--rtol RTOL]``.

Replays the plan of a results folder (its reel profile and station keeping, as commands) from its
initial state through the model of a model file (a ``[model]`` section; the shipped ``planning``,
``srp``, ``eccentric`` and ``full`` by name) and writes ``OUT`` (default ``DIR/replay-NAME/``):
``replay.json`` and the figures (:mod:`planner.surfaces.replay_export`). Exit code 0 when the plan
keeps every tension above its floor in that model, 1 when it does not or when the straight-tether
model is not valid there (the report says where), 2 for bad input.
"""

from __future__ import annotations

import argparse
import math

from planner.errors import InputError


def run(args: argparse.Namespace) -> int:
    """Replay, write, print a summary line; the exit code says whether the floor held."""
    from planner.problem.catalog import safe_name
    from planner.problem.model_files import load_model
    from planner.solving.fidelity import replay_in_model
    from planner.surfaces.replay_export import write_replay
    from planner.surfaces.results_folder import load_results

    if not (math.isfinite(args.rtol) and 1e-13 <= args.rtol <= 1e-4):
        raise InputError(f"--rtol must lie in [1e-13, 1e-4], got {args.rtol!r}")
    solution, summary = load_results(args.dir)
    if not summary.get("verified"):
        status = summary.get("status")
        raise InputError(f"{args.dir} holds no verified plan (status {status}); solve it first")
    model = load_model(args.model, len(summary["masses_kg"]))
    report, traj, planned = replay_in_model(solution, summary, model, hold_cm=args.hold_cm, rtol=args.rtol)
    out = args.out or f"{args.dir.rstrip('/')}/replay-{safe_name(model.name)}"
    for path in write_replay(out, report, traj, planned, str(summary.get("problem"))):
        print(path)
    slack = "none" if report.first_slack_days is None else f"day {report.first_slack_days:.4g}"
    print(f"{summary.get('problem')} in the {model.name} model: {report.verdict}; least tension "
          f"{report.min_over_floor:.4g} x floor, first slack {slack}, CM off the planned path by "
          f"{report.max_cm_deviation_km:.4g} km" + (f", hold delta-v {report.hold_delta_v_mps:.4g} m/s"
                                                      if report.hold_cm else ""))
    if report.note:
        print(f"  note: {report.note}")
    return 0 if report.verdict == "keeps floor" else 1


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``replay`` sub-command."""
    p = subparsers.add_parser(
        "replay", help="judge a solved plan in another model (solar pressure, eccentricity, CR3BP, slack)",
        description="Replay the plan of a results folder (its reel and station-keeping commands, open loop) "
                    "from its initial state through the model of a model file, and report whether every "
                    "tension stays above the floor. Exit 0: it does; 1: it does not, or the tethers sag too "
                    "much for the straight-tether model; 2: bad input.")
    p.add_argument("dir", metavar="DIR", help="results folder written by tetherplan solve")
    p.add_argument("--model", required=True, metavar="FILE",
                   help="model file with a [model] section, or a shipped model: "
                        "planning, srp, eccentric, full")
    p.add_argument("--hold-cm", action="store_true",
                   help="hold the CM on the planned path by feedback and report its delta-v")
    p.add_argument("--out", metavar="OUT", help="output folder (default DIR/replay-NAME/)")
    p.add_argument("--rtol", type=float, default=1e-10, help="integrator tolerance (default 1e-10)")
    p.set_defaults(handler=run)
