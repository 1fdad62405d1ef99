"""What a policy is in ``oneshot``, and the policies every chapter can name.

A policy is any callable from a batch of observations, shape ``(N, obs_dim)``,
to a batch of actions: shape ``(N,)`` integers for a ``Discrete`` space,
``(N, act_dim)`` floats for a ``Box``.  Batching lets evaluation run 100
episodes side by side in one vector environment (chapter 1).

:func:`load_policy` turns the names the command line accepts (``random``,
``expert``, or a checkpoint file) into such a callable.
"""

from collections.abc import Callable
from pathlib import Path

import numpy as np

from oneshot.envs import env_spaces
from oneshot.errors import OneshotError

Policy = Callable[[np.ndarray], np.ndarray]


class RandomPolicy:
    """Uniformly random actions, from its own seeded generator."""

    def __init__(self, env_id: str, seed: int = 0):
        self.spaces = env_spaces(env_id)
        self.rng = np.random.default_rng(seed)

    def __call__(self, observations: np.ndarray) -> np.ndarray:
        n = len(observations)
        if self.spaces.discrete:
            return self.rng.integers(0, self.spaces.act_dim, size=n)
        low, high = self.spaces.action_low, self.spaces.action_high
        return self.rng.uniform(low, high, size=(n, self.spaces.act_dim)).astype(np.float32)


def load_policy(name: str, env_id: str, seed: int = 0) -> Policy:
    """The policy called ``name`` for ``env_id``.

    ``random`` is :class:`RandomPolicy`; ``expert`` is the shipped TRPO expert
    of ``env_id``; anything else is a checkpoint file written by one of the
    book's methods, checked before use.
    """
    from oneshot import gail, gan, shipped, trpo
    from oneshot.checkpoints import read_checkpoint

    if name == "random":
        return RandomPolicy(env_id, seed)
    if name == "expert":
        return trpo.load_expert(shipped.expert_dir(env_id) / "expert.pt", env_id)
    path = Path(name)
    if not path.is_file():
        raise OneshotError(f"policy {name!r} is neither 'random', 'expert' nor an existing file")
    loaders = {"trpo": trpo.load_expert, "generator": gan.load_policy, "gail": gail.load_policy}
    kind = read_checkpoint(path, env_id=env_id)["kind"]
    if kind not in loaders:
        raise OneshotError(f"{path}: unknown kind of policy {kind!r}")
    return loaders[kind](path, env_id)
