"""The fast TRPO (oneshot.fast.trpo) against the plain one (oneshot.trpo), piece by piece.

Each piece gets the same inputs as its plain counterpart and must give the same numbers
within tolerances: float32 rounding for one pass, up to a few percent where conjugate
gradient amplifies it.  The network's passes against autograd, F v and the gradient against
the plain double-backward, the line search's decisions, the value fit's Adam (eager and
compiled), GAE, the sampler's draws and flags, two whole updates; last, both trainers must
learn CartPole alike.
"""

import copy
from dataclasses import replace

import numpy as np
import pytest
import torch
from torch import nn

from oneshot import trpo
from oneshot.envs import env_spaces, make_vector_env, seed_everything
from oneshot.evaluate import training_resets
from oneshot.fast import trpo as fast

ENVS = ["CartPole-v1", "Pendulum-v1", "Hopper-v5"]
"""Two actions, one torque, three torques: every branch of the policy's distribution."""


def _relative(a: torch.Tensor, b: torch.Tensor) -> float:
    return ((a - b).norm() / b.norm()).item()


def _setup(env_id: str, seed: int = 3):
    """A fresh actor and critic, and a first rollout from the plain sampler."""
    config = trpo.default_config(env_id, seed=seed)
    spaces = env_spaces(env_id)
    seed_everything(seed)
    actor = trpo.Actor(spaces, config.hidden, config.init_log_std)
    critic = trpo.mlp([spaces.obs_dim, *config.hidden, 1])
    normalizer = trpo.ObservationNormalizer(spaces.obs_dim)
    envs = make_vector_env(env_id, config.num_envs)
    obs, _ = envs.reset(seed=training_resets(seed, config.num_envs))
    normalizer.update(obs)
    rollout, _ = trpo.collect_rollout(envs, obs, actor, normalizer, config.rollout_steps,
                                      spaces, np.zeros(config.num_envs))
    n = rollout.rewards.numel()
    batch = {"obs": rollout.observations.reshape(n, -1),
             "actions": rollout.actions.reshape(n, *rollout.actions.shape[2:]),
             "log_probs": rollout.log_probs.reshape(-1),
             "advantages": trpo.normalize(torch.randn(n, generator=torch.Generator()
                                                      .manual_seed(seed)))}
    return config, actor, critic, batch


@pytest.fixture(scope="module", params=ENVS)
def case(request):
    return _setup(request.param)


# --- the network's passes -----------------------------------------------------------------


def test_the_flat_network_is_the_mlp_and_its_passes_are_autograds():
    torch.manual_seed(0)
    mlp = trpo.mlp([3, 16, 8, 2])
    network = fast.network_of(mlp)
    flat = nn.utils.parameters_to_vector(mlp.parameters()).detach()
    x = torch.randn(50, 3)
    outputs = network.forward(flat, x)
    assert network.count == len(flat) and torch.allclose(outputs[-1], mlp(x), atol=1e-6)

    def through_mlp(weights: torch.Tensor) -> torch.Tensor:  # the plain network, autograd's
        shapes = {name: p.shape for name, p in mlp.named_parameters()}
        sizes = [shape.numel() for shape in shapes.values()]
        params = {name: piece.view(shapes[name])
                  for name, piece in zip(shapes, weights.split(sizes), strict=True)}
        return torch.func.functional_call(mlp, params, (x,))

    vector, cotangent = torch.randn_like(flat), torch.randn(50, 2)
    _, expected_tangent = torch.func.jvp(through_mlp, (flat,), (vector,))
    tangent = network.tangent(flat, outputs, network.slopes(outputs), vector)
    assert _relative(tangent, expected_tangent) < 1e-5
    expected_grad = torch.func.vjp(through_mlp, flat)[1](cotangent)[0]
    grad = network.backward(flat, outputs, network.slopes(outputs), cotangent)
    assert _relative(grad, expected_grad) < 1e-5
    # passes written into kept buffers give the same numbers
    room = fast.Room(network, 50)
    kept = network.forward(flat, x, room.outputs)
    slopes = network.slopes(kept, room.slopes)
    assert kept[-1].data_ptr() == room.outputs[-1].data_ptr()
    assert torch.equal(kept[-1], outputs[-1])
    assert torch.equal(network.tangent(flat, kept, slopes, vector, room.tangent), tangent)
    assert torch.equal(network.backward(flat, kept, slopes, cotangent, room.backward), grad)


# --- the policy step ----------------------------------------------------------------------


def test_the_fisher_product_and_the_gradient_are_the_plain_ones(case):
    config, actor, _, batch = case
    obs = batch["obs"]
    with torch.no_grad():
        old_params = actor.distribution(obs)
    old_log_std = None if actor.discrete else actor.log_std.detach().clone()
    plain = trpo.fisher_vector_product(actor, obs, old_params, old_log_std, config.damping)
    old = fast.OldPolicy(actor, obs, config.damping)
    for seed in range(3):
        vector = torch.randn(old.network.count + old.spread,
                             generator=torch.Generator().manual_seed(seed))
        assert _relative(old.fisher_product(vector), plain(vector)) < 1e-5

    params = list(actor.parameters())
    objective = trpo.surrogate(actor, obs, batch["actions"], batch["advantages"],
                               batch["log_probs"])
    expected = trpo.flat_grad(objective, params)
    gradient, before = old.surrogate_gradient(batch["actions"], batch["advantages"],
                                              batch["log_probs"])
    assert _relative(gradient, expected) < 1e-5
    assert before.item() == pytest.approx(objective.item(), abs=1e-6)


def test_the_surrogate_and_kl_of_a_try_are_the_plain_ones(case):
    config, actor, _, batch = case
    obs, actions = batch["obs"], batch["actions"]
    with torch.no_grad():
        old_params = actor.distribution(obs)
    old_log_std = None if actor.discrete else actor.log_std.detach().clone()
    old = fast.OldPolicy(actor, obs, config.damping)
    moved = copy.deepcopy(actor)
    start = nn.utils.parameters_to_vector(actor.parameters()).detach()
    trial = start + 0.05 * torch.randn(len(start), generator=torch.Generator().manual_seed(1))
    nn.utils.vector_to_parameters(trial, moved.parameters())
    surrogate, kl = old.surrogate_and_kl(trial, actions, batch["advantages"],
                                         batch["log_probs"])
    with torch.no_grad():
        assert surrogate.item() == pytest.approx(trpo.surrogate(
            moved, obs, actions, batch["advantages"], batch["log_probs"]).item(), abs=1e-5)
        plain_kl = trpo.mean_kl(moved, obs, old_params, old_log_std).item()
    assert plain_kl > 1e-4 and kl.item() == pytest.approx(plain_kl, rel=1e-4)


def test_a_policy_step_moves_like_the_plain_one(case):
    config, actor, _, batch = case
    plain_actor, fast_actor = copy.deepcopy(actor), copy.deepcopy(actor)
    plain = trpo.update_policy(plain_actor, batch, config)
    quick = fast.update_policy(fast_actor, batch, config)
    assert plain["accepted"] and quick["accepted"] and plain["shrinks"] == quick["shrinks"]
    # conjugate gradient amplifies rounding along F's flattest directions: Pendulum's
    # steps differ by a few parts in a thousand, its KLs by about one percent
    assert quick["kl"] == pytest.approx(plain["kl"], rel=3e-2)
    start = nn.utils.parameters_to_vector(actor.parameters())
    plain_step = nn.utils.parameters_to_vector(plain_actor.parameters()) - start
    fast_step = nn.utils.parameters_to_vector(fast_actor.parameters()) - start
    assert _relative(fast_step, plain_step) < 3e-2


def test_a_step_outside_the_trust_region_at_every_try_is_refused(monkeypatch):
    config, actor, _, batch = _setup("Pendulum-v1")
    tries = []

    def too_far(self, vector, *args):  # every try reports a KL past the bound
        tries.append(vector.clone())
        return torch.tensor(1.0), torch.tensor(10 * config.max_kl)

    monkeypatch.setattr(fast.OldPolicy, "surrogate_and_kl", too_far)
    moved = copy.deepcopy(actor)
    stats = fast.update_policy(moved, batch, config)
    assert stats == {"accepted": False, "shrinks": config.backtrack_steps, "kl": 0.0}
    start = nn.utils.parameters_to_vector(actor.parameters())
    assert len(tries) == config.backtrack_steps and (tries[0] - start).norm() > 1e-3
    assert torch.equal(nn.utils.parameters_to_vector(moved.parameters()), start)


def test_a_full_step_past_the_bound_is_shrunk_like_the_plain_search():
    # undamped and wide, the quadratic model of the KL underestimates it at the full step
    # (a Gaussian's KL grows faster than quadratically in its log std): the plain search
    # shrinks the step, and the fast one must shrink it as often, to the same place
    config, actor, _, batch = _setup("Hopper-v5")
    wide = replace(config, max_kl=0.2, damping=0.0)
    plain_actor, fast_actor = copy.deepcopy(actor), copy.deepcopy(actor)
    plain = trpo.update_policy(plain_actor, batch, wide)
    quick = fast.update_policy(fast_actor, batch, wide)
    assert plain["accepted"] and plain["shrinks"] > 0, plain
    assert quick["accepted"] and quick["shrinks"] == plain["shrinks"]
    assert quick["kl"] <= wide.max_kl and quick["kl"] == pytest.approx(plain["kl"], rel=1e-2)


# --- the value fit and GAE ----------------------------------------------------------------


def test_the_value_fit_is_the_plain_one(case):
    config, _, critic, batch = case
    targets = torch.randn(len(batch["obs"]), generator=torch.Generator().manual_seed(2))
    plain_critic = copy.deepcopy(critic)
    optimizer = torch.optim.Adam(plain_critic.parameters(), lr=config.value_lr, foreach=True)
    plain_loss = trpo.update_value(plain_critic, optimizer, batch["obs"], targets, config,
                                   torch.Generator().manual_seed(0))
    quick = fast.Critic(copy.deepcopy(critic), config.value_lr)
    fast_loss = fast.update_value(quick, batch["obs"], targets, config,
                                  torch.Generator().manual_seed(0))
    assert quick.steps == config.value_epochs * -(-len(targets) // config.value_minibatch)
    assert fast_loss == pytest.approx(plain_loss, rel=1e-4)
    plain_weights = nn.utils.parameters_to_vector(plain_critic.parameters())
    # the fit writes its weights back into the critic it was made from
    assert torch.equal(nn.utils.parameters_to_vector(quick.module.parameters()), quick.flat)
    start = nn.utils.parameters_to_vector(critic.parameters())
    assert _relative(quick.flat - start, plain_weights - start) < 1e-3


@pytest.mark.slow
def test_the_compiled_value_fit_follows_the_eager_one(compiler, tmp_path, monkeypatch):
    from oneshot.fast import compiled

    # one task: the compiled step is one function whatever the input width, and each
    # build in an empty cache costs a cold compile
    monkeypatch.setenv(compiled.CACHE_ENV, str(tmp_path))
    config, _, critic, batch = _setup("Pendulum-v1")
    targets = torch.randn(len(batch["obs"]), generator=torch.Generator().manual_seed(2))
    fits = []
    for compile in (False, True):
        quick = fast.Critic(copy.deepcopy(critic), config.value_lr, compile=compile)
        loss = fast.update_value(quick, batch["obs"], targets, config,
                                 torch.Generator().manual_seed(0))
        fits.append((quick, loss))
    (eager, eager_loss), (built, built_loss) = fits
    assert built.update.compiled is not None and eager.update.compiled is None
    assert built_loss == pytest.approx(eager_loss, rel=1e-4)
    start = nn.utils.parameters_to_vector(critic.parameters())
    assert _relative(built.flat - start, eager.flat - start) < 1e-3


def test_two_whole_updates_follow_the_plain_ones():
    # the fast Improver keeps its critic and buffers from one update to the next
    config, actor, critic, _ = _setup("Pendulum-v1")
    spaces = env_spaces("Pendulum-v1")
    normalizer = trpo.ObservationNormalizer(spaces.obs_dim)
    envs = make_vector_env("Pendulum-v1", config.num_envs)
    obs, _ = envs.reset(seed=training_resets(5, config.num_envs))
    normalizer.update(obs)
    rollouts = []
    for _ in range(2):
        rollout, obs = trpo.collect_rollout(envs, obs, actor, normalizer, 64, spaces,
                                            np.zeros(config.num_envs))
        rollouts.append(rollout)
    plain_actor, plain_critic = copy.deepcopy(actor), copy.deepcopy(critic)
    optimizer = torch.optim.Adam(plain_critic.parameters(), lr=config.value_lr, foreach=True)
    fast_actor, fast_critic, improver = copy.deepcopy(actor), copy.deepcopy(critic), \
        fast.Improver()
    start = nn.utils.parameters_to_vector(actor.parameters())
    for rollout in rollouts:
        plain = trpo.improve(plain_actor, plain_critic, optimizer, rollout, config,
                             torch.Generator().manual_seed(1))
        quick = improver(fast_actor, fast_critic, None, rollout, config,
                         torch.Generator().manual_seed(1))
        assert quick["accepted"] == plain["accepted"] and quick["shrinks"] == plain["shrinks"]
        assert quick["value_loss"] == pytest.approx(plain["value_loss"], rel=1e-2)
        plain_step = nn.utils.parameters_to_vector(plain_actor.parameters()) - start
        fast_step = nn.utils.parameters_to_vector(fast_actor.parameters()) - start
        assert _relative(fast_step, plain_step) < 3e-2
    # the fast critic was written back into the module it started from
    assert torch.equal(nn.utils.parameters_to_vector(fast_critic.parameters()),
                       improver.critic.flat)


def test_a_run_compiles_its_value_fit_from_a_million_steps_or_when_asked():
    cartpole, pendulum = (trpo.default_config(env_id) for env_id in ("CartPole-v1",
                                                                    "Pendulum-v1"))
    assert cartpole.total_steps < 10**6 <= pendulum.total_steps
    assert not fast.engine(cartpole).improve.compile and fast.engine(pendulum).improve.compile
    assert fast.engine(cartpole, compile=True).improve.compile
    assert not fast.engine(pendulum, compile=False).improve.compile


def test_gae_is_the_plain_one():
    generator = np.random.default_rng(0)
    steps, envs = 64, 5
    rewards, values, next_values = (generator.normal(size=(steps, envs)).astype(np.float32)
                                    for _ in range(3))
    ended = (generator.random((steps, envs)) < 0.1).astype(np.float32)
    terminated = ended * (generator.random((steps, envs)) < 0.5)  # the rest truncated
    expected = trpo.gae(*(torch.from_numpy(a) for a in (rewards, values, next_values,
                                                        terminated, ended)), 0.99, 0.95)
    advantages, targets = fast.gae(rewards, values, next_values, terminated, ended, 0.99, 0.95)
    assert np.allclose(advantages, expected[0].numpy(), rtol=1e-6, atol=1e-6)
    assert np.allclose(targets, expected[1].numpy(), rtol=1e-6, atol=1e-6)


# --- the sampler --------------------------------------------------------------------------


def test_the_exponential_draw_is_torch_multinomials():
    probs = torch.softmax(torch.randn(2_000, 8, 3, generator=torch.Generator().manual_seed(0)),
                          -1)
    noise = torch.empty(8, 3)
    torch.manual_seed(5)
    expected = [torch.multinomial(p, 1).squeeze(-1).numpy() for p in probs]
    torch.manual_seed(5)
    drawn = [(p.numpy() / noise.exponential_().numpy()).argmax(-1) for p in probs]
    assert all(np.array_equal(a, b) for a, b in zip(drawn, expected, strict=True))


ROLLOUT_STEPS = {"CartPole-v1": 64, "Pendulum-v1": 210, "Hopper-v5": 64}
"""Long enough for episodes to end: CartPole's untrained policy falls within 64 steps, and
every Pendulum episode is truncated at 200."""


@pytest.mark.parametrize("env_id", ENVS)
def test_the_rollout_is_the_plain_ones(env_id):
    config = trpo.default_config(env_id, seed=4)
    spaces = env_spaces(env_id)
    seed_everything(4)
    actor = trpo.Actor(spaces, config.hidden, config.init_log_std)
    rollouts = []
    for collect in (trpo.collect_rollout, fast.collect_rollout):
        envs = make_vector_env(env_id, config.num_envs)
        obs, _ = envs.reset(seed=training_resets(4, config.num_envs))
        normalizer = trpo.ObservationNormalizer(spaces.obs_dim)
        normalizer.update(obs)
        torch.manual_seed(7)
        rollouts.append(collect(envs, obs, actor, normalizer, ROLLOUT_STEPS[env_id], spaces,
                                np.zeros(config.num_envs))[0])
    plain, quick = rollouts
    if env_id != "Hopper-v5":
        # which steps end an episode, and how, depends on time alone on Pendulum (every
        # episode is truncated at 200 steps) and on the same actions on CartPole; Hopper's
        # falls depend on states that round apart
        assert plain.ended.sum() > 0 and torch.equal(quick.ended, plain.ended)
        assert torch.equal(quick.terminated, plain.terminated)
    if spaces.discrete:  # the same draws pick the same actions: the same episodes
        assert plain.terminated.sum() > 0
        for name in ("actions", "observations", "next_observations", "rewards"):
            assert torch.equal(getattr(quick, name), getattr(plain, name)), name
        assert quick.episode_returns == plain.episode_returns
    else:  # the same noise on means that round apart: the first steps agree closely
        assert torch.allclose(quick.actions[:8], plain.actions[:8], atol=1e-4)
        assert torch.allclose(quick.observations[:8], plain.observations[:8], atol=1e-4)
    assert torch.allclose(quick.log_probs[:8], plain.log_probs[:8], atol=1e-4)
    assert torch.allclose(quick.next_observations[:8], plain.next_observations[:8], atol=1e-4)
    assert torch.equal(quick.ended[:8], plain.ended[:8])


# --- the whole trainer --------------------------------------------------------------------


@pytest.mark.slow
def test_the_fast_trainer_learns_cartpole_like_the_plain_one():
    config = trpo.default_config("CartPole-v1", total_steps=40_960, seed=0)
    results = [trpo.train(config), fast.train(config)]
    # the first update learns from the same episodes (the same draws): the same record
    first = [{k: v for k, v in result.curve[0].items() if k != "seconds"} for result in results]
    assert first[1] == pytest.approx(first[0], rel=1e-3)
    late = [np.mean([r["mean_return"] for r in result.curve[-5:]]) for result in results]
    # a random policy lasts about 22 steps; both learn to well past 100, alike
    assert min(late) > 100 and abs(late[1] - late[0]) < 0.5 * late[0], late
