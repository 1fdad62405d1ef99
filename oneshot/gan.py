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
iterations is a definite budget.

Two trainers run this one algorithm.  :func:`train_plain` is one seed written
the plain way, two ``nn.Sequential`` networks, ``torch.optim.Adam`` and
autograd: chapter 4's listing.  :func:`train` is K seeds at once, batched
(``oneshot.batched``), for the studies; the tests hold it to the plain one
within tolerances.
"""

import time
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from itertools import islice
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn
from tqdm.auto import tqdm

from oneshot.batched import BatchedMLP
from oneshot.checkpoints import load_weights, read_checkpoint, save_checkpoint
from oneshot.demos import Demonstration
from oneshot.envs import EnvSpaces, env_spaces, seed_everything
from oneshot.errors import OneshotError
from oneshot.nets import mlp
from oneshot.windows import ORDERS, demonstration_windows, window_order

GENERATOR_LOSSES = ("non-saturating", "saturating")
DISCRETE_INPUTS = ("straight-through", "gumbel", "softmax")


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
    cross from one to the next (``oneshot.windows.demonstration_windows``).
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
                      noise: torch.Generator | list[torch.Generator]) -> torch.Tensor:
    """G's output as D's action input, differentiable in G's weights.

    Box: tanh, i.e. the action squashed into the bounds and expressed on D's
    [-1, 1] scale.  Discrete: see the module docstring.  ``noise`` draws the
    Gumbel noise: one generator for one seed's (B, actions), or one per seed
    for K seeds' (K, B, actions).
    """
    if not spaces.discrete:
        return torch.tanh(raw)
    logits = raw
    if discrete_input == "gumbel":
        if isinstance(noise, torch.Generator):
            uniform = torch.rand(raw.shape, generator=noise)
        else:
            uniform = torch.stack([torch.rand(raw.shape[1:], generator=g) for g in noise])
        logits = raw - torch.log(-torch.log(uniform.clamp_min(1e-10)))
    probabilities = torch.softmax(logits, dim=-1)
    if discrete_input == "softmax":
        return probabilities
    hard = F.one_hot(probabilities.argmax(-1), spaces.act_dim).to(raw.dtype)
    return probabilities + (hard - probabilities).detach()


# --- the objective ---------------------------------------------------------------


def discriminator_loss(expert_logits: torch.Tensor, generated_logits: torch.Tensor
                       ) -> torch.Tensor:
    """-L(G, D) of eq. 4.1: D maximises log D(expert) + log(1 - D(generated)).

    With D = sigmoid(logit): -log D = softplus(-logit), -log(1 - D) = softplus(logit).
    Logits of shape (B, 1) give a number; (K, B, 1), each seed's own mean loss, (K,).
    """
    return (F.softplus(-expert_logits) + F.softplus(generated_logits)).mean(dim=(-2, -1))


def generator_loss(generated_logits: torch.Tensor, kind: str) -> torch.Tensor:
    """G's loss, eq. 4.3 (non-saturating) or eq. 4.2 (saturating); shapes as for D's."""
    if kind == "saturating":
        return -F.softplus(generated_logits).mean(dim=(-2, -1))
    return F.softplus(-generated_logits).mean(dim=(-2, -1))


# --- training --------------------------------------------------------------------


@dataclass
class GANResult:
    """K trained generators (one per seed), their discriminators, loss curves and the cost."""

    config: GANConfig
    seeds: list[int]
    generators: list[dict[str, torch.Tensor]]
    """Per seed, G's weights as the ``state_dict`` of ``oneshot.nets.mlp``."""
    discriminators: list[dict[str, torch.Tensor]]
    data: DemoTensors
    curves: list[dict] = field(default_factory=list)
    """Per record: samples so far and, per seed, mean D and G losses and D's outputs."""
    snapshots: list[dict] = field(default_factory=list)
    samples: int = 0
    seconds: float = 0.0

    def policy(self, k: int = 0, snapshot: int | None = None) -> "GeneratorPolicy":
        """The deterministic policy of the k-th seed, at the end or at a snapshot."""
        weights = (self.generators[k] if snapshot is None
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


def initial_networks(config: GANConfig, data: DemoTensors, seed: int
                     ) -> tuple[nn.Sequential, nn.Sequential]:
    """G and D as their seed makes them: ``torch.manual_seed(seed)``, then G, then D.

    Both trainers start from here, so seed k of :func:`train` starts from the
    weights :func:`train_plain` starts from; BC's generator (``oneshot.bc``) too.
    """
    spaces = env_spaces(config.env_id)
    torch.manual_seed(seed)
    generator = mlp([spaces.obs_dim, *config.hidden, spaces.act_dim])
    discriminator = mlp([spaces.obs_dim + data.expert_actions.shape[1], *config.hidden, 1])
    return generator, discriminator


def demo_windows(config: GANConfig, demos: Demonstrations) -> torch.Tensor:
    """The timesteps of every sub-demonstration tau_k, one row each (chapter 3)."""
    return torch.as_tensor(demonstration_windows([len(d) for d in as_list(demos)],
                                                 config.window))


class Curves:
    """Loss curves: means of per-update values over each stretch of ``samples / records``."""

    def __init__(self, config: GANConfig):
        self.every = max(1, config.samples // config.records)
        self.last, self.next = config.samples, self.every
        self.records: list[dict] = []
        self.totals: dict[str, torch.Tensor] = {}
        self.updates = 0

    def add(self, samples: int, **values: torch.Tensor) -> None:
        """One update's values, each a number or one per seed; a record when one is due."""
        for name, value in values.items():
            self.totals[name] = self.totals.get(name, 0) + value.detach().reshape(-1)
        self.updates += 1
        if samples >= self.next or samples == self.last:
            self.records.append({"samples": samples, **{
                name: (total / self.updates).tolist() for name, total in self.totals.items()}})
            self.totals, self.updates, self.next = {}, 0, self.next + self.every


def train_plain(config: GANConfig, demos: Demonstrations, seed: int = 0) -> GANResult:
    """The paper's GAN for one seed, written plainly: chapter 4's listing, eqs. 4.1 to 4.3.

    :func:`train` is the same algorithm for several seeds at once.
    """
    check_demo(config, demos)
    spaces = env_spaces(config.env_id)
    seed_everything(seed)
    data = prepare(demos)  # standardised states, and the expert's actions as D sees them
    G, D = initial_networks(config, data, seed)
    g_optimizer = torch.optim.Adam(G.parameters(), lr=config.learning_rate)
    d_optimizer = torch.optim.Adam(D.parameters(), lr=config.learning_rate)
    windows = demo_windows(config, demos)  # row k: the timesteps of tau_k
    order = window_order(len(windows), config.order, seed)  # a fresh random order each pass
    noise = torch.Generator().manual_seed(seed)  # Gumbel noise, for a discrete action
    curves, samples, start = Curves(config), 0, time.perf_counter()
    while samples < config.samples:
        t = windows[list(islice(order, config.windows_per_update))].flatten()
        t = t[: config.samples - samples]  # the last batch may be cut short
        s, a_expert = data.states[t], data.expert_actions[t]
        a_generated = generated_actions(G(s), spaces, config.discrete_input, noise)

        # D's step: ascend L(G, D) of eq. 4.1, the expert's pairs towards 1, G's towards 0
        expert_logits = D(torch.cat([s, a_expert], -1))
        generated_logits = D(torch.cat([s, a_generated.detach()], -1))
        d_loss = discriminator_loss(expert_logits, generated_logits)
        d_optimizer.zero_grad()
        d_loss.backward()
        d_optimizer.step()

        # G's step, through the updated D: descend eq. 4.3 (or 4.2, the saturating form)
        g_loss = generator_loss(D(torch.cat([s, a_generated], -1)), config.generator_loss)
        g_optimizer.zero_grad()
        g_loss.backward()  # D's weights get gradients too; its next step zeroes them
        g_optimizer.step()

        samples += len(t)
        curves.add(samples, d_loss=d_loss, g_loss=g_loss,
                   d_expert=torch.sigmoid(expert_logits).mean(),
                   d_generated=torch.sigmoid(generated_logits).mean())
    return GANResult(config, [seed], [G.state_dict()], [D.state_dict()], data, curves.records,
                     samples=samples, seconds=time.perf_counter() - start)


def train(config: GANConfig, demos: Demonstrations, seeds: Sequence[int] = (0,),
          progress: bool = False, snapshots: int = 0) -> GANResult:
    """:func:`train_plain`'s algorithm for K seeds at once, batched (chapter 4, "What a run costs").

    Seed k starts from the weights, and reads the windows and the noise, that
    ``train_plain(config, demos, seeds[k])`` would.  ``snapshots`` > 0 keeps
    that many copies of the networks along training (chapter 4's animation
    of D).  Deterministic per seed on one machine.
    """
    check_demo(config, demos)
    spaces = env_spaces(config.env_id)
    seeds = list(seeds)
    seed_everything(seeds[0])  # fixes the thread count: results must not depend on it
    data = prepare(demos)
    networks = [initial_networks(config, data, seed) for seed in seeds]
    G = BatchedMLP([g for g, _ in networks])
    D = BatchedMLP([d for _, d in networks])
    # fused: Adam's arithmetic in one kernel per tensor, not a dozen; a fifth of an update
    g_optimizer = torch.optim.Adam(G.parameters(), lr=config.learning_rate, fused=True)
    d_optimizer = torch.optim.Adam(D.parameters(), lr=config.learning_rate, fused=True)
    windows = demo_windows(config, demos)
    orders = [window_order(len(windows), config.order, seed) for seed in seeds]
    noise = [torch.Generator().manual_seed(seed) for seed in seeds]
    result = GANResult(config, seeds, [], [], data)
    curves = Curves(config)
    snapshot_every = config.samples // snapshots if snapshots else 0
    next_snapshot = 0
    bar = tqdm(total=config.samples, desc=f"GAN {config.env_id}", unit="sample",
               disable=not progress)
    start = time.perf_counter()
    while result.samples < config.samples:
        if snapshot_every and result.samples >= next_snapshot:
            result.snapshots.append(_snapshot(result.samples, G, D))
            next_snapshot += snapshot_every
        size = min(config.batch_size, config.samples - result.samples)
        t = torch.stack([windows[list(islice(order, config.windows_per_update))].flatten()[:size]
                         for order in orders])  # (K, B): each seed's own windows
        s, a_expert = data.states[t], data.expert_actions[t]
        a_generated = generated_actions(G(s), spaces, config.discrete_input, noise)

        # D's step, on the expert's pairs and G's in one batched pass; summing the K
        # seeds' losses gives each seed's weights the gradient of its own loss
        pairs = torch.cat([torch.cat([s, a_expert], -1),
                           torch.cat([s, a_generated.detach()], -1)], dim=1)
        expert_logits, generated_logits = D(pairs).split(size, dim=1)
        d_loss = discriminator_loss(expert_logits, generated_logits)
        d_optimizer.zero_grad()
        d_loss.sum().backward()
        d_optimizer.step()

        # G's step through the updated D, frozen: no gradient for D's weights
        g_logits = D(torch.cat([s, a_generated], -1), frozen=True)
        g_loss = generator_loss(g_logits, config.generator_loss)
        g_optimizer.zero_grad()
        g_loss.sum().backward()
        g_optimizer.step()

        result.samples += size
        curves.add(result.samples, d_loss=d_loss, g_loss=g_loss,
                   d_expert=torch.sigmoid(expert_logits).mean(dim=(1, 2)),
                   d_generated=torch.sigmoid(generated_logits).mean(dim=(1, 2)))
        bar.update(size)
    bar.close()
    result.seconds = time.perf_counter() - start
    if snapshots:
        result.snapshots.append(_snapshot(result.samples, G, D))
    result.generators, result.discriminators = G.state_dicts(), D.state_dicts()
    result.curves = curves.records
    return result


def _snapshot(samples: int, G: BatchedMLP, D: BatchedMLP) -> dict:
    return {"samples": samples, "generator": G.state_dicts(), "discriminator": D.state_dicts()}


def default_config(env_id: str, **overrides) -> GANConfig:
    """The study's defaults for ``env_id``, with ``overrides`` applied."""
    env_spaces(env_id)
    return replace(GANConfig(env_id), **overrides)


def discriminator_output(weights: dict[str, torch.Tensor], data: DemoTensors, env_id: str,
                         observations: np.ndarray, actions: np.ndarray) -> np.ndarray:
    """D(s, a), the probability that (s, a) is the expert's, for raw states and actions.

    ``weights`` is one discriminator's (a snapshot's, or
    ``result.discriminators[k]``); states are standardised and actions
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
    """One generator's weights (``GANResult.generators[k]`` or a snapshot's) as a policy."""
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
