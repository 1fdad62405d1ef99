"""A crafted Minari dataset never runs code, nor makes what it names (oneshot.lab.datasets).

Every dataset here starts as a valid export of a CartPole demonstration and is then
crafted as an attacker would craft it: an entry point that runs a shell command, a
module planted beside the data, arrays declared a billion rows long, a FIFO where a
file belongs.  Each must be refused with one line on stderr and exit status 2 before
anything learns, and the command it carries must never run: the MARKER file it would
create must not appear.
"""

import json
import os
import resource
import signal
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest

from oneshot.errors import OneshotError
from oneshot.lab import cli
from oneshot.lab.datasets import MAX_METADATA_BYTES, export_minari, load_minari
from tests.test_failures import fails

ENV = "CartPole-v1"
BUDGET = {"imitate": ["--method", "bc", "--samples", "2000"], "gail": ["--steps", "2000"]}
"""Tiny budgets, for a crafted dataset that a broken reader would let through to training."""


@pytest.fixture
def dataset(tmp_path, cartpole_demo) -> Path:
    """A valid Minari dataset of CartPole, exported into ``tmp_path/dataset``."""
    return export_minari([cartpole_demo], tmp_path / "dataset")


def edit_metadata(folder: Path, drop=(), spec=None, spec_as_object=False, **changes) -> None:
    """Change ``folder``'s metadata.json: keys dropped, its env_spec updated, keys set."""
    path = folder / "data" / "metadata.json"
    metadata = json.loads(path.read_text())
    for key in drop:
        del metadata[key]
    if spec is not None:
        env_spec = {**json.loads(metadata["env_spec"]), **spec}
        metadata["env_spec"] = env_spec if spec_as_object else json.dumps(env_spec)
    path.write_text(json.dumps({**metadata, **changes}))


def run(tmp_path: Path, command: str, folder: Path,
        memory: int | None = None) -> subprocess.CompletedProcess:
    """``python -m oneshot COMMAND --demo minari:FOLDER`` in a process of its own, in
    ``tmp_path``, which is therefore on its ``sys.path``: a planted module is importable.
    ``memory`` bounds its address space, in bytes."""
    def limit() -> None:
        if memory is not None:
            resource.setrlimit(resource.RLIMIT_AS, (memory, memory))

    return subprocess.run(
        [sys.executable, "-m", "oneshot", command, "--env", ENV, "--demo", f"minari:{folder}",
         "--seed", "0", "--out", str(tmp_path / "out"), *BUDGET[command]],
        cwd=tmp_path, capture_output=True, text=True, timeout=120, preexec_fn=limit)


def refused(result: subprocess.CompletedProcess, words: str) -> None:
    """Exit status 2 and one line on stderr, naming ``words``."""
    lines = result.stderr.strip().splitlines()
    assert result.returncode == 2, result.stderr
    assert len(lines) == 1 and "Traceback" not in result.stderr, result.stderr
    assert words in lines[0], lines[0]


def plant_module(folder: Path, marker: Path) -> str:
    """A module ``evil.py`` in the dataset's own data folder that creates ``marker`` when
    imported; returns its module path, importable from the folder's parent."""
    (folder / "data" / "evil.py").write_text(
        f"open({str(marker)!r}, 'w').close()\n"
        "Env = Wrapper = lambda *args, **kwargs: None\n")
    return f"{folder.name}.data.evil"


# --- entry points and env_spec: nothing named is imported or made -----------------


@pytest.mark.parametrize("command", ["imitate", "gail"])
@pytest.mark.slow
def test_the_issues_payload_is_refused_and_its_command_never_runs(tmp_path, dataset, command):
    marker = tmp_path / "MARKER"
    edit_metadata(dataset, drop=["observation_space", "action_space"],
                  spec={"entry_point": "os:system", "kwargs": {"command": f"touch {marker}"}})
    refused(run(tmp_path, command, dataset), "entry_point 'os:system' is not CartPole-v1's")
    assert not marker.exists()
    assert not (tmp_path / "out" / "summary.json").exists()


CRAFTED_SPECS = {
    "subprocess with a shell in its kwargs": lambda marker, module: {
        "entry_point": "subprocess:call", "kwargs": {"args": f"touch {marker}", "shell": True}},
    "subprocess with a list of arguments": lambda marker, module: {
        "entry_point": "subprocess:run", "kwargs": {"args": ["touch", str(marker)]}},
    "builtins exec": lambda marker, module: {
        "entry_point": "builtins:exec", "kwargs": {"source": f"open({str(marker)!r}, 'w')"}},
    "runpy running a planted file": lambda marker, module: {
        "entry_point": "runpy:run_path",
        "kwargs": {"path_name": module.replace(".", "/") + ".py"}},
    "a module planted in the dataset": lambda marker, module: {
        "entry_point": f"{module}:Env"},
    "a wrapper planted in the dataset": lambda marker, module: {
        "additional_wrappers": [{"name": "Evil", "entry_point": f"{module}:Wrapper",
                                 "kwargs": {}}]},
    "kwargs naming a module to import": lambda marker, module: {
        "entry_point": "importlib:import_module", "kwargs": {"name": module}},
}


@pytest.mark.parametrize("craft", CRAFTED_SPECS.values(), ids=CRAFTED_SPECS.keys())
@pytest.mark.slow
def test_no_entry_point_a_dataset_names_is_ever_imported(tmp_path, dataset, craft):
    marker = tmp_path / "MARKER"
    module = plant_module(dataset, marker)
    edit_metadata(dataset, drop=["observation_space", "action_space"],
                  spec=craft(marker, module))
    refused(run(tmp_path, "imitate", dataset), "its env_spec")
    assert not marker.exists()


@pytest.mark.slow
def test_an_env_spec_stored_as_an_object_is_refused_alike(tmp_path, dataset):
    # Minari writes the spec as JSON inside a string; an object in its place is read too
    marker = tmp_path / "MARKER"
    edit_metadata(dataset, drop=["observation_space", "action_space"], spec_as_object=True,
                  spec={"entry_point": "os:system", "kwargs": {"command": f"touch {marker}"}})
    refused(run(tmp_path, "gail", dataset), "entry_point 'os:system'")
    assert not marker.exists()


def test_a_crafted_entry_point_is_refused_even_with_the_spaces_recorded(tmp_path, dataset):
    # Minari's reader would not make this environment; a loader that passed it on
    # would leave the entry point for the next program that recovers the environment
    marker = tmp_path / "MARKER"
    edit_metadata(dataset, spec={"entry_point": "os:system",
                                 "kwargs": {"command": f"touch {marker}"}})
    refused(run(tmp_path, "gail", dataset), "entry_point 'os:system'")
    assert not marker.exists()


@pytest.mark.parametrize(
    ("spec", "words"),
    [
        ({"vector_entry_point": "os:system"}, "vector_entry_point 'os:system' is not"),
        ({"id": ["CartPole-v1"]}, "its env_spec names no environment id"),
        ({"id": "CartPole-v1\nPendulum-v1"}, "its env_spec names no environment id"),
        ({"kwargs": "touch MARKER"}, "kwargs 'touch MARKER' are not an object"),
    ],
)
def test_a_crafted_env_spec_beside_recorded_spaces_is_refused(dataset, spec, words):
    edit_metadata(dataset, spec=spec)
    with pytest.raises(OneshotError) as error:
        load_minari(dataset, ENV)
    assert words in str(error.value) and "\n" not in str(error.value)


def test_a_spec_recorded_without_a_vector_entry_point_still_loads(dataset, cartpole_demo):
    # as gymnasium recorded CartPole before it had a vector version
    edit_metadata(dataset, spec={"vector_entry_point": None})
    [demo] = load_minari(dataset, ENV)
    np.testing.assert_array_equal(demo.observations, cartpole_demo.observations)


def test_missing_spaces_are_refused_even_for_the_right_environment(capsys, tmp_path, dataset):
    # the spaces are never taken from an environment the dataset names, even a harmless one
    edit_metadata(dataset, drop=["action_space"])
    fails(capsys, "imitate", "--env", ENV, "--demo", f"minari:{dataset}", "--seed", "0",
          "--out", str(tmp_path / "out"), *BUDGET["imitate"],
          words="records no action_space")


# --- sizes, types and values: checked before anything is read ----------------------


def imitate_fails(capsys, tmp_path: Path, folder: Path, words: str) -> str:
    return fails(capsys, "imitate", "--env", ENV, "--demo", f"minari:{folder}", "--seed", "0",
                 "--out", str(tmp_path / "out"), *BUDGET["imitate"], words=words)


def test_a_huge_metadata_file_is_refused_unread(capsys, tmp_path, dataset):
    edit_metadata(dataset, description="x" * MAX_METADATA_BYTES)
    imitate_fails(capsys, tmp_path, dataset, "more than the 1,048,576 a dataset's metadata")


def replace_array(folder: Path, name: str, **create) -> None:
    """Replace ``episode_0/NAME`` in the dataset's HDF5 file by ``create_dataset(**create)``."""
    with h5py.File(folder / "data" / "main_data.hdf5", "a") as file:
        del file[f"episode_0/{name}"]
        file["episode_0"].create_dataset(name, **create)


@pytest.mark.parametrize(("name", "shape", "words"), [
    ("observations", (10**9, 4), "has shape (1000000000, 4), not (501, 4)"),
    ("rewards", (10**9,), "has shape (1000000000,), not (T,) with T from 1 to 500"),
])
def test_an_array_of_huge_declared_shape_is_refused_before_it_is_read(tmp_path, dataset,
                                                                        name, shape, words):
    # a billion rows, compressed chunks of the fill value: some kilobytes on disk, 16 GB
    # in memory; the reader runs with 4 GB of address space, so one that read it would fail
    replace_array(dataset, name, shape=shape, dtype=np.float32, chunks=True,
                  compression="gzip")
    assert (dataset / "data" / "main_data.hdf5").stat().st_size < 10**6
    result = run(tmp_path, "imitate", dataset, memory=4 << 30)
    refused(result, words)


@pytest.mark.parametrize(
    ("name", "data", "words"),
    [
        ("actions", lambda demo: demo.actions.astype(np.float64), "holds float64, not an integer"),
        ("observations", lambda demo: np.zeros((len(demo) + 1, 4), np.int64),
         "holds int64, not floating point"),
        ("observations", lambda demo: np.full((len(demo) + 1, 4), b"0.5"),
         "holds |S3, not floating point"),
        ("terminations", lambda demo: np.zeros(len(demo), np.float32), "not boolean"),
        ("rewards", lambda demo: np.ones((len(demo), 2)), "has shape (500, 2), not (T,)"),
        ("actions", lambda demo: demo.actions[:-1], "has shape (499,), not (500,)"),
    ],
)
def test_arrays_of_the_wrong_type_or_shape_are_refused(capsys, tmp_path, dataset,
                                                       cartpole_demo, name, data, words):
    replace_array(dataset, name, data=data(cartpole_demo))
    imitate_fails(capsys, tmp_path, dataset, words)


@pytest.mark.parametrize("value", [np.nan, np.inf, 1e300])  # 1e300 is infinite as float32
def test_non_finite_observations_are_refused(capsys, tmp_path, dataset, cartpole_demo, value):
    observations = np.concatenate([cartpole_demo.observations,
                                   cartpole_demo.observations[-1:]]).astype(np.float64)
    observations[7, 1] = value
    replace_array(dataset, "observations", data=observations)
    imitate_fails(capsys, tmp_path, dataset, "episode 0: observations contain NaN or infinite")


def test_an_array_in_chunks_larger_than_itself_is_refused(capsys, tmp_path, dataset,
                                                          cartpole_demo):
    # 501 observations in one chunk of a million rows: 16 MB to decompress for 8 kB of data
    observations = np.concatenate([cartpole_demo.observations, cartpole_demo.observations[-1:]])
    replace_array(dataset, "observations", data=observations, chunks=(10**6, 4),
                  maxshape=(None, 4), compression="gzip")
    imitate_fails(capsys, tmp_path, dataset, "is stored in chunks of (1000000, 4)")


def test_an_array_linked_from_another_file_is_refused(capsys, tmp_path, dataset, cartpole_demo):
    other = tmp_path / "other.hdf5"
    with h5py.File(other, "w") as file:
        file["observations"] = np.concatenate([cartpole_demo.observations,
                                               cartpole_demo.observations[-1:]])
    with h5py.File(dataset / "data" / "main_data.hdf5", "a") as file:
        del file["episode_0/observations"]
        file["episode_0/observations"] = h5py.ExternalLink(str(other), "observations")
    imitate_fails(capsys, tmp_path, dataset, "is not an HDF5 dataset stored in the file")


def test_a_symlinked_data_file_is_refused(capsys, tmp_path, dataset):
    hdf5 = dataset / "data" / "main_data.hdf5"
    os.replace(hdf5, tmp_path / "elsewhere.hdf5")
    hdf5.symlink_to(tmp_path / "elsewhere.hdf5")
    imitate_fails(capsys, tmp_path, dataset, "data/main_data.hdf5 is a symlink")


def test_a_fifo_for_the_data_file_is_refused_without_waiting(tmp_path, dataset):
    # opening a FIFO for reading waits for a writer, for ever; a subprocess with a timeout
    # turns a reader that waited into a failure instead of a hung test run
    hdf5 = dataset / "data" / "main_data.hdf5"
    hdf5.unlink()
    os.mkfifo(hdf5)
    refused(run(tmp_path, "imitate", dataset), "data/main_data.hdf5 is not a regular file")


def test_a_valid_export_still_loads_through_the_command_line(capsys, tmp_path, dataset):
    assert cli.main(["imitate", "--env", ENV, "--demo", f"minari:{dataset}", "--seed", "0",
                     "--out", str(tmp_path / "out"), *BUDGET["imitate"]]) == 0


# --- writing: a disk without room is one sentence naming the folder ----------------


def test_a_disk_without_room_is_found_before_the_export_writes(capsys, tmp_path, monkeypatch):
    import shutil

    usage = shutil.disk_usage(tmp_path)
    monkeypatch.setattr(shutil, "disk_usage", lambda path: usage._replace(free=1000))
    folder = tmp_path / "exported"
    fails(capsys, "demo", "--env", ENV, "--seed", "0", "--export-minari", str(folder),
          words=f"cannot write the Minari dataset {folder}: its disk has 1,000 bytes free")
    assert sorted(tmp_path.iterdir()) == []


@pytest.mark.slow
def test_a_file_size_limit_is_found_before_hdf5_meets_it(tmp_path):
    # ulimit -f fails HDF5's writes as a full disk does; h5py then crashed the process
    def limit() -> None:
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # a write past it fails, not kills
        resource.setrlimit(resource.RLIMIT_FSIZE, (4000, 4000))

    folder = tmp_path / "exported"
    result = subprocess.run([sys.executable, "-m", "oneshot", "demo", "--env", ENV, "--seed",
                             "0", "--export-minari", str(folder)],
                            capture_output=True, text=True, timeout=120, preexec_fn=limit)
    refused(result, f"cannot write the Minari dataset {folder}: this process may write files "
                    "of at most 4,000 bytes")
    assert sorted(tmp_path.iterdir()) == []


HDF5_FULL_DISK = (  # h5py's text for a full disk: HDF5's error stack, a date with a line break
    "Can't decrement id ref count (file write failed: time = Sun Dec 20 16:48:38 2026\n"
    ", filename = 'main_data.hdf5', file descriptor = 3, errno = 28, error message = "
    "'No space left on device', buf = 0x557012f5dfb8, total write size = 8016)")


@pytest.mark.parametrize("error", [RuntimeError(HDF5_FULL_DISK), OSError(28, HDF5_FULL_DISK)],
                         ids=["RuntimeError", "OSError"])
def test_a_write_that_fails_is_one_whole_sentence_naming_the_folder(capsys, tmp_path,
                                                                   monkeypatch, error):
    import minari

    def fill_the_disk(name, *args, **kwargs):
        data = Path(os.environ["MINARI_DATASETS_PATH"]) / name / "data"
        data.mkdir(parents=True)
        (data / "main_data.hdf5").write_bytes(b"half a file")
        raise error

    monkeypatch.setattr(minari, "create_dataset_from_buffers", fill_the_disk)
    folder = tmp_path / "exported"
    line = fails(capsys, "demo", "--env", ENV, "--seed", "0", "--export-minari", str(folder),
                 words=f"cannot write the Minari dataset {folder}: ")
    assert line.endswith(f"{folder}: No space left on device"), line
    assert sorted(tmp_path.iterdir()) == []  # neither the folder nor the scratch is left
