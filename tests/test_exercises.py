"""Every chapter has exercises with solutions, and every solution's code runs.

The exercises are ``sphinx-exercise`` directives in the chapters' markdown
cells, so nbval never executes them; this test extracts the ``python`` code
blocks of each chapter's solutions and runs them, in order, as one script in
a fresh interpreter from ``book/``, as a reader would paste them into the
chapter. A solution whose code raises, or whose asserted claim fails, fails here.
"""

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

BOOK = Path(__file__).resolve().parent.parent / "book"
CHAPTERS = sorted(BOOK.glob("[0-9][0-9]_*.ipynb"))

EXERCISE = re.compile(r"^(`{3,})\{exercise\}", re.M)
SOLUTION = re.compile(r"^(`{3,})\{solution\}[^\n]*\n(.*?)^\1\s*$", re.M | re.S)
CODE = re.compile(r"^```python\n(.*?)^```\s*$", re.M | re.S)


def markdown(chapter: Path) -> str:
    cells = json.loads(chapter.read_text())["cells"]
    return "\n".join("".join(c["source"]) for c in cells if c["cell_type"] == "markdown")


@pytest.mark.parametrize("chapter", CHAPTERS, ids=lambda p: p.stem)
def test_every_chapter_has_exercises_one_of_them_coding(chapter):
    text = markdown(chapter)
    solutions = [body for _, body in SOLUTION.findall(text)]
    assert len(EXERCISE.findall(text)) >= 2, f"{chapter.name}: fewer than two exercises"
    assert len(solutions) == len(EXERCISE.findall(text)), f"{chapter.name}: an unsolved exercise"
    assert any(CODE.search(body) for body in solutions), f"{chapter.name}: no coding solution"


@pytest.mark.parametrize("chapter", CHAPTERS, ids=lambda p: p.stem)
@pytest.mark.slow
def test_every_solutions_code_runs(chapter):
    code = "\n\n".join(block for _, body in SOLUTION.findall(markdown(chapter))
                       for block in CODE.findall(body))
    run = subprocess.run([sys.executable, "-c", code], cwd=BOOK, capture_output=True, text=True,
                         timeout=600)
    assert run.returncode == 0, f"{chapter.name}'s solutions failed:\n{run.stderr[-2000:]}"
