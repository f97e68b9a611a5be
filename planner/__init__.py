"""tetherplan: optimal deployment and retrieval of rotating tethered formations near Sun-Earth L2.

Layers (imports only downward): :mod:`planner.physics` (equations, no I/O),
:mod:`planner.planning` (problems, transcription, solve, simulator) and
:mod:`planner.surfaces` (CLI, exports, plots, sweeps).
"""

__version__ = "0.1.0"
