"""Every measured number in the book's prose is glued from the results, never typed.

A decimal typed into a chapter's text goes stale the day the results are made
again; one glued by myst-nb (``{glue:text}`name:.1f```) is read from them when
the chapter runs.  This test reads every committed result (the reproduction,
the study, the benches, the shipped experts' summaries), keeps its summary
numbers (means, spreads, intervals, minutes, rates: not the per-episode lists),
and fails on any decimal in a chapter's Markdown that one of them rounds to.
The paper's own numbers (``oneshot.paper``) are quotations and may be typed.
"""

import json
import re
from pathlib import Path

import pytest

from oneshot import paper

ROOT = Path(__file__).resolve().parent.parent
RESULTS = [*sorted((ROOT / "book" / "results").rglob("*.json")),
           *sorted((ROOT / "oneshot" / "data" / "experts").glob("*/summary.json"))]
PAGES = [*sorted((ROOT / "book").glob("*.ipynb")), *sorted((ROOT / "book").glob("*.md"))]
LONG_LIST = 10
"""A list longer than this is per-episode or per-step data, not a number the text quotes."""
DECIMAL = re.compile(r"(?<![\w.])[-−]?\d+\.\d+(?![\w.])")
"""A decimal in running text: 450.58, -1244.4, −155.27 (not 1.4.0, not v2.5a)."""
GLUED = re.compile(r"\{glue(?::text)?\}`[^`]*`")
MATH = re.compile(r"\$\$.*?\$\$|\$[^$\n]*\$", re.S)
"""Equations: their numbers are constants (the 0.01 of a KL bound), not results."""
CODE = re.compile(r"^```(?:python|bash)\n.*?^```", re.S | re.M)
"""A code block of an exercise's solution: its numbers are the reader's inputs
(``torch.tensor([10.0])``), not results. A figure's or table's fence is prose and is read."""


def summary_numbers(value, into: set[float]) -> set[float]:
    """Every float of a result record that is not inside a long per-episode list."""
    if isinstance(value, dict):
        for item in value.values():
            summary_numbers(item, into)
    elif isinstance(value, list) and len(value) <= LONG_LIST:
        for item in value:
            summary_numbers(item, into)
    elif isinstance(value, float):
        into.add(value)
    return into


def _results_numbers() -> set[float]:
    numbers: set[float] = set()
    for path in RESULTS:
        summary_numbers(json.loads(path.read_text()), numbers)
    return numbers


def _quoted() -> set[float]:
    return {abs(value) for table in (paper.TABLE1, paper.TABLE2) for row in table.values()
            for score in row.values() for value in score if value is not None}


def markdown_of(page: Path) -> str:
    if page.suffix == ".md":
        return page.read_text()
    cells = json.loads(page.read_text())["cells"]
    return "\n".join("".join(cell["source"]) for cell in cells if cell["cell_type"] == "markdown")


def typed_results(text: str, numbers: set[float], quoted: set[float]) -> list[str]:
    """The decimals of ``text``, outside glue roles, math and code blocks, that a result
    rounds to."""
    text = MATH.sub(" ", GLUED.sub(" ", CODE.sub(" ", text)))
    found = []
    for match in DECIMAL.finditer(text):
        typed = match.group().replace("−", "-")
        places = len(typed.split(".")[1])
        magnitude = abs(float(typed))
        if magnitude in quoted or len(typed.strip("-").replace(".", "").lstrip("0")) < 3:
            continue  # a quotation of the paper, or too short to be a measurement (eq. 2.5)
        if any(round(abs(number), places) == magnitude for number in numbers):
            found.append(match.group())
    return found


def test_the_scanner_finds_a_typed_result_and_spares_glue_math_and_quotations():
    numbers = {450.5812, -1244.3719, 0.0123}
    text = ("GAN scores 450.58, and {glue:text}`gan_mean:.2f` glued; the expert −1244.4; "
            "eq. (2.5); $0.012$; the paper's 317.97; version 1.4.0\n"
            "```python\nx = 450.58\n```\n```{glue:figure} f\nA caption, 450.58 here\n```\n")
    assert typed_results(text, numbers, {317.97}) == ["450.58", "−1244.4", "450.58"]


@pytest.mark.parametrize("page", PAGES, ids=lambda page: page.name)
def test_no_measured_number_is_typed_into_the_prose(page):
    typed = typed_results(markdown_of(page), _results_numbers(), _quoted())
    assert not typed, f"{page.name} types {typed}: glue them from the results"
