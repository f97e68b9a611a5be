"""Run a Monte Carlo on the sweep executors: one JSON per finished sample, the table and summary at the end.

Output directory layout::

    OUT/samples/sample-NNNNN.json   one record per sample (draws, outcomes, tension series), atomic
    OUT/samples.csv                 one row per sample, sorted by index: its draws and outcomes
    OUT/montecarlo.json             slack probability (Wilson 95 %), outcome quantiles, the inputs
    OUT/figures/*.png               tension percentile bands, outcome histograms, first-slack times

Every sample is a function of ``(seed, index)`` (:mod:`planner.studies.montecarlo_draws`), so every
executor writes the same table. ``resume=True`` keeps each stored record of the same study (same
fingerprint) and runs only the missing samples. Every column and key: ``docs/outputs.md``.
"""

from __future__ import annotations

import csv
import io
import json
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, cast

from planner.studies.montecarlo import MonteCarloStudy, run_sample, summarize
from planner.surfaces import signals
from planner.surfaces.atomic import write_bytes_atomic
from planner.surfaces.sweep import csv_cell
from planner.surfaces.sweep_executors import Chain, Task, TaskResult, check_options, execute


@dataclass(frozen=True)
class SampleRun:
    """One sample to run (the ``run`` of a :class:`~planner.surfaces.sweep_executors.Task`)."""

    index: int
    run_id: str


def run_sample_task(task: Task) -> TaskResult:
    """Execute one sample in a worker: its record (no solution, no trajectory file)."""
    study = cast(MonteCarloStudy, task.spec)
    record = run_sample(study, task.run.index)
    signals.raise_if_interrupted(f"in {task.run.run_id}")
    return record, None, None


def _record_path(out: Path, index: int) -> Path:
    return out / "samples" / f"sample-{index:05d}.json"


def stored_samples(study: MonteCarloStudy, out: Path, samples: int) -> dict[int, dict[str, Any]]:
    """The stored records of this study in ``out`` (by index)."""
    found: dict[int, dict[str, Any]] = {}
    fingerprint = study.fingerprint()
    for i in range(samples):
        try:
            record = json.loads(_record_path(out, i).read_text("utf-8"))
        except (OSError, ValueError):
            continue
        if record.get("fingerprint") == fingerprint and record.get("index") == i:
            found[i] = record
    return found


def _progress(total: int, show: bool | None) -> Any:
    import sys

    from tqdm import tqdm

    enabled = sys.stderr.isatty() if show is None else show
    return tqdm(total=total, unit="sample", desc="montecarlo", disable=not enabled or total == 0, leave=False)


def run_montecarlo(study: MonteCarloStudy, out: Path | str, samples: int, executor: str = "process",
                   workers: int | None = None, scheduler: str | None = None, resume: bool = False,
                   progress: bool | None = None) -> tuple[dict[str, Any], list[dict[str, Any]], int]:
    """Run every (missing) sample; write the table, the summary and return ``(summary, records, executed)``.

    A :class:`KeyboardInterrupt` stops the run with every finished sample already stored.
    """
    check_options(executor, workers, scheduler)
    out = Path(out)
    done = stored_samples(study, out, samples) if resume else {}
    chains = [Chain(study, (SampleRun(i, f"sample-{i:05d}"),)) for i in range(samples) if i not in done]
    fingerprint = study.fingerprint()
    (out / "samples").mkdir(parents=True, exist_ok=True)
    executed = 0
    with _progress(len(chains), progress) as bar:
        for record, _, _ in execute(chains, executor, workers, scheduler, run_sample_task):
            record = {**record, "fingerprint": fingerprint}
            write_bytes_atomic(_record_path(out, record["index"]), json.dumps(record, indent=1).encode())
            done[record["index"]] = record
            executed += 1
            bar.update(1)
    records = [done[i] for i in sorted(done)]
    write_table(records, out / "samples.csv")
    summary = _summary(study, records, samples)
    write_bytes_atomic(out / "montecarlo.json", json.dumps(summary, indent=1).encode())
    return summary, records, executed


def _summary(study: MonteCarloStudy, records: list[dict[str, Any]], samples: int) -> dict[str, Any]:
    unc = study.uncertainty
    plan = study.summary
    return {"plan": study.plan_name, "problem": plan.get("problem"), "uncertainty": unc.source,
            "description": unc.description, "model": {"name": unc.model.name, **unc.model.as_dict()},
            "seed": unc.seed, "requested_samples": samples, "complete": len(records),
            "tension_floor_N": plan.get("tension_min_N"), "station_keeping": unc.station_keeping.mode,
            "station_keeping_interval_days": unc.station_keeping.interval_days,
            **summarize(records), "fingerprint": study.fingerprint(),
            "failed": [r["sample_id"] for r in records if r.get("status") != "ok"],
            "files": ["samples.csv", "montecarlo.json", "samples/"]}


def table_columns(records: Sequence[dict[str, Any]]) -> list[str]:
    """Header of ``samples.csv``: index, status, the draws, the outcomes, the error."""
    ok = next((r for r in records if r.get("status") == "ok"), None)
    draws = list(ok["draws"]) if ok else []
    outcomes = list(ok["outcomes"]) if ok else []
    return ["sample", "status", *draws, *outcomes, "error"]


def write_table(records: Sequence[dict[str, Any]], path: Path) -> Path:
    """Write ``samples.csv`` atomically (one row per record, sorted by index)."""
    columns = table_columns(records)
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=columns, lineterminator="\n")
    writer.writeheader()
    for r in sorted(records, key=lambda x: x["index"]):
        values = {**r.get("draws", {}), **r.get("outcomes", {}), "sample": r["index"], "status": r["status"],
                  "error": r.get("error", "")}
        writer.writerow({c: csv_cell(values.get(c)) for c in columns})
    write_bytes_atomic(path, buf.getvalue().encode())
    return path
