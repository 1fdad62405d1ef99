"""What a policy is in ``oneshot``, and the policies every chapter can name.

A policy is any callable from a batch of observations, shape ``(N, obs_dim)``,
to a batch of actions: shape ``(N,)`` integers for a ``Discrete`` space,
``(N, act_dim)`` floats for a ``Box``.  Batching lets evaluation run 100
episodes side by side in one vector environment (chapter 1).

``oneshot.lab.methods.load_policy`` turns the names the command line accepts
(``random``, ``expert``, or a checkpoint file) into such a callable.
"""

from collections.abc import Callable

import numpy as np

from oneshot.envs import env_spaces

Policy = Callable[[np.ndarray], np.ndarray]


class RandomPolicy:
    """Uniformly random actions, from its own seeded numpy random number generator."""

    def __init__(self, env_id: str, seed: int = 0):
        self.spaces = env_spaces(env_id)
        self.rng = np.random.default_rng(seed)

    def __call__(self, observations: np.ndarray) -> np.ndarray:
        n = len(observations)
        if self.spaces.discrete:
            return self.rng.integers(0, self.spaces.act_dim, size=n)
        low, high = self.spaces.action_low, self.spaces.action_high
        assert low is not None and high is not None  # a Box action space has both bounds
        return self.rng.uniform(low, high, size=(n, self.spaces.act_dim)).astype(np.float32)
