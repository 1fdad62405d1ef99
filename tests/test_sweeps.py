"""The one runner of every sweep on this machine's processes: keys, skips, refusals, failures,
dead workers, a dead driver, Ctrl-C.  Its Ray executor is tested in test_ray.py."""

import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import psutil
import pytest
import torch

from oneshot.demos import Demonstration
from oneshot.errors import OneshotError
from oneshot.lab import methods, shipped, study, sweeps
from oneshot.lab.provenance import cores
from oneshot.storage.checkpoints import read_checkpoint

ROOT = Path(__file__).resolve().parent.parent
QUICK_STUDY = ["study", "--quick", "--env", "CartPole-v1"]
QUICK_UNITS = len(study.PARTS["defaults"]("CartPole-v1"))
"""The quick study's units: one per variant of chapter 4's on CartPole, as run_study makes them."""


# --- tasks for the runner, importable by its worker processes ------------------------------


def square_task(settings: dict, inputs: dict, worker: sweeps.Worker) -> dict:
    (worker.folder / "out").mkdir()
    (worker.folder / "out" / f"{settings['n']}.txt").write_text(str(settings["n"] ** 2))
    if settings["n"] == inputs.get("fail_at"):
        raise ValueError(f"bad input {settings['n']}")
    return {"square": settings["n"] ** 2, "threads": worker.threads}


def dying_task(settings: dict, inputs: dict, worker: sweeps.Worker) -> dict:
    """Kills its own worker: always, or only the first time (a marker file remembers)."""
    marker = Path(inputs["marker"])
    if settings["always"] or not marker.exists():
        marker.touch()
        os.kill(os.getpid(), signal.SIGKILL)
    return {"survived": True}


def square_of(n: int) -> int:
    return n * n


def patched_task(settings: dict, inputs: dict, worker: sweeps.Worker) -> dict:
    """Calls a function of this module, which a test may replace, and says where it ran."""
    return {"square": square_of(settings["n"]), "pid": os.getpid(),
            "threads": torch.get_num_threads()}


def squares(count: int, **inputs) -> list[sweeps.Unit]:
    return [sweeps.Unit(f"units/u{n}", square_task, {"n": n}, lambda: inputs)
            for n in range(count)]


def run(folder: Path, units: list[sweeps.Unit], workers: int = 2) -> dict:
    with sweeps.Sweep(folder, sweeps.LocalExecutor(workers)) as sweep:
        return sweep.run(units)


# --- the runner ------------------------------------------------------------------------------


def test_units_are_written_once_skipped_when_done_and_refused_when_changed(tmp_path):
    records = run(tmp_path, squares(3))
    assert [records[f"units/u{n}"]["square"] for n in range(3)] == [0, 1, 4]
    assert records["units/u2"]["threads"] == 1  # three units on two processes: one thread each
    meta = records["units/u2"]["unit"]
    assert meta["key"] == squares(3)[2].key and meta["settings"] == {"n": 2}
    assert (tmp_path / "out" / "2.txt").read_text() == "4"  # the worker's file, sent back
    assert set(meta["files"]) == {"out/2.txt"}
    stamps = {path: path.stat().st_mtime_ns for path in tmp_path.rglob("*") if path.is_file()
              and path.name != ".oneshot.lock"}
    assert run(tmp_path, squares(3)) == records  # all done: nothing runs again
    assert {path: path.stat().st_mtime_ns for path in stamps} == stamps
    changed = [sweeps.Unit("units/u1", square_task, {"n": 1, "extra": True})]
    with pytest.raises(OneshotError, match=r"units/u1.json was made with other settings \(extra\)"):
        run(tmp_path, changed)
    (tmp_path / "out" / "1.txt").write_text("tampered")
    with pytest.raises(OneshotError, match=r"1\.txt, which unit units/u1 wrote, is missing or "):
        run(tmp_path, squares(3))
    (tmp_path / "units" / "u0.json").write_text("{}")
    with pytest.raises(OneshotError, match="not a unit record"):
        run(tmp_path, squares(1))
    assert not list(tmp_path.rglob("*.tmp")), "no half-written file"


def test_a_record_is_read_with_the_fields_its_reader_goes_on_to_use(tmp_path):
    path = tmp_path / "units" / "u.json"
    with pytest.raises(OneshotError, match=r"u\.json: unit missing"):
        sweeps.read_record(path)
    path.parent.mkdir()
    path.write_text(json.dumps({"returns": [1.5], "steps": "many", "unit": {"seconds": 7}}))
    assert sweeps.read_record(path, returns=list, unit=dict)["returns"] == [1.5]
    for wanted in ({"steps": int}, {"seconds": (int, float)}):
        with pytest.raises(OneshotError, match=f"the unit's {next(iter(wanted))} is missing "
                                               "or of the wrong type"):
            sweeps.read_record(path, returns=list, **wanted)
    assert sweeps.recorded_seconds(path) == 7.0
    path.write_text(json.dumps({"returns": [1.5], "unit": {}}))
    with pytest.raises(OneshotError, match=r"no unit\.seconds"):
        sweeps.recorded_seconds(path)
    path.write_text('{"truncated')
    with pytest.raises(OneshotError, match=r"unit unreadable \(JSONDecodeError: "):
        sweeps.read_record(path)


def test_a_unit_that_fails_is_reported_by_name_and_the_others_finish(tmp_path, capfd):
    with pytest.raises(OneshotError, match=r"1 of 4 units failed \(units/u2;") as error:
        run(tmp_path, squares(4, fail_at=2))
    assert "run the same command again" in str(error.value)
    assert "oneshot: unit units/u2 failed: ValueError: bad input 2" in capfd.readouterr().err
    assert sorted(p.name for p in (tmp_path / "units").iterdir()) == [
        "u0.json", "u1.json", "u3.json"]
    assert not (tmp_path / "out" / "2.txt").exists(), "a failed unit writes nothing"


def test_a_killed_worker_is_replaced_and_only_a_unit_that_always_kills_it_fails(tmp_path, capfd):
    units = [sweeps.Unit("units/once", dying_task, {"always": False},
                         lambda: {"marker": str(tmp_path / "once")}),
             sweeps.Unit("units/always", dying_task, {"always": True},
                         lambda: {"marker": str(tmp_path / "always")}),
             *squares(3)]
    with pytest.raises(OneshotError, match=r"1 of 5 units failed \(units/always;"):
        run(tmp_path / "sweep", units)
    assert f"units/always failed: its worker process died {sweeps.ATTEMPTS} times" in \
        capfd.readouterr().err
    done = sorted(p.stem for p in (tmp_path / "sweep" / "units").iterdir())
    assert done == ["once", "u0", "u1", "u2"]


def test_a_lone_unit_gets_every_core(tmp_path):
    assert run(tmp_path, squares(1))["units/u0"]["threads"] == 2


def comparable(record: dict) -> dict:
    """A record less what differs between two runs of its unit: the time and the worker."""
    meta = {key: value for key, value in record["unit"].items()
            if key not in ("seconds", "provenance")}
    return {**record, "unit": meta}


def test_the_serial_executor_writes_what_the_local_one_writes(tmp_path):
    units = squares(3)
    with sweeps.Sweep(tmp_path / "local", sweeps.LocalExecutor(1)) as sweep:
        local = sweep.run(units)
    with sweeps.Sweep(tmp_path / "serial", sweeps.executor("serial")) as sweep:
        assert sweep.slots == 1
        serial = sweep.run(units)
    # one unit at a time is each unit alone on the machine: all its cores, as the lone unit's
    assert {record["threads"] for record in serial.values()} == {cores()}
    assert {name: comparable({**record, "threads": 1}) for name, record in serial.items()} \
        == {name: comparable(record) for name, record in local.items()}
    for name in ("out/0.txt", "out/1.txt", "out/2.txt", "units/u2.json"):
        assert (tmp_path / "serial" / name).is_file()
    assert (tmp_path / "serial" / "out" / "2.txt").read_text() == "4"


def test_a_tiny_imitation_gives_the_same_record_serially_as_in_a_worker(tmp_path):
    demo = Demonstration.load(shipped.demo_path("CartPole-v1"), env_id="CartPole-v1")
    unit = methods.imitation_unit("units/tiny", "gan", "CartPole-v1", demo, [0],
                                  {"samples": 800}, ["policy_seed0.pt"],
                                  {"first": 0, "count": 2}, {})
    found = {}
    for name, executor in (("local", sweeps.LocalExecutor(1)), ("serial", sweeps.SerialExecutor())):
        with sweeps.Sweep(tmp_path / name, executor) as sweep:
            record = sweep.run([unit])["units/tiny"]
        # the time it took differs, and the checkpoint's date, so its file's digest
        record = comparable({key: value for key, value in record.items()
                             if key not in ("seconds", "compile_seconds")})
        record["unit"]["files"] = sorted(record["unit"]["files"])
        weights = read_checkpoint(tmp_path / name / "policy_seed0.pt")["weights_sha256"]
        found[name] = record, weights
    assert found["serial"] == found["local"]
    assert len(found["serial"][0]["returns"][0]) == 2


def test_the_serial_executor_runs_in_this_process_and_reports_a_failure(tmp_path, capfd,
                                                                        monkeypatch):
    monkeypatch.setattr(sys.modules[__name__], "square_of", lambda n: -n)
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        with sweeps.Sweep(tmp_path / "patched", sweeps.SerialExecutor()) as sweep:
            record = sweep.run([sweeps.Unit("units/p", patched_task, {"n": 3})])["units/p"]
        assert torch.get_num_threads() == 1, "the driver keeps its own torch threads"
    finally:
        torch.set_num_threads(threads)
    # what a test replaces here is what the unit runs: no other process imported the module
    assert record["square"] == -3 and record["pid"] == os.getpid()
    assert record["threads"] == cores(), "a unit alone gets every core"
    with pytest.raises(OneshotError, match=r"1 of 3 units failed \(units/u1;"), \
            sweeps.Sweep(tmp_path / "failing", sweeps.SerialExecutor()) as sweep:
        sweep.run(squares(3, fail_at=1))
    assert "oneshot: unit units/u1 failed: ValueError: bad input 1" in capfd.readouterr().err
    assert sorted(p.name for p in (tmp_path / "failing" / "units").iterdir()) == [
        "u0.json", "u2.json"]


def test_an_executor_is_chosen_by_name():
    assert isinstance(sweeps.executor("serial"), sweeps.SerialExecutor)
    assert isinstance(sweeps.executor("local"), sweeps.LocalExecutor)
    with pytest.raises(OneshotError, match="--address is for --executor ray"):
        sweeps.executor("serial", "10.0.0.5:6379")
    with pytest.raises(OneshotError, match="local, serial or ray"):
        sweeps.executor("threads")


# --- the driver killed, or stopped with Ctrl-C -------------------------------------------------


FOREGROUND = ("import os, signal, sys; signal.signal(signal.SIGINT, signal.SIG_DFL); "
              "os.execv(sys.executable, [sys.executable, *sys.argv[1:]])")
"""Run a command as a terminal's foreground job would: a shell that starts pytest in the
background (``pytest &``, ``nohup``) leaves SIGINT ignored in every process it starts, and a
Python started that way never turns Ctrl-C into KeyboardInterrupt."""


def start(args: list[str], out: Path) -> subprocess.Popen:
    # a session of its own, as a terminal's foreground job, so Ctrl-C can reach every process
    return subprocess.Popen([sys.executable, "-c", FOREGROUND, "-m", "oneshot", *args,
                             "--out", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True, cwd=ROOT)


def records(out: Path) -> dict[str, int]:
    return {path.name: path.stat().st_mtime_ns for path in (out / "CartPole-v1").glob("*.json")}


def wait_for_records(driver: subprocess.Popen, out: Path, count: int) -> list[psutil.Process]:
    """Once ``count`` units are written: the driver's worker processes."""
    deadline = time.monotonic() + 300
    while len(records(out)) < count:
        assert driver.poll() is None, driver.communicate()
        assert time.monotonic() < deadline, "no unit finished in 5 minutes"
        time.sleep(0.02)
    return psutil.Process(driver.pid).children(recursive=True)


def gone(processes: list[psutil.Process]) -> bool:
    _, alive = psutil.wait_procs(processes, timeout=10)
    return not alive


def left_folders(processes: list[psutil.Process]) -> list[Path]:
    """The unit folders the ended ``processes`` left in the temporary directory."""
    return [path for process in processes for path in Path(tempfile.gettempdir()).glob(
        sweeps.unit_folder_prefix(process.pid) + "*")]


@pytest.mark.slow
def test_a_killed_or_interrupted_driver_resumes_and_redoes_no_unit(tmp_path):
    driver = start(QUICK_STUDY, tmp_path)
    workers = wait_for_records(driver, tmp_path, 2)
    driver.kill()
    driver.wait()
    assert workers and gone(workers), "the workers end with their driver"
    assert not left_folders(workers), "a worker that ends with its driver removes its units"
    killed = records(tmp_path)

    driver = start(QUICK_STUDY, tmp_path)  # the same command resumes; Ctrl-C stops it
    workers = wait_for_records(driver, tmp_path, len(killed) + 1)
    os.killpg(driver.pid, signal.SIGINT)
    _, err = driver.communicate(timeout=60)
    assert driver.returncode == 130, err
    assert err.strip().splitlines()[-1] == ("oneshot study: interrupted; run the same command "
                                            "again to resume")
    assert "Traceback" not in err and "Warning" not in err, err
    assert gone(workers) and not left_folders(workers)
    assert not list(tmp_path.rglob("*.tmp")) and not (tmp_path / ".oneshot.lock").exists()
    interrupted = records(tmp_path)
    assert len(killed) < len(interrupted) < QUICK_UNITS

    resumed = subprocess.run([sys.executable, "-m", "oneshot", *QUICK_STUDY, "--out",
                              str(tmp_path)], capture_output=True, text=True, cwd=ROOT)
    assert resumed.returncode == 0, resumed.stderr
    done = records(tmp_path)
    assert len(done) == QUICK_UNITS
    assert {name: done[name] for name in interrupted} == interrupted, "a finished unit was redone"
