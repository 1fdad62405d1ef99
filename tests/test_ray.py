"""The sweeps' Ray executor: the README's cluster recipe from a fresh home, on a head and a second
node of this machine; a worker, a node and the head killed in the middle of a sweep; a local
instance beside a stale cluster file; bad addresses.  A module of its own, so that pytest-xdist can
run it beside test_sweeps.py.

Every test starts the Ray processes it needs under a HOME and a temp folder of its own, and kills
those processes, and only those, at the end: never ``ray stop``, which stops every Ray process
of the user on the machine."""

import contextlib
import json
import os
import re
import shlex
import shutil
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

import psutil
import pytest

from oneshot.errors import OneshotError
from oneshot.lab import cli, sweeps
from oneshot.storage.writing import LOCK_NAME, claim_folder
from tests.test_sweeps import QUICK_STUDY, QUICK_UNITS, ROOT, start

RAY = shutil.which("ray", path=os.path.dirname(sys.executable))
README_HEAD = "10.0.0.1:6379"
"""The head's address in the README's recipe, which the tests replace with 127.0.0.1:PORT."""
PROGRESS = re.compile(r"study: +\d+%\|[^|]*\| \d+/\d+ \[[^]]*\]$")
"""A line of the study's progress bar, and nothing after it."""


def quick_study_records(out: Path) -> dict[str, dict]:
    """Each unit's record, less what differs between two runs of it: the time it took."""
    found = {}
    for path in sorted((out / "CartPole-v1").glob("*.json")):
        record = json.loads(path.read_text())
        record.pop("train_seconds")
        meta = record.pop("unit")
        found[path.name] = {**record, "key": meta["key"]}
    return found


@pytest.fixture(scope="module")
def local_records(tmp_path_factory) -> dict[str, dict]:
    """The quick study's units from this machine's process pool, which Ray's must equal."""
    out = tmp_path_factory.mktemp("local")
    assert cli.main([*QUICK_STUDY, "--out", str(out)]) == 0
    records = quick_study_records(out)
    assert len(records) == QUICK_UNITS
    return records


def free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


# --- Ray processes of the test's own --------------------------------------------------------


class Machines:
    """Ray nodes on this machine as the README starts them on many: each with its own HOME (the
    token is copied there as onto another machine) and its own temp folder; each ``ray start`` in
    a session of its own, whose processes :meth:`kill` ends."""

    def __init__(self, root: Path) -> None:
        self.root = root
        self.sessions: list[int] = []

    def home(self, name: str) -> Path:
        home = self.root / name
        home.mkdir(exist_ok=True)
        return home

    def run(self, command: str, home: Path, node: str | None = None
            ) -> subprocess.CompletedProcess:
        """Run one of the README's ``ray`` commands; with ``node``, as that node's start."""
        args = shlex.split(command)
        assert args[0] == "ray"
        if node:  # two nodes on one machine need two temp folders
            args += ["--temp-dir", str(self.root / node)]
        environment = {**os.environ, "HOME": str(home), "RAY_USAGE_STATS_ENABLED": "0"}
        process = subprocess.Popen([RAY, *args[1:]], env=environment, stdout=subprocess.PIPE,
                                   stderr=subprocess.PIPE, text=True, start_new_session=True)
        self.sessions.append(process.pid)
        out, err = process.communicate(timeout=120)
        return subprocess.CompletedProcess(args, process.returncode, out, err)

    def start(self, command: str, home: Path, node: str) -> int:
        """Start a node; its session id, which every process it started shares."""
        started = self.run(command, home, node)
        assert started.returncode == 0, started.stderr
        return self.sessions[-1]

    def kill(self, session: int) -> None:
        """Kill every process of one ``ray start`` (its daemons, their workers and children)."""
        members = set()
        for process in psutil.process_iter():
            with contextlib.suppress(psutil.Error, OSError):
                if os.getsid(process.pid) == session:
                    members.add(process)
                    members.update(process.children(recursive=True))
        for process in members:
            with contextlib.suppress(psutil.Error):
                process.kill()
        deadline = time.monotonic() + 30
        while any(_alive(process) for process in members):
            assert time.monotonic() < deadline, "a killed Ray process is still running"
            time.sleep(0.1)

    def kill_all(self) -> None:
        for session in self.sessions:
            self.kill(session)


def _alive(process: psutil.Process) -> bool:
    with contextlib.suppress(psutil.Error):
        return process.status() != psutil.STATUS_ZOMBIE
    return False


def units_running_in(session: int) -> list[psutil.Process]:
    """The unit worker processes (Ray's ``ray::execute`` tasks) of one node."""
    found = []
    for process in psutil.process_iter(["cmdline"]):
        with contextlib.suppress(psutil.Error, OSError):
            if (process.info["cmdline"] or [""])[0].startswith("ray::execute") \
                    and os.getsid(process.pid) == session:
                found.append(process)
    return found


@pytest.fixture
def machines(monkeypatch) -> Iterator[Machines]:
    """A fresh HOME (no ~/.ray), a short temp folder for Ray (its sockets' paths must stay under
    108 bytes, which pytest's tmp_path can exceed), and no Ray address or token inherited."""
    root = Path(tempfile.mkdtemp(prefix="oneshot-ray-", dir="/tmp"))
    for name in ("RAY_ADDRESS", "RAY_AUTH_TOKEN", "RAY_AUTH_TOKEN_PATH", "RAY_AUTH_MODE"):
        monkeypatch.delenv(name, raising=False)
    monkeypatch.setenv("RAY_TMPDIR", str(root / "tmp"))
    (root / "tmp").mkdir()
    found = Machines(root)
    monkeypatch.setenv("HOME", str(found.home("head")))  # the driver runs on the head
    try:
        yield found
    finally:
        found.kill_all()
        shutil.rmtree(root, ignore_errors=True)


def recipe() -> dict[str, str]:
    """The README's cluster commands, by step, on this machine: 127.0.0.1 and a free port for
    the head, the quick study for the full one."""
    block = next(block for block in re.findall(r"```bash\n(.*?)```", (ROOT / "README.md")
                                               .read_text(), re.S)
                 if "ray start --head" in block)
    commands = [line.split(" #")[0].strip() for line in block.splitlines()
                if line.strip() and not line.startswith("#")]
    port = free_port()
    commands = [command.replace(README_HEAD, f"127.0.0.1:{port}")
                .replace("--port 6379", f"--port {port}") for command in commands]
    steps = {"token": "ray get-auth-token", "head": "ray start --head",
             "node": "ray start --address", "study": "python -m oneshot study --executor ray"}
    found = {}
    for step, prefix in steps.items():
        found[step] = next((command for command in commands if command.startswith(prefix)), "")
        assert found[step], f"the README's cluster recipe has no {prefix!r} command"
    assert commands.index(found["token"]) < commands.index(found["head"]), \
        "the README makes the token after starting the head"
    study = shlex.split(found["study"])
    assert study[:4] == ["python", "-m", "oneshot", "study"] and study[-2] == "--out"
    found["study"] = shlex.join([*QUICK_STUDY, *study[4:-2]])  # start() adds --out
    found["address"] = f"127.0.0.1:{port}"
    return found


def start_head(machines: Machines, steps: dict[str, str]) -> int:
    """The README's steps on the head: its token, then its start."""
    head = machines.home("head")
    refused = machines.run(steps["head"], head, "head")  # a fresh home holds no token yet
    assert refused.returncode != 0 and "no authentication token" in refused.stderr
    made = machines.run(steps["token"], head)
    assert made.returncode == 0, made.stderr
    return machines.start(steps["head"], head, "head")


def copy_token(machines: Machines, home: Path) -> None:
    """The token onto another machine, as the README says."""
    (home / ".ray").mkdir(mode=0o700)
    shutil.copy(machines.root / "head" / ".ray" / "auth_token", home / ".ray" / "auth_token")
    (home / ".ray" / "auth_token").chmod(0o600)


# --- the tests --------------------------------------------------------------------------------


def test_the_readme_recipe_runs_on_two_nodes_and_outlives_a_killed_worker_and_node(
        machines, local_records, tmp_path):
    steps = recipe()
    head = start_head(machines, steps)
    node_home = machines.home("node")
    copy_token(machines, node_home)
    node = machines.start(steps["node"], node_home, "node")
    driver = start(shlex.split(steps["study"]), tmp_path)

    def caught(session: int) -> list[psutil.Process]:
        deadline = time.monotonic() + 120
        while not (running := units_running_in(session)):
            assert driver.poll() is None, driver.communicate()
            assert time.monotonic() < deadline, "no unit was caught running"
            time.sleep(0.05)
        return running

    caught(head)[0].kill()  # one worker of the head, in the middle of its unit
    caught(node)  # a unit placed on the second node, running
    machines.kill(node)
    _, err = driver.communicate(timeout=300)
    assert driver.returncode == 0, err
    assert quick_study_records(tmp_path) == local_records  # the rest ran on the head


def test_ray_without_an_address_starts_its_own_beside_a_stale_cluster_file(
        machines, local_records, tmp_path):
    # what a `ray start` stopped long ago leaves in Ray's temp folder (here $RAY_TMPDIR/ray)
    stale = Path(os.environ["RAY_TMPDIR"]) / "ray" / "ray_current_cluster"
    stale.parent.mkdir()
    stale.write_text(f"127.0.0.1:{free_port()}")
    on_ray = subprocess.run([sys.executable, "-m", "oneshot", *QUICK_STUDY, "--executor", "ray",
                             "--out", str(tmp_path)], capture_output=True, text=True, cwd=ROOT,
                            timeout=300)
    assert on_ray.returncode == 0, on_ray.stderr
    assert quick_study_records(tmp_path) == local_records  # both ran on this machine
    left = [process for process in psutil.process_iter(["cmdline"]) if _alive(process)
            and os.environ["RAY_TMPDIR"] in " ".join(process.info["cmdline"] or [])]
    assert not left, "the local instance's processes outlived the command"


def test_a_dead_head_ends_the_driver_in_seconds_and_a_new_head_resumes(
        machines, local_records, tmp_path):
    steps = recipe()
    head = start_head(machines, steps)
    args = shlex.split(steps["study"])
    driver = start(args, tmp_path)
    deadline = time.monotonic() + 120
    while not (list((tmp_path / "CartPole-v1").glob("*.json")) and units_running_in(head)):
        assert driver.poll() is None, driver.communicate()
        assert time.monotonic() < deadline, "no unit finished with another running"
        time.sleep(0.05)
    machines.kill(head)
    killed = time.monotonic()
    _, err = driver.communicate(timeout=120)
    took = time.monotonic() - killed
    assert driver.returncode == 2, err
    assert took < 40, f"the driver took {took:.0f} s to notice"  # 30 s, and 10 for a busy CPU
    # besides the progress bar, one line: no C++ log line, no traceback
    (line,) = [line for line in err.splitlines() if line.strip() and not PROGRESS.match(line)]
    assert steps["address"] in line and "resume" in line, line
    assert not (tmp_path / LOCK_NAME).exists()
    with claim_folder(tmp_path):  # released: a second claim succeeds
        pass
    written = {path.name: path.stat().st_mtime_ns
               for path in (tmp_path / "CartPole-v1").glob("*.json")}
    assert 0 < len(written) < QUICK_UNITS
    machines.start(steps["head"], machines.root / "head", "head-2")  # a new head, same address
    resumed = start(args, tmp_path)
    _, err = resumed.communicate(timeout=300)
    assert resumed.returncode == 0, err
    assert quick_study_records(tmp_path) == local_records
    assert {name: (tmp_path / "CartPole-v1" / name).stat().st_mtime_ns
            for name in written} == written, "a unit finished before the head died ran again"


def test_a_bad_ray_address_is_one_clear_error_at_once():
    port = free_port()  # a port nothing listens on
    with pytest.raises(OneshotError, match=f"no Ray head answers at 127.0.0.1:{port}"):
        sweeps.RayExecutor(f"127.0.0.1:{port}").start()
    with pytest.raises(OneshotError, match="is not HOST:PORT"):
        sweeps.RayExecutor("head-node").start()
    with pytest.raises(OneshotError, match="--address is for --executor ray"):
        sweeps.executor("local", "127.0.0.1:6379")


def test_an_ipv6_ray_address_is_read_as_one():
    with socket.socket(socket.AF_INET6) as listening:  # a head's port on IPv6's loopback
        listening.bind(("::1", 0))
        listening.listen()
        port = listening.getsockname()[1]
        sweeps._check_reachable(f"[::1]:{port}")
    with pytest.raises(OneshotError, match=rf"no Ray head answers at \[::1\]:{port} \(Conn"):
        sweeps.RayExecutor(f"[::1]:{port}").start()
    with pytest.raises(OneshotError, match="an IPv6 host goes in brackets"):
        sweeps.RayExecutor(f"::1:{port}").start()
