"""Trust Region Policy Optimization, the paper's expert (chapter 2).

TRPO {Schulman et al. 2015} improves a stochastic policy pi_theta by maximising
the surrogate advantage

    L(theta) = E[ pi_theta(a|s) / pi_old(a|s) * A(s, a) ]                  (eq. 2.2)

subject to a trust region on the mean KL divergence between old and new policy,

    KL(theta) = E_s[ KL(pi_old(.|s) || pi_theta(.|s)) ] <= delta.          (eq. 2.3)

Linearising L and taking the KL to second order gives the natural-gradient
step s = F^-1 g, with F the Fisher matrix (the Hessian of the KL at
theta_old).  Conjugate gradient finds s using only products F v; the step is
scaled to the edge of the trust region, beta = sqrt(2 delta / s^T F s), and a
backtracking line search shrinks it until the KL bound holds and L improved.

This module reads top to bottom like the chapter: the policy, the rollout, the
advantages (GAE), the surrogate and KL, the Fisher-vector product, conjugate
gradient, the line search, the value fit, and finally :func:`train`.
"""

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import NamedTuple

import numpy as np
import torch
from torch import nn
from tqdm.auto import tqdm

from oneshot.envs import EnvSpaces, env_spaces, make_vector_env, seed_everything
from oneshot.errors import OneshotError, check_setting_types
from oneshot.evaluate import MAX_ENVS, training_resets
from oneshot.nets import mlp
from oneshot.storage.checkpoints import (
    build_checked,
    positive_sizes,
    read_checkpoint,
    save_checkpoint,
    without_retired,
)

# --- hyperparameters -----------------------------------------------------------


@dataclass(frozen=True)
class TRPOConfig:
    """Every setting of one TRPO run; saved with the expert it produced."""

    env_id: str
    total_steps: int = 100_000
    """Environment steps to train for, summed over the parallel environments."""
    num_envs: int = 8
    """Environments stepped side by side."""
    rollout_steps: int = 256
    """Steps per environment per update; a batch is num_envs * rollout_steps."""
    gamma: float = 0.99
    """Discount factor of the return the expert maximises."""
    gae_lambda: float = 0.95
    """GAE's bias-variance knob: 0 is one-step TD, 1 is the Monte Carlo return."""
    max_kl: float = 0.01
    """delta, the trust region's bound on the mean KL (eq. 2.3)."""
    damping: float = 0.1
    """Added to F's diagonal so conjugate gradient solves a well-conditioned system."""
    cg_iterations: int = 10
    """Conjugate-gradient iterations per update."""
    backtrack_steps: int = 10
    """Line-search tries before the update is abandoned."""
    backtrack_ratio: float = 0.8
    """Each try shrinks the step by this factor."""
    value_lr: float = 1e-3
    """Adam learning rate of the value network."""
    value_epochs: int = 5
    """Passes over the batch when fitting the value network."""
    value_minibatch: int = 256
    """Minibatch size of the value fit."""
    hidden: tuple[int, ...] = (64, 64)
    """Hidden layer sizes of the policy and value networks."""
    init_log_std: float = 0.0
    """Initial log standard deviation of a Gaussian policy."""
    normalize_observations: bool = True
    """Standardise observations with running statistics before the networks."""
    scale_rewards: bool = False
    """Divide the rewards learned from by the running std of their discounted return."""
    seed: int = 0

    def __post_init__(self) -> None:
        check_setting_types(self)
        checks = {
            "total_steps": self.total_steps >= 1, "num_envs": 1 <= self.num_envs <= MAX_ENVS,
            "rollout_steps": self.rollout_steps >= 1, "gamma": 0 < self.gamma <= 1,
            "gae_lambda": 0 <= self.gae_lambda <= 1, "max_kl": self.max_kl > 0,
            "damping": self.damping >= 0, "cg_iterations": self.cg_iterations >= 1,
            "backtrack_steps": self.backtrack_steps >= 1,
            "backtrack_ratio": 0 < self.backtrack_ratio < 1, "value_lr": self.value_lr > 0,
            "value_epochs": self.value_epochs >= 0, "value_minibatch": self.value_minibatch >= 1,
            "hidden": len(self.hidden) >= 1 and min(self.hidden) >= 1,
        }
        if bad := [name for name, ok in checks.items() if not ok]:
            raise OneshotError(f"TRPO setting {bad[0]}={getattr(self, bad[0])!r} is out of range")


TUNED: dict[str, dict] = {
    "CartPole-v1": dict(total_steps=100_000, num_envs=8, rollout_steps=256, gamma=0.99,
                        max_kl=0.02, hidden=(64, 64)),
    "Pendulum-v1": dict(total_steps=4_000_000, num_envs=32, rollout_steps=256, gamma=0.98,
                        max_kl=0.02, init_log_std=-0.5, hidden=(64, 64)),
    # Hopper's are rl-baselines3-zoo's TRPO (2 x 1024 steps a batch, 25 CG iterations, 20
    # value epochs of 128), the anchor of chapter 7, with the rewards scaled: of two runs
    # from seed 0, with and without, it scored 3,607 against 2,338 on the validation
    # episodes (book/results/experts/Hopper-v5-search.json).
    "Hopper-v5": dict(total_steps=2_000_000, num_envs=2, rollout_steps=1024, gamma=0.99,
                      max_kl=0.01, cg_iterations=25, value_epochs=20, value_minibatch=128,
                      hidden=(64, 64), scale_rewards=True),
}
"""Settings found in chapter 2's study; any other environment starts from the defaults.
Pendulum's were chosen on the validation episodes (``oneshot.evaluate.VALIDATION_SEED``)
among five runs from seed 0, gamma and the batch and budget varied
(``book/results/experts``); Hopper's are chapter 7's."""


def default_config(env_id: str, **overrides) -> TRPOConfig:
    """The tuned settings for ``env_id`` (if any), with ``overrides`` applied."""
    env_spaces(env_id)
    return replace(TRPOConfig(env_id, **TUNED.get(env_id, {})), **overrides)


# --- the policy and its observation normaliser ---------------------------------


class ObservationNormalizer(nn.Module):
    """Running mean and variance of observations; the networks see (s - mean) / std.

    Kept as buffers so they are saved in the expert's ``state_dict``.
    """

    mean: torch.Tensor
    var: torch.Tensor
    count: torch.Tensor

    def __init__(self, obs_dim: int, enabled: bool = True):
        super().__init__()
        self.enabled = enabled
        self.register_buffer("mean", torch.zeros(obs_dim, dtype=torch.float64))
        self.register_buffer("var", torch.ones(obs_dim, dtype=torch.float64))
        self.register_buffer("count", torch.tensor(1e-4, dtype=torch.float64))

    def update(self, batch: np.ndarray) -> None:
        """Merge a batch into the running moments (Chan et al.'s parallel formula)."""
        if not self.enabled:
            return
        rows = torch.as_tensor(batch, dtype=torch.float64).reshape(-1, self.mean.numel())
        n, mean, var = len(rows), rows.mean(0), rows.var(0, unbiased=False)
        total = self.count + n
        delta = mean - self.mean
        merged = self.var * self.count + var * n + delta**2 * self.count * n / total
        self.var.copy_(merged / total)
        self.mean.add_(delta * n / total)
        self.count.copy_(total)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        """Observations standardised by the running moments, clipped to [-10, 10]."""
        if not self.enabled:
            return obs
        scaled = (obs - self.mean.float()) / torch.sqrt(self.var.float() + 1e-8)
        return torch.clamp(scaled, -10.0, 10.0)

    def numpy_function(self) -> Callable[[np.ndarray], np.ndarray]:
        """:meth:`forward` on float32 numpy arrays, with the statistics as they are now.

        The same float32 operations give the same numbers, without torch's cost
        per call, which dominates on a few observations at a time.
        """
        if not self.enabled:
            return lambda obs: obs
        mean = self.mean.float().numpy()
        std = torch.sqrt(self.var.float() + 1e-8).numpy()
        return lambda obs: np.clip((obs - mean) / std, -10.0, 10.0)


class Actor(nn.Module):
    """pi_theta(a|s): categorical over ``Discrete`` actions, diagonal Gaussian for ``Box``.

    The Gaussian's log standard deviation is one learned vector, the same in
    every state.  Sampled actions are clipped to the bounds only when sent to
    the environment; log-probabilities are of the unclipped sample.
    """

    def __init__(self, spaces: EnvSpaces, hidden: tuple[int, ...], init_log_std: float = 0.0):
        super().__init__()
        self.discrete = spaces.discrete
        self.net = mlp([spaces.obs_dim, *hidden, spaces.act_dim])
        if not self.discrete:
            self.log_std = nn.Parameter(torch.full((spaces.act_dim,), float(init_log_std)))

    def distribution(self, obs: torch.Tensor) -> torch.Tensor:
        """Log-probabilities of every action (Discrete) or the mean (Box)."""
        out = self.net(obs)
        return torch.log_softmax(out, dim=-1) if self.discrete else out

    def log_prob(self, params: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        if self.discrete:
            return params.gather(-1, actions.long().unsqueeze(-1)).squeeze(-1)
        z = (actions - params) / self.log_std.exp()
        return (-0.5 * z**2 - self.log_std - 0.5 * math.log(2 * math.pi)).sum(-1)

    def sample(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        params = self.distribution(obs)
        if self.discrete:
            actions = torch.multinomial(params.exp(), 1).squeeze(-1)
        else:
            actions = params + self.log_std.exp() * torch.randn_like(params)
        return actions, self.log_prob(params, actions)

    def kl(self, old: torch.Tensor, new: torch.Tensor, old_log_std: torch.Tensor | None):
        """KL(pi_old(.|s) || pi_new(.|s)) for every state in the batch."""
        if self.discrete:
            return (old.exp() * (old - new)).sum(-1)
        assert old_log_std is not None  # a Gaussian's KL needs the old spread
        log_std = self.log_std
        return (
            log_std - old_log_std
            + (torch.exp(2 * old_log_std) + (old - new) ** 2) / (2 * torch.exp(2 * log_std))
            - 0.5
        ).sum(-1)

    def deterministic(self, obs: torch.Tensor) -> torch.Tensor:
        """The action an evaluated expert takes: the most likely one, or the mean."""
        params = self.distribution(obs)
        return params.argmax(-1) if self.discrete else params


class ReturnScaler:
    """Divides rewards by the running standard deviation of the discounted return.

    On Hopper a step earns about 3 and an episode lasts 1,000 steps, so value
    targets reach hundreds; dividing by the spread of the return sum_k gamma^k r_{t+k}
    (not of the reward) keeps them near 1 whatever the task's scale.  The
    rewards are only divided, never shifted, so their sign, which tells
    living from dying, survives.
    """

    def __init__(self, num_envs: int, gamma: float):
        self.gamma = gamma
        self.returns = np.zeros(num_envs)
        self.moments = ObservationNormalizer(1)

    def __call__(self, rewards: torch.Tensor, ended: torch.Tensor) -> torch.Tensor:
        seen = np.empty(tuple(rewards.shape))
        for t, (reward, done) in enumerate(zip(rewards.numpy(), ended.numpy(), strict=True)):
            self.returns = self.returns * self.gamma + reward
            seen[t] = self.returns
            self.returns[done > 0] = 0.0
        self.moments.update(seen.reshape(-1, 1))
        return rewards / math.sqrt(self.moments.var.item() + 1e-8)


# --- rollouts --------------------------------------------------------------------


@dataclass
class Rollout:
    """One batch of experience, shaped (rollout_steps, num_envs, ...)."""

    observations: torch.Tensor
    """Normalised s_t, as the policy saw them."""
    actions: torch.Tensor
    log_probs: torch.Tensor
    rewards: torch.Tensor
    terminated: torch.Tensor
    """1 where the episode truly ended at this step (no value after it)."""
    ended: torch.Tensor
    """1 where the episode ended for any reason, terminated or truncated."""
    next_observations: torch.Tensor
    """Normalised s_{t+1}; at an episode's end, its final observation (not the reset one)."""
    raw_observations: np.ndarray
    """s_t before normalisation, to update the running moments."""
    episode_returns: list[float] = field(default_factory=list)


def step_copies(envs, actions: np.ndarray, running_returns: np.ndarray,
                finished_returns: list[float]) -> tuple[np.ndarray, ...]:
    """Step every copy once: the observations to act on next, the ones the step reached
    (at an episode's end its final observation, not the next episode's first), the
    rewards, the terminations and the ends, terminated or truncated.  The return of
    each episode that ends is appended to ``finished_returns``."""
    obs, reward, term, trunc, info = envs.step(actions)
    done = term | trunc
    reached = obs
    if done.any():
        reached = obs.copy()
        reached[done] = np.stack(info["final_obs"][done])
        finished_returns.extend((running_returns[done] + reward[done]).tolist())
    running_returns[:] = np.where(done, 0.0, running_returns + reward)
    return obs, reached, reward, term, done


def collect_rollout(envs, obs: np.ndarray, actor: Actor, normalizer: ObservationNormalizer,
                    steps: int, spaces: EnvSpaces, running_returns: np.ndarray):
    """Step the vector env ``steps`` times with the stochastic policy.

    Termination and truncation are kept apart: a truncated episode (the time
    limit) still has a future, so its last next-observation is kept and its
    value is bootstrapped; a terminated one has none.  Returns the rollout and
    the observation to continue from.

    Only what must happen step by step does: the normaliser's statistics stay
    fixed during a rollout, so each observation is standardised with numpy as
    it arrives, and the next observations, which nothing reads before the
    rollout ends, are standardised all at once at the end.  Everything is
    written through numpy into tensors made once.  Those are torch's own, and
    the policy reads each step's observations from a tensor of its own, not
    from a row of the batch: torch's allocations are aligned, and the matrix
    products round differently on memory that is not, so a row of three
    Hopper observations would change the actions drawn.
    """
    n = envs.num_envs
    observations = torch.empty(steps, n, spaces.obs_dim)
    next_observations = torch.empty(steps, n, spaces.obs_dim)
    actions = torch.empty(steps, n) if spaces.discrete else torch.empty(steps, n, spaces.act_dim)
    log_probs, rewards = torch.empty(steps, n), torch.empty(steps, n)
    terminated, ended = torch.empty(steps, n), torch.empty(steps, n)
    current = torch.empty(n, spaces.obs_dim)
    raw_observations = np.empty((steps, n, spaces.obs_dim), dtype=np.float32)
    raw_next = np.empty_like(raw_observations)
    # numpy views of the tensors: each step writes its numbers without torch's cost per call
    (obs_view, action_view, log_prob_view, reward_view, terminated_view, ended_view,
     current_view) = (tensor.numpy() for tensor in (observations, actions, log_probs, rewards,
                                                    terminated, ended, current))
    finished_returns: list[float] = []
    standardise = normalizer.numpy_function()
    low, high = spaces.action_low, spaces.action_high
    with torch.inference_mode():
        for t in range(steps):
            raw_observations[t] = obs
            current_view[:] = standardise(obs)
            obs_view[t] = current_view
            action, log_prob = actor.sample(current)
            sampled = action.numpy()
            action_view[t], log_prob_view[t] = sampled, log_prob.numpy()
            env_action = sampled if spaces.discrete else np.clip(sampled, low, high)
            obs, raw_next[t], reward, term, done = step_copies(envs, env_action, running_returns,
                                                               finished_returns)
            reward_view[t], terminated_view[t], ended_view[t] = reward, term, done
    next_observations.numpy()[:] = standardise(raw_next)
    rollout = Rollout(observations, actions, log_probs, rewards, terminated, ended,
                      next_observations, raw_observations, finished_returns)
    return rollout, obs


# --- advantages ------------------------------------------------------------------


def gae(rewards: torch.Tensor, values: torch.Tensor,
        next_values: torch.Tensor, terminated: torch.Tensor,
        ended: torch.Tensor, gamma: float, lam: float):
    """Generalised advantage estimation (Schulman et al. 2016), eq. 2.5.

    delta_t = r_t + gamma * (1 - terminated_t) * V(s_{t+1}) - V(s_t)
    A_t     = delta_t + gamma * lam * (1 - ended_t) * A_{t+1}

    A truncated step keeps gamma * V(s_{t+1}), the bootstrap, but still
    cuts the recursion, because A_{t+1} belongs to the next episode.  The
    last step of the rollout bootstraps from V(s_T) and starts the
    recursion at 0.  Returns (advantages, value targets A_t + V(s_t)),
    all shaped (steps, envs).
    """
    deltas = rewards + gamma * (1.0 - terminated) * next_values - values
    advantages = torch.zeros_like(rewards)
    running = torch.zeros_like(rewards[0])
    for t in reversed(range(len(rewards))):
        running = deltas[t] + gamma * lam * (1.0 - ended[t]) * running
        advantages[t] = running
    return advantages, advantages + values


# --- the TRPO step -------------------------------------------------------------


def surrogate(actor: Actor, obs, actions, advantages,
              old_log_probs) -> torch.Tensor:
    """L(theta) = mean of pi_theta(a|s) / pi_old(a|s) * A  (eq. 2.2)."""
    log_probs = actor.log_prob(actor.distribution(obs), actions)
    ratio = torch.exp(log_probs - old_log_probs)
    return (ratio * advantages).mean()


def mean_kl(actor: Actor, obs, old_params, old_log_std) -> torch.Tensor:
    """The trust region's KL(theta), averaged over states (eq. 2.3)."""
    return actor.kl(old_params, actor.distribution(obs), old_log_std).mean()


def flat_grad(output: torch.Tensor, params: Sequence[torch.Tensor], **kwargs) -> torch.Tensor:
    return torch.cat([g.reshape(-1) for g in torch.autograd.grad(output, params, **kwargs)])


def fisher_vector_product(actor: Actor, obs, old_params, old_log_std,
                          damping: float):
    """A function v -> (F + damping I) v, F the KL's Hessian at theta_old.

    F v is the derivative of (grad KL) . v, a Hessian-vector product that
    never forms F.  The gradient of the KL is built once with a graph, so
    each product costs one backward pass.
    """
    params = list(actor.parameters())
    kl = mean_kl(actor, obs, old_params, old_log_std)
    kl_grad = flat_grad(kl, params, create_graph=True)

    def product(vector: torch.Tensor) -> torch.Tensor:
        hessian_vector = flat_grad(kl_grad @ vector, params,
                                   retain_graph=True)
        return hessian_vector + damping * vector

    return product


def conjugate_gradient(matvec, b: torch.Tensor, iterations: int,
                       tolerance: float = 1e-10):
    """Solve A x = b, A symmetric positive-definite, given only x -> A x.

    Eq. 2.4's F s = g.  Each iteration moves along a direction A-conjugate
    to all earlier ones, so in exact arithmetic n iterations solve an
    n-dimensional system; a few already give a good natural-gradient
    direction.
    """
    x = torch.zeros_like(b)
    residual = b.clone()
    direction = b.clone()
    residual_norm = residual @ residual
    for _ in range(iterations):
        a_direction = matvec(direction)
        alpha = residual_norm / (direction @ a_direction)
        x += alpha * direction
        residual -= alpha * a_direction
        new_norm = residual @ residual
        if new_norm < tolerance:
            break
        direction = residual + (new_norm / residual_norm) * direction
        residual_norm = new_norm
    return x


def line_search(actor: Actor, step: torch.Tensor, surrogate_fn, kl_fn,
                max_kl: float, steps: int,
                ratio: float) -> tuple[bool, int]:
    """Try theta + ratio^k * step, k = 0, 1, ...; keep the first safe one.

    Safe means: the mean KL is within max_kl and the surrogate improved.
    If no try is safe, the parameters are restored to theta_old.  Returns
    whether a step was accepted and how many shrinks it took.
    """
    params = nn.utils.parameters_to_vector(actor.parameters())
    with torch.no_grad():
        before = surrogate_fn()
        for k in range(steps):
            nn.utils.vector_to_parameters(params + ratio**k * step,
                                          actor.parameters())
            if kl_fn() <= max_kl and surrogate_fn() > before:
                return True, k
        nn.utils.vector_to_parameters(params, actor.parameters())
    return False, steps


def update_policy(actor: Actor, batch: dict, config: TRPOConfig) -> dict:
    """One TRPO update: gradient, CG direction, longest step, search."""
    obs, actions = batch["obs"], batch["actions"]
    advantages = batch["advantages"]
    with torch.no_grad():
        old_params = actor.distribution(obs)
    old_log_std = None if actor.discrete else actor.log_std.detach().clone()
    old_log_probs = batch["log_probs"]

    params = list(actor.parameters())
    objective = surrogate(actor, obs, actions, advantages, old_log_probs)
    gradient = flat_grad(objective, params)
    fvp = fisher_vector_product(actor, obs, old_params, old_log_std,
                                config.damping)
    direction = conjugate_gradient(fvp, gradient, config.cg_iterations)
    curvature = direction @ fvp(direction)
    scale = torch.sqrt(2 * config.max_kl / (curvature + 1e-12))
    full_step = scale * direction

    accepted, shrinks = line_search(
        actor, full_step,
        lambda: surrogate(actor, obs, actions, advantages, old_log_probs),
        lambda: mean_kl(actor, obs, old_params, old_log_std),
        config.max_kl, config.backtrack_steps, config.backtrack_ratio,
    )
    with torch.no_grad():
        kl = mean_kl(actor, obs, old_params, old_log_std).item()
    return {"accepted": accepted, "shrinks": shrinks, "kl": kl}


def update_value(critic: nn.Module, optimizer, obs, targets, config: TRPOConfig,
                 rng: torch.Generator) -> float:
    """Regress V(s) on the GAE value targets with a few epochs of Adam minibatches."""
    loss = torch.tensor(0.0)
    for _ in range(config.value_epochs):
        order = torch.randperm(len(obs), generator=rng)
        for start in range(0, len(obs), config.value_minibatch):
            index = order[start : start + config.value_minibatch]
            loss = ((critic(obs[index]).squeeze(-1) - targets[index]) ** 2).mean()
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
    return loss.item()


def flat_batch(rollout: Rollout, advantages: torch.Tensor) -> dict:
    """The policy step's batch: a rollout's states, actions and log-probabilities in one
    row per step, with the advantages, shaped (steps, envs), standardised."""
    batch_size = rollout.rewards.numel()
    return {
        "obs": rollout.observations.reshape(batch_size, -1),
        "actions": rollout.actions.reshape(batch_size, *rollout.actions.shape[2:]),
        "log_probs": rollout.log_probs.reshape(-1),
        "advantages": normalize(advantages.reshape(-1)),
    }


def improve(actor: Actor, critic: nn.Module, optimizer, rollout: Rollout, config: TRPOConfig,
            rng: torch.Generator) -> dict:
    """Learn from one rollout: GAE on ``rollout.rewards``, the TRPO step, the value fit.

    Whatever the rewards are, the environment's or a learned one (GAIL, chapter 6),
    this is all TRPO does with them.
    """
    with torch.no_grad():
        values = critic(rollout.observations).squeeze(-1)
        next_values = critic(rollout.next_observations).squeeze(-1)
    advantages, targets = gae(rollout.rewards, values, next_values, rollout.terminated,
                              rollout.ended, config.gamma, config.gae_lambda)
    flat = flat_batch(rollout, advantages)
    stats = update_policy(actor, flat, config)
    value_loss = update_value(critic, optimizer, flat["obs"], targets.reshape(-1), config, rng)
    return {**stats, "value_loss": value_loss}


# --- training ------------------------------------------------------------------


@dataclass
class TRPOResult:
    """A trained policy (the expert, or GAIL's agent): its networks, learning curve and cost."""

    config: TRPOConfig
    actor: Actor
    normalizer: ObservationNormalizer
    curve: list[dict]
    """One record per update: env steps and wall seconds so far, the mean true return of the
    episodes finished, TRPO's KL, acceptance and value loss, and a learned reward's record."""
    steps: int
    seconds: float
    learned_reward: "LearnedReward | None" = None
    """The reward the policy learned from, if not the environment's (GAIL's D)."""

    def policy(self) -> "ActorPolicy":
        return ActorPolicy(env_spaces(self.config.env_id), self.actor, self.normalizer)


class ActorPolicy:
    """TRPO's actor, deterministic, as a batched numpy policy (see oneshot.policies).

    The expert is one (chapter 2), and so is GAIL's imitator (chapter 6).

    A ``Box`` action is the Gaussian's mean clipped to the bounds, i.e. the
    torque the environment actually applies, so a recorded demonstration
    holds valid actions.
    """

    def __init__(self, spaces: EnvSpaces, actor: Actor, normalizer: ObservationNormalizer,
                 provenance: dict | None = None):
        self.spaces, self.actor, self.normalizer = spaces, actor.eval(), normalizer
        self.provenance = provenance or {}

    def __call__(self, observations: np.ndarray) -> np.ndarray:
        with torch.inference_mode():
            action = self.actor.deterministic(self.normalizer(torch.as_tensor(observations)))
        if self.spaces.discrete:
            return action.numpy()
        return np.clip(action.numpy(), self.spaces.action_low, self.spaces.action_high)


def policy_modules(actor: Actor, normalizer: ObservationNormalizer) -> nn.ModuleDict:
    """The networks a policy checkpoint holds (the expert's, and GAIL's in chapter 6)."""
    return nn.ModuleDict({"actor": actor, "normalizer": normalizer})


def save_expert(result: TRPOResult, path: str | Path, provenance: dict) -> None:
    """Write the expert as a checkpoint: weights, settings and how it was made."""
    record = {"steps": result.steps, "seconds": result.seconds, **provenance}
    save_checkpoint(path, "trpo", result.config.env_id, asdict(result.config),
                    policy_modules(result.actor, result.normalizer).state_dict(), record)


ADDED_SETTINGS = {"scale_rewards": False}
"""Settings added after results were recorded, each at the value that behaves as the code did
before: a unit of work's key (``oneshot.lab.methods.learner_config``) leaves them out at that
value, so a record made before the setting existed still matches its unit."""

RETIRED_SETTINGS = {"fisher_fraction": 1.0}
"""Settings older checkpoints record, each at the one value that behaves as today's code."""


def load_expert(path: str | Path, env_id: str | None = None) -> ActorPolicy:
    """Rebuild a saved expert, checking the file first (``weights_only=True``)."""
    record = read_checkpoint(path, "trpo", env_id)
    return policy_from_checkpoint(record, record["config"], path)


def policy_from_checkpoint(record: dict, settings: dict, path: str | Path) -> ActorPolicy:
    """The deterministic actor of a checked checkpoint record, built from TRPO ``settings``.

    One loader for every policy TRPO trained: the expert's (``settings`` is
    the record's config) and GAIL's (its config's ``policy``, chapter 6).
    """
    settings = without_retired(dict(settings), RETIRED_SETTINGS, path)
    try:
        hidden = positive_sizes(settings.get("hidden"), path)
        config = TRPOConfig(**{**settings, "hidden": hidden})
    except TypeError as error:
        raise OneshotError(f"{path}: TRPO settings are not valid ({error})") from None
    if config.env_id != record["env_id"]:
        raise OneshotError(f"{path}: settings are for {config.env_id}, not {record['env_id']}")
    spaces = env_spaces(config.env_id)
    modules = build_checked(lambda: policy_modules(
        Actor(spaces, config.hidden, config.init_log_std),
        ObservationNormalizer(spaces.obs_dim, config.normalize_observations)),
        record["state_dict"], path)
    actor, normalizer = modules["actor"], modules["normalizer"]
    # a ModuleDict hands back plain Modules; these are the two policy_modules was given
    assert isinstance(actor, Actor) and isinstance(normalizer, ObservationNormalizer)
    if not ((normalizer.var >= 0).all() and normalizer.count > 0):
        raise OneshotError(f"{path}: the observation normaliser's statistics are impossible")
    return ActorPolicy(spaces, actor, normalizer, record["provenance"])


LearnedReward = Callable[[Rollout], tuple[torch.Tensor, dict]]
"""Rewards in place of the environment's, from a rollout: shaped like ``rollout.rewards``,
with a record of how they were made for the learning curve (GAIL's D, chapter 6)."""


class Engine(NamedTuple):
    """The two steps :func:`train` repeats: gather a rollout, learn from it.

    By default they are this module's :func:`collect_rollout` and
    :func:`improve`; a fast path (``oneshot.fast.trpo``) brings its own pair,
    with the same signatures and the same algorithm, and is tested against
    these within tolerances.  ``improve`` may keep state between updates
    (the fast one keeps its critic), so an engine serves one run.
    """

    collect: Callable[..., tuple[Rollout, np.ndarray]]
    improve: Callable[..., dict]


def train(config: TRPOConfig, progress: bool = False,
          reward: Callable[[torch.Generator], LearnedReward] | None = None,
          engine: Engine | None = None) -> TRPOResult:
    """Train a TRPO policy on ``config.env_id`` from scratch; deterministic per seed.

    Without ``reward`` this is chapter 2's expert.  With it, ``reward(rng)``
    makes the learned reward once the policy and the critic are drawn, and
    shares the run's random number generator; the policy then learns from
    the rewards it returns and never from the environment's, which are only
    summed into the curve's true returns.  ``engine`` is how each update
    gathers and learns: None, this module's own functions, which trained the
    shipped experts.
    """
    if engine is None:  # looked up now, so that a test's spy on either is the one called
        engine = Engine(collect_rollout, improve)
    spaces = env_spaces(config.env_id)
    seed_everything(config.seed)
    rng = torch.Generator().manual_seed(config.seed)
    actor = Actor(spaces, config.hidden, config.init_log_std)
    critic = mlp([spaces.obs_dim, *config.hidden, 1])
    # foreach: the same arithmetic as the default loop over parameters, in fewer calls
    optimizer = torch.optim.Adam(critic.parameters(), lr=config.value_lr, foreach=True)
    normalizer = ObservationNormalizer(spaces.obs_dim, config.normalize_observations)
    learned_reward = reward(rng) if reward is not None else None
    scaler = ReturnScaler(config.num_envs, config.gamma) if config.scale_rewards else None

    envs = make_vector_env(config.env_id, config.num_envs)
    # gymnasium declares the seeds list[int | None], which a list[int] is not (lists are invariant)
    obs, _ = envs.reset(seed=training_resets(config.seed, config.num_envs))  # type: ignore[arg-type]
    normalizer.update(obs)
    running_returns = np.zeros(config.num_envs)
    batch_size = config.num_envs * config.rollout_steps
    updates = -(-config.total_steps // batch_size)
    curve, steps, start = [], 0, time.perf_counter()
    name = "TRPO" if reward is None else "TRPO on a learned reward"
    bar = tqdm(total=updates * batch_size, desc=f"{name} {config.env_id}", unit="step",
               disable=not progress)
    for _ in range(updates):
        rollout, obs = engine.collect(envs, obs, actor, normalizer, config.rollout_steps,
                                      spaces, running_returns)
        steps += batch_size
        normalizer.update(rollout.raw_observations)
        learned: dict = {}
        if learned_reward is not None:
            rewards, learned = learned_reward(rollout)
            rollout = replace(rollout, rewards=rewards)
        if scaler is not None:
            rollout = replace(rollout, rewards=scaler(rollout.rewards, rollout.ended))
        stats = engine.improve(actor, critic, optimizer, rollout, config, rng)
        episodes = rollout.episode_returns
        curve.append({
            "steps": steps, "seconds": time.perf_counter() - start,
            "episodes": len(episodes),
            "mean_return": float(np.mean(episodes)) if episodes else None,
            "kl": stats["kl"], "accepted": stats["accepted"], "value_loss": stats["value_loss"],
            **learned,
        })
        bar.update(batch_size)
        if episodes:
            bar.set_postfix(mean_return=f"{np.mean(episodes):.1f}", refresh=False)
    bar.close()
    envs.close()
    return TRPOResult(config, actor, normalizer, curve, steps, time.perf_counter() - start,
                      learned_reward)


def normalize(x: torch.Tensor) -> torch.Tensor:
    """Advantages scaled to mean 0 and standard deviation 1 within the batch."""
    return (x - x.mean()) / (x.std() + 1e-8)
