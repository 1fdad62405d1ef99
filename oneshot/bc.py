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
:func:`train` is K seeds at once, fast (``oneshot.batched``, ``oneshot.compiled``).
"""

import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import partial

import torch
from tqdm.auto import tqdm

from oneshot.batched import Stack, adam, backward, forward, tanh
from oneshot.compiled import COMPILE_FROM, Update
from oneshot.envs import EnvSpaces, env_spaces, seed_everything
from oneshot.imitation import (
    Curves,
    Demonstrations,
    DemoTensors,
    GeneratorPolicy,
    ImitationConfig,
    WindowBatches,
    check_demonstrations,
    export_policy,
    initial_generator,
    prepare,
    with_settings,
)


@dataclass(frozen=True)
class BCConfig(ImitationConfig):
    """Every setting of one BC run: exactly the GAN's shared ones, with no D to configure."""


def default_config(env_id: str, **overrides) -> BCConfig:
    """The GAN study's shared defaults for ``env_id``, with ``overrides`` applied."""
    env_spaces(env_id)
    return with_settings(BCConfig(env_id), overrides)


@dataclass
class BCResult:
    """K cloned generators (one per seed), their loss curves and the cost."""

    config: BCConfig
    seeds: list[int]
    generators: list[dict[str, torch.Tensor]]
    """Per seed, G's weights as the ``state_dict`` of ``oneshot.nets.mlp``."""
    data: DemoTensors
    curves: list[dict] = field(default_factory=list)
    samples: int = 0
    seconds: float = 0.0
    """Wall time of training, compilation included."""
    compile_seconds: float = 0.0
    """Of which compiling the update (``oneshot.compiled``); 0 when run eagerly."""

    def policy(self, k: int = 0) -> GeneratorPolicy:
        return export_policy(self.generators[k], self.data, self.config)


def supervised_loss(raw: torch.Tensor, expert: torch.Tensor, discrete: bool) -> torch.Tensor:
    """Cross-entropy against the expert's one-hot action, or squared error of the action.

    Over a batch of shape (B, features) a number; over (K, B, features), one per seed.
    """
    if discrete:
        per_sample = -(expert * torch.log_softmax(raw, -1)).sum(-1)
    else:
        per_sample = ((torch.tanh(raw) - expert) ** 2).sum(-1)
    return per_sample.mean(-1)


def train_plain(config: BCConfig, demos: Demonstrations, seed: int = 0) -> BCResult:
    """Clone ``demos`` with one generator, written plainly (chapter 5)."""
    check_demonstrations(demos, config.env_id, config.window)
    spaces = env_spaces(config.env_id)
    seed_everything(seed)
    data = prepare(demos)
    G = initial_generator(config, seed)  # the GAN's initial G for this seed
    optimizer = torch.optim.Adam(G.parameters(), lr=config.learning_rate)
    batches = WindowBatches(config, demos, seed)
    curves, samples, start = Curves(config), 0, time.perf_counter()
    while samples < config.samples:
        t = batches.next(config.samples - samples)
        loss = supervised_loss(G(data.states[t]), data.expert_actions[t], spaces.discrete)
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        samples += len(t)
        curves.add(samples, loss=loss)
    return BCResult(config, [seed], [G.state_dict()], data, curves.records, samples,
                    time.perf_counter() - start)


def train(config: BCConfig, demos: Demonstrations, seeds: Sequence[int] = (0,),
          progress: bool = False, compile: bool | None = None, threads: int = 1) -> BCResult:
    """:func:`train_plain` for K seeds at once, fast; seed k as ``train_plain`` would run it.

    The update is :func:`fast_update`; ``compile`` and ``threads`` as for
    ``oneshot.gan.train``.
    """
    check_demonstrations(demos, config.env_id, config.window)
    spaces = env_spaces(config.env_id)
    seeds = list(seeds)
    seed_everything(seeds[0], threads)  # a fixed thread count: the same numbers on one machine
    data = prepare(demos)
    stack = Stack((spaces.obs_dim, *config.hidden, spaces.act_dim))
    g = stack.stack([initial_generator(config, seed) for seed in seeds])
    moments = torch.zeros(2, *g.shape)
    update = Update(partial(fast_update, config, spaces, stack, data),
                    config.samples >= COMPILE_FROM if compile is None else compile)
    batches = [WindowBatches(config, demos, seed) for seed in seeds]
    curves, totals, samples = Curves(config), torch.zeros(len(seeds)), 0
    updates, pending = 0, 0  # updates so far; and since the last record
    bar = tqdm(total=config.samples, desc=f"BC {config.env_id}", unit="sample",
               unit_scale=True, disable=not progress)
    start = time.perf_counter()
    while samples < config.samples:
        size = min(config.batch_size, config.samples - samples)
        t = torch.stack([b.next(size) for b in batches])
        step = torch.tensor(updates + 1, dtype=torch.float64)
        g, moments, totals = update(g, moments, step, totals, t)
        samples += size
        updates, pending = updates + 1, pending + 1
        if curves.due(samples):
            curves.record(samples, loss=totals / pending)
            totals, pending = torch.zeros_like(totals), 0
        bar.update(size)
    bar.close()
    return BCResult(config, seeds, stack.state_dicts(g), data, curves.records, samples,
                    time.perf_counter() - start, update.compile_seconds)


def fast_update(config: BCConfig, spaces: EnvSpaces, stack: Stack, data: DemoTensors,
                g: torch.Tensor, moments: torch.Tensor, step: torch.Tensor,
                totals: torch.Tensor, t: torch.Tensor) -> tuple[torch.Tensor, ...]:
    """One update of :func:`train_plain` for K seeds, the gradient by hand (appendix).

    d/d raw of the cross-entropy is softmax(raw) - a_expert; of the squared
    error, 2 (tanh(raw) - a_expert)(1 - tanh(raw)^2); both over B.  Returns
    the new weights and moments, and ``totals`` plus this update's losses (K,).
    """
    s, expert = data.states[t], data.expert_actions[t]
    G = stack.layers(g)
    outputs = forward(G, s)
    raw = outputs[-1]
    if spaces.discrete:
        loss = -(expert * torch.log_softmax(raw, -1)).sum(-1).mean(-1)
        grad_raw = torch.softmax(raw, -1) * expert.sum(-1, keepdim=True) - expert
    else:
        actions = tanh(raw)
        loss = ((actions - expert) ** 2).sum(-1).mean(-1)
        grad_raw = 2 * (actions - expert) * (1 - actions ** 2)
    grad, _ = backward(G, outputs, grad_raw / t.shape[1])
    g, moments = adam(g, grad, moments, step, config.learning_rate)
    return g, moments, totals + loss
