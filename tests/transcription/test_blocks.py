"""Per-interval derivatives (:mod:`planner.transcription.blocks`) and their C code (``codegen``)."""

from __future__ import annotations

import dataclasses
import json
import shutil
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from planner.errors import InputError
from planner.problem.files import load_problem
from planner.problem.spec import Problem
from planner.solving.solve import prepare, run, solve
from planner.surfaces.cli.main import main
from planner.transcription import codegen
from planner.transcription.blocks import block_derivatives, eval_threads
from planner.transcription.guess import simulated_guess

HAVE_CC = shutil.which("cc") is not None


def _free_time_bench() -> Problem:
    """bench-planar-deploy with a free final time (a pure SX graph: no tracked CM)."""
    p = load_problem("bench-planar-deploy")
    h = dataclasses.replace(p.horizon, free_final_time=True, duration_min_s=0.5 * p.horizon.duration_s,
                            duration_max_s=2.0 * p.horizon.duration_s)
    return dataclasses.replace(p, horizon=h)


def _point(tr, prep, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """A perturbed simulated guess and random multipliers."""
    rng = np.random.default_rng(seed)
    x = np.clip(simulated_guess(tr, prep.initial).x, tr.lbx, tr.ubx)
    return x * (1.0 + 1e-3 * rng.normal(size=x.size)), rng.normal(size=tr.ng)


CASES = {
    "bench": (lambda: load_problem("bench-planar-deploy"), {}),
    "bench-mixed-checks": (lambda: load_problem("bench-planar-deploy"),
                           {"check_points": [0, 1, 2], "extra_checks": [[0.3], [], [0.5, 0.9]]}),
    "bench-free-time": (_free_time_bench, {}),
    "deploy": (lambda: load_problem("deploy"), {}),
    # Free final time with a tracked CM: the reference series at symbolic times, check-state copies.
    "deploy-min-time": (lambda: load_problem("deploy-min-time"), {}),
    "halo-hold": (lambda: load_problem("halo-hold"), {}),
    "reshape": (lambda: load_problem("reshape"), {}),
}


def test_threaded_evaluation_gives_the_serial_values(monkeypatch: pytest.MonkeyPatch) -> None:
    """The interval derivatives mapped on threads equal the serial map's, bit for bit."""
    prep = prepare(load_problem("bench-planar-deploy"), intervals=5, derivatives="flat")
    tr = prep.transcription
    x, lam = _point(tr, prep, 2)
    serial, threaded = block_derivatives(tr, threads=1), block_derivatives(tr, threads=3)
    for a, b in ((serial.jac_g(x, []), threaded.jac_g(x, [])),
                 ((serial.hess_lag(x, [], 0.3, lam),), (threaded.hess_lag(x, [], 0.3, lam),))):
        for u, v in zip(a, b, strict=True):
            np.testing.assert_array_equal(np.asarray(u.full()), np.asarray(v.full()))
    monkeypatch.setenv("TETHERPLAN_EVAL_THREADS", "1")
    assert eval_threads() == 1
    monkeypatch.setenv("TETHERPLAN_EVAL_THREADS", "")
    assert 1 <= eval_threads() <= 4


@pytest.mark.parametrize("case", sorted(CASES))
def test_assembled_derivatives_equal_casadis_of_the_flat_graph(case: str) -> None:
    """g, its Jacobian and the triangular Lagrangian Hessian assembled from the interval templates
    equal CasADi's derivatives of the whole graph (same sparsity, values to round-off), and so do
    the objective and the rows of the mapped templates (the solver's NLP, no flat graph)."""
    make, kwargs = CASES[case]
    prep = prepare(make(), intervals=3, derivatives="flat", **kwargs)
    tr = prep.transcription
    bd = block_derivatives(tr)
    assert bd is not None
    x, lam = _point(tr, prep, 1)
    g_flat, J_flat = prep.solver.get_function("nlp_jac_g")(x, [])
    g_blk, J_blk = bd.jac_g(x, [])
    np.testing.assert_allclose(np.asarray(g_blk).ravel(), np.asarray(g_flat).ravel(), rtol=0, atol=1e-12)
    A, B = J_flat.sparse(), J_blk.sparse()
    assert abs(A - B).max() <= 1e-12 * max(1.0, abs(A).max())
    H_flat = prep.solver.get_function("nlp_hess_l")(x, [], 0.7, lam).sparse()
    H_blk = bd.hess_lag(x, [], 0.7, lam).sparse()
    assert (H_blk.nonzero()[0] <= H_blk.nonzero()[1]).all()  # upper triangle, as IPOPT's interface expects
    assert abs(H_flat - H_blk).max() <= 1e-11 * max(1.0, abs(H_flat).max())
    f_flat = float(ca.Function("f", [tr.nlp["x"]], [tr.nlp["f"]])(x))
    g_rows = np.asarray(ca.Function("g", [tr.nlp["x"]], [tr.nlp["g"]])(x)).ravel()
    assert float(bd.objective(x)) == pytest.approx(f_flat, rel=1e-13, abs=1e-15)
    np.testing.assert_allclose(np.asarray(bd.constraints(x)).ravel(), g_rows, rtol=0, atol=1e-12)
    assert g_rows.size == tr.ng == tr.lbg.size == len(tr.g_family)
    oracle = bd.oracle()
    assert oracle["x"].numel() == tr.nw and oracle["g"].numel() == tr.ng


def test_the_flat_graph_is_built_only_when_asked_for() -> None:
    """A solve on the assembled derivatives never builds the flat expression graph; reading
    ``nlp`` builds it once, with the rows in the order of the templates' bounds and names."""
    prep = prepare(load_problem("bench-planar-deploy"), intervals=4)
    tr = prep.transcription
    sol = run(prep, simulated_guess(tr, prep.initial))
    assert sol.status == "optimal"
    rows = tr.constraint_values(sol.x)  # what the messages of a failed solve read
    assert "nlp" not in tr._built
    nlp = tr.nlp
    assert tr.nlp is nlp and nlp["g"].numel() == tr.ng
    flat = np.asarray(ca.Function("g", [nlp["x"]], [nlp["g"]])(sol.x)).ravel()
    np.testing.assert_allclose(rows, flat, rtol=0, atol=1e-12)


def test_intervals_are_grouped_by_check_layout() -> None:
    prep = prepare(load_problem("bench-planar-deploy"), intervals=4, derivatives="flat",
                   extra_checks=[[], [0.4], [], [0.4]])
    bd = block_derivatives(prep.transcription)
    assert sorted(k.intervals for k in bd.kinds) == [[0, 2], [1, 3]]


def test_variants_without_interval_templates_keep_casadis_derivatives() -> None:
    p = load_problem("bench-planar-deploy")
    prep = prepare(p, intervals=2, explicit_starts=True, derivatives="flat")
    assert block_derivatives(prep.transcription) is None
    # The mapped graph (MX, one map call of the point function).
    prep = prepare(p, intervals=2, graph="map", derivatives="flat")
    assert block_derivatives(prep.transcription) is None
    with pytest.raises(InputError, match="derivatives must be"):
        prepare(p, intervals=2, derivatives="exact")


def test_build_is_faster_with_the_templates() -> None:
    """The point of the templates: the derivatives of one interval instead of the whole graph
    (measured at 40 intervals: 1.5 s instead of 9 s; here 12 intervals, conservatively 2x)."""
    p = load_problem("bench-planar-deploy")
    flat = prepare(p, intervals=12, derivatives="flat")
    blocks = prepare(p, intervals=12)
    assert blocks.build_time_s < 0.5 * flat.build_time_s


@pytest.fixture
def cache(tmp_path_factory: pytest.TempPathFactory, monkeypatch: pytest.MonkeyPatch) -> Path:
    """One code-generation cache shared by the tests of a run (the libraries are layout-keyed)."""
    path = tmp_path_factory.getbasetemp().parent / "codegen-cache"
    monkeypatch.setenv("TETHERPLAN_CACHE_DIR", str(path))
    return path


@pytest.mark.slow
@pytest.mark.skipif(not HAVE_CC, reason="no C compiler")
def test_compiled_functions_give_the_values_of_the_plain_ones(cache: Path,
                                                              monkeypatch: pytest.MonkeyPatch) -> None:
    prep = prepare(load_problem("reshape"), intervals=3, derivatives="flat")
    tr = prep.transcription
    plain, compiled = block_derivatives(tr), block_derivatives(tr, codegen=True)
    assert any(cache.glob("tp_*.so"))
    for seed in (1, 2):
        x, lam = _point(tr, prep, seed)
        for a, b in zip(plain.jac_g(x, []), compiled.jac_g(x, []), strict=True):
            np.testing.assert_allclose(b.sparse().toarray(), a.sparse().toarray(), rtol=1e-14, atol=0)
        np.testing.assert_allclose(compiled.hess_lag(x, [], 0.7, lam).sparse().toarray(),
                                   plain.hess_lag(x, [], 0.7, lam).sparse().toarray(), rtol=1e-14, atol=0)
    # A second build of the same layout (any mesh size) loads the cached library: no compiler run.
    monkeypatch.setattr(codegen.subprocess, "run", lambda *a, **k: pytest.fail("compiled again"))
    block_derivatives(prepare(load_problem("reshape"), intervals=5, derivatives="flat").transcription,
                      codegen=True)


def test_a_missing_compiler_is_a_clear_input_error(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.setenv("CC", "no-such-compiler-xyz")
    monkeypatch.setenv("TETHERPLAN_CACHE_DIR", str(tmp_path))
    with pytest.raises(InputError, match="needs a C compiler: 'no-such-compiler-xyz' not found"):
        prepare(load_problem("reshape"), intervals=2, codegen=True)
    assert not any(tmp_path.iterdir())


@pytest.mark.slow
@pytest.mark.skipif(not HAVE_CC, reason="no C compiler")
def test_codegen_solve_reaches_the_plain_optimum(cache: Path) -> None:
    p = load_problem("bench-planar-deploy")
    a = solve(p, intervals=20)
    b = solve(dataclasses.replace(p, solver=dataclasses.replace(p.solver, codegen=True)), intervals=20)
    assert a.status == b.status == "optimal"
    assert b.iterations == a.iterations
    assert abs(b.objective - a.objective) <= 1e-12 * abs(a.objective)


@pytest.mark.slow
@pytest.mark.skipif(not HAVE_CC, reason="no C compiler")
def test_cli_codegen_flag(cache: Path, tmp_path: Path) -> None:
    out = tmp_path / "reshape"
    assert main(["solve", "reshape", "--codegen", "--quiet", "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["parameters"]["solver"]["codegen"] is True and summary["status"] == "optimal"
    assert summary["derivatives"] == "compiled"
    assert any(cache.glob("tp_*.so"))


@pytest.mark.slow
def test_cli_says_when_codegen_does_not_apply(monkeypatch: pytest.MonkeyPatch, tmp_path: Path,
                                              capsys: pytest.CaptureFixture) -> None:
    """fatrop takes CasADi's derivatives: the request is recorded, and the report says it was not applied."""
    cache = tmp_path / "cache"
    monkeypatch.setenv("TETHERPLAN_CACHE_DIR", str(cache))
    out = tmp_path / "reshape"
    assert main(["solve", "reshape", "--codegen", "--backend", "fatrop", "--quiet", "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["parameters"]["solver"]["codegen"] is True and summary["derivatives"] == "casadi"
    assert "codegen not applied: this solve used casadi derivatives" in capsys.readouterr().out
    assert not any(cache.glob("tp_*.so"))


def test_run_uses_the_prepared_derivatives() -> None:
    """A solve with the templates matches one with CasADi's flat derivatives (same iterates)."""
    p = load_problem("reshape")
    a, b = prepare(p, intervals=6, derivatives="flat"), prepare(p, intervals=6)
    guess = simulated_guess(a.transcription, a.initial)
    sa, sb = run(a, guess), run(b, guess)
    assert sa.iterations == sb.iterations
    assert abs(sa.objective - sb.objective) <= 1e-10 * abs(sa.objective)


def test_a_failing_compiler_is_a_clear_input_error(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    """A compiler that fails leaves nothing in the cache (the compile goes to a temporary directory)."""
    monkeypatch.setenv("CC", "false")
    monkeypatch.setenv("TETHERPLAN_CACHE_DIR", str(tmp_path))
    with pytest.raises(InputError, match="code generation: .*false failed: no message"):
        prepare(load_problem("reshape"), intervals=2, codegen=True)
    assert not any(tmp_path.glob("*.so")) and not any(p.is_dir() for p in tmp_path.iterdir())


def test_cached_derivatives_are_shared_by_equal_templates_only() -> None:
    """A second build on a doubled mesh of deploy reuses every template's derivatives (the interval
    template and the terminal taut-after-stop rows do not depend on the mesh) and assembles the
    values of a build without the cache; another check layout is a template of its own."""
    from planner.transcription.blocks import DerivativeCache, template_digest

    p = load_problem("deploy")
    cache = DerivativeCache()
    first = prepare(p, intervals=3, derivatives="flat")
    bd_first = block_derivatives(first.transcription, cache=cache)
    assert bd_first is not None
    assert (cache.hits, cache.misses, len(cache)) == (0, 2, 2)  # one interval kind, the tail rows
    prep = prepare(p, intervals=6, derivatives="flat")
    tr = prep.transcription
    cached, fresh = block_derivatives(tr, cache=cache), block_derivatives(tr)
    assert cached is not None and fresh is not None
    assert (cache.hits, cache.misses) == (2, 2)
    x, lam = _point(tr, prep, 3)
    for a, b in ((cached.jac_g(x, []), fresh.jac_g(x, [])),
                 ((cached.hess_lag(x, [], 0.4, lam),), (fresh.hess_lag(x, [], 0.4, lam),))):
        for u, v in zip(a, b, strict=True):
            np.testing.assert_array_equal(np.asarray(u.full()), np.asarray(v.full()))
    other = prepare(p, intervals=3, check_points=2, derivatives="flat").transcription
    block_derivatives(other, cache=cache)
    assert (cache.hits, cache.misses) == (3, 3)  # the tail again; the new check layout is new
    digests = {template_digest(k.rows) for k in [*bd_first.kinds, *cached.kinds]}
    other_bd = block_derivatives(other)
    assert other_bd is not None
    assert len(digests) == 1 and digests != {template_digest(k.rows) for k in other_bd.kinds}


def test_a_full_cache_drops_the_least_recently_used_entry() -> None:
    from planner.transcription.blocks import DerivativeCache

    cache = DerivativeCache(max_entries=2)
    made: list[str] = []

    def build(key: str):  # type: ignore[no-untyped-def]
        return lambda: made.append(key) or key  # the entries are opaque to the cache

    for key in ("a", "b", "a", "c", "b"):
        cache.get(key, build(key))  # type: ignore[arg-type]
    assert made == ["a", "b", "c", "b"]  # "b" was dropped when "c" came (after "a" was used)
    assert (cache.hits, cache.misses, len(cache)) == (1, 4, 2)
