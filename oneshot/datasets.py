"""Demonstrations as Minari datasets, the Farama standard for offline RL data (chapter 7).

A Minari dataset is a folder: ``data/metadata.json`` says which environment and
spaces it holds, ``data/main_data.hdf5`` holds one group of arrays per episode.
:func:`export_minari` writes a :class:`~oneshot.demos.Demonstration` in that
layout with Minari's own writer (``minari.create_dataset_from_buffers``), and
:func:`load_minari` reads a dataset, whoever wrote it, back into demonstrations,
checking the environment, the spaces and every episode before anything learns
from them.  Nothing is ever downloaded: a dataset is only a local folder.

Minari stores an episode of T steps with T + 1 observations (the last is where
the episode ended); a demonstration keeps the T states at which an action was
taken.
"""

import json
import os
import shutil
import tempfile
import warnings
from pathlib import Path

import gymnasium as gym
import numpy as np

from oneshot.demos import Demonstration
from oneshot.envs import EnvSpaces, env_spaces
from oneshot.errors import OneshotError

PREFIX = "minari:"
"""How a command line names a dataset folder where it would take a ``.npz`` file."""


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

    The dataset is built beside ``folder`` and renamed into place, so an
    interrupted export leaves nothing; an existing ``folder`` is never replaced.
    Returns the folder.
    """
    folder = Path(folder)
    if not demos:
        raise OneshotError("no demonstrations to export")
    env_id = demos[0].env_id
    if other := next((d.env_id for d in demos if d.env_id != env_id), None):
        raise OneshotError(f"demonstrations of {env_id} and {other} cannot share a dataset")
    check_new_folder(folder)
    folder.parent.mkdir(parents=True, exist_ok=True)
    minari, EpisodeBuffer = _minari()
    horizon = env_spaces(env_id).max_episode_steps
    buffers = [_episode_buffer(EpisodeBuffer, k, demo, horizon) for k, demo in enumerate(demos)]
    scratch = Path(tempfile.mkdtemp(dir=folder.parent, prefix=f".{folder.name}.", suffix=".tmp"))
    previous_root = os.environ.get("MINARI_DATASETS_PATH")
    os.environ["MINARI_DATASETS_PATH"] = str(scratch)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            minari.create_dataset_from_buffers(
                dataset_id(env_id), buffers, env=env_id, algorithm_name="TRPO expert (oneshot)",
                description=json.dumps([demo.provenance for demo in demos], sort_keys=True),
                data_format="hdf5")
        os.replace(scratch / dataset_id(env_id), folder)
    finally:
        if previous_root is None:
            os.environ.pop("MINARI_DATASETS_PATH", None)
        else:
            os.environ["MINARI_DATASETS_PATH"] = previous_root
        shutil.rmtree(scratch, ignore_errors=True)
    return folder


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
    """
    folder = Path(folder)
    data = folder / "data" if (folder / "data").is_dir() else folder
    if not (data / "metadata.json").is_file():
        raise OneshotError(f"{folder} is not a Minari dataset (no data/metadata.json)")
    spaces = env_spaces(env_id)
    minari, _ = _minari()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            dataset = minari.MinariDataset(data)
            _check_dataset(dataset, spaces)
            episodes = list(dataset.iterate_episodes())
            metadata = list(dataset.storage.get_episode_metadata(range(len(episodes))))
    except OneshotError as error:
        raise OneshotError(f"{folder}: {error}") from None
    except Exception as error:  # h5py, json and Minari's own checks raise many kinds
        first_line = (str(error).strip().splitlines() or [type(error).__name__])[0]
        raise OneshotError(f"{folder}: unreadable Minari dataset ({first_line})") from None
    demos = []
    for episode, meta in zip(episodes, metadata, strict=True):
        seed = meta.get("seed")
        try:
            demos.append(Demonstration(
                env_id=env_id,
                observations=np.asarray(episode.observations[:-1], dtype=np.float32),
                actions=np.asarray(episode.actions,
                                   dtype=np.int64 if spaces.discrete else np.float32),
                rewards=np.asarray(episode.rewards, dtype=np.float64),
                seed=int(seed) if seed is not None else 0,
                provenance={"minari_dataset": str(folder), "episode": int(episode.id),
                            "seed_recorded": seed is not None,
                            "dataset_id": dataset.spec.dataset_id},
            ))
        except (OneshotError, ValueError, TypeError) as error:
            raise OneshotError(f"{folder}: episode {episode.id}: {error}") from None
    return demos


def _check_dataset(dataset, spaces: EnvSpaces) -> None:
    recorded = dataset.spec.env_spec.id if dataset.spec.env_spec is not None else None
    if recorded is not None and recorded != spaces.env_id:
        raise OneshotError(f"the dataset is of {recorded}, not {spaces.env_id}")
    if dataset.total_episodes < 1:
        raise OneshotError("the dataset holds no episodes")
    obs, act = dataset.observation_space, dataset.action_space
    if not (isinstance(obs, gym.spaces.Box) and obs.shape == (spaces.obs_dim,)):
        raise OneshotError(f"its observation space {obs} is not {spaces.env_id}'s "
                           f"({spaces.obs_dim} numbers)")
    if spaces.discrete:
        matches = isinstance(act, gym.spaces.Discrete) and int(act.n) == spaces.act_dim
    else:
        matches = (isinstance(act, gym.spaces.Box) and act.shape == (spaces.act_dim,)
                   and np.allclose(act.low, spaces.action_low)
                   and np.allclose(act.high, spaces.action_high))
    if not matches:
        raise OneshotError(f"its action space {act} is not {spaces.env_id}'s")
