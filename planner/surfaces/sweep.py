"""Run a sweep: tasks to an executor, one JSON per finished run, the table assembled at the end.

Output directory layout::

    OUT/runs/run-NNNN.json   one record per run (parameters, status, error, metrics, CM history),
                             written atomically as the run finishes
    OUT/runs/run-NNNN.npz    the solution of an optimized run (warm starts, re-use)
    OUT/runs/run-NNNN.csv    the run's trajectory (``export_trajectories = true``)
    OUT/sweep.csv            one row per run, sorted by run index, units in the column names
    OUT/sweep.json           the sweep, its baseline and where every file is

``resume=True`` keeps every stored record that matches the sweep (same fingerprint and
parameters) and runs only the others. The baseline comparison (``cm_dev_baseline_max_m``)
differences the stored CM deviation histories at identical times, so it needs no re-run.
Every key of the records and every column of the table: ``docs/outputs.md``.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from planner.studies.sweep_spec import SweepSpec, spec_fingerprint
from planner.surfaces.sweep_executors import Chain, Task, TaskResult, check_options, execute, run_task

METRIC_COLUMNS: dict[str, tuple[str, ...]] = {
    "min_tension": ("min_tension_N", "min_tension_days"),
    "first_slack": ("first_slack_days", "slack"),
    "max_libration": ("max_libration_deg",),
    "spin_range": ("spin_min_n", "spin_max_n"),
    "cm_deviation_baseline": ("cm_dev_baseline_max_m",),
    "cm_deviation_reference": ("cm_dev_reference_max_km", "cm_dev_sim_max_km"),
    "station_keeping_dv": ("sk_delta_v_mps",),
    "objective": ("objective",),
    "status": ("solution_status", "solver_status"),
    "iterations": ("iterations",),
    "verification": ("verified", "kkt_worst", "sim_state_error_max", "sim_drift_max"),
}
"""Table columns of each metric group (units in the names)."""

RESOLVED_COLUMNS = ("spin_rate_n", "initial_length_m", "final_length_m", "reel_rate_mps", "duration_days",
                    "orbit")
CSV_DIGITS = 12


@dataclass(frozen=True)
class SweepResult:
    """What a sweep wrote: the table, the records (sorted by index) and how many runs it executed."""

    table_path: Path
    records: tuple[dict[str, Any], ...]
    executed: int


def _atomic_write(path: Path, data: bytes) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        with open(tmp, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:  # an interrupted write leaves neither a partial file nor the temporary
        tmp.unlink(missing_ok=True)
        raise


def _record_path(out: Path, run_id: str, suffix: str = ".json") -> Path:
    return out / "runs" / f"{run_id}{suffix}"


def stored_records(spec: SweepSpec, out: Path) -> dict[int, dict[str, Any]]:
    """The valid stored records of this sweep in ``out`` (by run index)."""
    found: dict[int, dict[str, Any]] = {}
    fingerprint = spec_fingerprint(spec)
    for run in spec.runs():
        path = _record_path(out, run.run_id)
        try:
            record = json.loads(path.read_text("utf-8"))
        except (OSError, ValueError):
            continue
        if record.get("fingerprint") == fingerprint and record.get("parameters") == dict(run.values):
            found[run.index] = record
    return found


def plan_chains(spec: SweepSpec, done: dict[int, dict[str, Any]], out: Path) -> list[Chain]:
    """Chains of the runs not in ``done``: each continuation chain cut into stretches of missing runs.

    A stretch starts from the stored solution of the last solved run before it in its chain,
    so a resumed optimized sweep warm-starts every run exactly as an uninterrupted one.
    """
    runs = spec.runs()
    chains: list[Chain] = []
    for chain in spec.chains():
        stretch: list[int] = []
        warm: bytes | None = None
        for idx in [*chain, None]:
            if idx is not None and idx not in done:
                stretch.append(idx)
                continue
            if stretch:
                chains.append(Chain(spec, tuple(runs[i] for i in stretch), warm))
                stretch = []
            if idx is not None and done[idx].get("solution_status") == "optimal":
                path = _record_path(out, runs[idx].run_id, ".npz")
                warm = path.read_bytes() if path.is_file() else warm
    return chains


def _store(spec: SweepSpec, out: Path, result: TaskResult) -> dict[str, Any]:
    record, blob, csv_bytes = result
    record = {**record, "fingerprint": spec_fingerprint(spec)}
    (out / "runs").mkdir(parents=True, exist_ok=True)
    if blob is not None:
        _atomic_write(_record_path(out, record["run_id"], ".npz"), blob)
    if csv_bytes is not None:
        _atomic_write(_record_path(out, record["run_id"], ".csv"), csv_bytes)
    _atomic_write(_record_path(out, record["run_id"]), json.dumps(record, indent=1).encode())
    return record


def _progress(total: int, show: bool | None) -> Any:
    from tqdm import tqdm

    enabled = sys.stderr.isatty() if show is None else show
    return tqdm(total=total, unit="run", desc="sweep", disable=not enabled or total == 0, leave=False)


def run_sweep(spec: SweepSpec, out: Path | str, executor: str = "process", workers: int | None = None,
              scheduler: str | None = None, resume: bool = False, progress: bool | None = None,
              task_fn: Callable[[Task], TaskResult] = run_task) -> SweepResult:
    """Run every (missing) run of ``spec`` and write the table; see the module docstring.

    ``progress`` shows a tqdm bar over runs (default: when stderr is a terminal). A failing
    run is recorded with its error; a :class:`KeyboardInterrupt` stops the sweep with every
    finished run already stored.
    """
    check_options(executor, workers, scheduler)
    out = Path(out)
    done = stored_records(spec, out) if resume else {}
    chains = plan_chains(spec, done, out)
    executed = 0
    with _progress(sum(len(c.runs) for c in chains), progress) as bar:
        for result in execute(chains, executor, workers, scheduler, task_fn):
            record = _store(spec, out, result)
            done[record["index"]] = record
            executed += 1
            bar.update(1)
    records = tuple(done[i] for i in sorted(done))
    out.mkdir(parents=True, exist_ok=True)
    table = write_table(spec, records, out)
    summary = {"sweep": spec.name, "description": spec.description, "source": spec.source, "mode": spec.mode,
               "base_problem": spec.base_problem, "runs": len(spec.runs()), "complete": len(records),
               "baseline_run": spec.runs()[spec.baseline_index()].run_id, "table": table.name,
               "failed": [r["run_id"] for r in records if r["status"] != "ok"]}
    _atomic_write(out / "sweep.json", json.dumps(summary, indent=1).encode())
    return SweepResult(table, records, executed)


def baseline_deviation_m(record: dict[str, Any], baseline: dict[str, Any] | None) -> float | None:
    """Largest ``|d_run(t) - d_base(t)|`` (m) over the stored times the two runs share."""
    if baseline is None or record.get("status") != "ok" or baseline.get("status") != "ok":
        return None
    a = np.asarray(record["metrics"].get("_cm_dev_m", []), float)
    b = np.asarray(baseline["metrics"].get("_cm_dev_m", []), float)
    n = min(len(a), len(b))
    if n == 0:
        return None
    return float(np.max(np.linalg.norm(a[:n] - b[:n], axis=1)))


def table_columns(spec: SweepSpec) -> list[str]:
    """Header of the sweep table."""
    extra = [p for p in spec.parameter_names if p not in RESOLVED_COLUMNS]
    metrics = [c for group in spec.metrics for c in METRIC_COLUMNS[group]]
    return ["run_id", "status", *extra, *RESOLVED_COLUMNS, *metrics, "error"]


def csv_cell(value: Any) -> str:
    """A table value as CSV text: empty for None, 1/0 for booleans, floats to :data:`CSV_DIGITS` digits."""
    if value is None:
        return ""
    if isinstance(value, bool):
        return "1" if value else "0"
    if isinstance(value, float):
        return "nan" if math.isnan(value) else format(value, f".{CSV_DIGITS}g")
    return str(value)


def table_rows(spec: SweepSpec, records: Sequence[dict[str, Any]]) -> list[dict[str, str]]:
    """One row per record (metrics blank for a failed run)."""
    by_index = {r["index"]: r for r in records}
    base = by_index.get(spec.baseline_index())
    rows = []
    for record in sorted(records, key=lambda r: r["index"]):
        values = {**record["parameters"], **record.get("metrics", {})}
        values["cm_dev_baseline_max_m"] = baseline_deviation_m(record, base)
        values.update(run_id=record["run_id"], status=record["status"], error=record.get("error", ""))
        rows.append({c: csv_cell(values.get(c)) for c in table_columns(spec)})
    return rows


def write_table(spec: SweepSpec, records: Sequence[dict[str, Any]], out: Path) -> Path:
    """Write ``sweep.csv`` atomically and return its path."""
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=table_columns(spec), lineterminator="\n")
    writer.writeheader()
    writer.writerows(table_rows(spec, records))
    path = out / "sweep.csv"
    _atomic_write(path, buf.getvalue().encode())
    return path
