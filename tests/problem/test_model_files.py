"""The [model] section of problem files and the model files."""

from __future__ import annotations

from pathlib import Path

import pytest

from planner.errors import InputError, ProblemFileError
from planner.problem.files import load_problem, parse_problem
from planner.problem.model_files import SHIPPED_MODELS, load_model

ROOT = Path(__file__).resolve().parents[2]
MINIMAL = (ROOT / "tests" / "data" / "minimal.toml").read_text()


def test_problems_default_to_the_planning_model() -> None:
    for name in ("deploy", "bench-planar-deploy", "halo-hold"):
        assert load_problem(name).model.is_planning_model


def test_shipped_models_load_and_say_what_they_switch_on() -> None:
    models = {name: load_model(name, 3) for name in SHIPPED_MODELS}
    assert models["planning"].is_planning_model
    assert models["srp"].srp and models["srp"].area_m2 == (1.01, 1.0, 0.99)
    assert models["eccentric"].eccentricity == pytest.approx(0.0167086)
    full = models["full"]
    assert full.gravity == "cr3bp" and full.primary == "earth-moon" and full.tethers == "unilateral"
    assert full.tether_diameter_m == 1e-3 and full.forces().srp is not None


def test_a_problem_file_can_plan_with_solar_pressure_and_eccentricity() -> None:
    text = MINIMAL + ('\n[model]\nsrp = true\narea_m2 = 1.0\nreflectivity = [1.2, 1.3, 1.4]\n'
                      'eccentricity = 0.0167\n')
    p = parse_problem(text)
    assert p.model.area_m2 == (1.0, 1.0, 1.0) and p.model.reflectivity == (1.2, 1.3, 1.4)
    assert p.formation_model().forces.time_dependent


@pytest.mark.parametrize(("extra", "fragment"), [
    ('tethers = "unilateral"', "model.tethers"),
    ("srp = true", "model.area_m2"),
    ("area_m2 = 1.0", "needs srp = true"),
    ("eccentricity = 0.5", "model.eccentricity"),
    ('gravity = "newton"', "model.gravity"),
    ('primary = "earth-moon"', "model.primary"),
    ("restitution = 0.5", "model.restitution"),
    ("srp = true\narea_m2 = [1.0, 1.0]", "model.area_m2"),
    ("srp = true\narea_m2 = 1.0\nreflectivity = 3.0", "model.reflectivity"),
    ("gravitty = \"hill\"", "gravitty"),
])
def test_bad_model_sections_are_one_line_errors(extra: str, fragment: str) -> None:
    with pytest.raises(ProblemFileError) as err:
        parse_problem(MINIMAL + "\n[model]\n" + extra + "\n")
    assert fragment in str(err.value) and "\n" not in str(err.value)


def test_model_files_by_path_and_their_errors(tmp_path: Path) -> None:
    good = tmp_path / "mine.toml"
    good.write_text('description = "mine"\n[model]\ntethers = "unilateral"\nrestitution = 0.5\n')
    m = load_model(str(good), 3)
    assert m.tethers == "unilateral" and m.restitution == 0.5 and m.name == "mine"
    bad = tmp_path / "bad.toml"
    bad.write_text("[modle]\n")
    with pytest.raises(ProblemFileError):
        load_model(str(bad), 3)
    with pytest.raises(InputError, match="neither a model file nor a shipped model"):
        load_model("no-such-model", 3)
