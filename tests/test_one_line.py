"""Every failure is one line on stderr and an exit status, never a traceback, and early.

Each case runs ``python -m oneshot`` as a reader runs it, a subprocess: an
interruption, a memory limit, the streams' encoding and the environment
variables are the process's own.  Progress bars, which long work draws on
stderr, are not lines of output.
"""

import errno
import json
import os
import resource
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import pytest

from oneshot import protocol
from oneshot.lab import shipped

BOOK_REPRODUCTION = Path(__file__).resolve().parent.parent / "book" / "results" / "reproduction"


def oneshot(*args: str, env: dict | None = None, preexec_fn=None,
            python: tuple[str, ...] = ("-m", "oneshot")) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, *python, *args], capture_output=True, text=True,
                          errors="backslashreplace", timeout=300,
                          env={**os.environ, **(env or {})}, preexec_fn=preexec_fn)


def lines(stderr: str) -> list[str]:
    return [line for line in stderr.splitlines() if line.strip() and "%|" not in line]


def one_line(run: subprocess.CompletedProcess, status: int, words: str = "") -> str:
    """The run's one line on stderr, after checking its exit status and that it names ``words``."""
    assert run.returncode == status, run.stderr
    assert "Traceback" not in run.stderr, run.stderr
    err = lines(run.stderr)
    assert len(err) == 1, run.stderr
    assert words in err[0], err[0]
    return err[0]


# --- fast: --help and a bad argument import neither torch nor gymnasium ----------------------


def imported(stderr: str) -> set[str]:
    """The modules ``python -X importtime`` reports."""
    return {line.rsplit("|", 1)[1].strip() for line in stderr.splitlines()
            if line.startswith("import time:") and "|" in line}


@pytest.mark.parametrize("args", [
    ["--help"], ["imitate", "--help"], ["evaluate", "--help"],
    ["evaluate", "--env", "CartPole-v1", "--policy", "random", "--episodes", "0"],
    ["imitate", "--env", "CartPole-v1", "--seed", "0"],
    ["study", "--out", "x", "--env", "Acrobot-v1"],
])
def test_help_and_a_bad_argument_answer_before_torch_is_imported(args):
    run = oneshot(*args, python=("-X", "importtime", "-m", "oneshot"))
    modules = imported(run.stderr)
    assert "oneshot.lab.cli" in modules
    assert not modules & {"torch", "gymnasium", "numpy"}, sorted(modules)
    if args[-1] != "--help":
        assert run.returncode == 2
        assert len([line for line in lines(run.stderr) if "import time:" not in line]) == 1


def test_the_parsers_choices_are_the_environments_the_book_studies():
    from oneshot.lab import reproduce, study

    assert set(study.VARIANTS) == set(protocol.ALL_ENVIRONMENTS)
    assert reproduce.ALL_ENVIRONMENTS == protocol.ALL_ENVIRONMENTS


# --- Ctrl-C and a memory limit, at any moment ---------------------------------------------


def _as_from_a_terminal() -> None:
    """In the child: Ctrl-C as a shell's foreground command gets it, delivered and at its
    default (a worker of the test runner may have inherited it ignored or blocked)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})


def interrupted(after: set[str], delay: float) -> None:
    """SIGINT ``delay`` seconds after the first of the modules ``after`` is imported; the run
    must end with one line and status 130."""
    out = tempfile.mkdtemp(prefix="oneshot-interrupted-")
    process = subprocess.Popen(  # Pendulum's expert, 4e6 steps: still training at the last moment
        [sys.executable, "-X", "importtime", "-m", "oneshot", "expert", "--env",
         "Pendulum-v1", "--seed", "0", "--out", out],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        preexec_fn=_as_from_a_terminal)
    first = [process.stderr.readline()]
    while first[-1] and not imported(first[-1]) & after:
        first.append(process.stderr.readline())
    time.sleep(delay)
    process.send_signal(signal.SIGINT)
    try:
        _, err = process.communicate(timeout=60)
    except subprocess.TimeoutExpired:
        process.kill()  # a run that ignored Ctrl-C must not go on loading the other tests
        process.communicate()
        raise
    finally:
        shutil.rmtree(out, ignore_errors=True)
    err = "".join(line for line in [*first, *err.splitlines(True)]
                  if not line.startswith("import time:"))
    one_line(subprocess.CompletedProcess(process.args, process.returncode, "", err), 130,
             "interrupted")


@pytest.mark.parametrize("delay", [0.0, 0.05, 0.1, 0.3, 0.6, 1.0, 2.0, 3.0])
@pytest.mark.slow
def test_ctrl_c_at_any_early_moment_is_one_line_and_status_130(delay):
    """From the command line's first import (``oneshot.errors``): during the imports, the
    parsing, the work.  Before it, the interpreter's own start and runpy's search for
    ``oneshot.__main__`` are Python's, which no code of ours can guard."""
    interrupted({"oneshot.errors"}, delay)


@pytest.mark.parametrize("attempt", range(3))
@pytest.mark.slow
def test_ctrl_c_inside_torchs_initialisation_is_one_line_and_status_130(attempt):
    """When torch's import has just loaded ``queue``, in its C++ initialisation, where a
    KeyboardInterrupt terminates the process (SIGABRT, pybind11::error_already_set) in 3
    attempts of 4; main holds Ctrl-C back until torch is loaded."""
    interrupted({"queue", "torch"}, 0.0)


def _limit_memory(megabytes: int):
    def limit() -> None:
        resource.setrlimit(resource.RLIMIT_AS, (megabytes * 10**6, megabytes * 10**6))

    return limit


def test_a_memory_limit_too_small_for_torch_is_one_line():
    run = oneshot("evaluate", "--env", "CartPole-v1", "--policy", "random", "--episodes", "2",
                  preexec_fn=_limit_memory(500))
    one_line(run, 2, "memory")
    assert oneshot("--help", preexec_fn=_limit_memory(500)).returncode == 0


# --- item 9's tracebacks --------------------------------------------------------------------


def test_an_unknown_mujoco_renderer_is_one_line():
    run = oneshot("evaluate", "--env", "Hopper-v5", "--policy", "random", "--episodes", "1",
                  env={"MUJOCO_GL": "bogus"})
    one_line(run, 2, "MUJOCO_GL")


def _set(path: Path, key: str, value) -> None:
    record = json.loads(path.read_text())
    record[key] = value
    path.write_text(json.dumps(record))


def _set_unit(path: Path, key: str, value) -> None:
    record = json.loads(path.read_text())
    record["unit"][key] = value
    path.write_text(json.dumps(record))


def _delete(path: Path, key: str) -> None:
    record = json.loads(path.read_text())
    del record[key]
    path.write_text(json.dumps(record))


@pytest.mark.parametrize(("unit", "change", "words"), [
    pytest.param("CartPole-v1-gan", lambda path: _delete(path, "returns"), "returns",
                 id="no-returns"),
    pytest.param("CartPole-v1-gail-seed1002", lambda path: _set(path, "returns", ["x"]),
                 "returns", id="returns-a-string"),
    pytest.param("Pendulum-v1-trpo", lambda path: _set(path, "returns", [1.0, [2.0]]),
                 "returns", id="returns-ragged"),
    pytest.param("CartPole-v1-bc+mirror", lambda path: _set(path, "returns", [[1.0] * 100] * 4),
                 "returns", id="returns-of-too-few-seeds"),
    pytest.param("Pendulum-v1-gan-timing-run1", lambda path: _delete(path, "minutes_for_table2"),
                 "minutes_for_table2", id="no-minutes"),
    pytest.param("CartPole-v1-bc", lambda path: _set_unit(path, "files", ["policies/x.pt"]),
                 "unit.files", id="files-a-list"),
    pytest.param("CartPole-v1-bc", lambda path: _set_unit(path, "key", "another") or
                 _set_unit(path, "settings", ["env"]), "other settings", id="settings-a-list"),
    pytest.param("Pendulum-v1-optimal", lambda path: _set_unit(path, "provenance", ["x"]), "",
                 id="provenance-a-list"),
])
@pytest.mark.slow
def test_a_unit_record_edited_by_hand_is_one_line(tmp_path, unit, change, words):
    """The book's finished reproduction, resumed: every unit is done, so only the records are
    read; one of them is changed."""
    out = tmp_path / "reproduction"
    shutil.copytree(BOOK_REPRODUCTION, out)
    change(out / "units" / f"{unit}.json")
    run = oneshot("reproduce", "--out", str(out))
    if words:
        assert unit in one_line(run, 2, words)
    else:  # provenance is only counted: an unreadable one counts as unknown
        assert run.returncode == 0 and "Traceback" not in run.stderr, run.stderr


def test_a_path_with_an_undecodable_byte_prints_under_strict_utf8(tmp_path):
    out = tmp_path / "demo\udcff.npz"
    run = oneshot("demo", "--env", "CartPole-v1", "--seed", "0", "--out", str(out),
                  env={"PYTHONIOENCODING": "utf-8:strict"})
    assert run.returncode == 0 and "Traceback" not in run.stderr, run.stderr
    assert os.path.exists(os.fsencode(out)) and "demo\\udcff.npz" in run.stdout


# --- 10: errors found before any unit starts ---------------------------------------------------


def test_a_window_longer_than_the_demonstration_is_refused_before_any_unit(tmp_path):
    run = oneshot("imitate", "--env", "CartPole-v1", "--seed", "0", "--window", "501",
                  "--samples", "2000", "--out", str(tmp_path / "out"))
    line = one_line(run, 2, "window m=501 is longer than the demonstration (T=500)")
    assert "again" not in line and not (tmp_path / "out").exists()


def test_a_one_step_demonstration_is_refused_before_any_unit(tmp_path):
    from oneshot import gan
    from oneshot.demos import Demonstration

    shipped_demo = Demonstration.load(shipped.demo_path("Pendulum-v1"), "Pendulum-v1")
    one_step = replace(shipped_demo, observations=shipped_demo.observations[:1],
                       actions=shipped_demo.actions[:1], rewards=shipped_demo.rewards[:1])
    one_step.save(tmp_path / "one.npz")
    run = oneshot("imitate", "--env", "Pendulum-v1", "--seed", "0", "--samples", "2000",
                  "--demo", str(tmp_path / "one.npz"), "--out", str(tmp_path / "out"))
    window = gan.default_config("Pendulum-v1").window  # the study's choice, not the paper's 50
    line = one_line(run, 2, f"window m={window} is longer than the demonstration (T=1)")
    assert "again" not in line and not (tmp_path / "out").exists()


def test_a_mirror_image_that_does_not_exist_is_refused_before_any_unit(tmp_path):
    run = oneshot("imitate", "--env", "Hopper-v5", "--seed", "0", "--samples", "2000",
                  "--mirror", "--out", str(tmp_path / "out"))
    one_line(run, 2, "no built-in symmetry for Hopper-v5")
    assert not (tmp_path / "out").exists()


COMPILED_RUN = """
from oneshot import gan
from oneshot.lab import shipped
from oneshot.demos import Demonstration
from oneshot.fast import gan as fast_gan

demo = Demonstration.load(shipped.demo_path("CartPole-v1"), "CartPole-v1")
result = fast_gan.train(gan.default_config("CartPole-v1", samples=4_000), [demo], [0],
                        native=False, compile=True)
print(result.samples, result.compile_seconds)
"""


@pytest.mark.slow
def test_a_broken_compiler_cache_falls_back_to_eager(tmp_path):
    cache = tmp_path / "cache"
    cache.write_text("a file, not a folder")
    run = oneshot(python=("-c", COMPILED_RUN), env={"TORCHINDUCTOR_CACHE_DIR": str(cache),
                                                    "ONESHOT_CACHE": str(tmp_path / "ours")})
    one_line(run, 0, "compiling the update failed here (FileExistsError")
    assert run.stdout.split() == ["4000", "0.0"]  # trained every sample, none compiled


# --- 12: what a message says -----------------------------------------------------------------


def test_control_characters_and_undecodable_bytes_in_a_path_are_escaped(tmp_path):
    (tmp_path / "file").write_text("not a folder")
    out = tmp_path / "file" / "a\nb\x1b\udcff"
    run = oneshot("imitate", "--env", "CartPole-v1", "--seed", "0", "--out", str(out),
                  env={"PYTHONIOENCODING": "utf-8:strict"})
    one_line(run, 2, "a\\nb\\x1b\\xff")


FULL_DISK = """
import errno, os, runpy, sys

def fsync(descriptor):  # the disk fills as the file is flushed: the error names no file
    raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

os.fsync = fsync
sys.argv = ["oneshot", *sys.argv[1:]]
runpy.run_module("oneshot", run_name="__main__")
"""


def test_a_full_disk_names_the_output(tmp_path):
    out = tmp_path / "demo.npz"
    run = oneshot("demo", "--env", "CartPole-v1", "--seed", "0", "--out", str(out),
                  python=("-c", FULL_DISK))
    one_line(run, 2, f"{out}: {os.strerror(errno.ENOSPC)}")
    assert not list(tmp_path.iterdir())
