"""The timings table of tetherplan solve --timings and the process age (planner.surfaces.timings)."""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import pytest

from planner.surfaces.timings import STAGE_LABELS, startup_s, timings_table


def _sample() -> dict[str, object]:
    passes = [{"intervals": 40, "total_s": 2.0, "guess_s": 0.25, "build_s": 1.0, "solve_s": 0.5,
               "verification_s": 0.2, "repair_analysis_s": 0.05},
              {"intervals": 80, "total_s": 3.0, "guess_s": 0.0, "build_s": 1.5, "solve_s": 1.0,
               "verification_s": 0.4, "repair_analysis_s": 0.0}]
    return {"startup_s": None, "problem_load_s": 0.01, "build_s": 2.5, "solve_s": 1.5, "first_solve_s": 2.0,
            "repairs_s": 3.0, "repair_passes": 1, "total_s": 6.0, "passes": passes}


def test_the_table_lists_the_stages_in_order_then_the_passes() -> None:
    lines = timings_table(_sample()).splitlines()
    assert lines[0] == "timings (s):"
    labels = dict(STAGE_LABELS)
    rows = [line.strip() for line in lines[1:lines.index("  passes:")]]
    assert [r.rsplit(None, 1)[0] for r in rows] == [labels[k].strip() for k in (
        "startup_s", "problem_load_s", "build_s", "solve_s", "first_solve_s", "repairs_s", "total_s")]
    assert rows[0].endswith("n/a") and rows[-1].endswith("6.000")
    head, first, second = (line.split() for line in lines[lines.index("  passes:") + 1:])
    assert head == ["pass", "intervals", "guess", "build", "solve", "verification", "analysis", "total"]
    assert first == ["1", "40", "0.250", "1.000", "0.500", "0.200", "0.050", "2.000"]
    assert second[:2] == ["2", "80"] and second[-1] == "3.000"


def test_no_process_age_inside_another_program() -> None:
    # Under pytest, sys.argv[0] is pytest's (or its __main__.py): the process is not the command's.
    assert startup_s() is None


@pytest.mark.skipif(not Path("/proc/self/stat").is_file(), reason="no /proc")
def test_the_process_age_of_a_fresh_command_process() -> None:
    code = ("import sys, time; sys.argv[0] = 'tetherplan'; time.sleep(0.3); "
            "from planner.surfaces.timings import startup_s; print(startup_s())")
    began = time.monotonic()
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    elapsed = time.monotonic() - began
    age = float(out)
    # At least the sleep, at most the whole subprocess as seen from here, with the 10 ms
    # resolution of /proc/self/stat's start time (clock ticks, SC_CLK_TCK = 100 on Linux).
    assert 0.3 - 0.02 <= age <= elapsed + 0.02
