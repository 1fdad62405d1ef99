"""oneshot.lab.staleness: which committed results the code has moved past."""

import json
import subprocess
from pathlib import Path

import pytest

from oneshot.lab import staleness
from oneshot.lab.cli import main


def test_the_study_depends_on_the_c_update_and_the_trainers_not_on_the_pictures():
    names = {path.relative_to(staleness.ROOT).as_posix()
             for path in staleness.closure("oneshot.lab.study")}
    assert {"oneshot/lab/study.py", "oneshot/fast/gan.py", "oneshot/fast/native.py",
            "oneshot/fast/gan_update.c", "oneshot/gan.py", "oneshot/lab/__init__.py",
            "oneshot/__init__.py", "oneshot/windows.py"} <= names
    assert not any(name.startswith("oneshot/pictures/") for name in names)
    trpo = {path.name for path in staleness.closure("oneshot.lab.bench")}
    assert "gan_update.c" not in trpo, "only a module that names a C source depends on it"


def test_a_task_named_without_its_room_is_found_in_it():
    assert staleness.task_module("oneshot.study") == "oneshot.lab.study"
    assert staleness.task_module("oneshot.lab.study") == "oneshot.lab.study"
    assert staleness.closure(staleness.task_module("oneshot.nothing")) == []


def git(folder: Path, *args: str) -> str:
    return subprocess.run(["git", "-c", "user.name=t", "-c", "user.email=t@t", *args],
                          cwd=folder, check=True, capture_output=True, text=True).stdout


@pytest.fixture
def package(tmp_path, monkeypatch):
    """A package named oneshot in a git checkout of its own: ``top`` imports ``low``
    inside a function and ``rooms.deep`` relatively; ``apart`` imports nothing."""
    root = tmp_path / "checkout"
    code = root / "oneshot"
    (code / "rooms").mkdir(parents=True)
    (code / "__init__.py").write_text("")
    (code / "rooms" / "__init__.py").write_text("")
    (code / "top.py").write_text("from .rooms import deep\n\ndef f():\n"
                                 "    import oneshot.low\n")
    (code / "low.py").write_text("X = 1\n")
    (code / "rooms" / "deep.py").write_text("SOURCE = 'kernel.c'\n")
    (code / "rooms" / "kernel.c").write_text("int x;\n")
    (code / "rooms" / "other.c").write_text("int y;\n")
    (code / "apart.py").write_text("Y = 2\n")
    git(root, "init", "-q")
    git(root, "add", ".")
    git(root, "commit", "-qm", "first")
    monkeypatch.setattr(staleness, "PACKAGE", code)
    monkeypatch.setattr(staleness, "ROOT", root)
    return root, git(root, "rev-parse", "HEAD").strip()


def record(folder: Path, task: str, commit: str) -> Path:
    path = folder / f"{task}.json"
    path.write_text(json.dumps({"unit": {"task": task, "provenance": {"git_commit": commit}}}))
    return path


def test_a_result_is_stale_once_a_file_of_its_closure_changes(package, tmp_path):
    root, first = package
    names = [path.relative_to(root).as_posix() for path in staleness.closure("oneshot.top")]
    assert names == ["oneshot/__init__.py", "oneshot/low.py", "oneshot/rooms/__init__.py",
                     "oneshot/rooms/deep.py", "oneshot/rooms/kernel.c", "oneshot/top.py"]
    top, apart = record(tmp_path, "oneshot.top.task", first), record(
        tmp_path, "oneshot.apart.task", first)
    assert staleness.stale_results(tmp_path) == []

    (root / "oneshot" / "rooms" / "other.c").write_text("int z;\n")  # named by no module
    assert staleness.stale_results(tmp_path) == []
    (root / "oneshot" / "rooms" / "kernel.c").write_text("int w;\n")  # an edit, uncommitted
    assert [(e.path, e.changed) for e in staleness.stale_results(tmp_path)] == [
        (top, ("oneshot/rooms/kernel.c",))]
    git(root, "commit", "-qam", "second")
    (root / "oneshot" / "low.py").write_text("X = 2\n")
    stale = staleness.stale_results(tmp_path)
    assert [(e.path, e.changed) for e in stale] == [
        (top, ("oneshot/low.py", "oneshot/rooms/kernel.c"))]
    assert staleness.result_staleness(apart).current


def test_a_missing_task_or_a_commit_outside_the_history_is_stale(package, tmp_path):
    _, first = package
    gone = record(tmp_path, "oneshot.gone.task", first)
    elsewhere = record(tmp_path, "oneshot.apart.task", "0" * 40)
    (tmp_path / "table.json").write_text("[1, 2]")
    assert {e.path: e.reason for e in staleness.stale_results(tmp_path)} == {
        gone: "its task's module oneshot.gone no longer exists",
        elsewhere: "000000000000 is not an ancestor of HEAD"}


def test_prose_leaves_a_result_current_and_code_does_not(package, tmp_path):
    root, first = package
    top = record(tmp_path, "oneshot.top.task", first)
    low = root / "oneshot" / "low.py"
    low.write_text('"""What low holds."""\n\n# a comment\nX = 1  # one\n"""The X."""\n')
    assert staleness.result_staleness(top).current
    low.write_text('"""What low holds."""\nX = 1\n\ndef g():\n    """Prose only."""\n')
    assert staleness.result_staleness(top).changed == ("oneshot/low.py",)
    assert staleness.code("def g():\n    'a'\n") == staleness.code("def g():\n    pass\n")


def test_a_commit_that_is_not_one_never_reaches_git(package, tmp_path, monkeypatch):
    crafted = record(tmp_path, "oneshot.apart.task", "--output=" + str(tmp_path / "x"))
    monkeypatch.setattr(staleness, "_git", lambda *args: pytest.fail(f"git {args}"))
    assert staleness.result_staleness(crafted).reason == "it records no commit"


def test_the_command_lists_the_stale_and_refuses_a_bad_file_in_one_line(
        package, tmp_path, capsys):
    root, first = package
    record(tmp_path, "oneshot.top.task", first)
    (root / "oneshot" / "low.py").write_text("X = 3\n")
    assert main(["stale", "--results", str(tmp_path)]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out == ["oneshot.top.task.json (" + first[:7] + "): changed since: oneshot/low.py",
                   f"1 stale result(s) in {tmp_path}"]
    (tmp_path / "broken.json").write_text("{")
    assert main(["stale", "--results", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "broken.json" in err[0], err
    (tmp_path / "broken.json").unlink()
    (tmp_path / "link.json").symlink_to(tmp_path / "oneshot.top.task.json")
    assert main(["stale", "--results", str(tmp_path)]) == 2
    assert "symbolic link" in capsys.readouterr().err
