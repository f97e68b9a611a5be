"""Typed errors a user can cause, shared by every layer.

The CLI maps :class:`InputError` to exit code 2 and :class:`SolveError` to exit code 1,
printing the message as one line.
"""

from __future__ import annotations

MAX_SHOWN = 80
"""Longest file name or key an error message repeats in full (longer ones are cut in the middle)."""


def shorten(text: str, limit: int = MAX_SHOWN) -> str:
    """``text`` cut to at most ``limit`` characters, keeping its start and end."""
    if len(text) <= limit:
        return text
    keep = (limit - 3) // 2
    return f"{text[:keep]}...{text[-keep:]}"


class TetherplanError(Exception):
    """Base class of every error the product reports to a user."""


class InputError(TetherplanError, ValueError):
    """Bad input: a malformed file, an unknown name, a non-physical value (exit code 2)."""


class ProblemFileError(InputError):
    """A problem or sweep file is invalid; the message names the file and the key."""

    def __init__(self, path: str, key: str, expected: str) -> None:
        self.path = path
        self.key = key
        self.expected = expected
        super().__init__(f"{shorten(path, 4 * MAX_SHOWN)}: {shorten(key)}: {expected}")


class SolveError(TetherplanError):
    """A solve that did not produce a verified optimum (exit code 1)."""


class InfeasibleError(SolveError):
    """The maneuver cannot meet its constraints; the message says which and where."""


class SolverFailedError(SolveError):
    """The solver stopped without converging (iteration limit, restoration failure, ...)."""
