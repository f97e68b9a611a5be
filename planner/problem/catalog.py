"""The named problems: where their files are and what they say, read without the model.

A named maneuver is ``NAME.toml`` in the installed ``planner.problems`` package data, else in
the repository's ``problems/``. Listing them reads each file's ``description`` with
:mod:`tomllib` only, so ``tetherplan list`` needs none of the numerical stack.
"""

from __future__ import annotations

import importlib.resources
import re
import tomllib
from pathlib import Path
from typing import Any

from planner.errors import InputError

NAME_PATTERN = re.compile(r"^[a-z0-9][a-z0-9-]{0,63}$")
"""Problem names: lower-case letters, digits and hyphens."""

_PACKAGE = "planner.problems"
_REPO_PROBLEMS = Path(__file__).resolve().parents[2] / "problems"


def packaged_file(name: str) -> Any | None:
    """The packaged ``NAME.toml`` (``importlib.resources``), else the repository's copy."""
    try:
        resource = importlib.resources.files(_PACKAGE).joinpath(f"{name}.toml")
        if resource.is_file():
            return resource
    except (ModuleNotFoundError, OSError):
        pass
    candidate = _REPO_PROBLEMS / f"{name}.toml"
    return candidate if candidate.is_file() else None


def problem_path(name: str) -> str:
    """The file behind a named problem (raises InputError for an unknown name)."""
    resource = packaged_file(name) if NAME_PATTERN.match(name) else None
    if resource is None:
        known = ", ".join(n for n, _ in list_problems())
        raise InputError(f"unknown problem {name[:40]!r}; known problems: {known} (or give a file path)")
    return str(resource)


def list_problems() -> list[tuple[str, str]]:
    """The named problems as ``(name, one-line description)``, sorted by name."""
    found: dict[str, Any] = {}
    for folder in problem_folders():
        for entry in folder.iterdir():
            stem = entry.name[: -len(".toml")] if entry.name.endswith(".toml") else ""
            if stem and NAME_PATTERN.match(stem) and stem not in found:
                found[stem] = entry
    out = []
    for stem in sorted(found):
        try:
            description = tomllib.loads(found[stem].read_text("utf-8")).get("description", "")
        except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError):
            description = "(unreadable problem file)"
        out.append((stem, str(description).splitlines()[0] if description else ""))
    return out


def problem_folders() -> list[Any]:
    folders: list[Any] = []
    try:
        folders.append(importlib.resources.files(_PACKAGE))
    except ModuleNotFoundError:
        pass
    if _REPO_PROBLEMS.is_dir():
        folders.append(_REPO_PROBLEMS)
    return folders


def safe_name(text: str) -> str:
    """A name safe to use as one path component under an output directory.

    Strips directory parts (``/`` and ``\\``), lower-cases, maps every character outside
    ``[a-z0-9-]`` to ``-``, collapses and trims hyphens and truncates to 64 characters;
    an empty result becomes ``"problem"``. The result never contains ``/``, ``..`` or a
    leading ``-``.
    """
    base = re.split(r"[/\\]", text)[-1].lower()
    if base.endswith(".toml"):
        base = base[: -len(".toml")]
    cleaned = re.sub(r"[^a-z0-9-]+", "-", base)
    cleaned = re.sub(r"-{2,}", "-", cleaned).strip("-")[:64].strip("-")
    return cleaned or "problem"
