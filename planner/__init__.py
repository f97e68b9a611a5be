"""tetherplan: optimal deployment and retrieval of rotating tethered formations near Sun-Earth L2.

Layers (imports only downward): :mod:`planner.physics` (equations, no I/O),
:mod:`planner.planning` (problems, transcription, solve, simulator) and
:mod:`planner.surfaces` (CLI, exports, plots, sweeps).

Linear algebra runs single-threaded unless the caller sets ``OMP_NUM_THREADS`` before the
first import: the KKT systems here are small and banded, and the threads of the bundled BLAS
only add synchronisation. Measured on bench-planar-deploy at 40 intervals (2-core AMD EPYC,
idle): IPOPT solve median 1.77 s wall / 1.99 s CPU with the default threads, 0.76 s / 0.78 s
with one (``benchmarks/bench_solve.py``). Sweeps also run one solve per core.
"""

import os as _os

_os.environ.setdefault("OMP_NUM_THREADS", "1")

__version__ = "0.1.0"
