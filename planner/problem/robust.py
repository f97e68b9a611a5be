"""The ``[robust]`` section of problem files, and robust files (a ``[robust]`` table on its own).

A robust plan is one whose tethers stay taut under an uncertainty file's perturbations with a
probability the user names. Keys (``*`` = required)::

    [robust]
    method* = "backoff"             # or "scenarios"
    uncertainty = "default"         # a shipped uncertainty file or a path relative to this file
    max_slack_probability = 0.01    # judged on the upper end of the 95 % Wilson interval
    criterion = "slack"             # or "floor": a sample fails below the problem's own floor
    samples = 200                   # Monte Carlo samples per judgement (default: the uncertainty file's)
    # method = "backoff"
    floor_factor = 2.0              # growth of the floor while no plan passes (> 1)
    max_steps = 8                   # raised floors tried after the nominal one
    floor_max_N = 1.0e-6            # highest floor tried (optional; above bounds.tension_min_N)
    # method = "scenarios"
    scenarios = 8                   # K: the nominal and K - 1 perturbed parameter sets
    selection = "drawn"             # or "worst"
    seed = 1                        # of the drawn scenarios (default: the uncertainty file's)

``criterion = "slack"`` counts a sample that reaches a tension <= 0 (as ``tetherplan montecarlo``
reports it); ``"floor"`` counts a sample whose least tension falls below the problem's own
``bounds.tension_min_N``, for plans whose floor is itself a requirement. The keys of the other
method are refused. A robust file (``tetherplan solve NAME --robust FILE``) holds one ``[robust]``
table and an optional one-line ``description``; it replaces the problem file's section.
"""

from __future__ import annotations

from pathlib import Path

from planner.errors import ProblemFileError
from planner.problem.reader import Table, parse_toml, read_bounded
from planner.problem.spec import RobustSpec

METHODS = ("backoff", "scenarios")
CRITERIA = ("slack", "floor")
SELECTIONS = ("drawn", "worst")
BACKOFF_KEYS = ("floor_factor", "max_steps", "floor_max_N")
SCENARIO_KEYS = ("scenarios", "selection", "seed")
MAX_STEPS = 64
MAX_SCENARIOS = 64


def _uncertainty(t: Table, source: str) -> str:
    from planner.problem.uncertainty import SHIPPED_UNCERTAINTY  # uncertainty files: for robust plans only

    name = t.string("uncertainty", default="default") or "default"
    if name in SHIPPED_UNCERTAINTY:
        return name
    base = Path(source).parent if source and not source.startswith("<") else Path.cwd()
    path = Path(name) if Path(name).is_absolute() else base / name
    if not path.is_file():
        known = ", ".join(SHIPPED_UNCERTAINTY)
        raise t.error("uncertainty", f"expected a shipped uncertainty file ({known}) or an uncertainty file "
                                     f"relative to {base}, got {name[:60]!r} (no such file)")
    return str(path.resolve())


def _refuse(t: Table, keys: tuple[str, ...], method: str) -> None:
    for key in keys:
        if t.has(key):
            raise t.error(key, f'needs method = "{method}"')


def robust_section(t: Table | None, source: str) -> RobustSpec | None:
    """``[robust]``: the robust method and its settings (see the module docstring); ``None`` if absent."""
    if t is None:
        return None
    method = t.choice("method", METHODS)
    if method is None:
        raise t.error("method", f"missing required key (one of {', '.join(METHODS)})")
    uncertainty = _uncertainty(t, source)
    p_max = t.number("max_slack_probability", default=0.01, check=lambda x: 0.0 < x < 1.0,
                     what="a probability in (0, 1)")
    criterion = t.choice("criterion", CRITERIA, "slack") or "slack"
    from planner.problem.uncertainty import MAX_SAMPLES

    samples = t.integer("samples", 1, MAX_SAMPLES, 0) or None
    factor, steps, floor_max = 2.0, 8, None
    count, selection, seed = 8, "drawn", None
    if method == "backoff":
        _refuse(t, SCENARIO_KEYS, "scenarios")
        factor = t.number("floor_factor", default=2.0, check=lambda x: 1.0 < x <= 1e3,
                          what="a factor in (1, 1000]") or 2.0
        steps = t.integer("max_steps", 0, MAX_STEPS, 8)
        floor_max = t.number("floor_max_N", "N", check=lambda x: x > 0.0, what="a positive number")
    else:
        _refuse(t, BACKOFF_KEYS, "backoff")
        count = t.integer("scenarios", 1, MAX_SCENARIOS, 8)
        selection = t.choice("selection", SELECTIONS, "drawn") or "drawn"
        seed = t.integer("seed", 0, 2**63 - 1, 0) if t.has("seed") else None
    t.finish()
    assert p_max is not None
    return RobustSpec(method=method, uncertainty=uncertainty, max_slack_probability=float(p_max),
                      criterion=criterion, samples=samples, floor_factor=float(factor), max_steps=steps,
                      floor_max_N=None if floor_max is None else float(floor_max), scenarios=count,
                      selection=selection, seed=seed, source=source)


def check_robust(spec: RobustSpec | None, tension_min_N: float, source: str) -> None:
    """The section against the problem's bounds: backoff raises a positive floor, up to ``floor_max_N``."""
    if spec is None:
        return
    if spec.criterion == "floor" and tension_min_N <= 0.0:
        raise ProblemFileError(source, "robust.criterion",
                               'criterion = "floor" needs bounds.tension_min_N > 0')
    if spec.method != "backoff":
        return
    if tension_min_N <= 0.0:
        raise ProblemFileError(source, "robust.method", "backoff raises the tension floor: it needs "
                                                        "bounds.tension_min_N > 0")
    if spec.floor_max_N is not None and spec.floor_max_N <= tension_min_N:
        raise ProblemFileError(source, "robust.floor_max_N",
                               f"expected a floor above bounds.tension_min_N = {tension_min_N:g} N, "
                               f"got {spec.floor_max_N:g}")


def parse_robust(text: str, source: str) -> RobustSpec:
    """Parse a robust file: a ``[robust]`` table and an optional one-line ``description``."""
    top = Table(parse_toml(text, source, "robust file"), source)
    top.string("description")
    table = top.table("robust", required=True)
    top.finish()
    spec = robust_section(table, source)
    assert spec is not None
    return spec


def load_robust(path: str) -> RobustSpec:
    """Read and validate a robust file (a one-line :class:`~planner.errors.ProblemFileError` otherwise)."""
    return parse_robust(read_bounded(path, path, "robust file"), path)
