"""C code generation of CasADi functions, compiled with the system compiler and cached on disk.

:func:`compiled` writes the C source of a list of functions (CasADi's code generator), names
the shared library after the SHA-256 of that source, compiles it once with ``$CC`` (default
``cc``) at ``-O1`` into the cache directory (``$TETHERPLAN_CACHE_DIR``, default
``~/.cache/tetherplan/codegen``) and loads the functions from it. The same functions on the
same mesh layout generate the same source, so a second build loads the library without
compiling. The compile goes to a temporary file renamed into place: an interrupted build
never leaves a half-written library behind.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

import casadi as ca

from planner.errors import InputError

FLAGS = ("-O1", "-fPIC", "-shared")
"""Compiler flags: -O1 keeps IEEE semantics (no reassociation), so the compiled functions
return the values of CasADi's virtual machine (tests/transcription/test_blocks.py). Measured on
bench-planar-deploy's interval template (2.2 MB of C): -O1 compiles in 10 s, -O2 in 47 s,
and their Hessians evaluate equally fast (15-21 ms per call at 40 intervals)."""


def cache_dir() -> Path:
    """Where compiled libraries are kept (``$TETHERPLAN_CACHE_DIR`` or ``~/.cache/tetherplan/codegen``)."""
    env = os.environ.get("TETHERPLAN_CACHE_DIR")
    return Path(env) if env else Path.home() / ".cache" / "tetherplan" / "codegen"


def cache_problem() -> str | None:
    """Why the cache directory cannot hold compiled libraries (``None`` when it can).

    Creates the directory if needed and writes and removes a test file in it.
    """
    directory = cache_dir()
    try:
        directory.mkdir(parents=True, exist_ok=True)
        fd, name = tempfile.mkstemp(prefix=".probe-", dir=directory)
        os.close(fd)
        os.unlink(name)
    except OSError as exc:
        return f"{directory} is not a writable directory ({exc.strerror or exc})"
    return None


def compiler() -> str:
    """The C compiler (``$CC`` or ``cc``); :class:`InputError` if there is none."""
    cc = os.environ.get("CC", "cc")
    found = shutil.which(cc)
    if found is None:
        raise InputError(f"code generation needs a C compiler: {cc!r} not found "
                         "(set CC, or solve without --codegen)")
    return found


def compiled(functions: list[ca.Function]) -> list[ca.Function]:
    """The ``functions`` compiled to C and loaded from the cached shared library (module docstring)."""
    gen = ca.CodeGenerator("tetherplan_blocks.c", {"with_header": False})
    for fn in functions:
        gen.add(fn)
    source = gen.dump()
    digest = hashlib.sha256(source.encode()).hexdigest()[:24]
    directory = cache_dir()
    library = directory / f"tp_{digest}.so"
    if not library.exists():
        cc = compiler()
        problem = cache_problem()
        if problem is not None:
            raise InputError(f"code generation: the cache {problem}; set TETHERPLAN_CACHE_DIR to a writable "
                             "directory, or solve without --codegen")
        with tempfile.TemporaryDirectory(dir=directory) as tmp:
            src = Path(tmp) / f"tp_{digest}.c"
            src.write_text(source)
            out = Path(tmp) / library.name
            run = subprocess.run([cc, *FLAGS, str(src), "-o", str(out), "-lm"], capture_output=True,
                                 text=True)
            if run.returncode != 0:
                last = (run.stderr.strip().splitlines() or ["no message"])[-1]
                raise InputError(f"code generation: {cc} failed: {last}")
            os.replace(out, library)
    return [ca.external(fn.name(), str(library)) for fn in functions]
