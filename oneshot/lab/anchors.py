"""Chapter 7's table of published Hopper anchors beside the book's own rows.

The table holds numbers only: the data, the steps and the return each source
reports.  What a number means and where it is written, too long for a cell,
goes in the notes under the table, one per row, so that the table fits the
text column and every figure keeps its source.
"""

import re
from collections.abc import Sequence

from oneshot.lab.reporting import markdown_name, markdown_table
from oneshot.published import Anchor

HEADER = ("method", "Hopper", "demos", "env. steps (millions)", "mean return", "std")
"""The anchors table's columns: the task's version, the expert trajectories given (0 for
RL), the steps, and the return with its spread over episodes, where the source gives them."""


def book_row(method: str, task: str, demonstrations: int, env_steps: float,
             mean_return: float, return_std: float | None, note: str,
             table: str) -> Anchor:
    """One of the book's own results as a row of the anchors table.

    ``table`` is the label of the chapter's table that reports it, which the
    row's note cites in place of a paper.
    """
    return Anchor(f"this book: {method}", "", task, demonstrations, env_steps, mean_return,
                  return_std, False, note, f"{{numref}}`{table}`")


def _method(entry: Anchor) -> str:
    return f"{entry.method} {{cite:p}}`{entry.citation}`" if entry.citation else entry.method


def _return(entry: Anchor) -> str | float | None:
    if entry.approximate and entry.mean_return is not None:
        # "about 1,000" in the source: no decimals it did not give
        return f"≈ {entry.mean_return:,.0f}"
    return entry.mean_return


def anchors_markdown(rows: Sequence[Anchor]) -> str:
    """The anchors as a Markdown table: a blank cell is what the source does not give.

    The version column is the task's version alone (``v3`` of ``Hopper-v3``),
    so that the numbers keep the width.
    """
    cells = [(_method(entry), entry.task.removeprefix("Hopper").removeprefix("-"),
              entry.demonstrations, None if entry.env_steps is None else entry.env_steps / 1e6,
              _return(entry), entry.return_std)
             for entry in rows]
    return markdown_table(HEADER, cells, precision=(0, 0, 0, 2, 1, 1), align="llrrrr",
                          thousands=True)


def anchors_notes(rows: Sequence[Anchor]) -> str:
    """The notes under the table, a numbered list in the table's order: meaning, then source."""
    return "\n".join(f"{number}. **{entry.method}**: {markdown_name(entry.note)}. "
                     f"Source: {entry.source}."
                     for number, entry in enumerate(rows, start=1)) + "\n"


def not_numbers(markdown: str) -> list[str]:
    """The rows of an anchors table (:func:`anchors_markdown`) holding anything but a bare
    number or a blank right of the method and the version: a number with thousands'
    commas, "≈" where the source says "about"."""
    rows = [[cell.strip() for cell in line.strip("|").split(" | ")]
            for line in markdown.splitlines()[2:]]
    return [" | ".join(row) for row in rows
            if not all(re.fullmatch(r"(≈ )?[\d,]+(\.\d+)?|", cell) for cell in row[2:])]
