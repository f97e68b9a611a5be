"""Monte Carlo throughput: serially, on 2 local processes and on a Dask cluster of separate processes.

    python benchmarks/montecarlo_scaling.py [--plan results/deploy] [--uncertainty FILE]
                                            [--samples N] [--write results/montecarlo-scaling.md]
    python benchmarks/montecarlo_scaling.py --sample-timing [--rigid] [--plan ...] [--uncertainty FILE]

Runs the same ``N`` samples of a plan (default ``results/deploy``) under an uncertainty file
(default ``problems/uncertainty/default.toml``, truth model ``full``) three ways, each into a fresh
folder through :func:`planner.surfaces.montecarlo.run_montecarlo`:

1. ``serial``: in this process;
2. ``process``: a local pool of 2 worker processes;
3. ``dask``: a cluster started here as separate processes, ``dask scheduler`` on 127.0.0.1 and two
   ``dask worker`` processes of one thread each, reached by its address (``--scheduler``), then stopped.

It prints samples per second and the parallel efficiency ``rate / (2 rate_serial)`` of each, checks
that the three ``samples.csv`` are identical, and with ``--write`` writes the table as markdown.
Every time includes each worker's one-off preparation (loading the plan and replaying it in its
own model for the planned CM path).

``--sample-timing`` instead times samples 0-4 (or five from ``--first-sample``) one by one in this
process (after the one-off preparation): the median CPU time (``time.process_time``, what a sample
costs on a shared machine) and wall time of :func:`~planner.studies.montecarlo.run_sample`, split
into the flight (the closed-loop simulation, :func:`~planner.studies.montecarlo.fly`, timed on its
own, with the compilation of the sample's right-hand side and its maps) and the outcomes (the rest: fine-grid
tensions, CM deviation, delta-v, tension bands), with each sample's status, right-hand-side calls
and integration segments. ``--rigid`` makes the truth
model's tethers rigid, so a sample whose unilateral tethers would chatter and fail still runs its
whole span.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
from machine_info import machine_summary

from planner.problem.uncertainty import load_uncertainty
from planner.simulation.rhs import mapped_function, rhs_function
from planner.studies.montecarlo import MonteCarloStudy, _prepared, fly, run_sample
from planner.surfaces.montecarlo import run_montecarlo

ROOT = Path(__file__).resolve().parents[1]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _dask_cluster(workers: int) -> tuple[str, list[subprocess.Popen[bytes]]]:
    """Start ``dask scheduler`` and ``workers`` ``dask worker`` processes; their address and handles."""
    from dask.distributed import Client

    address = f"tcp://127.0.0.1:{_free_port()}"
    dask = str(Path(sys.executable).with_name("dask"))
    procs = [subprocess.Popen([dask, "scheduler", "--host", "127.0.0.1", "--port", address.rsplit(":", 1)[1],
                               "--no-dashboard"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    time.sleep(2.0)
    for _ in range(workers):
        cmd = [dask, "worker", address, "--nthreads", "1", "--nworkers", "1", "--no-dashboard"]
        procs.append(subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
    with Client(address, timeout=30) as client:
        client.wait_for_workers(workers, timeout=120)
    return address, procs


def _stop(procs: list[subprocess.Popen[bytes]]) -> None:
    for proc in reversed(procs):
        proc.terminate()
    for proc in procs:
        proc.wait(timeout=30)


TIMED_SAMPLES = 5
"""Samples timed one by one by ``--sample-timing``."""


def _cpu_wall(fn: Any) -> tuple[float, float, Any]:
    c0, w0 = time.process_time(), time.perf_counter()
    value = fn()
    return time.process_time() - c0, time.perf_counter() - w0, value


def _clear_compiled() -> None:
    rhs_function.cache_clear()
    mapped_function.cache_clear()


def sample_timing(study: MonteCarloStudy, label: str, first: int = 0) -> str:
    """Median CPU and wall time of :data:`TIMED_SAMPLES` single samples with their breakdown (markdown)."""
    prep_cpu, _, _ = _cpu_wall(lambda: _prepared(study))
    rows = []
    for i in range(first, first + TIMED_SAMPLES):
        # Each sample's formation (its drawn masses and areas) compiles its own right-hand side and
        # its maps; the caches are cleared before both timings, so that the flight includes that.
        _clear_compiled()
        cpu, wall, record = _cpu_wall(lambda i=i: run_sample(study, i))
        _clear_compiled()
        try:
            fly_cpu, _, (_, traj, _, _) = _cpu_wall(lambda i=i: fly(study, i))
            calls, segments = traj.rhs_calls, len(traj.dense.solutions)
        except Exception:  # the sample's own failure, recorded by run_sample
            fly_cpu, calls, segments = cpu, 0, 0
        status = "ok" if record["status"] == "ok" else "failed: " + record["error"].split(" (Hill")[0]
        rows.append((i, cpu, wall, fly_cpu, calls, segments, status))
        print(f"sample {i}: cpu {cpu:.3f} s, wall {wall:.3f} s, flight cpu {fly_cpu:.3f} s, {status}",
              flush=True)
    cpu_med = float(np.median([r[1] for r in rows]))
    wall_med = float(np.median([r[2] for r in rows]))
    fly_med = float(np.median([r[3] for r in rows]))
    load = os.getloadavg()
    by_status = []
    for name, keep in (("completed", lambda r: r[6] == "ok"), ("failed", lambda r: r[6] != "ok")):
        cpus = [r[1] for r in rows if keep(r)]
        if cpus:
            by_status.append(f"{len(cpus)} {name}: median CPU {float(np.median(cpus)):.2f} s")
    lines = [f"{label}: samples {first}-{first + TIMED_SAMPLES - 1}, median CPU {cpu_med:.2f} s, "
             f"wall {wall_med:.2f} s "
             f"(flight {fly_med:.2f} s CPU, outcomes {cpu_med - fly_med:.2f} s CPU; one-off preparation "
             f"{prep_cpu:.2f} s CPU; {', '.join(by_status)}); "
             f"load average {load[0]:.1f} / {load[1]:.1f} / {load[2]:.1f} on "
             f"{os.cpu_count()} cores; {machine_summary()}.", "",
             "| sample | CPU (s) | wall (s) | flight CPU (s) | outcomes CPU (s) | rhs calls | segments "
             "| status |",
             "|---|---|---|---|---|---|---|---|"]
    for i, cpu, wall, fly_cpu, calls, segments, status in rows:
        outcomes = f"{cpu - fly_cpu:.2f}" if calls else "-"
        lines.append(f"| {i} | {cpu:.2f} | {wall:.2f} | {fly_cpu:.2f} | {outcomes} | {calls} | {segments} "
                     f"| {status} |")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--plan", default=str(ROOT / "results" / "deploy"))
    parser.add_argument("--uncertainty", default=str(ROOT / "problems" / "uncertainty" / "default.toml"))
    parser.add_argument("--samples", type=int, default=1000)
    parser.add_argument("--write", metavar="FILE")
    parser.add_argument("--sample-timing", action="store_true",
                        help=f"time {TIMED_SAMPLES} single samples instead (median CPU and wall)")
    parser.add_argument("--rigid", action="store_true", help="with --sample-timing: rigid tethers")
    parser.add_argument("--first-sample", type=int, default=0, help="with --sample-timing: the first index")
    args = parser.parse_args()
    plan = Path(args.plan)
    summary = json.loads((plan / "summary.json").read_text())
    unc = load_uncertainty(args.uncertainty, len(summary["masses_kg"]))
    if args.rigid:
        unc = dataclasses.replace(unc, model=dataclasses.replace(unc.model, tethers="rigid"))
    study = MonteCarloStudy(unc, (plan / "solution.npz").read_bytes(), json.dumps(summary, sort_keys=True),
                            str(summary["problem"]))
    if args.sample_timing:
        tethers = "rigid" if args.rigid else unc.model.tethers
        label = (f"`{summary['problem']}` under `{Path(args.uncertainty).name}` (truth model "
                 f"`{unc.model.name}`, {tethers} tethers)")
        print(sample_timing(study, label, args.first_sample))
        return
    rows, tables = [], {}
    with tempfile.TemporaryDirectory() as tmp:
        for name, workers in (("serial", 1), ("process", 2), ("dask", 2)):
            procs: list[subprocess.Popen[bytes]] = []
            scheduler = None
            if name == "dask":
                scheduler, procs = _dask_cluster(workers)
            try:
                out = Path(tmp) / name
                start = time.perf_counter()
                result, _, _ = run_montecarlo(study, out, args.samples, executor=name,
                                              workers=None if name == "serial" else workers,
                                              scheduler=scheduler, progress=False)
                wall = time.perf_counter() - start
            finally:
                _stop(procs)
            tables[name] = (out / "samples.csv").read_text()
            rows.append((name, workers, wall, args.samples / wall, result["slack_samples"]))
            rate = args.samples / wall
            print(f"{name:8s} workers {workers}: {wall:8.1f} s, {rate:.4f} samples/s", flush=True)
    serial_rate = rows[0][3]
    identical = all(t == tables["serial"] for t in tables.values())
    lines = [f"Monte Carlo of `{summary['problem']}` under `{Path(args.uncertainty).name}` (truth model "
             f"`{unc.model.name}`), {args.samples} samples; {machine_summary()}.", "",
             "| executor | workers | wall time (s) | samples/s | parallel efficiency | slack samples |",
             "|---|---|---|---|---|---|"]
    for name, workers, wall, rate, slack in rows:
        eff = rate / (workers * serial_rate)
        lines.append(f"| {name} | {workers} | {wall:.1f} | {rate:.4f} | {eff:.2f} | {slack} |")
    lines += ["", f"samples.csv identical across executors: {'yes' if identical else 'NO'}"]
    text = "\n".join(lines)
    print(text)
    if args.write:
        Path(args.write).write_text(text + "\n")
    if not identical:
        sys.exit(1)


if __name__ == "__main__":
    main()
