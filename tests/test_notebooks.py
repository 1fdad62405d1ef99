"""The committed chapters are executed, clean and listed: what nbval and the site rely on.

nbval re-executes each notebook and compares it with its committed outputs,
and the site shows those committed outputs as they are (``_config.yml``:
``execute_notebooks: "off"``).  So a committed notebook must have been run
to the end, with no error and no stray stderr line (a library warning or a
progress bar would reach every reader), and every chapter must be in the
table of contents.
"""

import ast
import json
import re
from collections.abc import Iterator
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parent.parent
NOTEBOOKS = sorted((ROOT / "book").glob("*.ipynb"))


def test_every_notebook_is_in_the_table_of_contents():
    listed = set()

    def walk(node):
        if isinstance(node, dict):
            if "file" in node:
                listed.add(node["file"])
            for value in node.values():
                walk(value)
        elif isinstance(node, list):
            for value in node:
                walk(value)

    walk(yaml.safe_load((ROOT / "_toc.yml").read_text()))
    assert NOTEBOOKS
    for notebook in NOTEBOOKS:
        assert f"book/{notebook.stem}" in listed, notebook.name


@pytest.mark.parametrize("notebook", NOTEBOOKS, ids=lambda p: p.name)
def test_the_committed_notebook_was_run_to_the_end_without_errors_or_stderr(notebook):
    cells = [c for c in json.loads(notebook.read_text())["cells"] if c["cell_type"] == "code"]
    counts = [c["execution_count"] for c in cells]
    assert None not in counts, f"{notebook.name}: a code cell was never executed"
    assert counts == list(range(1, len(cells) + 1)), f"{notebook.name}: not run top to bottom"
    for index, cell in enumerate(cells):
        for output in cell["outputs"]:
            assert output["output_type"] != "error", f"{notebook.name} cell {index}: an error"
            stderr = output.get("name") == "stderr"
            assert not stderr, f"{notebook.name} cell {index}: stderr {''.join(output['text'])!r}"


# --- what a reader sees fits the text column -------------------------------------

COLUMN_CHARACTERS = 76
"""Characters of code the text column holds at 1280 px (684 px of 14 px monospace, less the
block's padding); tests/test_site.py measures the blocks themselves in the browser."""
HIDDEN = {"remove-cell", "remove-input", "hide-input", "hide-cell"}
PAGES = [*NOTEBOOKS, *sorted((ROOT / "book").glob("*.md"))]


def _listings(page: Path) -> Iterator[tuple[str, list[str], bool]]:
    """Each ``literalinclude`` of a page: its name, the source lines it shows, and whether
    it numbers them (the numbers take a character's width of the box)."""
    text = page.read_text()
    if page.suffix == ".ipynb":
        text = "\n".join("".join(cell["source"]) for cell in json.loads(text)["cells"]
                         if cell["cell_type"] == "markdown")
    for match in re.finditer(r"```\{literalinclude\} (\S+)\n((?::[^\n]*\n)*)", text):
        options = dict(re.findall(r":([\w-]+): ?(.*)", match.group(2)))
        source = (page.parent / match.group(1)).resolve()
        lines = source.read_text().splitlines()
        if "pyobject" in options:
            node: ast.AST = ast.parse(source.read_text())
            for part in options["pyobject"].split("."):
                # Sphinx shows the first definition of the name
                node = next(n for n in ast.iter_child_nodes(node)
                            if getattr(n, "name", None) == part)
            assert isinstance(node, ast.FunctionDef | ast.ClassDef | ast.AsyncFunctionDef)
            lines = lines[node.lineno - 1 - len(node.decorator_list):node.end_lineno]
        if "start-at" in options:
            lines = lines[next(i for i, line in enumerate(lines)
                               if options["start-at"] in line):]
        if "end-before" in options:
            lines = lines[:next(i for i, line in enumerate(lines)
                                if options["end-before"] in line)]
        name = f"{match.group(1)} {options.get('pyobject', options.get('start-at'))}"
        yield name, lines, "linenos" in options


@pytest.mark.parametrize("page", PAGES, ids=lambda p: p.name)
def test_every_listing_of_the_package_fits_the_column(page):
    wide = [f"{name}: {line.strip()[:50]}" for name, lines, numbered in _listings(page)
            for line in lines if len(line) > COLUMN_CHARACTERS - numbered]
    assert not wide, f"{page.name}: {len(wide)} listed lines are too wide:\n" + "\n".join(wide)


@pytest.mark.parametrize("notebook", NOTEBOOKS, ids=lambda p: p.name)
def test_every_visible_code_line_fits_the_column(notebook):
    wide = [line for cell in json.loads(notebook.read_text())["cells"]
            if cell["cell_type"] == "code" and not HIDDEN & set(cell["metadata"].get("tags", []))
            for line in "".join(cell["source"]).splitlines() if len(line) > COLUMN_CHARACTERS]
    assert not wide, f"{notebook.name}: {len(wide)} visible lines are too wide:\n" + "\n".join(
        line.strip()[:60] for line in wide)
