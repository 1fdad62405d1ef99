"""Demonstrations as Minari datasets, the Farama standard for offline RL data (chapter 7).

A Minari dataset is a folder: ``data/metadata.json`` says which environment and
spaces it holds, ``data/main_data.hdf5`` holds one group of arrays per episode.
:func:`export_minari` writes a :class:`~oneshot.demos.Demonstration` in that
layout with Minari's own writer (``minari.create_dataset_from_buffers``), and
:func:`load_minari` reads a dataset, whoever wrote it, back into demonstrations,
checking the environment, the spaces and every episode before anything learns
from them.  It reads the two files itself, never through Minari, whose reader
builds the environment a dataset names: a dataset is data, and no code or
environment it names is ever imported or made.  Nothing is ever downloaded: a
dataset is only a local folder.

Minari stores an episode of T steps with T + 1 observations (the last is where
the episode ended); a demonstration keeps the T states at which an action was
taken.
"""

import errno
import json
import os
import posixpath
import re
import resource
import shutil
import stat
import tempfile
import warnings
from pathlib import Path
from typing import BinaryIO

import gymnasium as gym
import numpy as np

from oneshot.demos import Demonstration
from oneshot.envs import EnvSpaces, env_spaces
from oneshot.errors import OneshotError, first_line

PREFIX = "minari:"
"""How a command line names a dataset folder where it would take a ``.npz`` file."""
MAX_METADATA_BYTES = 1 << 20
"""The largest ``metadata.json`` read: Minari's own fields take a kilobyte, and the
description of an export holds each demonstration's provenance, under a kilobyte each."""
MAX_EPISODES = 100_000
"""Episodes in one dataset: the groups looked up in its HDF5 file are bounded too."""
MAX_ARRAY_BYTES = 1 << 30
"""The arrays of all episodes together, as declared in the HDF5 file, before any is read."""


def _minari():
    # Minari and h5py take a second to import; only a command that reads or writes a
    # dataset pays for them.
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        import minari
        from minari.data_collector import EpisodeBuffer
    return minari, EpisodeBuffer


def dataset_id(env_id: str) -> str:
    """The id a demonstration of ``env_id`` is exported under: ``oneshot/<env>/expert-v0``."""
    name = env_id.split(":")[-1].split("-v")[0].lower()
    return f"oneshot/{name}/expert-v0"


def check_new_folder(folder: Path) -> None:
    """A clear error if ``folder`` exists: a dataset is only ever written into a new one."""
    if folder.exists() or folder.is_symlink():
        raise OneshotError(f"{folder} exists; a dataset is written only into a new folder")


def export_minari(demos: list[Demonstration], folder: str | Path) -> Path:
    """Write ``demos`` (one environment) as a Minari dataset in ``folder``, atomically.

    The dataset is built beside ``folder``, flushed to disk and renamed into
    place, so an interrupted export leaves nothing; an existing ``folder`` is
    never replaced.  A disk without room for it is found before anything is
    written; any failure to write is one :class:`~oneshot.errors.OneshotError`
    naming the folder.  Returns the folder.
    """
    folder = Path(folder)
    if not demos:
        raise OneshotError("no demonstrations to export")
    env_id = demos[0].env_id
    if other := next((d.env_id for d in demos if d.env_id != env_id), None):
        raise OneshotError(f"demonstrations of {env_id} and {other} cannot share a dataset")
    description = json.dumps([demo.provenance for demo in demos], sort_keys=True)
    if len(description) > MAX_METADATA_BYTES - 64 * 1024:  # the rest is Minari's own fields
        raise OneshotError(f"the provenance of {len(demos)} demonstrations takes "
                           f"{len(description):,} bytes, more than a dataset's metadata may hold")
    check_new_folder(folder)
    minari, EpisodeBuffer = _minari()
    horizon = env_spaces(env_id).max_episode_steps
    buffers = [_episode_buffer(EpisodeBuffer, k, demo, horizon) for k, demo in enumerate(demos)]
    try:
        folder.parent.mkdir(parents=True, exist_ok=True)
        _check_room(folder, demos, len(description))
        scratch = Path(tempfile.mkdtemp(dir=folder.parent, prefix=f".{folder.name}.",
                                        suffix=".tmp"))
    except OSError as error:
        raise OneshotError(f"cannot write the Minari dataset {folder}: "
                           f"{_reason(error)}") from None
    previous_root = os.environ.get("MINARI_DATASETS_PATH")
    os.environ["MINARI_DATASETS_PATH"] = str(scratch)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            minari.create_dataset_from_buffers(
                dataset_id(env_id), buffers, env=env_id, algorithm_name="TRPO expert (oneshot)",
                description=description, data_format="hdf5")
        written = scratch / dataset_id(env_id)
        for path in sorted(written.rglob("*"), reverse=True):  # files, then their folders
            _fsync(path)
        _fsync(written)
        check_new_folder(folder)  # nothing may have taken its place while Minari wrote
        os.rename(written, folder)
        _fsync(folder.parent)
    except (OSError, RuntimeError) as error:  # h5py reports a failed write as either
        if not isinstance(error, OSError) and _errno(error) is None:
            raise  # a RuntimeError that is not the machine's is a bug
        raise OneshotError(f"cannot write the Minari dataset {folder}: "
                           f"{_reason(error)}") from None
    finally:
        if previous_root is None:
            os.environ.pop("MINARI_DATASETS_PATH", None)
        else:
            os.environ["MINARI_DATASETS_PATH"] = previous_root
        shutil.rmtree(scratch, ignore_errors=True)
    return folder


def _check_room(folder: Path, demos: list[Demonstration], description_bytes: int) -> None:
    """A clear error unless ``folder``'s disk has room for the dataset of ``demos``.

    HDF5 does not fail cleanly on a disk that fills while it writes: h5py prints
    HDF5's error stack, cut lines and all, and can crash the process.  So the room
    is checked first, on the disk and under the process's file size limit, at
    twice the arrays' bytes (Minari's chunks may hold more than the data) plus
    the metadata and a margin for HDF5's own headers.
    """
    arrays = sum(d.observations.nbytes + d.actions.nbytes + d.rewards.nbytes + 2 * len(d)
                 for d in demos)  # 2 * len: the terminations and truncations, a byte each
    needed = 2 * arrays + description_bytes + 256 * 1024
    free = shutil.disk_usage(folder.parent).free
    if free < needed:
        raise OneshotError(f"cannot write the Minari dataset {folder}: its disk has {free:,} "
                           f"bytes free and the dataset needs about {needed:,}")
    largest = resource.getrlimit(resource.RLIMIT_FSIZE)[0]  # ulimit -f fails a write alike
    if largest != resource.RLIM_INFINITY and largest < needed:
        raise OneshotError(f"cannot write the Minari dataset {folder}: this process may write "
                           f"files of at most {largest:,} bytes (ulimit -f) and the dataset "
                           f"needs about {needed:,}")


def _errno(error: BaseException) -> int | None:
    """The system error behind ``error``: its errno, or the one in HDF5's error text."""
    if isinstance(error, OSError) and error.errno:
        return error.errno
    found = re.search(r"errno = (\d+)", str(error))
    return int(found.group(1)) if found else None


def _reason(error: BaseException) -> str:
    """``error`` as the end of one sentence: HDF5's text spans lines and cuts a date in two."""
    number = _errno(error)
    if number is not None:
        return os.strerror(number)
    return first_line(error)


def _fsync(path: Path) -> None:
    descriptor = os.open(path, os.O_RDONLY | os.O_NOFOLLOW)
    try:
        os.fsync(descriptor)
    finally:
        os.close(descriptor)


def _episode_buffer(EpisodeBuffer, index: int, demo: Demonstration, horizon: int):
    # A demonstration as long as the time limit was truncated; a shorter one ended
    # because the environment terminated it (CartPole's pole fell).
    last = np.arange(len(demo)) == len(demo) - 1
    truncated = len(demo) == horizon
    return EpisodeBuffer(
        id=index, seed=demo.seed,
        # Minari's episode ends with the state the last action led to; a demonstration
        # does not keep it, so the last state stands in (it is never learned from).
        observations=np.concatenate([demo.observations, demo.observations[-1:]]),
        actions=demo.actions, rewards=demo.rewards,
        terminations=last & (not truncated), truncations=last & truncated)


def load_minari(folder: str | Path, env_id: str) -> list[Demonstration]:
    """Read every episode of the Minari dataset in ``folder`` as a demonstration of ``env_id``.

    ``folder`` is a dataset's own folder (the one holding ``data/``) or its
    ``data/`` folder.  The dataset must record ``env_id`` (or no environment),
    spaces equal to the environment's, and at least one episode; each episode
    is then checked as any demonstration is.  Anything else is one
    :class:`~oneshot.errors.OneshotError` naming the folder.

    The files are read here, with h5py and plain JSON, and never by Minari:
    Minari builds the environment a dataset's metadata names (its entry
    point, its arguments) when the spaces are missing, so a crafted dataset
    could run any code.  Nothing in a dataset is imported or made; every
    array's shape and type is checked against ``env_id``'s spaces and horizon
    before it is read.
    """
    folder = Path(folder)
    data = folder / "data" if (folder / "data").is_dir() else folder
    if not (data / "metadata.json").is_file():
        raise OneshotError(f"{folder} is not a Minari dataset (no data/metadata.json)")
    spaces = env_spaces(env_id)
    try:
        metadata = _read_metadata(data / "metadata.json")
        total = _check_metadata(metadata, spaces)
        episodes = _read_episodes(data / "main_data.hdf5", total, spaces)
    except OneshotError as error:
        raise OneshotError(f"{folder}: {error}") from None
    demos = []
    for k, (observations, actions, rewards, seed) in enumerate(episodes):
        try:
            demos.append(Demonstration(
                env_id=env_id,
                observations=np.asarray(observations[:-1], dtype=np.float32),
                actions=np.asarray(actions, dtype=np.int64 if spaces.discrete else np.float32),
                rewards=np.asarray(rewards, dtype=np.float64),
                seed=seed if seed is not None else 0,
                provenance={"minari_dataset": str(folder), "episode": k,
                            "seed_recorded": seed is not None,
                            "dataset_id": metadata["dataset_id"]},
            ))
        except OneshotError as error:
            raise OneshotError(f"{folder}: episode {k}: {error}") from None
    return demos


_EPISODE_KEYS = ("observations", "actions", "rewards", "terminations", "truncations")
# HDF5 loads a filter it does not know from a plugin folder when a dataset is read; a dataset
# may use only those compiled into HDF5 and h5py (deflate, shuffle, fletcher32, lzf).
_BUILT_IN_FILTERS = frozenset({1, 2, 3, 32000})


def _open_regular(path: Path) -> BinaryIO:
    """``path`` open for reading, if it is a regular file and not a symlink, a FIFO or a device.

    Checked on the open descriptor, so nothing can take the file's place between the
    check and the read; O_NONBLOCK keeps the open of a FIFO from waiting for a writer.
    """
    name = f"{path.parent.name}/{path.name}"
    try:
        descriptor = os.open(path, os.O_RDONLY | os.O_NOFOLLOW | os.O_NONBLOCK | os.O_CLOEXEC)
    except OSError as error:
        if error.errno == errno.ELOOP:
            raise OneshotError(f"{name} is a symlink; a dataset's files are read only "
                               "as regular files") from None
        raise OneshotError(f"cannot open {name} ({error.strerror})") from None
    if not stat.S_ISREG(os.fstat(descriptor).st_mode):
        os.close(descriptor)
        raise OneshotError(f"{name} is not a regular file")
    return os.fdopen(descriptor, "rb")


def _read_metadata(path: Path) -> dict:
    with _open_regular(path) as file:
        size = os.fstat(file.fileno()).st_size
        if size > MAX_METADATA_BYTES:
            raise OneshotError(f"data/metadata.json holds {size:,} bytes, more than the "
                               f"{MAX_METADATA_BYTES:,} a dataset's metadata may hold")
        text = file.read(MAX_METADATA_BYTES + 1)  # the file may have grown since the fstat
    if len(text) > MAX_METADATA_BYTES:
        raise OneshotError(f"data/metadata.json holds more than {MAX_METADATA_BYTES:,} bytes")
    metadata = _json_object(text, "data/metadata.json")
    if metadata is None:
        raise OneshotError("unreadable Minari dataset: data/metadata.json is not a JSON object")
    return metadata


def _json_object(value: str | bytes | dict, what: str) -> dict | None:
    """``value`` as a JSON object: Minari writes the spaces and the spec as JSON in a string."""
    if isinstance(value, str | bytes):
        try:
            value = json.loads(value)
        except (ValueError, RecursionError) as error:  # bad JSON, bad UTF-8, deep nesting
            raise OneshotError(f"unreadable Minari dataset: {what} is not JSON "
                               f"({first_line(error)})") from None
    return value if isinstance(value, dict) else None


def _quote(value: object) -> str:
    """A value from the file, for a message: on one line and short."""
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _check_metadata(metadata: dict, spaces: EnvSpaces) -> int:
    """The number of episodes, once the metadata matches ``spaces``'s environment."""
    if metadata.get("data_format") != "hdf5":
        raise OneshotError(f"its data format {_quote(metadata.get('data_format'))} is not "
                           "Minari's hdf5, the only one read")
    if metadata.get("env_spec") is not None:
        _check_env_spec(metadata["env_spec"], spaces.env_id)
    obs = _space(metadata, "observation_space")
    if not (obs.get("type") == "Box" and obs.get("shape") == [spaces.obs_dim]):
        raise OneshotError(f"its observation space {_quote(obs)} is not {spaces.env_id}'s "
                           f"({spaces.obs_dim} numbers)")
    act = _space(metadata, "action_space")
    if spaces.discrete:
        matches = (act.get("type") == "Discrete" and act.get("n") == spaces.act_dim
                   and act.get("start", 0) == 0)
    else:
        assert spaces.action_low is not None and spaces.action_high is not None  # a Box's bounds
        matches = (act.get("type") == "Box" and act.get("shape") == [spaces.act_dim]
                   and _bounds(act.get("low"), spaces.action_low)
                   and _bounds(act.get("high"), spaces.action_high))
    if not matches:
        raise OneshotError(f"its action space {_quote(act)} is not {spaces.env_id}'s")
    total = metadata.get("total_episodes")
    if type(total) is not int or not 0 <= total <= MAX_EPISODES:
        raise OneshotError(f"its total_episodes {_quote(total)} is not a count "
                           f"from 0 to {MAX_EPISODES:,}")
    if total < 1:
        raise OneshotError("the dataset holds no episodes")
    if not isinstance(metadata.get("dataset_id"), str):
        raise OneshotError("its metadata names no dataset_id")
    return total


def _check_env_spec(value: object, env_id: str) -> None:
    """The recorded environment must be ``env_id`` as gymnasium's registry has it.

    Its entry points are compared as strings, and only to refuse: nothing a
    dataset names is imported, and its arguments (``kwargs``) are never read.
    """
    spec = _json_object(value, "its env_spec") if isinstance(value, str | dict) else None
    if spec is None:
        raise OneshotError(f"its env_spec {_quote(value)} is not a JSON object")
    recorded = spec.get("id")
    if not (isinstance(recorded, str) and recorded.isprintable() and len(recorded) <= 100):
        raise OneshotError(f"its env_spec names no environment id ({_quote(recorded)})")
    if recorded != env_id:
        raise OneshotError(f"the dataset is of {recorded}, not {env_id}")
    registered = gym.envs.registration.registry[env_id.split(":")[-1]]
    for key in ("entry_point", "vector_entry_point"):
        mine = getattr(registered, key)
        mine = mine if isinstance(mine, str) else None  # a callable cannot be in a file
        # a dataset recorded before gymnasium gave the environment a vector version has none
        if spec.get(key) != mine and not (key == "vector_entry_point" and spec.get(key) is None):
            raise OneshotError(f"its env_spec's {key} {_quote(spec.get(key))} is not "
                               f"{env_id}'s, and a dataset never chooses the code that runs")
    if spec.get("additional_wrappers") not in (None, []):
        raise OneshotError(f"its env_spec wraps {env_id} in other code "
                           f"({_quote(spec['additional_wrappers'])})")
    if not isinstance(spec.get("kwargs", {}), dict):
        raise OneshotError(f"its env_spec's kwargs {_quote(spec['kwargs'])} are not an object")


def _space(metadata: dict, key: str) -> dict:
    """A recorded space, which must be there: it is never taken from an environment."""
    if key not in metadata:
        raise OneshotError(f"its metadata records no {key}")
    space = _json_object(metadata[key], key) if isinstance(metadata[key], str | dict) else None
    if space is None:
        raise OneshotError(f"its {key} {_quote(metadata[key])} is not a JSON object")
    return space


def _bounds(recorded: object, bounds: np.ndarray) -> bool:
    if not (isinstance(recorded, list) and len(recorded) == len(bounds)
            and all(type(x) in (int, float) for x in recorded)):
        return False
    return bool(np.allclose(np.asarray(recorded, dtype=np.float64), bounds))


Episode = tuple[np.ndarray, np.ndarray, np.ndarray, int | None]
"""An episode as read: T + 1 observations, T actions, T rewards, and its seed if recorded."""


def _read_episodes(path: Path, total: int, spaces: EnvSpaces) -> list[Episode]:
    """Episodes ``episode_0 .. episode_{total-1}`` of Minari's HDF5 file, checked, then read."""
    import h5py

    with _open_regular(path) as raw:
        try:
            file = h5py.File(raw, "r")
        except OSError:  # h5py's message is HDF5's error stack; what matters is the file
            raise OneshotError("unreadable Minari dataset: data/main_data.hdf5 is not "
                               "an HDF5 file") from None
        with file:
            try:
                if len(file) != total:
                    raise OneshotError(f"data/main_data.hdf5 holds {len(file)} groups, and "
                                       f"data/metadata.json says {total} episodes")
                groups = [_member(file, f"episode_{k}", h5py.Group) for k in range(total)]
                arrays = [_episode_arrays(group, spaces) for group in groups]
                size = sum(a.size * a.dtype.itemsize for arrays_ in arrays for a in arrays_)
                if size > MAX_ARRAY_BYTES:
                    raise OneshotError(f"its episodes hold {size:,} bytes of arrays, more than "
                                       f"the {MAX_ARRAY_BYTES:,} a dataset may hold")
                read = enumerate(zip(groups, arrays, strict=True))
                return [(obs[()], act[()], rew[()], _seed(group, k))
                        for k, (group, (obs, act, rew)) in read]
            except OneshotError:
                raise
            except Exception as error:  # h5py raises OSError, KeyError and more on damage
                raise OneshotError(f"unreadable Minari dataset: data/main_data.hdf5 is "
                                   f"damaged ({first_line(error)})") from None


def _member(group, name: str, kind: type):
    """``group[name]``, a ``kind`` stored in this file (not a link to another or a path in it)."""
    import h5py

    where = posixpath.join(group.name, name).lstrip("/")
    link = group.get(name, getlink=True)
    if link is None:
        raise OneshotError(f"data/main_data.hdf5 has no {where}")
    # a soft or external link could lead anywhere, another file or a FIFO among them
    item = group[name] if isinstance(link, h5py.HardLink) else None
    if not isinstance(item, kind):
        raise OneshotError(f"{where} of data/main_data.hdf5 is not an HDF5 "
                           f"{kind.__name__.lower()} stored in the file")
    return item


def _episode_arrays(group, spaces: EnvSpaces) -> list:
    """The episode's observations, actions and rewards as HDF5 datasets, none of them read.

    Each must have the type and the shape ``spaces`` give it, its length within the
    horizon, its data in this file, in chunks no larger than the data, and no
    filter HDF5 would load as a plugin.
    """
    import h5py

    datasets = {key: _member(group, key, h5py.Dataset) for key in _EPISODE_KEYS}
    rewards = datasets["rewards"]
    steps = rewards.shape[0] if rewards.shape is not None and len(rewards.shape) == 1 else None
    if steps is None or not 1 <= steps <= spaces.max_episode_steps:
        raise OneshotError(f"{_name(rewards)} has shape {rewards.shape}, not (T,) with T from "
                           f"1 to {spaces.max_episode_steps}, the horizon of {spaces.env_id}")
    expected = {
        "observations": ((steps + 1, spaces.obs_dim), "f"),
        "actions": ((steps,), "iu") if spaces.discrete else ((steps, spaces.act_dim), "f"),
        "rewards": ((steps,), "fiu"),
        "terminations": ((steps,), "b"),
        "truncations": ((steps,), "b"),
    }
    for key, (shape, kinds) in expected.items():
        dataset = datasets[key]
        if dataset.shape != shape:
            raise OneshotError(f"{_name(dataset)} has shape {dataset.shape}, not {shape}")
        if dataset.dtype.kind not in kinds or dataset.dtype.itemsize > 8:
            raise OneshotError(f"{_name(dataset)} holds {dataset.dtype}, not "
                               f"{_KIND_NAMES[kinds]}")
        # HDF5 decompresses a whole chunk to read any of it, and a chunk may be declared
        # far larger than the dataset it holds
        chunk = int(np.prod(dataset.chunks or ())) * dataset.dtype.itemsize
        if dataset.chunks and chunk > max(dataset.size * dataset.dtype.itemsize, 1 << 20):
            raise OneshotError(f"{_name(dataset)} is stored in chunks of {dataset.chunks}, "
                               "larger than the data itself")
        if dataset.is_virtual or dataset.external:
            raise OneshotError(f"{_name(dataset)} keeps its data outside data/main_data.hdf5")
        plist = dataset.id.get_create_plist()
        filters = {plist.get_filter(i)[0] for i in range(plist.get_nfilters())}
        if unknown := sorted(filters - _BUILT_IN_FILTERS):
            raise OneshotError(f"{_name(dataset)} needs HDF5 filter {unknown[0]}, "
                               "which is not built in")
    return [datasets["observations"], datasets["actions"], datasets["rewards"]]


_KIND_NAMES = {"f": "floating point", "iu": "an integer", "fiu": "a number", "b": "boolean"}


def _name(item) -> str:
    """Where an HDF5 group or dataset is in the file, as a message names it."""
    return f"{item.name.lstrip('/')} of data/main_data.hdf5"


def _seed(group, index: int) -> int | None:
    """The episode's recorded reset seed, or None; its ``id``, if recorded, must be ``index``."""
    for name in ("id", "seed"):
        if name in group.attrs:
            attribute = group.attrs.get_id(name)
            if attribute.shape != () or attribute.dtype.kind not in "iu":
                raise OneshotError(f"the {name} of {_name(group)} is not one integer")
    if "id" in group.attrs and int(group.attrs["id"]) != index:
        raise OneshotError(f"the id of {_name(group)} is {int(group.attrs['id'])}, not {index}")
    if "seed" not in group.attrs:
        return None
    seed = int(group.attrs["seed"])
    if not 0 <= seed < 2**32:
        raise OneshotError(f"the seed of {_name(group)}, {seed}, is outside 0..2**32-1")
    return seed
