"""The ``tetherplan`` command line.

Each sub-command lives in a ``cmd_*`` module exposing ``register(subparsers)``, which adds
its parser and sets ``handler``. Errors a user can cause become one line on stderr:
exit code 2 for bad input, 1 for a solve without a verified optimum, 130 on interruption.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from planner import __version__
from planner.errors import InputError, SolveError, TetherplanError

COMMAND_MODULES: tuple[str, ...] = ("cmd_orbit", "cmd_check", "cmd_list", "cmd_simulate", "cmd_sweep",
                                    "cmd_solve", "cmd_plot")


class _Parser(argparse.ArgumentParser):
    """Argument parser whose usage errors are one line and exit code 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    """The full parser with every registered sub-command."""
    parser = _Parser(prog="tetherplan", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action="version", version=f"tetherplan {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    for name in COMMAND_MODULES:
        importlib.import_module(f"planner.surfaces.{name}").register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; returns the process exit code."""
    args = build_parser().parse_args(argv)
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
    except KeyboardInterrupt:
        print("tetherplan: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # The reader of stdout went away (e.g. `| head`); stop quietly like other Unix tools.
        sys.stdout = None  # type: ignore[assignment]
        return 141


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
