"""Surfaces: command-line interface, exports, plots and sweeps."""
