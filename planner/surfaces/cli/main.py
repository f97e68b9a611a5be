"""The ``tetherplan`` command line: the parser, the dispatch and the exit codes.

Each sub-command lives in a module of :mod:`planner.surfaces.cli` exposing
``register(subparsers)``, which adds its parser and sets ``handler``. Errors a user can cause
become one line on stderr: exit code 2 for bad input, 1 for a solve without a verified
optimum, 130 on interruption (every code in ``docs/outputs.md``).
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from planner import __version__
from planner.errors import InputError, SolveError, TetherplanError
from planner.surfaces import signals

DESCRIPTION = "Optimal-control planner for rotating tethered satellite formations near Sun-Earth L2."

EPILOG = ("Documentation in the source repository: docs/model.md (the model, the transcription and "
          "the checks), docs/outputs.md (every file written, its columns and keys, and the exit codes), "
          "docs/problem-files.md (problem files).")

COMMAND_MODULES: dict[str, str] = {"orbit": "orbit", "check": "check", "list": "listing",
                                   "simulate": "simulate", "sweep": "sweep", "solve": "solve", "plot": "plot",
                                   "export": "export", "animate": "animate", "replay": "replay",
                                   "montecarlo": "montecarlo"}
"""Sub-command -> its module in :mod:`planner.surfaces.cli`, in the order of ``--help``."""


class _Parser(argparse.ArgumentParser):
    """Argument parser whose usage errors are one line and exit code 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message}\n")


def _selected(argv: Sequence[str]) -> tuple[str, ...]:
    """The command modules a command line needs: only the named command's, else all.

    Importing one command (not every command's numerical stack) keeps a rejected input fast.
    """
    first = next((a for a in argv if not a.startswith("-")), None)
    return (COMMAND_MODULES[first],) if first in COMMAND_MODULES else tuple(COMMAND_MODULES.values())


def build_parser(argv: Sequence[str] | None = None) -> argparse.ArgumentParser:
    """The parser with the sub-commands ``argv`` needs (every one when ``argv`` is None)."""
    parser = _Parser(prog="tetherplan", description=DESCRIPTION, epilog=EPILOG)
    parser.add_argument("--version", action="version", version=f"tetherplan {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    for name in tuple(COMMAND_MODULES.values()) if argv is None else _selected(argv):
        importlib.import_module(f"planner.surfaces.cli.{name}").register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; returns the process exit code."""
    argv = list(sys.argv[1:] if argv is None else argv)
    args = build_parser(argv).parse_args(argv)
    with signals.handle_termination():
        try:
            return int(args.handler(args) or 0)
        except InputError as exc:
            print(f"tetherplan: error: {exc}", file=sys.stderr)
            return 2
        except SolveError as exc:
            print(f"tetherplan: {exc}", file=sys.stderr)
            return 1
        except TetherplanError as exc:
            print(f"tetherplan: error: {exc}", file=sys.stderr)
            return 1
        except KeyboardInterrupt as exc:
            print(f"tetherplan: {signals.describe(exc)}", file=sys.stderr)
            return signals.exit_code(exc)
        except BrokenPipeError:
            # The reader of stdout went away (e.g. `| head`); stop quietly like other Unix tools.
            sys.stdout = None
            return 141


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
