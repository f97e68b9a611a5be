"""``tetherplan list [--json]``: the named problems with their one-line descriptions."""

from __future__ import annotations

import argparse
import json

from planner.problem.catalog import list_problems, problem_path


def run(args: argparse.Namespace) -> int:
    """Print the named problems as aligned text or as a JSON list of objects."""
    problems = list_problems()
    if args.json:
        rows = [{"name": name, "description": text, "file": problem_path(name)} for name, text in problems]
        print(json.dumps(rows, indent=2))
        return 0
    width = max((len(name) for name, _ in problems), default=0)
    for name, text in problems:
        print(f"{name:<{width}}  {text}")
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``list`` sub-command."""
    parser = subparsers.add_parser("list", help="list the named problems",
                                   description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="print a JSON list of {name, description, file}")
    parser.set_defaults(handler=run)
