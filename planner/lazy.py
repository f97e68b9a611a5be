"""Deferred import of a heavy numerical package, for the commands that never use it.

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
