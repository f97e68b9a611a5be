"""End to end: ``tetherplan solve NAME`` as a user runs it, one fresh process per run.

Usage::

    python benchmarks/end_to_end.py [--repeats 5] [--problems NAME ...] [--bench-intervals 1000]
                                    [--markdown results/benchmarks.md] [--solve-args ...]

Every named problem (or those given) is solved ``--repeats`` times, each time by a new process
``tetherplan solve NAME --out DIR --quiet`` (the console script of this interpreter's
environment), timed from outside from the start of the process to its exit. Each run's
``summary.json`` says where the time went (``timings``, ``docs/outputs.md``); the table gives
the median over the runs of the outside wall time and of every stage (medians of the stages do
not add up to the median total exactly). ``--bench-intervals`` adds bench-planar-deploy on those
meshes. The commands that solve nothing (``--help``, ``list``, ``check FILE``) are timed the same
way. With ``--markdown`` the table replaces the section :data:`HEADING` of that file (appended
when missing); the rest of the file is kept.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import tempfile
from pathlib import Path

from fresh_process import byte_compile, command, timed
from machine_info import machine_summary
from markdown_section import replace_section

from planner.problem.files import list_problems

ROOT = Path(__file__).resolve().parents[1]
HEADING = "## End to end: `tetherplan solve` in a fresh process"
BENCH = "bench-planar-deploy"
STAGES = (("startup_s", "start-up"), ("problem_load_s", "load"), ("reference_orbit_s", "orbit"),
          ("guess_s", "guess"), ("build_s", "build"), ("solve_s", "solve"), ("kkt_s", "KKT"),
          ("verification_s", "replay"), ("integration_s", "integr."), ("tension_grid_s", "tensions"),
          ("extreme_search_s", "extremes"), ("repair_analysis_s", "analysis"), ("repairs_s", "repairs"),
          ("export_s", "export"), ("figures_s", "figures"), ("total_s", "total"))
"""``timings`` keys shown, with their column heads."""


def solve_case(name: str, repeats: int, extra: list[str], scratch: Path) -> dict[str, object]:
    """``repeats`` fresh solves of ``name``; the medians of the wall time and of every stage."""
    load0 = os.getloadavg()[0]
    walls, cpus, runs = [], [], []
    for k in range(repeats):
        out = scratch / f"{name}{'-'.join([''] + extra)}-{k}"
        wall, cpu, code = timed([*command(), "solve", name, "--out", str(out), "--quiet", *extra])
        if not (out / "summary.json").is_file():
            raise SystemExit(f"tetherplan solve {name} {' '.join(extra)} exited {code} without a summary")
        data = json.loads((out / "summary.json").read_text(encoding="utf-8"))
        walls.append(wall)
        cpus.append(cpu)
        runs.append((code, data))
    row: dict[str, object] = {"problem": " ".join([name, *extra]), "wall_s": statistics.median(walls),
                              "min_s": min(walls), "cpu_s": statistics.median(cpus)}
    for key, _ in STAGES:
        values = [float(d["timings"][key]) for _, d in runs if d["timings"].get(key) is not None]
        row[key] = statistics.median(values) if values else float("nan")
    code, data = runs[-1]
    history = data.get("mesh_history") or [{"intervals": data["mesh"]["intervals"]}]
    row.update(meshes=" > ".join(str(h["intervals"]) for h in history), exit=code,
               verified=data["verified"], objective=data["objective"],
               load=f"{load0:.1f}-{os.getloadavg()[0]:.1f}")
    return row


def light_case(argv: list[str], repeats: int) -> dict[str, object]:
    """Median and minimum wall time of ``tetherplan ARGV`` (a command that solves nothing)."""
    runs = [timed([*command(), *argv]) for _ in range(repeats)]
    return {"command": " ".join(["tetherplan", *argv]), "wall_s": statistics.median(w for w, _, _ in runs),
            "min_s": min(w for w, _, _ in runs), "cpu_s": statistics.median(c for _, c, _ in runs),
            "exit": runs[-1][2]}


def _fmt(value: object) -> str:
    if isinstance(value, float):
        return "n/a" if value != value else f"{value:.3g}" if abs(value) < 100 else f"{value:.0f}"
    return str(value)


def markdown(rows: list[dict[str, object]], light: list[dict[str, object]], header: str) -> str:
    """The section: how it was measured, the solve table and the light commands."""
    heads = ["problem", "wall_s", "min_s", "cpu_s"] + [h for _, h in STAGES] + ["meshes", "verified",
                                                                               "objective", "load"]
    keys = ["problem", "wall_s", "min_s", "cpu_s"] + [k for k, _ in STAGES] + ["meshes", "verified",
                                                                              "objective", "load"]
    lines = [HEADING, "", header, "",
             "| " + " | ".join(heads) + " |", "|" + "---|" * len(heads)]
    lines += ["| " + " | ".join(_fmt(r[k]) if k != "objective" else f"{r[k]:.9g}" for k in keys) + " |"
              for r in rows]
    if light:
        lines += ["", "| command | wall_s | min_s | cpu_s | exit |", "|---|---|---|---|---|"]
        lines += [f"| `{r['command']}` | {_fmt(r['wall_s'])} | {_fmt(r['min_s'])} | {_fmt(r['cpu_s'])} "
                  f"| {r['exit']} |" for r in light]
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5, help="fresh processes per case (default 5)")
    parser.add_argument("--problems", nargs="*", default=None, help="named problems (default: all)")
    parser.add_argument("--bench-intervals", type=int, nargs="*", default=[],
                        help=f"also {BENCH} on these meshes (e.g. 1000)")
    parser.add_argument("--solve-args", nargs=argparse.REMAINDER, default=[],
                        help="further arguments of every solve (e.g. --codegen), last on the line")
    parser.add_argument("--markdown", type=Path, default=None, help="replace the section in this file")
    args = parser.parse_args()
    names = args.problems if args.problems is not None else [n for n, _ in list_problems()]
    header = (f"Machine: {machine_summary()}; load average {os.getloadavg()[0]:.1f} at the start. Produced "
              f"by `python benchmarks/end_to_end.py --repeats {args.repeats}"
              + "".join(f" --bench-intervals {n}" for n in args.bench_intervals)
              + (f" --solve-args {' '.join(args.solve_args)}" if args.solve_args else "") + "`: every case "
              f"solved {args.repeats} times, each by a fresh `tetherplan solve NAME --out DIR --quiet` "
              "process (the package byte-compiled first, as an installed package is); `wall_s` "
              "(median) and `min_s` timed from outside, start of the process to its "
              "exit, `cpu_s` the median CPU time (user and system) of the process; the other "
              "columns the medians of summary.json's `timings` (seconds; "
              "docs/outputs.md): start-up (interpreter and imports), problem load, reference orbit, "
              "guess simulation, build, solve, KKT check, the replays (of which integration, fine-grid "
              "tensions and the extreme search), repair analysis, the repair passes' wall time, export, "
              "figures and the process total, each summed over the passes; `meshes` the intervals of "
              "each pass of the last run.")
    rows: list[dict[str, object]] = []
    cases = [(name, list(args.solve_args)) for name in names]
    cases += [(BENCH, ["--intervals", str(n), *args.solve_args]) for n in args.bench_intervals]
    print(f"machine: {machine_summary()}", flush=True)
    byte_compile()
    with tempfile.TemporaryDirectory(prefix="tetherplan-e2e-") as tmp:
        for name, extra in cases:
            rows.append(solve_case(name, args.repeats, extra, Path(tmp)))
            print(markdown(rows[-1:], [], "").splitlines()[-1], flush=True)
    light = [light_case(argv, args.repeats) for argv in (["--help"], ["list"],
                                                         ["check", "problems/deploy.toml"])]
    section = markdown(rows, light, header)
    print(section)
    if args.markdown is not None:
        replace_section(args.markdown, HEADING, section)


if __name__ == "__main__":
    main()
