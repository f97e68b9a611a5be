"""The deferred import of :mod:`planner.lazy`."""

from __future__ import annotations

import subprocess
import sys

from planner.lazy import LazyModule, lazy_module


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
