"""A one-line live display of IPOPT's iterations, redrawn in place on a terminal.

Used as the ``callback`` of :func:`planner.solving.solve.solve`: every call rewrites one
line (``\\r`` and padding) on the stream with the iteration, objective, primal and dual
infeasibility and the elapsed time. Disabled (prints nothing) when the stream is not a
terminal or the user asked for quiet output.
"""

from __future__ import annotations

import time
from typing import TextIO


class IterationProgress:
    """Callable ``(iteration, objective, inf_pr, inf_du)`` drawing the progress line on ``stream``."""

    def __init__(self, stream: TextIO, enabled: bool | None = None, label: str = "") -> None:
        self.stream = stream
        isatty = getattr(stream, "isatty", None)
        self.enabled = bool(isatty()) if enabled is None and callable(isatty) else bool(enabled)
        self.label = label
        self.start = time.perf_counter()
        self.width = 0
        self.calls = 0

    def line(self, iteration: int, objective: float, inf_pr: float, inf_du: float) -> str:
        """The text of one progress line."""
        elapsed = time.perf_counter() - self.start
        head = f"{self.label}: " if self.label else ""
        return (f"{head}iter {iteration:4d}  objective {objective: .6e}  inf_pr {inf_pr:.2e}  "
                f"inf_du {inf_du:.2e}  {elapsed:7.1f} s")

    def __call__(self, iteration: int, objective: float, inf_pr: float, inf_du: float) -> None:
        self.calls += 1
        self.show(self.line(iteration, objective, inf_pr, inf_du))

    def show(self, text: str) -> None:
        """Redraw the line with ``text`` (nothing when disabled)."""
        if not self.enabled:
            return
        pad = max(self.width - len(text), 0)
        self.width = len(text)
        self.stream.write("\r" + text + " " * pad)
        self.stream.flush()

    def finish(self) -> None:
        """End the progress line (a newline if anything was drawn)."""
        if self.enabled and self.width:
            self.stream.write("\n")
            self.stream.flush()
            self.width = 0


class StageLines:
    """One line per stage of a long command on ``stream`` (building, solving, verifying, repairing,
    writing), for a run whose progress line is not shown (standard error not a terminal).

    Each line is ``tetherplan: LABEL: TEXT``; ``solving`` is told once per solver run (the first
    iteration after :meth:`next_run`).
    """

    def __init__(self, stream: TextIO, enabled: bool, label: str) -> None:
        self.stream, self.enabled, self.label = stream, enabled, label
        self.awaiting_run = True
        self.start = time.perf_counter()

    def __call__(self, text: str) -> None:
        """Write the line of one stage (nothing when disabled)."""
        if self.enabled:
            head = "" if text.startswith(f"{self.label}: ") else f"{self.label}: "
            self.stream.write(f"tetherplan: {head}{text} [{time.perf_counter() - self.start:.1f} s]\n")
            self.stream.flush()

    def iteration(self) -> None:
        """An iteration of the solver: tell ``solving`` if it is the run's first."""
        if self.awaiting_run:
            self.awaiting_run = False
            self("solving (IPOPT iterations)")

    def next_run(self) -> None:
        """The solver run ended: the next iteration starts another."""
        self.awaiting_run = True
