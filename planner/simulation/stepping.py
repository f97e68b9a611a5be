"""Integration to the first event, with each event function sampled inside every step.

:func:`scipy.integrate.solve_ivp` looks for a sign change of an event function only between the
ends of each step, so a tension that dips below zero and recovers within one step goes unseen.
:func:`integrate_to_event` drives the same SciPy solvers step by step and evaluates every event
function at ``samples`` equally spaced points of each step's dense output (the grid on which the
simulator also searches the least tension), then locates the earliest crossing by Brent's method
on the dense output. A sign change shorter than a ``1 / samples`` of a step can still be missed.

Event functions follow the :func:`solve_ivp` conventions: ``event(t, y) -> float`` with optional
``direction`` (+1: rising, -1: falling, 0: both) and ``terminal`` attributes. A crossing is a
strict change of sign from one sample to the next in the given direction, so an event function
that starts at zero does not fire at the start. Where the events have a batched form
(:data:`BatchEvents`: all of them at many points at once, as a mapped evaluation gives them), the
samples of each step are evaluated together by it; the roots still call the events one by one.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.integrate import BDF, DOP853, LSODA, RK23, RK45, OdeSolution, Radau
from scipy.optimize import brentq

EventFn = Callable[[float, np.ndarray], float]
BatchEvents = Callable[[np.ndarray, np.ndarray], np.ndarray]
"""``batch(ts, ys) -> (n_events, m)``: every event function's value at the times ``ts`` ``(m,)`` and
states ``ys`` ``(n, m)``, column ``j`` that of ``[event(ts[j], ys[:, j]) for event in events]``."""

METHODS = {"RK23": RK23, "RK45": RK45, "DOP853": DOP853, "Radau": Radau, "BDF": BDF, "LSODA": LSODA}
"""The :func:`scipy.integrate.solve_ivp` methods by name."""


@dataclass(frozen=True, eq=False)
class StepResult:
    """Steps ``t`` and states ``y`` (``n x N``, as :func:`solve_ivp`), the dense output ``sol``, the
    roots ``t_events`` per event (up to the stop), and ``status`` 0 (reached the end) or 1 (stopped
    at a terminal event at ``t[-1]``); ``sol`` is ``None`` when it stopped at ``t0``."""

    t: np.ndarray
    y: np.ndarray
    sol: OdeSolution | None
    t_events: list[np.ndarray]
    status: int


def _crossed(g0: float, g1: float, direction: float) -> bool:
    rising, falling = g0 < 0.0 <= g1, g0 > 0.0 >= g1
    return rising if direction > 0 else falling if direction < 0 else rising or falling


def integrate_to_event(fun: Callable[[float, np.ndarray], np.ndarray], t0: float, t1: float, y0: np.ndarray,
                       events: Sequence[EventFn], samples: int, method: str = "DOP853",
                       batch: BatchEvents | None = None, **options: Any) -> StepResult:
    """Integrate ``y' = fun(t, y)`` from ``t0`` to ``t1``, stopping at the first terminal event.

    ``batch``, if given, evaluates the ``samples`` points of every step at once (the same values as
    ``events``). ``options`` go to the SciPy solver (``rtol``, ``atol``, ``max_step``). Raises
    ``RuntimeError`` with the solver's message if a step fails.
    """
    if method not in METHODS:
        raise ValueError(f"method must be one of {sorted(METHODS)}, got {method!r}")
    solver = METHODS[method](fun, t0, y0, t1, **options)
    directions = [float(getattr(e, "direction", 0.0)) for e in events]
    terminal = [bool(getattr(e, "terminal", False)) for e in events]
    ts, ys, interps = [t0], [np.asarray(y0, float)], []
    roots: list[list[float]] = [[] for _ in events]
    g_prev = [float(e(t0, np.asarray(y0, float))) for e in events]
    tp = t0
    while solver.status == "running":
        message = solver.step()
        if solver.status == "failed":
            raise RuntimeError(message or "step failed")
        dense = solver.dense_output()
        tks = np.linspace(solver.t_old, solver.t, samples + 1)[1:]
        g_all = None
        if batch is not None:
            yks = np.asarray(dense(tks)).reshape(-1, tks.size)
            yks[:, -1] = solver.y  # the step's end itself, not its interpolant
            g_all = np.asarray(batch(tks, yks), float).T.tolist()
        for j, tk in enumerate(tks):
            if g_all is None:
                yk = solver.y if tk == solver.t else dense(tk)
                g = [float(e(tk, yk)) for e in events]
            else:
                g = g_all[j]
            hit = [i for i in range(len(events)) if _crossed(g_prev[i], g[i], directions[i])]
            found = {i: _root(events[i], dense, tp, tk) for i in hit}
            stop = min((found[i] for i in hit if terminal[i]), default=None)
            for i in hit:
                if stop is None or found[i] <= stop:
                    roots[i].append(found[i])
            if stop is not None:
                if stop > ts[-1]:
                    interps.append(dense)
                    ts.append(stop)
                    ys.append(dense(stop))
                sol = OdeSolution(ts, interps) if interps else None
                return StepResult(np.array(ts), np.array(ys).T, sol, _arrays(roots), 1)
            g_prev, tp = g, float(tk)
        interps.append(dense)
        ts.append(solver.t)
        ys.append(solver.y.copy())
    return StepResult(np.array(ts), np.array(ys).T, OdeSolution(ts, interps), _arrays(roots), 0)


def _root(event: EventFn, dense: Any, a: float, b: float) -> float:
    """The crossing in ``[a, b]`` (a strict sign change or a zero at ``b``)."""
    xtol = 4.0 * np.finfo(float).eps * max(1.0, abs(b))
    return float(brentq(lambda t: event(t, dense(t)), a, b, xtol=xtol))


def _arrays(roots: list[list[float]]) -> list[np.ndarray]:
    return [np.array(r) for r in roots]
