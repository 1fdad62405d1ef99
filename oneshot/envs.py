"""Environments and seeding (chapter 1, "Imitation as a Markov decision process").

The paper's MDP M = (S, A, P, T) (its eq. 1) is, in gymnasium terms, an
observation space S, an action space A, the environment's ``step`` as P and the
time limit as T.  Everything in ``oneshot`` is written for any environment whose
observation space is a flat ``Box`` and whose action space is a flat ``Box`` or
a ``Discrete``; :func:`env_spaces` checks that once and says which space it
cannot handle.  Pendulum-v1 and CartPole-v1 are the paper's two, but nothing
here knows their names.
"""

import os
import random
import warnings
from dataclasses import dataclass
from functools import cache

import gymnasium as gym
import numpy as np
import torch

from oneshot.errors import OneshotError, first_line
from oneshot.vector_envs import ARRAY_ENVS, ArrayVectorEnv

# pygame, which draws the classic-control frames, opens an audio device on
# import; on a headless machine that prints "XDG_RUNTIME_DIR is invalid" to
# stderr, which would end up in the book's cell outputs.  We never play sound.
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")
os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
# MuJoCo (chapter 7's Hopper) draws headless through EGL, with Mesa's software
# renderer where there is no GPU; its osmesa backend fails here, and glfw needs a screen.
os.environ.setdefault("MUJOCO_GL", "egl")


@dataclass(frozen=True)
class EnvSpaces:
    """What the networks need to know about an environment's spaces."""

    env_id: str
    obs_dim: int
    """Length of the observation vector."""
    discrete: bool
    """True for a ``Discrete`` action space, False for a ``Box``."""
    act_dim: int
    """Number of actions (``Discrete``) or length of the action vector (``Box``)."""
    action_low: np.ndarray | None
    """Lower bound of a ``Box`` action, None for ``Discrete``."""
    action_high: np.ndarray | None
    """Upper bound of a ``Box`` action, None for ``Discrete``."""
    max_episode_steps: int
    """The horizon T: the time limit after which an episode is truncated."""


def _make(env_id: str, **kwargs) -> gym.Env:
    if not isinstance(env_id, str) or not env_id:
        raise OneshotError(f"environment id must be a non-empty string, got {env_id!r}")
    try:
        with warnings.catch_warnings():  # a deprecated env would print its warning to stderr
            warnings.simplefilter("ignore")
            env = gym.make(env_id, **kwargs)
    except (gym.error.Error, ImportError, AttributeError, RuntimeError) as error:
        # a registered id whose entry point needs a package that is not installed
        # (jax, shimmy), a "module:Env" id whose module or class does not exist, or an
        # entry point whose import refuses the machine's settings (MuJoCo's, MUJOCO_GL=bogus)
        raise OneshotError(f"cannot make environment {env_id!r}: {first_line(error)}") from None
    space = env.observation_space
    if isinstance(space, gym.spaces.Box) and space.dtype != np.float32:
        # MuJoCo's observations are float64; the networks, the demonstrations and the
        # windows are all float32, so the environment hands out float32 from the start
        # (and gymnasium's warning that the bounds lose precision says only that).
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            env = gym.wrappers.DtypeObservation(env, np.float32)
    return env


def _describe(space: gym.Space) -> str:
    return f"{type(space).__name__} {space}"


@cache
def env_spaces(env_id: str) -> EnvSpaces:
    """Check that ``env_id`` has spaces ``oneshot`` supports and describe them.

    Raises :class:`~oneshot.errors.OneshotError` naming the space otherwise.
    """
    env = _make(env_id)
    try:
        obs_space, act_space = env.observation_space, env.action_space
        horizon = env.spec.max_episode_steps if env.spec else None
    finally:
        env.close()
    if not (isinstance(obs_space, gym.spaces.Box) and len(obs_space.shape) == 1):
        raise OneshotError(
            f"{env_id}: observation space {_describe(obs_space)} is not supported "
            "(oneshot needs a one-dimensional Box)"
        )
    if not horizon:
        raise OneshotError(f"{env_id}: has no time limit (max_episode_steps), so no horizon T")
    if isinstance(act_space, gym.spaces.Discrete) and int(act_space.start) == 0:
        return EnvSpaces(env_id, obs_space.shape[0], True, int(act_space.n), None, None, horizon)
    if isinstance(act_space, gym.spaces.Box) and len(act_space.shape) == 1:
        low, high = act_space.low.astype(np.float32), act_space.high.astype(np.float32)
        if not (np.all(np.isfinite(low)) and np.all(np.isfinite(high))):
            raise OneshotError(f"{env_id}: action space {_describe(act_space)} is unbounded")
        return EnvSpaces(env_id, obs_space.shape[0], False, act_space.shape[0], low, high, horizon)
    raise OneshotError(
        f"{env_id}: action space {_describe(act_space)} is not supported "
        "(oneshot needs a one-dimensional Box or a Discrete starting at 0)"
    )


def make_env(env_id: str, seed: int | None = None, render_mode: str | None = None) -> gym.Env:
    """Make one environment, its spaces checked and its action space seeded.

    The episode itself is seeded by ``env.reset(seed=...)``; ``seed`` here only
    seeds ``env.action_space.sample()``, so random actions repeat too.
    """
    env_spaces(env_id)
    env = _make(env_id, render_mode=render_mode)
    if seed is not None:
        env.action_space.seed(seed)
    return env


def make_vector_env(env_id: str, num_envs: int) -> gym.vector.SyncVectorEnv | ArrayVectorEnv:
    """Make ``num_envs`` copies of ``env_id`` stepped together in this process.

    Autoreset is SAME_STEP: the step that ends an episode already returns the
    next episode's first observation, and the last observation of the ended
    episode arrives in ``info["final_obs"]``.  Rollouts need that observation
    to bootstrap the value of a truncated episode (chapter 2).  Its episodes
    are seeded by ``reset(seed=[...])``; no method here samples its action space.

    CartPole-v1 and Pendulum-v1 are stepped as arrays (``oneshot.vector_envs``),
    which gives the same episodes as gymnasium's ``SyncVectorEnv`` many times
    faster; every other environment is a ``SyncVectorEnv`` of gymnasium's own.
    """
    if num_envs < 1:
        raise OneshotError(f"number of environments must be at least 1, got {num_envs}")
    spaces = env_spaces(env_id)
    if env_id in ARRAY_ENVS:
        return ARRAY_ENVS[env_id](num_envs, spaces.max_episode_steps)
    return gym.vector.SyncVectorEnv(
        [lambda: _make(env_id) for _ in range(num_envs)],
        autoreset_mode=gym.vector.AutoresetMode.SAME_STEP,
    )


def step_running(envs: gym.vector.SyncVectorEnv | ArrayVectorEnv, actions: np.ndarray,
                 running: np.ndarray, obs: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """One step of the copies of :func:`make_vector_env` that are still ``running``: the
    observations, rewards, terminations and truncations, those of a stopped copy being its
    last observation, 0 and False.

    For evaluation, which plays each copy's one episode and ignores what follows: a
    ``SyncVectorEnv`` would step every copy, so the slowest episode would cost as many
    simulator steps in every copy as in its own.  A copy's step is the very call
    ``SyncVectorEnv`` makes, so each episode is the same, provided the policy computes
    each row of ``actions`` from its own observation alone (every policy here does).
    Array environments step every copy at once at no extra cost, and do: there a
    stopped copy's values are its next episode's, which the caller ignores as well.
    """
    if isinstance(envs, ArrayVectorEnv):
        obs, reward, terminated, truncated, _ = envs.step(actions)
        return obs, reward, terminated, truncated
    obs = obs.copy()
    reward = np.zeros(len(running))
    terminated, truncated = np.zeros(len(running), bool), np.zeros(len(running), bool)
    for i in np.flatnonzero(running):
        obs[i], reward[i], terminated[i], truncated[i], _ = envs.envs[i].step(actions[i])
    return obs, reward, terminated, truncated


def seed_everything(seed: int, threads: int = 1) -> None:
    """Seed python, numpy and torch, and fix torch's thread count.

    The networks in this book are so small that one thread is the fastest,
    and a fixed count keeps floating-point reductions in the same order, so
    one seed gives the same numbers on the same machine.
    """
    random.seed(seed)
    np.random.seed(seed % 2**32)
    torch.manual_seed(seed)
    torch.set_num_threads(threads)
