"""Named maneuver problems (TOML data files), installed as ``planner.problems``."""
