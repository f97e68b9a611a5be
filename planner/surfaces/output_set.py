"""An output folder written as a set: probed before the work, locked while in use, filled all at once.

A solve writes several files that only make sense together (``summary.json`` describes
``solution.npz``, ``profile.csv`` and the figures). The promises kept here:

1. :func:`probe` checks, before any solving, that the folder the user named can be used:
   it is created if missing, and a path whose parent is a file, a dangling symbolic link, an
   existing file, a ``figures`` that is not a folder or a folder that refuses a test file is an
   :class:`~planner.errors.InputError` (one line, exit code 2) naming the path and the cause.
2. :func:`locked` holds an exclusive ``flock`` on the folder itself for the whole command, so a
   second command writing into the same folder is refused at once with one line instead of
   mixing its files with the first one's (no lock file is created; the lock is released when the
   process ends, however it ends).
3. :func:`write_set` writes the set into a hidden temporary folder inside the output folder
   (unique name, same file system) and moves the files into place only when every one of them
   has been written, ``summary.json`` last and the earlier run's summary and plan removed first.
   A failure while writing (a full disk, an I/O error) is an :class:`OutputError` (one line,
   exit code 1) and leaves the folder as it was, with no temporary file. The staging folder is
   inside ``--out`` rather than beside it so that nothing outside ``--out`` is touched, and it
   works where the parent of ``--out`` is not writable.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import os
import shutil
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path

from planner.errors import InputError, TetherplanError

STAGE_PREFIX = ".tetherplan-partial-"
"""Name prefix of the temporary folder a set is written into."""

LAST = ("summary.json",)
"""Files moved into place last (they describe the others)."""

STALE = ("summary.json", "profile.csv")
"""Files of an earlier run removed before the new set is moved in (the summary first)."""


class OutputError(TetherplanError):
    """Writing an output set failed midway (exit code 1); nothing of the new set was left behind."""


def _cause(exc: OSError) -> str:
    return exc.strerror or str(exc)


def probe(out: Path, flag: str = "--out") -> None:
    """Create ``out`` if needed and check that a set can be written there (see the module docstring).

    Raises
    ------
    InputError
        Naming ``out`` and the cause.
    """
    if out.is_symlink() and not out.exists():
        raise InputError(f"{flag} {out}: a symbolic link to {os.readlink(out)!r}, which does not exist")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except FileExistsError:
        raise InputError(f"{flag} {out} exists and is not a directory") from None
    except NotADirectoryError:
        raise InputError(f"{flag} {out}: a parent of it is a file, not a directory") from None
    except OSError as exc:
        raise InputError(f"{flag} {out} cannot be created ({_cause(exc)})") from None
    if not out.is_dir():
        raise InputError(f"{flag} {out} exists and is not a directory")
    figures = out / "figures"
    if (figures.exists() or figures.is_symlink()) and not figures.is_dir():
        raise InputError(f"{flag} {out}: {figures} exists and is not a directory")
    try:
        fd, name = tempfile.mkstemp(prefix=".tetherplan-probe-", dir=out)
        os.close(fd)
        os.unlink(name)
    except OSError as exc:
        raise InputError(f"{flag} {out} is not writable ({_cause(exc)})") from None


@contextlib.contextmanager
def locked(out: Path, flag: str = "--out") -> Iterator[None]:
    """Hold an exclusive lock on the folder ``out`` (which must exist) while the block runs.

    Raises
    ------
    InputError
        When another process holds it.
    """
    fd = os.open(out, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0) | getattr(os, "O_CLOEXEC", 0))
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            if exc.errno in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                raise InputError(f"{flag} {out} is in use by another tetherplan command; wait for it to "
                                 "finish or choose another folder") from None
            raise
        yield
    finally:
        os.close(fd)


def _files(folder: Path) -> list[Path]:
    return sorted(p.relative_to(folder) for p in folder.rglob("*") if p.is_file())


def write_set(out: Path, write: Callable[[Path], object]) -> list[Path]:
    """Run ``write(stage)`` on a fresh staging folder, then move what it wrote into ``out``.

    Returns the paths of the files now in ``out``, in the order they were moved.

    Raises
    ------
    OutputError
        When writing or moving fails; ``out`` then holds no file of the new set.
    """
    try:
        out.mkdir(parents=True, exist_ok=True)
        stage = Path(tempfile.mkdtemp(prefix=STAGE_PREFIX, dir=out))
    except OSError as exc:
        raise OutputError(f"cannot write the results to {out}: {_cause(exc)}") from None
    moved: list[Path] = []
    try:
        write(stage)
        files = _files(stage)
        ordered = [f for f in files if f.as_posix() not in LAST] + [f for f in files if f.as_posix() in LAST]
        for name in STALE:
            (out / name).unlink(missing_ok=True)
        for rel in ordered:
            target = out / rel
            target.parent.mkdir(parents=True, exist_ok=True)
            os.replace(stage / rel, target)
            moved.append(target)
    except OSError as exc:
        for path in moved:  # a failed move: take back what was moved so that no partial set stays
            path.unlink(missing_ok=True)
        where = f" ({exc.filename})" if getattr(exc, "filename", None) else ""
        raise OutputError(f"cannot write the results to {out}: {_cause(exc)}{where}; nothing was written") \
            from None
    finally:
        shutil.rmtree(stage, ignore_errors=True)
    return moved
