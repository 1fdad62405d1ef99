"""The book as a reader uses it live: chapter 1 run in JupyterLab, in Chromium.

``test_site.py`` checks the static site, which shows the committed outputs and
the saved widget state; nbval checks that a fresh kernel reproduces those
outputs. Neither uses a notebook the way a reader does, in JupyterLab with a
kernel behind the widgets. This test does, for chapter 1, whose explorer is
the book's first interactive figure. It

1. starts JupyterLab as a subprocess on a free port of 127.0.0.1, with a
   random token and ``--no-browser``, isolated from the user's setup: its
   root, config, data, runtime, settings, workspaces, IPython and temporary
   directories are all in pytest's temporary directory, so it reads no
   ``~/.jupyter`` and writes nothing into the repository or ``$HOME``. The
   chapter is copied there with its outputs cleared, so that everything the
   test sees comes from this run, not from the committed notebook (it imports
   the installed ``oneshot``, which reads its data from the package, so the
   copy runs anywhere);
2. opens the copy in headless Chromium (the browser of ``test_site.py``, with
   its skip rule: skipped where Chromium is missing, failed instead under
   ``ONESHOT_REQUIRE_BROWSER=1``), waits for the kernel, and runs every cell
   from the menu, Run > Run All Cells, as a reader would;
3. checks that every code cell ran once, in order, and that none shows an
   error: neither on the page (a traceback in an output) nor in the notebook
   as JupyterLab saves it (an output of type ``error``, which the page does
   not tell apart from other stderr). Warnings on stderr are allowed here:
   chapter 1 prints none, and nbval already fails on any stderr output that
   the committed chapter does not have;
4. moves the explorer's ``t`` slider and checks that the kernel redraws the
   view it drives: the slider's value changes, and so do the image's bytes;
5. fails on any uncaught JavaScript exception of the page.

All problems are reported at once, and a screenshot is written to
``_build/screenshots/lab-01_mdp.png``. JupyterLab and its kernel are shut down
at the end, whatever happened.
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import secrets
import signal
import socket
import subprocess
import sys
import time
import urllib.request
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any
from urllib.parse import urlsplit

import pytest

from tests import test_site

# The session's Chromium with its skip rule, shared with the site test rather than copied.
browser = test_site.browser

# With --dist loadscope (pyproject.toml) a module is one scope already: the
# server fixture and the test stay on one worker. The group does the same
# under --dist loadgroup.
pytestmark = pytest.mark.xdist_group("jupyterlab")

CHAPTER = test_site.ROOT / "book" / "01_mdp.ipynb"
SCREENSHOT = test_site.SCREENSHOTS / "lab-01_mdp.png"

# Measured on this shared 2-core machine, from idle to a load average of 7 (other
# sessions building and executing the book): the server answers in 5-17 s, the
# Lab's page has the kernel idle 10-30 s later, and Run All Cells takes 24-72 s
# (nbval's run of the chapter on an idle machine: 17 s). Each timeout is about
# three times the worst of these, so that only a hang fails.
SERVER_START_TIMEOUT_S = 60
KERNEL_READY_TIMEOUT_MS = 90_000
RUN_ALL_TIMEOUT_MS = 180_000
TIMEOUT_MS = 20_000

# A Python error as IPython renders it: the traceback's header, or its last
# line, "SomeError: message" (a SyntaxError has no header).
_ERROR_TEXT = re.compile(
    r"Traceback \(most recent call last\)|^[\w.]*(Error|Exception|Interrupt)\b(:|$)",
    re.MULTILINE,
)


@dataclass
class Lab:
    """A running JupyterLab: where it listens, what it serves, where it logs."""

    url: str
    token: str
    root: Path
    log: Path
    code_cells: list[str]
    """The first line of each code cell of the copied chapter, in order."""
    timings: dict[str, float] = field(default_factory=dict)
    """Seconds each stage took, printed with the result: the machine is shared."""

    def notebook_url(self, name: str) -> str:
        return f"{self.url}lab/tree/{name}?token={self.token}"

    def cell(self, n: int) -> str:
        line = self.code_cells[n] if n < len(self.code_cells) else "?"
        return f"code cell {n + 1} ({line[:50]!r})"


# --- the server ----------------------------------------------------------------------


def _free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def _copy_without_outputs(source: Path, target: Path) -> list[str]:
    """Copy a notebook with its outputs, prompts and saved widget state cleared.

    Otherwise the page would show the committed outputs before anything ran,
    and a cell that never ran would look just like one that did.
    """
    notebook = json.loads(source.read_text())
    notebook["metadata"].pop("widgets", None)
    first_lines = []
    for cell in notebook["cells"]:
        if cell["cell_type"] == "code":
            cell["outputs"] = []
            cell["execution_count"] = None
            first_lines.append(("".join(cell["source"]).splitlines() or [""])[0])
    target.write_text(json.dumps(notebook, indent=1))
    return first_lines


def _write_settings(settings: Path) -> None:
    """JupyterLab user settings that keep the page checkable."""
    values = {
        # Without windowing every cell stays in the page, so every prompt and
        # output can be read, not only those scrolled into view.
        "notebook-extension/tracker": {"windowingMode": "none"},
        # The "get notified about official Jupyter news?" toast covers the notebook.
        "apputils-extension/notification": {"fetchNews": "false"},
    }
    for plugin, value in values.items():
        file = settings / "@jupyterlab" / f"{plugin}.jupyterlab-settings"
        file.parent.mkdir(parents=True, exist_ok=True)
        file.write_text(json.dumps(value))


def _processes() -> dict[int, tuple[int, int]]:
    """Every process's parent and start time (from Linux's /proc)."""
    found = {}
    for stat in Path("/proc").glob("[0-9]*/stat"):
        with contextlib.suppress(OSError, IndexError, ValueError):
            # after the command name, which is in parentheses and may contain
            # spaces: state, parent, ... and the start time, 20th
            fields = stat.read_text().rsplit(")", 1)[1].split()
            found[int(stat.parent.name)] = (int(fields[1]), int(fields[19]))
    return found


def _descendants(pid: int) -> dict[int, int]:
    """The processes ``pid`` started, and theirs, each with its start time."""
    processes = _processes()
    found: dict[int, int] = {}
    todo = [pid]
    while todo:
        parent = todo.pop()
        for child, (ppid, started) in processes.items():
            if ppid == parent:
                found[child] = started
                todo.append(child)
    return found


def _log_tail(log: Path, lines: int = 25) -> str:
    text = log.read_text(errors="replace").strip() if log.exists() else ""
    return "\n".join(text.splitlines()[-lines:]) or "(nothing logged yet)"


def _wait_for_server(process: subprocess.Popen[bytes], status_url: str, log: Path) -> None:
    # No browser can wait on this yet, hence a poll: each request is answered,
    # or refused, at once.
    deadline = time.monotonic() + SERVER_START_TIMEOUT_S
    while time.monotonic() < deadline:
        if process.poll() is not None:
            pytest.fail(f"JupyterLab exited with status {process.returncode} before it answered; "
                        f"the end of its log ({log}):\n{_log_tail(log)}", pytrace=False)
        with contextlib.suppress(OSError), urllib.request.urlopen(status_url, timeout=5) as answer:
            if answer.status == 200:
                return
        time.sleep(0.2)
    pytest.fail(f"JupyterLab did not answer {status_url.split('?')[0]} within "
                f"{SERVER_START_TIMEOUT_S} s; the end of its log ({log}):\n{_log_tail(log)}",
                pytrace=False)


def _stop(process: subprocess.Popen[bytes]) -> None:
    """Stop the server and every kernel it started, even one it lost track of."""
    started = _descendants(process.pid)
    # SIGTERM lets the server shut its kernels down cleanly; they run in
    # sessions of their own, which a signal to the server's group would miss.
    process.terminate()
    try:
        process.wait(timeout=20)
    except subprocess.TimeoutExpired:
        process.kill()
        process.wait(timeout=10)
    # Only a process that is still the one the server started: its id may have
    # been given to another process since.
    alive = _processes()
    for pid, started_at in started.items():
        if pid in alive and alive[pid][1] == started_at:
            with contextlib.suppress(ProcessLookupError, PermissionError):
                os.kill(pid, signal.SIGKILL)


@pytest.fixture(scope="module")
def lab(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Lab]:
    """JupyterLab serving a copy of chapter 1, isolated from the user's configuration."""
    root = tmp_path_factory.mktemp("lab-root")
    home = tmp_path_factory.mktemp("lab-home")
    code_cells = _copy_without_outputs(CHAPTER, root / CHAPTER.name)
    settings = home / "config" / "lab" / "user-settings"
    _write_settings(settings)
    dirs = {
        "JUPYTER_CONFIG_DIR": home / "config",
        "JUPYTER_DATA_DIR": home / "data",
        "JUPYTER_RUNTIME_DIR": home / "runtime",
        "JUPYTERLAB_SETTINGS_DIR": settings,
        "JUPYTERLAB_WORKSPACES_DIR": home / "workspaces",
        "IPYTHONDIR": home / "ipython",
        # the kernel's cell files, and the folder chapter 1 saves a demonstration in
        "TMPDIR": home / "tmp",
    }
    for path in dirs.values():
        path.mkdir(parents=True, exist_ok=True)
    env = {
        key: value for key, value in os.environ.items()
        # the user's own Jupyter search paths and matplotlib backend stay out
        if not key.startswith(("JUPYTER", "IPYTHON")) and key != "MPLBACKEND"
    }
    env.update({key: str(path) for key, path in dirs.items()})
    token = secrets.token_hex(24)
    port = _free_port()
    command = [
        sys.executable, "-m", "jupyterlab", "--no-browser",
        "--ServerApp.ip=127.0.0.1", f"--ServerApp.port={port}",
        # if another process took the port meanwhile, fail rather than move elsewhere
        "--ServerApp.port_retries=0",
        f"--IdentityProvider.token={token}", f"--ServerApp.root_dir={root}",
        # containers and CI often run as root, which Jupyter refuses by default
        "--allow-root",
        # nothing from the internet: no news feed, no update check, no PyPI listing
        "--LabApp.news_url=None",
        "--LabApp.check_for_updates_class=jupyterlab.NeverCheckForUpdate",
        "--LabApp.extension_manager=readonly",
        "--ServerApp.terminals_enabled=False",
        # jupyter_lsp would look for language servers by running npm, which logs into ~/.npm
        "--LanguageServerManager.autodetect=False",
        # should this process be killed before its teardown, the server still exits
        "--ServerApp.shutdown_no_activity_timeout=600",
    ]
    log = home / "jupyterlab.log"
    start = time.monotonic()
    with log.open("wb") as output:
        process = subprocess.Popen(command, cwd=root, env=env, stdin=subprocess.DEVNULL,
                                   stdout=output, stderr=subprocess.STDOUT)
    try:
        url = f"http://127.0.0.1:{port}/"
        _wait_for_server(process, f"{url}api/status?token={token}", log)
        server = Lab(url=url, token=token, root=root, log=log, code_cells=code_cells)
        server.timings["server start"] = time.monotonic() - start
        yield server
    finally:
        _stop(process)


# --- what the page did -----------------------------------------------------------------


class LabLog:
    """Uncaught exceptions and console errors of the Lab's page."""

    def __init__(self, context: Any, page: Any, lab_url: str) -> None:
        self.origin = urlsplit(lab_url).netloc
        self.exceptions: list[str] = []
        self.console_errors: list[str] = []
        # The live chapter, unlike the site, asks for outside resources
        # (matplotlib's animation HTML links a CDN's icon font). Blocking them
        # keeps the test the same with or without a network.
        context.route(lambda url: not self.is_local(url), lambda route: route.abort())
        page.on("pageerror", self._exception)
        page.on("console", self._console)

    def is_local(self, url: str) -> bool:
        parts = urlsplit(url)
        return parts.scheme in ("data", "blob", "about") or parts.netloc == self.origin

    def _exception(self, error: Any) -> None:
        self.exceptions.append(f"{error.name}: {error.message}")

    def _console(self, message: Any) -> None:
        url = message.location.get("url", "")
        if message.type == "error" and (not url or self.is_local(url)):
            self.console_errors.append(message.text[:300])


# --- the steps, each returning the problems it found -----------------------------------

_KERNEL_IDLE = """() => [...document.querySelectorAll('.jp-StatusBar-TextItem')]
    .some(e => / \\| Idle$/.test(e.textContent) && !e.textContent.startsWith('No Kernel'))"""

_KERNEL_STATUS = """() => [...document.querySelectorAll('.jp-StatusBar-TextItem')]
    .map(e => e.textContent.trim()).filter(t => t.includes(' | ')).join('; ')"""

_PROMPTS = """() => [...document.querySelectorAll('.jp-CodeCell .jp-InputArea-prompt')]
    .map(p => p.textContent.trim())"""

# Started (a prompt is no longer "[ ]:") and done: nothing queued or running
# ("[*]:") and the kernel idle. A failing cell stops Run All, and the cells
# after it go back to "[ ]:", so this also ends a run that stopped early.
_RUN_FINISHED = f"""() => {{
  const prompts = ({_PROMPTS})();
  return prompts.some(p => p !== '[ ]:') && !prompts.includes('[*]:') && ({_KERNEL_IDLE})();
}}"""

_STDERR = """() => [...document.querySelectorAll('.jp-CodeCell')].flatMap((cell, n) =>
    [...cell.querySelectorAll(
        '.jp-OutputArea-output[data-mime-type="application/vnd.jupyter.stderr"]')]
    .map(output => [n, output.textContent]))"""

# The bytes behind the image widget's blob: URL, not the URL, which is new on
# every update even if the picture is the same.
_IMAGE = """async (img) => {
  await img.decode().catch(() => null);
  const bytes = await (await fetch(img.src)).arrayBuffer();
  const digest = await crypto.subtle.digest('SHA-256', bytes);
  return {
    src: img.src, size: bytes.byteLength, width: img.naturalWidth,
    digest: [...new Uint8Array(digest)].map(b => b.toString(16).padStart(2, '0')).join(''),
  };
}"""


def open_notebook(page: Any, lab: Lab) -> list[str]:
    """The copied chapter, open in the Lab, with its kernel started and idle."""
    page.goto(lab.notebook_url(CHAPTER.name), wait_until="load")
    try:
        page.wait_for_function(_KERNEL_IDLE, timeout=KERNEL_READY_TIMEOUT_MS, polling=250)
    except Exception:  # Playwright's TimeoutError
        status = page.evaluate(_KERNEL_STATUS) or "no kernel status in the status bar"
        return [f"the notebook's kernel was not idle within {KERNEL_READY_TIMEOUT_MS // 1000} s "
                f"({status}); the end of the server's log:\n{_log_tail(lab.log)}"]
    return []


def run_all_cells(page: Any) -> list[str]:
    """Run > Run All Cells, then wait until the kernel has finished."""
    page.get_by_role("menuitem", name="Run", exact=True).click()
    page.locator("li.lm-Menu-item[data-command='runmenu:run-all']").click()
    try:
        page.wait_for_function(_RUN_FINISHED, timeout=RUN_ALL_TIMEOUT_MS, polling=250)
    except Exception:  # Playwright's TimeoutError
        return [f"Run All Cells did not finish within {RUN_ALL_TIMEOUT_MS // 1000} s; "
                f"prompts: {' '.join(page.evaluate(_PROMPTS))}"]
    return []


def check_cells_ran(page: Any, lab: Lab) -> list[str]:
    """Every code cell ran once, in order, in the fresh kernel: prompts [1]: to [N]:."""
    prompts = page.evaluate(_PROMPTS)
    if len(prompts) != len(lab.code_cells):
        return [f"the page shows {len(prompts)} code cells, the chapter has "
                f"{len(lab.code_cells)}"]
    not_run = [n for n, prompt in enumerate(prompts) if prompt == "[ ]:"]
    problems = [f"{lab.cell(n)} shows the prompt {prompt}, not [{n + 1}]:"
                for n, prompt in enumerate(prompts)
                if prompt != f"[{n + 1}]:" and n not in not_run]
    if not_run:
        problems.append(f"{len(not_run)} code cells did not run (prompt [ ]:), from "
                        f"{lab.cell(not_run[0])}: " + ", ".join(str(n + 1) for n in not_run))
    return problems


def check_page_errors(page: Any, lab: Lab) -> list[str]:
    """No output on the page shows a Python error."""
    problems = []
    for n, text in page.evaluate(_STDERR):
        if _ERROR_TEXT.search(text):
            tail = " | ".join(line.strip() for line in text.strip().splitlines()[-3:])
            problems.append(f"{lab.cell(n)} shows an error: {tail[:300]}")
    return problems


def check_saved_notebook(page: Any, lab: Lab) -> list[str]:
    """File > Save Notebook, then no output of type ``error`` in the saved file."""
    page.get_by_role("menuitem", name="File", exact=True).click()
    page.locator("li.lm-Menu-item[data-command='docmanager:save']").click()
    tab = page.locator(".lm-DockPanel-tabBar .lm-TabBar-tab", has_text=CHAPTER.name)
    try:
        # The dirty mark goes once the server has written the file.
        page.wait_for_function("(tab) => !tab.classList.contains('jp-mod-dirty')",
                               arg=tab.element_handle(), timeout=TIMEOUT_MS)
    except Exception:  # Playwright's TimeoutError
        return [f"File > Save Notebook did not save {CHAPTER.name}"]
    notebook = json.loads((lab.root / CHAPTER.name).read_text())
    code = [cell for cell in notebook["cells"] if cell["cell_type"] == "code"]
    return [f"{lab.cell(n)} raised {output.get('ename')}: {output.get('evalue')}"
            for n, cell in enumerate(code)
            for output in cell["outputs"] if output["output_type"] == "error"]


def check_explorer(page: Any, must_exist: bool = True) -> list[str]:
    """Moving the explorer's slider makes the kernel redraw the image it drives."""
    explorer = page.locator(
        ".jp-OutputArea-output .widget-vbox:has(.widget-hslider):has(img.widget-image)")
    if explorer.count() == 0 and not must_exist:
        return []
    if explorer.count() != 1:
        return [f"expected one episode explorer (a slider over an image), found "
                f"{explorer.count()}"]
    explorer.scroll_into_view_if_needed()
    handle = explorer.locator(".noUi-handle")
    image = explorer.locator("img.widget-image")
    readout = explorer.locator(".widget-readout")
    with contextlib.suppress(Exception):  # Playwright's TimeoutError; an empty image is reported
        page.wait_for_function("(img) => img.src.startsWith('blob:')",
                               arg=image.element_handle(), timeout=TIMEOUT_MS)
    before = {"value": handle.get_attribute("aria-valuenow"), "readout": readout.inner_text(),
              **image.evaluate(_IMAGE)}
    end = handle.get_attribute("aria-valuemax")
    # Keys move a noUiSlider as a drag does, with one "change" at the end,
    # which is when a continuous_update=False slider tells the kernel.
    handle.press("End")
    with contextlib.suppress(Exception):  # Playwright's TimeoutError, reported below
        page.wait_for_function("([img, src]) => img.src !== src",
                               arg=[image.element_handle(), before["src"]], timeout=TIMEOUT_MS)
    after = {"value": handle.get_attribute("aria-valuenow"), "readout": readout.inner_text(),
             **image.evaluate(_IMAGE)}
    problems = []
    if after["value"] == before["value"] or after["value"] != end:
        problems.append(f"the slider did not move to its end ({end}): value "
                        f"{before['value']} -> {after['value']}, readout "
                        f"{before['readout']} -> {after['readout']}")
    for when, state in (("before", before), ("after", after)):
        if not (state["size"] and state["width"]):
            problems.append(f"the explorer's image is empty {when} the slider moved: {state}")
    if after["src"] == before["src"]:
        problems.append(f"the kernel did not redraw the explorer within {TIMEOUT_MS // 1000} s "
                        f"of its slider moving to t = {after['readout']}")
    elif after["digest"] == before["digest"]:
        problems.append(f"the explorer draws the same image at t = {before['readout']} and "
                        f"t = {after['readout']}")
    return problems


# --- the test -----------------------------------------------------------------------


def test_chapter_1_runs_live_in_jupyterlab(browser: Any, lab: Lab) -> None:
    """Chapter 1 opened in JupyterLab, all its cells run, and its explorer moved."""
    context = browser.new_context(viewport=test_site.VIEWPORT)
    context.set_default_timeout(TIMEOUT_MS)
    page = context.new_page()
    log = LabLog(context, page, lab.url)
    last = [time.monotonic()]

    def timed(stage: str, problems: list[str]) -> list[str]:
        lab.timings[stage] = time.monotonic() - last[0]
        last[0] = time.monotonic()
        return problems

    try:
        problems = timed("kernel idle", open_notebook(page, lab))
        if not problems:
            problems += timed("run all", run_all_cells(page))
            problems += check_cells_ran(page, lab)
            problems += check_page_errors(page, lab)
            problems += timed("saved", check_saved_notebook(page, lab))
            # after a failed cell the explorer may never have been made: no news then
            problems += timed("explorer", check_explorer(page, must_exist=not problems))
    finally:
        SCREENSHOT.parent.mkdir(parents=True, exist_ok=True)
        with contextlib.suppress(Exception):  # a failed screenshot must not hide the failure
            page.screenshot(path=SCREENSHOT)
        context.close()
    print("seconds per stage:", ", ".join(f"{stage} {t:.1f}" for stage, t in lab.timings.items()))
    problems += [f"JavaScript exception in the page: {e}" for e in log.exceptions]
    if problems and log.console_errors:
        problems.append("console errors, for context: " + " | ".join(log.console_errors))
    assert not problems, (f"chapter 1 in JupyterLab (screenshot {SCREENSHOT}, server log "
                          f"{lab.log}):\n  " + "\n  ".join(problems))
