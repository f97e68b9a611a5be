"""The scenario NLP (:mod:`planner.transcription.scenarios`): layout, sharing and derivatives."""

from __future__ import annotations

import dataclasses

import casadi as ca
import numpy as np
import pytest

from planner.errors import InputError
from planner.problem.files import load_problem
from planner.problem.initial import initial_state
from planner.problem.reference import reference_orbit
from planner.problem.scenarios import scenario_problems
from planner.problem.spec import Problem
from planner.problem.uncertainty import parse_uncertainty
from planner.transcription.guess import simulated_guess
from planner.transcription.nlp import Transcription
from planner.transcription.scenarios import ScenarioTranscription

INTERVALS = 4

UNCERTAINTY = parse_uncertainty("seed = 3\n[initial]\nspin_rate_fraction = 0.01\n"
                                "[satellites]\nmass_fraction = 0.05\n", "<test>", 3)


def _build(problems: list[Problem], sharing: str = "variables") -> tuple[ScenarioTranscription, list]:
    refs = [reference_orbit(p.orbit, p.units) for p in problems]
    inits = [initial_state(p, r) for p, r in zip(problems, refs, strict=True)]
    return ScenarioTranscription(problems, inits, refs, intervals=INTERVALS, sharing=sharing), inits


@pytest.fixture(scope="module")
def bench() -> Problem:
    return load_problem("bench-planar-deploy")


@pytest.fixture(scope="module")
def three(bench: Problem) -> tuple[ScenarioTranscription, list]:
    return _build(scenario_problems(bench, UNCERTAINTY, 3))


def _guesses(st: ScenarioTranscription, inits: list) -> list[np.ndarray]:
    return [simulated_guess(tr, ini).x for tr, ini in zip(st.transcriptions, inits, strict=True)]


def test_layout_shares_the_reel_plan(three: tuple[ScenarioTranscription, list]) -> None:
    st, _ = three
    tr0 = st.nominal
    slices = tr0.node_slices()
    reel = np.unique(np.concatenate([tr0.ix[..., slices[name]].ravel() for name in ("l", "ldot")]))
    expected = np.sort(np.concatenate([tr0.iu.ravel(), reel]))
    np.testing.assert_array_equal(np.sort(st.shared_indices(0)), expected)
    n_shared = st.shared_indices(0).size
    assert st.nw == sum(tr.nw for tr in st.transcriptions) - 2 * n_shared
    for k in range(1, 3):
        np.testing.assert_array_equal(st.maps[k][st.shared_indices(k)], st.maps[0][st.shared_indices(0)])
        own = np.setdiff1d(np.arange(st.transcriptions[k].nw), st.shared_indices(k))
        assert np.intersect1d(st.maps[k][own], st.maps[0]).size == 0
    assert st.ng == sum(r.size for r in st.kept_rows) and st.n_ties == 0
    # the floor of each scenario is its own bound (its own tension scale)
    for k, tr in enumerate(st.transcriptions):
        np.testing.assert_array_equal(st.lbx[st.maps[k][tr.iz.ravel()]], tr.lbx[tr.iz.ravel()])


def test_rows_on_the_reel_plan_once(three: tuple[ScenarioTranscription, list]) -> None:
    """The nominal keeps all its rows; a later scenario leaves out exactly its rows on the reel alone
    (the kinematics of the lengths and rates, the triangle inequality, the reel limits between the
    nodes) and keeps every row on its own states (its dynamics, its tension system)."""
    st, _ = three
    np.testing.assert_array_equal(st.kept_rows[0], np.arange(st.nominal.ng))
    reel = ("dynamics of length", "triangle inequality", "reel rate bound", "reel acceleration bound")
    for tr, kept in zip(st.transcriptions[1:], st.kept_rows[1:], strict=True):
        left_out = np.setdiff1d(np.arange(tr.ng), kept)
        assert left_out.size > 0
        families = [tr.g_family[r] for r in range(tr.ng)]
        expected = [r for r, name in enumerate(families) if name.startswith(reel)]
        np.testing.assert_array_equal(left_out, expected)
    # each scenario's multipliers: the NLP's at its kept rows, zero at the rows left out
    lam = np.arange(1.0, st.ng + 1.0)
    split = st.split_rows(lam)
    for k, (tr, kept, own) in enumerate(zip(st.transcriptions, st.kept_rows, split, strict=True)):
        assert own.size == tr.ng
        np.testing.assert_array_equal(own[kept], lam[st.row_offsets[k]:st.row_offsets[k + 1]])
        assert np.count_nonzero(own) == kept.size


def test_equality_jacobian_has_full_rank(three: tuple[ScenarioTranscription, list]) -> None:
    """The equality rows' Jacobian on the free variables (IPOPT removes the fixed ones) has full row
    rank at the guess: no scenario repeats a row of another on the shared reel plan."""
    st, inits = three
    x = st.pack(_guesses(st, inits))
    jac = np.asarray(ca.densify(st.options["jac_g"](x, ca.DM(0, 1))[1]))
    eq = st.lbg == st.ubg
    free = st.lbx < st.ubx
    J = jac[np.ix_(eq, free)]
    assert np.linalg.matrix_rank(J) == int(eq.sum())


def test_objective_and_rows_are_the_scenarios(three: tuple[ScenarioTranscription, list]) -> None:
    """At the scenarios' own guesses (which share the heuristic reel law) the NLP's objective is the
    mean of each scenario's own objective and its rows are each scenario's kept rows; a row left out
    takes the nominal's value there."""
    st, inits = three
    parts = _guesses(st, inits)
    x = st.pack(parts)
    for k, part in enumerate(parts):
        np.testing.assert_array_equal(st.split(x)[k], part)
    own = [float(ca.Function("f", [tr.nlp["x"]], [tr.nlp["f"]])(w)) for tr, w in zip(st.transcriptions, parts,
                                                                                        strict=True)]
    f = float(ca.Function("f", [st.nlp["x"]], [st.nlp["f"]])(x))
    assert f == pytest.approx(np.mean(own), rel=1e-14)
    np.testing.assert_allclose(st.scenario_objectives(x), own, rtol=1e-14)
    g = np.asarray(ca.Function("g", [st.nlp["x"]], [st.nlp["g"]])(x)).ravel()
    nominal = st.nominal.constraint_values(parts[0])
    for k, (tr, w, kept) in enumerate(zip(st.transcriptions, parts, st.kept_rows, strict=True)):
        own = tr.constraint_values(w)
        rows = g[st.row_offsets[k]:st.row_offsets[k + 1]]
        np.testing.assert_allclose(rows, own[kept], rtol=1e-14, atol=1e-14)
        left_out = np.setdiff1d(np.arange(tr.ng), kept)  # the nominal's rows, met where the nominal's are
        np.testing.assert_allclose(own[left_out], nominal[left_out], rtol=1e-12, atol=1e-14)


@pytest.mark.parametrize("sharing", ["variables", "rows"])
def test_assembled_derivatives_equal_casadi(bench: Problem, sharing: str) -> None:
    """The Jacobian and Hessian assembled from each scenario's blocks against CasADi's derivatives
    of the whole scenario NLP, at a perturbed point with random multipliers (round-off: 1e-9 of
    the largest entry)."""
    st, inits = _build(scenario_problems(bench, UNCERTAINTY, 2), sharing)
    rng = np.random.default_rng(1)
    x = st.pack(_guesses(st, inits)) * (1.0 + 1e-3 * rng.normal(size=st.nw))
    lam_g, lam_f = rng.normal(size=st.ng), 0.7
    w = st.nlp["x"]
    jac = ca.Function("j", [w], [ca.jacobian(st.nlp["g"], w)])
    sigma, lam = ca.MX.sym("s"), ca.MX.sym("l", st.ng)
    lagrangian = sigma * st.nlp["f"] + ca.dot(lam, st.nlp["g"])
    hess = ca.Function("h", [w, sigma, lam], [ca.triu(ca.hessian(lagrangian, w)[0])])
    ref_j = np.asarray(ca.densify(jac(x)))
    ref_h = np.asarray(ca.densify(hess(x, lam_f, lam_g)))
    got_j = np.asarray(ca.densify(st.options["jac_g"](x, ca.DM(0, 1))[1]))
    got_h = np.asarray(ca.densify(st.options["hess_lag"](x, ca.DM(0, 1), lam_f, lam_g)))
    np.testing.assert_allclose(got_j, ref_j, rtol=0, atol=1e-9 * np.abs(ref_j).max())
    np.testing.assert_allclose(got_h, ref_h, rtol=0, atol=1e-9 * np.abs(ref_h).max())
    if sharing == "rows":
        tr0, shared = st.nominal, st.shared_indices(0)  # every shared entry but those fixed by bounds
        assert st.n_ties == int(np.count_nonzero(tr0.lbx[shared] < tr0.ubx[shared]))
        assert 0 < st.n_ties < shared.size
        x_tied = st.pack(_guesses(st, inits))  # the guesses share their controls: ties met exactly
        np.testing.assert_array_equal(np.asarray(st.tie_matrix @ x_tied).ravel(), 0.0)


def test_one_scenario_is_the_single_nlp(bench: Problem) -> None:
    st, inits = _build([bench])
    tr = Transcription(bench, inits[0], reference_orbit(bench.orbit, bench.units), intervals=INTERVALS)
    assert (st.nw, st.ng) == (tr.nw, tr.ng)
    np.testing.assert_array_equal(st.lbx, tr.lbx)
    np.testing.assert_array_equal(st.lbg, tr.lbg)


def test_incompatible_scenarios_refused(bench: Problem) -> None:
    longer = dataclasses.replace(bench, horizon=dataclasses.replace(bench.horizon,
                                                                   duration_s=1.5 * bench.horizon.duration_s))
    with pytest.raises(InputError, match="another horizon") as info:
        _build([bench, longer])
    assert "\n" not in str(info.value)
    scales = dataclasses.replace(bench.scales, length_ref_m=2.0 * bench.scales.length_ref_m)
    rescaled = dataclasses.replace(bench, scales=scales)
    with pytest.raises(InputError, match="scales its reel plan differently"):
        _build([bench, rescaled])
    with pytest.raises(InputError, match="unknown control sharing"):
        _build([bench], sharing="tied")
