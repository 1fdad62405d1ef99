"""Two fixes that keep the static site free of page errors and CDN requests.

Loaded by _config.yml (`sphinx: local_extensions:`); tests/test_site.py checks
the result in a real browser.

1. Duplicate inline scripts. Sphinx 7's ``Sphinx.add_js_file(None, body=...)``
   registers an inline script twice when an extension calls it after the HTML
   builder exists: once in the builder under the filename ``None`` and once
   more when ``prepare_writing`` copies the registry under the filename ``''``;
   the two compare unequal, so both reach every page. sphinx-thebe declares
   ``const THEBE_JS_URL`` that way, and the second copy raises "Identifier
   'THEBE_JS_URL' has already been declared". Sphinx fixed this upstream in
   the 8 series (pull request 13402, merged March 2025: pass ``''`` to the
   builder), but jupyter-book 1 requires Sphinx 7, so the same normalisation
   is applied here to this build's HTML builder.

2. Font Awesome from a CDN. matplotlib's ``to_jshtml`` animations link Font
   Awesome 4.4 from maxcdn for their play/step icons. The theme already ships
   Font Awesome 6 locally, and its script draws the same ``fa fa-*`` icons
   (it knows the version 4 names), so the CDN link is only a request that
   fails offline; it is dropped from every page. The notebooks keep the link
   in their outputs, which is what nbval compares.
"""

from __future__ import annotations

import re
from typing import Any

from sphinx.application import Sphinx

# The exact stylesheet element matplotlib's animation template writes; matched
# loosely on whitespace only, so a different matplotlib template shows up as a
# CDN request in the browser test rather than being silently rewritten.
_JSHTML_FONT_AWESOME = re.compile(
    r'<link\s+rel="stylesheet"\s+'
    r'href="https://maxcdn\.bootstrapcdn\.com/font-awesome/[0-9.]+/css/font-awesome\.min\.css"\s*/?>'
)


def _normalise_inline_scripts(app: Sphinx) -> None:
    builder = app.builder
    if builder is None or not hasattr(builder, "add_js_file"):
        return
    add_js_file = builder.add_js_file

    def add_js_file_once(filename: str | None, **kwargs: Any) -> None:
        add_js_file(filename or "", **kwargs)

    builder.add_js_file = add_js_file_once  # type: ignore[method-assign]


def _drop_cdn_font_awesome(
    app: Sphinx, pagename: str, templatename: str, context: dict[str, Any], doctree: Any
) -> None:
    body = context.get("body")
    if body:
        context["body"] = _JSHTML_FONT_AWESOME.sub("", body)


def setup(app: Sphinx) -> dict[str, Any]:
    # Priority 0: before any other extension's builder-inited handler adds an
    # inline script (sphinx-togglebutton does), so none is registered twice.
    app.connect("builder-inited", _normalise_inline_scripts, priority=0)
    app.connect("html-page-context", _drop_cdn_font_awesome)
    return {"version": "1.0", "parallel_read_safe": True, "parallel_write_safe": True}
