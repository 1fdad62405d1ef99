"""Generative adversarial imitation learning from one demonstration (chapter 6, "Beyond the paper").

GAIL {Ho and Ermon 2016} matches occupancy measures: the distribution of the
state-action pairs (s, a) a policy visits when it acts in the environment,
against the expert's.  A discriminator D(s, a), the probability that (s, a) is
the expert's (the sign convention of ``oneshot.gan``), and the policy pi play

    min_pi max_D  E_E[log D(s, a)] + E_pi[log(1 - D(s, a))]                (eq. 6.2)

D is fitted by binary cross-entropy, expert pairs labelled 1 and the agent's
pairs labelled 0, on the demonstration against the agent's latest rollout.
The policy cannot differentiate through the environment, so it is improved by
reinforcement learning, here the TRPO of chapter 2 unchanged, with the
environment's reward replaced by one read off D:

    gail:   r(s, a) = -log(1 - D(s, a))
    logit:  r(s, a) =  log D(s, a) - log(1 - D(s, a))

Both grow with D.  The first, Ho and Ermon's, is always positive, so where an
episode can end early (CartPole's pole falls) every step survived earns
something and a positive reward per step is by itself a reason to stay alive:
the reward carries a survival bonus that has nothing to do with the expert.
The second, the logit of D, is zero where D cannot tell agent from expert,
negative where it can, and so just as biased the other way: while D rejects the
agent, ending the episode early is the way to lose less.  Termination and
truncation are handled exactly as TRPO handles them (``trpo.collect_rollout``).

The environment's reward is never read for learning; it is only summed into
the learning curve's true returns, to report progress.

Contrast with the paper's model (``oneshot.gan``): its generator is trained on
the demonstration's states only, so it never learns what to do in a state the
expert did not visit, and a small error that takes it off the demonstration
compounds.  GAIL's agent acts, sees the states its own actions lead to, and D
tells it which of those pairs look like the expert's, at the price of
environment interaction (the paper's model needs none) and of an RL inner loop.

Chapter 6 reports what these settings score, from the committed reproduction
(``book/results/reproduction``); this module holds no measured numbers.
"""

from dataclasses import asdict, dataclass, fields, replace
from functools import partial
from pathlib import Path

import torch
import torch.nn.functional as F
from torch import nn

from oneshot import paper, trpo
from oneshot.envs import EnvSpaces, env_spaces
from oneshot.errors import OneshotError, check_setting_types
from oneshot.imitation import (
    Demonstrations,
    check_demonstrations,
    discriminator_loss,
    encode_actions,
    prepare,
)
from oneshot.nets import mlp
from oneshot.storage.checkpoints import (
    positive_sizes,
    read_checkpoint,
    save_checkpoint,
    without_retired,
)
from oneshot.trpo import TRPOConfig

REWARDS = ("gail", "logit")

BUDGETS = {"Hopper-v5": 1_000_000}
"""Environment steps of a GAIL run where they are not the expert's own budget: on
Hopper-v5 half of the expert's 2 x 10^6, the budget of rl-baselines3-zoo's TRPO on Hopper,
fixed before any GAIL run on Hopper to halve the cost of five seeds (chapter 7; the appendix
gives the measured cost). No GAIL result chose it."""


@dataclass(frozen=True)
class GAILConfig:
    """Every setting of one GAIL run; saved with the policy it produced."""

    env_id: str
    total_steps: int = 300_000
    """Environment steps to train for, summed over the parallel environments
    (:func:`default_config` gives the expert's own budget)."""
    reward: str = "gail"
    """The reward read off D: 'gail', -log(1 - D), or 'logit', log D - log(1 - D)."""
    discriminator_hidden: tuple[int, ...] = paper.NETWORK["hidden"]
    """Hidden layers of D (the paper's 2 x 32)."""
    discriminator_lr: float = paper.NETWORK["learning_rate"]
    """Adam's learning rate for D (the paper's 0.0003)."""
    discriminator_steps: int = 16
    """Adam steps on D per TRPO iteration, each on fresh minibatches."""
    discriminator_minibatch: int = 512
    """Agent pairs, and as many expert pairs, in one of D's minibatches."""
    seed: int = 0
    policy: TRPOConfig | None = None
    """The policy's TRPO settings; None means ``trpo.default_config(env_id)``.  Its
    env_id, total_steps and seed are always this config's."""

    def __post_init__(self) -> None:
        check_setting_types(self)
        if self.reward not in REWARDS:
            raise OneshotError(f"GAIL reward {self.reward!r} is not one of {REWARDS}")
        checks = {
            "total_steps": self.total_steps >= 1, "discriminator_lr": self.discriminator_lr > 0,
            "discriminator_steps": self.discriminator_steps >= 0,
            "discriminator_minibatch": self.discriminator_minibatch >= 1,
            "discriminator_hidden": len(self.discriminator_hidden) >= 1
            and min(self.discriminator_hidden) >= 1,
        }
        if bad := [name for name, ok in checks.items() if not ok]:
            raise OneshotError(f"GAIL setting {bad[0]}={getattr(self, bad[0])!r} is out of range")
        policy = self.policy or trpo.default_config(self.env_id)
        # frozen: the one place the nested settings are made consistent with ours
        object.__setattr__(self, "policy", replace(
            policy, env_id=self.env_id, total_steps=self.total_steps, seed=self.seed))


def default_config(env_id: str, **overrides) -> GAILConfig:
    """GAIL on ``env_id`` with nothing chosen for it, with ``overrides`` applied.

    The reward is Ho and Ermon's, D is the paper's, the policy is trained by the
    expert's TRPO settings (``trpo.default_config``) for the expert's own budget,
    as many steps as the expert took to learn from the true reward, or
    :data:`BUDGETS`' where it is set.  No setting was picked by scoring GAIL.  An
    override that is not a GAIL setting is a TRPO one, e.g. ``max_kl=0.02``.
    """
    env_spaces(env_id)
    settings = dict(overrides)
    own = {f.name for f in fields(GAILConfig)}
    policy = {k: settings.pop(k) for k in list(settings) if k not in own}
    if unknown := sorted(set(policy) - {f.name for f in fields(TRPOConfig)}):
        raise OneshotError(f"{unknown[0]!r} is neither a GAIL nor a TRPO setting")
    base = settings.pop("policy", None) or trpo.default_config(env_id)
    settings.setdefault("total_steps", BUDGETS.get(env_id, base.total_steps))
    return GAILConfig(env_id, **settings, policy=replace(base, **policy))


# --- the discriminator -----------------------------------------------------------


class Discriminator(nn.Module):
    """D(s, a) = sigmoid(logit), on raw states standardised by the demonstrations' statistics.

    Actions are encoded as the GAN's D sees them (``oneshot.imitation.encode_actions``):
    one-hot for ``Discrete``, the bounds mapped to [-1, 1] for ``Box``.  The
    agent's Gaussian sample is clipped first, so D judges the torque the
    environment applied, the same kind of action the demonstration holds.
    """

    state_mean: torch.Tensor
    state_std: torch.Tensor

    def __init__(self, spaces: EnvSpaces, hidden: tuple[int, ...]):
        super().__init__()
        self.spaces = spaces
        self.net = mlp([spaces.obs_dim + spaces.act_dim, *hidden, 1])
        self.register_buffer("state_mean", torch.zeros(spaces.obs_dim))
        self.register_buffer("state_std", torch.ones(spaces.obs_dim))

    def encode(self, observations: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        """D's input for raw states (N, obs_dim) and the agent's actions (N,) or (N, act_dim)."""
        states = (observations - self.state_mean) / self.state_std
        if not self.spaces.discrete:
            actions = torch.clamp(actions, torch.as_tensor(self.spaces.action_low),
                                  torch.as_tensor(self.spaces.action_high))
        return torch.cat([states, encode_actions(actions, self.spaces)], -1)

    def forward(self, inputs: torch.Tensor) -> torch.Tensor:
        """The logit log D - log(1 - D) of encoded pairs, shape (N,)."""
        return self.net(inputs).squeeze(-1)


def reward(logits: torch.Tensor, form: str) -> torch.Tensor:
    """The agent's reward from D's logit l, D = sigmoid(l).

    ``form`` is 'gail' or 'logit' (the module docstring):
    -log(1 - sigmoid(l)) = softplus(l), and log D - log(1 - D) = l.
    """
    if form == "gail":
        return F.softplus(logits)
    if form == "logit":
        return logits
    raise OneshotError(f"GAIL reward {form!r} is not one of {REWARDS}")


def update_discriminator(discriminator: Discriminator, optimizer: torch.optim.Optimizer,
                         agent: torch.Tensor, expert: torch.Tensor, config: GAILConfig,
                         rng: torch.Generator) -> float:
    """A few Adam steps of eq. 6.2's inner max: expert pairs to 1, the agent's to 0.

    Each step draws a minibatch of the rollout's pairs and as many demonstration
    pairs (with replacement: one demonstration holds at most T of them).
    """
    loss = torch.tensor(0.0)
    for _ in range(config.discriminator_steps):
        size = config.discriminator_minibatch
        fake = agent[torch.randint(len(agent), (size,), generator=rng)]
        real = expert[torch.randint(len(expert), (size,), generator=rng)]
        logits = discriminator(torch.cat([real, fake]))
        # eq. 6.2's inner max is the GAN's D loss, eq. 4.3
        loss = discriminator_loss(logits[:size, None], logits[size:, None])
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
    return loss.item()


class AdversarialReward:
    """TRPO's reward in GAIL: after each rollout, D's update, then the reward read off D.

    It is the learned reward of ``trpo.train``, which is all GAIL adds to TRPO.
    ``trpo.train`` makes it once the policy is drawn; D's minibatches then
    come from that run's random number generator ``rng``.
    """

    def __init__(self, config: GAILConfig, demos: Demonstrations, rng: torch.Generator):
        spaces = env_spaces(config.env_id)
        self.config = config
        self.discriminator = Discriminator(spaces, config.discriminator_hidden)
        self.optimizer = torch.optim.Adam(self.discriminator.parameters(),
                                          lr=config.discriminator_lr)
        data = prepare(demos)
        self.discriminator.state_mean.copy_(data.state_mean)
        self.discriminator.state_std.copy_(data.state_std)
        self.expert = torch.cat([data.states, data.expert_actions], -1)
        self.rng = rng

    def __call__(self, rollout: trpo.Rollout) -> tuple[torch.Tensor, dict]:
        pairs = rollout.rewards.numel()
        agent = self.discriminator.encode(
            torch.as_tensor(rollout.raw_observations).reshape(pairs, -1),
            rollout.actions.reshape(pairs, *rollout.actions.shape[2:]))
        d_loss = update_discriminator(self.discriminator, self.optimizer,
                                      agent, self.expert, self.config,
                                      self.rng)
        with torch.no_grad():
            agent_logits = self.discriminator(agent)
            expert_logits = self.discriminator(self.expert)
        rewards = reward(agent_logits, self.config.reward)
        return rewards.reshape(rollout.rewards.shape), {
            "d_agent": torch.sigmoid(agent_logits).mean().item(),
            "d_expert": torch.sigmoid(expert_logits).mean().item(),
            "d_loss": d_loss}


# --- training --------------------------------------------------------------------


@dataclass
class GAILResult:
    """A policy imitated by GAIL: TRPO's run on D's reward, and D."""

    config: GAILConfig
    agent: trpo.TRPOResult
    """The policy's networks, the learning curve and the cost.  Per iteration the curve
    holds the mean TRUE return of the episodes finished (reported, never learned from),
    D's mean output (after its update) on the rollout's pairs and on the demonstrations',
    D's loss, and TRPO's record."""
    discriminator: Discriminator

    def policy(self) -> trpo.ActorPolicy:
        """The deterministic policy (argmax, or the clipped mean) for ``evaluate``."""
        return self.agent.policy()


def train(config: GAILConfig, demos: Demonstrations, progress: bool = False,
          engine: trpo.Engine | None = None) -> GAILResult:
    """Imitate ``demos`` (one demonstration, or several) by GAIL; deterministic per seed.

    ``trpo.train`` draws the policy as it draws an expert's, then D
    (:class:`AdversarialReward`), and learns from D's reward, on ``engine``
    (``trpo.train``'s: None is chapter 2's plain functions).
    """
    check_demonstrations(demos, config.env_id)
    assert config.policy is not None  # GAILConfig.__post_init__ always fills it in
    agent = trpo.train(config.policy, progress=progress,
                       reward=partial(AdversarialReward, config, demos), engine=engine)
    assert isinstance(agent.learned_reward, AdversarialReward)  # the reward made just above
    return GAILResult(config, agent, agent.learned_reward.discriminator)


# --- saving the policy -------------------------------------------------------------


RETIRED_SETTINGS = {"gradient_penalty": 0.0}
"""GAIL settings older checkpoints record, each at the one value that behaves as today's code."""


def save_policy(result: GAILResult, path: str | Path, provenance: dict) -> None:
    """Write the imitating policy as a checkpoint of kind 'gail' (D is not kept)."""
    record = {"steps": result.agent.steps, "seconds": result.agent.seconds, **provenance}
    modules = trpo.policy_modules(result.agent.actor, result.agent.normalizer)
    save_checkpoint(path, "gail", result.config.env_id, asdict(result.config),
                    modules.state_dict(), record)


def load_policy(path: str | Path, env_id: str | None = None) -> trpo.ActorPolicy:
    """Rebuild a saved GAIL policy, checking the file first (``weights_only=True``).

    GAIL's settings are checked, and the policy is built by TRPO's own
    loader from the settings of the TRPO run inside.
    """
    record = read_checkpoint(path, "gail", env_id)
    settings = without_retired(dict(record["config"]), RETIRED_SETTINGS, path)
    policy = settings.pop("policy", None)
    try:
        if not isinstance(policy, dict):
            raise KeyError("policy")
        settings["discriminator_hidden"] = positive_sizes(
            settings.get("discriminator_hidden"), path, "discriminator_hidden")
        config = GAILConfig(**settings)
    except (TypeError, KeyError) as error:
        raise OneshotError(f"{path}: GAIL settings are not valid ({error})") from None
    if config.env_id != record["env_id"]:
        raise OneshotError(f"{path}: settings are for {config.env_id}, not {record['env_id']}")
    return trpo.policy_from_checkpoint(record, policy, path)
