"""The paper's model: a GAN that imitates one demonstration (chapters 3 and 4).

A generator G(s) -> a and a discriminator D(s, a), each a feed-forward network
with 2 hidden layers of 32 units trained by Adam at learning rate 3e-4, play
the game of the paper's eq. (2),

    L(G, D) = E[log D(s, a_D)] + E[log(1 - D(s, G(s)))],                   (eq. 4.1)

over the states s of ONE expert episode, fed as sub-demonstrations tau_k
(``oneshot.windows``) in a fresh random order on every pass.  No reward is
read and the environment is never stepped during training.

Sign convention.  The paper writes max_G min_D L.  Read literally, the inner
problem is unbounded: D -> 0 on expert pairs sends log D to minus infinity.
The well-posed game is the usual one, D maximises L and G minimises it, so
D(s, a) is the probability that (s, a) is the expert's.  The generator's loss
is either that minimax term itself, which saturates (vanishing gradient) when D
confidently rejects G's actions, or the non-saturating form of Goodfellow et
al., which is what is used in practice:

    saturating:      minimise  E[log(1 - D(s, G(s)))]                       (eq. 4.2)
    non-saturating:  minimise -E[log D(s, G(s))]                            (eq. 4.3)

Actions.  A ``Box`` action is G's output squashed by tanh into the bounds.  A
``Discrete`` action enters D one-hot.  For G's action there are three choices:
its softmax probabilities (which gives D a shortcut: expert inputs are exactly
one-hot, G's never are), a straight-through one-hot (the argmax in the forward
pass, the softmax's gradient in the backward pass), or a hard Gumbel-softmax
sample.  The trained policy is deterministic: the squashed output, or the argmax.

Work is counted in iterations = state-action samples processed by one update
(one discriminator step and one generator step on the same batch), so 10^7
iterations is a definite budget.  K seeds train together (``oneshot.stacked``).
"""

import itertools
import time
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F
from tqdm.auto import tqdm

from oneshot.checkpoints import load_weights, read_checkpoint, save_checkpoint
from oneshot.demos import Demonstration
from oneshot.envs import EnvSpaces, env_spaces, seed_everything
from oneshot.errors import OneshotError
from oneshot.nets import mlp
from oneshot.stacked import StackedAdam, StackedMLP, stack_seeds
from oneshot.windows import random_passes, window_indices

GENERATOR_LOSSES = ("non-saturating", "saturating")
DISCRETE_INPUTS = ("straight-through", "gumbel", "softmax")
ORDERS = ("random", "sequential")


@dataclass(frozen=True)
class GANConfig:
    """Every setting of one imitation run; the defaults are chapter 4's study."""

    env_id: str
    samples: int = 10_000_000
    """Iterations: state-action samples processed by updates, per seed."""
    window: int = 50
    """m, the length of a sub-demonstration tau_k."""
    windows_per_update: int = 8
    """Sub-demonstrations in one update's batch (batch = window * windows_per_update)."""
    learning_rate: float = 3e-4
    """Adam's learning rate, for G and D (the paper's 0.0003)."""
    hidden: tuple[int, ...] = (32, 32)
    """Hidden layers of G and D (the paper's 2 x 32)."""
    generator_loss: str = "non-saturating"
    """'non-saturating' (eq. 4.3) or 'saturating' (eq. 4.2)."""
    discrete_input: str = "gumbel"
    """How G's discrete action enters D: 'straight-through', 'gumbel' or 'softmax'."""
    order: str = "random"
    """Window order: 'random' (a fresh permutation every pass, the paper's) or
    'sequential' (k = 0, 1, 2, ... over and over, chapter 3's counter-example)."""
    records: int = 100
    """Points of the loss curves over the run."""

    def __post_init__(self) -> None:
        if self.generator_loss not in GENERATOR_LOSSES:
            raise OneshotError(f"generator_loss must be one of {GENERATOR_LOSSES}")
        if self.discrete_input not in DISCRETE_INPUTS:
            raise OneshotError(f"discrete_input must be one of {DISCRETE_INPUTS}")
        if self.order not in ORDERS:
            raise OneshotError(f"order must be one of {ORDERS}")
        for name in ("samples", "window", "windows_per_update", "records"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise OneshotError(f"{name} must be a positive integer, got {value!r}")
        if not self.learning_rate > 0:
            raise OneshotError(f"learning_rate must be positive, got {self.learning_rate}")

    @property
    def batch_size(self) -> int:
        return self.window * self.windows_per_update


# --- what the networks see -------------------------------------------------------


@dataclass(frozen=True)
class DemoTensors:
    """A demonstration prepared for training: standardised states, D's expert actions."""

    states: torch.Tensor
    """(T, obs_dim), standardised by the demonstration's own mean and std."""
    expert_actions: torch.Tensor
    """(T, action features): one-hot for Discrete, scaled to [-1, 1] for Box."""
    state_mean: torch.Tensor
    state_std: torch.Tensor


Demonstrations = Demonstration | Sequence[Demonstration]
"""One demonstration, the paper's setting, or several (a demonstration and its mirror image)."""


def as_list(demos: Demonstrations) -> list[Demonstration]:
    return [demos] if isinstance(demos, Demonstration) else list(demos)


def prepare(demos: Demonstrations) -> DemoTensors:
    """Standardise the states (the networks' inputs) and encode the expert's actions.

    Several demonstrations are laid end to end, in order; windows never
    cross from one to the next (:class:`WindowBatches`).
    """
    demos = as_list(demos)
    spaces = env_spaces(demos[0].env_id)
    states = torch.as_tensor(np.concatenate([demo.observations for demo in demos]))
    raw_actions = torch.as_tensor(np.concatenate([demo.actions for demo in demos]))
    mean, std = states.mean(0), states.std(0, unbiased=False) + 1e-6
    if spaces.discrete:
        actions = F.one_hot(raw_actions, spaces.act_dim).float()
    else:
        actions = to_unit(raw_actions, spaces)
    return DemoTensors((states - mean) / std, actions, mean, std)


def to_unit(actions: torch.Tensor, spaces: EnvSpaces) -> torch.Tensor:
    """Box actions mapped from [low, high] to [-1, 1], the scale D sees."""
    low, high = torch.as_tensor(spaces.action_low), torch.as_tensor(spaces.action_high)
    return 2 * (actions - low) / (high - low) - 1


def generated_actions(raw: torch.Tensor, spaces: EnvSpaces, discrete_input: str,
                      generators: list[torch.Generator]) -> torch.Tensor:
    """G's output as D's action input, differentiable in G's weights.

    Box: tanh, i.e. the action squashed into the bounds and expressed on D's
    [-1, 1] scale.  Discrete: see the module docstring.
    """
    if not spaces.discrete:
        return torch.tanh(raw)
    logits = raw
    if discrete_input == "gumbel":
        noise = torch.stack([
            torch.rand(raw.shape[1:], generator=g) for g in generators
        ]).clamp_min(1e-10)
        logits = raw - torch.log(-torch.log(noise))
    probabilities = torch.softmax(logits, dim=-1)
    if discrete_input == "softmax":
        return probabilities
    hard = F.one_hot(probabilities.argmax(-1), spaces.act_dim).to(raw.dtype)
    return probabilities + (hard - probabilities).detach()


# --- the objective ---------------------------------------------------------------


def discriminator_loss(expert_logits: torch.Tensor, generated_logits: torch.Tensor,
                       weights: torch.Tensor | None = None) -> torch.Tensor:
    """-L(G, D) of eq. 4.1 per seed: D maximises log D(expert) + log(1 - D(generated)).

    With D = sigmoid(logit): -log D = softplus(-logit), -log(1 - D) = softplus(logit).
    Logits in, shape (K, B, 1); out, shape (K,): each seed's own mean loss.
    """
    return batch_mean(F.softplus(-expert_logits) + F.softplus(generated_logits), weights)


def generator_loss(generated_logits: torch.Tensor, kind: str,
                   weights: torch.Tensor | None = None) -> torch.Tensor:
    """G's loss per seed, eq. 4.3 (non-saturating) or eq. 4.2 (saturating)."""
    if kind == "saturating":
        return batch_mean(-F.softplus(generated_logits), weights)
    return batch_mean(F.softplus(-generated_logits), weights)


def batch_mean(values: torch.Tensor, weights: torch.Tensor | None) -> torch.Tensor:
    """Mean over each seed's batch, (K, B, 1) -> (K,), skipping padding (weight 0)."""
    if weights is None:
        return values.mean(dim=(1, 2))
    return (values * weights).sum(dim=(1, 2)) / weights.sum()


# --- training --------------------------------------------------------------------


@dataclass
class GANResult:
    """K trained generators (one per seed), their loss curves and the cost."""

    config: GANConfig
    seeds: list[int]
    generator: StackedMLP
    discriminator: StackedMLP
    data: DemoTensors
    curves: list[dict] = field(default_factory=list)
    """Per record: samples so far and, per seed, mean D and G losses and D's outputs."""
    snapshots: list[dict] = field(default_factory=list)
    samples: int = 0
    seconds: float = 0.0

    def policy(self, k: int = 0, snapshot: int | None = None) -> "GeneratorPolicy":
        """The deterministic policy of the k-th seed, at the end or at a snapshot."""
        weights = (self.generator.export(k) if snapshot is None
                   else self.snapshots[snapshot]["generator"][k])
        return export_policy(weights, self.data, env_spaces(self.config.env_id),
                             self.config.hidden)


def check_demo(config: GANConfig, demos: Demonstrations) -> None:
    """A clear error unless every demonstration is of the config's env and holds a window."""
    demos = as_list(demos)
    if not demos:
        raise OneshotError("no demonstration to learn from")
    for demo in demos:
        if demo.env_id != config.env_id:
            raise OneshotError(f"the demonstration is for {demo.env_id}, not {config.env_id}")
        if config.window > len(demo):
            raise OneshotError(
                f"window m={config.window} is longer than the demonstration (T={len(demo)})")


ALIGN = 16
"""Per-seed batches are padded to a multiple of this many samples (see WindowBatches)."""


def padded_batch_sizes(config: GANConfig) -> list[int]:
    """Every per-seed batch size the run will see, after padding: full batches and the last."""
    sizes = {config.batch_size if config.samples >= config.batch_size else config.samples,
             config.samples % config.batch_size or config.batch_size}
    return sorted(size + -size % ALIGN for size in sizes)


class WindowBatches:
    """Per seed, batches of sub-demonstrations in a fresh random order every pass.

    (Or, with ``order='sequential'``, in the episode's own order, cyclically.)

    Each batch is padded with weight-0 copies of its first pair to a multiple of
    16 samples.  Vectorised CPU kernels finish a tensor's last few elements
    with scalar code that rounds slightly differently; with every seed's slice a
    multiple of the vector width, slice k of a K-seed batch meets exactly the
    same kernels as a run of seed k alone.
    """

    def __init__(self, lengths: list[int], config: GANConfig, seeds: list[int]):
        offsets = np.cumsum([0, *lengths[:-1]])
        self.index = torch.as_tensor(np.concatenate([
            window_indices(length, config.window) + offset
            for length, offset in zip(lengths, offsets, strict=True)]))
        self.per_update = config.windows_per_update
        count = len(self.index)
        if config.order == "sequential":
            self.streams = [itertools.cycle(range(count)) for _ in seeds]
        else:
            self.streams = [random_passes(count, np.random.default_rng(s)) for s in seeds]

    def next(self, size: int) -> tuple[torch.Tensor, torch.Tensor | None]:
        """Timestep indices (K, padded size) of the next ``size`` pairs, and their weights.

        The weights are None when no pair is padding (every full batch of the defaults).
        """
        starts = [list(itertools.islice(stream, self.per_update)) for stream in self.streams]
        index = self.index[torch.as_tensor(starts)].reshape(len(starts), -1)[:, :size]
        padding = -size % ALIGN
        if not padding:
            return index, None
        weights = torch.ones(1, size + padding, 1)
        weights[:, size:] = 0.0
        return torch.cat([index, index[:, :1].expand(-1, padding)], dim=1), weights


def train(config: GANConfig, demo: Demonstrations, seeds: list[int] | tuple[int, ...] = (0,),
          progress: bool = False, snapshots: int = 0) -> GANResult:
    """Train one generator and discriminator per seed on ``demo``, all K at once.

    ``snapshots`` > 0 keeps that many copies of the networks over training
    (for chapter 4's animation of D).  Deterministic per seed, and slice k
    equals a run with ``seeds=[seeds[k]]``.
    """
    check_demo(config, demo)
    spaces = env_spaces(config.env_id)
    seeds = list(seeds)
    seed_everything(seeds[0])  # fixes the thread count: results must not depend on it
    data = prepare(demo)
    g_sizes = (spaces.obs_dim, *config.hidden, spaces.act_dim)
    d_sizes = (spaces.obs_dim + data.expert_actions.shape[1], *config.hidden, 1)
    # G and D are stacked separately: a copy of the last seed, where this machine
    # needs one (oneshot.stacked), is added only to the network that needs it
    batch_sizes = padded_batch_sizes(config)
    g_shapes = [(g_sizes, batch) for batch in batch_sizes]
    d_shapes = [(d_sizes, b) for batch in batch_sizes for b in (batch, 2 * batch)]
    stacked = stack_seeds(seeds, g_shapes + d_shapes)
    g_count = len(stack_seeds(seeds, g_shapes))
    torch_generators = [torch.Generator().manual_seed(s) for s in stacked]
    generator = StackedMLP(list(g_sizes), torch_generators[:g_count])
    discriminator = StackedMLP(list(d_sizes), torch_generators)
    g_optimizer = StackedAdam(generator, config.learning_rate)
    d_optimizer = StackedAdam(discriminator, config.learning_rate)
    batches = WindowBatches([len(d) for d in as_list(demo)], config, stacked)
    result = GANResult(config, seeds, generator, discriminator, data)
    expert_pairs = torch.cat([data.states, data.expert_actions], -1)

    record_every = max(1, config.samples // config.records)
    snapshot_every = config.samples // snapshots if snapshots else 0
    totals = torch.zeros(4, len(stacked))
    count, next_record, next_snapshot = 0, record_every, 0
    bar = tqdm(total=config.samples, desc=f"GAN {config.env_id}", unit="sample",
               disable=not progress)
    start = time.perf_counter()
    while result.samples < config.samples:
        if snapshot_every and result.samples >= next_snapshot:
            result.snapshots.append(_snapshot(result))
            next_snapshot += snapshot_every
        size = min(config.batch_size, config.samples - result.samples)
        index, weights = batches.next(size)
        states = data.states[index]
        # G's actions, computed once: detached for D's step, attached for G's own
        # (G has not changed in between, so they are the same actions)
        fake = generated_actions(generator(states[:g_count]), spaces, config.discrete_input,
                                 torch_generators[:g_count])
        if g_count < len(stacked):  # D's extra copy sees the last seed's actions, no gradient
            fake = torch.cat([fake, fake[-1:].detach()])

        # the discriminator's step: expert pairs against G's pairs, on the same
        # states, in one forward pass over both halves
        pairs = torch.cat([expert_pairs[index], torch.cat([states, fake.detach()], -1)], dim=1)
        expert_logits, fake_logits = discriminator(pairs).split(index.shape[1], dim=1)
        d_loss = discriminator_loss(expert_logits, fake_logits, weights)
        d_optimizer.zero_grad()
        d_loss.sum().backward()
        d_optimizer.step()

        # the generator's step, through the updated discriminator, which is frozen
        # for it: the gradient reaches G's actions, D's weights take none
        g_logits = discriminator(torch.cat([states, fake], -1), frozen=True)
        g_loss = generator_loss(g_logits, config.generator_loss, weights)
        g_optimizer.zero_grad()
        g_loss.sum().backward()
        g_optimizer.step()

        with torch.no_grad():
            totals += torch.stack([d_loss, g_loss,
                                   batch_mean(torch.sigmoid(expert_logits), weights),
                                   batch_mean(torch.sigmoid(fake_logits), weights)])
        count += 1
        result.samples += size
        bar.update(size)
        if result.samples >= next_record or result.samples == config.samples:
            means = (totals[:, : len(seeds)] / count).tolist()
            result.curves.append({
                "samples": result.samples, "d_loss": means[0], "g_loss": means[1],
                "d_expert": means[2], "d_generated": means[3],
            })
            totals.zero_()
            count, next_record = 0, next_record + record_every
    bar.close()
    result.seconds = time.perf_counter() - start
    if snapshots:
        result.snapshots.append(_snapshot(result))
    return result


def _snapshot(result: GANResult) -> dict:
    return {
        "samples": result.samples,
        "generator": [result.generator.export(k) for k in range(len(result.seeds))],
        "discriminator": [result.discriminator.export(k) for k in range(len(result.seeds))],
    }


def default_config(env_id: str, **overrides) -> GANConfig:
    """The study's defaults for ``env_id``, with ``overrides`` applied."""
    env_spaces(env_id)
    return replace(GANConfig(env_id), **overrides)


def discriminator_output(weights: dict[str, torch.Tensor], data: DemoTensors, env_id: str,
                         observations: np.ndarray, actions: np.ndarray) -> np.ndarray:
    """D(s, a), the probability that (s, a) is the expert's, for raw states and actions.

    ``weights`` is one exported discriminator (a snapshot, or
    ``result.discriminator.export(k)``); states are standardised and actions
    encoded exactly as in training (chapter 4's heatmap of D).
    """
    spaces = env_spaces(env_id)
    states = (torch.as_tensor(observations, dtype=torch.float32) - data.state_mean) / data.state_std
    if spaces.discrete:
        encoded = F.one_hot(torch.as_tensor(actions, dtype=torch.long), spaces.act_dim).float()
    else:
        encoded = to_unit(torch.as_tensor(actions, dtype=torch.float32), spaces)
    network = mlp([spaces.obs_dim + encoded.shape[-1], *_hidden_sizes(weights), 1])
    network.load_state_dict(weights)
    with torch.inference_mode():
        return torch.sigmoid(network(torch.cat([states, encoded], -1)))[..., 0].numpy()


def _hidden_sizes(weights: dict[str, torch.Tensor]) -> list[int]:
    return [weights[f"{2 * i}.weight"].shape[0] for i in range(len(weights) // 2 - 1)]


# --- the learned policy ----------------------------------------------------------


class Generator(torch.nn.Module):
    """One trained G with its input standardisation: raw outputs from raw states."""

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
        return (low + (np.tanh(raw.numpy()) + 1) / 2 * (high - low)).astype(np.float32)


def export_policy(weights: dict[str, torch.Tensor], data: DemoTensors, spaces: EnvSpaces,
                  hidden: tuple[int, ...]) -> GeneratorPolicy:
    """One exported generator (``StackedMLP.export(k)`` or a snapshot's) as a standalone policy."""
    generator = Generator(spaces, hidden)
    generator.net.load_state_dict(weights)
    generator.state_mean.copy_(data.state_mean)
    generator.state_std.copy_(data.state_std)
    return GeneratorPolicy(spaces, generator)


def save_policy(policy: GeneratorPolicy, path: str | Path, method: str, config: dict,
                provenance: dict) -> None:
    """Write one generator as a checkpoint of kind 'generator' (method 'gan' or 'bc')."""
    record = {**config, "method": method, "hidden": list(policy.generator.hidden)}
    save_checkpoint(path, "generator", policy.spaces.env_id, record,
                    policy.generator.state_dict(), provenance)


def load_policy(path: str | Path, env_id: str | None = None) -> GeneratorPolicy:
    """Rebuild a saved generator policy (GAN or BC), checking the file first."""
    record = read_checkpoint(path, "generator", env_id)
    try:
        hidden = tuple(int(h) for h in record["config"]["hidden"])
    except (KeyError, TypeError, ValueError):
        raise OneshotError(f"{path}: generator settings lack valid hidden sizes") from None
    spaces = env_spaces(record["env_id"])
    generator = Generator(spaces, hidden)
    load_weights(generator, record["state_dict"], path)
    return GeneratorPolicy(spaces, generator, record["provenance"])
