"""The book as a reader sees it: the built site, opened page by page in Chromium.

nbval proves that every chapter's committed outputs are what its code
produces; this test proves that the static site shows them. It

1. builds the book once per pytest session, with warnings as errors:
   ``jupyter-book build . -W --keep-going --all`` (``.ci/run`` relies on this
   build and does not build the book again). ``--all`` makes Sphinx re-read
   every page, so ``-W`` sees the
   warnings of pages that did not change (an incremental build would not
   repeat them). The build does not execute the notebooks
   (``execute_notebooks: "off"``): the site shows their committed outputs,
   the very outputs nbval compares with a fresh execution. The build takes
   seconds, and it never relies on a stale ``_build/html``. Any warning
   fails the test, and the build's output is kept in ``_build/site-build.log``;
2. serves ``_build/html`` with Python's http.server on a free port of
   127.0.0.1, in a thread of this process;
3. opens every page listed in ``_toc.yml`` in headless Chromium (Debian's
   ``/usr/bin/chromium``, driven by Playwright; Playwright never downloads a
   browser here). Where Chromium is not installed, the page tests are skipped
   with ``apt-get install -y chromium`` as the reason, so that a newcomer's
   ``pytest`` passes after the README's install alone (the build itself is
   still checked, by its own test). With ``ONESHOT_REQUIRE_BROWSER=1``, which
   ``.ci/run`` sets, a missing browser fails them instead.

Per page it checks, and reports every failure at once:

- no uncaught JavaScript exception, no ``console.error`` and no failed or 4xx
  request from the site. Every request that leaves 127.0.0.1 is blocked and
  reported on its own: the site must be self-contained (its MathJax,
  require.js and widget manager are served from ``_static``), so a page
  behaves the same with or without a network, and an error caused by a CDN
  is never confused with, or hidden among, errors of the book's own scripts;
- every image in the article (notebook figures, the landing figure, animation
  frames, widget images) has loaded with a non-zero natural size;
- every matplotlib ``to_jshtml`` animation draws its button icons, and its
  "Next frame" and "Play" buttons advance the frame (slider value and image);
- every ipywidgets placeholder is rendered by the widget manager from the
  saved widget state (each slider shows its saved value, each image widget its
  image), and no widget JSON is visible as text;
- every equation is typeset by MathJax without a TeX error; no Markdown table
  in an output is left as raw pipes;
- no ``??`` and no unresolved cross-reference in the text, an API link
  (``{func}`` and the other Python roles) included: each must reach its entry
  on the API page, which autodoc generates; and every internal link points at
  a page and anchor that exist. The only exemption is the type names of the
  API page's parameter lists and type aliases (``torch.Tensor``, ``dict``),
  which no offline build can link;
- the book's title and author line; chapters of a ``numbered`` part of the
  table of contents carry their number; notebook pages offer their ``.ipynb``
  through the theme's download button, and that file is served;
- no page scrolls sideways, at 1280 px and at a phone's 400 px: what is wider
  than the text column (an equation, a table, an API signature) wraps or
  scrolls inside its own box;
- at 1280 px every display equation fits the text column (a wide one would
  scroll in its own box, which the page's width cannot show), and so do every
  code block a reader sees (a cell's source, a listing of the package) and
  every table;
- every image is shown at the CSS width it was drawn for, at 1280 px and at
  400 px (where a wide one scrolls in its box rather than shrink its text),
  and at 1280 px it has at least 1.5 pixels per CSS pixel (a retina PNG);
- no visible cell shows plumbing (``glue(``, ``plt.close``), and the text
  carries none of the lab's notes (``LAB_NOTES``: an issue, a run id, a path
  of the machine that made a result, a raw provenance field);
- every figure and animation outside a widget has a numbered caption, and
  every chapter (a page of a numbered part) has at least two exercises, each
  with a solution;
- in dark mode (the reader's system preference, which the theme follows)
  every figure keeps a near-white background, so its black ink stays legible.

A screenshot of each page, the whole page in light mode and its first screen in dark mode, is
written to ``_build/screenshots/`` (``.ci/run`` lists them at the end).
"""

from __future__ import annotations

import asyncio
import contextlib
import functools
import http.server
import io
import json
import math
import os
import re
import subprocess
import sys
import threading
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any
from urllib.parse import unquote, urljoin, urlsplit

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
HTML = ROOT / "_build" / "html"
SCREENSHOTS = ROOT / "_build" / "screenshots"
BUILD_LOG = ROOT / "_build" / "site-build.log"
BUILD_COMMAND = ["build", ".", "-W", "--keep-going", "--all"]
# Generous for a shared machine; the build itself executes nothing.
BUILD_TIMEOUT_S = 15 * 60

CHROMIUM = Path(os.environ.get("CHROMIUM", "/usr/bin/chromium"))
# Without the background-networking flags Chromium keeps trying to reach
# Google's services, which a machine without internet refuses many times a
# second.
CHROMIUM_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
]
VIEWPORT = {"width": 1280, "height": 900}
PHONE = {"width": 400, "height": 860}
"""A phone's width: no page may scroll sideways there either."""
TIMEOUT_MS = 20_000
SCREENSHOT_TIMEOUT_MS = 90_000
# The captures are for a person to look at, not for a check: JPEG, because encoding the long
# pages as PNG took 2 to 3 times as long (11.4 s against 4.1 s for the API page's 150,000 px, on
# a busy 2-core machine).  The light one is the whole page down to CAPTURE_MAX_PX, which every
# chapter fits in (the longest is about 32,000 px); the API page's 245,000 px took 10.5 s and
# nobody reads a picture that tall.  The dark one is the first screen, enough to see the theme:
# the dark mode's checks read each figure's own pixels (check_dark_mode), and a second
# full-page capture of every page cost the suite about 27 s more on an idle machine.
CAPTURE_MAX_PX = 40_000
CAPTURE = {"type": "jpeg", "quality": 80, "timeout": SCREENSHOT_TIMEOUT_MS}

CONFIG = yaml.safe_load((ROOT / "_config.yml").read_text())

# A figure counts as legible in dark mode when the pixels around its edge are
# at least this light (0-255). The theme alone puts figures on a grey card and
# dims them with a brightness filter: about 178 here (219 for the landing
# figure), where book/_static/site.css keeps them at 255.
MIN_DARK_MODE_FIGURE_LUMINANCE = 230


@dataclass(frozen=True)
class TocPage:
    """One page of ``_toc.yml``: its docname and whether its part is numbered."""

    doc: str
    numbered: bool

    @property
    def html(self) -> str:
        return f"{self.doc}.html"

    @property
    def is_notebook(self) -> bool:
        return (ROOT / f"{self.doc}.ipynb").exists()

    @property
    def slug(self) -> str:
        return self.doc.replace("/", "-")


def toc_pages(toc_file: Path = ROOT / "_toc.yml") -> list[TocPage]:
    """Every page of the table of contents, in reading order."""
    toc = yaml.safe_load(toc_file.read_text())
    pages = [TocPage(_docname(toc["root"]), numbered=False)]

    def walk(entries: list[dict[str, Any]], numbered: bool) -> None:
        for entry in entries:
            if "file" in entry:
                pages.append(TocPage(_docname(entry["file"]), numbered))
            walk(entry.get("sections", []), numbered)

    for part in toc.get("parts", []):
        walk(part.get("chapters", []), bool(part.get("numbered")))
    walk(toc.get("chapters", []), bool(toc.get("numbered")))
    return pages


def _docname(file: str) -> str:
    return re.sub(r"\.(ipynb|md)$", "", file)


# --- fixtures -------------------------------------------------------------------


@pytest.fixture(scope="session")
def browser() -> Iterator[Any]:
    """Headless Chromium; where it is missing, skipped (or failed under ONESHOT_REQUIRE_BROWSER)."""
    if not CHROMIUM.is_file():
        message = (f"Chromium not found at {CHROMIUM}: the browser test needs Debian's chromium "
                   "package (apt-get install -y chromium), or CHROMIUM=/path/to/chromium")
        if os.environ.get("ONESHOT_REQUIRE_BROWSER"):
            pytest.fail(message, pytrace=False)
        pytest.skip(message)
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        pytest.fail("playwright is not installed: pip install -r requirements.txt", pytrace=False)
    # A notebook run before in this worker (nbval's kernel client, under nest_asyncio) can leave
    # the thread marked as running an event loop, and Playwright's sync API then refuses to
    # start. Here, in a fixture's plain code, no loop runs: the mark is stale.
    asyncio.events._set_running_loop(None)
    with sync_playwright() as playwright:
        try:
            chromium = playwright.chromium.launch(
                executable_path=str(CHROMIUM), args=CHROMIUM_ARGS, headless=True
            )
        except Exception as error:  # Playwright raises its own Error type
            first_line = str(error).strip().splitlines()[0]
            pytest.fail(f"Chromium at {CHROMIUM} did not start: {first_line}", pytrace=False)
        yield chromium
        chromium.close()


@pytest.fixture(scope="session")
def site() -> Path:
    """``_build/html``, freshly built with warnings as errors."""
    jupyter_book = Path(sys.executable).with_name("jupyter-book")
    BUILD_LOG.parent.mkdir(exist_ok=True)
    with BUILD_LOG.open("w") as log:
        result = subprocess.run(
            [str(jupyter_book), *BUILD_COMMAND], cwd=ROOT, stdout=log, stderr=subprocess.STDOUT,
            timeout=BUILD_TIMEOUT_S, check=False,
        )
    if result.returncode != 0:
        text = re.sub(r"\x1b\[[0-9;]*m", "", BUILD_LOG.read_text())
        problems = [line for line in text.splitlines() if re.search(r"WARNING|ERROR|Error", line)]
        summary = "\n".join(problems[-30:]) or "\n".join(text.splitlines()[-30:])
        pytest.fail(
            f"jupyter-book {' '.join(BUILD_COMMAND)} exited {result.returncode} "
            f"(full output in {BUILD_LOG.relative_to(ROOT)}):\n{summary}",
            pytrace=False,
        )
    return HTML


class _QuietHandler(http.server.SimpleHTTPRequestHandler):
    def log_message(self, format: str, *args: Any) -> None:
        pass


@pytest.fixture(scope="session")
def site_url(site: Path) -> Iterator[str]:
    """The built site, served on a free port of 127.0.0.1."""
    handler = functools.partial(_QuietHandler, directory=str(site))
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    yield f"http://127.0.0.1:{server.server_address[1]}/"
    server.shutdown()
    server.server_close()


# --- what a page did while it loaded ------------------------------------------------


class PageLog:
    """Errors and requests of one page, told apart by where they come from."""

    def __init__(self, context: Any, page: Any, site_url: str) -> None:
        self.origin = urlsplit(site_url).netloc
        self.exceptions: list[str] = []
        self.console_errors: list[str] = []
        self.external: list[str] = []
        self.failed: dict[str, str] = {}
        # Blocking, not merely recording, keeps the test the same with and
        # without a network: an external script can never run and mask or
        # cause an error.
        context.route(lambda url: not self.is_local(url), self._block)
        page.on("pageerror", self._exception)
        page.on("console", self._console)
        page.on("requestfailed", self._request_failed)
        page.on("response", self._response)

    def is_local(self, url: str) -> bool:
        parts = urlsplit(url)
        return parts.scheme in ("data", "blob", "about") or parts.netloc == self.origin

    def _block(self, route: Any) -> None:
        self.external.append(route.request.url)
        route.abort()

    def _exception(self, error: Any) -> None:
        where = re.findall(r"https?://[^\s)]+", error.stack or "")
        source = where[0] if where else "inline script"
        self.exceptions.append(f"{error.name}: {error.message} (at {source})")

    def _console(self, message: Any) -> None:
        if message.type != "error":
            return
        url = message.location.get("url", "")
        if url and not self.is_local(url):
            return  # the blocked request itself is reported under external
        self.console_errors.append(f"{message.text} [{url or 'inline'}]")

    def _request_failed(self, request: Any) -> None:
        if self.is_local(request.url) and not request.url.startswith(("data:", "blob:")):
            self.failed.setdefault(request.url, str(request.failure))

    def _response(self, response: Any) -> None:
        if response.status >= 400 and self.is_local(response.url):
            self.failed[response.url] = f"HTTP {response.status}"

    def problems(self) -> list[str]:
        found = []
        if self.external:
            found.append(
                "the site is not self-contained; requests outside 127.0.0.1 (blocked): "
                + ", ".join(sorted(set(self.external)))
            )
        found += [f"JavaScript exception from the site: {e}" for e in self.exceptions]
        found += [f"console error from the site: {e}" for e in self.console_errors]
        found += [f"request of the site failed: {url} ({why})" for url, why in self.failed.items()]
        return found


# --- checks, each returning the problems it found ----------------------------------

_SETTLE = """async () => {
  // MathJax 3 replaces its configuration object by itself when it loads.
  const math = document.querySelectorAll('.bd-article .math').length;
  const mj = window.MathJax;
  let mathjax = 'none';
  if (mj && mj.startup && mj.startup.promise) {
    await mj.startup.promise;
    mathjax = 'typeset';
  } else if (math) {
    const tag = document.querySelector('script[src*="mathjax"], script[src*="tex-"]');
    mathjax = 'missing ' + (tag ? tag.src : '(no MathJax script on the page)');
  }
  await Promise.all([...document.images].map(img => img.decode().catch(() => null)));
  return {math, mathjax};
}"""

_WIDGETS = """() => [...document.querySelectorAll(
    'script[type="application/vnd.jupyter.widget-view+json"]')].map(view => {
  const area = view.previousElementSibling;
  const ok = area && area.classList.contains('widget-subarea');
  const box = ok ? area.getBoundingClientRect() : null;
  return {
    model: JSON.parse(view.textContent).model_id,
    rendered: !!(ok && area.querySelector('.jupyter-widgets')),
    height: box ? box.height : 0,
    readouts: ok ? [...area.querySelectorAll('.widget-readout')].map(
        r => r.textContent.trim()) : [],
    images: ok ? [...area.querySelectorAll('img')].map(
        i => [i.complete, i.naturalWidth, i.naturalHeight]) : [],
  };
})"""


def check_widgets(page: Any) -> list[str]:
    """Each placeholder rendered from the saved state: slider readouts and images."""
    problems = []
    state: dict[str, Any] = {}
    views = page.evaluate(_WIDGETS)
    if views:
        # A view that never renders is reported below, view by view.
        with contextlib.suppress(Exception):
            page.wait_for_function(
                """() => [...document.querySelectorAll(
                    'script[type="application/vnd.jupyter.widget-view+json"]')].every(v =>
                    v.previousElementSibling?.querySelector('.jupyter-widgets'))""",
                timeout=TIMEOUT_MS,
            )
        views = page.evaluate(_WIDGETS)
        state_tag = page.locator('script[type="application/vnd.jupyter.widget-state+json"]')
        if state_tag.count():
            state = json.loads(state_tag.first.text_content())["state"]
    for view in views:
        name = f"widget {view['model']}"
        if not view["rendered"] or view["height"] == 0:
            problems.append(f"{name} rendered nothing (widget manager did not run?)")
            continue
        expected = _saved_readouts(state, view["model"])
        shown = view["readouts"]
        if len(shown) != len(expected) or any(
            want is not None and want != got for want, got in zip(expected, shown, strict=False)
        ):
            problems.append(f"{name} shows sliders at {shown}, saved state says {expected}")
        wanted_images = _count_models(state, view["model"], "ImageModel")
        loaded = [i for i in view["images"] if i[0] and i[1] > 0 and i[2] > 0]
        if len(loaded) != wanted_images:
            problems.append(f"{name}: {len(loaded)} of {wanted_images} image widgets loaded")
    text = page.locator("body").inner_text()
    for marker in ('"model_id"', '"version_major"', "application/vnd.jupyter"):
        if marker in text:
            problems.append(f"widget JSON visible on the page as text ({marker})")
    return problems


def _children(state: dict[str, Any], model_id: str) -> Iterator[dict[str, Any]]:
    """The saved models under ``model_id``, depth first, itself included."""
    model = state.get(model_id)
    if model is None:
        return
    yield model
    for child in model["state"].get("children", []):
        yield from _children(state, child.removeprefix("IPY_MODEL_"))


def _saved_readouts(state: dict[str, Any], model_id: str) -> list[str | None]:
    """What each slider under ``model_id`` should read, in page order.

    ``None`` stands for a slider whose readout this test does not format
    (range sliders, log sliders): its presence is still checked.
    """
    readouts: list[str | None] = []
    for model in _children(state, model_id):
        saved, kind = model["state"], model["model_name"]
        if not kind.endswith("SliderModel") or not saved.get("readout", True):
            continue
        if kind == "SelectionSliderModel":
            readouts.append(saved["_options_labels"][saved["index"]])
        elif kind in ("IntSliderModel", "FloatSliderModel"):
            try:
                readouts.append(format(saved["value"], saved.get("readout_format", "d")))
            except (KeyError, ValueError):
                readouts.append(None)
        else:
            readouts.append(None)
    return readouts


def _count_models(state: dict[str, Any], model_id: str, model_name: str) -> int:
    return sum(m["model_name"] == model_name for m in _children(state, model_id))


def check_images(page: Any) -> list[str]:
    broken = page.evaluate(
        """() => [...document.querySelectorAll('.bd-article img')]
            .filter(i => !(i.complete && i.naturalWidth > 0 && i.naturalHeight > 0))
            .map(i => (i.currentSrc || i.src || '(no src)').slice(0, 120))"""
    )
    return [f"image did not load: {src}" for src in broken]


def check_animations(page: Any) -> list[str]:
    """Every jshtml animation draws its icons and steps and plays when clicked."""
    problems = []
    animations = page.locator(".bd-article div.animation")
    for n in range(animations.count()):
        animation = animations.nth(n)
        name = f"animation {n + 1}"
        if not animation.is_visible():
            continue  # inside a collapsed block: a reader opens it first
        blank = animation.evaluate(
            """a => [...a.querySelectorAll('.anim-buttons button')].filter(b => {
                 const icon = b.querySelector('svg, i');
                 const box = icon ? icon.getBoundingClientRect() : null;
                 return !box || box.width === 0 || box.height === 0;
               }).map(b => b.title)"""
        )
        if blank:
            problems.append(f"{name}: buttons without a visible icon: {blank}")
        slider = animation.locator("input[type=range]")
        image = animation.locator("img").first

        def frame(slider: Any = slider, image: Any = image) -> tuple[int, str | None]:
            return int(slider.input_value()), image.get_attribute("src")

        start = frame()
        animation.locator("button[title='Next frame']").click()
        stepped = frame()
        if stepped[0] != start[0] + 1 or stepped[1] == start[1]:
            problems.append(f"{name}: 'Next frame' went from frame {start[0]} to {stepped[0]}"
                            + ("" if stepped[1] != start[1] else " and the image did not change"))
        target = min(stepped[0] + 3, int(slider.get_attribute("max") or 0))
        animation.locator("button[title='Play']").click()
        try:
            page.wait_for_function(
                "([s, v]) => Number(s.value) >= v", arg=[slider.element_handle(), target],
                timeout=5_000,
            )
        except Exception:
            problems.append(f"{name}: 'Play' did not advance it ({stepped[0]} -> {frame()[0]})")
        animation.locator("button[title='Pause']").click()
        if target > stepped[0] and frame()[1] == stepped[1]:
            problems.append(f"{name}: the image did not change while playing")
        animation.locator("button[title='First frame']").click()
    return problems


def check_math(page: Any, settled: dict[str, Any]) -> list[str]:
    if not settled["math"]:
        return []
    if settled["mathjax"] != "typeset":
        return [f"{settled['math']} equations left as raw TeX: MathJax {settled['mathjax']}"]
    result = page.evaluate(
        """() => {
          const math = [...document.querySelectorAll('.bd-article .math')];
          return {
            raw: math.filter(m => !m.querySelector('mjx-container'))
                     .map(m => m.textContent.slice(0, 60)),
            errors: [...document.querySelectorAll('.bd-article mjx-merror')].map(
                e => e.getAttribute('data-mjx-error') || e.textContent.slice(0, 60)),
          };
        }"""
    )
    return ([f"equation not typeset: {m}" for m in result["raw"]]
            + [f"TeX error in an equation: {e}" for e in result["errors"]])


def check_text(page: Any) -> list[str]:
    """References resolve; output tables are tables, not pipes."""
    problems = []
    article = page.locator(".bd-article")
    text = article.inner_text()
    if "??" in text:
        at = text.index("??")
        problems.append(f"unresolved reference '??' in: ...{text[max(0, at - 60):at + 20]}...")
    unresolved = page.evaluate(
        """() => [...document.querySelectorAll('.bd-article .xref')]
            .filter(x => !x.closest('a') && !x.closest('dl.field-list')
                         && !x.parentElement.textContent.startsWith('alias of'))
            .map(x => x.className + ': ' + x.textContent.slice(0, 60))"""
    )
    problems += [f"unresolved cross-reference ({u})" for u in unresolved]
    raw_tables = page.evaluate(
        r"""() => [...document.querySelectorAll('.bd-article .cell_output p')]
            .map(p => p.textContent)
            .filter(t => /\|\s*(-{3,}|—|–)\s*\|/.test(t))
            .map(t => t.slice(0, 80))"""
    )
    problems += [f"Markdown table shown as raw text: {t}" for t in raw_tables]
    return problems


_ids_cache: dict[Path, set[str]] = {}


def _ids(file: Path) -> set[str]:
    if file not in _ids_cache:
        _ids_cache[file] = set(re.findall(r'\sid="([^"]+)"', file.read_text(errors="replace")))
    return _ids_cache[file]


def check_links(page: Any, site_url: str) -> list[str]:
    """Every internal link of the article leads to an existing file and anchor."""
    problems = []
    hrefs = page.evaluate(
        "() => [...document.querySelectorAll('.bd-article a[href]')].map(a => a.href)"
    )
    for href in sorted(set(hrefs)):
        if not href.startswith(site_url):
            continue
        parts = urlsplit(href)
        target = HTML / unquote(parts.path.removeprefix(urlsplit(site_url).path))
        if target.is_dir():
            target = target / "index.html"
        if not target.is_file():
            problems.append(f"link to a missing file: {href}")
        elif parts.fragment and target.suffix == ".html" and parts.fragment not in _ids(target):
            problems.append(f"link to a missing anchor: {href}")
    return problems


def check_width(page: Any) -> list[str]:
    """The page never scrolls sideways: what is wider than the column scrolls in its own box."""
    overflow = page.evaluate(
        "() => document.documentElement.scrollWidth - document.documentElement.clientWidth")
    if overflow <= 0:
        return []
    width = page.viewport_size["width"]
    culprits = page.evaluate(
        """(width) => [...document.querySelectorAll('.bd-article *')]
            .filter(e => e.getBoundingClientRect().right > width + 1)
            .filter(e => ![...e.children].some(c => c.getBoundingClientRect().right > width + 1))
            .slice(0, 3).map(e => e.tagName.toLowerCase() + ': ' + e.textContent.slice(0, 50))""",
        width)
    return [f"the page scrolls sideways by {overflow} px at {width} px wide: {culprits}"]


def _shown(function: str) -> str:
    """``function``, a JavaScript function of no argument, with ``SHOWN(element)`` defined.

    An element a reader sees is laid out and not in a folded block (a hidden
    cell's source, a dropdown), whose content Chromium lays out though it is closed.
    """
    return ("() => { const SHOWN = e => e.getClientRects().length > 0"
            " && !(e.closest('details:not([open])') && !e.closest('summary'));"
            f" return ({function})(); }}")

RETINA_AT_LEAST = 1.5
"""An article image has at least this many pixels per CSS pixel it is shown at, at 1280 px."""
SHRUNK_BELOW = 0.98
"""An image shown at less than this share of the CSS width it was drawn for is shrunk."""
LAB_NOTES = {
    "a tracker's issue": r"\bthe issue\b|\bissues? #?\d+\b",
    "a former setting's name": r"\bprevious TUNED\b|\(the previous defaults\)",
    "a run id": r"\b[a-z]\d+-\d+[a-z]-[a-z]\d+\b",
    "a path of the machine that made a result": r"(?<![\w.])/(?:work|root|home)/",
    "benchmark targets": r"\btargets? (?:missed|met)\b",
    "a raw provenance field": r"\bgit_(?:commit|dirty)\b",
}
"""What a reader must not meet in a page's visible text (folded dropdowns are not visible):
notes of the lab that made the book rather than of the book."""


def check_code_fits(page: Any) -> list[str]:
    """No code block a reader sees (a cell's source, a listing) is wider than its box."""
    cut = page.evaluate(
        _shown("""() => [...document.querySelectorAll('.bd-article pre')]
            .filter(p => !p.closest('.cell_output') && SHOWN(p))
            .filter(p => p.scrollWidth > p.clientWidth + 1)
            .map(p => [p.scrollWidth, p.clientWidth,
                       p.textContent.split('\\n').reduce((a, b) => a.length >= b.length ? a : b)
                        .trim().slice(0, 60)])""")
    )
    return [f"a code block is {wide} px wide in a {box} px box: {line!r}"
            for wide, box, line in cut]


def check_figures(page: Any, resolution: bool) -> list[str]:
    """Every article image is shown at the CSS width it was drawn for, never shrunk.

    Its drawn width is its ``width`` (attribute or style), which the book's
    figures carry (``oneshot.pictures.style``). With ``resolution``, the image
    also has at least ``RETINA_AT_LEAST`` pixels per CSS pixel shown.
    """
    images = page.evaluate(
        _shown("""() => [...document.querySelectorAll('.bd-article img')]
            .filter(i => SHOWN(i) && i.getBoundingClientRect().width > 0)
            .map(i => [(i.currentSrc || i.src).split('/').pop().slice(0, 40),
                       parseFloat(i.getAttribute('width') || i.style.width) || 0,
                       i.getBoundingClientRect().width, i.naturalWidth])""")
    )
    problems = []
    for name, drawn, shown, natural in images:
        if not drawn:
            problems.append(f"an image has no CSS width to be shown at: {name}")
        elif shown < SHRUNK_BELOW * drawn:
            problems.append(f"an image drawn {drawn:.0f} px wide is shrunk to {shown:.0f} px: "
                            f"{name}")
        if resolution and natural < RETINA_AT_LEAST * shown:
            problems.append(f"an image shown {shown:.0f} px wide has only {natural} pixels "
                            f"(less than {RETINA_AT_LEAST}x): {name}")
    return problems


def check_tables_fit(page: Any) -> list[str]:
    """No table is wider than the text column."""
    wide = page.evaluate(
        _shown("""() => {
            const article = document.querySelector('.bd-article');
            const style = getComputedStyle(article);
            const column = article.clientWidth - parseFloat(style.paddingLeft)
                - parseFloat(style.paddingRight);
            return [...document.querySelectorAll('.bd-article table')]
                .filter(t => SHOWN(t))
                .filter(t => t.scrollWidth > column + 1)
                .map(t => [t.scrollWidth, column,
                           (t.querySelector('caption, tr') || t).textContent.trim().slice(0, 60)]);
        }""")
    )
    return [f"a table is {w:.0f} px wide in a {c:.0f} px column: {head!r}" for w, c, head in wide]


def check_no_plumbing(page: Any) -> list[str]:
    """No visible cell shows the book's plumbing (gluing numbers, closing figures)."""
    shown = page.evaluate(
        _shown("""() => [...document.querySelectorAll('.bd-article div.cell_input')]
            .filter(c => SHOWN(c))
            .map(c => c.textContent)
            .filter(t => t.includes('glue(') || t.includes('plt.close'))
            .map(t => t.trim().slice(0, 60))""")
    )
    return [f"a visible cell glues or closes figures: {text!r}" for text in shown]


def check_lab_notes(page: Any) -> list[str]:
    text = page.evaluate(_shown("""() => {
        const walker = document.createTreeWalker(document.querySelector('.bd-article'),
                                                 NodeFilter.SHOW_TEXT);
        const shown = [];
        for (let node = walker.nextNode(); node; node = walker.nextNode()) {
            if (node.parentElement.closest('script, style')) continue;
            if (SHOWN(node.parentElement)) shown.push(node.textContent);
        }
        return shown.join(' ');
    }"""))
    return [f"{what} in the text: ...{text[max(0, m.start() - 40):m.end() + 20]!r}..."
            for what, pattern in LAB_NOTES.items() for m in re.finditer(pattern, text)]


def check_equations(page: Any) -> list[str]:
    """At desktop width every display equation fits its column, with no scrolling.

    A wide equation does not widen the page (it scrolls in its own box), so
    ``check_width`` cannot see it; a reader would still see it cut off.
    """
    wide = page.evaluate(
        """() => [...document.querySelectorAll('.bd-article div.math')]
            .map(m => [m, m.querySelector('mjx-container mjx-math')])
            .filter(([m, tex]) => tex && tex.getBoundingClientRect().width > m.clientWidth + 1)
            .map(([m, tex]) => `${Math.round(tex.getBoundingClientRect().width)} px in a `
                 + `${m.clientWidth} px column: ${m.textContent.trim().slice(0, 50)}`)"""
    )
    return [f"display equation wider than the text column ({w})" for w in wide]


def check_captions(page: Any) -> list[str]:
    """Every figure and animation on the page has a numbered caption.

    Widgets are live controls, not figures; an image they show is exempt.
    """
    bare = page.evaluate(
        """() => [...document.querySelectorAll('.bd-article img, .bd-article div.animation')]
            .filter(e => !e.closest('.jupyter-widgets, .widget-subarea'))
            .filter(e => e.matches('div.animation') || !e.closest('div.animation'))
            .filter(e => !e.closest('figure')?.querySelector('figcaption .caption-number'))
            .map(e => (e.matches('img') ? 'image ' + (e.getAttribute('src') || '').slice(-40)
                                         : 'animation')
                      + ' in: ' + (e.closest('.cell')?.querySelector('.cell_input')
                                   ?.textContent.trim().slice(0, 60) || '?'))"""
    )
    return [f"figure without a numbered caption: {b}" for b in bare]


def check_exercises(page: Any, toc_page: TocPage) -> list[str]:
    """A chapter (a numbered page) ends with exercises, each with its solution."""
    if not toc_page.numbered:
        return []
    exercises = page.locator(".bd-article div.exercise.admonition").count()
    solutions = page.locator(".bd-article div.solution.admonition").count()
    problems = []
    if exercises < 2:
        problems.append(f"a chapter with {exercises} exercise(s): it needs at least two")
    if solutions < exercises:
        problems.append(f"{exercises} exercises but {solutions} solutions")
    return problems


def check_page_frame(page: Any, toc_page: TocPage) -> list[str]:
    """Title, author, chapter number, and the notebook download."""
    problems = []
    if CONFIG["title"] not in page.title():
        problems.append(f"page title {page.title()!r} lacks the book title")
    if f"By {CONFIG['author']}" not in page.locator("body").inner_text():
        problems.append(f"footer lacks the author line 'By {CONFIG['author']}'")
    heading = page.locator(".bd-article h1").first
    numbered = heading.locator(".section-number").count() > 0
    if numbered != toc_page.numbered:
        problems.append(f"h1 {heading.inner_text()!r}: numbered={numbered}, "
                        f"but the table of contents says numbered={toc_page.numbered}")
    if toc_page.is_notebook:
        download = page.locator("a.btn-download-source-button[href$='.ipynb']")
        if download.count() != 1:
            problems.append("no .ipynb download button")
        else:
            url = urljoin(page.url, download.get_attribute("href"))
            response = page.request.get(url)
            if not response.ok or "cells" not in response.json():
                problems.append(f"the .ipynb download {url} is not the notebook")
    return problems


def check_dark_mode(page: Any) -> list[str]:
    """In dark mode the page is dark and every figure keeps its white paper."""
    problems = []
    background = page.evaluate("() => getComputedStyle(document.body).backgroundColor")
    if _luminance(background) > 0.3:
        problems.append(f"dark mode did not darken the page (background {background})")
    cards = page.evaluate(
        """() => [...document.querySelectorAll(
                '.bd-article .cell_output .text_html:has(div.animation), '
                + '.bd-article .cell_output .widget-subarea')]
            .map(e => { const style = getComputedStyle(e);
                        return [e.className, style.backgroundColor, style.color]; })"""
    )
    for name, paper, ink in cards:
        if _luminance(paper) < 0.9 or _luminance(ink) > 0.3:
            problems.append(f"dark mode: the {name} box has text {ink} on {paper}, "
                            "not dark on white like its figure")
    # Judged on what is painted (element screenshots), since a filter or a
    # translucent card changes the pixels without changing any one style.
    figures = page.locator(".bd-article .cell_output img, .bd-article figure img")
    # An element screenshot of a figure taller than the window is composed while the
    # page scrolls, and now and then takes in the page beside the figure: a window
    # taller than every figure captures each one whole, in place.
    tallest = max([box["height"] for box in (figures.nth(n).bounding_box()
                                              for n in range(figures.count())) if box],
                  default=0)
    page.set_viewport_size({"width": VIEWPORT["width"],
                            "height": max(VIEWPORT["height"], math.ceil(tallest) + 100)})
    page.wait_for_timeout(300)  # let the page lay itself out for the new window
    for n in range(figures.count()):
        figure = figures.nth(n)
        box = figure.bounding_box()
        if not figure.is_visible() or box is None or min(box["width"], box["height"]) < 8:
            continue  # inside a collapsed block, or an icon
        edge = _edge_luminance(figure.screenshot())
        if edge < MIN_DARK_MODE_FIGURE_LUMINANCE:
            src = (figure.get_attribute("src") or "")[-40:]
            problems.append(f"figure ...{src} is dimmed or greyed in dark mode "
                            f"(edge luminance {edge:.0f} < {MIN_DARK_MODE_FIGURE_LUMINANCE})")
    return problems


def _edge_luminance(png: bytes, inset: int = 2) -> float:
    """Mean grey level (0-255) of a ring ``inset`` pixels inside a PNG's edge.

    An element screenshot is rounded outward to whole pixels, so its outermost
    rows can be the page around the element; two pixels in is the element's
    own background (its padding, or the figure's white margin).
    """
    from PIL import Image

    image = Image.open(io.BytesIO(png)).convert("L")
    left, top = inset, inset
    right, bottom = image.width - 1 - inset, image.height - 1 - inset
    ring = [image.getpixel((x, y)) for x in range(left, right, 4) for y in (top, bottom)]
    ring += [image.getpixel((x, y)) for y in range(top, bottom, 4) for x in (left, right)]
    return sum(ring) / len(ring)


def _luminance(css_color: str) -> float:
    red, green, blue = (int(c) for c in re.findall(r"[\d.]+", css_color)[:3])
    return (0.2126 * red + 0.7152 * green + 0.0722 * blue) / 255


# --- the tests -----------------------------------------------------------------------


def test_the_book_builds_without_a_warning(site: Path) -> None:
    """The build alone, which needs no browser: every page of the table of contents is made."""
    for toc_page in toc_pages():
        assert (site / toc_page.html).is_file(), f"{toc_page.html} was not built"


@pytest.mark.parametrize("toc_page", toc_pages(), ids=lambda p: p.doc)
def test_page_in_browser(browser: Any, site_url: str, toc_page: TocPage) -> None:
    """One page of the table of contents, checked in light and in dark mode."""
    context = browser.new_context(viewport=VIEWPORT, color_scheme="light")
    context.set_default_timeout(TIMEOUT_MS)
    page = context.new_page()
    log = PageLog(context, page, site_url)
    try:
        page.goto(urljoin(site_url, toc_page.html), wait_until="load")
        settled = page.evaluate(_SETTLE)
        problems = check_widgets(page)
        problems += check_images(page)
        problems += check_math(page, settled)
        problems += check_text(page)
        problems += check_links(page, site_url)
        problems += check_page_frame(page, toc_page)
        problems += check_width(page)
        problems += check_equations(page)
        problems += check_code_fits(page)
        problems += check_figures(page, resolution=True)
        problems += check_tables_fit(page)
        problems += check_no_plumbing(page)
        problems += check_lab_notes(page)
        problems += check_captions(page)
        problems += check_exercises(page, toc_page)
        SCREENSHOTS.mkdir(parents=True, exist_ok=True)
        height = min(page.evaluate("document.documentElement.scrollHeight"), CAPTURE_MAX_PX)
        page.screenshot(path=SCREENSHOTS / f"{toc_page.slug}.jpg", full_page=True,
                        clip={"x": 0, "y": 0, "width": VIEWPORT["width"], "height": height},
                        **CAPTURE)
        problems += check_animations(page)

        # The clicks leave focus and scroll inside the page; a focused element
        # can pull the theme's "skip to main content" banner over the capture.
        page.evaluate("() => { document.activeElement?.blur(); window.scrollTo(0, 0); }")
        page.emulate_media(color_scheme="dark")
        page.wait_for_function("() => document.documentElement.dataset.theme === 'dark'")
        page.wait_for_timeout(300)  # let the restyled page repaint before the screenshot
        page.screenshot(path=SCREENSHOTS / f"{toc_page.slug}-dark.jpg", **CAPTURE)
        problems += check_dark_mode(page)
        problems += log.problems()
    finally:
        context.close()
    assert not problems, f"{toc_page.html}:\n  " + "\n  ".join(problems)


@pytest.mark.parametrize("toc_page", toc_pages(), ids=lambda p: p.doc)
def test_page_fits_a_phone(browser: Any, site_url: str, toc_page: TocPage) -> None:
    """At 400 px wide, one page of the table of contents does not scroll sideways."""
    context = browser.new_context(viewport=PHONE)
    context.set_default_timeout(TIMEOUT_MS)
    page = context.new_page()
    try:
        page.goto(urljoin(site_url, toc_page.html), wait_until="load")
        page.evaluate(_SETTLE)
        problems = check_width(page) + check_figures(page, resolution=False)
    finally:
        context.close()
    assert not problems, f"{toc_page.html}:\n  " + "\n  ".join(problems)


def test_site_root_opens_the_landing_page(browser: Any, site_url: str) -> None:
    """The site's index.html (the address a reader is given) leads to the landing page."""
    context = browser.new_context(viewport=VIEWPORT)
    page = context.new_page()
    log = PageLog(context, page, site_url)
    try:
        page.goto(site_url, wait_until="load")
        page.wait_for_url(f"**/{toc_pages()[0].html}")
        problems = log.problems()
    finally:
        context.close()
    assert not problems, "\n".join(problems)
