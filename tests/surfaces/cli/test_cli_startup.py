"""The light commands (``--help``, ``list``, ``check``, argument errors) load no numerical stack.

Each command runs in a fresh interpreter, which prints the command's exit code and whichever of
CasADi, SciPy and matplotlib it imported; the output is compared with what the same commands
printed while ``check`` still computed the reference orbit (the orbit solver's CasADi and SciPy
path), so that the lighter path reports the same.
"""

from __future__ import annotations

import ast
import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[3]

HEAVY = ("casadi", "scipy", "matplotlib")

PROBE = ("import sys\nfrom planner.surfaces.cli.main import main\n"
         "try:\n    rc = main(sys.argv[1:])\nexcept SystemExit as exc:\n    rc = exc.code\n"
         f"print('probe:', rc, [m for m in {HEAVY!r} if m in sys.modules], file=sys.stderr)\n")

DEPLOY_LINE = "ok: deploy (3 satellites, 3 tethers, halo az_km=120000, 116.3 d, mesh 50x3)"
"""``check deploy`` before: three 100 kg satellites, three tethers, the Az = 120,000 km northern halo,
2/n = 116.3 days, 50 intervals of degree 3 (problems/deploy.toml)."""

RETRIEVE_LINE = "ok: retrieve (3 satellites, 3 tethers, halo az_km=120000, 116.3 d, mesh 35x3)"

BENCH_LINE = "ok: bench-planar-deploy (3 satellites, 3 tethers, CM at L2, 116.3 d, mesh 40x3)"

SOLVE_TIME_NOTE = ("  checked at solve time: the differential correction of the halo orbit "
                   "(its range is checked here)")


def probe(argv: list[str], cwd: Path) -> tuple[int, list[str], str, str]:
    """Exit code, heavy modules loaded, stdout and stderr (without the probe's line) of one fresh run."""
    proc = subprocess.run([sys.executable, "-c", PROBE, *argv], capture_output=True, text=True, cwd=cwd,
                          timeout=120)
    *err_lines, last = proc.stderr.rstrip("\n").split("\n")
    assert last.startswith("probe: "), proc.stderr[-500:]
    _, code, loaded = last.split(" ", 2)
    return int(code), ast.literal_eval(loaded), proc.stdout, "\n".join(err_lines)


def test_help_loads_nothing_heavy(tmp_path: Path) -> None:
    code, loaded, out, err = probe(["--help"], tmp_path)
    assert (code, loaded, err) == (0, [], "")
    assert out.startswith("usage: tetherplan [-h] [--version]")
    for command in ("orbit", "check", "list", "simulate", "sweep", "solve", "plot", "export", "animate",
                    "replay", "montecarlo"):
        assert f"\n    {command} " in out


def test_list_loads_nothing_heavy(tmp_path: Path) -> None:
    code, loaded, out, err = probe(["list"], tmp_path)
    assert (code, loaded, err) == (0, [], "")
    names = sorted(p.stem for p in (ROOT / "problems").glob("*.toml"))
    assert [line.split()[0] for line in out.splitlines()] == names


@pytest.mark.parametrize(("argv", "line"), [
    (["check", "deploy"], DEPLOY_LINE),
    (["check", str(ROOT / "problems" / "retrieve.toml")], RETRIEVE_LINE),
])
def test_check_of_a_halo_problem_loads_nothing_heavy(argv: list[str], line: str, tmp_path: Path) -> None:
    code, loaded, out, err = probe(argv, tmp_path)
    assert (code, loaded, err) == (0, [], "")
    assert out == f"{line}\n{SOLVE_TIME_NOTE}\n"


def test_check_of_an_l2_problem_has_nothing_left_for_the_solve(tmp_path: Path) -> None:
    code, loaded, out, err = probe(["check", str(ROOT / "problems" / "bench-planar-deploy.toml")], tmp_path)
    assert (code, loaded, err) == (0, [], "")
    assert out == f"{BENCH_LINE}\n"


def test_check_json_names_what_is_left_for_the_solve(tmp_path: Path) -> None:
    code, loaded, out, err = probe(["check", "deploy", "--json"], tmp_path)
    assert (code, loaded, err) == (0, [], "")
    record = json.loads(out)
    assert record["summary"] == DEPLOY_LINE[len("ok: deploy ("):-1]
    assert record["orbit"] == {"family": "halo", "parameter": "az_km", "value": 120000.0}
    assert record["solve_time_checks"] == [SOLVE_TIME_NOTE.split(": ", 1)[1]]


def test_check_reports_an_out_of_range_amplitude_without_the_orbit_solver(tmp_path: Path) -> None:
    text = (ROOT / "problems" / "deploy.toml").read_text().replace("az_km = 120000.0", "az_km = 9.0e6")
    (tmp_path / "far.toml").write_text(text)
    code, loaded, out, err = probe(["check", "far.toml"], tmp_path)
    assert (code, loaded, out) == (2, [], "")
    # The halo family's Az range, 0 to the fold at 1.84532e6 km, and its end at the Earth's surface:
    # the message the orbit solver gave for the same file.
    assert err == ("tetherplan: error: far.toml: orbit.az_km: Az 9e+06 km is outside the halo family: "
                   "it takes (0, 1.84532e+06] km from its bifurcation off the Lyapunov family (Az = 0 km) "
                   "to its end at Az = 1.79798e+06 km, where its orbits reach the Earth's surface "
                   "(closest approach 6,371 km); just beyond, the family ends in a collision orbit with "
                   "the Earth")


@pytest.mark.parametrize(("argv", "message"), [
    (["check", "deploy", "--bogus"], "tetherplan: error: unrecognized arguments: --bogus"),
    (["check"], "tetherplan check: error: the following arguments are required: FILE"),
    (["check", "no-such-problem"], "tetherplan: error: unknown problem 'no-such-problem'; known problems: "),
])
def test_argument_errors_load_nothing_heavy(argv: list[str], message: str, tmp_path: Path) -> None:
    code, loaded, out, err = probe(argv, tmp_path)
    assert (code, loaded, out) == (2, [], "")
    assert err.splitlines()[-1].startswith(message)


SOLVE_LAZY = ("planner.physics.orbits", "planner.physics.orbits_continuation",
              "planner.physics.orbits_families", "planner.physics.orbits_richardson",
              "planner.physics.orbits_shooting", "planner.physics.rigid_spin", "planner.problem.taut",
              "planner.problem.uncertainty", "planner.solving.after_stop", "planner.transcription.codegen",
              "planner.transcription.stage_form")
"""Modules a solve imports only when it uses them: the orbit solver (periodic reference orbits), the
taut-after-stop condition and check, uncertainty files (robust plans), code generation and the stage
form (the fatrop backend)."""


def test_the_solve_command_defers_the_modules_a_plain_solve_never_calls(tmp_path: Path) -> None:
    code = ("import sys\nimport planner.surfaces.cli.solve\n"
            f"print([m for m in {SOLVE_LAZY!r} if m in sys.modules])")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=tmp_path,
                         timeout=120, check=True)
    assert out.stdout.split("\n")[0] == "[]", out.stdout + out.stderr


def test_the_deferred_modules_load_when_a_solve_uses_them(tmp_path: Path) -> None:
    # A halo reference orbit (the orbit solver) and a [robust] table (uncertainty files), each reached
    # through the solve's own modules.
    robust = ROOT / "problems" / "robust" / "scenarios-fast-spin.toml"
    code = ("import sys\nimport planner.surfaces.cli.solve\n"
            "from planner.problem.files import load_problem\n"
            "from planner.problem.reference import reference_orbit\n"
            "from planner.problem.robust import load_robust\n"
            "p = load_problem('deploy')\nref = reference_orbit(p.orbit, p.units)\n"
            f"load_robust({str(robust)!r})\n"
            f"print(ref.family, ref.orbit is not None,\n"
            f"      sorted(m for m in {SOLVE_LAZY!r} if m in sys.modules))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=tmp_path,
                         timeout=300, check=True)
    assert out.stdout.split("\n")[0] == "halo True " + str(sorted(
        ["planner.physics.orbits", "planner.physics.orbits_continuation", "planner.physics.orbits_families",
         "planner.physics.orbits_richardson", "planner.physics.orbits_shooting",
         "planner.problem.uncertainty"])), out.stdout + out.stderr
