"""The ``[model]`` section of problem files, and model files (a ``[model]`` section on its own).

Keys (every one optional; the defaults are the planning model: Hill's problem, circular orbit, no
solar pressure, rigid tethers)::

    [model]
    gravity = "hill"            # or "cr3bp": the exact restricted problem of the Sun and the primary
    primary = "earth"           # or "earth-moon" (the Earth-Moon barycentre; cr3bp only)
    eccentricity = 0.0          # the primary's orbit, in [0, 0.1)
    true_anomaly_deg = 0.0      # the primary's true anomaly at t = 0 (0: perihelion)
    srp = false                 # solar radiation pressure on Sun-facing flat plates
    area_m2 = 1.0               # Sun-facing area, one per satellite or one for all (srp)
    reflectivity = 1.3          # coefficient Cr in [1, 2] (1 absorbs, 2 mirrors), per satellite or one
    tether_diameter_m = 0.0     # tether SRP (0: none)
    tether_reflectivity = 1.0   # Cr of the tethers
    tethers = "rigid"           # or "unilateral" (replays only): slack tethers fly free
    restitution = 0.0           # impact law of a re-tautening tether, in [0, 1]

A model file may also hold a one-line ``description``; nothing else. The shipped model files are
in ``problems/models/`` (:data:`SHIPPED_MODELS`).
"""

from __future__ import annotations

from pathlib import Path
from typing import cast

from planner.errors import InputError, ProblemFileError
from planner.physics.forces import GRAVITY_MODELS, PRIMARY_GM_M3PS2
from planner.problem.catalog import packaged_file, safe_name
from planner.problem.reader import Table, parse_toml, read_text
from planner.problem.spec import ModelSpec, TetherModel

SHIPPED_MODELS = ("planning", "srp", "eccentric", "full")
"""Model files shipped in ``problems/models/`` (usable by name)."""

TETHER_MODELS = ("rigid", "unilateral")


def model_section(t: Table | None, n_satellites: int, name: str = "problem") -> ModelSpec:
    """``[model]``: the forces and tether law (see the module docstring)."""
    if t is None:
        return ModelSpec()
    gravity = t.choice("gravity", GRAVITY_MODELS, "hill")
    primary = t.choice("primary", tuple(PRIMARY_GM_M3PS2), "earth")
    assert gravity is not None and primary is not None
    if primary != "earth" and gravity != "cr3bp":
        raise t.error("primary", 'a primary other than the Earth needs gravity = "cr3bp"')
    ecc = t.number("eccentricity", default=0.0, check=lambda x: 0.0 <= x < 0.1, what="a number in [0, 0.1)")
    nu = t.number("true_anomaly_deg", "deg", default=0.0, check=lambda x: -360.0 <= x <= 360.0,
                  what="an angle in [-360, 360]")
    srp = t.boolean("srp", False)
    area: tuple[float, ...] = ()
    refl: tuple[float, ...] = ()
    diameter, tether_cr = 0.0, 1.0
    if srp:
        area = t.numbers("area_m2", n_satellites, "m^2", required=True, check=lambda x: 0.0 <= x <= 1e4,
                         what="an area in [0, 1e4]") or ()
        refl = t.numbers("reflectivity", n_satellites, required=False, check=lambda x: 1.0 <= x <= 2.0,
                         what="a coefficient Cr in [1, 2]") or (1.0,) * n_satellites
        diameter = t.number("tether_diameter_m", "m", default=0.0, check=lambda x: 0.0 <= x <= 0.1,
                            what="a diameter in [0, 0.1]") or 0.0
        tether_cr = t.number("tether_reflectivity", default=1.0, check=lambda x: 1.0 <= x <= 2.0,
                             what="a coefficient Cr in [1, 2]") or 1.0
    else:
        for key in ("area_m2", "reflectivity", "tether_diameter_m", "tether_reflectivity"):
            if t.has(key):
                raise t.error(key, "needs srp = true")
    tethers = t.choice("tethers", TETHER_MODELS, "rigid")
    restitution = t.number("restitution", default=0.0, check=lambda x: 0.0 <= x <= 1.0,
                           what="a coefficient in [0, 1]")
    if t.has("restitution") and tethers != "unilateral":
        raise t.error("restitution", 'needs tethers = "unilateral"')
    t.finish()
    assert ecc is not None and nu is not None and restitution is not None
    return ModelSpec(gravity=gravity, primary=primary, eccentricity=ecc, true_anomaly_deg=nu, srp=srp,
                     area_m2=tuple(area), reflectivity=tuple(refl), tether_diameter_m=diameter,
                     tether_reflectivity=tether_cr, tethers=cast(TetherModel, tethers),
                     restitution=restitution, name=name)


def parse_model(text: str, source: str, n_satellites: int, name: str) -> ModelSpec:
    """Parse a model file: a ``[model]`` table and an optional one-line ``description``."""
    top = Table(parse_toml(text, source, "model file"), source)
    top.string("description")
    table = top.table("model", required=True)
    top.finish()
    return model_section(table, n_satellites, name)


def model_of_plan(summary: dict[str, object], n_satellites: int) -> ModelSpec:
    """The model a plan was made in, from its ``summary.json`` (``parameters.model``; absent: planning)."""
    params = summary.get("parameters")
    record = params.get("model") if isinstance(params, dict) else None
    if record is None:
        return ModelSpec()
    if not isinstance(record, dict):
        raise ProblemFileError("summary.json", "parameters.model", "expected a table of model settings")
    return model_section(Table(dict(record), "summary.json", "parameters.model"), n_satellites, "plan")


def check_plannable(model: ModelSpec, source: str) -> None:
    """A plan is made with rigid tethers: refuse ``tethers = "unilateral"`` in a problem file."""
    if model.tethers != "rigid":
        raise ProblemFileError(source, "model.tethers",
                               'plans are made with rigid tethers; "unilateral" is for tetherplan replay')


def load_model(name_or_path: str, n_satellites: int) -> ModelSpec:
    """Load a model file: a shipped model by name (:data:`~planner.problem.SHIPPED_MODELS`)
    or a path.

    ``n_satellites`` broadcasts and checks the per-satellite solar-pressure values.
    """
    if name_or_path in SHIPPED_MODELS:
        resource = packaged_file(f"models/{name_or_path}")
        if resource is None:
            raise InputError(f"the shipped model {name_or_path!r} is missing from the installation")
        shown = str(resource)
        return parse_model(read_text(resource, shown), shown, n_satellites, name_or_path)
    path = Path(name_or_path)
    if not path.is_file():
        known = ", ".join(SHIPPED_MODELS)
        raise InputError(f"{name_or_path[:60]!r} is neither a model file nor a shipped model ({known})")
    text = read_text(path, name_or_path)
    return parse_model(text, name_or_path, n_satellites, safe_name(path.name))
