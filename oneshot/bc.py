"""Behavioural cloning: the paper's generator, trained by supervised learning (chapter 5).

BC {Pomerleau 1991} fits G(s) to the expert's actions directly: cross-entropy
on the logits for a ``Discrete`` space, squared error of the squashed action
(on the [-1, 1] scale) for a ``Box``.  It uses the very same network as the
GAN's generator, the same windows in the same random order, the same Adam
and the same budget in iterations, so the one thing that differs is the
objective: a known target instead of a discriminator's opinion.  It is the
obvious baseline for a model that, like the paper's GAN, only ever sees the
demonstration's states.
"""

import time
from dataclasses import dataclass, field

import torch
from tqdm.auto import tqdm

from oneshot.envs import env_spaces, seed_everything
from oneshot.gan import (
    Demonstrations,
    DemoTensors,
    GANConfig,
    GeneratorPolicy,
    WindowBatches,
    as_list,
    batch_mean,
    check_demo,
    export_policy,
    padded_batch_sizes,
    prepare,
)
from oneshot.stacked import StackedMLP, stack_seeds


@dataclass
class BCResult:
    """K cloned generators (one per seed), their loss curves and the cost."""

    config: GANConfig
    seeds: list[int]
    generator: StackedMLP
    data: DemoTensors
    curves: list[dict] = field(default_factory=list)
    samples: int = 0
    seconds: float = 0.0

    def policy(self, k: int = 0) -> GeneratorPolicy:
        return export_policy(self.generator.export(k), self.data, env_spaces(self.config.env_id),
                             self.config.hidden)


def supervised_loss(raw: torch.Tensor, expert: torch.Tensor, discrete: bool,
                    weights: torch.Tensor | None = None) -> torch.Tensor:
    """Per seed: cross-entropy against the expert's one-hot action, or squared error."""
    if discrete:
        per_sample = -(expert * torch.log_softmax(raw, -1)).sum(-1, keepdim=True)
    else:
        per_sample = ((torch.tanh(raw) - expert) ** 2).sum(-1, keepdim=True)
    return batch_mean(per_sample, weights)


def train(config: GANConfig, demo: Demonstrations, seeds: list[int] | tuple[int, ...] = (0,),
          progress: bool = False) -> BCResult:
    """Clone ``demo`` with one generator per seed, all K at once; GAN-only settings are unused."""
    check_demo(config, demo)
    spaces = env_spaces(config.env_id)
    seeds = list(seeds)
    seed_everything(seeds[0])  # fixes the thread count: results must not depend on it
    sizes = (spaces.obs_dim, *config.hidden, spaces.act_dim)
    stacked = stack_seeds(seeds, [(sizes, batch) for batch in padded_batch_sizes(config)])
    torch_generators = [torch.Generator().manual_seed(s) for s in stacked]
    data = prepare(demo)
    generator = StackedMLP(list(sizes), torch_generators)
    optimizer = torch.optim.Adam(generator.parameters(), lr=config.learning_rate)
    batches = WindowBatches([len(d) for d in as_list(demo)], config, stacked)
    result = BCResult(config, seeds, generator, data)
    record_every = max(1, config.samples // config.records)
    next_record, total, count = record_every, torch.zeros(len(stacked)), 0
    bar = tqdm(total=config.samples, desc=f"BC {config.env_id}", unit="sample",
               disable=not progress)
    start = time.perf_counter()
    while result.samples < config.samples:
        size = min(config.batch_size, config.samples - result.samples)
        index, weights = batches.next(size)
        loss = supervised_loss(generator(data.states[index]), data.expert_actions[index],
                               spaces.discrete, weights)
        optimizer.zero_grad()
        loss.sum().backward()
        optimizer.step()
        total += loss.detach()
        count += 1
        result.samples += size
        bar.update(size)
        if result.samples >= next_record or result.samples == config.samples:
            result.curves.append({"samples": result.samples,
                                  "loss": (total[: len(seeds)] / count).tolist()})
            total.zero_()
            count, next_record = 0, next_record + record_every
    bar.close()
    result.seconds = time.perf_counter() - start
    return result
