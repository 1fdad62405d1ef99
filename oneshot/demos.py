"""The single expert demonstration D = {(s_t, a_t)} (chapter 1).

A :class:`Demonstration` is one episode of an expert, stored as arrays: the
state s_t the expert saw, the action a_t it took, and the reward r_t the
environment paid for it (kept for reporting the expert's return; no imitation
method in this book reads it).  It carries its environment id, the seed of the
episode and a provenance record saying how it was made.

On disk it is a ``.npz`` read with ``allow_pickle=False``, so a file can hold
only plain arrays and can never run code.  :meth:`Demonstration.load` checks
every key, shape, dtype and value against the environment's spaces before
anything uses them, and says in one sentence what is wrong.
"""

import hashlib
import json
import math
import zipfile
import zlib
from collections.abc import Callable, Container, Iterable, Iterator
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any, cast

import gymnasium as gym
import numpy as np

from oneshot.envs import EnvSpaces, env_spaces, make_env
from oneshot.errors import OneshotError
from oneshot.evaluate import evaluation_starts
from oneshot.policies import Policy
from oneshot.storage.reading import open_archive, open_regular, parse_json
from oneshot.storage.writing import atomic_path

FORMAT_VERSION = 1
_KEYS = {"format_version", "env_id", "seed", "observations", "actions", "rewards", "provenance"}
_NPY_MAGIC = b"\x93NUMPY"

MAX_BYTES = 2**24
"""The largest demonstration file read, 16 MiB: ten times a 1,000-step episode of a
348-dimensional Humanoid, and the shipped ones are under 70 KB."""
MAX_ENV_ID = 256
"""The longest environment id, in characters."""
MAX_PROVENANCE = 2**20
"""The longest provenance, in characters of JSON: the shipped ones hold under 1,000."""


@dataclass(frozen=True, eq=False)
class Demonstration:
    """One expert episode of T state-action pairs; validated on construction."""

    env_id: str
    observations: np.ndarray
    """States s_t, shape (T, obs_dim), float32."""
    actions: np.ndarray
    """Actions a_t: shape (T,) int64 for Discrete, (T, act_dim) float32 for Box."""
    rewards: np.ndarray
    """Rewards r_t, shape (T,), float64."""
    seed: int
    """The ``reset`` seed that fixed the episode's start state."""
    provenance: dict[str, Any] = field(default_factory=dict)
    """How the demonstration was made: the policy, the command, the date."""

    def __post_init__(self) -> None:
        _validate(self, env_spaces(self.env_id))

    def __len__(self) -> int:
        return len(self.observations)

    @property
    def total_return(self) -> float:
        """The expert's cumulative reward over the episode."""
        return float(self.rewards.sum())

    def digest(self) -> str:
        """SHA-256 of the arrays: what a unit of work's key knows of its data
        (``oneshot.lab.sweeps``)."""
        digest = hashlib.sha256()
        for array in (self.observations, self.actions, self.rewards):
            digest.update(np.ascontiguousarray(array).tobytes())
        return digest.hexdigest()

    def save(self, path: str | Path) -> None:
        """Write the demonstration to ``path`` (``.npz``), atomically.

        A provenance longer than :meth:`load` reads is refused before anything is written.
        """
        provenance = json.dumps(self.provenance, sort_keys=True)
        if len(provenance) > MAX_PROVENANCE:
            raise OneshotError(f"provenance is {len(provenance)} characters of JSON, more than "
                               f"the {MAX_PROVENANCE} a demonstration file may hold")
        with atomic_path(path) as tmp, open(tmp, "wb") as f:
            np.savez(
                f,
                format_version=np.int64(FORMAT_VERSION),
                env_id=np.str_(self.env_id),
                seed=np.int64(self.seed),
                observations=self.observations,
                actions=self.actions,
                rewards=self.rewards,
                provenance=np.str_(provenance),
            )

    @classmethod
    def load(cls, path: str | Path, env_id: str | None = None) -> "Demonstration":
        """Read and validate a demonstration; if ``env_id`` is given it must match.

        Every array's shape and dtype is read from its header and checked
        before its data is read, so a small file that declares a huge array
        is refused before any memory is spent on it.
        """
        path = Path(path)
        with open_regular(path, "demonstration", MAX_BYTES) as file:
            if file.read(len(_NPY_MAGIC)) == _NPY_MAGIC:
                raise OneshotError(f"{path}: a single array, not a demonstration archive")
            file.seek(0)
            try:
                with open_archive(file, path, "demonstration") as archive:
                    return cls._from_archive(archive, path, env_id)
            except OneshotError:
                raise
            except (OSError, ValueError, EOFError, RuntimeError, NotImplementedError,
                    zipfile.BadZipFile, zlib.error) as error:
                raise OneshotError(f"{path}: unreadable demonstration file ({error})") from None

    @classmethod
    def _from_archive(cls, archive: zipfile.ZipFile, path: Path, env_id: str | None
                      ) -> "Demonstration":
        members: dict[str, zipfile.ZipInfo] = {}
        for info in archive.infolist():
            key = info.filename.removesuffix(".npy")
            if key in members:
                raise OneshotError(f"{path}: key {key!r} is stored twice")
            members[key] = info
        if missing := sorted(_KEYS - set(members)):
            raise OneshotError(f"{path}: not a demonstration, missing key {missing[0]!r}")
        if extra := sorted(set(members) - _KEYS):
            raise OneshotError(f"{path}: unexpected key {extra[0]!r}")
        headers = {key: _header(archive, members[key]) for key in sorted(_KEYS)}
        for key in ("format_version", "env_id", "seed", "provenance"):
            if headers[key].shape != ():
                raise OneshotError(f"{path}: {key!r} must be a single value")
        for key, kind in (("format_version", "i"), ("seed", "i"), ("env_id", "U"),
                          ("provenance", "U")):
            if headers[key].dtype.kind != kind:
                wanted = "an integer" if kind == "i" else "a string"
                raise OneshotError(f"{path}: {key!r} must be {wanted}, got {headers[key].dtype}")
        for key, most in (("env_id", MAX_ENV_ID), ("provenance", MAX_PROVENANCE)):
            if (length := headers[key].dtype.itemsize // 4) > most:
                raise OneshotError(f"{path}: {key!r} is {length} characters long, more than "
                                   f"the {most} it may be")
        scalars = {key: _data(archive, members[key], headers[key]) for key in
                   ("format_version", "env_id", "seed", "provenance")}
        if int(scalars["format_version"]) != FORMAT_VERSION:
            raise OneshotError(f"{path}: format version {scalars['format_version']} is unknown")
        stored_env = str(scalars["env_id"])
        if env_id is not None and stored_env != env_id:
            raise OneshotError(f"{path}: demonstration is for {stored_env}, not {env_id}")
        try:
            _check_layout({key: (headers[key].dtype, headers[key].shape)
                           for key in ("observations", "actions", "rewards")},
                          env_spaces(stored_env), declared=True)
            return cls(
                env_id=stored_env,
                observations=_data(archive, members["observations"], headers["observations"]),
                actions=_data(archive, members["actions"], headers["actions"]),
                rewards=_data(archive, members["rewards"], headers["rewards"]),
                seed=int(scalars["seed"]),
                provenance=parse_json(str(scalars["provenance"]), "provenance"),
            )
        except OneshotError as error:
            raise OneshotError(f"{path}: {error}") from None


@dataclass(frozen=True)
class _Header:
    """What a ``.npy`` member's header declares, and where its data starts."""

    name: str
    shape: tuple[int, ...]
    fortran_order: bool
    dtype: np.dtype
    offset: int


def _header(archive: zipfile.ZipFile, info: zipfile.ZipInfo) -> _Header:
    """What the ``.npy`` member ``info`` declares; only its header is read (and, if the
    member is compressed, decompressed)."""
    with archive.open(info) as stream:
        version = np.lib.format.read_magic(stream)
        if version == (1, 0):
            shape, fortran_order, dtype = np.lib.format.read_array_header_1_0(stream)
        elif version == (2, 0):
            shape, fortran_order, dtype = np.lib.format.read_array_header_2_0(stream)
        else:
            raise ValueError(f"{info.filename} is in .npy format {version}, not 1.0 or 2.0")
        offset = stream.tell()
    if dtype.hasobject:
        raise ValueError(f"{info.filename} holds Python objects, which are never loaded")
    return _Header(info.filename, shape, fortran_order, dtype, offset)


def _data(archive: zipfile.ZipFile, info: zipfile.ZipInfo, header: _Header) -> np.ndarray:
    """The array of a header already checked to be of bounded size: exactly the bytes it
    declares, read to the member's end so that its checksum is verified."""
    size = math.prod(header.shape) * header.dtype.itemsize
    with archive.open(info) as stream:
        stream.seek(header.offset)
        data = stream.read(size)
        if len(data) != size or stream.read(1):
            raise ValueError(f"{header.name} does not hold the {size} bytes its header declares")
    array = np.frombuffer(bytearray(data), dtype=header.dtype)
    return array.reshape(header.shape, order="F" if header.fortran_order else "C")


def _check_layout(layout: dict[str, tuple[np.dtype, tuple[int, ...]]], spaces: EnvSpaces,
                  declared: bool = False) -> None:
    """The dtype and shape of each of the three arrays, and the length within the horizon:
    checked on the arrays, and before they are read, on what their headers declare
    (``declared``)."""
    (obs_dtype, obs_shape), (act_dtype, act_shape), (rew_dtype, rew_shape) = (
        layout[name] for name in ("observations", "actions", "rewards"))
    if obs_dtype != np.float32 or len(obs_shape) != 2 or obs_shape[1] != spaces.obs_dim:
        raise OneshotError(
            f"observations must be float32 of shape (T, {spaces.obs_dim}) for {spaces.env_id}, "
            f"got {obs_dtype} {obs_shape}"
        )
    length = obs_shape[0]
    if declared and length > spaces.max_episode_steps:
        raise OneshotError(f"observations.npy declares {length} rows, more than "
                           f"{spaces.max_episode_steps}, the horizon of {spaces.env_id}")
    if not 1 <= length <= spaces.max_episode_steps:
        raise OneshotError(
            f"length {length} is outside 1..{spaces.max_episode_steps}, "
            f"the horizon of {spaces.env_id}"
        )
    if spaces.discrete:
        if act_dtype != np.int64 or act_shape != (length,):
            raise OneshotError(
                f"actions must be int64 of shape ({length},), got {act_dtype} {act_shape}"
            )
    else:
        shape = (length, spaces.act_dim)
        if act_dtype != np.float32 or act_shape != shape:
            raise OneshotError(
                f"actions must be float32 of shape {shape}, got {act_dtype} {act_shape}"
            )
    if rew_dtype != np.float64 or rew_shape != (length,):
        raise OneshotError(
            f"rewards must be float64 of shape ({length},), got {rew_dtype} {rew_shape}"
        )


def _validate(demo: Demonstration, spaces: EnvSpaces) -> None:
    if type(demo.seed) is not int or not 0 <= demo.seed < 2**32:
        raise OneshotError(f"seed must be an integer in 0..2**32-1, got {demo.seed!r}")
    if not isinstance(demo.provenance, dict):
        raise OneshotError(
            f"provenance must be a JSON object, got {type(demo.provenance).__name__}")
    obs, act, rew = demo.observations, demo.actions, demo.rewards
    arrays = {"observations": obs, "actions": act, "rewards": rew}
    for name, array in arrays.items():
        if not isinstance(array, np.ndarray):
            raise OneshotError(f"{name} must be a numpy array, got {type(array).__name__}")
    _check_layout({name: (array.dtype, array.shape) for name, array in arrays.items()}, spaces)
    if spaces.discrete and (act.min() < 0 or act.max() >= spaces.act_dim):
        raise OneshotError(f"actions must lie in 0..{spaces.act_dim - 1} for {spaces.env_id}")
    for name, array in arrays.items():
        if not np.all(np.isfinite(array)):
            raise OneshotError(f"{name} contain NaN or infinite values")
    # The learners standardise the states by their mean and standard deviation in float32
    # (oneshot.imitation.prepare); where the squares of a coordinate sum past float32's
    # range, those overflow (the mean of 3e38s is infinite) and training learns from NaN.
    squares = np.square(obs, dtype=np.float64).sum(axis=0)
    if np.any(squares > _FLOAT32_MAX):
        coordinate = int(np.argmax(squares))
        raise OneshotError(f"observations are too large: the squares of coordinate {coordinate} "
                           f"sum to {squares[coordinate]:.3g}, past float32's {_FLOAT32_MAX:.3g}, "
                           "so their mean and spread cannot be computed")
    if not spaces.discrete:
        tolerance = 1e-6
        assert spaces.action_low is not None and spaces.action_high is not None  # a Box's bounds
        low, high = spaces.action_low - tolerance, spaces.action_high + tolerance
        if np.any(act < low) or np.any(act > high):
            raise OneshotError(f"actions lie outside the action bounds of {spaces.env_id}")


_FLOAT32_MAX = float(np.finfo(np.float32).max)


def play_episode(
    env: gym.Env, policy: Policy, seed: int, render: Container[int] = (),
    at_end: Callable[[np.ndarray, bool], object] | None = None,
) -> Iterator[tuple[np.ndarray, np.ndarray, float, np.ndarray | None]]:
    """Yield (s_t, a_t, r_t, frame of s_t) for one episode from a reset.

    The episode starts at ``reset(seed=seed)`` and ends when the
    environment terminates it (CartPole's pole falls) or truncates it at
    the time limit T.  The frame is None unless t is in ``render`` (the
    env must then be made with ``render_mode="rgb_array"``).  ``at_end``,
    if given, is then called with s_T and whether the episode was
    terminated, while ``env`` is still in s_T (chapter 7 asks it why it
    ended).
    """
    obs, _ = env.reset(seed=seed)
    done, t = False, 0
    while not done:
        # gymnasium types render() for every mode; in rgb_array mode it
        # is one frame
        frame = cast(np.ndarray, env.render()) if t in render else None
        action = np.asarray(policy(obs[None].astype(np.float32)))[0]
        next_obs, reward, terminated, truncated, _ = env.step(action)
        yield obs, action, float(reward), frame
        obs, done, t = next_obs, terminated or truncated, t + 1
    if at_end is not None:
        at_end(obs, terminated)


def visited_states(env_id: str, policy: Policy, seeds: Iterable[int]) -> np.ndarray:
    """The states ``policy`` visits in one episode from each of ``seeds``, stacked.

    Where a policy goes, on any episodes, the test episodes included: nothing learns
    from these states, unlike a demonstration's.
    """
    env = make_env(env_id)
    states = [state for seed in seeds for state, _, _, _ in play_episode(env, policy, seed)]
    env.close()
    return np.asarray(states, dtype=np.float32)


def record_demonstration(
    env_id: str, policy: Policy, seed: int, provenance: dict[str, Any] | None = None
) -> Demonstration:
    """Record one episode of ``policy`` on ``env_id`` as a demonstration.

    The same policy and seed give the same demonstration.  A demonstration is what
    the imitators train on, so it is never recorded from a test or validation start.
    """
    if any(seed in starts for starts in evaluation_starts()):
        raise OneshotError(f"reset seed {seed} starts a test or validation episode; record "
                           "the demonstration from another seed")
    spaces = env_spaces(env_id)
    env = make_env(env_id, seed=seed)
    observations, actions, rewards, _ = zip(*play_episode(env, policy, seed), strict=True)
    env.close()
    record = {"created": datetime.now(UTC).isoformat(timespec="seconds"), **(provenance or {})}
    return Demonstration(
        env_id=env_id,
        observations=np.asarray(observations, dtype=np.float32),
        actions=np.asarray(actions, dtype=np.int64 if spaces.discrete else np.float32),
        rewards=np.asarray(rewards, dtype=np.float64),
        seed=seed,
        provenance=record,
    )
