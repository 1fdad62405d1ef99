"""One resumable runner for every sweep, on this machine's cores or a Ray cluster (appendix).

``study``, ``study --part ablations``, ``reproduce`` and ``imitate --seeds K``
are each a list of :class:`Unit`: one training plus its evaluations, named,
with every setting its result depends on.  A :class:`Sweep` runs the units not
yet done on an executor and writes each one when it finishes:

- a unit's *key* is the SHA-256 of its task and settings.  Its record,
  ``NAME.json`` under the sweep's folder, holds the key: a unit already there
  with the same key is skipped, one there with another key is refused;
- a worker runs a unit in a private temporary folder and sends back the files
  it wrote, as bytes, so no worker needs the driver's filesystem.  The driver
  writes them atomically, then the record, last: a record means a finished unit.
  The record's ``unit`` entry says where it came from: the driver's commit
  (and whether its tree was dirty), the packages and the command, and the
  worker's CPU, cores, torch threads and date;
- :class:`LocalExecutor`, the default, is a process pool over this machine's
  cores; :class:`SerialExecutor` runs the units one at a time in the driver's
  own process; :class:`RayExecutor` sends the units to a Ray cluster;
- a worker that dies in the middle of a unit is replaced and the unit run
  again, up to :data:`ATTEMPTS` times.  A unit that raises is reported by name
  with its error while the others go on.  A driver killed at any moment, or
  stopped with Ctrl-C, resumes with the same command.
"""

import concurrent.futures as futures
import contextlib
import hashlib
import heapq
import json
import multiprocessing
import os
import select
import shutil
import signal
import socket
import sys
import tempfile
import threading
import time
from collections import Counter, deque
from collections.abc import Callable, Generator, Iterator, Sequence
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from pathlib import Path, PurePosixPath
from typing import Protocol

import torch
from tqdm.auto import tqdm

from oneshot.errors import OneshotError, first_line
from oneshot.lab.provenance import code_record, cores, machine
from oneshot.storage.writing import atomic_path, claim_folder, write_json

ATTEMPTS = 3
"""How many times a unit is started when its worker dies under it."""


@dataclass(frozen=True)
class Worker:
    """Where and how a task runs: its private folder, its torch threads, its progress bar."""

    folder: Path
    """Empty at the start; every file the task writes here is sent back to the driver."""
    threads: int
    progress: bool


Task = Callable[[dict, dict, Worker], dict]
"""``task(settings, inputs, worker) -> record``: a module-level function, so that a process
or a Ray worker can import it; the record is JSON and must not hold the key 'unit'."""


@dataclass(frozen=True)
class Unit:
    """One training and its evaluations: a task, its settings, and what it reads."""

    name: str
    """The record's path under the sweep's folder, without '.json': 'units/CartPole-v1-gan'."""
    task: Task
    settings: dict
    """Every setting the result depends on, as JSON; the key is computed from them."""
    inputs: Callable[[], dict] = dict
    """What the task receives besides (demonstrations, provenance), built on the driver
    when the unit is sent; not part of the key."""

    @property
    def key(self) -> str:
        text = json.dumps({"task": task_name(self.task), "settings": self.settings},
                          sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()

    def record_path(self, folder: Path) -> Path:
        """Where the unit's record is in the sweep's ``folder``."""
        return folder / f"{self.name}.json"


def task_name(task: Task) -> str:
    """The name a unit's key and record give its task: ``oneshot.MODULE.FUNCTION``.

    A module of the package is named by its own name, not the room it sits in
    (``oneshot.methods``, for ``oneshot.lab.methods``), so that moving a module
    between rooms leaves the keys of the units already run, and so the
    committed results, as they are.  No two of the package's modules that
    define tasks share a name.
    """
    module = task.__module__
    if module.startswith("oneshot."):
        module = "oneshot." + module.rsplit(".", 1)[-1]
    return f"{module}.{task.__qualname__}"


@dataclass(frozen=True)
class Finished:
    """What a worker sends back for one unit."""

    record: dict
    files: dict[str, bytes]
    """Every file the task wrote, by its path relative to the worker's folder."""
    seconds: float
    machine: dict


def execute(task: Task, settings: dict, inputs: dict, threads: int, progress: bool
            ) -> Finished:
    """Run one unit in a fresh temporary folder (on a worker) and collect what it wrote."""
    torch.set_num_threads(threads)
    with tempfile.TemporaryDirectory(prefix=unit_folder_prefix(os.getpid())) as name:
        folder = Path(name)
        start = time.perf_counter()
        record = task(settings, inputs, Worker(folder, threads, progress))
        seconds = time.perf_counter() - start
        files = {path.relative_to(folder).as_posix(): path.read_bytes()
                 for path in sorted(folder.rglob("*")) if path.is_file()}
    return Finished(record, files, seconds, machine())


def unit_folder_prefix(worker: int) -> str:
    """The start of the name of every unit folder the process ``worker`` makes: by it a
    worker that must end at once, or the driver that killed one, finds what it left."""
    return f"oneshot-unit-{worker}-"


def remove_unit_folders(worker: int) -> None:
    """Remove the unit folders of the process ``worker``, which ended in a unit."""
    for path in Path(tempfile.gettempdir()).glob(unit_folder_prefix(worker) + "*"):
        shutil.rmtree(path, ignore_errors=True)


Outcome = Finished | str
"""A finished unit, or why it failed, in one line."""


class Executor(Protocol):
    """Runs units somewhere; :class:`Sweep` starts it, runs stages on it, and stops it."""

    slots: int
    """How many units it runs at once at most."""

    def start(self) -> None: ...

    def stop(self) -> None: ...

    def run(self, units: list[Unit], concurrency: int, progress: bool
            ) -> Generator[tuple[Unit, Outcome], None, None]:
        """Yield every unit with its outcome, in the order they finish."""


# --- this machine ------------------------------------------------------------------------


class LocalExecutor:
    """A pool of processes on this machine (``concurrent.futures``), one unit per process.

    With as many units as cores, each process trains on one torch thread; a
    stage of fewer units shares the cores out.  The processes ignore Ctrl-C
    (the driver stops them) and end with the driver, however it ends.  As with
    any ``multiprocessing`` pool, a script that runs a sweep must do so under
    ``if __name__ == "__main__":``.
    """

    def __init__(self, workers: int | None = None) -> None:
        self.slots = workers or cores()

    def start(self) -> None:
        pass

    def stop(self) -> None:
        pass

    def run(self, units: list[Unit], concurrency: int, progress: bool
            ) -> Generator[tuple[Unit, Outcome], None, None]:
        width = min(concurrency, self.slots, len(units))
        if not width:
            return
        threads = max(1, self.slots // width)
        # one unit alone may show its own progress bar: the driver's bar would stand still
        show = progress and len(units) == 1
        queue, suspects, deaths = deque(units), deque[Unit](), Counter[str]()
        while queue or suspects:
            # A dead worker breaks the whole pool, and it cannot say whose worker died:
            # the units in flight are run again one at a time, where a death is the unit's.
            alone = bool(suspects) or width == 1
            pending = suspects if suspects else queue
            with _process_pool(1 if alone else width) as pool:
                running: dict[futures.Future, Unit] = {}
                broken = False
                while running or (pending and not broken):
                    while pending and not broken and len(running) < (1 if alone else width):
                        unit = pending.popleft()
                        running[pool.submit(execute, unit.task, unit.settings, unit.inputs(),
                                            threads, show)] = unit
                    done, _ = futures.wait(running, return_when=futures.FIRST_COMPLETED)
                    for future in done:
                        unit = running.pop(future)
                        try:
                            outcome: Outcome = future.result()
                        except BrokenProcessPool:
                            broken = True
                            if not alone:
                                suspects.append(unit)
                                continue
                            deaths[unit.name] += 1
                            if deaths[unit.name] < ATTEMPTS:
                                suspects.appendleft(unit)
                                continue
                            outcome = f"its worker process died {ATTEMPTS} times"
                        except Exception as error:  # the task's own error, raised in the worker
                            outcome = first_line(error, typed=True)
                        yield unit, outcome


class SerialExecutor:
    """The units one after another in the calling process, on all of this machine's cores.

    Nothing is forked: a debugger, a profiler, or a test that replaces a
    function (``monkeypatch``) sees the very code that trains.  A unit that
    raises is reported like the local executor's; one that kills its process
    kills the driver, and the same command resumes after the units written.
    """

    def __init__(self) -> None:
        self.slots = 1

    def start(self) -> None:
        pass

    def stop(self) -> None:
        pass

    def run(self, units: list[Unit], concurrency: int, progress: bool
            ) -> Generator[tuple[Unit, Outcome], None, None]:
        threads = torch.get_num_threads()
        show = progress and len(units) == 1  # as LocalExecutor's lone unit
        try:
            for unit in units:
                try:
                    outcome: Outcome = execute(unit.task, unit.settings, unit.inputs(),
                                               cores(), show)
                except Exception as error:  # the task's own error, as a worker would send it
                    outcome = first_line(error, typed=True)
                yield unit, outcome
        finally:
            torch.set_num_threads(threads)  # execute set the unit's; the driver keeps its own


@contextlib.contextmanager
def _process_pool(width: int) -> Iterator[futures.ProcessPoolExecutor]:
    # Workers are forked from a fork server that imported torch once and started no
    # thread: each starts in milliseconds, and none inherits the driver's threads.
    context = multiprocessing.get_context("forkserver")
    context.set_forkserver_preload(["oneshot.lab.sweeps"])
    pool = futures.ProcessPoolExecutor(width, mp_context=context, initializer=_start_worker,
                                       initargs=(os.getpid(),))
    killed = []
    try:
        yield pool
    except BaseException:
        # units still in flight (Ctrl-C, an error) are abandoned, not waited for;
        # the pool has no public way to end its processes
        killed = list((pool._processes or {}).values())
        for process in killed:
            process.kill()
        raise
    finally:
        pool.shutdown(wait=True, cancel_futures=True)
        for process in killed:  # ended now: nothing writes in their folders any more
            if process.pid is not None:
                remove_unit_folders(process.pid)


def _start_worker(driver: int) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _exit_with(driver)
    # in a spawned process tqdm's lock would be a named semaphore, which a killed
    # worker leaves behind (and Python warns of at exit); its bars need no more
    tqdm.set_lock(threading.RLock())


def _exit_with(driver: int) -> None:
    """In a worker: exit as soon as the driver process has, however it ended.

    A fork server's worker is the server's child, not the driver's, so Linux's
    parent-death signal cannot tell it; a pidfd of the driver becomes readable
    when the driver ends."""
    try:
        handle = os.pidfd_open(driver)
    except (OSError, AttributeError):  # not Linux 5.3 or later: it may outlive its driver
        return

    def watch() -> None:
        select.select([handle], [], [])
        remove_unit_folders(os.getpid())  # os._exit runs no TemporaryDirectory's cleanup
        os._exit(1)

    threading.Thread(target=watch, daemon=True, name="oneshot-driver-watch").start()


# --- a Ray cluster ------------------------------------------------------------------------


HEAD_SILENCE = 10.0
"""Seconds the Ray head may leave unanswered before a sweep on it stops (Ray's own driver
waits 60 s, then exits with C++ log lines and no cleanup)."""


class RayExecutor:
    """The units as Ray tasks of one CPU each, on the cluster at ``address`` or a local one.

    Without an address, Ray starts an instance of its own on this machine's
    cores and stops it at the end, whatever cluster a ``ray start`` recorded
    earlier.  The dashboard and Ray's usage reporting are off.  Ray retries a
    task whose worker or node died; a task that raised is not retried.  A head
    that stops answering for :data:`HEAD_SILENCE` seconds ends the sweep with
    one error: the units written so far stay, and the same command on a new
    head resumes.
    """

    def __init__(self, address: str | None = None) -> None:
        self.address = address
        self.slots = 0
        self._head = ""
        """The head's GCS as HOST:PORT, which the driver checks while units run."""
        self._silent_since: float | None = None
        self._restore_stderr: Callable[[], None] = lambda: None

    def start(self) -> None:
        os.environ["RAY_USAGE_STATS_ENABLED"] = "0"  # read by ray when it starts
        if self.address:
            _check_reachable(self.address)
        import ray

        self._restore_stderr = _native_stderr_to_null()
        try:
            self._connect(ray)
        except BaseException:
            self.stop()
            raise

    def _connect(self, ray) -> None:
        try:
            if self.address:
                context = ray.init(address=self.address, logging_level="warning",
                                   log_to_driver=False)
            else:
                # "local", not None: None would join the cluster that the last `ray start`
                # recorded in Ray's temp folder (or RAY_ADDRESS), even a stopped one
                context = ray.init(address="local", num_cpus=cores(), include_dashboard=False,
                                   logging_level="warning", log_to_driver=False)
        except ray.exceptions.AuthenticationError:
            raise OneshotError(
                f"the Ray cluster at {self.address} wants its token: copy the head's "
                "~/.ray/auth_token to ~/.ray/auth_token here") from None
        except (ConnectionError, RuntimeError, ValueError) as error:
            where = f"at {self.address}" if self.address else "on this machine"
            raise OneshotError(f"cannot start Ray {where}: "
                               f"{first_line(error, typed=True)}") from None
        self._head = context.address_info["gcs_address"]
        self.slots = int(ray.cluster_resources().get("CPU", 0))
        if not self.slots:
            raise OneshotError("the Ray cluster has no CPUs to run units on")
        self._execute = ray.remote(execute).options(
            num_cpus=1, max_retries=ATTEMPTS - 1, retry_exceptions=False)

    def stop(self) -> None:
        import ray

        try:
            ray.shutdown()  # a few seconds when the head is gone, then it returns
        finally:
            self._restore_stderr()

    def run(self, units: list[Unit], concurrency: int, progress: bool
            ) -> Generator[tuple[Unit, Outcome], None, None]:
        import ray

        width = min(concurrency, self.slots)
        queue: deque[Unit] = deque(units)
        running: dict = {}
        try:
            while queue or running:
                while queue and len(running) < width:
                    unit = queue.popleft()
                    running[self._execute.remote(unit.task, unit.settings, unit.inputs(), 1,
                                                 False)] = unit
                # Ray's driver waits a minute for a lost head, then ends the process itself
                # (exit 1, no cleanup): while no unit finishes, ask whether the head answers
                ready, _ = ray.wait(list(running), num_returns=1, timeout=2)
                if not ready:
                    self._check_head(patient=False)
                    continue
                ref = ready[0]
                unit = running.pop(ref)
                try:
                    outcome: Outcome = ray.get(ref)
                except ray.exceptions.RayTaskError as error:  # the task's own error
                    outcome = first_line(error.cause or error, typed=True)
                except ray.exceptions.RayError as error:  # its worker or node died, each try
                    self._check_head(patient=True)  # or the head did: then no unit failed
                    outcome = f"{first_line(error, typed=True)} (after {ATTEMPTS} attempts)"
                yield unit, outcome
        finally:
            if self._head_answers():  # Ctrl-C or an error: nothing may go on running for no one
                for ref in running:
                    ray.cancel(ref, force=True)

    def _check_head(self, patient: bool) -> None:
        """Raise once the head has left HEAD_SILENCE seconds unanswered; ``patient`` waits
        until it answers or that time is up."""
        while not self._head_answers():
            self._silent_since = self._silent_since or time.monotonic()
            if time.monotonic() - self._silent_since > HEAD_SILENCE:
                where = self.address or f"{self._head} (Ray's local instance)"
                raise OneshotError(
                    f"the Ray head at {where} stopped answering; the finished units are "
                    "written: start a new head and run the same command to resume")
            if not patient:
                return
            time.sleep(1)
        self._silent_since = None

    def _head_answers(self) -> bool:
        try:
            socket.create_connection(_host_port(self._head), timeout=2).close()
        except OSError:
            return False
        return True


def _native_stderr_to_null() -> Callable[[], None]:
    """Send what C++ code writes to file descriptor 2 to /dev/null, Python's sys.stderr staying
    where it was; return the function that undoes it.

    Ray's core in the driver writes its error lines there, two or three when a head or a node
    dies, between oneshot's own lines; Ray keeps them in its log folder as well
    (``python-core-driver-*.log``).  Only a plain process's stderr is redirected: in Jupyter or
    under pytest's capture, sys.stderr is not descriptor 2."""
    if sys.stderr is not sys.__stderr__ or sys.stderr is None:
        return lambda: None
    python = sys.stderr
    python.flush()
    # left open: loggers made meanwhile (Ray's) keep writing to this copy of the stderr
    sys.stderr = os.fdopen(os.dup(2), "w", buffering=1,
                           encoding=python.encoding, errors=python.errors)
    null = os.open(os.devnull, os.O_WRONLY)
    os.dup2(null, 2)
    os.close(null)

    def restore() -> None:
        sys.stderr.flush()
        os.dup2(sys.stderr.fileno(), 2)
        sys.stderr = python

    return restore


def _host_port(address: str) -> tuple[str, int]:
    """``HOST:PORT`` or ``[IPV6]:PORT`` as a host and a port number."""
    host, _, port = address.rpartition(":")
    if host.startswith("[") and host.endswith("]"):
        host = host[1:-1]
    elif ":" in host:  # which colon ends the host cannot be told
        raise OneshotError(f"--address {address!r}: an IPv6 host goes in brackets, "
                           "e.g. [fd00::5]:6379")
    if not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise OneshotError(f"--address {address!r} is not HOST:PORT, e.g. 10.0.0.5:6379")
    return host, int(port)


def _check_reachable(address: str) -> None:
    """A clear error at once for an address no Ray head answers at (Ray itself retries for
    minutes, printing warnings)."""
    try:
        socket.create_connection(_host_port(address), timeout=5).close()
    except OSError as error:
        raise OneshotError(f"no Ray head answers at {address} "
                           f"({error.strerror or first_line(error, typed=True)})") from None


def executor(name: str, address: str | None = None) -> Executor:
    """The executor a command line names: 'local', 'serial' (one unit at a time, in this
    process), or 'ray' (at ``address``, or local)."""
    if name in ("local", "serial") and address:
        raise OneshotError("--address is for --executor ray")
    if name == "local":
        return LocalExecutor()
    if name == "serial":
        return SerialExecutor()
    if name == "ray":
        return RayExecutor(address)
    raise OneshotError(f"unknown executor {name!r} (local, serial or ray)")


# --- the runner ---------------------------------------------------------------------------


class Sweep:
    """A folder of finished units, claimed for one driver, and the executor that fills it.

    ``with Sweep(folder, executor) as sweep: records = sweep.run(units)``; a
    command whose units depend on others' files runs them as stages, one
    :meth:`run` each.
    """

    def __init__(self, folder: Path, executor: Executor | None = None,
                 progress: bool = False, command: str = "") -> None:
        self.folder = Path(folder)
        self.executor = executor or LocalExecutor()
        self.progress = progress
        self.code = code_record(command)
        """The commit, packages and command every unit this driver writes records."""
        self._stack = contextlib.ExitStack()

    def __enter__(self) -> "Sweep":
        with self._stack as stack:
            stack.enter_context(claim_folder(self.folder))
            self.executor.start()
            stack.callback(self.executor.stop)
            self._stack = stack.pop_all()
        return self

    def __exit__(self, *exc_info) -> None:
        self._stack.close()

    @property
    def slots(self) -> int:
        return self.executor.slots

    def path(self, unit: Unit) -> Path:
        return unit.record_path(self.folder)

    def run(self, units: list[Unit], concurrency: int | None = None,
            desc: str = "units") -> dict[str, dict]:
        """Run the units not yet done, at most ``concurrency`` at once; every record by name.

        A failed unit is reported on stderr as it fails; when the others are
        done, one error names them all.
        """
        names = [unit.name for unit in units]
        if len(set(names)) != len(names):
            raise ValueError(f"two units share a name in {names}")
        records = {unit.name: self._finished(unit) for unit in units}
        todo = [unit for unit in units if records[unit.name] is None]
        failures = []
        alone = len(todo) == 1 and isinstance(self.executor, LocalExecutor | SerialExecutor)
        with tqdm(total=len(units), initial=len(units) - len(todo), desc=desc, unit="unit",
                  disable=not self.progress or alone) as bar, \
                contextlib.closing(self.executor.run(todo, concurrency or self.slots,
                                                     self.progress)) as outcomes:
            for unit, outcome in outcomes:
                if isinstance(outcome, str):
                    failures.append(unit.name)
                    tqdm.write(f"oneshot: unit {unit.name} failed: {outcome}", file=sys.stderr)
                else:
                    records[unit.name] = self._write(unit, outcome)
                bar.update()
        if failures:
            raise OneshotError(
                f"{len(failures)} of {len(units)} units failed ({', '.join(failures)}; each "
                "error is above); the others are written: run the same command again to retry")
        # every unit has its record now: one that failed raised above
        return {name: record for name, record in records.items() if record is not None}

    def _finished(self, unit: Unit) -> dict | None:
        """The unit's record if it is done with the same settings, None if it is not there."""
        path = self.path(unit)
        if not path.exists():
            return None
        record = read_record(path)
        meta = record["unit"]
        if meta.get("key") != unit.key:
            before = meta.get("settings") if isinstance(meta.get("settings"), dict) else {}
            changed = sorted(name for name in before.keys() | unit.settings.keys()
                             if before.get(name) != unit.settings.get(name))
            raise OneshotError(f"{path} was made with other settings ({', '.join(changed)}); "
                               "use another --out, or the same arguments")
        for relative, digest in meta.get("files", {}).items():
            file = self.folder / relative
            if not file.is_file() or _sha256(file.read_bytes()) != digest:
                raise OneshotError(f"{file}, which unit {unit.name} wrote, is missing or "
                                   f"changed; delete {path} to run the unit again")
        return record

    def _write(self, unit: Unit, finished: Finished) -> dict:
        """The unit's files, then its record (last: a record means a finished unit)."""
        digests = {}
        for relative, data in finished.files.items():
            target = PurePosixPath(relative)
            if target.is_absolute() or ".." in target.parts:
                raise OneshotError(f"unit {unit.name} sent a file outside its folder: {relative}")
            with atomic_path(self.folder / target) as tmp:
                tmp.write_bytes(data)
            digests[relative] = _sha256(data)
        meta = {"name": unit.name, "key": unit.key, "task": task_name(unit.task),
                "settings": unit.settings, "files": digests,
                "seconds": round(finished.seconds, 2),
                "provenance": {**self.code, **finished.machine}}
        path = self.path(unit)
        write_json(path, {**finished.record, "unit": meta})
        return read_record(path)  # as a resumed run reads it: JSON's lists, not tuples

    def check_arguments(self, arguments: dict) -> None:
        """Record a new sweep's arguments, or check that a resumed one has the same."""
        manifest = self.folder / "arguments.json"
        if not manifest.exists():
            write_json(manifest, arguments)
            return
        try:
            previous = json.loads(manifest.read_text())
        except ValueError:
            raise OneshotError(f"{manifest} is not valid JSON; use another --out") from None
        if previous != json.loads(json.dumps(arguments)):
            raise OneshotError(f"{self.folder} holds a run with other arguments ({manifest}); "
                               "use another --out or the same arguments")


def read_record(path: Path, **fields: type | tuple[type, ...]) -> dict:
    """A unit's record, checked to be a JSON object with its unit key.

    Every reader of the records reads them here: the sweep that resumes, the
    study's tables, the reproduction's summary.  ``fields`` are the values the
    reader goes on to use, each with its type (``returns=list``); a record
    without one, or with one of another type (edited by hand, or written by
    another version), is a clear error rather than a ``KeyError`` later.
    """
    try:
        record = json.loads(path.read_text())
    except FileNotFoundError:
        raise OneshotError(f"{path}: unit missing") from None
    except (OSError, ValueError) as error:
        raise OneshotError(f"{path}: unit unreadable ({first_line(error, typed=True)})") from None
    if not isinstance(record, dict) or not isinstance(record.get("unit"), dict):
        raise OneshotError(f"{path} is not a unit record of this runner (no unit key); "
                           "use another --out")
    files = record["unit"].get("files", {})
    if not (isinstance(files, dict) and all(isinstance(digest, str) for digest in files.values())):
        raise OneshotError(f"{path}: its unit.files is not a table of file digests; "
                           "delete it to run the unit again")
    for name, kind in fields.items():
        if not isinstance(record.get(name), kind):
            raise OneshotError(f"{path}: the unit's {name} is missing or of the wrong type; "
                               "delete the file to run the unit again")
    return record


def _sha256(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


# --- what a cluster would give ----------------------------------------------------------


def longest_first(seconds: Sequence[float], slots: int) -> float:
    """The wall time of units of these durations on ``slots`` workers when each unit, longest
    first, goes to the worker free soonest (LPT scheduling, within 4/3 of the best order)."""
    free_at = [0.0] * slots
    for duration in sorted(seconds, reverse=True):
        heapq.heappush(free_at, heapq.heappop(free_at) + duration)
    return max(free_at)


def recorded_seconds(path: Path) -> float:
    """How long the unit recorded at ``path`` took (its ``unit.seconds``)."""
    seconds = read_record(path)["unit"].get("seconds")
    if not isinstance(seconds, int | float):
        raise OneshotError(f"{path} is not a unit record of oneshot.lab.sweeps (no unit.seconds)")
    return float(seconds)
