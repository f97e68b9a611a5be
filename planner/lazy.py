"""Deferred import of a heavy numerical package or a rarely used module, for the commands that never use it.

The physics layer writes each equation once, for CasADi symbols and numbers alike, so its
modules name ``casadi`` everywhere; yet validating a problem file (``tetherplan check``) needs
only their NumPy parts. ``ca = lazy_module("casadi")`` at the top of such a module gives an
object that imports the package at its first attribute access and then behaves like it:
each attribute, once looked up, is stored on the object, so later look-ups cost what a module
attribute does. Type checkers see the real module through a ``TYPE_CHECKING`` import::

    if TYPE_CHECKING:
        import casadi as ca
    else:
        ca = lazy_module("casadi")

A module that calls one function of a rarely used module by its bare name (the solve's stage
form, the compiled derivatives) uses ``lazy_function`` the same way: the stand-in imports the
module at its first call and then calls the function itself::

    if TYPE_CHECKING:
        from planner.transcription.stage_form import stage_form
    else:
        stage_form = lazy_function("planner.transcription.stage_form", "stage_form")

The ``TYPE_CHECKING`` import also keeps the dependency visible to the layer contract and the
cycle test (``tests/test_lint.py``).
"""

from __future__ import annotations

import importlib
from types import ModuleType
from typing import Any


class LazyModule:
    """Stands for the module ``name`` and imports it when an attribute is first asked for."""

    def __init__(self, name: str) -> None:
        self._lazy_name = name

    def __getattr__(self, attr: str) -> Any:
        # Called only for attributes not yet stored on the object.
        if attr.startswith("__") and attr.endswith("__"):
            raise AttributeError(attr)  # copy, pickle and introspection probes import nothing
        value = getattr(self.loaded(), attr)
        setattr(self, attr, value)
        return value

    def loaded(self) -> ModuleType:
        """The module itself (imported now if it is not yet)."""
        return importlib.import_module(self._lazy_name)

    def __repr__(self) -> str:
        return f"<lazy module {self._lazy_name!r}>"


def lazy_module(name: str) -> Any:
    """A :class:`LazyModule` for ``name``, typed ``Any`` for use as the module itself."""
    return LazyModule(name)


class LazyFunction:
    """Stands for the function ``name`` of the module ``module`` and imports the module at its first call."""

    def __init__(self, module: str, name: str) -> None:
        self._lazy_module = module
        self._lazy_name = name
        self._function: Any = None

    def __call__(self, *args: Any, **kwargs: Any) -> Any:
        if self._function is None:
            self._function = getattr(importlib.import_module(self._lazy_module), self._lazy_name)
        return self._function(*args, **kwargs)

    def __repr__(self) -> str:
        return f"<lazy function {self._lazy_module}.{self._lazy_name}>"


def lazy_function(module: str, name: str) -> Any:
    """A :class:`LazyFunction` for ``module.name``, typed ``Any`` for use as the function itself."""
    return LazyFunction(module, name)
