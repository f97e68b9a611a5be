"""Integration to the first event with the event functions sampled inside every step."""

import numpy as np
import pytest

from planner.simulation.stepping import integrate_to_event


def _dip(t: float, y: np.ndarray) -> float:
    # Negative only for |y - 0.5| < 0.1: a dip of width 0.2 on y = t.
    return float((y[0] - 0.5) ** 2 - 0.01)


def test_a_dip_inside_one_step_is_found() -> None:
    # y' = 1 is integrated exactly, so DOP853's steps grow about tenfold each and one of them spans the whole
    # dip (solve_ivp, which compares the event's signs at the step ends only, reports no root here); the
    # event sampled at 8 points per step finds it, at the exact 0.5 - 0.1.
    _dip.direction = -1.0  # type: ignore[attr-defined]
    _dip.terminal = True  # type: ignore[attr-defined]
    res = integrate_to_event(lambda t, y: np.ones(1), 0.0, 10.0, np.zeros(1), [_dip], 8, rtol=1e-10,
                             atol=1e-12)
    assert res.status == 1 and res.t[-1] == pytest.approx(0.4, abs=1e-12)
    assert res.y[0, -1] == pytest.approx(0.4, abs=1e-12)
    assert res.t_events[0] == pytest.approx([0.4], abs=1e-12)
    assert res.sol is not None and res.sol(0.2) == pytest.approx([0.2])


def test_non_terminal_roots_and_directions() -> None:
    # y = sin t over [0, 10]: rising zeros of y at 2 pi, falling ones at pi and 3 pi (exact to the root
    # tolerance; rtol 1e-10 of the integration bounds the error of the dense output, 1e-8 allowed).
    def up(t: float, y: np.ndarray) -> float:
        return float(y[0])

    def down(t: float, y: np.ndarray) -> float:
        return float(y[0])

    up.direction = 1.0  # type: ignore[attr-defined]
    down.direction = -1.0  # type: ignore[attr-defined]
    res = integrate_to_event(lambda t, y: np.array([y[1], -y[0]]), 0.0, 10.0, np.array([0.0, 1.0]),
                             [up, down], 8, rtol=1e-10, atol=1e-12)
    assert res.status == 0 and res.t[-1] == 10.0
    assert res.t_events[0] == pytest.approx([2 * np.pi], abs=1e-8)
    assert res.t_events[1] == pytest.approx([np.pi, 3 * np.pi], abs=1e-8)


def test_unknown_method() -> None:
    with pytest.raises(ValueError, match="method must be one of"):
        integrate_to_event(lambda t, y: y, 0.0, 1.0, np.ones(1), [], 8, method="Euler")


def test_batched_events_give_the_roots_of_the_events_one_by_one() -> None:
    # The same oscillator with its events also given in batched form: the same steps and roots, and
    # every sample inside a step is evaluated by the batch (the events themselves only for the roots).
    calls = {"scalar": 0, "batch": 0}

    def up(t: float, y: np.ndarray) -> float:
        calls["scalar"] += 1
        return float(y[0])

    def down(t: float, y: np.ndarray) -> float:
        calls["scalar"] += 1
        return float(y[0] - 0.5)

    up.direction = 1.0  # type: ignore[attr-defined]
    down.direction = -1.0  # type: ignore[attr-defined]

    def batch(ts: np.ndarray, ys: np.ndarray) -> np.ndarray:
        calls["batch"] += ts.size
        return np.vstack([ys[0], ys[0] - 0.5])

    def fun(t: float, y: np.ndarray) -> np.ndarray:
        return np.array([y[1], -y[0]])

    args = (fun, 0.0, 10.0, np.array([0.0, 1.0]), [up, down], 8)
    one = integrate_to_event(*args, rtol=1e-10, atol=1e-12)
    scalar_calls, calls["scalar"] = calls["scalar"], 0
    both = integrate_to_event(*args, batch=batch, rtol=1e-10, atol=1e-12)
    np.testing.assert_array_equal(both.t, one.t)
    for a, b in zip(both.t_events, one.t_events, strict=True):
        np.testing.assert_allclose(a, b, rtol=0.0, atol=1e-12)
    assert [len(a) for a in both.t_events] == [1, 2]  # sin t = 0 rising at 2 pi, = 0.5 falling twice
    assert calls["batch"] == 8 * (both.t.size - 1)
    assert calls["scalar"] == scalar_calls - 2 * calls["batch"]
