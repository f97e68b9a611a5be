"""One sweep run: parameters applied to the problem, the CM deviation measured without cancellation."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from planner.problem.spec import tilt_azimuth_normal
from planner.studies.sweep_run import apply_parameters, execute_run, simulate_run
from planner.studies.sweep_spec import RunSpec, SweepSpec, parse_sweep

MakeSpec = Callable[..., SweepSpec]


@pytest.fixture()
def make_spec(tmp_path: Path, write_sweep_base: Callable[..., Path]) -> MakeSpec:
    """``make_spec(params, simulate="")``: a sweep of the 1.5 km base problem in ``tmp_path``."""
    write_sweep_base(tmp_path, final_length_m=1500.0)

    def make(params: str, simulate: str = "") -> SweepSpec:
        text = f'name = "s"\ndescription = "t"\nbase_problem = "base.toml"\n[parameters]\n{params}\n'
        if simulate:
            text += f"[simulate]\n{simulate}\n"
        return parse_sweep(text, "s.toml", tmp_path)

    return make


def test_apply_parameters(make_spec: MakeSpec) -> None:
    spec = make_spec("spin_rate_n = [10.0]")
    run = RunSpec(0, "run-0000", (("spin_rate_n", 10.0), ("initial_length_m", 800.0),
                                  ("final_length_m", 1900.0), ("duration_days", 30.0)))
    p = apply_parameters(spec.problem, run)
    assert p.units.rate_to_hill(p.formation.spin_rate_radps) == pytest.approx(10.0, rel=1e-15)
    assert p.formation.initial_lengths_m == (800.0,) * 3
    assert p.final.lengths_m == (1900.0,) * 3
    assert p.horizon.duration_s == 30.0 * 86400.0
    assert p.formation.normal == pytest.approx(tilt_azimuth_normal(5.0, 0.0))  # untouched
    assert spec.problem.formation.initial_lengths_m == (1000.0,) * 3  # the base is not modified


def test_deviation_equation_matches_direct_difference_at_l2(make_spec: MakeSpec) -> None:
    """At L2 the reference is exact, so the simulator's own ``R - R_L2`` is a valid (if noisy)
    measurement: the deviation equation must agree with it. Measured: 0.13 % apart at rtol
    1e-12, the direct difference being at its round-off floor (6 mm out of 1.5e9 km, i.e.
    4e-15 relative); 1 % allows for that floor."""
    spec = make_spec("spin_rate_n = [16.0]", "reel_rate_mps = 5.0e-5\nrtol = 1e-12")
    m = simulate_run(spec, spec.runs()[0])[0]
    assert m["cm_dev_reference_max_km"] > 1e-7  # a real (mm-scale) coupling-driven drift
    assert m["cm_dev_sim_max_km"] == pytest.approx(m["cm_dev_reference_max_km"], rel=1e-2)


def test_deviation_is_insensitive_to_the_integrator(make_spec: MakeSpec) -> None:
    """Noise floor: the same run at simulator rtol 1e-10 and 1e-12. Measured relative change of
    the stored CM history 1e-10 (6e-13 m absolute); 1e-8 is the bound asserted."""
    spec = make_spec("rtol = [1e-10, 1e-12]", "reel_rate_mps = 5.0e-5")
    a, b = (np.asarray(simulate_run(spec, r)[0]["_cm_dev_m"]) for r in spec.runs())
    scale = np.max(np.linalg.norm(a, axis=1))
    assert np.max(np.linalg.norm(a - b, axis=1)) < 1e-8 * scale


def test_coupling_deviation_scales_as_length_squared(make_spec: MakeSpec) -> None:
    """a_couple is O((l / L_H)^2) (docs/model.md, section 4): twice the (rigid) size, four times the drift.
    Rigid triangles (final = initial) at 16 n; the libration differs slightly between the two
    sizes, so 1 % rather than round-off."""
    spec = make_spec("initial_length_m = [500.0, 1000.0]\nfinal_length_m = [500.0, 1000.0]",
                 "duration_days = 20.0")
    spec = type(spec)(**{**spec.__dict__, "combine": "zip"})
    small, large = (simulate_run(spec, r)[0]["cm_dev_reference_max_km"] for r in spec.runs())
    assert large / small == pytest.approx(4.0, rel=1e-2)


def test_failing_run_is_recorded(make_spec: MakeSpec) -> None:
    spec = make_spec("reel_rate_mps = [1.0e-5]", "horizon_days = 10.0")
    record, solution, traj = execute_run(spec, spec.runs()[0])
    assert record["status"] == "error" and solution is None and traj is None
    assert "InputError" in record["error"] and "horizon_days" in record["error"]
    assert record["metrics"] == {}


def test_first_slack_takes_the_earlier_of_event_and_grid() -> None:
    """A dip below zero and back inside one integrator step has no event root; the grid sees it."""
    from types import SimpleNamespace

    from planner.studies.sweep_run import first_slack_time

    T = np.array([[1.0, 1.0], [1.0, -0.1], [1.0, 1.0], [-1.0, 1.0]])
    t = np.array([0.0, 1.0, 2.0, 3.0])
    assert first_slack_time(SimpleNamespace(first_slack_time=None, T_N=T, t=t)) == 1.0
    assert first_slack_time(SimpleNamespace(first_slack_time=0.5, T_N=T, t=t)) == 0.5
    assert first_slack_time(SimpleNamespace(first_slack_time=None, T_N=np.abs(T), t=t)) is None


def test_a_slack_run_is_measured_up_to_its_slack_time_only(make_spec: MakeSpec) -> None:
    """1 km -> 1.5 km at 6 n: W L^2 conserved leaves 2.67 n < sqrt(10) n (docs/model.md section 6),
    so the run goes slack; after that the simulator carries the tethers as struts. Every metric
    must come from the rows before the slack time (here recomputed from the trajectory itself)."""
    spec = make_spec("spin_rate_n = [6.0]", "reel_rate_mps = 1.0e-4\nhorizon_days = 116.3")
    m, traj = simulate_run(spec, spec.runs()[0])
    assert m["slack"] is True and m["first_slack_days"] is not None
    units = spec.problem.units
    t_slack = units.days_to_hill(m["first_slack_days"])
    before = traj.t <= t_slack
    assert 0 < before.sum() < traj.t.size  # the window goes on after the slack time
    lib, spin = traj.derived.libration_deg, traj.derived.spin_n
    assert m["max_libration_deg"] == pytest.approx(float(np.max(lib[before])), rel=1e-12)
    assert m["spin_min_n"] == pytest.approx(float(np.min(spin[before])), rel=1e-12)
    assert m["min_tension_days"] <= m["first_slack_days"]
    rows = float(np.min(traj.T_N[traj.t < t_slack]))
    assert min(rows, traj.min_tension_N) <= m["min_tension_N"] <= rows
    taut = make_spec("spin_rate_n = [16.0]", "reel_rate_mps = 1.0e-4\nhorizon_days = 60.0")
    mt, _ = simulate_run(taut, taut.runs()[0])
    assert mt["slack"] is False and mt["first_slack_days"] is None
