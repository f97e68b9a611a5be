"""Refresh the committed example results: ``results/NAME/`` for every named maneuver.

Usage::

    python benchmarks/refresh_results.py [NAME ...] [--dry-run]

``tetherplan solve NAME`` writes into ``tetherplan-out/NAME/`` (git-ignored), so the committed
examples in ``results/`` change only when this script is run on purpose. It solves each named
maneuver (every one in ``problems/`` by default, or the NAMEs given) on the problem's own mesh,
exactly as ``tetherplan solve NAME --out results/NAME --quiet`` does (it runs that command
line), from the repository root, so that each ``summary.json`` records the problem by its name.
``--dry-run`` prints the command lines without running them. Exit code 0 when every solve is a
verified optimum, else the largest exit code of the solves.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def command_lines(names: list[str]) -> list[list[str]]:
    """The ``tetherplan`` argument lists that refresh ``results/NAME/`` for each name."""
    return [["solve", name, "--out", str(Path("results") / name), "--quiet"] for name in names]


def main(argv: list[str] | None = None) -> int:
    """Solve the named maneuvers into ``results/``; returns the exit code."""
    sys.path.insert(0, str(ROOT))
    from planner.problem.files import list_problems
    from planner.surfaces.cli.main import main as tetherplan

    known = [name for name, _ in list_problems()]
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("names", nargs="*", metavar="NAME", help=f"named maneuvers (default: all of {known})")
    parser.add_argument("--dry-run", action="store_true", help="print the command lines only")
    args = parser.parse_args(argv)
    unknown = [name for name in args.names if name not in known]
    if unknown:
        parser.error(f"unknown problem(s) {', '.join(unknown)}; known: {', '.join(known)}")
    worst = 0
    with contextlib.chdir(ROOT):
        for line in command_lines(args.names or known):
            print("tetherplan " + " ".join(line), flush=True)
            if not args.dry_run:
                worst = max(worst, tetherplan(line))
    return worst


if __name__ == "__main__":
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    sys.exit(main())
