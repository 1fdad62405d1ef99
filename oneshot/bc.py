"""Behavioural cloning: the paper's generator, trained by supervised learning (chapter 5).

BC {Pomerleau 1991} fits G(s) to the expert's actions directly: cross-entropy
on the logits for a ``Discrete`` space, squared error of the squashed action
(on the [-1, 1] scale) for a ``Box``.  It uses the very same network as the
GAN's generator, from the same initial weights, the same windows in the same
random order, the same Adam and the same budget in iterations, so the one
thing that differs is the objective: a known target instead of a
discriminator's opinion.  It is the obvious baseline for a model that, like
the paper's GAN, only ever sees the demonstration's states.

As for the GAN, :func:`train_plain` is one seed written plainly and
:func:`train` is K seeds at once, batched (``oneshot.batched``).
"""

import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from itertools import islice

import torch
from tqdm.auto import tqdm

from oneshot.batched import BatchedMLP
from oneshot.envs import env_spaces, seed_everything
from oneshot.gan import (
    Curves,
    Demonstrations,
    DemoTensors,
    GANConfig,
    GeneratorPolicy,
    check_demo,
    demo_windows,
    export_policy,
    initial_networks,
    prepare,
)
from oneshot.windows import window_order


@dataclass
class BCResult:
    """K cloned generators (one per seed), their loss curves and the cost."""

    config: GANConfig
    seeds: list[int]
    generators: list[dict[str, torch.Tensor]]
    """Per seed, G's weights as the ``state_dict`` of ``oneshot.nets.mlp``."""
    data: DemoTensors
    curves: list[dict] = field(default_factory=list)
    samples: int = 0
    seconds: float = 0.0

    def policy(self, k: int = 0) -> GeneratorPolicy:
        return export_policy(self.generators[k], self.data, env_spaces(self.config.env_id),
                             self.config.hidden)


def supervised_loss(raw: torch.Tensor, expert: torch.Tensor, discrete: bool) -> torch.Tensor:
    """Cross-entropy against the expert's one-hot action, or squared error of the action.

    Over a batch of shape (B, features) a number; over (K, B, features), one per seed.
    """
    if discrete:
        per_sample = -(expert * torch.log_softmax(raw, -1)).sum(-1)
    else:
        per_sample = ((torch.tanh(raw) - expert) ** 2).sum(-1)
    return per_sample.mean(-1)


def train_plain(config: GANConfig, demos: Demonstrations, seed: int = 0) -> BCResult:
    """Clone ``demos`` with one generator, written plainly; GAN-only settings are unused."""
    check_demo(config, demos)
    spaces = env_spaces(config.env_id)
    seed_everything(seed)
    data = prepare(demos)
    G, _ = initial_networks(config, data, seed)  # the GAN's G for this seed; D is not used
    optimizer = torch.optim.Adam(G.parameters(), lr=config.learning_rate)
    windows = demo_windows(config, demos)
    order = window_order(len(windows), config.order, seed)
    curves, samples, start = Curves(config), 0, time.perf_counter()
    while samples < config.samples:
        t = windows[list(islice(order, config.windows_per_update))].flatten()
        t = t[: config.samples - samples]
        loss = supervised_loss(G(data.states[t]), data.expert_actions[t], spaces.discrete)
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        samples += len(t)
        curves.add(samples, loss=loss)
    return BCResult(config, [seed], [G.state_dict()], data, curves.records, samples,
                    time.perf_counter() - start)


def train(config: GANConfig, demos: Demonstrations, seeds: Sequence[int] = (0,),
          progress: bool = False) -> BCResult:
    """:func:`train_plain` for K seeds at once, batched; seed k as ``train_plain`` would run it."""
    check_demo(config, demos)
    spaces = env_spaces(config.env_id)
    seeds = list(seeds)
    seed_everything(seeds[0])  # fixes the thread count: results must not depend on it
    data = prepare(demos)
    G = BatchedMLP([initial_networks(config, data, seed)[0] for seed in seeds])
    optimizer = torch.optim.Adam(G.parameters(), lr=config.learning_rate, fused=True)
    windows = demo_windows(config, demos)
    orders = [window_order(len(windows), config.order, seed) for seed in seeds]
    curves, samples = Curves(config), 0
    bar = tqdm(total=config.samples, desc=f"BC {config.env_id}", unit="sample",
               disable=not progress)
    start = time.perf_counter()
    while samples < config.samples:
        size = min(config.batch_size, config.samples - samples)
        t = torch.stack([windows[list(islice(order, config.windows_per_update))].flatten()[:size]
                         for order in orders])
        loss = supervised_loss(G(data.states[t]), data.expert_actions[t], spaces.discrete)
        optimizer.zero_grad()
        loss.sum().backward()  # each seed's weights get the gradient of its own loss
        optimizer.step()
        samples += size
        curves.add(samples, loss=loss)
        bar.update(size)
    bar.close()
    return BCResult(config, seeds, G.state_dicts(), data, curves.records, samples,
                    time.perf_counter() - start)
