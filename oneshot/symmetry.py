"""Symmetry augmentation: more demonstrations from the one we have (chapter 4's study).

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

``tests/test_symmetry.py`` checks each map against the simulator.
"""

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from oneshot.demos import Demonstration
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
