"""Every failure a user or the machine can cause: one line on stderr, exit 2, nothing replaced.

The numbers in the section titles are those of the reliability issue's list.
Most cases run the command line in this process (``cli.main``), which is
what ``python -m oneshot`` calls; the ones about processes run it as one.
"""

import errno
import json
import os
import signal
import stat
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest
import torch

from oneshot import trpo
from oneshot.demos import Demonstration
from oneshot.errors import OneshotError
from oneshot.fast import bc as fast_bc
from oneshot.fast import gan as fast_gan
from oneshot.lab import cli, reproduce, shipped, study
from oneshot.storage import writing
from oneshot.storage.checkpoints import save_checkpoint
from oneshot.storage.writing import claim_folder, json_text, write_json

CARTPOLE = shipped.expert_dir("CartPole-v1") / "expert.pt"


def fails(capsys, *argv: str, words: str = "") -> str:
    """Run the command line; it must exit 2 with exactly one line on stderr, naming ``words``.

    Progress bars, which long work draws on stderr before it fails, are not lines of output.
    """
    status = cli.main(list(argv))
    err = capsys.readouterr().err
    assert status == 2, err
    lines = [line for line in err.strip().splitlines() if line and "%|" not in line]
    assert len(lines) == 1 and "Traceback" not in err, err
    assert words in lines[0], lines[0]
    return lines[0]


def demo_file(tmp_path: Path, **changes) -> Path:
    """The shipped CartPole demonstration, re-saved with some of its arrays changed."""
    with np.load(shipped.demo_path("CartPole-v1"), allow_pickle=False) as archive:
        arrays = {key: archive[key] for key in archive.files}
    path = tmp_path / "demo.npz"
    np.savez(path, **{**arrays, **changes})
    return path


def checkpoint_file(tmp_path: Path, **changes) -> Path:
    """The shipped CartPole expert, re-saved with some record fields changed."""
    record = {**torch.load(CARTPOLE, weights_only=True), **changes}
    path = tmp_path / "crafted.pt"
    torch.save(record, path)
    return path


# --- 1. two runs into one folder ----------------------------------------------------


def test_a_second_run_into_a_claimed_folder_is_refused_naming_the_first(capsys, tmp_path):
    with claim_folder(tmp_path / "R"):
        line = fails(capsys, "reproduce", "--quick", "--out", str(tmp_path / "R"),
                     words="in use by another oneshot run")
        assert f"pid {os.getpid()}" in line
        fails(capsys, "study", "--out", str(tmp_path / "R"), "--seeds", "1", words="in use")
        fails(capsys, "imitate", "--env", "CartPole-v1", "--seed", "0", "--out",
              str(tmp_path / "R"), words="in use")
    assert not (tmp_path / "R" / "arguments.json").exists()


@pytest.mark.slow
def test_two_concurrent_command_lines_give_one_run_and_one_refusal(tmp_path):
    out = str(tmp_path / "R")
    command = [sys.executable, "-m", "oneshot", "imitate", "--env", "Pendulum-v1", "--seed", "0",
               "--samples", "4000000", "--out", out]  # seconds of training: still running
    first = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    while not (tmp_path / "R" / writing.LOCK_NAME).exists() and first.poll() is None:
        time.sleep(0.05)
    time.sleep(0.5)
    assert f"{first.pid}" in (tmp_path / "R" / writing.LOCK_NAME).read_text()
    second = subprocess.run(command, capture_output=True, text=True, timeout=120)
    assert first.wait(timeout=300) == 0, first.stderr.read()
    assert second.returncode == 2 and f"pid {first.pid}" in second.stderr, second.stderr
    assert len(second.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "R" / writing.LOCK_NAME).exists(), "the claim ends with the run"


def test_a_claim_left_by_a_killed_run_does_not_block(tmp_path):
    holder = subprocess.Popen([sys.executable, "-c", (
        "import sys, time; from oneshot.storage.writing import claim_folder\n"
        f"with claim_folder({str(tmp_path)!r}):\n"
        "    print('held', flush=True); time.sleep(60)")], stdout=subprocess.PIPE, text=True)
    assert holder.stdout.readline().strip() == "held"
    holder.send_signal(signal.SIGKILL)
    holder.wait()
    with claim_folder(tmp_path):
        pass


def test_a_resumed_run_with_other_arguments_is_still_refused(tmp_path):
    write_json(tmp_path / "arguments.json", {"budget": {}, "envs": [], "retrain_expert": False})
    with pytest.raises(OneshotError, match="other arguments"):
        reproduce.run(tmp_path, reproduce.QUICK, ("CartPole-v1",))


# --- 2. write errors, and outputs checked before any work ------------------------------


def never_trains(monkeypatch) -> None:
    """Make every trainer a command line may reach fail the test when it is called.

    ``imitate`` trains through ``oneshot.fast``'s trainers, ``expert`` through
    ``trpo.train``.  The imitate cases run with ``--executor serial``: a worker
    process of the default pool imports the package afresh and would train with
    the real functions, however they are replaced here.
    """
    def trained(*args, **kwargs):
        pytest.fail("trained before failing")

    for module in (fast_gan, fast_bc, trpo):
        monkeypatch.setattr(module, "train", trained)


def test_an_output_inside_a_file_fails_before_training(capsys, monkeypatch):
    never_trains(monkeypatch)
    for method in ("gan", "bc"):
        fails(capsys, "imitate", "--env", "CartPole-v1", "--seed", "0", "--method", method,
              "--executor", "serial", "--out", "/etc/passwd/x", words="/etc/passwd/x")
    fails(capsys, "expert", "--env", "CartPole-v1", "--seed", "0", "--out", "/etc/passwd/x",
          words="/etc/passwd/x")


def test_study_into_a_file_fails_at_once(capsys, monkeypatch, tmp_path):
    monkeypatch.setattr(study, "variant_task", lambda *a, **k: pytest.fail("trained a variant"))
    start = time.perf_counter()
    fails(capsys, "study", "--out", "/etc/passwd", "--seeds", "1", words="not a folder")
    assert time.perf_counter() - start < 5


@pytest.mark.parametrize("failure", [
    OSError(errno.ENOSPC, "No space left on device"),
    OSError(errno.EROFS, "Read-only file system"),
])
def test_a_full_or_read_only_disk_is_one_line(capsys, monkeypatch, tmp_path, failure):
    def fsync(descriptor):
        raise failure

    monkeypatch.setattr(writing.os, "fsync", fsync)
    line = fails(capsys, "demo", "--env", "CartPole-v1", "--seed", "3", "--out",
                 str(tmp_path / "d.npz"), words=failure.strerror)
    assert "Errno" not in line
    assert not list(tmp_path.iterdir()), "no temporary file is left behind"


def test_torch_reporting_a_failed_write_is_one_line(capsys, monkeypatch, tmp_path):
    def save(*args, **kwargs):
        raise RuntimeError("basic_ios::clear: iostream error")

    monkeypatch.setattr(torch, "save", save)
    fails(capsys, "expert", "--env", "CartPole-v1", "--seed", "0", "--steps", "64",
          "--out", str(tmp_path / "out"), words="basic_ios::clear")


# --- 3. what an output never replaces ----------------------------------------------------


def test_a_symlink_and_a_fifo_given_as_out_are_never_replaced(capsys, tmp_path):
    target = tmp_path / "target.npz"
    target.write_text("keep")
    link = tmp_path / "link.npz"
    link.symlink_to(target)
    fails(capsys, "demo", "--env", "CartPole-v1", "--seed", "3", "--out", str(link),
          words="is a symlink")
    assert link.is_symlink() and target.read_text() == "keep"
    fifo = tmp_path / "fifo.npz"
    os.mkfifo(fifo)
    fails(capsys, "demo", "--env", "CartPole-v1", "--seed", "3", "--out", str(fifo),
          words="not a file")
    assert stat.S_ISFIFO(fifo.stat().st_mode)


def test_a_symlinked_output_folder_is_followed(capsys, tmp_path):
    (tmp_path / "real").mkdir()
    (tmp_path / "alias").symlink_to(tmp_path / "real")
    status = cli.main(["imitate", "--env", "CartPole-v1", "--seed", "0", "--samples", "400",
                       "--out", str(tmp_path / "alias")])
    assert status == 0, capsys.readouterr().err
    assert (tmp_path / "real" / "policy_seed0.pt").is_file()
    assert (tmp_path / "alias").is_symlink()


def test_outputs_get_the_usual_mode(tmp_path):
    previous = os.umask(0o022)
    try:
        write_json(tmp_path / "a.json", {"x": 1})
        save_checkpoint(tmp_path / "b.pt", "trpo", "CartPole-v1", {}, {"w": torch.ones(1)}, {})
    finally:
        os.umask(previous)
    for name in ("a.json", "b.pt"):
        assert stat.S_IMODE((tmp_path / name).stat().st_mode) == 0o644


# --- 4. crafted demonstrations and checkpoints ----------------------------------------------


def test_crafted_demonstrations_are_refused(capsys, tmp_path):
    def imitate_on(path, words):
        fails(capsys, "imitate", "--env", "CartPole-v1", "--seed", "0", "--samples", "400",
              "--demo", str(path), "--out", str(tmp_path / "out"), words=words)

    plain = tmp_path / "plain.npy"
    np.save(plain, np.zeros(3))
    imitate_on(plain, "a single array")
    imitate_on(demo_file(tmp_path, seed=np.str_("abc")), "'seed' must be an integer")
    imitate_on(demo_file(tmp_path, format_version=np.float64(1.7)), "'format_version' must be")
    imitate_on(demo_file(tmp_path, seed=np.int64(-5)), "seed must be an integer in 0..")
    folder = tmp_path / "folder.npz"
    folder.mkdir()
    imitate_on(folder, "is a folder")
    fails(capsys, "imitate", "--env", "CartPole-v1", "--seed", "0", "--mirror", "--demo",
          str(demo_file(tmp_path, provenance=np.str_("[1, 2]"))), "--out",
          str(tmp_path / "out"), words="provenance must be a JSON object")


def test_a_corrupted_compressed_demonstration_is_refused(capsys, tmp_path):
    with np.load(shipped.demo_path("CartPole-v1"), allow_pickle=False) as archive:
        arrays = {key: archive[key] for key in archive.files}
    path = tmp_path / "compressed.npz"
    np.savez_compressed(path, **arrays)
    with zipfile.ZipFile(path) as archive:
        info = archive.getinfo("observations.npy")
    data = bytearray(path.read_bytes())
    start = info.header_offset + 30 + len(info.filename) + 40
    data[start:start + 64] = bytes(64)
    path.write_bytes(bytes(data))
    fails(capsys, "imitate", "--env", "CartPole-v1", "--seed", "0", "--demo", str(path),
          "--out", str(tmp_path / "out"), words="unreadable demonstration")


@pytest.mark.parametrize(("changes", "words"), [
    ({"kind": ["trpo"]}, "kind must be a string"),
    ({"version": torch.tensor(2)}, "version"),
    ({"version": 1}, "version 1 is not 2"),
    ({"state_dict": {1: torch.ones(1), "a": torch.ones(1)}}, "under names"),
    ({"state_dict": {"w": torch.ones(2, dtype=torch.complex64)}}, "not real floats"),
    ({"weights_sha256": "0" * 64}, "do not match their recorded SHA-256"),
])
def test_crafted_checkpoints_are_refused(capsys, tmp_path, changes, words):
    fails(capsys, "evaluate", "--env", "CartPole-v1", "--episodes", "2", "--policy",
          str(checkpoint_file(tmp_path, **changes)), words=words)


@pytest.mark.parametrize("hidden", [[64.5, 64], [-64, 64], [], "64"])
def test_impossible_layer_sizes_are_refused(capsys, tmp_path, hidden):
    record = torch.load(CARTPOLE, weights_only=True)
    path = checkpoint_file(tmp_path, config={**record["config"], "hidden": hidden})
    fails(capsys, "evaluate", "--env", "CartPole-v1", "--policy", str(path), words="hidden")


def test_a_text_file_as_a_checkpoint_is_refused(capsys, tmp_path):
    text = tmp_path / "notes.pt"
    text.write_text("not a checkpoint\n" * 20)
    fails(capsys, "evaluate", "--env", "CartPole-v1", "--policy", str(text),
          words="not a readable checkpoint")


# --- 5. environments that cannot be built ---------------------------------------------------


@pytest.mark.parametrize("env_id", ["phys2d/CartPole-v1", "GymV26Environment-v0",
                                    "nosuchmodule:Env"])
def test_an_environment_that_cannot_be_built_is_one_line(capsys, env_id):
    fails(capsys, "evaluate", "--env", env_id, "--policy", "random", words="cannot make")


# --- 6. huge counts ------------------------------------------------------------------------


@pytest.mark.parametrize("argv", [
    ["evaluate", "--env", "CartPole-v1", "--policy", "random", "--episodes", "10000000000000"],
    ["imitate", "--env", "CartPole-v1", "--seed", "0", "--seeds", "100000000000000",
     "--out", "never"],
    ["imitate", "--env", "CartPole-v1", "--seed", "0", "--samples", "10" * 10, "--out", "never"],
    ["expert", "--env", "CartPole-v1", "--seed", "0", "--steps", "10" * 8, "--out", "never"],
])
def test_huge_counts_are_refused_before_any_work(capsys, argv):
    with pytest.raises(SystemExit) as exit_:
        cli.main(argv)
    err = capsys.readouterr().err
    assert exit_.value.code == 2 and "outside 1.." in err and len(err.strip().splitlines()) == 1
    assert not Path("never").exists()


def test_seeds_past_two_to_the_32_are_refused(capsys, tmp_path):
    fails(capsys, "imitate", "--env", "CartPole-v1", "--seed", "4294967295", "--seeds", "2",
          "--out", str(tmp_path / "out"), words="pass 2**32 - 1")
    assert not list((tmp_path / "out").glob("*.pt"))


# --- 7. interruptions and child processes ----------------------------------------------------


def test_ctrl_c_says_how_to_resume(capsys, monkeypatch, tmp_path):
    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(reproduce, "run", interrupted)
    assert cli.main(["reproduce", "--quick", "--out", str(tmp_path / "R")]) == 130
    err = capsys.readouterr().err
    assert err.strip() == "oneshot reproduce: interrupted; run the same command again to resume"


def test_a_child_process_dies_with_its_killed_parent(tmp_path):
    pid_file = tmp_path / "child.pid"
    parent = subprocess.Popen([sys.executable, "-c", (
        "import subprocess, sys, time\n"
        "from oneshot.lab.runs import die_with_parent\n"
        "child = subprocess.Popen([sys.executable, '-c', 'import time; time.sleep(60)'],\n"
        "                         preexec_fn=die_with_parent)\n"
        f"open({str(pid_file)!r}, 'w').write(str(child.pid))\n"
        "time.sleep(60)")])
    while not pid_file.exists() or not pid_file.read_text():
        assert parent.poll() is None, "the parent failed to start its child"
        time.sleep(0.05)
    child = int(pid_file.read_text())
    parent.send_signal(signal.SIGKILL)
    parent.wait()
    for _ in range(100):
        try:
            os.kill(child, 0)
        except ProcessLookupError:
            return
        if Path(f"/proc/{child}/stat").read_text().split()[2] == "Z":
            return  # gone, only waiting to be reaped by init
        time.sleep(0.05)
    os.kill(child, signal.SIGKILL)
    pytest.fail("the child outlived its killed parent")


@pytest.mark.slow
def test_a_notebook_that_fails_is_one_line(capsys, tmp_path):
    notebook = tmp_path / "bad.ipynb"
    notebook.write_text(json.dumps({
        "cells": [{"cell_type": "code", "execution_count": None, "metadata": {}, "outputs": [],
                   "source": "raise ValueError('this chapter is broken')"}],
        "metadata": {"kernelspec": {"name": "python3", "display_name": "Python 3",
                                    "language": "python"}},
        "nbformat": 4, "nbformat_minor": 5}))
    before = notebook.read_text()
    fails(capsys, "execute", str(notebook), words="this chapter is broken")
    assert notebook.read_text() == before


# --- 8. values that must not pass ------------------------------------------------------------


def test_bytes_overwritten_inside_a_checkpoints_weights_are_caught(capsys, tmp_path):
    path = tmp_path / "expert.pt"
    path.write_bytes(CARTPOLE.read_bytes())
    with zipfile.ZipFile(path) as archive:
        info = max(archive.infolist(), key=lambda entry: entry.file_size)  # the largest weight
    data = bytearray(path.read_bytes())
    start = info.header_offset + 30 + len(info.filename) + len(info.extra) + 16
    data[start:start + 64] = np.random.default_rng(0).bytes(64)
    path.write_bytes(bytes(data))
    fails(capsys, "evaluate", "--env", "CartPole-v1", "--policy", str(path), words=str(path))


def test_a_generator_with_zero_state_std_is_refused(capsys, tmp_path):
    assert cli.main(["imitate", "--env", "Pendulum-v1", "--seed", "0", "--samples", "400",
                     "--out", str(tmp_path)]) == 0
    capsys.readouterr()
    record = torch.load(tmp_path / "policy_seed0.pt", weights_only=True)
    weights = {**record["state_dict"], "state_std": torch.zeros(3)}
    bad = tmp_path / "bad.pt"
    save_checkpoint(bad, "generator", "Pendulum-v1", record["config"], weights, {})
    fails(capsys, "evaluate", "--env", "Pendulum-v1", "--policy", str(bad), "--json",
          words="state_std must be positive")


def test_json_never_holds_nan_or_infinity():
    text = json_text({"mean": float("nan"), "runs": [1.0, float("inf"), -float("inf")]})
    assert json.loads(text) == {"mean": None, "runs": [1.0, None, None]}


def test_a_policy_that_returns_nan_is_stopped():
    from oneshot.evaluate import evaluate

    with pytest.raises(OneshotError, match="NaN or infinite actions"):
        evaluate("Pendulum-v1", lambda obs: np.full((len(obs), 1), np.nan, np.float32),
                 episodes=2)


# --- minor ------------------------------------------------------------------------------------


def test_a_quick_rehearsal_retrains_a_quick_expert():
    unit = reproduce.expert_unit("CartPole-v1", reproduce.QUICK)
    assert unit.settings["steps"] == reproduce.QUICK.expert_steps < 50_000


def test_the_shipped_files_pass_every_check():
    for env_id in shipped.shipped_envs():
        trpo.load_expert(shipped.expert_dir(env_id) / "expert.pt", env_id)
        Demonstration.load(shipped.demo_path(env_id), env_id)


# --- found by review: more crafted values ----------------------------------------------------


@pytest.mark.parametrize("hidden", [[2**40, 64], [10**9, 64]])
def test_a_layer_too_large_to_build_is_refused_before_building(capsys, tmp_path, hidden):
    record = torch.load(CARTPOLE, weights_only=True)
    path = checkpoint_file(tmp_path, config={**record["config"], "hidden": hidden})
    fails(capsys, "evaluate", "--env", "CartPole-v1", "--policy", str(path),
          words="integers from 1 to 4096")


def test_sparse_weights_and_unplain_provenance_are_refused(capsys, tmp_path):
    record = torch.load(CARTPOLE, weights_only=True)
    sparse = {**record["state_dict"], "actor.net.0.bias": torch.zeros(64).to_sparse()}
    fails(capsys, "evaluate", "--env", "CartPole-v1", "--policy",
          str(checkpoint_file(tmp_path, state_dict=sparse)), words="not a dense tensor")
    fails(capsys, "demo", "--env", "CartPole-v1", "--seed", "3", "--out",
          str(tmp_path / "d.npz"), "--expert",
          str(checkpoint_file(tmp_path, provenance={"x": torch.ones(1)})),
          words="provenance must be a dictionary of plain values")


@pytest.mark.parametrize(("settings", "words"), [
    ({"normalize_observations": "no"}, "normalize_observations='no' has the wrong type"),
    ({"init_log_std": "x"}, "init_log_std='x' has the wrong type"),
    ({"seed": True}, "seed=True has the wrong type"),
])
def test_settings_of_the_wrong_type_are_refused(capsys, tmp_path, settings, words):
    record = torch.load(CARTPOLE, weights_only=True)
    path = checkpoint_file(tmp_path, config={**record["config"], **settings})
    fails(capsys, "evaluate", "--env", "CartPole-v1", "--policy", str(path), words=words)


def test_a_symlinked_lock_file_is_never_written_through(capsys, tmp_path):
    victim = tmp_path / "victim.txt"
    victim.write_text("keep")
    out = tmp_path / "out"
    out.mkdir()
    (out / writing.LOCK_NAME).symlink_to(victim)
    fails(capsys, "imitate", "--env", "CartPole-v1", "--seed", "0", "--samples", "400",
          "--out", str(out), words="cannot be a lock file")
    assert victim.read_text() == "keep" and (out / writing.LOCK_NAME).is_symlink()


def test_an_output_that_cannot_be_replaced_is_found_before_training(capsys, monkeypatch,
                                                                     tmp_path):
    never_trains(monkeypatch)
    out = tmp_path / "out"
    out.mkdir()
    (out / "policy_seed1.pt").symlink_to(tmp_path / "elsewhere.pt")
    fails(capsys, "imitate", "--env", "CartPole-v1", "--seed", "0", "--seeds", "2",
          "--executor", "serial", "--out", str(out), words="is a symlink")
    assert [path.name for path in out.glob("*.pt")] == ["policy_seed1.pt"]
    assert not (tmp_path / "elsewhere.pt").exists(), "nothing is written through the link"


def test_an_environment_gymnasium_warns_about_is_still_one_line(capsys):
    fails(capsys, "evaluate", "--env", "Taxi-v3", "--policy", "random", words="Taxi-v3")
