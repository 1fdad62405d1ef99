"""Nothing is destroyed: a failed or killed command leaves every file it would replace as it was.

``execute`` on a full disk, through a symlink or a hard link; ``demo --out`` onto an existing
file; a lock file hard-linked to another file; ``expert --overwrite`` failing and ``imitate
--overwrite`` killed half-way.  The full disk is a real one where this process may mount a tiny
tmpfs (as root); a write made to fail (half-way through a file, or at its fsync) runs everywhere.
"""

import errno
import json
import os
import pathlib
import signal
import subprocess
import sys
from pathlib import Path

import pytest
import torch

from oneshot.demos import Demonstration
from oneshot.lab import cli, runs
from oneshot.storage import writing
from tests.test_failures import fails

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture
def tiny_disk(tmp_path):
    """A 64 KiB tmpfs: a folder where a write past 64 KiB fails with ENOSPC, as on a full disk."""
    disk = tmp_path / "disk"
    disk.mkdir()
    mounted = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=64k", "tmpfs", str(disk)],
                             capture_output=True, text=True, check=False)
    if mounted.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here ({mounted.stderr.strip()}); the injected "
                    "failure below still runs")
    yield disk
    subprocess.run(["umount", str(disk)], check=True)


def notebook(path: Path, source: str) -> Path:
    """A one-cell notebook; its file is small whatever its cell prints when it runs."""
    path.write_text(json.dumps({
        "cells": [{"cell_type": "code", "execution_count": None, "metadata": {}, "outputs": [],
                   "source": source}],
        "metadata": {"kernelspec": {"name": "python3", "display_name": "Python 3",
                                    "language": "python"}},
        "nbformat": 4, "nbformat_minor": 5}))
    return path


LOUD = "print('x' * 200_000)"
"""A cell whose output (200 kB) does not fit on the tiny disk."""


# --- execute ------------------------------------------------------------------------------


@pytest.mark.slow
def test_execute_on_a_full_disk_leaves_the_notebook_byte_identical(capsys, tiny_disk):
    chapter = notebook(tiny_disk / "chapter.ipynb", LOUD)
    before = chapter.read_bytes()
    line = fails(capsys, "execute", str(chapter), words="No space left on device")
    assert chapter.read_bytes() == before
    assert f"cannot write {chapter}" in line and "its file is unchanged" in line
    assert sorted(tiny_disk.iterdir()) == [chapter], "no temporary file is left behind"


@pytest.mark.slow
def test_execute_whose_write_fails_half_way_leaves_the_notebook_byte_identical(
        capsys, monkeypatch, tmp_path):
    real_write = pathlib.Path.write_bytes

    def half_then_full(self, data):
        real_write(self, data[:len(data) // 2])
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(pathlib.Path, "write_bytes", half_then_full)
    chapter = notebook(tmp_path / "chapter.ipynb", LOUD)
    before = chapter.read_bytes()
    fails(capsys, "execute", str(chapter),
          words=f"cannot write {chapter} (No space left on device); its file is unchanged")
    assert chapter.read_bytes() == before
    assert sorted(tmp_path.iterdir()) == [chapter], "no temporary file is left behind"


@pytest.mark.slow
def test_execute_replaces_the_notebook_by_its_executed_version(capsys, tmp_path):
    chapter = notebook(tmp_path / "chapter.ipynb", "print(6 * 7)")
    assert cli.main(["execute", str(chapter)]) == 0, capsys.readouterr().err
    (cell,) = json.loads(chapter.read_text())["cells"]
    assert "".join(cell["outputs"][0]["text"]) == "42\n"


@pytest.mark.parametrize("link", ["symlink", "hard link"])
def test_execute_refuses_a_linked_notebook_before_running_it(capsys, monkeypatch, tmp_path,
                                                             link):
    monkeypatch.setattr(subprocess, "run", lambda *a, **k: pytest.fail("executed it"))
    target = notebook(tmp_path / "target.ipynb", "print(1)")
    before = target.read_bytes()
    chapter = tmp_path / "chapter.ipynb"
    if link == "symlink":
        chapter.symlink_to(target)
    else:
        os.link(target, chapter)
    fails(capsys, "execute", str(chapter), words=f"{chapter} is a {link}")
    assert target.read_bytes() == before and os.stat(target).st_ino == os.stat(chapter).st_ino


# --- demo --out -----------------------------------------------------------------------------


def test_demo_refuses_an_existing_file_before_playing(capsys, monkeypatch, tmp_path):
    from oneshot import demos

    monkeypatch.setattr(demos, "record_demonstration", lambda *a, **k: pytest.fail("played"))
    existing = tmp_path / "existing.txt"
    existing.write_text("notes\n")
    fails(capsys, "demo", "--env", "CartPole-v1", "--seed", "3", "--out", str(existing),
          words=f"{existing} exists; pass --overwrite")
    assert existing.read_text() == "notes\n"


def test_demo_overwrite_replaces_a_file_in_one_rename_and_never_a_symlink(capsys, tmp_path):
    existing = tmp_path / "existing.npz"
    existing.write_text("notes\n")
    other_name = tmp_path / "other-name.txt"
    os.link(existing, other_name)
    assert cli.main(["demo", "--env", "CartPole-v1", "--seed", "3", "--out", str(existing),
                     "--overwrite"]) == 0, capsys.readouterr().err
    assert Demonstration.load(existing, "CartPole-v1").seed == 3
    # a new file renamed over the name: the old file, under its other name, is as it was
    assert other_name.read_text() == "notes\n"
    link = tmp_path / "link.npz"
    link.symlink_to(other_name)
    fails(capsys, "demo", "--env", "CartPole-v1", "--seed", "3", "--out", str(link),
          "--overwrite", words="is a symlink")
    assert link.is_symlink() and other_name.read_text() == "notes\n"


def test_demo_on_a_full_disk_names_the_file(capsys, tiny_disk):
    filler = tiny_disk / "filler"
    filler.write_bytes(bytes(60 * 1024))  # 4 KiB left: less than a demonstration
    out = tiny_disk / "demo.npz"
    line = fails(capsys, "demo", "--env", "CartPole-v1", "--seed", "3", "--out", str(out),
                 words=f"{out}: No space left on device")
    assert "Errno" not in line
    assert sorted(tiny_disk.iterdir()) == [filler], "no temporary file is left behind"


def test_demo_whose_fsync_fails_names_the_file(capsys, monkeypatch, tmp_path):
    def fsync(descriptor):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(writing.os, "fsync", fsync)
    out = tmp_path / "demo.npz"
    fails(capsys, "demo", "--env", "CartPole-v1", "--seed", "3", "--out", str(out),
          words=f"{out}: No space left on device")
    assert not list(tmp_path.iterdir()), "no temporary file is left behind"


# --- the lock file ---------------------------------------------------------------------------


def test_a_hard_linked_lock_file_is_refused_and_its_other_file_untouched(capsys, tmp_path):
    victim = tmp_path / "victim.txt"
    victim.write_text("keep")
    out = tmp_path / "out"
    out.mkdir()
    os.link(victim, out / writing.LOCK_NAME)
    fails(capsys, "imitate", "--env", "CartPole-v1", "--seed", "0", "--samples", "400",
          "--out", str(out), words="is a hard link of another file")
    assert victim.read_text() == "keep" and (out / writing.LOCK_NAME).read_text() == "keep"
    assert not (out / "units").exists(), "refused before any work"


# --- --overwrite stopped half-way ---------------------------------------------------------------


@pytest.mark.slow
def test_an_expert_overwrite_failing_half_way_leaves_no_old_summary_beside_new_files(
        capsys, monkeypatch, tmp_path):
    out = tmp_path / "expert"
    argv = ["expert", "--env", "CartPole-v1", "--steps", "64", "--out", str(out)]
    assert cli.main([*argv, "--seed", "0"]) == 0, capsys.readouterr().err
    old = {path.name: path.read_bytes() for path in out.iterdir()}
    write_json = runs.write_json

    def full_at_the_summary(path, data):  # the disk fills after expert.pt and curve.json
        if Path(path).name == "summary.json":
            raise OSError(errno.ENOSPC, "No space left on device", str(path))
        write_json(path, data)

    monkeypatch.setattr(runs, "write_json", full_at_the_summary)
    fails(capsys, *argv, "--seed", "1", "--overwrite", words="No space left on device")
    assert not (out / "summary.json").exists(), "the old summary is beside the new expert"
    assert {path.name: path.read_bytes() for path in (out / ".replaced-1").iterdir()} == old
    monkeypatch.undo()
    assert cli.main([*argv, "--seed", "1"]) == 0, capsys.readouterr().err  # unfinished: runs
    assert json.loads((out / "summary.json").read_text())["seed"] == 1


# --- imitate --overwrite killed half-way ------------------------------------------------------


KILLED_AFTER_ITS_FIRST_UNIT = (
    "import os, signal, sys\n"
    "from oneshot.lab import cli, sweeps\n"
    "write = sweeps.Sweep._write\n"
    "def write_then_die(self, unit, finished):\n"
    "    write(self, unit, finished)\n"
    "    os.kill(os.getpid(), signal.SIGKILL)\n"
    "sweeps.Sweep._write = write_then_die\n"
    "sys.exit(cli.main(sys.argv[1:]))\n")
"""The command line, SIGKILLed the moment its first unit's record is on disk."""


def imitate(out: Path, samples: int, *more: str, killed: bool = False) -> None:
    """Two seeds, two units on two cores; in this process, or killed in one of its own."""
    argv = ["imitate", "--env", "CartPole-v1", "--seed", "0", "--seeds", "2", "--samples",
            str(samples), "--out", str(out), *more]
    if not killed:
        assert cli.main(argv) == 0
        return
    run = subprocess.run([sys.executable, "-c", KILLED_AFTER_ITS_FIRST_UNIT, *argv],
                         capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert run.returncode == -signal.SIGKILL, run.stderr


def samples_of(policy: Path) -> int:
    return torch.load(policy, weights_only=True)["config"]["samples"]


def one_run(folder: Path) -> int:
    """The samples of the one run whose summary and policies ``folder`` holds."""
    summary = json.loads((folder / "summary.json").read_text())
    assert sorted(path.name for path in folder.glob("policy_seed*.pt")) == [
        "policy_seed0.pt", "policy_seed1.pt"]
    assert {samples_of(path) for path in folder.glob("policy_seed*.pt")} == {summary["samples"]}
    return summary["samples"]


@pytest.mark.parametrize("then", ["the same --overwrite command", "the plain command"])
@pytest.mark.slow
def test_an_overwrite_killed_after_its_first_unit_leaves_no_mixed_folder(tmp_path, then):
    out = tmp_path / "out"
    imitate(out, 2000)
    imitate(out, 3000, "--overwrite", killed=True)
    if (out / "summary.json").exists():  # what the kill left: never a summary of another run
        assert {samples_of(path) for path in out.glob("policy_seed*.pt")} == {
            json.loads((out / "summary.json").read_text())["samples"]}
    written = {path.name: path.stat().st_mtime_ns for path in (out / "units").glob("*.json")}
    assert written, "the kill came after the first unit of the new run"
    imitate(out, 3000, *(["--overwrite"] if "overwrite" in then else []))
    assert one_run(out) == 3000
    assert {name: (out / "units" / name).stat().st_mtime_ns for name in written} == written, \
        "the unit finished before the kill is resumed, not redone"
    assert one_run(out / ".replaced-1") == 2000, "the old run is set aside whole"
    assert len(list((out / ".replaced-1" / "units").glob("*.json"))) == 2


def test_a_set_aside_killed_half_way_is_finished_by_overwrite_and_refused_without(
        capsys, tmp_path):
    out = tmp_path / "out"
    argv = ["imitate", "--env", "CartPole-v1", "--seed", "0", "--seeds", "2", "--samples",
            "2000", "--out", str(out)]
    assert cli.main(argv) == 0, capsys.readouterr().err
    old = {path.name: path.read_bytes() for path in (out / "units").glob("*.json")}
    (out / writing.SETTING_ASIDE).mkdir()  # killed after moving the summary, its first step
    (out / "summary.json").rename(out / writing.SETTING_ASIDE / "summary.json")
    fails(capsys, *argv, words=f"{out / writing.SETTING_ASIDE} holds a run an interrupted "
          "--overwrite was setting aside")
    assert sorted(old) == sorted(path.name for path in (out / "units").glob("*.json"))
    # the same settings: the finished run is still replaced whole, not resumed
    assert cli.main([*argv, "--overwrite"]) == 0, capsys.readouterr().err
    replaced = out / ".replaced-1"
    assert not (out / writing.SETTING_ASIDE).exists() and one_run(replaced) == 2000
    assert {path.name: path.read_bytes() for path in (replaced / "units").glob("*.json")} == old
    assert one_run(out) == 2000 and sorted(path.name for path in (out / "units").iterdir()) == \
        sorted(old)
