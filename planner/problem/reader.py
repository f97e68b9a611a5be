"""Typed, key-tracking access to one table of a parsed problem file.

:class:`Table` wraps a ``dict`` produced by :mod:`tomllib` and hands out values with
their type and range checked; every failure is a :class:`planner.errors.ProblemFileError`
naming the file, the dotted key and what was expected. Keys that were never asked for
are reported by :meth:`Table.finish` as unknown (with a hint when only the unit suffix is
wrong). Used only by :mod:`planner.problem.files`.
"""

from __future__ import annotations

import difflib
import math
import os
import re
import stat
import tomllib
import unicodedata
from collections.abc import Callable, Iterable
from typing import Any

from planner.errors import ProblemFileError


def parse_toml(text: str, source: str, kind: str) -> dict[str, Any]:
    """Parse TOML text; a syntax error (with its line) or absurd nesting is a :class:`ProblemFileError`.

    ``kind`` names the file type in the message ("problem file", "sweep file").
    """
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        line = re.search(r"line (\d+)", str(exc))
        where = f"line {line.group(1)}" if line else "syntax"
        raise ProblemFileError(source, where, f"invalid TOML: {exc}") from None
    except RecursionError:
        raise ProblemFileError(source, "file", f"nested too deeply for a {kind}") from None
    except ValueError as exc:  # an integer literal beyond Python's 4300-digit conversion limit
        raise ProblemFileError(source, "file", f"a number too long to read ({str(exc)[:60]})") from None

_MAX_REPR = 40

CONTROL_CATEGORIES = frozenset({"Cc", "Cf", "Cs", "Co", "Cn", "Zl", "Zp"})
"""Unicode categories refused in strings: control and format characters (NUL, tab, ESC, bidi
overrides, ...), surrogates, private and unassigned code points, line and paragraph separators."""


def show(value: object) -> str:
    """A short one-line rendering of a user value for an error message."""
    text = repr(value)
    return text if len(text) <= _MAX_REPR else text[: _MAX_REPR - 3] + "..."


def type_name(value: object) -> str:
    """The TOML-ish name of a value's type, for error messages."""
    if isinstance(value, bool):
        return "a boolean"
    if isinstance(value, int | float):
        return "a number"
    if isinstance(value, str):
        return "a string"
    if isinstance(value, list):
        return "an array"
    if isinstance(value, dict):
        return "a table"
    return f"a {type(value).__name__}"


class Table:
    """One TOML table with the dotted prefix of its keys.

    Parameters
    ----------
    data
        The table as parsed by :mod:`tomllib`.
    path
        File name used in error messages.
    prefix
        Dotted name of the table (``""`` for the top level).
    """

    def __init__(self, data: dict[str, Any], path: str, prefix: str = "") -> None:
        self.data = data
        self.path = path
        self.prefix = prefix
        self.used: set[str] = set()
        self.known: set[str] = set()

    def key(self, name: str) -> str:
        """Dotted key of ``name`` in this table."""
        return f"{self.prefix}.{name}" if self.prefix else name

    def error(self, name: str, expected: str) -> ProblemFileError:
        """The error for key ``name`` of this table."""
        return ProblemFileError(self.path, self.key(name), expected)

    def has(self, name: str) -> bool:
        """Whether ``name`` is present (and mark it as a known key)."""
        self.known.add(name)
        return name in self.data

    def raw(self, name: str, required: bool = False) -> Any:
        """The raw value of ``name`` (``None`` if absent and not required)."""
        self.known.add(name)
        if name not in self.data:
            if required:
                stem = name.rsplit("_", 1)[0]
                for other in self.data:
                    if "_" in name and other.rsplit("_", 1)[0] == stem:
                        raise self.error(other, f"unknown unit suffix; expected {name}")
                typo = self._misspelt(name)
                if typo is not None:
                    raise self.error(typo, f"unknown key; did you mean {name}? ({name} is required)")
                raise self.error(name, "missing required key")
            return None
        self.used.add(name)
        return self.data[name]

    # -- scalars -----------------------------------------------------------------------

    def number(self, name: str, unit: str = "", required: bool = False, default: float | None = None,
               check: Callable[[float], bool] | None = None, what: str = "a number") -> float | None:
        """A finite real number (an integer is accepted, a boolean is not).

        ``check`` restricts the range; ``what`` describes the accepted range.
        """
        value = self.raw(name, required)
        if value is None:
            return default
        return self.check_number(name, value, unit, check, what)

    def check_number(self, name: str, value: Any, unit: str = "",
                     check: Callable[[float], bool] | None = None, what: str = "a number") -> float:
        """Validate one number found under ``name``."""
        suffix = f" ({unit})" if unit else ""
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise self.error(name, f"expected {what}{suffix}, got {type_name(value)} {show(value)}")
        try:
            number = float(value)
        except OverflowError:
            raise self.error(name, f"expected {what}{suffix}, got an integer too large for a float") from None
        if not math.isfinite(number):
            raise self.error(name, f"expected {what}{suffix}, got {show(value)} (not finite)")
        if check is not None and not check(number):
            raise self.error(name, f"expected {what}{suffix}, got {show(value)}")
        return number

    def positive(self, name: str, unit: str = "", required: bool = False,
                 default: float | None = None) -> float | None:
        """A finite number > 0."""
        return self.number(name, unit, required, default, lambda x: x > 0.0, "a positive number")

    def nonnegative(self, name: str, unit: str = "", required: bool = False,
                    default: float | None = None) -> float | None:
        """A finite number >= 0."""
        return self.number(name, unit, required, default, lambda x: x >= 0.0, "a number >= 0")

    def integer(self, name: str, low: int, high: int, default: int) -> int:
        """An integer in ``[low, high]``."""
        value = self.raw(name)
        if value is None:
            return default
        if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
            raise self.error(name, f"expected an integer in [{low}, {high}], got {show(value)}")
        return value

    def boolean(self, name: str, default: bool = False) -> bool:
        """A TOML boolean."""
        value = self.raw(name)
        if value is None:
            return default
        if not isinstance(value, bool):
            raise self.error(name, f"expected true or false, got {type_name(value)} {show(value)}")
        return value

    def string(self, name: str, required: bool = False, default: str | None = None) -> str | None:
        """A one-line string."""
        value = self.raw(name, required)
        if value is None:
            return default
        if not isinstance(value, str):
            raise self.error(name, f"expected a string, got {type_name(value)} {show(value)}")
        bad = next((c for c in value if unicodedata.category(c) in CONTROL_CATEGORIES), None)
        if bad is not None:
            what = "a line break" if bad in "\n\r\v\f\x1c\x1d\x1e\x85\u2028\u2029" else "a control character"
            raise self.error(name, f"expected a one-line string without control characters, found {what} "
                                   f"(U+{ord(bad):04X})")
        return value

    def choice(self, name: str, options: Iterable[str], default: str | None = None) -> str | None:
        """A string out of ``options``."""
        options = tuple(options)
        value = self.string(name, default=None)
        if value is None:
            return default
        if value not in options:
            raise self.error(name, f"expected one of {', '.join(options)}, got {show(value)}")
        return value

    # -- arrays ------------------------------------------------------------------------

    def numbers(self, name: str, count: int | None, unit: str = "", required: bool = False,
                check: Callable[[float], bool] | None = None, what: str = "a number",
                scalar_ok: bool = True) -> tuple[float, ...] | None:
        """An array of numbers (``count`` of them if given); a scalar is broadcast if allowed."""
        value = self.raw(name, required)
        if value is None:
            return None
        if not isinstance(value, list):
            if scalar_ok and count is not None and not isinstance(value, dict | str):
                return (self.check_number(name, value, unit, check, what),) * count
            shape = f"an array of {count} numbers" if count else "an array of numbers"
            raise self.error(name, f"expected {shape}, got {type_name(value)} {show(value)}")
        if count is not None and len(value) != count:
            raise self.error(name, f"expected {count} values (one per entry), got {len(value)}")
        if not value:
            raise self.error(name, "expected a non-empty array")
        out = []
        for i, item in enumerate(value):
            try:
                out.append(self.check_number(name, item, unit, check, what))
            except ProblemFileError as exc:
                raise self.error(f"{name}[{i + 1}]", exc.expected) from None
        return tuple(out)

    # -- quantities with a choice of unit ------------------------------------------------

    def quantity(self, stem: str, factors: dict[str, float], required: bool = False,
                 check: Callable[[float], bool] | None = None,
                 what: str = "a number") -> tuple[str, float] | None:
        """A quantity given under exactly one of ``stem_<unit>`` keys.

        Returns ``(unit, value_in_base_unit)`` with ``value * factors[unit]``; a factor of
        ``math.nan`` marks a unit the caller converts itself (the raw value is returned).
        """
        names = [f"{stem}_{u}" for u in factors]
        given = [n for n in names if self.has(n)]
        if len(given) > 1:
            raise self.error(given[1], f"give only one of {', '.join(given)}")
        if not given:
            for name in self.data:
                if name.rsplit("_", 1)[0] == stem and name not in names:
                    raise self.error(name, f"unknown unit suffix; expected one of {', '.join(names)}")
            if required:
                raise self.error(names[0], f"missing required key (one of {', '.join(names)})")
            return None
        unit = given[0][len(stem) + 1:]
        value = self.number(given[0], unit, True, None, check, what)
        assert value is not None
        factor = factors[unit]
        return unit, value if math.isnan(factor) else value * factor

    def table(self, name: str, required: bool = False) -> Table | None:
        """A sub-table (``None`` if absent and not required)."""
        value = self.raw(name, required)
        if value is None:
            return None
        if not isinstance(value, dict):
            raise self.error(name, f"expected a table [{self.key(name)}], got {type_name(value)}")
        return Table(value, self.path, self.key(name))

    def finish(self) -> None:
        """Reject every key that no getter asked for (unknown keys, wrong unit suffixes)."""
        for name in self.data:
            if name in self.used:
                continue
            raise self.error(name, self._unknown_hint(name))

    def _misspelt(self, name: str) -> str | None:
        """A key of the table that is not a known one and looks like ``name`` (difflib), if any."""
        strangers = [k for k in self.data if k not in self.known and len(k) <= 200]
        close = difflib.get_close_matches(name, strangers, n=1, cutoff=0.75)
        return close[0] if close else None

    def _unknown_hint(self, name: str) -> str:
        stem = name.rsplit("_", 1)[0]
        same_stem = sorted(k for k in self.known if k.rsplit("_", 1)[0] == stem and "_" in k)
        if same_stem and "_" in name and name not in self.known:
            return f"unknown unit suffix; expected one of {', '.join(same_stem)}"
        if name in self.known:
            return "not allowed here together with the other keys given"
        close = difflib.get_close_matches(name, sorted(self.known), n=1) if len(name) <= 200 else []
        hint = f"; did you mean {close[0]}?" if close else ""
        known = ", ".join(sorted(self.known)) or "none"
        return f"unknown key{hint} (accepted keys: {known})"


MAX_FILE_BYTES = 1_000_000
"""Problem and sweep files larger than this (bytes) are refused; at most this much is read."""


def read_bounded(path: str | os.PathLike[str], shown: str, kind: str = "problem file") -> str:
    """The UTF-8 text of a regular file of at most :data:`MAX_FILE_BYTES` bytes.

    The file is opened without blocking (a FIFO does not wait for a writer) and refused unless
    it is a regular file (a directory, FIFO, socket or device such as ``/dev/zero`` is never
    read); at most ``MAX_FILE_BYTES + 1`` bytes are read, so a file that grows while it is
    read is refused too.

    Raises
    ------
    ProblemFileError
        Naming ``file``: unreadable, not a regular file, too large or not UTF-8.
    """
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except OSError as exc:
        raise ProblemFileError(shown, "file", f"cannot be read ({exc.strerror or exc})") from None
    try:
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            raise ProblemFileError(shown, "file", f"not a regular file; a {kind} is a text file")
        chunks, size = [], 0
        while size <= MAX_FILE_BYTES:
            chunk = os.read(fd, MAX_FILE_BYTES + 1 - size)
            if not chunk:
                break
            chunks.append(chunk)
            size += len(chunk)
    except OSError as exc:
        raise ProblemFileError(shown, "file", f"cannot be read ({exc.strerror or exc})") from None
    finally:
        os.close(fd)
    if size > MAX_FILE_BYTES:
        raise ProblemFileError(shown, "file", f"larger than {MAX_FILE_BYTES} bytes; not a {kind}")
    try:
        return b"".join(chunks).decode("utf-8")
    except UnicodeDecodeError:
        raise ProblemFileError(shown, "file", "expected UTF-8 text") from None


def read_text(path: str | os.PathLike[str] | Any, shown: str) -> str:
    """The text of a file (:func:`read_bounded`) or of a packaged resource (``importlib.resources``)."""
    if isinstance(path, str | os.PathLike):
        return read_bounded(path, shown)
    try:  # a packaged resource (importlib.resources), part of the installation
        raw = path.read_bytes()
    except OSError as exc:
        raise ProblemFileError(shown, "file", f"cannot be read ({exc.strerror or exc})") from None
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError:
        raise ProblemFileError(shown, "file", "expected UTF-8 text") from None
