"""book/_ext/site_speed.py on a project of three pages: numbered references still resolve,
to the right numbers, and each target page is unpickled once however often it is referenced."""

import sys
from pathlib import Path

from sphinx.application import Sphinx
from sphinx.environment import BuildEnvironment
from sphinx.util.docutils import docutils_namespace

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "book" / "_ext"))

PAGES = {
    "index": "Home\n====\n\n.. toctree::\n\n   figures\n   text\n",
    "figures": ("Figures\n=======\n\n"
                ".. code-block:: python\n   :caption: The first.\n   :name: first\n\n   1\n\n"
                ".. code-block:: python\n   :caption: The second.\n   :name: second\n\n   2\n\n"
                "Here: :numref:`second`; there: :numref:`text-listing`.\n"),
    "text": ("Text\n====\n\n"
             ".. code-block:: python\n   :caption: Its own.\n   :name: text-listing\n\n   3\n\n")
    + "".join(
        f"See :numref:`first`, then :numref:`second` ({n}).\n\n" for n in range(5)),
}


def build(tmp_path: Path, extensions: list[str]) -> dict[str, str]:
    source = tmp_path / "source"
    source.mkdir(parents=True)
    (source / "conf.py").write_text(f"extensions = {extensions!r}\nnumfig = True\n")
    for name, text in PAGES.items():
        (source / f"{name}.rst").write_text(text)
    out = tmp_path / "html"
    with docutils_namespace():  # each build registers its nodes afresh
        app = Sphinx(str(source), str(source), str(out), str(tmp_path / "doctrees"), "html",
                     status=None, warning=None, freshenv=True, warningiserror=True)
        app.build()
    return {name: (out / f"{name}.html").read_text() for name in PAGES}


def test_numbered_references_resolve_and_each_target_page_is_read_once(tmp_path, monkeypatch):
    reads: list[str] = []
    get_doctree = BuildEnvironment.get_doctree

    def counted(self: BuildEnvironment, docname: str):
        reads.append(docname)
        return get_doctree(self, docname)

    monkeypatch.setattr(BuildEnvironment, "get_doctree", counted)
    html = build(tmp_path / "plain", [])
    plain_reads = reads.count("figures")
    reads.clear()
    faster = build(tmp_path / "faster", ["site_speed"])

    # 11 references to the figures page: Sphinx reads it for each, the extension once
    assert plain_reads >= 11
    assert reads.count("figures") == 1 + (plain_reads - 11), reads
    for name in PAGES:
        assert faster[name] == html[name]
    assert faster["text"].count("Listing 1") == 5 and faster["text"].count("Listing 2") == 5
    assert "Listing 2" in faster["figures"] and "Listing 3" in faster["figures"]
