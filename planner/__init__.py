"""tetherplan: optimal deployment and retrieval of rotating tethered formations near Sun-Earth L2.

Seven layers, imports only downward (top first; ``pyproject.toml`` holds the contract):
:mod:`planner.surfaces` (CLI, exports, plots, executors), :mod:`planner.studies` (sweeps as
data), :mod:`planner.solving` (solve, KKT check, verification, repair), :mod:`planner.transcription`
(Radau collocation into an NLP), :mod:`planner.simulation` (the forward simulator),
:mod:`planner.problem` (problem files and specifications) and :mod:`planner.physics` (the
model's equations, no I/O). :mod:`planner.errors` holds the typed errors every layer raises.

The Python API (``docs/python-api.md``) is re-exported here lazily, so that ``import planner``
loads no numerical package: ``planner.load(name_or_path)`` and ``planner.parse(text)`` give a
:class:`~planner.surfaces.api.Maneuver` (``.replace(...)``, ``.solve(...)``),
``planner.load_results(folder)`` a :class:`~planner.surfaces.api_result.Result`,
``planner.sweep(file)`` runs a sweep, ``planner.list_problems()`` lists the named maneuvers,
``planner.write_oem(folder)`` and ``planner.animate(folder)`` export a results folder, and
``planner.QUANTITIES`` names what ``Result.sample`` gives, with units.

Linear algebra runs single-threaded unless the caller sets ``OMP_NUM_THREADS`` before the
first import: the KKT systems here are small and banded, and the threads of the bundled BLAS
only add synchronisation. Measured on bench-planar-deploy at 40 intervals (2-core AMD EPYC,
idle): IPOPT solve median 1.77 s wall / 1.99 s CPU with the default threads, 0.76 s / 0.78 s
with one (``benchmarks/bench_solve.py``). Sweeps also run one solve per core.
"""

import os as _os

_os.environ.setdefault("OMP_NUM_THREADS", "1")

__version__ = "0.1.0"

_API = ("load", "parse", "load_results", "sweep", "Maneuver", "Result", "Motion", "QUANTITIES")
_LAZY = {**dict.fromkeys(_API, "planner.surfaces.api"),
         "list_problems": "planner.problem.files", "write_oem": "planner.surfaces.oem",
         "animate": "planner.surfaces.animation"}
"""The public API: name -> the module that defines it (imported on first use)."""

__all__ = ["__version__", *_LAZY]


def __getattr__(name: str) -> object:
    if name in _LAZY:
        import importlib

        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'planner' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))
