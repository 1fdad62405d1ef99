"""Small crafted files never demand unbounded memory, and the loaders say what is wrong.

Every case runs the command line as a process, capped at 1.5 GiB of address
space (a run of it peaks under 1 GiB), and measures its peak resident memory:
the file must be refused with one line on stderr and exit status 2, without a
traceback and without the memory the file asks for.
"""

import io
import os
import resource
import stat
import subprocess
import sys
import tempfile
import threading
import zipfile
from pathlib import Path

import numpy as np
import pytest
import torch

from oneshot.demos import MAX_PROVENANCE, Demonstration
from oneshot.errors import OneshotError
from oneshot.lab import shipped

CARTPOLE = shipped.expert_dir("CartPole-v1") / "expert.pt"
CAP = 3 * 2**29
"""Address space a run may take, 1.5 GiB: the refused files ask for more."""
SMALL = 600 * 2**20
"""Peak resident memory of a refusal (a run that imports torch and gymnasium takes ~320 MiB)."""


def run(*argv: str, timeout: float = 120) -> tuple[int, str, int]:
    """``python -m oneshot argv`` capped at CAP: its exit status, stderr and peak RSS in bytes.

    A run still going after ``timeout`` seconds is killed (a reader blocked on a FIFO).
    """
    def cap() -> None:
        resource.setrlimit(resource.RLIMIT_AS, (CAP, CAP))

    with tempfile.TemporaryFile() as err:
        process = subprocess.Popen([sys.executable, "-m", "oneshot", *argv],
                                   stdout=subprocess.DEVNULL, stderr=err, preexec_fn=cap)
        watchdog = threading.Timer(timeout, process.kill)
        watchdog.start()
        try:  # wait4, not wait: it gives the rusage of this child alone
            _, status, usage = os.wait4(process.pid, 0)
        finally:
            watchdog.cancel()
        process.returncode = os.waitstatus_to_exitcode(status)
        err.seek(0)
        return process.returncode, err.read().decode(errors="replace"), usage.ru_maxrss * 1024


def refused(*argv: str, words: str, timeout: float = 120) -> tuple[str, int]:
    """Run the command line: exit 2, one line on stderr naming ``words``, small peak memory.

    Returns the line and the peak RSS in bytes.
    """
    status, err, peak = run(*argv, timeout=timeout)
    lines = [line for line in err.strip().splitlines() if line and "%|" not in line]
    assert status == 2, err[-3000:]
    assert len(lines) == 1 and "Traceback" not in err, err[-3000:]
    assert words in lines[0], lines[0]
    assert peak < SMALL, f"peak RSS {peak / 2**20:.0f} MiB"
    return lines[0], peak


def evaluate(path: Path, words: str) -> tuple[str, int]:
    return refused("evaluate", "--env", "CartPole-v1", "--episodes", "2", "--policy", str(path),
                   words=words)


def imitate(path: Path, words: str, env_id: str = "CartPole-v1", timeout: float = 120
            ) -> tuple[str, int]:
    out = path.parent / "out"
    return refused("imitate", "--env", env_id, "--seed", "0", "--samples", "2000", "--demo",
                   str(path), "--out", str(out), words=words, timeout=timeout)


def expert_with(tmp_path: Path, name: str = "crafted.pt", **changes) -> Path:
    """The shipped CartPole expert with some record fields changed (its digest still valid
    unless the weights change)."""
    record = {**torch.load(CARTPOLE, weights_only=True), **changes}
    path = tmp_path / name
    torch.save(record, path)
    return path


def shipped_arrays(env_id: str = "CartPole-v1") -> dict[str, np.ndarray]:
    with np.load(shipped.demo_path(env_id), allow_pickle=False) as archive:
        return {key: archive[key] for key in archive.files}


def npy(array: np.ndarray) -> bytes:
    buffer = io.BytesIO()
    np.save(buffer, array, allow_pickle=False)
    return buffer.getvalue()


def demo_with(tmp_path: Path, observations: bytes | None = None, env_id: str = "CartPole-v1",
              **changes: np.ndarray) -> Path:
    """The shipped demonstration with some arrays changed, compressed; ``observations``, if
    given, is the raw ``.npy`` member (a header, with or without its data)."""
    arrays = {**shipped_arrays(env_id), **changes}
    path = tmp_path / "demo.npz"
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as archive:
        for key, array in arrays.items():
            member = npy(array) if key != "observations" or observations is None else observations
            archive.writestr(f"{key}.npy", member)
    return path


def header(rows: int, columns: int = 4) -> bytes:
    buffer = io.BytesIO()
    np.lib.format.write_array_header_1_0(
        buffer, {"descr": "<f4", "fortran_order": False, "shape": (rows, columns)})
    return buffer.getvalue()


# --- checkpoints ---------------------------------------------------------------------------


@pytest.mark.slow
def test_a_network_far_larger_than_its_weights_is_refused_before_it_is_built(tmp_path):
    config = torch.load(CARTPOLE, weights_only=True)["config"]
    words = "weight 'actor.net.6.bias' is missing"  # the expert has two hidden layers
    _, small = evaluate(expert_with(tmp_path, "small.pt", config={**config, "hidden": [8] * 3}),
                        words)
    # 3 x 4096 is within every bound: 134 MB of weights, if the network were built to compare
    _, large = evaluate(expert_with(tmp_path, "large.pt",
                                    config={**config, "hidden": [4096] * 3}), words)
    assert large - small < 32 * 2**20, f"{(large - small) / 2**20:.0f} MiB more"


@pytest.mark.parametrize(("layers", "words"), [
    (8, f"asks for {7 * 4096**2} weights between its layers, more than"),  # 698 MB, 11 s
    (200, "hidden has 200 layers, more than 64"),  # an allocator's traceback after 3.6 GB
])
@pytest.mark.slow
def test_hidden_layers_asking_for_too_many_weights_are_refused(tmp_path, layers, words):
    config = torch.load(CARTPOLE, weights_only=True)["config"]
    evaluate(expert_with(tmp_path, config={**config, "hidden": [4096] * layers}), words)


@pytest.mark.slow
def test_a_weight_declaring_more_numbers_than_its_file_holds_is_refused(tmp_path):
    huge = torch.zeros(1).expand(10**6, 10**6)  # saved as one number and a stride of 0
    path = expert_with(tmp_path, state_dict={"actor.net.0.weight": huge})
    assert path.stat().st_size < 10**5
    evaluate(path, "hold 1000000000000 numbers")


@pytest.mark.slow
def test_a_checkpoint_unpacking_past_its_bound_is_refused(tmp_path):
    path = expert_with(tmp_path)
    padded = tmp_path / "padded.pt"
    with zipfile.ZipFile(path) as source, zipfile.ZipFile(padded, "w") as target:
        for info in source.infolist():
            target.writestr(info, source.read(info))
        padding = zipfile.ZipInfo(f"{source.infolist()[0].filename.split('/')[0]}/padding")
        padding.compress_type = zipfile.ZIP_DEFLATED
        with target.open(padding, "w", force_zip64=True) as member:
            for _ in range(2**28 // 2**24 + 1):  # 256 MiB of zeros, in a file of one MiB
                member.write(bytes(2**24))
    assert padded.stat().st_size < 2**21
    evaluate(padded, "the checkpoint unpacks to")


@pytest.mark.slow
def test_a_deeply_nested_provenance_in_a_checkpoint_is_one_line(tmp_path):
    deep: list = []
    for _ in range(3000):
        deep = [deep]
    limit = sys.getrecursionlimit()
    sys.setrecursionlimit(20_000)  # the pickler recurses to write it
    try:
        path = expert_with(tmp_path, provenance={"x": deep})
    finally:
        sys.setrecursionlimit(limit)
    evaluate(path, "provenance is nested more than 32 deep")


class _Payload:
    """What a crafted checkpoint might hold: an object whose unpickling calls os.system."""

    def __init__(self, witness: Path):
        self.witness = witness

    def __reduce__(self):
        return (os.system, (f"echo ran > {self.witness}",))


@pytest.mark.slow
def test_a_pickle_payload_is_refused_naming_the_global_it_asks_for(tmp_path):
    witness = tmp_path / "ran.txt"
    path = expert_with(tmp_path, provenance={"x": _Payload(witness)})
    line, _ = evaluate(path, "asks for the global posix.system")
    assert "weights_only" not in line and not witness.exists()


# --- demonstrations ----------------------------------------------------------------------


@pytest.mark.parametrize("rows", [150_000_000, 10**12])
def test_a_demonstration_declaring_a_huge_array_is_refused_from_its_header(tmp_path, rows):
    path = demo_with(tmp_path, observations=header(rows) + bytes(64))
    imitate(path, f"observations.npy declares {rows} rows, more than 500")


@pytest.mark.slow
def test_a_compressed_array_past_the_horizon_is_never_decompressed(tmp_path):
    rows = 25_000_000  # 400 MB of zeros in a file of under a megabyte
    path = demo_with(tmp_path, observations=header(rows) + bytes(rows * 16))
    assert path.stat().st_size < 2**20
    imitate(path, f"observations.npy declares {rows} rows")


@pytest.mark.slow
def test_a_deeply_nested_provenance_in_a_demonstration_is_one_line(tmp_path):
    deep = np.str_("[" * 100_000 + "]" * 100_000)
    imitate(demo_with(tmp_path, provenance=deep), "provenance is nested more than 32 deep")


def test_a_provenance_too_long_to_load_is_never_saved(tmp_path):
    demo = Demonstration.load(shipped.demo_path("Pendulum-v1"), "Pendulum-v1")
    long = Demonstration(demo.env_id, demo.observations, demo.actions, demo.rewards, demo.seed,
                         {"note": "x" * MAX_PROVENANCE})
    with pytest.raises(OneshotError, match="characters of JSON, more than"):
        long.save(tmp_path / "long.npz")
    assert not list(tmp_path.iterdir())


@pytest.mark.slow
def test_observations_too_large_for_float32_statistics_are_refused_before_training(tmp_path):
    arrays = shipped_arrays("Pendulum-v1")
    huge = np.full_like(arrays["observations"], 3e38)
    path = demo_with(tmp_path, env_id="Pendulum-v1", observations=npy(huge))
    line, _ = imitate(path, "observations are too large", env_id="Pendulum-v1")
    assert str(path) in line
    assert not (tmp_path / "out" / "policy_seed0.pt").exists()


@pytest.mark.slow
def test_files_larger_than_their_bound_are_refused_unread(tmp_path):
    demo = tmp_path / "huge.npz"
    with open(demo, "wb") as sparse:  # no disk is spent: the file is a hole
        sparse.truncate(2**24 + 1)
    imitate(demo, "is 16777217 bytes, more than the 16777216 a demonstration may be")
    checkpoint = tmp_path / "huge.pt"
    with open(checkpoint, "wb") as sparse:
        sparse.truncate(2**28 + 1)
    evaluate(checkpoint, "is 268435457 bytes, more than the 268435456 a checkpoint may be")


@pytest.mark.slow
def test_an_archive_with_a_huge_table_of_contents_is_refused_before_it_is_parsed(tmp_path):
    path = demo_with(tmp_path)
    with zipfile.ZipFile(path, "a") as archive:
        for k in range(30_000):  # about 54 bytes each in the table: over its 1 MiB bound
            archive.writestr(f"{k:08d}", b"")
    imitate(path, "declares a table of contents of")


# --- what is not a regular file --------------------------------------------------------------


@pytest.fixture(params=["fifo", "device", "folder"])
def not_a_file(request, tmp_path) -> tuple[Path, str]:
    if request.param == "fifo":
        fifo = tmp_path / "fifo.npz"
        os.mkfifo(fifo)
        assert stat.S_ISFIFO(fifo.stat().st_mode)
        return fifo, "is a FIFO, not a regular file"
    if request.param == "device":
        return Path("/dev/zero"), "is a device, not a regular file"
    folder = tmp_path / "folder.npz"
    folder.mkdir()
    return folder, "is a folder, not a file"


@pytest.mark.slow
def test_what_is_not_a_regular_file_is_named_as_a_demonstration(tmp_path, not_a_file):
    path, words = not_a_file
    refused("imitate", "--env", "CartPole-v1", "--seed", "0", "--samples", "2000", "--demo",
            str(path), "--out", str(tmp_path / "out"), words=words, timeout=60)


def test_what_is_not_a_regular_file_is_named_as_a_policy(not_a_file):
    path, words = not_a_file
    refused("evaluate", "--env", "CartPole-v1", "--episodes", "2", "--policy", str(path),
            words=words, timeout=60)
