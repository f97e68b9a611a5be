"""The [robust] section of problem files and robust files: defaults, settings and every one-line error."""

from __future__ import annotations

from pathlib import Path

import pytest

from planner.errors import ProblemFileError
from planner.problem.files import load_problem, parse_problem
from planner.problem.robust import load_robust, parse_robust
from planner.problem.spec import RobustSpec

ROOT = Path(__file__).resolve().parents[2]
MINIMAL = (ROOT / "tests" / "data" / "minimal.toml").read_text()


def _with(section: str, source: str = "<string>") -> RobustSpec:
    spec = parse_problem(MINIMAL + "\n[robust]\n" + section + "\n", source).robust
    assert spec is not None
    return spec


def test_no_section_is_no_robust_plan() -> None:
    assert parse_problem(MINIMAL).robust is None
    assert load_problem("deploy").robust is None


def test_backoff_defaults() -> None:
    spec = _with('method = "backoff"')
    assert (spec.method, spec.uncertainty, spec.max_slack_probability, spec.criterion) == (
        "backoff", "default", 0.01, "slack")
    assert (spec.samples, spec.floor_factor, spec.max_steps, spec.floor_max_N) == (None, 2.0, 8, None)


def test_every_backoff_key() -> None:
    spec = _with('method = "backoff"\nuncertainty = "fast-spin"\nmax_slack_probability = 0.05\n'
                 'criterion = "floor"\nsamples = 40\nfloor_factor = 3\nmax_steps = 5\nfloor_max_N = 1e-7')
    assert spec == RobustSpec(method="backoff", uncertainty="fast-spin", max_slack_probability=0.05,
                              criterion="floor", samples=40, floor_factor=3.0, max_steps=5, floor_max_N=1e-7,
                              source="<string>")


def test_scenario_keys() -> None:
    spec = _with('method = "scenarios"\nscenarios = 4\nselection = "worst"\nseed = 7')
    assert (spec.method, spec.scenarios, spec.selection, spec.seed) == ("scenarios", 4, "worst", 7)
    assert _with('method = "scenarios"').seed is None


def test_an_uncertainty_path_is_relative_to_the_file(tmp_path: Path) -> None:
    (tmp_path / "unc").mkdir()
    mine = tmp_path / "unc" / "mine.toml"
    mine.write_text("samples = 5\n")
    problem = tmp_path / "p.toml"
    spec = _with('method = "backoff"\nuncertainty = "unc/mine.toml"', str(problem))
    assert spec.uncertainty == str(mine.resolve())


@pytest.mark.parametrize(("section", "key", "fragment"), [
    ('uncertainty = "planning"', "robust.method", "missing required key"),
    ('method = "minimax"', "robust.method", "expected one of backoff, scenarios"),
    ('method = "backoff"\nuncertainty = "no-such.toml"', "robust.uncertainty", "no such file"),
    ('method = "backoff"\nuncertainty = 3', "robust.uncertainty", "expected a string"),
    ('method = "backoff"\nmax_slack_probability = 0', "robust.max_slack_probability", "(0, 1)"),
    ('method = "backoff"\nmax_slack_probability = 1.0', "robust.max_slack_probability", "(0, 1)"),
    ('method = "backoff"\ncriterion = "tension"', "robust.criterion", "expected one of slack, floor"),
    ('method = "backoff"\nsamples = 0', "robust.samples", "expected an integer in [1, 1000000]"),
    ('method = "backoff"\nsamples = 2.5', "robust.samples", "expected an integer"),
    ('method = "backoff"\nfloor_factor = 1.0', "robust.floor_factor", "(1, 1000]"),
    ('method = "backoff"\nmax_steps = -1', "robust.max_steps", "[0, 64]"),
    ('method = "backoff"\nfloor_max_N = 1e-9', "robust.floor_max_N", "above bounds.tension_min_N = 2e-09 N"),
    ('method = "backoff"\nfloor_max_N = -1.0', "robust.floor_max_N", "a positive number"),
    ('method = "backoff"\nscenarios = 4', "robust.scenarios", 'needs method = "scenarios"'),
    ('method = "backoff"\nseed = 4', "robust.seed", 'needs method = "scenarios"'),
    ('method = "scenarios"\nfloor_factor = 3', "robust.floor_factor", 'needs method = "backoff"'),
    ('method = "scenarios"\nscenarios = 0', "robust.scenarios", "[1, 64]"),
    ('method = "scenarios"\nselection = "best"', "robust.selection", "expected one of drawn, worst"),
    ('method = "backoff"\ncriterium = "slack"', "robust.criterium", "did you mean criterion?"),
])
def test_bad_sections_name_the_key(section: str, key: str, fragment: str) -> None:
    with pytest.raises(ProblemFileError) as err:
        parse_problem(MINIMAL + "\n[robust]\n" + section + "\n", "p.toml")
    message = str(err.value)
    assert message.startswith(f"p.toml: {key}:") and fragment in message and "\n" not in message


def test_backoff_needs_a_floor_to_raise() -> None:
    text = MINIMAL.replace("tension_min_N = 2.0e-9", "tension_min_N = 0.0")
    with pytest.raises(ProblemFileError, match=r"robust.method: backoff raises the tension floor"):
        parse_problem(text + '\n[robust]\nmethod = "backoff"\n', "p.toml")
    with pytest.raises(ProblemFileError, match=r'robust.criterion: criterion = "floor" needs'):
        parse_problem(text + '\n[robust]\nmethod = "scenarios"\ncriterion = "floor"\n', "p.toml")


def test_a_robust_file_holds_one_table(tmp_path: Path) -> None:
    path = tmp_path / "r.toml"
    path.write_text('description = "one line"\n[robust]\nmethod = "backoff"\nsamples = 8\n')
    assert load_robust(str(path)).samples == 8
    with pytest.raises(ProblemFileError, match=r"r.toml: robust: missing required key"):
        parse_robust("[other]\n", "r.toml")
    with pytest.raises(ProblemFileError, match=r"r.toml: name: unknown key"):
        parse_robust('name = "x"\n[robust]\nmethod = "backoff"\n', "r.toml")
    with pytest.raises(ProblemFileError, match=r"r.toml: robust: expected a table"):
        parse_robust('robust = 3\n', "r.toml")
    with pytest.raises(ProblemFileError, match=r"cannot be read"):
        load_robust(str(tmp_path / "absent.toml"))
