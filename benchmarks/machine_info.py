"""The CPU model and RAM of this machine, for the benchmark scripts' reports (Linux /proc)."""

from __future__ import annotations

import platform
from pathlib import Path


def cpu_and_ram(unknown_cpu: str | None = None) -> tuple[str, str]:
    """``(CPU model, "N.N GiB RAM")`` from /proc; ``unknown_cpu`` (default: the platform's name)
    and ``"RAM unknown"`` where /proc does not say."""
    cpu = unknown_cpu or platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
        mem_kb = next(int(line.split()[1]) for line in Path("/proc/meminfo").read_text().splitlines()
                      if line.startswith("MemTotal"))
        ram = f"{mem_kb / 2**20:.1f} GiB RAM"
    except (OSError, StopIteration, ValueError):
        ram = "RAM unknown"
    return cpu, ram


def machine_summary() -> str:
    """``"nproc N, CPU model, N.N GiB RAM, Python X.Y.Z"`` for the benchmark reports."""
    import os

    cpu, ram = cpu_and_ram()
    return f"nproc {os.cpu_count()}, {cpu}, {ram}, Python {platform.python_version()}"
