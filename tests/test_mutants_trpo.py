"""TRPO's update, checked against the textbook formulas, computed here independently with
torch.distributions and an explicit Hessian: the log-probabilities and the KL of both
policy families, the natural-gradient step scaled to the trust region's edge, the line
search's shrinking, the value fit's minibatches and what ``improve`` hands them.
"""

import numpy as np
import pytest
import torch
from torch.distributions import Categorical, Normal, kl_divergence

from oneshot import trpo
from oneshot.envs import env_spaces

ENVS = ["CartPole-v1", "Pendulum-v1"]


def _actor(env_id: str, seed: int = 0) -> tuple[trpo.Actor, torch.Tensor]:
    torch.manual_seed(seed)
    spaces = env_spaces(env_id)
    actor = trpo.Actor(spaces, hidden=(3,), init_log_std=-0.3).double()
    obs = torch.randn(7, spaces.obs_dim, dtype=torch.float64)
    return actor, obs


def _policy(actor: trpo.Actor, obs: torch.Tensor):
    """pi_theta(.|s) as torch.distributions builds it from the actor's own network."""
    out = actor.net(obs)
    if actor.discrete:
        return Categorical(logits=out)
    return Normal(out, actor.log_std.exp())


def _log_prob(actor, obs, actions):
    log_prob = _policy(actor, obs).log_prob(actions)
    return log_prob if actor.discrete else log_prob.sum(-1)


def _kl_from(old, actor, obs):
    kl = kl_divergence(old, _policy(actor, obs))
    return (kl if actor.discrete else kl.sum(-1)).mean()


def _frozen(actor, obs):
    with torch.no_grad():
        policy = _policy(actor, obs)
    if actor.discrete:
        return Categorical(logits=policy.logits.detach())
    return Normal(policy.loc.detach(), policy.scale.detach())


def _batch(actor, obs):
    with torch.no_grad():
        actions = _policy(actor, obs).sample()
        log_probs = _log_prob(actor, obs, actions)
    advantages = torch.randn(len(obs), dtype=torch.float64)
    return {"obs": obs, "actions": actions, "advantages": advantages, "log_probs": log_probs}


def _flat(actor):
    return torch.nn.utils.parameters_to_vector(actor.parameters()).detach().clone()


def _kl_hessian(actor, obs, old):
    """The Fisher matrix: the Hessian of the mean KL from ``old``, in the flat parameters."""
    names = [name for name, _ in actor.named_parameters()]
    shapes = [p.shape for p in actor.parameters()]

    def kl_at(vector):
        pieces = torch.split(vector, [int(np.prod(shape)) for shape in shapes])
        weights = {n: p.view(s) for n, p, s in zip(names, pieces, shapes, strict=True)}
        out = torch.func.functional_call(actor.net, {
            n.removeprefix("net."): w for n, w in weights.items() if n.startswith("net.")}, (obs,))
        new = (Categorical(logits=out) if actor.discrete
               else Normal(out, weights["log_std"].exp()))
        kl = kl_divergence(old, new)
        return (kl if actor.discrete else kl.sum(-1)).mean()

    return torch.autograd.functional.hessian(kl_at, _flat(actor))


@pytest.mark.parametrize("env_id", ENVS)
def test_log_probabilities_and_kl_are_those_of_the_policy_distribution(env_id):
    actor, obs = _actor(env_id)
    old = _frozen(actor, obs)
    old_params = actor.distribution(obs).detach()
    old_log_std = None if actor.discrete else actor.log_std.detach().clone()
    actions = old.sample()
    torch.testing.assert_close(actor.log_prob(actor.distribution(obs), actions),
                               _log_prob(actor, obs, actions))
    with torch.no_grad():  # a new policy, the mean and the spread both moved
        for parameter in actor.parameters():
            parameter.add_(0.3 * torch.randn_like(parameter))
    expected = kl_divergence(old, _policy(actor, obs))
    expected = expected if actor.discrete else expected.sum(-1)
    torch.testing.assert_close(actor.kl(old_params, actor.distribution(obs), old_log_std),
                               expected)
    torch.testing.assert_close(trpo.mean_kl(actor, obs, old_params, old_log_std),
                               expected.mean())


@pytest.mark.parametrize("env_id", ENVS)
def test_the_surrogate_is_the_mean_probability_ratio_times_the_advantage(env_id):
    actor, obs = _actor(env_id)
    batch = _batch(actor, obs)
    args = (actor, obs, batch["actions"], batch["advantages"], batch["log_probs"])
    torch.testing.assert_close(trpo.surrogate(*args), batch["advantages"].mean())
    with torch.no_grad():
        for parameter in actor.parameters():
            parameter.add_(0.2 * torch.randn_like(parameter))
    ratio = torch.exp(_log_prob(actor, obs, batch["actions"]) - batch["log_probs"])
    torch.testing.assert_close(trpo.surrogate(*args), (ratio * batch["advantages"]).mean())


def test_conjugate_gradient_takes_the_textbook_first_steps():
    generator = torch.Generator().manual_seed(1)
    m = torch.randn(5, 5, generator=generator, dtype=torch.float64)
    a = m @ m.T + torch.eye(5, dtype=torch.float64)
    b = torch.randn(5, generator=generator, dtype=torch.float64)
    # one iteration is the exact line minimisation along b, the steepest descent step
    one = trpo.conjugate_gradient(lambda v: a @ v, b, iterations=1)
    torch.testing.assert_close(one, (b @ b) / (b @ a @ b) * b)
    # two are the minimiser of x^T A x / 2 - b^T x over the Krylov space span{b, A b}
    basis = torch.stack([b, a @ b], 1)
    coefficients = torch.linalg.solve(basis.T @ a @ basis, basis.T @ b)
    torch.testing.assert_close(trpo.conjugate_gradient(lambda v: a @ v, b, iterations=2),
                               basis @ coefficients)


def test_conjugate_gradient_stops_once_the_residual_vanishes():
    calls = []

    def identity(vector):
        calls.append(1)
        return vector

    b = torch.tensor([3.0, -4.0], dtype=torch.float64)
    torch.testing.assert_close(trpo.conjugate_gradient(identity, b, iterations=10), b)
    assert len(calls) == 1


@pytest.mark.parametrize("env_id", ENVS)
def test_a_policy_update_is_the_natural_gradient_step_scaled_to_the_trust_region(env_id):
    actor, obs = _actor(env_id)
    batch = _batch(actor, obs)
    old = _frozen(actor, obs)
    before = _flat(actor)
    config = trpo.TRPOConfig(env_id, max_kl=1e-3, damping=0.1, cg_iterations=before.numel(),
                             backtrack_steps=10, backtrack_ratio=0.8)

    def surrogate_at():
        ratio = torch.exp(_log_prob(actor, obs, batch["actions"]) - batch["log_probs"])
        return (ratio * batch["advantages"]).mean()

    gradient = torch.cat([g.reshape(-1) for g in
                          torch.autograd.grad(surrogate_at(), list(actor.parameters()))])
    fisher = _kl_hessian(actor, obs, old) + 0.1 * torch.eye(before.numel(), dtype=torch.float64)
    direction = torch.linalg.solve(fisher, gradient)
    full_step = torch.sqrt(2 * 1e-3 / (direction @ fisher @ direction)) * direction

    stats = trpo.update_policy(actor, batch, config)

    assert stats["accepted"]
    torch.testing.assert_close(_flat(actor) - before, 0.8 ** stats["shrinks"] * full_step)
    with torch.no_grad():
        kl = _kl_from(old, actor, obs).item()
        assert surrogate_at().item() > batch["advantages"].mean().item()
    assert stats["kl"] == pytest.approx(kl) and kl <= 1e-3


def test_line_search_takes_the_first_safe_shrink_and_reports_it():
    actor, _ = _actor("CartPole-v1")
    before = _flat(actor)
    step = torch.ones_like(before)
    # the KL of a try is its distance from theta_old; only the third try (k = 2) is inside
    accepted, shrinks = trpo.line_search(
        actor, step, lambda: (_flat(actor) - before).sum(),
        lambda: (_flat(actor) - before).norm(), max_kl=0.3 * step.norm().item(),
        steps=5, ratio=0.5)
    assert (accepted, shrinks) == (True, 2)
    torch.testing.assert_close(_flat(actor), before + 0.25 * step)


def test_line_search_that_finds_no_safe_step_says_so_after_every_try():
    actor, _ = _actor("CartPole-v1")
    before = _flat(actor)
    tries = []

    def kl():
        tries.append((_flat(actor) - before).norm().item())
        return torch.tensor(1.0)

    accepted, shrinks = trpo.line_search(actor, torch.ones_like(before), lambda: torch.tensor(0.0),
                                         kl, max_kl=0.5, steps=4, ratio=0.5)
    assert (accepted, shrinks) == (False, 4)
    np.testing.assert_allclose(tries, [before.numel() ** 0.5 * 0.5**k for k in range(4)])
    torch.testing.assert_close(_flat(actor), before)


class _Constant(torch.nn.Module):
    """V(s) = b for every state, one weight, and a record of the states it is asked about."""

    def __init__(self):
        super().__init__()
        self.b = torch.nn.Parameter(torch.zeros(1))
        self.seen: list[torch.Tensor] = []

    def forward(self, obs):
        self.seen.append(obs[:, 0].detach().clone())
        return self.b.expand(len(obs), 1)


def test_the_value_fit_descends_the_squared_error_over_every_state_each_epoch():
    obs = torch.arange(10.0).reshape(10, 1)
    targets = torch.arange(10.0) * 0.5 + 1.0
    critic = _Constant()
    optimizer = torch.optim.SGD(critic.parameters(), lr=0.1)
    config = trpo.TRPOConfig("CartPole-v1", value_epochs=3, value_minibatch=4)
    loss = trpo.update_value(critic, optimizer, obs, targets, config,
                             torch.Generator().manual_seed(0))
    assert [len(seen) for seen in critic.seen] == [4, 4, 2] * 3
    for epoch in range(3):
        visited = torch.cat(critic.seen[3 * epoch: 3 * epoch + 3])
        assert sorted(visited.tolist()) == list(range(10))
    # replay the nine minibatches by hand: b <- b - lr * d/db mean((b - t)^2)
    b, last = 0.0, None
    for seen in critic.seen:
        t = targets[seen.long()]
        last = ((b - t) ** 2).mean().item()
        b -= 0.1 * 2 * (b - t).mean().item()
    assert critic.b.item() == pytest.approx(b, abs=1e-6)
    assert loss == pytest.approx(last, abs=1e-6)


def test_with_no_epochs_the_critic_is_left_as_it_is():
    critic = _Constant()
    config = trpo.TRPOConfig("CartPole-v1", value_epochs=0)
    loss = trpo.update_value(critic, torch.optim.SGD(critic.parameters(), lr=0.1),
                             torch.zeros(4, 1), torch.ones(4), config, torch.Generator())
    assert loss == 0.0 and critic.b.item() == 0.0 and not critic.seen


@pytest.mark.parametrize("action_shape", [(), (1,)])
def test_improve_hands_trpo_standardised_advantages_and_the_critic_gae_targets(
        monkeypatch, action_shape):
    steps, envs = 6, 2
    generator = torch.Generator().manual_seed(0)
    rollout = trpo.Rollout(
        observations=torch.randn(steps, envs, 4, generator=generator),
        actions=torch.randn(steps, envs, *action_shape, generator=generator),
        log_probs=torch.full((steps, envs), -0.7), rewards=torch.rand(steps, envs),
        terminated=torch.zeros(steps, envs), ended=torch.zeros(steps, envs),
        next_observations=torch.randn(steps, envs, 4, generator=generator),
        raw_observations=np.zeros((steps, envs, 4), dtype=np.float32))
    rollout.terminated[3, 1] = rollout.ended[3, 1] = 1.0
    critic = trpo.mlp([4, 5, 1])
    seen = {}

    def policy_step(actor, batch, config):
        seen["batch"] = batch
        return {"accepted": True, "shrinks": 0, "kl": 0.0}

    def value_fit(critic, optimizer, obs, targets, config, rng):
        seen["value"] = (obs, targets, rng)
        return 1.5

    monkeypatch.setattr(trpo, "update_policy", policy_step)
    monkeypatch.setattr(trpo, "update_value", value_fit)
    config = trpo.TRPOConfig("CartPole-v1", gamma=0.9, gae_lambda=0.8)
    stats = trpo.improve(None, critic, None, rollout, config, generator)
    assert stats == {"accepted": True, "shrinks": 0, "kl": 0.0, "value_loss": 1.5}

    with torch.no_grad():
        values = critic(rollout.observations).squeeze(-1)
        next_values = critic(rollout.next_observations).squeeze(-1)
    advantages, targets = trpo.gae(rollout.rewards, values, next_values, rollout.terminated,
                                   rollout.ended, 0.9, 0.8)
    batch = seen["batch"]
    torch.testing.assert_close(batch["obs"], rollout.observations.reshape(12, 4))
    torch.testing.assert_close(batch["actions"], rollout.actions.reshape(12, *action_shape))
    torch.testing.assert_close(batch["log_probs"], rollout.log_probs.reshape(12))
    flat = advantages.reshape(-1)
    torch.testing.assert_close(batch["advantages"], (flat - flat.mean()) / flat.std())
    torch.testing.assert_close(seen["value"][0], batch["obs"])
    torch.testing.assert_close(seen["value"][1], targets.reshape(-1))
    assert seen["value"][2] is generator  # the run's own draws, so a seed repeats


def test_advantages_are_standardised_within_the_batch():
    x = torch.tensor([1.0, 2.0, 4.0, 9.0])
    scaled = trpo.normalize(x)
    torch.testing.assert_close(scaled, (x - x.mean()) / x.std())
    assert scaled.mean().abs() < 1e-6 and scaled.std() == pytest.approx(1.0, abs=1e-6)
    assert torch.isfinite(trpo.normalize(torch.full((3,), 2.0))).all()
