"""The deferred import of :mod:`planner.lazy`."""

from __future__ import annotations

import subprocess
import sys

from planner.lazy import LazyFunction, LazyModule, lazy_function, lazy_module


def test_a_lazy_module_imports_at_the_first_attribute_and_then_is_the_module() -> None:
    # A fresh interpreter: ``colorsys`` (standard library, imported by nothing at start-up) stands in
    # for CasADi.
    code = ("import sys\nfrom planner.lazy import lazy_module\n"
            "cs = lazy_module('colorsys')\nbefore = 'colorsys' in sys.modules\n"
            "hasattr(cs, '__wrapped__')\nprobed = 'colorsys' in sys.modules\n"
            "value = cs.rgb_to_hsv(1.0, 0.0, 0.0)\n"
            "import colorsys\n"
            "print(before, probed, 'colorsys' in sys.modules, value, cs.rgb_to_hsv is colorsys.rgb_to_hsv, "
            "'rgb_to_hsv' in vars(cs))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60, check=True)
    # Pure red is hue 0, saturation 1, value 1 (the HSV definition).
    assert out.stdout.split() == ["False", "False", "True", "(0.0,", "1.0,", "1.0)", "True", "True"]


def test_a_lazy_module_says_what_it_stands_for() -> None:
    module = lazy_module("math")
    assert isinstance(module, LazyModule) and repr(module) == "<lazy module 'math'>"
    assert module.sqrt(9.0) == 3.0 and module.loaded() is sys.modules["math"]


def test_a_lazy_function_imports_its_module_at_the_first_call() -> None:
    code = ("import sys\nfrom planner.lazy import lazy_function\n"
            "hsv = lazy_function('colorsys', 'rgb_to_hsv')\nbefore = 'colorsys' in sys.modules\n"
            "value = hsv(0.0, 1.0, 0.0)\n"
            "print(before, 'colorsys' in sys.modules, value, hsv(0.0, 0.0, 1.0))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60, check=True)
    # Pure green is hue 1/3, pure blue hue 2/3, both of saturation 1 and value 1.
    assert out.stdout.split() == ["False", "True", f"({1 / 3},", "1.0,", "1.0)", f"({2 / 3},", "1.0,", "1.0)"]


def test_a_lazy_function_says_what_it_stands_for() -> None:
    function = lazy_function("math", "hypot")
    assert isinstance(function, LazyFunction) and repr(function) == "<lazy function math.hypot>"
    assert function(3.0, 4.0) == 5.0


def test_the_solve_reaches_its_deferred_functions_through_stand_ins() -> None:
    from planner.solving import solve
    from planner.transcription import blocks, codegen, stage_form

    assert repr(blocks.compiled) == "<lazy function planner.transcription.codegen.compiled>"
    assert repr(solve.stage_form) == "<lazy function planner.transcription.stage_form.stage_form>"
    assert callable(codegen.compiled) and callable(stage_form.stage_form)
