"""Small helpers that turn computed results into tables for the book."""

from __future__ import annotations

from collections.abc import Sequence

__all__ = ["markdown_table"]


def markdown_table(headers: Sequence[str], rows: Sequence[Sequence], formats=None) -> str:
    """A Markdown table; ``formats`` maps a column index to a format string such as ``"{:.3f}"``.

    Display it in a notebook with ``IPython.display.Markdown``.
    """
    headers = [str(h) for h in headers]
    if any(len(row) != len(headers) for row in rows):
        raise ValueError("every row must have one entry per header")
    formats = formats or {}

    def cell(j, value):
        if j in formats and value is not None and not isinstance(value, str):
            return formats[j].format(value)
        return "" if value is None else str(value)

    lines = ["| " + " | ".join(headers) + " |", "|" + "---|" * len(headers)]
    lines += ["| " + " | ".join(cell(j, v) for j, v in enumerate(row)) + " |" for row in rows]
    return "\n".join(lines)
