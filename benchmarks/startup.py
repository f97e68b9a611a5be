"""Start-up: the commands that solve nothing, each timed as a fresh process.

Usage::

    python benchmarks/startup.py [--repeats 5] [--write [FILE]]

Each case (``tetherplan --help``, ``list``, ``check deploy``, ``check FILE``, an argument error,
and ``python -c "import numpy"`` as the floor every command pays) runs ``--repeats`` times, each
time a new process of this interpreter's environment, from the directory of the repository.
The table gives, per case, the median and the minimum of the wall time from the start of the
process to its exit, and the median CPU time (user plus system, from the process's resource
usage: what contention for the cores changes least), with the exit code and whether the process
imported CasADi, SciPy or matplotlib (asked of a separate run of the same command in the same
interpreter). ``--write`` puts the table in place of the section :data:`HEADING` of
``results/benchmarks.md`` (or FILE), appended when missing; the rest of the file is kept.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
from pathlib import Path

from fresh_process import byte_compile, command, timed
from machine_info import machine_summary
from markdown_section import replace_section

ROOT = Path(__file__).resolve().parents[1]
HEADING = "## Start-up"
HEAVY = ("casadi", "scipy", "matplotlib")
CASES: tuple[tuple[str, list[str]], ...] = (
    ("tetherplan --help", ["--help"]),
    ("tetherplan list", ["list"]),
    ("tetherplan check deploy", ["check", "deploy"]),
    ("tetherplan check problems/retrieve.toml", ["check", "problems/retrieve.toml"]),
    ("tetherplan check deploy --no-orbt (argument error)", ["check", "deploy", "--no-orbt"]),
)
"""Column label and ``tetherplan`` arguments of each case."""

NUMPY = ("python -c \"import numpy\"", [sys.executable, "-c", "import numpy"])

PROBE = ("import sys\nfrom planner.surfaces.cli.main import main\n"
         "try:\n    main(sys.argv[1:])\nexcept SystemExit:\n    pass\n"
         f"print(' '.join(m for m in {HEAVY!r} if m in sys.modules) or '-', file=sys.stderr)\n")


def heavy_imports(args: list[str]) -> str:
    """The heavy packages a run of ``tetherplan ARGS`` imports, space-separated (``-`` for none)."""
    proc = subprocess.run([sys.executable, "-c", PROBE, *args], capture_output=True, text=True, cwd=ROOT,
                          timeout=120)
    return proc.stderr.strip().splitlines()[-1] if proc.stderr.strip() else "?"


def measure(label: str, argv: list[str], repeats: int, heavy: str) -> dict[str, object]:
    """The row of one case: medians over ``repeats`` fresh processes."""
    runs = [timed(argv) for _ in range(repeats)]
    return {"case": label, "wall_s": statistics.median(r[0] for r in runs), "min_s": min(r[0] for r in runs),
            "cpu_s": statistics.median(r[1] for r in runs), "exit": runs[-1][2], "heavy": heavy}


def markdown(rows: list[dict[str, object]], header: str) -> str:
    """The section: how it was measured, then the table."""
    lines = [HEADING, "", header, "", "| case | wall_s (median) | min_s | cpu_s (median) | exit | imports |",
             "|---|---|---|---|---|---|"]
    lines += [f"| `{r['case']}` | {r['wall_s']:.3f} | {r['min_s']:.3f} | {r['cpu_s']:.3f} | {r['exit']} | "
              f"{r['heavy']} |" for r in rows]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5, help="fresh processes per case (default 5)")
    parser.add_argument("--write", type=Path, nargs="?", const=ROOT / "results" / "benchmarks.md",
                        default=None, help="replace the section in this file (default results/benchmarks.md)")
    args = parser.parse_args(argv)
    byte_compile()
    load0 = os.getloadavg()[0]
    rows = [measure(label, [*command(), *cmd], args.repeats, heavy_imports(cmd)) for label, cmd in CASES]
    rows.append(measure(NUMPY[0], NUMPY[1], args.repeats, "-"))
    header = (f"Machine: {machine_summary()}; load average {load0:.1f} at the start and "
              f"{os.getloadavg()[0]:.1f} at the end. Produced by `python benchmarks/startup.py --repeats "
              f"{args.repeats} --write`: each case run {args.repeats} times, each a fresh process started "
              "from the repository's directory (the package byte-compiled first, as an installed package "
              "is); wall time from the start of the process to its exit "
              "(median and minimum), CPU time (user + system) from the process's resource usage; "
              "`imports`: which of CasADi, SciPy and matplotlib the command loaded (`-`: none).")
    section = markdown(rows, header)
    print(section)
    if args.write is not None:
        replace_section(args.write, HEADING, section)


if __name__ == "__main__":
    main()
