"""A fresh ``tetherplan`` process timed from outside: wall time, its own CPU time, its exit code."""

from __future__ import annotations

import compileall
import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def byte_compile() -> None:
    """Byte-compile the package (``planner/**/__pycache__``), as installing it does: with
    ``PYTHONDONTWRITEBYTECODE`` set or in a fresh checkout, every process would otherwise compile
    each of the package's modules from source again (about 0.1 s of its start-up)."""
    compileall.compile_dir(ROOT / "planner", quiet=1)


def command() -> list[str]:
    """The ``tetherplan`` console script next to this interpreter, else ``python -m planner``."""
    script = Path(sys.executable).with_name("tetherplan")
    return [str(script)] if script.is_file() else [sys.executable, "-m", "planner"]


def timed(argv: list[str]) -> tuple[float, float, int]:
    """Wall time (s), CPU time (s, user + system) and exit code of one fresh process running ``argv``
    (in the repository's root)."""
    start = time.perf_counter()
    proc = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, cwd=ROOT)
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - start
    proc.returncode = os.waitstatus_to_exitcode(status)  # reaped here: Popen must not wait again
    return wall, usage.ru_utime + usage.ru_stime, proc.returncode
