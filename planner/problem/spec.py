"""Problem specification: frozen dataclasses for a named maneuver.

Everything here is in SI or named units, exactly as a problem file states it; the
transcription converts to Hill units and scales. :mod:`planner.problem.files`
parses and validates TOML files into these classes; nothing else constructs them from
user data. Tether and satellite indices are 0-based here (files use 1-based numbers).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from planner.physics.constants import DEFAULT_UNITS, Units
from planner.physics.forces import ForceModel, SolarPressure
from planner.physics.formation import Formation, TetherGraph

OrbitFamily = Literal["l2", "lyapunov", "halo", "vertical"]
OrbitParameter = Literal["ax_km", "az_km", "jacobi"]
ReelLaw = Literal["cosine", "constant", "exponential"]
SolverOption = str | int | float


@dataclass(frozen=True)
class FormationSpec:
    """Satellites, tethers and the initial spinning configuration.

    ``normal`` is the unit normal of the initial formation plane in Hill axes; the
    satellites run counter-clockwise about it and satellite 1 lies at ``phase_rad`` from
    the plane's reference axis (+x projected on the plane). ``spin_rate_radps`` is the
    inertial spin rate about ``normal``.
    """

    masses_kg: tuple[float, ...]
    tethers: tuple[tuple[int, int], ...]
    initial_lengths_m: tuple[float, ...]
    initial_rates_mps: tuple[float, ...]
    spin_rate_radps: float
    normal: tuple[float, float, float] = (0.0, 0.0, 1.0)
    phase_rad: float = 0.0

    def graph(self) -> TetherGraph:
        """The tether graph."""
        return TetherGraph(len(self.masses_kg), self.tethers)

    def formation(self, units: Units = DEFAULT_UNITS, forces: ForceModel | None = None) -> Formation:
        """The physics-layer formation (masses, graph, units; the planning model's forces by default)."""
        return Formation(self.masses_kg, self.graph(), units, forces if forces is not None else ForceModel())


TetherModel = Literal["rigid", "unilateral"]


@dataclass(frozen=True)
class ModelSpec:
    """The physical model a plan is made or judged in (``[model]``); the default is the planning model.

    ``gravity``, ``primary``, ``eccentricity``, ``true_anomaly_deg`` and the solar-pressure fields
    select the forces of :class:`~planner.physics.forces.ForceModel`; ``area_m2`` and
    ``reflectivity`` hold one value per satellite. ``tethers = "unilateral"`` (with the impact
    law's ``restitution``) lets tethers go slack; it is for replays only, a plan is made with
    rigid tethers (it keeps every tension above its floor).
    """

    gravity: str = "hill"
    primary: str = "earth"
    eccentricity: float = 0.0
    true_anomaly_deg: float = 0.0
    srp: bool = False
    area_m2: tuple[float, ...] = ()
    reflectivity: tuple[float, ...] = ()
    tether_diameter_m: float = 0.0
    tether_reflectivity: float = 1.0
    tethers: TetherModel = "rigid"
    restitution: float = 0.0
    name: str = "planning"

    def forces(self) -> ForceModel:
        """The force model of these settings."""
        srp = (SolarPressure(self.area_m2, self.reflectivity, self.tether_diameter_m,
                             self.tether_reflectivity)
               if self.srp else None)
        return ForceModel(gravity=self.gravity, primary=self.primary, eccentricity=self.eccentricity,
                          true_anomaly_deg=self.true_anomaly_deg, srp=srp)

    @property
    def is_planning_model(self) -> bool:
        """Hill's problem, circular orbit, no solar pressure, rigid tethers."""
        return self.forces().is_planning_model and self.tethers == "rigid"

    def as_dict(self) -> dict[str, object]:
        """The settings in the keys of a ``[model]`` section (for exports)."""
        out: dict[str, object] = {"gravity": self.gravity, "primary": self.primary,
                                  "eccentricity": self.eccentricity,
                                  "true_anomaly_deg": self.true_anomaly_deg,
                                  "srp": self.srp, "tethers": self.tethers}
        if self.tethers == "unilateral":
            out["restitution"] = self.restitution
        if self.srp:
            out.update(area_m2=list(self.area_m2), reflectivity=list(self.reflectivity),
                       tether_diameter_m=self.tether_diameter_m, tether_reflectivity=self.tether_reflectivity)
        return out


@dataclass(frozen=True)
class OrbitSpec:
    """Reference orbit of the CM: a periodic-orbit family and one parameter, or L2 itself.

    The CM starts on the orbit's state at ``start_phase`` (fraction of a period after the
    ``y = 0`` crossing with ``x > 0`` stored as the orbit's initial state).
    """

    family: OrbitFamily = "l2"
    parameter: OrbitParameter | None = None
    value: float | None = None
    branch: Literal["northern", "southern"] = "northern"
    start_phase: float = 0.0


@dataclass(frozen=True)
class HorizonSpec:
    """Maneuver duration; with ``free_final_time`` the duration is a decision variable.

    ``duration_s`` is always resolved (with a free final time it is the initial guess).
    ``duration_periods`` records a duration that the file gave in periods of the
    reference orbit (``duration_s`` is then that many periods).
    """

    duration_s: float
    free_final_time: bool = False
    duration_min_s: float | None = None
    duration_max_s: float | None = None
    duration_periods: float | None = None


@dataclass(frozen=True)
class BoundsSpec:
    """Path bounds. ``None`` means unbounded. Per-tether tuples follow the tether order.

    ``triangle_margin`` (triangles only) requires ``l_i + l_j >= (1 + triangle_margin) l_k``
    for every side ``k``; ``cm_box_km`` is the half-width of a box (along each Hill-frame
    axis) about the reference orbit that the CM must stay in.
    """

    tension_min_N: float
    length_min_m: tuple[float, ...]
    length_max_m: tuple[float, ...]
    tension_max_N: float | None = None
    rate_max_mps: float | None = None
    accel_max_mps2: float | None = None
    triangle_margin: float = 0.0
    station_keeping: bool = False
    usk_max_mps2: float | None = None
    cm_box_km: float | None = None


@dataclass(frozen=True)
class FinalSpec:
    """Terminal conditions. ``None`` leaves a quantity free.

    ``taut_after_stop`` requires the final configuration, spinning rigidly with the reels
    stopped, to keep every tether above the tension floor at every orientation of the
    spin about its normal (the rigid-spin tensions of :mod:`planner.physics.rigid_spin`).
    """

    lengths_m: tuple[float, ...] | None = None
    rates_mps: tuple[float, ...] | None = None
    accels_mps2: tuple[float, ...] | None = None
    taut_after_stop: bool = False
    cm_box_km: float | None = None


@dataclass(frozen=True)
class ObjectiveSpec:
    """Dimensionless weights of the normalised objective terms.

    ``J = int_0^tau_f [w_lib sin^2(alpha) + w_spin ((W - W_0)/W_0)^2
    + w_sk |u_sk / u_ref|^2 + w_reel sum_k (lddot_k / a_ref)^2] dtau + w_t tau_f`` with
    ``tau = t / t_ref`` and ``a_ref = l_ref / t_ref^2`` (see :class:`ScalesSpec`).
    """

    libration: float = 1.0
    spin_deviation: float = 0.0
    station_keeping: float = 0.0
    reel_effort: float = 0.0
    final_time: float = 0.0


@dataclass(frozen=True)
class ScalesSpec:
    """Reference magnitudes that normalise the objective and scale the NLP.

    ``time_ref_s`` defaults to the Hill time unit ``1/n`` and ``length_ref_m`` to the mean
    initial tether length (resolved by the loader).
    """

    length_ref_m: float
    time_ref_s: float
    usk_ref_mps2: float = 1.0e-12


@dataclass(frozen=True)
class MeshSpec:
    """Collocation mesh: ``intervals`` uniform Radau intervals of ``degree``.

    ``check_points`` is the number of points in each gap between collocation nodes (plus the
    interval start) where the tension and reel limits are also enforced; 0 enforces them at
    the collocation points only. ``hull_checks`` also bounds the tensions and reel
    accelerations at the interior Bernstein coefficients of each interval's control
    polynomial (:func:`planner.transcription.radau.control_hull_matrix`), which bounds the
    reel acceleration everywhere in the interval and the tension to second order in the state
    change across it. ``tension_margin`` tightens the tension limits at the nodes and check
    points by the estimated gap between the collocation's tensions and a true trajectory's on
    this mesh (:mod:`planner.transcription.margins`).
    """

    intervals: int = 40
    degree: int = 3
    check_points: int = 1
    hull_checks: bool = False
    tension_margin: bool = True


@dataclass(frozen=True)
class GuessSpec:
    """Initial-guess reel law, simulated forward to a dynamically consistent guess."""

    law: ReelLaw = "cosine"


@dataclass(frozen=True)
class SolverSpec:
    """Solver choice and its options as data (IPOPT option names and values)."""

    backend: Literal["ipopt", "fatrop"] = "ipopt"
    options: tuple[tuple[str, SolverOption], ...] = ()
    codegen: bool = False
    """Compile the per-interval derivative functions to C (:mod:`planner.transcription.codegen`):
    bench-planar-deploy at 40 intervals solves in 0.45-0.5 s instead of 0.65 s, after a
    one-off compile of ~10 s per interval layout, cached on disk."""

    def options_dict(self) -> dict[str, SolverOption]:
        """The options as a dictionary, for the solver call."""
        return dict(self.options)


@dataclass(frozen=True)
class RobustSpec:
    """A validated ``[robust]`` section (:mod:`planner.problem.robust`); ``uncertainty`` is resolved:
    a shipped name, or a path made absolute against the file that named it."""

    method: str
    uncertainty: str = "default"
    max_slack_probability: float = 0.01
    criterion: str = "slack"
    samples: int | None = None
    floor_factor: float = 2.0
    max_steps: int = 8
    floor_max_N: float | None = None
    scenarios: int = 8
    selection: str = "drawn"
    seed: int | None = None
    source: str = "<string>"

    def as_dict(self) -> dict[str, object]:
        """The settings as ``summary.json`` records them."""
        out: dict[str, object] = {"method": self.method, "uncertainty": self.uncertainty,
                                  "max_slack_probability": self.max_slack_probability,
                                  "criterion": self.criterion, "samples": self.samples}
        if self.method == "backoff":
            out.update(floor_factor=self.floor_factor, max_steps=self.max_steps, floor_max_N=self.floor_max_N)
        else:
            out.update(scenarios=self.scenarios, selection=self.selection, seed=self.seed)
        return out


@dataclass(frozen=True)
class Problem:
    """A complete named maneuver."""

    name: str
    description: str
    formation: FormationSpec
    horizon: HorizonSpec
    bounds: BoundsSpec
    scales: ScalesSpec
    orbit: OrbitSpec = field(default_factory=OrbitSpec)
    final: FinalSpec = field(default_factory=FinalSpec)
    objective: ObjectiveSpec = field(default_factory=ObjectiveSpec)
    mesh: MeshSpec = field(default_factory=MeshSpec)
    guess: GuessSpec = field(default_factory=GuessSpec)
    solver: SolverSpec = field(default_factory=SolverSpec)
    units: Units = DEFAULT_UNITS
    source: str = "<memory>"
    model: ModelSpec = field(default_factory=ModelSpec)
    robust: RobustSpec | None = None
    """The ``[robust]`` section (:mod:`planner.problem.robust`), ``None`` when the file has none."""

    @property
    def n_tethers(self) -> int:
        """Number of tethers."""
        return len(self.formation.tethers)

    def formation_model(self) -> Formation:
        """The physics-layer formation with the forces of :attr:`model`."""
        return self.formation.formation(self.units, self.model.forces())


def tilt_azimuth_normal(tilt_deg: float, azimuth_deg: float) -> tuple[float, float, float]:
    """Unit vector tilted ``tilt_deg`` from +z towards the azimuth ``azimuth_deg`` from +x."""
    t, a = math.radians(tilt_deg), math.radians(azimuth_deg)
    v = np.array([math.sin(t) * math.cos(a), math.sin(t) * math.sin(a), math.cos(t)])
    return (float(v[0]), float(v[1]), float(v[2]))
