"""Wall-clock seconds per stage of a solve, for the ``timings`` of ``summary.json``.

A :class:`Stopwatch` belongs to one call (a solve, a replay): it is created there, times the
stages with ``with watch("build_s"): ...`` and its ``seconds`` travel with the result
(``Solution.timings``, ``Verification.timings``). :func:`merged` adds the stages of several
calls. Stage names carry the unit suffix ``_s``; the stages themselves are listed in
``docs/outputs.md``.
"""

from __future__ import annotations

import time
from collections.abc import Iterator, Mapping
from contextlib import contextmanager


class Stopwatch:
    """Seconds spent in each named stage (``time.perf_counter``), summed over repeated entries."""

    def __init__(self) -> None:
        self.seconds: dict[str, float] = {}

    @contextmanager
    def __call__(self, stage: str) -> Iterator[None]:
        """Time the ``with`` block as ``stage`` (also when it raises)."""
        start = time.perf_counter()
        try:
            yield
        finally:
            self.add(stage, time.perf_counter() - start)

    def add(self, stage: str, seconds: float) -> None:
        """Add ``seconds`` to ``stage``."""
        self.seconds[stage] = self.seconds.get(stage, 0.0) + float(seconds)


def merged(*parts: Mapping[str, float] | None) -> dict[str, float]:
    """The stage-by-stage sum of ``parts`` (``None`` entries skipped), in first-seen order."""
    out: dict[str, float] = {}
    for part in parts:
        for stage, seconds in (part or {}).items():
            out[stage] = out.get(stage, 0.0) + float(seconds)
    return out
