"""The trained generator G as a policy, and its checkpoint (chapters 4 and 5).

The GAN (``oneshot.gan``) and behavioural cloning (``oneshot.bc``) train the
same G(s) -> a on standardised states.  What a reader evaluates is G with that
standardisation built in (:class:`Generator`), acting deterministically: the
argmax of its logits, or its output squashed into the action bounds
(:class:`GeneratorPolicy`).  :func:`save_policies` and :func:`load_policy`
write and read it as a checked checkpoint (``oneshot.storage.checkpoints``).
"""

from collections.abc import Sequence
from dataclasses import asdict
from pathlib import Path

import numpy as np
import torch
from torch import nn

from oneshot.envs import EnvSpaces, env_spaces
from oneshot.errors import OneshotError
from oneshot.imitation import DemoTensors, ImitationConfig
from oneshot.nets import mlp
from oneshot.storage.checkpoints import (
    build_checked,
    positive_sizes,
    read_checkpoint,
    save_checkpoint,
)


class Generator(nn.Module):
    """One trained G with its input standardisation: raw outputs from raw states."""

    state_mean: torch.Tensor
    state_std: torch.Tensor

    def __init__(self, spaces: EnvSpaces, hidden: tuple[int, ...]):
        super().__init__()
        self.hidden = tuple(hidden)
        self.net = mlp([spaces.obs_dim, *hidden, spaces.act_dim])
        self.register_buffer("state_mean", torch.zeros(spaces.obs_dim))
        self.register_buffer("state_std", torch.ones(spaces.obs_dim))

    def forward(self, states: torch.Tensor) -> torch.Tensor:
        return self.net((states - self.state_mean) / self.state_std)


class GeneratorPolicy:
    """G as a deterministic batched numpy policy: the argmax, or the squashed output."""

    def __init__(self, spaces: EnvSpaces, generator: Generator, provenance: dict | None = None):
        self.spaces, self.generator = spaces, generator.eval()
        self.provenance = provenance or {}

    def __call__(self, observations: np.ndarray) -> np.ndarray:
        with torch.inference_mode():
            raw = self.generator(torch.as_tensor(observations))
        if self.spaces.discrete:
            return raw.argmax(-1).numpy()
        low, high = self.spaces.action_low, self.spaces.action_high
        assert low is not None and high is not None  # a Box action space has both bounds
        return (low + (np.tanh(raw.numpy()) + 1) / 2 * (high - low)).astype(np.float32)


def export_policy(weights: dict[str, torch.Tensor], data: DemoTensors,
                  config: ImitationConfig) -> GeneratorPolicy:
    """One generator's weights (a result's ``generators[k]`` or a snapshot's) as a policy."""
    spaces = env_spaces(config.env_id)
    generator = Generator(spaces, config.hidden)
    generator.net.load_state_dict(weights)
    generator.state_mean.copy_(data.state_mean)
    generator.state_std.copy_(data.state_std)
    return GeneratorPolicy(spaces, generator)


def save_policies(result, method: str, paths: Sequence[str | Path], provenance: dict) -> None:
    """Write seed k of a GAN or BC result to ``paths[k]``, checkpoints of kind 'generator'.

    The checkpoint records ``method`` ('gan' or 'bc', '+mirror' if so), the
    run's settings, its seed and ``provenance``.
    """
    settings = {**asdict(result.config), "method": method}
    for k, (seed, path) in enumerate(zip(result.seeds, paths, strict=True)):
        policy = result.policy(k)
        save_checkpoint(path, "generator", result.config.env_id, settings,
                        policy.generator.state_dict(), {**provenance, "seed": seed})


def load_policy(path: str | Path, env_id: str | None = None) -> GeneratorPolicy:
    """Rebuild a saved generator policy (GAN or BC), checking the file first."""
    record = read_checkpoint(path, "generator", env_id)
    hidden = positive_sizes(record["config"].get("hidden"), path)
    spaces = env_spaces(record["env_id"])
    generator = build_checked(lambda: Generator(spaces, hidden), record["state_dict"], path)
    if not (generator.state_std > 0).all():
        raise OneshotError(f"{path}: state_std must be positive, or G's inputs are NaN")
    return GeneratorPolicy(spaces, generator, record["provenance"])
