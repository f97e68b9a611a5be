"""The figure files of a solve's results folder, named without importing matplotlib.

:mod:`planner.surfaces.plots` draws them; the export (:mod:`planner.surfaces.export`) and the
figure processes (:mod:`planner.surfaces.figure_process`) only need their names, which the
command's own process must know without loading the plotting stack.
"""

from __future__ import annotations

FIGURES = ("reels.png", "tensions.png", "attitude.png", "cm_path.png")
"""The files of ``figures/``, in the order :func:`planner.surfaces.plots.draw_all` draws and lists them."""
