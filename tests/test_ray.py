"""The sweeps' Ray executor: the same units as this machine's processes, a worker killed in the
middle of a unit, and a bad address.  A module of its own, so that pytest-xdist can run it beside
test_sweeps.py."""

import json
import os
import shutil
import socket
import subprocess
import sys
import time
from pathlib import Path

import psutil
import pytest

from oneshot import cli, sweeps
from oneshot.errors import OneshotError
from tests.test_sweeps import QUICK_STUDY, QUICK_UNITS, ROOT, start


def quick_study_records(out: Path) -> dict[str, dict]:
    """Each unit's record, less what differs between two runs of it: the time it took."""
    found = {}
    for path in sorted((out / "CartPole-v1").glob("*.json")):
        record = json.loads(path.read_text())
        record.pop("train_seconds")
        meta = record.pop("unit")
        found[path.name] = {**record, "key": meta["key"]}
    return found


def test_study_quick_on_ray_gives_the_local_executors_units(tmp_path):
    assert cli.main([*QUICK_STUDY, "--out", str(tmp_path / "local")]) == 0
    # the command of the README: Ray started on this machine, and stopped at the end
    on_ray = subprocess.run([sys.executable, "-m", "oneshot", *QUICK_STUDY, "--executor", "ray",
                             "--out", str(tmp_path / "ray")], capture_output=True, text=True,
                            cwd=ROOT, timeout=300)
    assert on_ray.returncode == 0, on_ray.stderr
    local = quick_study_records(tmp_path / "local")
    assert len(local) == QUICK_UNITS
    assert quick_study_records(tmp_path / "ray") == local  # both ran on this machine


@pytest.fixture
def ray_head(tmp_path):
    """A Ray head on 127.0.0.1 with 2 CPUs and no dashboard, stopped at the end."""
    ray = shutil.which("ray", path=os.path.dirname(sys.executable))
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    environment = {**os.environ, "RAY_USAGE_STATS_ENABLED": "0"}
    started = subprocess.run([ray, "start", "--head", "--num-cpus", "2",
                              "--include-dashboard=false", "--disable-usage-stats",
                              "--node-ip-address", "127.0.0.1", "--port", str(port)],
                             capture_output=True, text=True, env=environment, timeout=120)
    assert started.returncode == 0, started.stderr
    try:
        yield f"127.0.0.1:{port}"
    finally:
        subprocess.run([ray, "stop", "--force"], capture_output=True, env=environment,
                       timeout=120)


def test_a_ray_worker_killed_mid_unit_is_retried_and_the_sweep_completes(tmp_path, ray_head):
    args = ["imitate", "--env", "Pendulum-v1", "--seed", "0", "--seeds", "2", "--samples",
            "300000", "--executor", "ray", "--address", ray_head]
    driver = start(args, tmp_path)
    killed = None
    while killed is None and driver.poll() is None:
        for process in psutil.process_iter(["cmdline"]):
            if (process.info["cmdline"] or [""])[0].startswith("ray::execute"):
                process.kill()
                killed = process.pid
                break
        time.sleep(0.05)
    _, err = driver.communicate(timeout=300)
    assert killed, "no unit was caught running"
    assert driver.returncode == 0, err
    assert sorted(p.name for p in (tmp_path / "units").iterdir()) == ["seeds0-0.json",
                                                                      "seeds1-1.json"]
    for seed in (0, 1):
        assert cli.main(["evaluate", "--env", "Pendulum-v1", "--episodes", "2", "--policy",
                         str(tmp_path / f"policy_seed{seed}.pt")]) == 0


def test_a_bad_ray_address_is_one_clear_error_at_once():
    with socket.socket() as probe:  # a port nothing listens on
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    with pytest.raises(OneshotError, match=f"no Ray head answers at 127.0.0.1:{port}"):
        sweeps.RayExecutor(f"127.0.0.1:{port}").start()
    with pytest.raises(OneshotError, match="is not HOST:PORT"):
        sweeps.RayExecutor("head-node").start()
    with pytest.raises(OneshotError, match="--address is for --executor ray"):
        sweeps.executor("local", "127.0.0.1:6379")
