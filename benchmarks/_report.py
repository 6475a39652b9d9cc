"""The one place where a benchmark's markdown report is printed and written."""

from __future__ import annotations

import os


def write_report(lines, path: str, *, echo: bool = True) -> None:
    """Write the report `lines` (joined by newlines) to `path`, making its folder; print the
    report when `echo`, and the path written."""
    text = "\n".join(lines).rstrip("\n") + "\n"
    if echo:
        print(text)
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    with open(path, "w") as f:
        f.write(text)
    print(f"wrote {path}")
