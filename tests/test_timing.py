"""The stage stopwatch of planner.timing."""

from __future__ import annotations

import time

import pytest

from planner.timing import Stopwatch, merged


def test_a_stage_lasts_at_least_its_sleep_and_repeated_entries_add_up() -> None:
    watch = Stopwatch()
    with watch("a_s"):
        time.sleep(0.02)
    first = watch.seconds["a_s"]
    # time.sleep suspends for at least the requested time (Python docs, time.sleep).
    assert first >= 0.02
    with watch("a_s"):
        time.sleep(0.01)
    assert watch.seconds["a_s"] >= first + 0.01
    assert list(watch.seconds) == ["a_s"]


def test_a_stage_that_raises_is_still_timed() -> None:
    watch = Stopwatch()
    with pytest.raises(ValueError), watch("failing_s"):
        time.sleep(0.01)
        raise ValueError("stop")
    assert watch.seconds["failing_s"] >= 0.01


def test_merged_adds_stage_by_stage_and_skips_none() -> None:
    out = merged({"a_s": 1.0, "b_s": 2.0}, None, {"b_s": 0.5, "c_s": 4.0})
    assert out == {"a_s": 1.0, "b_s": 2.5, "c_s": 4.0}
    assert list(out) == ["a_s", "b_s", "c_s"]
    assert merged() == {}
