"""Results folders: where ``tetherplan solve`` writes one by default, and reading one back.

A solve writes into :func:`default_out_dir` (``tetherplan-out/NAME/`` under the current
directory) unless told otherwise, never into the repository's committed ``results/``
(``benchmarks/refresh_results.py`` refreshes those explicitly). Every reader that works from
a folder (the ``plot``, ``export`` and ``animate`` commands and their Python functions) goes
through these helpers, so a missing or unreadable file is one :class:`~planner.errors.InputError`
that says what to run.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from planner.errors import InputError

if TYPE_CHECKING:
    from planner.solving.solution import Solution

DEFAULT_OUT_DIR = "tetherplan-out"
"""The folder, under the current directory, that solves and sweeps write into by default."""


def default_out_dir(*parts: str) -> Path:
    """The default output folder ``tetherplan-out/<parts...>`` (relative to the current directory)."""
    return Path(DEFAULT_OUT_DIR, *parts)


def _folder(folder: str | Path, *names: str) -> Path:
    out = Path(folder)
    if not out.is_dir():
        raise InputError(f"{out} is not a directory: give a results folder written by tetherplan solve")
    missing = [name for name in names if not (out / name).is_file()]
    if missing:
        raise InputError(f"{out} has no {' or '.join(missing)}: run tetherplan solve with --out {out} first")
    return out


def load_summary(folder: str | Path) -> dict[str, Any]:
    """The ``summary.json`` of a results folder."""
    path = _folder(folder, "summary.json") / "summary.json"
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise InputError(f"{path}: cannot read the summary ({exc}); solve again to rewrite it") from exc
    if not isinstance(data, dict) or "problem" not in data or "units" not in data:
        raise InputError(f"{path} is not a summary written by tetherplan solve (no problem or units)")
    return data


def load_results(folder: str | Path) -> tuple[Solution, dict[str, Any]]:
    """The solution and summary of a results folder."""
    from planner.solving.solution import Solution  # SciPy and CasADi: only for the readers that need it

    out = _folder(folder, "solution.npz", "summary.json")
    data = load_summary(out)
    try:
        solution = Solution.load(out / "solution.npz")
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise InputError(f"{out}: cannot read the results ({exc}); solve again to rewrite them") from exc
    return solution, data


def load_profile(folder: str | Path) -> dict[str, np.ndarray]:
    """The columns of ``profile.csv`` by header name (SI and named units, one row per line).

    Only a verified solve writes ``profile.csv``; a folder without it holds no plan to export.
    """
    out = Path(folder)
    if out.is_dir() and not (out / "profile.csv").is_file() and (out / "summary.json").is_file():
        status = load_summary(out).get("status")
        raise InputError(f"{out} has no profile.csv: its solve is {status}, not a verified optimum, so it "
                         "holds no plan; solve it again (e.g. with more --intervals)")
    path = _folder(out, "profile.csv") / "profile.csv"
    try:
        with path.open(encoding="utf-8") as stream:
            header = stream.readline().strip().split(",")
            table = np.loadtxt(stream, delimiter=",", ndmin=2)
    except (OSError, ValueError) as exc:
        raise InputError(f"{path}: cannot read the plan ({exc}); solve again to rewrite it") from exc
    if table.shape[1] != len(header) or table.shape[0] < 2:
        raise InputError(f"{path}: {table.shape[0]} rows of {table.shape[1]} values under {len(header)} "
                         "header names; solve again to rewrite it")
    return {name: table[:, j] for j, name in enumerate(header)}
