"""The allow-list of solver options a problem file may set."""

from __future__ import annotations

import pytest

from planner.errors import ProblemFileError
from planner.problem.files import load_problem, parse_problem
from planner.problem.solver_options import FATROP, IPOPT, check_option

MINIMAL = """
name = "minimal"
description = "three satellites"
[formation]
masses_kg = [100.0, 100.0, 100.0]
initial_lengths_m = [1000.0, 1000.0, 1000.0]
spin_rate_n = 11.0
[horizon]
duration_hill = 1.0
[bounds]
tension_min_N = 2.0e-9
length_min_m = 900.0
length_max_m = 1100.0
"""

# IPOPT 3.14 options reference: output_file and option_file_name name files, the print_* and
# derivative-test options print; CasADi's print_time and verbose print too.
FILE_OR_PRINT = ("output_file", "option_file_name", "print_level", "print_user_options",
                 "print_options_documentation", "file_print_level", "print_info_string", "derivative_test",
                 "derivative_test_print_all",
                 "print_timing_statistics", "print_time", "verbose", "print_frequency_iter")


@pytest.mark.parametrize("backend", ["ipopt", "fatrop"])
@pytest.mark.parametrize("name", FILE_OR_PRINT)
def test_options_that_name_files_or_print_are_refused(backend: str, name: str) -> None:
    text = MINIMAL + f'[solver]\nbackend = "{backend}"\n[solver.options]\n{name} = "/tmp/tetherplan-escape"\n'
    with pytest.raises(ProblemFileError) as info:
        parse_problem(text, "p.toml")
    assert info.value.key == f"solver.options.{name}"
    assert "not an accepted" in info.value.expected


@pytest.mark.parametrize(("name", "value", "fragment"), [
    ("tol", 0.0, "(0, 1]"), ("tol", 2.0, "(0, 1]"), ("max_iter", 10**30, "integer in"),
    ("max_iter", 1.5, "integer in"), ("mu_strategy", "fastest", "monotone, adaptive"),
    ("linear_solver", "ma57", "mumps"), ("mu_init", "1e-3", "a number"),
])
def test_values_are_checked(name: str, value: object, fragment: str) -> None:
    refused = check_option("ipopt", name, value)
    assert refused is not None and fragment in refused


def test_the_named_problems_options_are_accepted() -> None:
    for name in ("deploy", "halo-hold", "deploy-min-time"):
        for key, value in load_problem(name).solver.options:
            assert check_option("ipopt", key, value) is None


def test_allow_lists_hold_no_output_option() -> None:
    for table in (IPOPT, FATROP):
        assert not any("print" in k or "file" in k or "output" in k for k in table)
