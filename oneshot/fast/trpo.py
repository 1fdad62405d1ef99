"""TRPO, fast: chapter 2's update with its derivatives written out (plain: ``oneshot.trpo``).

:func:`train` is :func:`oneshot.trpo.train` with another :class:`~oneshot.trpo.Engine`.
The algorithm, the settings and the random draws are the plain one's; what
changes is how five costs are paid.

- **The Fisher-vector product.**  The plain product differentiates the KL
  twice with autograd, through a graph built for it.  At theta_old the KL's
  Hessian is exactly the Gauss-Newton matrix F = E[J^T M J], J the network's
  Jacobian and M the Hessian of the KL in the network's outputs: diag(p) - p p^T
  for a softmax, 1 / sigma^2 for a Gaussian's mean and 2 for its log standard
  deviation.  So F v is J v by one forward-mode pass, M, and J^T by one
  backward pass, on activations kept from theta_old (:class:`OldPolicy`).
- **The value fit.**  Each of its Adam steps is a few products on a minibatch;
  autograd's tape and ``torch.optim`` cost several times that arithmetic.
  :func:`value_update` writes the gradient and the step out
  (``oneshot.fast.batched.adam``, ``torch.optim.Adam``'s formula),
  and a long run compiles it (``oneshot.fast.compiled``).
- **The line search.**  Each try needs the surrogate and the KL at the
  trial parameters; both come from one forward pass
  (:meth:`OldPolicy.surrogate_and_kl`), where the plain search makes two.
- **The rollout.**  Each environment step runs the policy on a few
  observations, where torch's cost per call is most of the time: the policy
  runs in numpy, and only the random draws stay torch's, the same draws in
  the same order (:func:`collect_rollout`).
- **Memory.**  The policy step's batch-sized passes write into buffers made
  once for the run (:class:`Room`), not into memory newly allocated, which
  the operating system maps on first use, one page fault per 4 KB page.

A product in another order rounds differently, and training amplifies the last
bit, so ``tests/test_fast_trpo.py`` holds each piece to the plain one within
tolerances and both trainers to the same quality; never bit for bit.
"""

import math
from collections.abc import Callable
from functools import partial
from itertools import pairwise

import numpy as np
import torch
from torch import nn

from oneshot import trpo
from oneshot.envs import EnvSpaces
from oneshot.fast.batched import adam, adam_corrections
from oneshot.fast.compiled import Update, by_budget


class Network:
    """A ``oneshot.nets.mlp`` as views into one flat vector, in ``nn.Linear``'s layout.

    Layer l's weight is (fan_out, fan_in), row-major, then its bias: the order
    of ``nn.utils.parameters_to_vector(mlp.parameters())``.
    """

    def __init__(self, sizes: list[int]):
        self.sizes = sizes
        self.count = sum(i * o + o for i, o in pairwise(sizes))

    def layers(self, flat: torch.Tensor) -> list[tuple[torch.Tensor, torch.Tensor]]:
        views, start = [], 0
        for fan_in, fan_out in pairwise(self.sizes):
            weight = flat[start:start + fan_in * fan_out].view(fan_out, fan_in)
            start += fan_in * fan_out
            views.append((weight, flat[start:start + fan_out]))
            start += fan_out
        return views

    def forward(self, flat: torch.Tensor, x: torch.Tensor,
                room: list[torch.Tensor] | None = None) -> list[torch.Tensor]:
        """Every layer's output on x, starting with x; the last one raw.

        tanh is ``oneshot.fast.batched.tanh``'s 2 sigmoid(2z) - 1, within 3e-7 of
        ``torch.tanh`` and a fraction of its cost on this book's machine, taken
        in place; with ``room`` (:meth:`scratch`), the outputs are written there.
        """
        outputs = [x]
        layers = self.layers(flat)
        for i, (weight, bias) in enumerate(layers):
            x = torch.addmm(bias, x, weight.T, out=None if room is None else room[i])
            if i < len(layers) - 1:
                x.mul_(2).sigmoid_().mul_(2).sub_(1)
            outputs.append(x)
        return outputs

    @staticmethod
    def slopes(outputs: list[torch.Tensor], room: list[torch.Tensor] | None = None
               ) -> list[torch.Tensor]:
        """tanh's derivative 1 - h^2 at each hidden layer, made once for every pass that
        needs it: the Fisher products' passes, two for each of conjugate gradient's
        iterations and two for the step's curvature, all run at theta_old."""
        return [torch.mul(h, h, out=None if room is None else room[i]).neg_().add_(1)
                for i, h in enumerate(outputs[1:-1])]

    def scratch(self, rows: int) -> list[torch.Tensor]:
        """Room for the (rows x width) outputs of each layer of one pass.

        Passes repeated on batches of one size write into these rather than
        into new memory: fresh megabytes come from the system page by page,
        and on this book's machine that doubled the Fisher product's time.
        """
        return [torch.empty(rows, width) for width in self.sizes[1:]]

    def tangent(self, flat: torch.Tensor, outputs: list[torch.Tensor],
                slopes: list[torch.Tensor], vector: torch.Tensor,
                scratch: list[torch.Tensor] | None = None) -> torch.Tensor:
        """J v: how the output moves when the weights move along ``vector``.

        Forward mode: dz = dh_in W^T + h_in dW^T + db, and through tanh
        dh = (1 - h^2) dz.  The input does not move, so the first layer has
        no dh_in term.
        """
        grad = None
        layers, moves = self.layers(flat), self.layers(vector)
        for i, ((weight, _), (d_weight, d_bias)) in enumerate(zip(layers, moves, strict=True)):
            out = None if scratch is None else scratch[i]
            move = torch.addmm(d_bias, outputs[i], d_weight.T, out=out)
            if grad is not None:
                move.addmm_(grad, weight.T)
            grad = move if i == len(layers) - 1 else move.mul_(slopes[i])
        assert grad is not None
        return grad

    def backward(self, flat: torch.Tensor, outputs: list[torch.Tensor],
                 slopes: list[torch.Tensor], grad_output: torch.Tensor,
                 scratch: list[torch.Tensor] | None = None) -> torch.Tensor:
        """J^T u: the weights' gradient, flat, given d loss / d output.

        dW = dz^T h_in, db = the sum of dz over the batch, dh_in = dz W, and
        through tanh dz = dh (1 - h^2).
        """
        grads = []
        layers = self.layers(flat)
        grad = grad_output
        for i in range(len(layers) - 1, -1, -1):
            grads.append(grad.sum(0))
            # the same product either way round; with few inputs (a state's 3 or 4
            # numbers) torch's kernel for h^T dz was 6 times faster than for dz^T h
            if self.sizes[i] < self.sizes[i + 1]:
                grads.append((outputs[i].T @ grad).T.reshape(-1))
            else:
                grads.append((grad.T @ outputs[i]).reshape(-1))
            if i > 0:
                out = None if scratch is None else scratch[i - 1]
                grad = torch.mm(grad, layers[i][0], out=out).mul_(slopes[i - 1])
        return torch.cat(grads[::-1])


def network_of(module: nn.Module) -> Network:
    """The :class:`Network` of a ``oneshot.nets.mlp``'s layer sizes."""
    linears = [m for m in module.modules() if isinstance(m, nn.Linear)]
    return Network([linears[0].in_features, *(m.out_features for m in linears)])


class Room:
    """The batch-sized buffers of the policy step's passes, made once for a run, whose
    batches are all one size: theta_old's outputs and tanh slopes, a line-search
    try's outputs, and the forward and backward passes of the gradient and of
    the Fisher products."""

    def __init__(self, network: Network, rows: int):
        self.rows = rows
        self.outputs, self.trial, self.tangent, self.backward = (
            network.scratch(rows) for _ in range(4))
        self.slopes = network.scratch(rows)[:-1]


class OldPolicy:
    """pi_old on the batch's states, from one forward pass: everything the update needs
    at theta_old (the gradient, F v, the line search's baseline) reads it.

    Parameters are in ``actor.parameters()``'s order: a Gaussian's log std
    (the actor's own parameter) first, then the network's weights.
    """

    def __init__(self, actor: trpo.Actor, obs: torch.Tensor, damping: float,
                 room: "Room | None" = None):
        self.network = network_of(actor.net)
        self.flat = nn.utils.parameters_to_vector(actor.net.parameters()).detach()
        self.log_std = None if actor.discrete else actor.log_std.detach().clone()
        self.spread = 0 if self.log_std is None else len(self.log_std)
        self.room = room if room is not None else Room(self.network, len(obs))
        self.outputs = self.network.forward(self.flat, obs, self.room.outputs)
        self.slopes = self.network.slopes(self.outputs, self.room.slopes)
        self.count, self.damping = len(obs), damping
        if self.log_std is None:
            self.log_probs = torch.log_softmax(self.outputs[-1], dim=-1)
            self.probs = self.log_probs.exp()
        else:
            self.precision = torch.exp(-2 * self.log_std) / self.count

    def fisher_product(self, vector: torch.Tensor) -> torch.Tensor:
        """(F + damping I) v, F = E[J^T M J] (eq. 2.4's F).

        Equal to :func:`oneshot.trpo.fisher_vector_product` in exact arithmetic:
        at theta_old the KL's gradient in the outputs is zero, so its Hessian
        has no term in the network's second derivatives.
        """
        move = self.network.tangent(self.flat, self.outputs, self.slopes,
                                    vector[self.spread:], self.room.tangent)
        if self.log_std is None:  # M = diag(p) - p p^T on the logits
            weighted = self.probs * move
            weighted = (weighted - self.probs * weighted.sum(-1, keepdim=True)) / self.count
            product = self.network.backward(self.flat, self.outputs, self.slopes, weighted,
                                            self.room.backward)
        else:  # M = 1 / sigma^2 on the mean, and the KL's 2 on each log std
            product = self.network.backward(self.flat, self.outputs, self.slopes,
                                            move.mul_(self.precision), self.room.backward)
            product = torch.cat([2 * vector[:self.spread], product])
        return product + self.damping * vector

    def surrogate_gradient(self, actions: torch.Tensor, advantages: torch.Tensor,
                           old_log_probs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """g, the gradient of eq. 2.2's surrogate at theta_old, and the surrogate there.

        d/d log pi of mean(ratio A) is ratio A / N; d log pi / d logits is
        onehot(a) - p, and for a Gaussian d/d mean is z / sigma and d/d log
        std is z^2 - 1, with z = (a - mean) / sigma.
        """
        out = self.outputs[-1]
        if self.log_std is None:
            index = actions.long().unsqueeze(-1)
            taken = self.log_probs.gather(-1, index).squeeze(-1)
            ratio_advantage = torch.exp(taken - old_log_probs) * advantages
            onehot = torch.zeros_like(out).scatter_(-1, index, 1.0)
            grad_out = (ratio_advantage / self.count).unsqueeze(-1) * (onehot - self.probs)
            return (self.network.backward(self.flat, self.outputs, self.slopes, grad_out,
                                          self.room.backward), ratio_advantage.mean())
        z = (actions - out) / self.log_std.exp()
        taken = (-0.5 * z**2 - self.log_std - 0.5 * math.log(2 * math.pi)).sum(-1)
        ratio_advantage = torch.exp(taken - old_log_probs) * advantages
        weight = (ratio_advantage / self.count).unsqueeze(-1)
        net_grad = self.network.backward(self.flat, self.outputs, self.slopes,
                                         weight * z / self.log_std.exp(), self.room.backward)
        return torch.cat([(weight * (z**2 - 1)).sum(0), net_grad]), ratio_advantage.mean()

    def surrogate_and_kl(self, vector: torch.Tensor, actions: torch.Tensor,
                         advantages: torch.Tensor, old_log_probs: torch.Tensor
                         ) -> tuple[torch.Tensor, torch.Tensor]:
        """Eq. 2.2's surrogate and eq. 2.3's mean KL at the parameters ``vector``, from one
        forward pass (the plain line search makes one for each)."""
        obs = self.outputs[0]
        out = self.network.forward(vector[self.spread:], obs, self.room.trial)[-1]
        if self.log_std is None:
            log_probs = torch.log_softmax(out, dim=-1)
            taken = log_probs.gather(-1, actions.long().unsqueeze(-1)).squeeze(-1)
            kl = (self.probs * (self.log_probs - log_probs)).sum(-1)
        else:
            log_std, old_mean = vector[:self.spread], self.outputs[-1]
            z = (actions - out) / log_std.exp()
            taken = (-0.5 * z**2 - log_std - 0.5 * math.log(2 * math.pi)).sum(-1)
            kl = (log_std - self.log_std + (torch.exp(2 * self.log_std) + (old_mean - out) ** 2)
                  / (2 * torch.exp(2 * log_std)) - 0.5).sum(-1)
        return (torch.exp(taken - old_log_probs) * advantages).mean(), kl.mean()


def update_policy(actor: trpo.Actor, batch: dict, config: trpo.TRPOConfig,
                  room: Room | None = None) -> dict:
    """:func:`oneshot.trpo.update_policy`, written out: the gradient, F v and the line
    search's tries all read one :class:`OldPolicy`, whose buffers are ``room``."""
    obs, actions = batch["obs"], batch["actions"]
    advantages, old_log_probs = batch["advantages"], batch["log_probs"]
    with torch.no_grad():
        old = OldPolicy(actor, obs, config.damping, room)
        gradient, before = old.surrogate_gradient(actions, advantages, old_log_probs)
        direction = trpo.conjugate_gradient(old.fisher_product, gradient, config.cg_iterations)
        curvature = direction @ old.fisher_product(direction)
        full_step = torch.sqrt(2 * config.max_kl / (curvature + 1e-12)) * direction
        # the plain line search's rule: the first shrink within the trust region that
        # improves the surrogate, or theta_old (whose KL to itself is 0) if none does
        start = nn.utils.parameters_to_vector(actor.parameters())
        for shrinks in range(config.backtrack_steps):
            trial = start + config.backtrack_ratio**shrinks * full_step
            surrogate, kl = old.surrogate_and_kl(trial, actions, advantages, old_log_probs)
            if kl <= config.max_kl and surrogate > before:
                nn.utils.vector_to_parameters(trial, actor.parameters())
                return {"accepted": True, "shrinks": shrinks, "kl": kl.item()}
    return {"accepted": False, "shrinks": config.backtrack_steps, "kl": 0.0}


CORRECTIONS = 4096
"""Rows of Adam's bias corrections a critic makes at first (``batched.adam_corrections``),
doubled whenever its steps reach them."""


def value_update(network: Network, flat: torch.Tensor, moments: torch.Tensor,
                 correction: torch.Tensor, obs: torch.Tensor, targets: torch.Tensor
                 ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """One Adam step on mean (V(s) - target)^2, as ``oneshot.trpo.update_value`` takes
    it: the new weights and moments, and the loss before the step.  A pure function
    of tensors, so that it can be compiled."""
    outputs = network.forward(flat, obs)
    error = outputs[-1].squeeze(-1) - targets
    grad = network.backward(flat, outputs, network.slopes(outputs),
                            (2 / len(obs)) * error.unsqueeze(-1))
    flat, moments = adam(flat, grad, moments, correction)
    return flat, moments, (error**2).mean()


class Critic:
    """The value network as one flat vector and its Adam moments, stepped by
    :func:`value_update`, compiled or not.

    It starts from the run's ``nn`` critic (so from the same draws) and
    writes its weights back after every fit, so the two never disagree.
    """

    def __init__(self, critic: nn.Module, learning_rate: float, compile: bool = False):
        self.module = critic
        self.network = network_of(critic)
        self.flat = nn.utils.parameters_to_vector(critic.parameters()).detach().clone()
        self.moments = torch.zeros(2, self.network.count)
        self.learning_rate, self.steps = learning_rate, 0
        self.corrections = adam_corrections(CORRECTIONS, learning_rate)
        self.update = Update(partial(value_update, self.network), compile,
                             key=repr(self.network.sizes))

    def values(self, obs: torch.Tensor) -> torch.Tensor:
        return self.network.forward(self.flat, obs.reshape(-1, obs.shape[-1]))[-1].reshape(
            obs.shape[:-1])

    def step(self, obs: torch.Tensor, targets: torch.Tensor) -> torch.Tensor:
        """One :func:`value_update` on a minibatch; its loss."""
        if self.steps == len(self.corrections):  # a run's length is not known here: grow
            self.corrections = adam_corrections(2 * self.steps, self.learning_rate)
        correction = self.corrections[self.steps]
        self.steps += 1
        self.flat, self.moments, loss = self.update(self.flat, self.moments, correction, obs,
                                                    targets)
        return loss


def update_value(critic: Critic, obs: torch.Tensor, targets: torch.Tensor,
                 config: trpo.TRPOConfig, rng: torch.Generator) -> float:
    """:func:`oneshot.trpo.update_value`'s minibatches, from the same draws of ``rng``."""
    loss = torch.tensor(0.0)
    for _ in range(config.value_epochs):
        order = torch.randperm(len(obs), generator=rng)
        for start in range(0, len(obs), config.value_minibatch):
            index = order[start : start + config.value_minibatch]
            loss = critic.step(obs[index], targets[index])
    nn.utils.vector_to_parameters(critic.flat, critic.module.parameters())
    return loss.item()


def gae(rewards: np.ndarray, values: np.ndarray, next_values: np.ndarray,
        terminated: np.ndarray, ended: np.ndarray, gamma: float, lam: float
        ) -> tuple[np.ndarray, np.ndarray]:
    """:func:`oneshot.trpo.gae` in float32 numpy: the same operations, a step at a time."""
    deltas = rewards + gamma * (1.0 - terminated) * next_values - values
    carry = (gamma * lam * (1.0 - ended)).astype(np.float32)
    advantages = np.empty_like(rewards)
    running = np.zeros_like(rewards[0])
    for t in range(len(rewards) - 1, -1, -1):
        running = deltas[t] + carry[t] * running
        advantages[t] = running
    return advantages, advantages + values


class Improver:
    """The fast :func:`oneshot.trpo.improve`, with the value network kept flat between
    updates (:class:`Critic`), so that one run needs one :class:`Improver`."""

    def __init__(self, compile: bool = False) -> None:
        self.critic: Critic | None = None
        self.room: Room | None = None
        self.compile = compile

    def __call__(self, actor: trpo.Actor, critic: nn.Module, optimizer, rollout: trpo.Rollout,
                 config: trpo.TRPOConfig, rng: torch.Generator) -> dict:
        """GAE, the policy step and the value fit; ``optimizer`` is unused: Adam's state
        lives in the :class:`Critic`, made from ``critic`` on the first call."""
        if self.critic is None:
            self.critic = Critic(critic, config.value_lr, self.compile)
        batch_size = rollout.rewards.numel()
        with torch.no_grad():
            values = self.critic.values(rollout.observations)
            next_values = self.critic.values(rollout.next_observations)
        advantages, targets = (torch.from_numpy(a) for a in gae(
            rollout.rewards.numpy(), values.numpy(), next_values.numpy(),
            rollout.terminated.numpy(), rollout.ended.numpy(), config.gamma, config.gae_lambda))
        flat = trpo.flat_batch(rollout, advantages)
        if self.room is None or self.room.rows != batch_size:
            self.room = Room(network_of(actor.net), batch_size)
        stats = update_policy(actor, flat, config, self.room)
        with torch.no_grad():
            value_loss = update_value(self.critic, flat["obs"], targets.reshape(-1), config, rng)
        return {**stats, "value_loss": value_loss}


def _numpy_policy(actor: trpo.Actor):
    """The actor's forward pass as float32 numpy: the layers' weights, transposed once."""
    layers = [(m.weight.detach().numpy().T.copy(), m.bias.detach().numpy().copy())
              for m in actor.net if isinstance(m, nn.Linear)]

    def forward(x: np.ndarray) -> np.ndarray:
        for i, (weight, bias) in enumerate(layers):
            x = x @ weight + bias
            if i < len(layers) - 1:
                x = np.tanh(x)
        return x

    return forward


def collect_rollout(envs, obs: np.ndarray, actor: trpo.Actor,
                    normalizer: trpo.ObservationNormalizer, steps: int, spaces: EnvSpaces,
                    running_returns: np.ndarray) -> tuple[trpo.Rollout, np.ndarray]:
    """:func:`oneshot.trpo.collect_rollout` with the policy in numpy.

    The draws are torch's, the ones the plain sampler makes, in the same
    order from the same generator: for ``Box`` a standard normal of the
    action's shape each step; for ``Discrete``, torch's own way of drawing one
    sample of ``torch.multinomial``: exponential noise q of the probabilities'
    shape, and the action argmax p / q.  That is the same draw at a tenth of
    the call's cost (``tests/test_fast_trpo.py`` checks it against torch's).
    """
    n, policy = envs.num_envs, _numpy_policy(actor)
    standardise = normalizer.numpy_function()
    raw_observations = np.empty((steps, n, spaces.obs_dim), dtype=np.float32)
    observations = np.empty_like(raw_observations)
    raw_next = np.empty_like(raw_observations)
    shape = (steps, n) if spaces.discrete else (steps, n, spaces.act_dim)
    actions = np.empty(shape, dtype=np.float32)
    log_probs, rewards = np.empty((steps, n), np.float32), np.empty((steps, n), np.float32)
    terminated, ended = np.empty((steps, n), np.float32), np.empty((steps, n), np.float32)
    noise = torch.empty(n, spaces.act_dim)  # written by torch's generator, read through numpy
    drawn, rows = noise.numpy(), np.arange(n)
    if not spaces.discrete:
        std = actor.log_std.detach().exp().numpy()
        log_norm = float((actor.log_std.detach() + 0.5 * math.log(2 * math.pi)).sum())
    finished_returns: list[float] = []
    low, high = spaces.action_low, spaces.action_high
    with torch.inference_mode():
        for t in range(steps):
            raw_observations[t] = obs
            observations[t] = standardise(obs)
            out = policy(observations[t])
            if spaces.discrete:
                shifted = out - out.max(-1, keepdims=True)
                log_softmax = shifted - np.log(np.exp(shifted).sum(-1, keepdims=True))
                noise.exponential_()
                action = (np.exp(log_softmax) / drawn).argmax(-1)
                log_probs[t] = log_softmax[rows, action]
                env_action = action
            else:
                noise.normal_()
                action = out + std * drawn
                log_probs[t] = -0.5 * (drawn**2).sum(-1) - log_norm
                env_action = np.clip(action, low, high)
            actions[t] = action
            obs, raw_next[t], reward, term, done = trpo.step_copies(
                envs, env_action, running_returns, finished_returns)
            rewards[t], terminated[t], ended[t] = reward, term, done
    (obs_t, actions_t, log_probs_t, rewards_t, terminated_t, ended_t, next_t) = (
        torch.from_numpy(a) for a in (observations, actions, log_probs, rewards, terminated,
                                      ended, standardise(raw_next)))
    return trpo.Rollout(obs_t, actions_t, log_probs_t, rewards_t, terminated_t, ended_t, next_t,
                        raw_observations, finished_returns), obs


def engine(config: trpo.TRPOConfig, compile: bool | None = None) -> trpo.Engine:
    """A fresh fast engine for one run of ``config`` (its :class:`Improver` keeps that
    run's critic, so an engine serves one run); its value fit compiled as ``compile``
    says, or by default from ``oneshot.fast.compiled.COMPILE_FROM`` environment steps
    on: Pendulum's and Hopper's experts, not CartPole's 100,000 steps."""
    return trpo.Engine(collect_rollout, Improver(by_budget(config.total_steps, compile)))


def train(config: trpo.TRPOConfig, progress: bool = False,
          reward: Callable[[torch.Generator], trpo.LearnedReward] | None = None,
          compile: bool | None = None) -> trpo.TRPOResult:
    """:func:`oneshot.trpo.train` on the fast :func:`engine`."""
    return trpo.train(config, progress, reward, engine=engine(config, compile))
