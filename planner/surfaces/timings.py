"""Where the time of a ``tetherplan solve`` went: the ``timings`` of ``summary.json`` and its table.

The command's own stages (start-up, problem load, export, figures, total) are added here to the
stages of the solve passes (:func:`planner.solving.verified_solve.sequence_timings`);
:func:`timings_table` prints the result (``tetherplan solve --timings``) from the summary
dictionary alone. Every key is listed in ``docs/outputs.md``.
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path
from typing import Any

import planner

COMMAND_SCRIPT = "tetherplan"
"""``sys.argv[0]``'s name in a process started by the console script."""

STAGE_LABELS: tuple[tuple[str, str], ...] = (
    ("startup_s", "start-up (interpreter, imports, arguments)"),
    ("problem_load_s", "problem load"),
    ("precheck_s", "precheck"),
    ("reference_orbit_s", "reference orbit and initial state"),
    ("guess_s", "starting point (guess simulation)"),
    ("build_s", "build (transcription, derivatives, solver)"),
    ("solve_s", "solve"),
    ("kkt_s", "KKT check"),
    ("verification_s", "verification replay"),
    ("integration_s", "  integration"),
    ("tension_grid_s", "  fine-grid tensions"),
    ("extreme_search_s", "  extreme search"),
    ("repair_analysis_s", "repair analysis"),
    ("first_solve_s", "first pass"),
    ("repairs_s", "repair passes"),
    ("export_s", "export"),
    ("figures_s", "figures"),
    ("total_s", "total"),
)
"""The rows of :func:`timings_table`, in the order of a solve."""

PASS_COLUMNS = (("intervals", "intervals"), ("guess_s", "guess"), ("build_s", "build"), ("solve_s", "solve"),
                ("verification_s", "verification"), ("repair_analysis_s", "analysis"), ("total_s", "total"))
"""The columns of the per-pass part of :func:`timings_table`."""


def startup_s() -> float | None:
    """Seconds since this process started, when it was started as the command; else ``None``.

    Read from ``/proc/self/stat`` (start time in clock ticks after boot, 10 ms resolution)
    against ``CLOCK_BOOTTIME``; ``None`` where there is no ``/proc`` or the command runs inside
    another program (a test, a notebook), whose age is not the command's.
    """
    if not _started_as_the_command():
        return None
    try:
        stat = Path("/proc/self/stat").read_text(encoding="ascii")
        ticks = int(stat.rsplit(")", 1)[1].split()[19])  # field 22, starttime
        age = time.clock_gettime(time.CLOCK_BOOTTIME) - ticks / os.sysconf("SC_CLK_TCK")
    except (OSError, ValueError, IndexError, AttributeError):
        return None
    return max(age, 0.0)


def _started_as_the_command() -> bool:
    """Whether this process runs the console script or ``python -m planner``."""
    script = Path(sys.argv[0]) if sys.argv and sys.argv[0] else None
    if script is None:
        return False
    module_main = Path(planner.__file__).resolve().parent / "__main__.py"
    return script.name == COMMAND_SCRIPT or (script.is_file() and script.resolve() == module_main)


def _seconds(value: Any) -> str:
    return "n/a" if value is None else f"{float(value):.3f}"


def timings_table(timings: dict[str, Any]) -> str:
    """The stages of ``timings`` (a ``summary.json``'s ``timings``) as an aligned table, then one
    row per pass (no trailing newline)."""
    rows = [(label, _seconds(timings[key])) for key, label in STAGE_LABELS if key in timings]
    width = max(len(label) for label, _ in rows)
    lines = ["timings (s):"] + [f"  {label:<{width}}  {value:>9}" for label, value in rows]
    passes = timings.get("passes") or []
    if passes:
        heads = ["pass"] + [head for _, head in PASS_COLUMNS]
        table = [[str(k + 1)] + [str(p[key]) if key == "intervals" else _seconds(p.get(key))
                                 for key, _ in PASS_COLUMNS] for k, p in enumerate(passes)]
        widths = [max(len(row[c]) for row in [heads, *table]) for c in range(len(heads))]
        lines.append("  passes:")
        lines += ["    " + "  ".join(cell.rjust(w) for cell, w in zip(row, widths, strict=True)).rstrip()
                  for row in [heads, *table]]
    return "\n".join(lines)
