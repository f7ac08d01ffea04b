"""Markdown tables of result rows (the commands' and the demo's printed summaries)."""

from __future__ import annotations

from collections.abc import Iterable, Mapping

__all__ = ["markdown_table"]


def _fmt(value: object) -> str:
    if isinstance(value, float):
        return f"{value:.4f}"
    return str(value)


def markdown_table(rows: Iterable[Mapping[str, object]]) -> str:
    """A GitHub-flavoured markdown table of dict rows (floats to 4 decimals)."""
    rows = list(rows)
    if not rows:
        return ""
    columns: list[str] = []
    for row in rows:
        columns += [k for k in row if k not in columns]
    cells = [[_fmt(row.get(c, "")) for c in columns] for row in rows]
    widths = [max(len(c), *(len(r[i]) for r in cells)) for i, c in enumerate(columns)]

    def line(vals: list[str]) -> str:
        return "| " + " | ".join(v.ljust(w) for v, w in zip(vals, widths, strict=True)) + " |"

    sep = "|" + "|".join("-" * (w + 2) for w in widths) + "|"
    return "\n".join([line(columns), sep, *(line(r) for r in cells)])
