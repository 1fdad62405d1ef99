"""The committed chapters are executed, clean and listed: what nbval and the site rely on.

nbval re-executes each notebook and compares it with its committed outputs,
and the site shows those committed outputs as they are (``_config.yml``:
``execute_notebooks: "off"``).  So a committed notebook must have been run
to the end, with no error and no stray stderr line (a library warning or a
progress bar would reach every reader), and every chapter must be in the
table of contents.
"""

import json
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
