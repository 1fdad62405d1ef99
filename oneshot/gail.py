"""Generative adversarial imitation learning from one demonstration (chapter 6, "Beyond the paper").

GAIL {Ho and Ermon 2016} matches occupancy measures: the distribution of the
state-action pairs (s, a) a policy visits when it acts in the environment,
against the expert's.  A discriminator D(s, a), the probability that (s, a) is
the expert's (the sign convention of ``oneshot.gan``), and the policy pi play

    min_pi max_D  E_E[log D(s, a)] + E_pi[log(1 - D(s, a))]                (eq. 6.1)

D is fitted by binary cross-entropy, expert pairs labelled 1 and the agent's
pairs labelled 0, on the demonstration against the agent's latest rollout.
The policy cannot differentiate through the environment, so it is improved by
reinforcement learning, here the TRPO of chapter 2 unchanged, with the
environment's reward replaced by one read off D:

    gail:   r(s, a) = -log(1 - D(s, a))                                     (eq. 6.2)
    logit:  r(s, a) =  log D(s, a) - log(1 - D(s, a))                        (eq. 6.3)

Both grow with D.  Eq. 6.2, Ho and Ermon's, is always positive, so where an
episode can end early (CartPole's pole falls) every step survived earns
something and a positive reward per step is by itself a reason to stay alive:
the reward carries a survival bonus that has nothing to do with the expert.
Eq. 6.3, the logit of D, is zero where D cannot tell agent from expert,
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

What was measured (100 evaluation episodes on the fixed seeds, the shipped
demonstration, seeds 0 to 4):

- CartPole-v1, the defaults (D 16 steps on 512 pairs, the expert's TRPO
  settings, 200,704 steps): 500.0 on every seed, alone or with the mirror
  image; this is the reproduction's row (chapter 6).  The 'logit' reward
  scores 9.1 to 9.3, below a random policy's 22.7: the agent learns to drop
  the pole at once, eq. 6.3's bias at work, so 'gail' is the default.  With
  a weaker D (8 steps on 256 pairs) returns reached 500 and then swung: the
  demonstration's cart drifts left (x from 0 to -1.6 in 500 steps), and an
  agent drawn towards those positions rushes left and leaves the track after
  some 130 steps.  A smaller trust region (max_kl 0.01) and a gradient penalty
  were tried in single sweeps; neither is needed at the default budget.
- Pendulum-v1, 2,002,944 steps: -240.4 over the five seeds (-211.7 to
  -289.4), -219.3 (-187.3 to -246.7) with the mirror image; the expert scores
  -155.3, the paper's GAN -313.35.  Without early termination the two rewards
  do alike (seed 0: -209.4 'logit', -211.7 'gail'); a gradient penalty of 0.1
  did worse on seed 0 (-258.3).
"""

import time
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn
from tqdm.auto import tqdm

from oneshot import trpo
from oneshot.checkpoints import load_weights, read_checkpoint, save_checkpoint
from oneshot.envs import EnvSpaces, env_spaces, make_vector_env, seed_everything
from oneshot.errors import OneshotError
from oneshot.gan import Demonstrations, as_list, discriminator_loss, prepare, to_unit
from oneshot.nets import mlp
from oneshot.trpo import TRPOConfig

REWARDS = ("gail", "logit")


@dataclass(frozen=True)
class GAILConfig:
    """Every setting of one GAIL run; saved with the policy it produced."""

    env_id: str
    total_steps: int = 300_000
    """Environment steps to train for, summed over the parallel environments."""
    reward: str = "gail"
    """The reward read off D: 'gail' (eq. 6.2) or 'logit' (eq. 6.3)."""
    discriminator_hidden: tuple[int, ...] = (32, 32)
    """Hidden layers of D (the paper's 2 x 32)."""
    discriminator_lr: float = 3e-4
    """Adam's learning rate for D (the paper's 0.0003)."""
    discriminator_steps: int = 16
    """Adam steps on D per TRPO iteration, each on fresh minibatches."""
    discriminator_minibatch: int = 512
    """Agent pairs, and as many expert pairs, in one of D's minibatches."""
    gradient_penalty: float = 0.0
    """Weight of E||grad D's logit||^2 at points between expert and agent pairs (0: none);
    it keeps D smooth, so the reward it pays does not jump from one iteration to the next."""
    seed: int = 0
    policy: TRPOConfig | None = None
    """The policy's TRPO settings; None means ``trpo.default_config(env_id)``.  Its
    env_id, total_steps and seed are always this config's."""

    def __post_init__(self) -> None:
        if self.reward not in REWARDS:
            raise OneshotError(f"GAIL reward {self.reward!r} is not one of {REWARDS}")
        checks = {
            "total_steps": self.total_steps >= 1, "discriminator_lr": self.discriminator_lr > 0,
            "discriminator_steps": self.discriminator_steps >= 0,
            "discriminator_minibatch": self.discriminator_minibatch >= 1,
            "gradient_penalty": self.gradient_penalty >= 0,
            "discriminator_hidden": len(self.discriminator_hidden) >= 1
            and min(self.discriminator_hidden) >= 1,
        }
        if bad := [name for name, ok in checks.items() if not ok]:
            raise OneshotError(f"GAIL setting {bad[0]}={getattr(self, bad[0])!r} is out of range")
        policy = self.policy or trpo.default_config(self.env_id)
        # frozen: the one place the nested settings are made consistent with ours
        object.__setattr__(self, "policy", replace(
            policy, env_id=self.env_id, total_steps=self.total_steps, seed=self.seed))


# Settings found in chapter 6's measurements; any other environment starts from the defaults.
TUNED: dict[str, dict] = {
    "CartPole-v1": dict(total_steps=200_000),
    "Pendulum-v1": dict(total_steps=2_000_000),
}


def default_config(env_id: str, **overrides) -> GAILConfig:
    """The tuned settings for ``env_id``, with ``overrides`` applied.

    An override that is not a GAIL setting is a TRPO one, e.g. ``max_kl=0.02``.
    """
    env_spaces(env_id)
    settings = {**TUNED.get(env_id, {}), **overrides}
    own = {f.name for f in fields(GAILConfig)}
    policy = {k: settings.pop(k) for k in list(settings) if k not in own}
    if unknown := sorted(set(policy) - {f.name for f in fields(TRPOConfig)}):
        raise OneshotError(f"{unknown[0]!r} is neither a GAIL nor a TRPO setting")
    base = settings.pop("policy", None) or trpo.default_config(env_id)
    return GAILConfig(env_id, **settings, policy=replace(base, **policy))


# --- the discriminator -----------------------------------------------------------


class Discriminator(nn.Module):
    """D(s, a) = sigmoid(logit), on raw states standardised by the demonstrations' statistics.

    Actions are encoded as in ``oneshot.gan``: one-hot for ``Discrete``, the
    bounds mapped to [-1, 1] for ``Box``.  The agent's Gaussian sample is
    clipped first, so D judges the torque the environment applied, the same
    kind of action the demonstration holds.
    """

    def __init__(self, spaces: EnvSpaces, hidden: tuple[int, ...]):
        super().__init__()
        self.spaces = spaces
        self.net = mlp([spaces.obs_dim + spaces.act_dim, *hidden, 1])
        self.register_buffer("state_mean", torch.zeros(spaces.obs_dim))
        self.register_buffer("state_std", torch.ones(spaces.obs_dim))

    def encode(self, observations: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        """D's input for raw states (N, obs_dim) and the agent's actions (N,) or (N, act_dim)."""
        states = (observations - self.state_mean) / self.state_std
        if self.spaces.discrete:
            encoded = F.one_hot(actions.long(), self.spaces.act_dim).float()
        else:
            low = torch.as_tensor(self.spaces.action_low)
            high = torch.as_tensor(self.spaces.action_high)
            encoded = to_unit(torch.clamp(actions, low, high), self.spaces)
        return torch.cat([states, encoded], -1)

    def forward(self, inputs: torch.Tensor) -> torch.Tensor:
        """The logit log D - log(1 - D) of encoded pairs, shape (N,)."""
        return self.net(inputs).squeeze(-1)


def reward(logits: torch.Tensor, form: str) -> torch.Tensor:
    """The agent's reward from D's logit l, D = sigmoid(l) (eqs. 6.2 and 6.3).

    -log(1 - sigmoid(l)) = softplus(l), and log D - log(1 - D) = l.
    """
    if form == "gail":
        return F.softplus(logits)
    if form == "logit":
        return logits
    raise OneshotError(f"GAIL reward {form!r} is not one of {REWARDS}")


def update_discriminator(discriminator: Discriminator, optimizer, agent: torch.Tensor,
                         expert: torch.Tensor, config: GAILConfig,
                         generator: torch.Generator) -> float:
    """A few Adam steps of eq. 6.1's inner max: expert pairs to 1, the agent's to 0.

    Each step draws a minibatch of the rollout's pairs and as many demonstration
    pairs (with replacement: one demonstration holds at most T of them), plus,
    if asked, a zero-centred penalty on the squared norm of D's input gradient
    at random points on the segments between the two.
    """
    loss = torch.tensor(0.0)
    for _ in range(config.discriminator_steps):
        size = config.discriminator_minibatch
        fake = agent[torch.randint(len(agent), (size,), generator=generator)]
        real = expert[torch.randint(len(expert), (size,), generator=generator)]
        logits = discriminator(torch.cat([real, fake]))
        loss = discriminator_loss(logits[:size, None], logits[size:, None])  # eq. 6.1, as eq. 4.1
        if config.gradient_penalty:
            mix = torch.rand(size, 1, generator=generator)
            between = (mix * real + (1 - mix) * fake).requires_grad_(True)
            grad, = torch.autograd.grad(discriminator(between).sum(), between, create_graph=True)
            loss = loss + config.gradient_penalty * (grad.norm(dim=-1) ** 2).mean()
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
    return loss.item()


# --- training --------------------------------------------------------------------


@dataclass
class GAILResult:
    """A policy imitated by GAIL: its networks, D, the learning curve and the cost."""

    config: GAILConfig
    actor: trpo.Actor
    normalizer: trpo.ObservationNormalizer
    discriminator: Discriminator
    curve: list[dict] = field(default_factory=list)
    """Per iteration: env steps, wall seconds, the mean TRUE return of the episodes
    finished (reported, never learned from), the mean D (after its update) on the
    rollout's pairs and on the demonstrations', D's loss, TRPO's KL and acceptance."""
    steps: int = 0
    seconds: float = 0.0

    def policy(self) -> trpo.ExpertPolicy:
        """The deterministic policy (argmax, or the clipped mean) for ``evaluate``."""
        return trpo.ExpertPolicy(env_spaces(self.config.env_id), self.actor, self.normalizer)


def train(config: GAILConfig, demos: Demonstrations, progress: bool = False) -> GAILResult:
    """Imitate ``demos`` (one demonstration, or several) by GAIL; deterministic per seed."""
    demos = as_list(demos)
    if not demos:
        raise OneshotError("no demonstration to learn from")
    if wrong := [d.env_id for d in demos if d.env_id != config.env_id]:
        raise OneshotError(f"the demonstration is for {wrong[0]}, not {config.env_id}")
    policy_config = config.policy
    spaces = env_spaces(config.env_id)
    seed_everything(config.seed)
    generator = torch.Generator().manual_seed(config.seed)
    actor = trpo.Actor(spaces, policy_config.hidden, policy_config.init_log_std)
    critic = mlp([spaces.obs_dim, *policy_config.hidden, 1])
    optimizer = torch.optim.Adam(critic.parameters(), lr=policy_config.value_lr)
    normalizer = trpo.ObservationNormalizer(spaces.obs_dim, policy_config.normalize_observations)
    discriminator = Discriminator(spaces, config.discriminator_hidden)
    d_optimizer = torch.optim.Adam(discriminator.parameters(), lr=config.discriminator_lr)
    data = prepare(demos)
    discriminator.state_mean.copy_(data.state_mean)
    discriminator.state_std.copy_(data.state_std)
    expert = torch.cat([data.states, data.expert_actions], -1)

    num_envs = policy_config.num_envs
    envs = make_vector_env(config.env_id, num_envs)
    obs, _ = envs.reset(seed=[config.seed * 1000 + i for i in range(num_envs)])
    normalizer.update(obs)
    running_returns = np.zeros(num_envs)
    batch_size = num_envs * policy_config.rollout_steps
    updates = -(-config.total_steps // batch_size)
    result = GAILResult(config, actor, normalizer, discriminator)
    bar = tqdm(total=updates * batch_size, desc=f"GAIL {config.env_id}", unit="step",
               disable=not progress)
    start = time.perf_counter()
    for _ in range(updates):
        rollout, obs = trpo.collect_rollout(envs, obs, actor, normalizer,
                                            policy_config.rollout_steps, spaces, running_returns)
        result.steps += batch_size
        normalizer.update(rollout.raw_observations)
        agent = discriminator.encode(
            torch.as_tensor(rollout.raw_observations).reshape(batch_size, -1),
            rollout.actions.reshape(batch_size, *rollout.actions.shape[2:]))
        d_loss = update_discriminator(discriminator, d_optimizer, agent, expert, config,
                                      generator)
        with torch.no_grad():
            agent_logits, expert_logits = discriminator(agent), discriminator(expert)
        # the only rewards TRPO sees: the environment's are overwritten here
        learned = reward(agent_logits, config.reward).reshape(rollout.rewards.shape)
        stats = trpo.improve(actor, critic, optimizer, replace(rollout, rewards=learned),
                             policy_config, generator)
        episodes = rollout.episode_returns
        result.curve.append({
            "steps": result.steps, "seconds": time.perf_counter() - start,
            "episodes": len(episodes),
            "mean_return": float(np.mean(episodes)) if episodes else None,
            "d_agent": torch.sigmoid(agent_logits).mean().item(),
            "d_expert": torch.sigmoid(expert_logits).mean().item(),
            "d_loss": d_loss, "kl": stats["kl"], "accepted": stats["accepted"],
        })
        bar.update(batch_size)
        if episodes:
            bar.set_postfix(mean_return=f"{np.mean(episodes):.1f}", refresh=False)
    bar.close()
    envs.close()
    result.seconds = time.perf_counter() - start
    return result


# --- saving the policy -------------------------------------------------------------


def save_policy(result: GAILResult, path: str | Path, provenance: dict) -> None:
    """Write the imitating policy as a checkpoint of kind 'gail' (D is not kept)."""
    record = {"steps": result.steps, "seconds": result.seconds, **provenance}
    modules = trpo.policy_modules(result.actor, result.normalizer)
    save_checkpoint(path, "gail", result.config.env_id, asdict(result.config),
                    modules.state_dict(), record)


def load_policy(path: str | Path, env_id: str | None = None) -> trpo.ExpertPolicy:
    """Rebuild a saved GAIL policy, checking the file first (``weights_only=True``)."""
    record = read_checkpoint(path, "gail", env_id)
    try:
        settings = dict(record["config"])
        policy = dict(settings.pop("policy"))
        policy["hidden"] = tuple(policy["hidden"])
        settings["discriminator_hidden"] = tuple(settings["discriminator_hidden"])
        config = GAILConfig(**settings, policy=TRPOConfig(**policy))
    except (TypeError, KeyError, ValueError) as error:
        raise OneshotError(f"{path}: GAIL settings are not valid ({error})") from None
    if config.env_id != record["env_id"]:
        raise OneshotError(f"{path}: settings are for {config.env_id}, not {record['env_id']}")
    spaces = env_spaces(config.env_id)
    policy_config = config.policy
    actor = trpo.Actor(spaces, policy_config.hidden, policy_config.init_log_std)
    normalizer = trpo.ObservationNormalizer(spaces.obs_dim, policy_config.normalize_observations)
    load_weights(trpo.policy_modules(actor, normalizer), record["state_dict"], path)
    return trpo.ExpertPolicy(spaces, actor, normalizer, record["provenance"])
