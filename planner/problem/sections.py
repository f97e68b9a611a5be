"""Builders that turn each table of a problem file into its frozen dataclass.

Each builder reads one :class:`~planner.problem.reader.Table`, checks every
value where it is read, and rejects unknown keys. Cross-table checks (boundary
conditions inside the bounds, the triangle inequality) are in :func:`check_consistency`.
The schema itself is documented in :mod:`planner.problem.files`.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable

from planner.errors import ProblemFileError
from planner.physics.constants import SECONDS_PER_DAY, Units
from planner.physics.formation import TetherGraph
from planner.problem import ranges as R
from planner.problem import solver_options
from planner.problem.reader import Table, show, type_name
from planner.problem.spec import (
    BoundsSpec,
    FinalSpec,
    FormationSpec,
    GuessSpec,
    HorizonSpec,
    MeshSpec,
    ObjectiveSpec,
    OrbitSpec,
    ScalesSpec,
    SolverSpec,
    tilt_azimuth_normal,
)

PeriodLookup = Callable[[OrbitSpec, Units], float]
"""Returns the period in seconds of a reference orbit (raises ProblemFileError)."""

ORBIT_FAMILIES = ("l2", "lyapunov", "halo", "vertical")
ORBIT_PARAMETERS = ("ax_km", "az_km", "jacobi")
_OPTION_NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_]{0,63}$")


_in = R.checker


def _positive(x: float) -> bool:
    return x > 0.0


def units_section(t: Table | None) -> Units:
    """``[units]``: the gravitational parameter of the small primary."""
    if t is None:
        return Units()
    mu = t.number("mu_E_m3ps2", "m^3/s^2", required=True, **_in(R.MU_M3PS2))
    t.finish()
    assert mu is not None
    return Units(mu_m3ps2=mu)


def _tethers(t: Table, n_sat: int) -> tuple[tuple[int, int], ...]:
    value = t.raw("tethers")
    if value is None:
        if n_sat != 3:
            raise t.error("tethers", "missing required key (the default triangle needs exactly 3 satellites)")
        return ((1, 2), (2, 0), (0, 1))
    ok = isinstance(value, list) and value and all(
        isinstance(p, list) and len(p) == 2
        and all(isinstance(i, int) and not isinstance(i, bool) and 1 <= i <= n_sat for i in p)
        for p in value)
    if not ok:
        raise t.error("tethers", f"expected an array of [a, b] pairs of satellite numbers 1..{n_sat}, "
                                 f"got {show(value)}")
    edges = tuple((p[0] - 1, p[1] - 1) for p in value)
    try:
        TetherGraph(n_sat, edges)
    except ValueError as exc:
        raise t.error("tethers", f"expected distinct pairs of distinct satellites ({exc})") from None
    reached, frontier = {0}, [0]
    while frontier:
        i = frontier.pop()
        for a, b in edges:
            for j in ((b,) if a == i else (a,) if b == i else ()):
                if j not in reached:
                    reached.add(j)
                    frontier.append(j)
    if len(reached) < n_sat:
        loose = min(set(range(n_sat)) - reached) + 1
        raise t.error("tethers", f"expected a connected formation; satellite {loose} is not tethered to "
                                 "satellite 1")
    return edges


def _normal(t: Table) -> tuple[float, float, float]:
    if t.has("normal"):
        for other in ("normal_tilt_deg", "normal_azimuth_deg"):
            if t.has(other):
                raise t.error(other, "give either normal or normal_tilt_deg/normal_azimuth_deg, not both")
        vec = t.numbers("normal", 3, scalar_ok=False)
        assert vec is not None
        big = max(abs(x) for x in vec)  # scaled first: neither 1e300 nor subnormal components over/underflow
        if big == 0.0:
            raise t.error("normal", "expected a non-zero vector [x, y, z]")
        unit = [x / big for x in vec]
        norm = math.sqrt(sum(x * x for x in unit))
        return (unit[0] / norm, unit[1] / norm, unit[2] / norm)
    tilt = t.number("normal_tilt_deg", "deg", default=0.0, check=lambda x: 0.0 <= x <= 180.0,
                    what="an angle in [0, 180]")
    azimuth = t.number("normal_azimuth_deg", "deg", default=0.0, **_in(R.ANGLE_DEG))
    assert tilt is not None and azimuth is not None
    return tilt_azimuth_normal(tilt, azimuth)


def formation_section(t: Table, units: Units) -> FormationSpec:
    """``[formation]``: masses, tether graph, initial lengths, rates, spin and orientation."""
    masses = t.numbers("masses_kg", None, "kg", required=True, **_in(R.MASS_KG),
                       scalar_ok=False)
    assert masses is not None
    if len(masses) < 2:
        raise t.error("masses_kg", "expected at least two satellites")
    edges = _tethers(t, len(masses))
    n_teth = len(edges)
    lengths = t.numbers("initial_lengths_m", n_teth, "m", required=True,
                        **_in(R.LENGTH_M))
    rates = t.numbers("initial_rates_mps", n_teth, "m/s", **_in(R.RATE_MPS.signed())) or (0.0,) * n_teth
    spin = t.quantity("spin_rate", {"n": units.n_radps, "radps": 1.0}, required=True)
    assert spin is not None and lengths is not None
    if not R.SPIN_RADPS(abs(spin[1])):
        raise t.error(f"spin_rate_{spin[0]}", f"expected a spin rate of magnitude {R.SPIN_RADPS.what} "
                                              f"rad/s, got {spin[1]:.3g} rad/s")
    normal = _normal(t)
    phase = t.number("phase_deg", "deg", default=0.0, **_in(R.ANGLE_DEG))
    assert phase is not None
    t.finish()
    return FormationSpec(masses_kg=masses, tethers=edges, initial_lengths_m=lengths, initial_rates_mps=rates,
                         spin_rate_radps=spin[1], normal=normal, phase_rad=math.radians(phase))


def orbit_section(t: Table | None) -> OrbitSpec:
    """``[orbit]``: the reference orbit family and its one parameter."""
    if t is None:
        return OrbitSpec()
    family = t.choice("family", ORBIT_FAMILIES, default="l2")
    given = [p for p in ORBIT_PARAMETERS if t.has(p)]
    if family == "l2":
        for key in (*given, "branch", "start_phase"):
            if t.has(key):
                raise t.error(key, "not used with family 'l2' (the CM sits at L2); remove it")
        t.finish()
        return OrbitSpec()
    if len(given) > 1:
        raise t.error(given[1], f"give only one of {', '.join(ORBIT_PARAMETERS)}")
    if not given:
        raise t.error("az_km" if family != "lyapunov" else "ax_km",
                      f"missing: family '{family}' needs exactly one of {', '.join(ORBIT_PARAMETERS)}")
    parameter = given[0]
    if family == "lyapunov" and parameter == "az_km":
        raise t.error("az_km", "a planar Lyapunov orbit has no z-amplitude; give ax_km or jacobi")
    if parameter == "jacobi":
        value = t.number("jacobi", required=True, **_in(R.JACOBI))
    else:
        value = t.number(parameter, "km", required=True, **_in(R.AMPLITUDE_KM))
    if family != "halo" and t.has("branch"):
        raise t.error("branch", "only the halo family has a northern/southern branch; remove it")
    branch = t.choice("branch", ("northern", "southern"), default="northern")
    phase = t.number("start_phase", default=0.0, check=lambda x: 0.0 <= x < 1.0,
                     what="a fraction of a period in [0, 1)")
    t.finish()
    return OrbitSpec(family=family, parameter=parameter, value=value, branch=branch,  # type: ignore[arg-type]
                     start_phase=phase)  # type: ignore[arg-type]


MAX_DURATION_S = 20 * 365.256363 * 86400.0
"""Longest maneuver a problem file may ask for (20 sidereal years, ~126 Hill time units)."""


def _duration_factors(units: Units) -> dict[str, float]:
    return {"days": SECONDS_PER_DAY, "s": 1.0, "hill": units.time_s}


def horizon_section(t: Table, units: Units, orbit: OrbitSpec, period_s: PeriodLookup) -> HorizonSpec:
    """``[horizon]``: duration (or its guess and bounds with a free final time)."""
    factors = {**_duration_factors(units), "periods": math.nan}
    unit, duration = t.quantity("duration", factors, required=True, check=_positive,
                                what="a positive duration") or ("", 0.0)
    periods = None
    if unit == "periods":
        if orbit.family == "l2":
            raise t.error("duration_periods", "needs a periodic reference orbit ([orbit] family is 'l2')")
        periods = duration
        duration = periods * period_s(orbit, units)
    free = t.boolean("free_final_time")
    if duration > MAX_DURATION_S:
        raise t.error(f"duration_{unit}", f"at most {MAX_DURATION_S / 86400.0:.0f} days (20 years)")
    if duration < R.DURATION_S.low:
        raise t.error(f"duration_{unit}", f"at least {R.DURATION_S.low:g} s")
    lo = t.quantity("duration_min", _duration_factors(units), check=_positive, what="a positive duration")
    hi = t.quantity("duration_max", _duration_factors(units), check=_positive, what="a positive duration")
    if not free:
        for name, q in (("duration_min", lo), ("duration_max", hi)):
            if q is not None:
                raise t.error(f"{name}_{q[0]}", "only allowed with free_final_time = true")
    for name, q in (("duration_min", lo), ("duration_max", hi)):
        if q is not None and not R.DURATION_S(q[1]):
            raise t.error(f"{name}_{q[0]}",
                          f"expected a duration in [1 s, {MAX_DURATION_S / 86400.0:.0f} days]")
    if lo is not None and hi is not None and lo[1] > hi[1]:
        raise t.error(f"duration_min_{lo[0]}", f"must not exceed duration_max_{hi[0]}")
    if (lo is not None and duration < lo[1]) or (hi is not None and duration > hi[1]):
        raise t.error(f"duration_{unit}", "the duration (initial guess) must lie within "
                                          "[duration_min, duration_max]")
    t.finish()
    return HorizonSpec(duration_s=duration, free_final_time=free, duration_min_s=lo[1] if lo else None,
                       duration_max_s=hi[1] if hi else None, duration_periods=periods)


def bounds_section(t: Table, n_teth: int) -> BoundsSpec:
    """``[bounds]``: tension, length, reel-rate and thrust limits."""
    t_min = t.number("tension_min_N", "N", required=True, **_in(R.TENSION_N))
    t_max = t.number("tension_max_N", "N", **_in(R.TENSION_N))
    assert t_min is not None
    if t_max is not None and t_max <= t_min:
        raise t.error("tension_max_N", f"must exceed tension_min_N = {t_min:g} N")
    l_min = t.numbers("length_min_m", n_teth, "m", required=True, **_in(R.LENGTH_M))
    l_max = t.numbers("length_max_m", n_teth, "m", required=True, **_in(R.LENGTH_M))
    assert l_min is not None and l_max is not None
    for k, (lo, hi) in enumerate(zip(l_min, l_max, strict=True)):
        if lo > hi:
            raise t.error("length_min_m", f"tether {k + 1}: {lo:g} m exceeds length_max_m {hi:g} m")
    margin = t.number("triangle_margin", default=0.0, check=lambda x: 0.0 <= x < 1.0,
                      what="a relative margin in [0, 1)")
    sk = t.boolean("station_keeping")
    usk_max = t.number("usk_max_mps2", "m/s^2", **_in(R.USK_MPS2))
    if usk_max is not None and not sk:
        raise t.error("usk_max_mps2", "only allowed with station_keeping = true")
    spec = BoundsSpec(tension_min_N=t_min, length_min_m=l_min, length_max_m=l_max, tension_max_N=t_max,
                      rate_max_mps=t.number("rate_max_mps", "m/s", **_in(R.RATE_MPS)),
                      accel_max_mps2=t.number("accel_max_mps2", "m/s^2", **_in(R.ACCEL_MPS2)),
                      triangle_margin=margin or 0.0, station_keeping=sk, usk_max_mps2=usk_max,
                      cm_box_km=t.number("cm_box_km", "km", **_in(R.CM_BOX_KM)))
    t.finish()
    return spec


def final_section(t: Table | None, n_teth: int) -> FinalSpec:
    """``[final]``: terminal lengths, rates, accelerations, tautness and CM box."""
    if t is None:
        return FinalSpec()
    spec = FinalSpec(lengths_m=t.numbers("lengths_m", n_teth, "m", **_in(R.LENGTH_M)),
                     rates_mps=t.numbers("rates_mps", n_teth, "m/s", **_in(R.RATE_MPS.signed())),
                     accels_mps2=t.numbers("accels_mps2", n_teth, "m/s^2", **_in(R.ACCEL_MPS2.signed())),
                     taut_after_stop=t.boolean("taut_after_stop"),
                     cm_box_km=t.number("cm_box_km", "km", **_in(R.CM_BOX_KM)))
    t.finish()
    return spec


def objective_section(t: Table | None) -> ObjectiveSpec:
    """``[objective]``: dimensionless weights of the normalised terms."""
    if t is None:
        return ObjectiveSpec()
    base = ObjectiveSpec()
    weights = {name: t.number(name, default=getattr(base, name), **_in(R.WEIGHT))
               for name in ("libration", "spin_deviation", "station_keeping", "reel_effort", "final_time")}
    t.finish()
    return ObjectiveSpec(**weights)  # type: ignore[arg-type]


def scales_section(t: Table | None, units: Units, formation: FormationSpec) -> ScalesSpec:
    """``[scales]``: reference length, time and station-keeping acceleration."""
    mean_length = sum(formation.initial_lengths_m) / len(formation.initial_lengths_m)
    if t is None:
        return ScalesSpec(length_ref_m=mean_length, time_ref_s=units.time_s)
    length = t.number("length_ref_m", "m", default=mean_length, **_in(R.LENGTH_M))
    if t.has("time_ref") and t.has("time_ref_s"):
        raise t.error("time_ref", "give either time_ref = \"hill\" or time_ref_s, not both")
    t.choice("time_ref", ("hill",))
    time = t.number("time_ref_s", "s", default=units.time_s, **_in(R.TIME_REF_S))
    usk = t.number("usk_ref_mps2", "m/s^2", default=ScalesSpec.usk_ref_mps2, **_in(R.USK_MPS2))
    t.finish()
    assert length is not None and time is not None and usk is not None
    return ScalesSpec(length_ref_m=length, time_ref_s=time, usk_ref_mps2=usk)


MAX_INTERVALS = 5000
"""Most mesh intervals a problem file (or ``solve --intervals``) may ask for."""


def mesh_section(t: Table | None) -> MeshSpec:
    """``[mesh]``: number of Radau intervals and the collocation degree."""
    if t is None:
        return MeshSpec()
    spec = MeshSpec(intervals=t.integer("intervals", 1, MAX_INTERVALS, MeshSpec.intervals),
                    degree=t.integer("degree", 1, 9, MeshSpec.degree),
                    check_points=t.integer("check_points", 0, 8, MeshSpec.check_points),
                    hull_checks=t.boolean("hull_checks", MeshSpec.hull_checks),
                    tension_margin=t.boolean("tension_margin", MeshSpec.tension_margin))
    t.finish()
    return spec


def guess_section(t: Table | None) -> GuessSpec:
    """``[guess]``: the reel law simulated for the initial guess."""
    if t is None:
        return GuessSpec()
    law = t.choice("law", ("cosine", "constant", "exponential"), default="cosine")
    t.finish()
    return GuessSpec(law=law)  # type: ignore[arg-type]


def solver_section(t: Table | None) -> SolverSpec:
    """``[solver]``: backend and ``[solver.options]`` passed to it as data."""
    if t is None:
        return SolverSpec()
    backend = t.choice("backend", ("ipopt", "fatrop"), default="ipopt")
    codegen = t.boolean("codegen", False)
    opts = t.table("options")
    options: list[tuple[str, str | int | float]] = []
    if opts is not None:
        for name, value in opts.data.items():
            if not _OPTION_NAME.match(name):
                raise opts.error(name, "expected an option name of letters, digits and underscores")
            if isinstance(value, bool) or not isinstance(value, str | int | float):
                raise opts.error(name, f"expected a string, integer or float, got {type_name(value)}")
            if isinstance(value, float) and not math.isfinite(value):
                raise opts.error(name, f"expected a finite number, got {show(value)}")
            refused = solver_options.check_option(backend or "ipopt", name, value)
            if refused is not None:
                raise opts.error(name, refused)
            opts.used.add(name)
            options.append((name, value))
    t.finish()
    return SolverSpec(backend=backend, options=tuple(options), codegen=codegen)  # type: ignore[arg-type]


def _triangle_ok(lengths: tuple[float, ...], margin: float) -> str | None:
    for k in range(3):
        others = sum(lengths) - lengths[k]
        if others < (1.0 + margin) * lengths[k] or others <= lengths[k]:
            return (f"sides {', '.join(f'{x:g}' for x in lengths)} m violate the triangle inequality "
                    f"with margin {margin:g} (needs sum of two sides >= {1.0 + margin:g} x the third, "
                    "and a non-collinear triangle)")
    return None


def _within(path: str, key: str, values: tuple[float, ...], lo: tuple[float, ...],
            hi: tuple[float, ...], unit: str) -> None:
    for k, (x, a, b) in enumerate(zip(values, lo, hi, strict=True)):
        if not a <= x <= b:
            raise ProblemFileError(path, key, f"tether {k + 1}: {x:g} {unit} is outside the bounds "
                                              f"[{a:g}, {b:g}] {unit}")


def check_consistency(path: str, formation: FormationSpec, bounds: BoundsSpec, final: FinalSpec) -> None:
    """Boundary conditions inside the bounds and the triangle inequality with its margin."""
    lo, hi = bounds.length_min_m, bounds.length_max_m
    _within(path, "formation.initial_lengths_m", formation.initial_lengths_m, lo, hi, "m")
    if final.lengths_m is not None:
        _within(path, "final.lengths_m", final.lengths_m, lo, hi, "m")
    for key, values, limit, limit_key, unit in (
            ("formation.initial_rates_mps", formation.initial_rates_mps, bounds.rate_max_mps,
             "bounds.rate_max_mps", "m/s"),
            ("final.rates_mps", final.rates_mps, bounds.rate_max_mps, "bounds.rate_max_mps", "m/s"),
            ("final.accels_mps2", final.accels_mps2, bounds.accel_max_mps2,
             "bounds.accel_max_mps2", "m/s^2")):
        for k, x in enumerate(values or ()):
            if limit is not None and abs(x) > limit:
                raise ProblemFileError(path, key, f"tether {k + 1}: |{x:g}| {unit} exceeds {limit_key} = "
                                                  f"{limit:g} {unit}")
    if formation.graph().is_triangle():
        for key, lengths in (("formation.initial_lengths_m", formation.initial_lengths_m),
                             ("final.lengths_m", final.lengths_m)):
            if lengths is not None:
                problem = _triangle_ok(lengths, bounds.triangle_margin)
                if problem:
                    raise ProblemFileError(path, key, problem)
