"""What every imitator of the one demonstration shares (chapters 3 to 6).

The paper's GAN (``oneshot.gan``), behavioural cloning (``oneshot.bc``) and
GAIL's discriminator (``oneshot.gail``) all read the demonstration the same
way, and the first two also train and ship the same generator G(s) -> a:

- the settings of a run over windows (:class:`ImitationConfig`);
- the demonstration as tensors: states standardised by the demonstration's
  own statistics, actions as D sees them (:func:`prepare`,
  :func:`encode_actions`): one-hot for a ``Discrete`` space, the bounds
  mapped to [-1, 1] for a ``Box``;
- the check that a demonstration fits the run (:func:`check_demonstrations`);
- the discriminator's loss, eq. 4.1, the same for the GAN's D and GAIL's
  (:func:`discriminator_loss`);
- the batches of sub-demonstrations tau_k, in a fresh random order every
  pass (:class:`WindowBatches`, chapter 3);
- the loss curves (:class:`Curves`).

The trained G as a deterministic policy, and its checkpoint, are in
``oneshot.generator``.
"""

from collections.abc import Sequence
from dataclasses import dataclass, fields, replace
from itertools import islice
from typing import TypeVar

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from oneshot import paper
from oneshot.demos import Demonstration
from oneshot.envs import EnvSpaces, env_spaces
from oneshot.errors import OneshotError, check_setting_types
from oneshot.nets import mlp
from oneshot.protocol import SAMPLES, WINDOW
from oneshot.windows import ORDERS, demonstration_windows, window_order


@dataclass(frozen=True)
class ImitationConfig:
    """The settings of a run over the demonstration's windows, shared by the GAN and BC."""

    env_id: str
    samples: int = SAMPLES
    """Iterations: state-action samples processed by updates, per seed."""
    window: int = WINDOW
    """m, the length of a sub-demonstration tau_k."""
    windows_per_update: int = 8
    """Sub-demonstrations in one update's batch (batch = window * windows_per_update)."""
    learning_rate: float = paper.NETWORK["learning_rate"]
    """Adam's learning rate (the paper's 0.0003)."""
    hidden: tuple[int, ...] = paper.NETWORK["hidden"]
    """Hidden layers of every network (the paper's 2 x 32)."""
    order: str = "random"
    """Window order: 'random' (a fresh permutation every pass, the paper's) or
    'sequential' (k = 0, 1, 2, ... over and over, chapter 3's counter-example)."""
    records: int = 100
    """Points of the loss curves over the run."""

    def __post_init__(self) -> None:
        check_setting_types(self)
        if self.order not in ORDERS:
            raise OneshotError(f"order must be one of {ORDERS}")
        for name in ("samples", "window", "windows_per_update", "records"):
            if getattr(self, name) < 1:
                raise OneshotError(f"{name} must be a positive integer, got {getattr(self, name)}")
        if not self.learning_rate > 0:
            raise OneshotError(f"learning_rate must be positive, got {self.learning_rate}")
        if not self.hidden or min(self.hidden) < 1:
            raise OneshotError(f"hidden must be positive layer sizes, got {self.hidden!r}")

    @property
    def batch_size(self) -> int:
        return self.window * self.windows_per_update


Config = TypeVar("Config", bound=ImitationConfig)


def with_settings(config: Config, overrides: dict) -> Config:
    """``config`` with ``overrides``; a name that is not one of its settings is a clear error."""
    names = {field.name for field in fields(config)}
    if unknown := sorted(set(overrides) - names):
        raise OneshotError(f"{unknown[0]!r} is not a setting of {type(config).__name__}")
    return replace(config, **overrides)


# --- the demonstration as the networks see it ------------------------------------


Demonstrations = Demonstration | Sequence[Demonstration]
"""One demonstration, the paper's setting, or several (a demonstration and its mirror image)."""


def as_list(demos: Demonstrations) -> list[Demonstration]:
    return [demos] if isinstance(demos, Demonstration) else list(demos)


def check_demonstrations(demos: Demonstrations, env_id: str, window: int = 1) -> None:
    """A clear error unless there are demonstrations, all of ``env_id``, each holding a window."""
    demos = as_list(demos)
    if not demos:
        raise OneshotError("no demonstration to learn from")
    for demo in demos:
        if demo.env_id != env_id:
            raise OneshotError(f"the demonstration is for {demo.env_id}, not {env_id}")
        if window > len(demo):
            raise OneshotError(
                f"window m={window} is longer than the demonstration (T={len(demo)})")


@dataclass(frozen=True)
class DemoTensors:
    """A demonstration prepared for training: standardised states, D's expert actions."""

    states: torch.Tensor
    """(T, obs_dim), standardised by the demonstration's own mean and std."""
    expert_actions: torch.Tensor
    """(T, action features): one-hot for Discrete, scaled to [-1, 1] for Box."""
    state_mean: torch.Tensor
    state_std: torch.Tensor


def prepare(demos: Demonstrations) -> DemoTensors:
    """Standardise the states (the networks' inputs) and encode the expert's actions.

    Several demonstrations are laid end to end, in order; windows never
    cross from one to the next (``oneshot.windows.demonstration_windows``).
    """
    demos = as_list(demos)
    spaces = env_spaces(demos[0].env_id)
    states = torch.as_tensor(np.concatenate([demo.observations for demo in demos]))
    actions = torch.as_tensor(np.concatenate([demo.actions for demo in demos]))
    mean, std = states.mean(0), states.std(0, unbiased=False) + 1e-6
    return DemoTensors((states - mean) / std, encode_actions(actions, spaces), mean, std)


def encode_actions(actions: torch.Tensor, spaces: EnvSpaces) -> torch.Tensor:
    """Actions as a discriminator sees them: one-hot (Discrete), or [low, high] -> [-1, 1] (Box)."""
    if spaces.discrete:
        return F.one_hot(actions.long(), spaces.act_dim).float()
    return to_unit(actions.float(), spaces)


def to_unit(actions: torch.Tensor, spaces: EnvSpaces) -> torch.Tensor:
    """Box actions mapped from [low, high] to [-1, 1], the scale D sees."""
    low, high = torch.as_tensor(spaces.action_low), torch.as_tensor(spaces.action_high)
    return 2 * (actions - low) / (high - low) - 1


# --- the discriminator's objective -------------------------------------------------


def discriminator_loss(expert_logits: torch.Tensor, generated_logits: torch.Tensor
                       ) -> torch.Tensor:
    """-L(G, D) of eq. 4.1: D maximises log D(expert) + log(1 - D(generated)).

    It is eq. 4.3.  The GAN's D (chapter 4) and GAIL's (eq. 6.2, chapter 6) minimise it.

    With D = sigmoid(logit): -log D = softplus(-logit), -log(1 - D) = softplus(logit).
    Logits of shape (B, 1) give a number; (K, B, 1), each seed's own mean loss, (K,).
    """
    return (F.softplus(-expert_logits) + F.softplus(generated_logits)).mean(dim=(-2, -1))


# --- what a trainer draws and records ----------------------------------------------


def initial_generator(config: ImitationConfig, seed: int) -> nn.Sequential:
    """G as its seed makes it: ``torch.manual_seed(seed)``, then the network.

    Every trainer of G starts here, the plain and the batched ones, the GAN's
    and BC's, so one seed means one initial G; the GAN's D is drawn next.
    """
    spaces = env_spaces(config.env_id)
    torch.manual_seed(seed)
    return mlp([spaces.obs_dim, *config.hidden, spaces.act_dim])


class WindowBatches:
    """The timesteps of one update's batch: ``windows_per_update`` windows tau_k (chapter 3).

    The windows come in ``config.order`` for ``seed``: for 'random', a fresh
    permutation of all T - m + 1 of them on every pass.
    """

    def __init__(self, config: ImitationConfig, demos: Demonstrations, seed: int):
        lengths = [len(demo) for demo in as_list(demos)]
        self.windows = demonstration_windows(lengths, config.window)
        self.order = window_order(len(self.windows), config.order, seed)
        self.per_update = config.windows_per_update

    def next(self, size: int) -> torch.Tensor:
        """The next batch's timesteps, cut to ``size`` (the budget's last batch may be short)."""
        # numpy, not torch, gathers the rows: a tenth of the time, which a fast update notices
        rows = self.windows[list(islice(self.order, self.per_update))]
        return torch.from_numpy(rows.reshape(-1)[:size])


class Curves:
    """Loss curves: means of per-update values over each stretch of ``samples / records``."""

    def __init__(self, config: ImitationConfig):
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
        if self.due(samples):
            self.record(samples, **{name: total / self.updates
                                    for name, total in self.totals.items()})
            self.totals, self.updates = {}, 0

    def due(self, samples: int) -> bool:
        """Whether a record is due after the update that brought training to ``samples``."""
        return samples >= self.next or samples == self.last

    def record(self, samples: int, **means: torch.Tensor) -> None:
        """A record of the means since the last one (a trainer that sums its own values)."""
        self.records.append({"samples": samples, **{
            name: mean.reshape(-1).tolist() for name, mean in means.items()}})
        self.next += self.every


