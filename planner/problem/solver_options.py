"""The solver options a problem file may set: an allow-list of numeric and enumerated algorithm options.

``[solver.options]`` is data handed to the NLP solver, so only options that change the
algorithm are accepted: tolerances, iteration and time limits, barrier parameters and
strategy, initialisation and linear-solver settings. Every option that names a file
(IPOPT's ``output_file``, ``option_file_name``), prints (``print_level``,
``print_user_options``, ``derivative_test``, ...) or changes where output goes is not on the
list and is refused, as is any option the list does not know. Each accepted option carries
its type and range (IPOPT 3.14 options reference, https://coin-or.github.io/Ipopt/OPTIONS.html;
fatrop's options as CasADi's fatrop interface passes them). ``docs/problem-files.md`` lists
them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

YES_NO = ("yes", "no")


@dataclass(frozen=True)
class Real:
    """A real option in ``[low, high]`` (``low`` excluded when ``open_low``)."""

    low: float
    high: float
    open_low: bool = False

    def accepts(self, value: object) -> bool:
        if isinstance(value, bool) or not isinstance(value, int | float):
            return False
        try:
            x = float(value)
        except OverflowError:
            return False
        above = x > self.low if self.open_low else x >= self.low
        return math.isfinite(x) and above and x <= self.high

    def describe(self) -> str:
        left = "(" if self.open_low else "["
        return f"a number in {left}{self.low:g}, {self.high:g}]"


@dataclass(frozen=True)
class Integer:
    """An integer option in ``[low, high]``."""

    low: int
    high: int

    def accepts(self, value: object) -> bool:
        return (not isinstance(value, bool) and isinstance(value, int)
                and self.low <= value <= self.high)

    def describe(self) -> str:
        return f"an integer in [{self.low}, {self.high}]"


@dataclass(frozen=True)
class Choice:
    """A string option out of ``values``."""

    values: tuple[str, ...]

    def accepts(self, value: object) -> bool:
        return isinstance(value, str) and value in self.values

    def describe(self) -> str:
        return f"one of {', '.join(self.values)}"


Option = Real | Integer | Choice

_TOL = Real(0.0, 1.0, open_low=True)
_POSITIVE = Real(0.0, 1e20, open_low=True)
_FRACTION = Real(0.0, 0.5, open_low=True)
_SECONDS = Real(0.0, 1e7, open_low=True)

IPOPT: dict[str, Option] = {
    # termination
    "tol": _TOL, "acceptable_tol": _POSITIVE, "constr_viol_tol": _POSITIVE, "dual_inf_tol": _POSITIVE,
    "compl_inf_tol": _POSITIVE, "acceptable_constr_viol_tol": _POSITIVE, "acceptable_dual_inf_tol": _POSITIVE,
    "acceptable_compl_inf_tol": _POSITIVE, "acceptable_obj_change_tol": Real(0.0, 1e20),
    "acceptable_iter": Integer(0, 10**6), "max_iter": Integer(0, 10**6), "max_wall_time": _SECONDS,
    "max_cpu_time": _SECONDS, "diverging_iterates_tol": _POSITIVE, "s_max": _POSITIVE,
    # barrier parameter
    "mu_strategy": Choice(("monotone", "adaptive")),
    "mu_oracle": Choice(("probing", "loqo", "quality-function")),
    "fixed_mu_oracle": Choice(("probing", "loqo", "quality-function", "average_compl")),
    "adaptive_mu_globalization": Choice(("kkt-error", "obj-constr-filter", "never-monotone-mode")),
    "mu_init": _POSITIVE, "mu_max": _POSITIVE, "mu_max_fact": _POSITIVE, "mu_min": _POSITIVE,
    "mu_target": Real(0.0, 1e20), "barrier_tol_factor": _POSITIVE,
    "mu_linear_decrease_factor": Real(0.0, 1.0, True),
    "mu_superlinear_decrease_power": Real(1.0, 2.0, True), "tau_min": Real(0.0, 1.0, True),
    "mu_allow_fast_monotone_decrease": Choice(YES_NO), "mehrotra_algorithm": Choice(YES_NO),
    # initialisation and bounds
    "bound_push": _POSITIVE, "bound_frac": _FRACTION, "slack_bound_push": _POSITIVE,
    "slack_bound_frac": _FRACTION, "bound_relax_factor": Real(0.0, 1.0),
    "honor_original_bounds": Choice(YES_NO),
    "constr_mult_init_max": Real(0.0, 1e20), "bound_mult_init_val": _POSITIVE,
    "bound_mult_init_method": Choice(("constant", "mu-based")),
    "fixed_variable_treatment": Choice(("make_parameter", "make_parameter_nodual", "make_constraint",
                                        "relax_bounds")),
    "warm_start_init_point": Choice(YES_NO), "warm_start_bound_push": _POSITIVE,
    "warm_start_bound_frac": _FRACTION, "warm_start_slack_bound_push": _POSITIVE,
    "warm_start_slack_bound_frac": _FRACTION, "warm_start_mult_bound_push": _POSITIVE,
    "warm_start_mult_init_max": _POSITIVE,
    # scaling
    "nlp_scaling_method": Choice(("none", "user-scaling", "gradient-based", "equilibration-based")),
    "nlp_scaling_max_gradient": _POSITIVE, "nlp_scaling_min_value": Real(0.0, 1e20),
    "obj_scaling_factor": Real(-1e20, 1e20),
    # step computation, line search, restoration
    "hessian_approximation": Choice(("exact", "limited-memory")),
    "limited_memory_max_history": Integer(0, 10**4),
    "limited_memory_update_type": Choice(("bfgs", "sr1")),
    "line_search_method": Choice(("filter", "cg-penalty", "penalty")),
    "accept_every_trial_step": Choice(YES_NO), "max_soc": Integer(0, 100), "watchdog_shortened_iter_trigger":
        Integer(0, 10**4), "corrector_type": Choice(("none", "affine", "primal-dual")),
    "expect_infeasible_problem": Choice(YES_NO), "start_with_resto": Choice(YES_NO),
    "max_resto_iter": Integer(0, 10**6), "kappa_d": Real(0.0, 1e20), "recalc_y": Choice(YES_NO),
    "recalc_y_feas_tol": _POSITIVE, "max_refinement_steps": Integer(0, 100),
    "min_refinement_steps": Integer(0, 100), "neg_curv_test_tol": Real(0.0, 1e20),
    "jac_c_constant": Choice(YES_NO), "jac_d_constant": Choice(YES_NO), "hessian_constant": Choice(YES_NO),
    "check_derivatives_for_naninf": Choice(YES_NO),
    # linear solver
    "linear_solver": Choice(("mumps",)),  # the one linear solver CasADi's IPOPT ships with
    "mumps_pivtol": Real(0.0, 1.0), "mumps_pivtolmax": Real(0.0, 1.0), "mumps_mem_percent": Integer(0, 10**5),
    "mumps_permuting_scaling": Integer(0, 7), "mumps_pivot_order": Integer(0, 7),
    "mumps_scaling": Integer(-2, 77),
}
"""The IPOPT options a problem file may set, with their types and ranges."""

FATROP: dict[str, Option] = {
    "tol": _TOL, "acceptable_tol": _POSITIVE, "max_iter": Integer(0, 10**6),
    "acceptable_iter": Integer(0, 10**6), "mu_init": _POSITIVE,
    "bound_push": _POSITIVE, "bound_frac": _FRACTION, "kappa_d": Real(0.0, 1e20),
    "warm_start_mult_bound_push": _POSITIVE, "warm_start_init_point": Choice(YES_NO),
}
"""The fatrop options a problem file may set (fatrop's algorithm parameters of the same names as IPOPT's)."""

ALLOWED: dict[str, dict[str, Option]] = {"ipopt": IPOPT, "fatrop": FATROP}

REFUSED_HINT = ("only numeric and enumerated algorithm options are accepted (tolerances, limits, barrier, "
                "initialisation, linear solver); options that name files or print are refused")


def check_option(backend: str, name: str, value: object) -> str | None:
    """Why ``name = value`` is not accepted for ``backend`` (``None`` when it is)."""
    option = ALLOWED[backend].get(name)
    if option is None:
        return f"not an accepted {backend} option: {REFUSED_HINT}"
    if not option.accepts(value):
        return f"expected {option.describe()}"
    return None
