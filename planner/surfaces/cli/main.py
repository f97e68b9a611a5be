"""The ``tetherplan`` command line: the parser, the dispatch and the exit codes.

Each sub-command lives in a module of :mod:`planner.surfaces.cli` exposing
``register(subparsers)``, which adds its parser and sets ``handler``. Errors a user can cause
become one line on stderr: exit code 2 for bad input, 1 for a solve without a verified
optimum, 130 on interruption (every code in ``docs/outputs.md``).
"""

from __future__ import annotations

import argparse
import difflib
import importlib
import re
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

COMMAND_HELP: dict[str, str] = {
    "orbit": "a periodic orbit of Hill's problem around L2",
    "check": "validate a problem file without solving", "list": "list the named problems",
    "simulate": "forward-simulate a reel law",
    "sweep": "run a parametric sweep", "solve": "solve a maneuver to a verified optimum and export it",
    "plot": "redraw the figures of a results folder",
    "export": "write a results folder's plan for other tools (CCSDS OEM)",
    "animate": "animate the formation of a results folder (GIF or MP4)",
    "replay": "judge a solved plan in another model (solar pressure, eccentricity, CR3BP, slack)",
    "montecarlo": "the probability that a plan keeps its tethers taut under uncertainty"}
"""The one-line help of each sub-command, for ``tetherplan --help`` without importing the commands
(a test keeps it equal to each command's own)."""


MAX_MESSAGE = 600
"""Longest error line the CLI prints (a longer message is cut)."""


def one_line(message: object) -> str:
    """``message`` as one printable line: line breaks and control characters become spaces, then cut."""
    text = "".join(c if c.isprintable() else " " for c in str(message))
    return text if len(text) <= MAX_MESSAGE else text[: MAX_MESSAGE - 3] + "..."


class _Parser(argparse.ArgumentParser):
    """Argument parser whose usage errors are one line and exit code 2, with a suggestion for a
    misspelt command or flag (difflib)."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {one_line(message + suggestion(self, message))}\n")


def _option_strings(parser: argparse.ArgumentParser) -> list[str]:
    """Every flag of ``parser`` and of the sub-command parsers built under it."""
    found: list[str] = []
    for action in parser._actions:
        found += [s for s in action.option_strings if s.startswith("--")]
        if isinstance(action, argparse._SubParsersAction):
            for sub in set(action.choices.values()):
                found += _option_strings(sub)
    return found


def suggestion(parser: argparse.ArgumentParser, message: str) -> str:
    """"; did you mean ...?" for the misspelt command or flag an argparse ``message`` names ("" if none)."""
    choice = re.search(r"invalid choice: '([^']*)' \(choose from (.*)\)", message)
    if choice:
        options = re.findall(r"'([^']*)'", choice.group(2))
        close = difflib.get_close_matches(choice.group(1), options, n=1, cutoff=0.6)
        return f"; did you mean {close[0]}?" if close else ""
    unknown = re.search(r"unrecognized arguments: (.*)", message)
    if unknown:
        flags = sorted(set(_option_strings(parser)))
        hints = []
        words = [w for w in unknown.group(1).split() if w.startswith("--")]
        for word in words:
            close = difflib.get_close_matches(word.split("=")[0], flags, n=1, cutoff=0.6)
            if close:
                hints.append(close[0] if len(words) == 1 else f"{close[0]} (for {word})")
        return f"; did you mean {', '.join(hints)}?" if hints else ""
    return ""


def _selected(argv: Sequence[str]) -> tuple[str, ...]:
    """The commands a command line needs in full: the named one, else none.

    Importing one command (not every command's numerical stack) keeps a rejected input fast;
    ``tetherplan --help`` and a misspelt command need no command module at all.
    """
    first = next((a for a in argv if not a.startswith("-")), None)
    return (first,) if first in COMMAND_MODULES else ()


def build_parser(argv: Sequence[str] | None = None) -> argparse.ArgumentParser:
    """The parser with the sub-commands ``argv`` needs (every one when ``argv`` is None).

    A sub-command ``argv`` does not name is added by its name and one-line help only.
    """
    parser = _Parser(prog="tetherplan", description=DESCRIPTION, epilog=EPILOG)
    parser.add_argument("--version", action="version", version=f"tetherplan {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    wanted = tuple(COMMAND_MODULES) if argv is None else _selected(argv)
    for command, module in COMMAND_MODULES.items():
        if command in wanted or command not in COMMAND_HELP:  # a command without a short help: in full
            importlib.import_module(f"planner.surfaces.cli.{module}").register(sub)
        else:
            sub.add_parser(command, help=COMMAND_HELP[command])
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; returns the process exit code.

    The signal handlers are installed first, before any command (and its numerical stack) is
    imported: an interrupt during the imports is one line and exit code 130 or 143 too.
    """
    with signals.handle_termination():
        try:
            argv = list(sys.argv[1:] if argv is None else argv)
            parser = build_parser(argv)
            if not argv:  # no command at all: the usage and the list of commands
                parser.print_help(sys.stderr)
                return 2
            args = parser.parse_args(argv)
            return int(args.handler(args) or 0)
        except InputError as exc:
            print(f"tetherplan: error: {one_line(exc)}", file=sys.stderr)
            return 2
        except SolveError as exc:
            print(f"tetherplan: {one_line(exc)}", file=sys.stderr)
            return 1
        except TetherplanError as exc:
            print(f"tetherplan: error: {one_line(exc)}", file=sys.stderr)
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
