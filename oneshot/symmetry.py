"""Symmetry augmentation: more demonstrations from the one we have (chapter 6).

A symmetry of an environment is a map g of states and actions, taken
together, under which the dynamics commute: stepping g(s) with g(a) lands on
g(s') whenever stepping s with a lands on s'.  The mirror image of an expert
episode is then an episode the dynamics allow, and for a symmetric task an
expert could have produced it, so it can be added to the training data at no
cost.  Both of the paper's tasks are left-right symmetric:

- Pendulum-v1: the angle and the angular velocity negated, and the torque.
  In observation terms (cos theta, sin theta, theta dot): cos stays, sin and
  theta dot flip.
- CartPole-v1: cart position, cart velocity, pole angle and pole velocity
  negated, and the push to the other side (action 0 <-> 1).

``tests/test_symmetry.py`` checks each map against the simulator, and
:func:`transition_error` lets chapter 6 check a mirrored episode step by step.
"""

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from oneshot.demos import Demonstration
from oneshot.envs import make_env
from oneshot.errors import OneshotError


@dataclass(frozen=True)
class Symmetry:
    """A map of observations and actions that the environment's dynamics commute with."""

    name: str
    observation: Callable[[np.ndarray], np.ndarray]
    """Batched: (N, obs_dim) -> (N, obs_dim)."""
    action: Callable[[np.ndarray], np.ndarray]
    """Batched: (N,) or (N, act_dim) -> the same shape and dtype."""


MIRRORS = {
    "Pendulum-v1": Symmetry(
        "pendulum mirror",
        observation=lambda obs: obs * np.array([1, -1, -1], dtype=obs.dtype),
        action=lambda act: -act,
    ),
    "CartPole-v1": Symmetry(
        "cart-pole mirror",
        observation=lambda obs: -obs,
        action=lambda act: 1 - act,
    ),
}


def mirror(env_id: str) -> Symmetry:
    """The built-in left-right mirror of ``env_id``."""
    if env_id not in MIRRORS:
        raise OneshotError(f"no built-in symmetry for {env_id} (known: {', '.join(MIRRORS)})")
    return MIRRORS[env_id]


def transformed(demo: Demonstration, symmetry: Symmetry) -> Demonstration:
    """The image of ``demo`` under ``symmetry``: the same rewards, every pair mapped."""
    return Demonstration(
        env_id=demo.env_id,
        observations=symmetry.observation(demo.observations).astype(demo.observations.dtype),
        actions=symmetry.action(demo.actions).astype(demo.actions.dtype),
        rewards=demo.rewards.copy(),
        seed=demo.seed,
        provenance={**demo.provenance, "transformed_by": symmetry.name},
    )


def augment(demos: list[Demonstration], symmetry: Symmetry) -> list[Demonstration]:
    """``demos`` followed by their images: twice the episodes, each kept whole."""
    return [*demos, *(transformed(demo, symmetry) for demo in demos)]


SIMULATOR_STATE = {
    "Pendulum-v1": lambda obs: np.array([np.arctan2(obs[1], obs[0]), obs[2]]),
    "CartPole-v1": lambda obs: np.asarray(obs, dtype=np.float64),
}
"""The simulator's internal state from an observation: the angle from (cos, sin) for Pendulum."""


def transition_error(demo: Demonstration) -> float:
    """The largest gap between ``demo``'s next observations and the simulator's.

    Every step restarts the simulator at s_t and applies a_t, so the check is
    one step deep: a whole-episode replay would let the chaotic upright
    balance amplify the float32 rounding of the stored observations.  Near 0
    means every transition of ``demo`` is one the dynamics allow, which holds
    for a recorded episode and for its image under a true symmetry.
    """
    if demo.env_id not in SIMULATOR_STATE:
        raise OneshotError(f"no simulator state map for {demo.env_id}")
    env = make_env(demo.env_id, seed=0)
    env.reset(seed=0)
    worst = 0.0
    for t in range(len(demo) - 1):
        # classic control keeps its simulator state in .state, which gymnasium.Env does not declare
        state = SIMULATOR_STATE[demo.env_id](demo.observations[t])
        env.unwrapped.state = state  # type: ignore[attr-defined]
        next_observation = env.step(demo.actions[t])[0]
        worst = max(worst, float(np.max(np.abs(next_observation - demo.observations[t + 1]))))
    env.close()
    return worst
