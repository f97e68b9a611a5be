"""Prescribed reel profiles: tether length, length rate and length acceleration over time.

Every profile follows one protocol (:class:`ReelProfile`): ``profile(t_hill)`` returns
``(l, ldot, lddot)`` in metres, metres per Hill time and metres per Hill time squared, each
of shape ``(K,)`` for a scalar time or ``(N, K)`` for an array of ``N`` times. After
``t_end`` every law holds its final lengths (zero rate and acceleration).

Laws:

- :class:`ConstantRateReel`: ``l = l0 + rate t`` until the target length, then hold (the
  founding paper's experiments).
- :class:`ExponentialReel`: ``l = l0 exp(c t)`` until the target length, then hold.
- :class:`CosineReel`: ``l = l0 + (l1 - l0)(1 - cos(pi t / T)) / 2`` with zero end rates
  (the heuristic behind the optimizer's initial guess).
- :class:`PiecewisePolynomialReel`: ``lddot`` a piecewise polynomial per tether, with
  ``ldot`` and ``l`` its exact antiderivatives (the replay of a collocation solution).
- :func:`ramped_constant_rate`: the constant rate with smooth (smoothstep) ramps at start and
  stop instead of impulses.

The constant-rate and exponential laws switch their rate on at ``t = 0`` and off at the
target length: the length rate jumps, so the acceleration contains Dirac impulses that
``lddot`` does not show. Those times are listed in ``rate_jumps``; the simulator applies
the corresponding tether impulse (an instantaneous change of the relative velocities that
gives each tether its new rate) instead of integrating through the jump. Starting a
deployment impulsively would need the tethers to push (a negative impulse, reported as
slack); build the initial state with the reel's initial rates, or use the ramped law.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np
from scipy.interpolate import PPoly

from planner.physics.constants import DEFAULT_UNITS, Units
from planner.problem.reels_ppoly import add_constant, merge_ppolys, pad_order

ReelValues = tuple[np.ndarray, np.ndarray, np.ndarray]


@runtime_checkable
class ReelProfile(Protocol):
    """The contract of a reel law.

    1. ``n_tethers``: the number ``K`` of tethers it drives.
    2. ``t_end``: the Hill time after which the lengths are held constant.
    3. ``breakpoints``: the sorted Hill times in ``(0, t_end]`` where the profile is not
       smooth (an integrator should stop there rather than step across).
    4. ``rate_jumps``: the subset of ``breakpoints`` where ``ldot`` itself jumps.
    5. ``profile(t)``: ``(l, ldot, lddot)`` of shape ``(K,)`` for a scalar ``t`` and
       ``(N, K)`` for an array of ``N`` times; right-continuous at every breakpoint.
    """

    @property
    def n_tethers(self) -> int: ...

    @property
    def t_end(self) -> float: ...

    @property
    def breakpoints(self) -> tuple[float, ...]: ...

    @property
    def rate_jumps(self) -> tuple[float, ...]: ...

    def profile(self, t_hill: float | np.ndarray) -> ReelValues: ...


Values = float | Sequence[float] | np.ndarray
"""One value for every tether, or one per tether."""


def _as_vector(value: Values, k: int, name: str) -> np.ndarray:
    arr = np.broadcast_to(np.asarray(value, dtype=float), (k,)).copy()
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {arr}")
    return arr


def _lengths(l0: Values, l1: Values) -> tuple[np.ndarray, np.ndarray]:
    a = np.atleast_1d(np.asarray(l0, dtype=float))
    b = _as_vector(l1, a.size, "target lengths")
    if not (np.all(np.isfinite(a)) and np.all(a > 0.0) and np.all(b > 0.0)):
        raise ValueError("tether lengths must be positive and finite")
    return a, b


def _shape(t_hill: float | np.ndarray, values: ReelValues) -> ReelValues:
    """Squeeze the time axis for scalar input."""
    if np.ndim(t_hill) == 0:
        return values[0][0], values[1][0], values[2][0]
    return values


class _StopsThenHolds:
    """Shared bookkeeping of the laws that reel each tether until its stop time, then hold.

    Subclasses provide ``l0`` (initial lengths) and ``_stop`` (per-tether stop times, Hill units).
    """

    l0: np.ndarray
    _stop: np.ndarray

    @property
    def n_tethers(self) -> int:
        """Number of tethers."""
        return int(self.l0.size)

    @property
    def t_end(self) -> float:
        """Time the last tether reaches its target (Hill units)."""
        return float(self._stop.max())

    @property
    def breakpoints(self) -> tuple[float, ...]:
        """The stop times of the tethers that move (where the rate jumps to zero)."""
        return self.rate_jumps

    @property
    def rate_jumps(self) -> tuple[float, ...]:
        """The stop times of the tethers that move (where the rate jumps to zero)."""
        return tuple(sorted({float(s) for s in self._stop if s > 0.0}))


@dataclass(frozen=True, eq=False)
class ConstantRateReel(_StopsThenHolds):
    """``l_k = l0_k + s_k rate_k t`` for ``t < t_stop_k``, then ``l1_k`` (rate in m per Hill time).

    ``s_k = sign(l1_k - l0_k)`` and ``t_stop_k = |l1_k - l0_k| / rate_k``. The rate is on
    from ``t = 0`` (the initial state must move at it, or the simulator applies the start
    impulse) and jumps to zero at ``t_stop_k``: ``lddot`` is zero everywhere, the impulses
    at start and stop are not part of it (see the module docstring).
    """

    l0: np.ndarray
    l1: np.ndarray
    rate: np.ndarray
    _stop: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        l0, l1 = _lengths(self.l0, self.l1)
        rate = _as_vector(self.rate, l0.size, "reel rate")
        if np.any(rate <= 0.0):
            raise ValueError("the reel rate must be positive (the direction follows the target length)")
        object.__setattr__(self, "l0", l0)
        object.__setattr__(self, "l1", l1)
        object.__setattr__(self, "rate", rate)
        object.__setattr__(self, "_stop", np.abs(l1 - l0) / rate)

    @classmethod
    def from_si(cls, l0_m: Values, l1_m: Values, rate_mps: Values,
                units: Units = DEFAULT_UNITS) -> ConstantRateReel:
        """From lengths in metres and a reel speed in m/s."""
        return cls(np.asarray(l0_m, float), np.asarray(l1_m, float),
                   units.speed_mps_to_rel(np.asarray(rate_mps, float)))

    def profile(self, t_hill: float | np.ndarray) -> ReelValues:
        """``(l, ldot, lddot)``; see the class docstring."""
        sgn = np.sign(self.l1 - self.l0)
        if np.ndim(t_hill) == 0:
            on = float(t_hill) < self._stop
            tc = np.minimum(self._stop, max(float(t_hill), 0.0))
            return self.l0 + sgn * self.rate * tc, np.where(on, sgn * self.rate, 0.0), np.zeros(self.l0.size)
        t = np.atleast_1d(np.asarray(t_hill, dtype=float))[:, None]
        on = t < self._stop
        tc = np.minimum(np.maximum(t, 0.0), self._stop)
        length = self.l0 + sgn * self.rate * tc
        ldot = np.where(on, sgn * self.rate, 0.0)
        return _shape(t_hill, (length, ldot, np.zeros_like(length)))


@dataclass(frozen=True, eq=False)
class ExponentialReel(_StopsThenHolds):
    """``l_k = l0_k exp(c_k t)`` for ``t < t_stop_k``, then ``l1_k``; ``c_k = s_k |c|`` per Hill time.

    ``t_stop_k = ln(l1_k / l0_k) / c_k``; ``ldot = c l`` and ``lddot = c^2 l`` while
    reeling. The rate jumps from ``c l1`` to zero at ``t_stop_k`` (see the module docstring).
    """

    l0: np.ndarray
    l1: np.ndarray
    c: np.ndarray
    _stop: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        l0, l1 = _lengths(self.l0, self.l1)
        mag = np.abs(_as_vector(self.c, l0.size, "exponential rate"))
        if np.any(mag == 0.0):
            raise ValueError("the exponential rate must be non-zero")
        c = np.sign(l1 - l0) * mag
        object.__setattr__(self, "l0", l0)
        object.__setattr__(self, "l1", l1)
        object.__setattr__(self, "c", c)
        object.__setattr__(self, "_stop", np.log(l1 / l0) / np.where(c == 0.0, 1.0, c))

    @classmethod
    def from_si(cls, l0_m: Values, l1_m: Values, rate_per_s: float,
                units: Units = DEFAULT_UNITS) -> ExponentialReel:
        """From lengths in metres and the exponential rate ``|c|`` in 1/s."""
        return cls(np.asarray(l0_m, float), np.asarray(l1_m, float), np.asarray(rate_per_s / units.n_radps))

    @classmethod
    def over_duration(cls, l0_m: Values, l1_m: Values, duration_hill: float) -> ExponentialReel:
        """The rate that takes the tether with the largest ratio to its target in ``duration_hill``."""
        l0, l1 = _lengths(l0_m, l1_m)
        ratio = np.max(np.abs(np.log(l1 / l0)))
        if ratio == 0.0 or not duration_hill > 0.0:
            raise ValueError("an exponential reel needs a length change and a positive duration")
        return cls(l0, l1, ratio / duration_hill)

    def profile(self, t_hill: float | np.ndarray) -> ReelValues:
        """``(l, ldot, lddot)``; see the class docstring."""
        if np.ndim(t_hill) == 0:
            on = float(t_hill) < self._stop
            length = self.l0 * np.exp(self.c * np.minimum(self._stop, max(float(t_hill), 0.0)))
            cl = np.where(on, self.c * length, 0.0)
            return length, cl, self.c * cl
        t = np.atleast_1d(np.asarray(t_hill, dtype=float))[:, None]
        on = t < self._stop
        length = self.l0 * np.exp(self.c * np.minimum(np.maximum(t, 0.0), self._stop))
        ldot = np.where(on, self.c * length, 0.0)
        lddot = np.where(on, self.c**2 * length, 0.0)
        return _shape(t_hill, (length, ldot, lddot))


@dataclass(frozen=True, eq=False)
class CosineReel:
    """``l = l0 + (l1 - l0)(1 - cos(pi t / T)) / 2`` on ``[0, T]``, then ``l1``.

    ``ldot = (l1 - l0)(pi / 2T) sin(pi t / T)`` vanishes at both ends, so the rate is
    continuous; ``lddot = (l1 - l0)(pi / T)^2 cos(pi t / T) / 2`` jumps at ``0`` and ``T``.
    """

    l0: np.ndarray
    l1: np.ndarray
    duration: float

    def __post_init__(self) -> None:
        l0, l1 = _lengths(self.l0, self.l1)
        if not (math.isfinite(self.duration) and self.duration > 0.0):
            raise ValueError(f"the reel duration must be positive, got {self.duration!r}")
        object.__setattr__(self, "l0", l0)
        object.__setattr__(self, "l1", l1)

    @classmethod
    def from_si(cls, l0_m: Sequence[float], l1_m: Sequence[float] | float, duration_s: float,
                units: Units = DEFAULT_UNITS) -> CosineReel:
        """From lengths in metres and the reel duration in seconds."""
        return cls(np.asarray(l0_m, float), np.asarray(l1_m, float), units.time_to_hill(duration_s))

    @property
    def n_tethers(self) -> int:
        """Number of tethers."""
        return int(self.l0.size)

    @property
    def t_end(self) -> float:
        """Reel duration ``T`` (Hill units)."""
        return float(self.duration)

    @property
    def breakpoints(self) -> tuple[float, ...]:
        """``(T,)``: the acceleration jumps when the hold begins."""
        return (float(self.duration),)

    @property
    def rate_jumps(self) -> tuple[float, ...]:
        """None: the rate is continuous."""
        return ()

    def profile(self, t_hill: float | np.ndarray) -> ReelValues:
        """``(l, ldot, lddot)``; see the class docstring."""
        w = math.pi / self.duration
        if np.ndim(t_hill) == 0:
            ts = float(t_hill)
            x = w * min(max(ts, 0.0), self.duration)
            on = 0.5 if 0.0 <= ts < self.duration else 0.0
            dl = self.l1 - self.l0
            c = math.cos(x)
            return self.l0 + (0.5 - 0.5 * c) * dl, (on * w * math.sin(x)) * dl, (on * w * w * c) * dl
        t = np.atleast_1d(np.asarray(t_hill, dtype=float))[:, None]
        moving = (t >= 0.0) & (t < self.duration)
        x = w * np.clip(t, 0.0, self.duration)
        dl = self.l1 - self.l0
        length = self.l0 + 0.5 * dl * (1.0 - np.cos(x))
        ldot = np.where(moving, 0.5 * dl * w * np.sin(x), 0.0)
        lddot = np.where(moving, 0.5 * dl * w * w * np.cos(x), 0.0)
        return _shape(t_hill, (length, ldot, lddot))


@dataclass(frozen=True, eq=False)
class PiecewisePolynomialReel:
    """Reel acceleration given as a piecewise polynomial; rate and length are its exact antiderivatives.

    ``ldot_k(t) = ldot0_k + int_0^t lddot_k``, ``l_k(t) = l0_k + int_0^t ldot_k`` on
    ``[0, t_end]`` with ``t_end`` the last breakpoint; the lengths are held afterwards
    (zero rate and acceleration; a non-zero final rate is listed in ``rate_jumps``). This
    replays a collocation solution exactly: pass its control polynomial on each interval.

    Parameters
    ----------
    lddot
        One scalar :class:`scipy.interpolate.PPoly` per tether, or one vector-valued PPoly
        with ``c`` of shape ``(k, m, K)``; breakpoints in Hill time starting at 0, values in
        metres per Hill time squared.
    l0, ldot0
        Initial lengths (m) and rates (m per Hill time), shape ``(K,)``.
    """

    lddot: PPoly | Sequence[PPoly]
    l0: np.ndarray
    ldot0: np.ndarray
    _poly: PPoly = field(init=False, repr=False)
    _hold: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        acc = self.lddot if isinstance(self.lddot, PPoly) else merge_ppolys(list(self.lddot))
        if acc.c.ndim == 2:
            acc = PPoly(acc.c[:, :, None], acc.x)
        K = acc.c.shape[2]
        if acc.x[0] != 0.0 or not np.all(np.isfinite(acc.c)):
            raise ValueError("the reel polynomial must start at t = 0 and have finite coefficients")
        l0, ldot0 = _as_vector(self.l0, K, "initial lengths"), _as_vector(self.ldot0, K, "initial rates")
        if np.any(l0 <= 0.0):
            raise ValueError("initial tether lengths must be positive")
        acc = PPoly(acc.c, acc.x, extrapolate=False)
        rate = add_constant(acc.antiderivative(), ldot0)
        length = add_constant(rate.antiderivative(), l0)
        order = length.c.shape[0]
        c = np.stack([pad_order(p, order) for p in (length, rate, acc)], axis=2)
        poly = PPoly(c, acc.x, extrapolate=True)
        object.__setattr__(self, "l0", l0)
        object.__setattr__(self, "ldot0", ldot0)
        object.__setattr__(self, "_poly", poly)
        object.__setattr__(self, "_hold", poly(acc.x[-1]))

    @property
    def n_tethers(self) -> int:
        """Number of tethers."""
        return int(self.l0.size)

    @property
    def t_end(self) -> float:
        """Last breakpoint (Hill units)."""
        return float(self._poly.x[-1])

    @property
    def polynomial(self) -> PPoly:
        """Length, rate and acceleration as one :class:`~scipy.interpolate.PPoly` with ``c`` of shape
        ``(k, m, 3, K)``, the values :meth:`profile` takes on ``[0, t_end)``."""
        return self._poly

    @property
    def breakpoints(self) -> tuple[float, ...]:
        """Breakpoints of the acceleration polynomial after ``t = 0`` (Hill units)."""
        return tuple(float(x) for x in self._poly.x[1:])

    @property
    def rate_jumps(self) -> tuple[float, ...]:
        """``(t_end,)`` when the final rate is not zero (the stop is then impulsive)."""
        scale = float(np.max(np.abs(self._poly(self._poly.x)[:, 1, :]))) if self._poly.x.size else 0.0
        return (self.t_end,) if np.any(np.abs(self._hold[1]) > 1e-12 * scale) else ()

    def profile(self, t_hill: float | np.ndarray) -> ReelValues:
        """``(l, ldot, lddot)``; see the class docstring."""
        if np.ndim(t_hill) == 0 and float(t_hill) >= self.t_end:
            return self._hold[0].copy(), np.zeros(self.n_tethers), np.zeros(self.n_tethers)
        if np.ndim(t_hill) == 0:
            vals = self._poly(max(float(t_hill), 0.0))
            return vals[0], vals[1], vals[2]
        t = np.atleast_1d(np.asarray(t_hill, dtype=float))
        vals = self._poly(np.clip(t, 0.0, self.t_end))
        after = t >= self.t_end
        if np.any(after):
            vals[after, 0, :] = self._hold[0]
            vals[after, 1:, :] = 0.0
        return _shape(t_hill, (vals[:, 0, :], vals[:, 1, :], vals[:, 2, :]))


def ramped_constant_rate(l0: Values, l1: Values, rate: float,
                         ramp: float) -> PiecewisePolynomialReel:
    """A constant-rate law whose rate ramps up from 0 over ``ramp`` and back down to 0 (Hill time).

    ``ldot = rate s(t / ramp)`` with the smoothstep ``s(x) = 3 x^2 - 2 x^3``, so ``lddot =
    6 rate x (1 - x) / ramp`` is continuous and no impulse occurs; each ramp covers
    ``rate ramp / 2``, so tether ``k`` stops at ``|l1_k - l0_k| / rate + ramp``. Needs
    ``|l1_k - l0_k| >= rate ramp`` for every moving tether.
    """
    a, b = _lengths(l0, l1)
    if not (rate > 0.0 and ramp > 0.0):
        raise ValueError("the reel rate and the ramp time must be positive")
    dl = b - a
    stops = np.where(dl != 0.0, np.abs(dl) / rate + ramp, 0.0)
    if np.any((dl != 0.0) & (np.abs(dl) < rate * ramp)):
        raise ValueError("the ramps are longer than the reeling: shorten the ramp or lower the rate")
    end = float(stops.max())
    polys = []
    for d, stop in zip(dl, stops, strict=True):
        up = np.sign(d) * rate * np.array([-6.0 / ramp**3, 6.0 / ramp**2, 0.0])
        if d == 0.0:
            polys.append(PPoly(np.zeros((3, 1)), np.array([0.0, end])))
            continue
        pieces = [(0.0, up), (ramp, np.zeros(3)), (stop - ramp, -up), (stop, np.zeros(3)), (end, None)]
        pieces = [p for i, p in enumerate(pieces) if i == 0 or p[0] > pieces[i - 1][0]]
        x = np.array([p[0] for p in pieces])
        polys.append(PPoly(np.column_stack([c for _, c in pieces[:-1] if c is not None]), x))
    return PiecewisePolynomialReel(polys, a, np.zeros(a.size))
