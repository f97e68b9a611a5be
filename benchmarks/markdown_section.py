"""One ``## `` section of a markdown file replaced in place (for the benchmark tables)."""

from __future__ import annotations

from pathlib import Path


def replace_section(path: Path, heading: str, section: str) -> None:
    """Put ``section`` in place of the file's ``heading`` section (up to the next ``## ``), or append it."""
    text = path.read_text(encoding="utf-8") if path.is_file() else ""
    lines = text.splitlines(keepends=True)
    if heading + "\n" in lines:
        start = lines.index(heading + "\n")
        end = next((i for i in range(start + 1, len(lines)) if lines[i].startswith("## ")), len(lines))
        rest = lines[end:]
        text = "".join(lines[:start]) + section + ("\n" + "".join(rest) if rest else "")
    else:
        text = text.rstrip("\n") + ("\n\n" if text else "") + section
    path.write_text(text, encoding="utf-8")
