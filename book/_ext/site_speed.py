"""The site's build, faster: each page a numbered reference points into is unpickled once.

Loaded by _config.yml (`sphinx: local_extensions:`); tests/test_site_speed.py checks it on a
small project, and tests/test_site.py the book's own references in a browser.

Sphinx 7 resolves every ``{numref}`` by unpickling the whole doctree of the page that holds
its target (``StandardDomain._resolve_numref_xref`` calls ``env.get_doctree``), only to look
one node up by its id and read its number. This book's pages carry their figures, animations
and widget states inline, so a page's doctree is megabytes, and its 160-odd numbered references
spent about a fifth of the whole build unpickling the same pages again and again. Here that
lookup reads each page once per build and keeps it. The kept doctrees are only read: the
reference is built from the target's id and number, and the page being written is Sphinx's own
copy, resolved as before.
"""

from __future__ import annotations

from typing import Any

from docutils import nodes
from sphinx.application import Sphinx
from sphinx.domains.std import StandardDomain
from sphinx.environment import BuildEnvironment


class NumrefTargetsReadOnce(StandardDomain):
    """The standard domain, with a numbered reference's target page read once per build."""

    def __init__(self, env: BuildEnvironment) -> None:
        super().__init__(env)
        self._target_pages: dict[str, nodes.document] = {}

    def _resolve_numref_xref(self, env: BuildEnvironment, *args: Any) -> Any:
        read = self._target_pages

        def target_page(docname: str) -> nodes.document:
            if docname not in read:
                read[docname] = BuildEnvironment.get_doctree(env, docname)
            return read[docname]

        # for this lookup only: every other caller of get_doctree gets a fresh copy, as before
        env.get_doctree = target_page  # type: ignore[method-assign]
        try:
            return super()._resolve_numref_xref(env, *args)
        finally:
            del env.get_doctree


def setup(app: Sphinx) -> dict[str, Any]:
    app.add_domain(NumrefTargetsReadOnce, override=True)
    return {"version": "1.0", "parallel_read_safe": True, "parallel_write_safe": True}
