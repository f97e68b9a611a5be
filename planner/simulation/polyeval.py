"""Piecewise polynomials evaluated at one time by index: the right-hand side's cheap inputs.

:class:`scipy.interpolate.PPoly` evaluates any number of points through a general path (argument
checks, reshapes, a compiled loop) that costs tens of microseconds per call; the simulator samples
its reel, station-keeping command and CM path at every right-hand side, one time at a time.
:class:`IndexedPoly` finds the interval by bisection on a Python list of the breakpoints and sums
the local polynomial in the order :class:`~scipy.interpolate.PPoly` does,
``sum_m c[k - 1 - m, i] s^m`` with ``s = t - x_i`` and the powers built by repeated products, so its
values are those of the ``PPoly`` bit for bit (``tests/simulation/test_polyeval.py``); or, where the
same bits are not needed and there are many components (the reel's lengths, rates and
accelerations, the CM path), by one product of the powers of ``s`` with the coefficients.
:class:`ClampedPoly` is a vector input held at its end values outside its span.
"""

from __future__ import annotations

import bisect
from dataclasses import dataclass, field

import numpy as np
from scipy.interpolate import PPoly


@dataclass(frozen=True, eq=False)
class IndexedPoly:
    """A :class:`~scipy.interpolate.PPoly` evaluated at scalar times (extrapolating its end pieces).

    ``poly.c`` has shape ``(k, m, ...)``; a call returns an array of shape ``c.shape[2:]``. The
    interval of ``t`` is the one :class:`~scipy.interpolate.PPoly` uses: ``x_i <= t < x_{i+1}``, the
    first below ``x_0`` and the last from ``x_m`` on. With ``exact`` the terms are summed on plain
    floats in :class:`~scipy.interpolate.PPoly`'s order (its values bit for bit; cheapest for a few
    components); without, by one product of the powers ``(1, s, ..., s^(k-1))`` with the
    coefficients (cheapest for many, and within rounding of the exact sum:
    ``|error| <= k eps sum_m |c_m s^m|``).
    """

    poly: PPoly
    exact: bool = True
    _x: list[float] = field(init=False, repr=False)
    _c: list[list[list[float]]] = field(init=False, repr=False)
    _a: np.ndarray = field(init=False, repr=False)
    _shape: tuple[int, ...] = field(init=False, repr=False)
    _last: int = field(init=False, repr=False)

    def __post_init__(self) -> None:
        c = np.asarray(self.poly.c, float)
        object.__setattr__(self, "_x", [float(x) for x in self.poly.x])
        object.__setattr__(self, "_last", len(self.poly.x) - 2)
        # Lowest power first: [i][m] holds the coefficients of s^m on interval i.
        flat = np.ascontiguousarray(c[::-1].reshape(c.shape[0], c.shape[1], -1).transpose(1, 0, 2))
        object.__setattr__(self, "_a", flat)
        object.__setattr__(self, "_c", flat.tolist() if self.exact else [])
        object.__setattr__(self, "_shape", tuple(c.shape[2:]))

    def __call__(self, t: float) -> np.ndarray:
        x = self._x
        i = bisect.bisect_right(x, t) - 1
        i = 0 if i < 0 else self._last if i > self._last else i
        s = t - x[i]
        if not self.exact:
            a = self._a[i]
            z = [1.0]
            for _ in range(a.shape[0] - 1):
                z.append(z[-1] * s)
            return (np.array(z) @ a).reshape(self._shape)
        c = self._c[i]
        res = c[0]
        zz = 1.0
        for cm in c[1:]:
            zz *= s
            res = [r + a * zz for r, a in zip(res, cm, strict=True)]
        return np.array(res).reshape(self._shape)


@dataclass(frozen=True, eq=False)
class ClampedPoly:
    """A vector input ``t -> (n,)`` given by a :class:`~scipy.interpolate.PPoly` with ``c`` of shape
    ``(k, m, n)``, held at its end values outside ``[x_0, x_m]``; :meth:`on` samples many times.
    ``exact`` as in :class:`IndexedPoly` (one time; :meth:`on` is the ``PPoly`` itself)."""

    poly: PPoly
    exact: bool = True
    _fast: IndexedPoly = field(init=False, repr=False)
    _lo: float = field(init=False, repr=False)
    _hi: float = field(init=False, repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "_fast", IndexedPoly(self.poly, self.exact))
        object.__setattr__(self, "_lo", float(self.poly.x[0]))
        object.__setattr__(self, "_hi", float(self.poly.x[-1]))

    def __call__(self, t: float) -> np.ndarray:
        t = float(t)
        return self._fast(self._lo if t < self._lo else self._hi if t > self._hi else t)

    def on(self, t: np.ndarray) -> np.ndarray:
        """Values ``(N, n)`` at the times ``t`` ``(N,)``."""
        return np.asarray(self.poly(np.clip(np.asarray(t, float), self._lo, self._hi)), float).reshape(
            np.size(t), -1)
