"""Monte Carlo throughput: serially, on 2 local processes and on a Dask cluster of separate processes.

    python benchmarks/montecarlo_scaling.py [--plan results/deploy] [--uncertainty FILE]
                                            [--samples N] [--write results/montecarlo-scaling.md]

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
"""

from __future__ import annotations

import argparse
import json
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from machine_info import machine_summary

from planner.problem.uncertainty import load_uncertainty
from planner.studies.montecarlo import MonteCarloStudy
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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--plan", default=str(ROOT / "results" / "deploy"))
    parser.add_argument("--uncertainty", default=str(ROOT / "problems" / "uncertainty" / "default.toml"))
    parser.add_argument("--samples", type=int, default=1000)
    parser.add_argument("--write", metavar="FILE")
    args = parser.parse_args()
    plan = Path(args.plan)
    summary = json.loads((plan / "summary.json").read_text())
    unc = load_uncertainty(args.uncertainty, len(summary["masses_kg"]))
    study = MonteCarloStudy(unc, (plan / "solution.npz").read_bytes(), json.dumps(summary, sort_keys=True),
                            str(summary["problem"]))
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
