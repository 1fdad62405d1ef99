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
import zipfile
import zlib
from collections.abc import Container, Iterator
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from oneshot.envs import EnvSpaces, env_spaces, make_env
from oneshot.errors import OneshotError
from oneshot.evaluate import evaluation_starts
from oneshot.files import atomic_path
from oneshot.policies import Policy

FORMAT_VERSION = 1
_KEYS = {"format_version", "env_id", "seed", "observations", "actions", "rewards", "provenance"}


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
        (``oneshot.sweeps``)."""
        digest = hashlib.sha256()
        for array in (self.observations, self.actions, self.rewards):
            digest.update(np.ascontiguousarray(array).tobytes())
        return digest.hexdigest()

    def save(self, path: str | Path) -> None:
        """Write the demonstration to ``path`` (``.npz``), atomically."""
        with atomic_path(path) as tmp, open(tmp, "wb") as f:
            np.savez(
                f,
                format_version=np.int64(FORMAT_VERSION),
                env_id=np.str_(self.env_id),
                seed=np.int64(self.seed),
                observations=self.observations,
                actions=self.actions,
                rewards=self.rewards,
                provenance=np.str_(json.dumps(self.provenance, sort_keys=True)),
            )

    @classmethod
    def load(cls, path: str | Path, env_id: str | None = None) -> "Demonstration":
        """Read and validate a demonstration; if ``env_id`` is given it must match."""
        path = Path(path)
        if path.is_dir():
            raise OneshotError(f"demonstration {path} is a folder, not a .npz file")
        if not path.is_file():
            raise OneshotError(f"demonstration file {path} does not exist")
        try:
            archive = np.load(path, allow_pickle=False)
            if not isinstance(archive, np.lib.npyio.NpzFile):
                raise OneshotError(f"{path}: a single array, not a demonstration archive")
            with archive:
                keys = set(archive.files)
                if missing := sorted(_KEYS - keys):
                    raise OneshotError(f"{path}: not a demonstration, missing key {missing[0]!r}")
                if extra := sorted(keys - _KEYS):
                    raise OneshotError(f"{path}: unexpected key {extra[0]!r}")
                arrays = {key: archive[key] for key in _KEYS}
        except OneshotError:
            raise
        except (OSError, ValueError, EOFError, zipfile.BadZipFile, zlib.error) as error:
            raise OneshotError(f"{path}: unreadable demonstration file ({error})") from None
        for key in ("format_version", "env_id", "seed", "provenance"):
            if arrays[key].shape != ():
                raise OneshotError(f"{path}: {key!r} must be a single value")
        for key, kind in (("format_version", "i"), ("seed", "i"), ("env_id", "U"),
                          ("provenance", "U")):
            if arrays[key].dtype.kind != kind:
                wanted = "an integer" if kind == "i" else "a string"
                raise OneshotError(f"{path}: {key!r} must be {wanted}, got {arrays[key].dtype}")
        if int(arrays["format_version"]) != FORMAT_VERSION:
            raise OneshotError(f"{path}: format version {arrays['format_version']} is unknown")
        stored_env = str(arrays["env_id"])
        if env_id is not None and stored_env != env_id:
            raise OneshotError(f"{path}: demonstration is for {stored_env}, not {env_id}")
        try:
            provenance = json.loads(str(arrays["provenance"]))
        except json.JSONDecodeError:
            raise OneshotError(f"{path}: provenance is not valid JSON") from None
        try:
            return cls(
                env_id=stored_env,
                observations=arrays["observations"],
                actions=arrays["actions"],
                rewards=arrays["rewards"],
                seed=int(arrays["seed"]),
                provenance=provenance,
            )
        except OneshotError as error:
            raise OneshotError(f"{path}: {error}") from None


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
    if obs.dtype != np.float32 or obs.ndim != 2 or obs.shape[1] != spaces.obs_dim:
        raise OneshotError(
            f"observations must be float32 of shape (T, {spaces.obs_dim}) for {spaces.env_id}, "
            f"got {obs.dtype} {obs.shape}"
        )
    length = len(obs)
    if not 1 <= length <= spaces.max_episode_steps:
        raise OneshotError(
            f"length {length} is outside 1..{spaces.max_episode_steps}, "
            f"the horizon of {spaces.env_id}"
        )
    if spaces.discrete:
        if act.dtype != np.int64 or act.shape != (length,):
            raise OneshotError(
                f"actions must be int64 of shape ({length},), got {act.dtype} {act.shape}"
            )
        if act.min() < 0 or act.max() >= spaces.act_dim:
            raise OneshotError(f"actions must lie in 0..{spaces.act_dim - 1} for {spaces.env_id}")
    else:
        shape = (length, spaces.act_dim)
        if act.dtype != np.float32 or act.shape != shape:
            raise OneshotError(
                f"actions must be float32 of shape {shape}, got {act.dtype} {act.shape}"
            )
    if rew.dtype != np.float64 or rew.shape != (length,):
        raise OneshotError(
            f"rewards must be float64 of shape ({length},), got {rew.dtype} {rew.shape}"
        )
    for name, array in arrays.items():
        if not np.all(np.isfinite(array)):
            raise OneshotError(f"{name} contain NaN or infinite values")
    if not spaces.discrete:
        tolerance = 1e-6
        low, high = spaces.action_low - tolerance, spaces.action_high + tolerance
        if np.any(act < low) or np.any(act > high):
            raise OneshotError(f"actions lie outside the action bounds of {spaces.env_id}")


def play_episode(
    env: gym.Env, policy: Policy, seed: int, render: Container[int] = ()
) -> Iterator[tuple[np.ndarray, np.ndarray, float, np.ndarray | None]]:
    """Yield (s_t, a_t, r_t, frame of s_t) for one episode from ``reset(seed=seed)``.

    The episode ends when the environment terminates it (CartPole's pole
    falls) or truncates it at the time limit T.  The frame is None unless t
    is in ``render`` (the env must then be made with ``render_mode="rgb_array"``).
    """
    obs, _ = env.reset(seed=seed)
    done, t = False, 0
    while not done:
        frame = env.render() if t in render else None
        action = np.asarray(policy(obs[None].astype(np.float32)))[0]
        next_obs, reward, terminated, truncated, _ = env.step(action)
        yield obs, action, float(reward), frame
        obs, done, t = next_obs, terminated or truncated, t + 1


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
