"""The figures of ``tetherplan solve`` drawn by a process started before the solve, two at a time.

Drawing the four figures in the command's own process cost about 1 s on an idle machine, after
everything else: 0.3 s to import matplotlib, 0.05 s for the first figure's fonts and parsers and
0.6 s of drawing, one figure after another. Here :func:`started` forks (Linux, the ``fork`` start
method) one figure process as the command begins, after its own imports and before it takes the
folder's lock. The process imports matplotlib and :mod:`planner.surfaces.plots` and draws
:func:`~planner.surfaces.plots.warm_up`'s throw-away figure while the command builds and solves
on the other core (one process: the command keeps a core to itself), then waits. Once the
results are written, :meth:`FigureProcess.draw` sends it the folder and the summary; it reads
``solution.npz`` from the folder, samples the curves, forks a helper for each group of
:data:`GROUPS` after the first (a copy of itself: matplotlib loaded and warm, the curves
sampled), draws the first group itself, waits for the helpers and answers with the paths or with
the cause of a failure. The drawers write into ``figures/``, every PNG atomically and byte for
byte what the command's own process would draw. The command waits for the answer:
``timings.figures_s`` is that wait.

The processes are the command's: they ignore SIGINT and SIGTERM (a signal to the whole process
group, a Ctrl-C, reaches the command, which stops them or lets them finish the figures it
waits for), exit once they have answered, and are stopped when the command leaves
:func:`started` whatever its outcome (one that is drawing is waited for, so that no temporary
file stays behind), so none outlives it; if the command itself is killed, an idle figure
process sees its pipe close and exits. A failure of any drawer is one :class:`FigureFailure`
naming the cause, once every drawer has finished. Where ``fork`` is not available, in a daemonic
process (which may not start others), with a single CPU or when the fork fails, :func:`started`
gives ``None`` and the figures are drawn in the command's process.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import signal
from collections.abc import Iterator, Sequence
from multiprocessing.connection import Connection
from pathlib import Path
from typing import TYPE_CHECKING, Any

from planner.surfaces.figure_files import FIGURES

if TYPE_CHECKING:
    from planner.surfaces.plots import Curves

GROUPS: tuple[tuple[str, ...], ...] = (("reels.png", "tensions.png"), ("attitude.png", "cm_path.png"))
"""The figures each drawer draws at the same time: two groups of about equal cost (0.28 and
0.26 s of CPU for the bench problem), one per core of a two-core machine."""

SIGNALS = (signal.SIGINT, signal.SIGTERM)
"""The signals the figure processes leave to the command (held while the first one starts, so
that it ignores them before any can arrive)."""

FINISH_S = 60.0
"""Longest wait, when the command stops while its figures are being drawn, for the drawers to
finish (they take well under a second)."""


class FigureFailure(Exception):
    """A drawer could not draw its figures; the message is the cause."""


def failure_cause(exc: BaseException) -> str:
    """The cause an error of the drawing gives the user: an OS error's text, else the message."""
    if isinstance(exc, OSError) and exc.strerror:
        return exc.strerror
    return str(exc) or type(exc).__name__


def _ended(process: multiprocessing.process.BaseProcess, which: str) -> str:
    """The cause for a drawer (``which``: what it is) that ended without answering."""
    process.join(timeout=FINISH_S)
    code = process.exitcode
    how = f"signal {-code}" if code is not None and code < 0 else f"exit code {code}"
    return f"{which} ended ({how})"


class FigureProcess:
    """The figure process of one command (see the module docstring)."""

    def __init__(self, groups: Sequence[Sequence[str]] = GROUPS) -> None:
        context = multiprocessing.get_context("fork")
        self._groups = tuple(tuple(names) for names in groups)
        self._connection, theirs = context.Pipe()
        self._process = context.Process(target=_serve, args=(theirs, self._connection, self._groups),
                                        name="tetherplan-figures")
        self._drawing = False
        held = signal.pthread_sigmask(signal.SIG_BLOCK, SIGNALS)
        try:
            try:
                self._process.start()  # it ignores SIGNALS, then unblocks them
            finally:
                theirs.close()
                signal.pthread_sigmask(signal.SIG_SETMASK, held)  # a signal held meanwhile arrives here
        except BaseException:
            self.close()
            raise

    def draw(self, out: Path, data: dict[str, Any]) -> list[Path]:
        """Draw every figure into ``out/figures`` from ``out/solution.npz`` and ``data`` (the
        summary); returns the paths in the order of :data:`FIGURES`.

        Raises
        ------
        FigureFailure
            With the first cause, once every drawer has finished.
        """
        try:
            self._connection.send((str(out), data))
            self._drawing = True  # until it answers: an interrupted command waits for the figures
            kind, value = self._connection.recv()
        except (EOFError, OSError):
            self._drawing = False
            raise FigureFailure(_ended(self._process, "the figure process")) from None
        self._drawing = False
        self.close()
        if kind != "drawn":
            raise FigureFailure(str(value))
        return sorted((Path(p) for p in value), key=lambda p: FIGURES.index(p.name))

    def close(self) -> None:
        """Stop the process and wait for it (idempotent); one that is drawing is left to finish
        (at most :data:`FINISH_S`)."""
        if self._drawing:
            self._process.join(timeout=FINISH_S)
        self._connection.close()
        if self._process.pid is not None:
            if self._process.is_alive():
                self._process.kill()  # SIGKILL: it ignores the others
            self._process.join()


def available() -> bool:
    """Whether a figure process can be started here: ``fork``, not daemonic, more than one CPU."""
    if "fork" not in multiprocessing.get_all_start_methods() or multiprocessing.current_process().daemon:
        return False
    cpus = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1
    return cpus > 1


@contextlib.contextmanager
def started() -> Iterator[FigureProcess | None]:
    """Start the figure process for the block and stop it when the block ends (``None`` where it
    is not :func:`available` or cannot be started)."""
    try:
        process = FigureProcess() if available() else None
    except OSError:  # no process to be had (a limit on processes, no memory): drawn here
        process = None
    if process is None:
        yield None
        return
    try:
        yield process
    finally:
        process.close()


def _serve(connection: Connection, command_end: Connection, groups: tuple[tuple[str, ...], ...]) -> None:
    """The body of the figure process: get ready, wait for one job, draw it with helpers, answer."""
    command_end.close()  # so that the pipe closes when the command ends
    for s in SIGNALS:
        signal.signal(s, signal.SIG_IGN)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, SIGNALS)
    try:
        from planner.surfaces import plots  # matplotlib, while the command solves

        plots.warm_up()
        ready: str | None = None
    except Exception as exc:  # reported with the job: the command then says why
        ready = failure_cause(exc)
    try:
        folder, data = connection.recv()
    except (EOFError, OSError):  # the command ended without figures
        return
    if ready is not None:
        connection.send(("failed", ready))
        return
    from planner.solving.solution import Solution

    try:
        out = Path(folder)
        curves = plots.Curves(Solution.load(out / "solution.npz"), data)
    except Exception as exc:
        connection.send(("failed", failure_cause(exc)))
        return
    context = multiprocessing.get_context("fork")
    helpers = []
    here = [groups[0]]
    for names in groups[1:]:  # copies of this process, the curves sampled, matplotlib loaded and warm
        ours, theirs = context.Pipe(duplex=False)
        helper = context.Process(target=_draw, args=(theirs, ours, out, curves, data, names),
                                 name="tetherplan-figures", daemon=True)
        try:
            helper.start()
        except OSError:  # no second process to be had: this one draws the group too
            ours.close()
            here.append(names)
            continue
        finally:
            theirs.close()
        helpers.append((names, helper, ours))
    answers = [_drawn(out, curves, data, names) for names in here]
    for names, helper, ours in helpers:
        try:
            answers.append(ours.recv())
        except (EOFError, OSError):
            answers.append(("failed", _ended(helper, f"the process drawing {', '.join(names)}")))
        helper.join()
    causes = [value for kind, value in answers if kind != "drawn"]
    if causes:
        connection.send(("failed", causes[0]))
    else:
        connection.send(("drawn", [path for _, value in answers for path in value]))


def _drawn(out: Path, curves: Curves, data: dict[str, Any], names: Sequence[str]) -> tuple[str, Any]:
    """Draw ``names`` into ``out/figures``: ``("drawn", paths)`` or ``("failed", cause)``."""
    from planner.surfaces import plots

    try:
        paths = plots.draw(out / "figures", curves, data, names)
    except Exception as exc:
        return "failed", failure_cause(exc)
    return "drawn", [str(p) for p in paths]


def _draw(connection: Connection, worker_end: Connection, out: Path, curves: Curves, data: dict[str, Any],
          names: Sequence[str]) -> None:
    """The body of a helper: draw ``names`` and send the answer to the figure process.

    It keeps open (unused) the copy it inherited of the figure process's end of the command's
    pipe, so that the command sees that pipe close only once every drawer is gone, even when the
    figure process dies first.
    """
    worker_end.close()
    answer = _drawn(out, curves, data, names)
    with contextlib.suppress(OSError):  # the figure process is gone: the command says so
        connection.send(answer)
