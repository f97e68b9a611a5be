"""The draws of one Monte Carlo sample, and the perturbed formation and initial state they make.

Sample ``i`` of seed ``s`` draws from ``numpy.random.default_rng(SeedSequence(s, spawn_key=(i,)))``,
the ``i``-th child that ``SeedSequence(s).spawn`` would give: a function of ``(s, i)`` alone, so any
executor, any order and any subset of samples draws the same numbers. Every quantity is drawn in a
fixed order whatever its size (a zero spread draws and multiplies by zero), as a standard normal
(``distribution = "normal"``, the size a standard deviation) or a uniform on ``[-1, 1]`` (the size a
half-width).

The initial state: the CM moves by the drawn offsets; each satellite by its drawn offset, then the
positions are corrected (minimum-norm Gauss-Newton on ``|r_b - r_a| = l_k``) to the planned lengths
plus the drawn tether-length errors, so the rigid tethers start taut at the perturbed lengths; the
velocities get the drawn offsets and the spin error ``epsilon Omega n x r_i`` (``Omega`` the
planned spin rate about the normal ``n``), after which the smallest velocity change restores the
planned tether length rates (the formation starts taut: what a rigid tether would take up at once
is removed, and the rigid motions and the spin error remain). Position and velocity offsets are
taken relative to the perturbed masses' CM, so the satellites stay relative to the CM.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planner.physics.formation import Formation
from planner.problem.initial import InitialState
from planner.problem.uncertainty import UncertaintySpec


@dataclass(frozen=True, eq=False)
class Draws:
    """Everything drawn for one sample (SI units; fractions relative)."""

    cm_position_km: np.ndarray
    cm_velocity_mps: np.ndarray
    satellite_position_m: np.ndarray
    satellite_velocity_mps: np.ndarray
    spin_rate_fraction: float
    tether_length_m: np.ndarray
    mass_fraction: np.ndarray
    area_fraction: np.ndarray
    reflectivity: np.ndarray
    sk_execution: np.ndarray
    reel_length_noise_m: np.ndarray
    reel_rate_noise_mps: np.ndarray

    def columns(self) -> dict[str, float]:
        """The draws as named scalars (the reel noise as its root mean square), for ``samples.csv``."""
        out: dict[str, float] = {}
        for ax, name in enumerate("xyz"):
            out[f"cm_d{name}_km"] = float(self.cm_position_km[ax])
        for ax, name in enumerate("xyz"):
            out[f"cm_dv{name}_mps"] = float(self.cm_velocity_mps[ax])
        S = self.satellite_position_m.shape[1]
        for i in range(S):
            for ax, name in enumerate("xyz"):
                out[f"sat{i + 1}_d{name}_m"] = float(self.satellite_position_m[ax, i])
            for ax, name in enumerate("xyz"):
                out[f"sat{i + 1}_dv{name}_mps"] = float(self.satellite_velocity_mps[ax, i])
        out["spin_rate_fraction"] = float(self.spin_rate_fraction)
        for k, value in enumerate(self.tether_length_m):
            out[f"tether{k + 1}_dl_m"] = float(value)
        for name, arr in (("mass", self.mass_fraction), ("area", self.area_fraction)):
            for i, value in enumerate(arr):
                out[f"sat{i + 1}_{name}_fraction"] = float(value)
        for i, value in enumerate(self.reflectivity):
            out[f"sat{i + 1}_dcr"] = float(value)
        for ax, name in enumerate("xyz"):
            out[f"sk_execution_{name}"] = float(self.sk_execution[ax])
        out["reel_length_noise_rms_m"] = _rms(self.reel_length_noise_m)
        out["reel_rate_noise_rms_mps"] = _rms(self.reel_rate_noise_mps)
        return out


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(x)))) if x.size else 0.0


def sample_rng(seed: int, index: int) -> np.random.Generator:
    """The generator of sample ``index``: the ``index``-th child of ``SeedSequence(seed)``."""
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(index,)))


def draw_sample(spec: UncertaintySpec, index: int, n_satellites: int, n_tethers: int, ticks: int) -> Draws:
    """The draws of sample ``index`` (``ticks`` reel-controller ticks); see the module docstring."""
    rng = sample_rng(spec.seed, index)
    S, K = n_satellites, n_tethers
    return Draws(
        cm_position_km=spec.cm_position_km.draw(rng, (3,)),
        cm_velocity_mps=spec.cm_velocity_mps.draw(rng, (3,)),
        satellite_position_m=spec.satellite_position_m.draw(rng, (3, S)),
        satellite_velocity_mps=spec.satellite_velocity_mps.draw(rng, (3, S)),
        spin_rate_fraction=float(spec.spin_rate_fraction.draw(rng, (1,))[0]),
        tether_length_m=spec.tether_length_m.draw(rng, (K,)),
        mass_fraction=spec.mass_fraction.draw(rng, (S,)),
        area_fraction=spec.area_fraction.draw(rng, (S,)),
        reflectivity=spec.reflectivity.draw(rng, (S,)),
        sk_execution=spec.station_keeping.execution_fraction.draw(rng, (3,)),
        reel_length_noise_m=spec.reels.length_noise_m.draw(rng, (ticks, K)),
        reel_rate_noise_mps=spec.reels.rate_noise_mps.draw(rng, (ticks, K)))


def _impose_lengths(formation: Formation, r: np.ndarray, lengths: np.ndarray) -> np.ndarray:
    """Minimum-norm Gauss-Newton steps that give ``r`` the tether ``lengths`` (unchanged if it has them)."""
    edges = formation.graph.edges
    S = r.shape[1]
    for _ in range(8):
        d = np.array([r[:, b] - r[:, a] for a, b in edges])
        dist = np.linalg.norm(d, axis=1)
        res = dist - lengths
        if not np.any(res) or np.max(np.abs(res)) <= 1e-13 * np.max(lengths):
            break
        Jm = np.zeros((len(edges), 3 * S))
        for k, (a, b) in enumerate(edges):
            u = d[k] / dist[k]
            Jm[k, 3 * b:3 * b + 3] += u
            Jm[k, 3 * a:3 * a + 3] -= u
        step = np.linalg.lstsq(Jm, -res, rcond=None)[0]
        r = r + step.reshape(S, 3).T
    return r


def _rate_rows(formation: Formation, r: np.ndarray) -> np.ndarray:
    """``J`` with ``J vec(v) = d|r_b - r_a|/dt`` per tether (satellite-major ``vec``)."""
    S = r.shape[1]
    Jm = np.zeros((formation.n_tethers, 3 * S))
    for k, (a, b) in enumerate(formation.graph.edges):
        d = r[:, b] - r[:, a]
        u = d / np.linalg.norm(d)
        Jm[k, 3 * b:3 * b + 3] += u
        Jm[k, 3 * a:3 * a + 3] -= u
    return Jm


def _impose_rates(formation: Formation, r: np.ndarray, v: np.ndarray, r0: np.ndarray,
                  v0: np.ndarray) -> np.ndarray:
    """The minimum-norm change of ``v`` that gives the tethers at ``r`` the length rates of ``(r0, v0)``.

    The formation starts taut: a velocity offset that would stretch or slacken a rigid tether is
    taken up by it, so only the offsets compatible with the tethers (rigid motions, the spin error)
    remain. Unchanged when nothing was perturbed.
    """
    S = r.shape[1]
    target = _rate_rows(formation, r0) @ v0.T.ravel()
    Jm = _rate_rows(formation, r)
    res = target - Jm @ v.T.ravel()
    if not np.any(res):
        return v
    step = np.linalg.lstsq(Jm, res, rcond=None)[0]
    return v + step.reshape(S, 3).T


def perturbed_state(formation: Formation, nominal: Formation, state: InitialState, draws: Draws,
                    spin_hill: float) -> InitialState:
    """The sample's initial state (module docstring); ``spin_hill`` the planned spin (per Hill time)."""
    units = formation.units
    m_new = np.asarray(formation.masses_kg, float)
    m_old = np.asarray(nominal.masses_kg, float)
    r0, v0 = np.asarray(state.r, float), np.asarray(state.v, float)
    lengths0 = np.array([np.linalg.norm(r0[:, b] - r0[:, a]) for a, b in formation.graph.edges])
    r = r0 + draws.satellite_position_m
    r = _impose_lengths(formation, r, lengths0 + draws.tether_length_m)
    normal = np.cross(r0[:, 1] - r0[:, 0], r0[:, 2] - r0[:, 0])
    normal = normal / np.linalg.norm(normal)
    v = v0 + draws.satellite_velocity_mps / units.n_radps
    v = v + draws.spin_rate_fraction * spin_hill * np.cross(normal[:, None], r0, axis=0)
    v = _impose_rates(formation, r, v, r0, v0)
    # Keep the satellites relative to the (perturbed) CM: the shift is zero when nothing is perturbed.
    w_new = m_new / m_new.sum()
    w_change = w_new - m_old / m_old.sum()
    r = r - ((r - r0) @ w_new + r0 @ w_change)[:, None]
    v = v - ((v - v0) @ w_new + v0 @ w_change)[:, None]
    R = np.asarray(state.R, float) + draws.cm_position_km * 1e3 / units.length_m
    V = np.asarray(state.V, float) + draws.cm_velocity_mps / units.velocity_mps
    return InitialState(R=R, V=V, r=r, v=v)
