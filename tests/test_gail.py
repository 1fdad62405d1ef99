import gymnasium as gym
import numpy as np
import pytest
import torch

from oneshot import gail, trpo
from oneshot.demos import Demonstration
from oneshot.errors import OneshotError
from oneshot.evaluate import evaluate
from oneshot.fast import trpo as fast_trpo
from oneshot.lab import shipped
from oneshot.policies import RandomPolicy
from oneshot.storage.checkpoints import save_checkpoint

ENV = "CartPole-v1"


@pytest.fixture(scope="module")
def demo() -> Demonstration:
    return Demonstration.load(shipped.demo_path(ENV), ENV)


def _tiny(**overrides) -> gail.GAILConfig:
    """Four iterations of 4 x 256 steps: seconds, not minutes."""
    settings = dict(total_steps=4096, num_envs=4, rollout_steps=256, discriminator_steps=4,
                    discriminator_minibatch=128, seed=5)
    return gail.default_config(ENV, **{**settings, **overrides})


def _weights(result: gail.GAILResult) -> dict[str, torch.Tensor]:
    modules = {"actor": result.agent.actor, "normalizer": result.agent.normalizer,
               "d": result.discriminator}
    return {f"{name}.{key}": value for name, module in modules.items()
            for key, value in module.state_dict().items()}


@pytest.mark.parametrize(("name", "value"), [
    ("reward", "env"), ("total_steps", 0), ("discriminator_lr", 0.0),
    ("discriminator_steps", -1), ("discriminator_minibatch", 0), ("discriminator_hidden", ()),
    ("max_kl", 0.0),
])
def test_out_of_range_settings_are_refused(name, value):
    with pytest.raises(OneshotError, match=name):
        gail.default_config(ENV, **{name: value})


def test_an_unknown_setting_is_refused():
    with pytest.raises(OneshotError, match="neither a GAIL nor a TRPO setting"):
        gail.default_config(ENV, discriminator_lrr=1e-3)


def test_the_policy_settings_follow_the_config():
    config = gail.default_config(ENV, total_steps=1234, seed=7, max_kl=0.005)
    assert (config.policy.env_id, config.policy.total_steps, config.policy.seed) == (ENV, 1234, 7)
    assert config.policy.max_kl == 0.005
    assert config.policy.hidden == trpo.default_config(ENV).hidden


def test_both_rewards_grow_with_d_and_have_the_documented_sign():
    d = torch.linspace(0.01, 0.99, 99)
    logits = torch.log(d) - torch.log1p(-d)
    ho_ermon = gail.reward(logits, "gail")
    torch.testing.assert_close(ho_ermon, -torch.log1p(-d))
    assert (ho_ermon > 0).all() and (ho_ermon.diff() > 0).all()
    logit = gail.reward(logits, "logit")
    assert (logit.diff() > 0).all()
    assert (logit[d < 0.5] < 0).all() and (logit[d > 0.5] > 0).all()
    assert abs(logit[d.sub(0.5).abs().argmin()]) < 1e-5


@pytest.mark.slow
def test_training_repeats_and_never_learns_from_the_environment_reward(demo, monkeypatch):
    first, again = gail.train(_tiny(), demo), gail.train(_tiny(), demo)
    weights = _weights(first)
    assert all(torch.equal(weights[k], v) for k, v in _weights(again).items())
    untimed = [{k: v for k, v in c.items() if k != "seconds"} for c in first.agent.curve]
    assert untimed == [{k: v for k, v in c.items() if k != "seconds"} for c in again.agent.curve]

    # the same run, with every reward the environment pays replaced by noise
    real = trpo.make_vector_env
    rng = np.random.default_rng(0)

    def noisy(env_id, num_envs):
        return gym.wrappers.vector.TransformReward(
            real(env_id, num_envs), lambda r: 1000 * rng.normal(size=np.shape(r)))

    monkeypatch.setattr(trpo, "make_vector_env", noisy)
    noise = gail.train(_tiny(), demo)
    assert all(torch.equal(weights[k], v) for k, v in _weights(noise).items())
    learned = [(c["d_agent"], c["d_expert"], c["kl"]) for c in first.agent.curve]
    assert learned == [(c["d_agent"], c["d_expert"], c["kl"]) for c in noise.agent.curve]
    # ... while the reported true returns did see the noise
    assert ([c["mean_return"] for c in noise.agent.curve]
            != [c["mean_return"] for c in first.agent.curve])


def _d_rewards(result: gail.GAILResult, rollout: trpo.Rollout) -> torch.Tensor:
    """-log(1 - D) on a one-update rollout's own pairs (1,024 of them, 256 steps x 4)."""
    d = result.discriminator
    pairs = d.encode(torch.as_tensor(rollout.raw_observations).reshape(1024, -1),
                     rollout.actions.reshape(1024))
    with torch.no_grad():
        return -torch.log1p(-torch.sigmoid(d(pairs))).reshape(256, 4)


def test_the_rewards_trpo_sees_are_read_off_d(demo, monkeypatch):
    rollouts, seen = [], []
    collect, advantages = trpo.collect_rollout, trpo.gae

    def gae_spy(rewards, *args):
        seen.append(rewards.clone())
        return advantages(rewards, *args)

    def collect_spy(*args):
        rollout, obs = collect(*args)
        rollouts.append(rollout)
        return rollout, obs

    monkeypatch.setattr(trpo, "collect_rollout", collect_spy)
    monkeypatch.setattr(trpo, "gae", gae_spy)
    result = gail.train(_tiny(total_steps=1024, reward="gail"), demo)  # one iteration
    (rollout,), (rewards,) = rollouts, seen
    assert torch.equal(rollout.rewards, torch.ones_like(rollout.rewards)), "CartPole pays 1"
    torch.testing.assert_close(rewards, _d_rewards(result, rollout))
    assert not torch.equal(rewards, rollout.rewards)


@pytest.mark.slow
def test_a_short_run_imitates_better_than_random(demo):
    result = gail.train(gail.default_config(ENV, total_steps=24_576, seed=1), demo)
    random = evaluate(ENV, RandomPolicy(ENV, seed=0), episodes=20).mean
    assert evaluate(ENV, result.policy(), episodes=20).mean > 3 * random
    first, last = result.agent.curve[0], result.agent.curve[-1]
    assert last["mean_return"] > 3 * first["mean_return"]


def test_a_demonstration_of_another_env_is_refused():
    pendulum = Demonstration.load(shipped.demo_path("Pendulum-v1"), "Pendulum-v1")
    with pytest.raises(OneshotError, match="is for Pendulum-v1, not CartPole-v1"):
        gail.train(_tiny(), pendulum)


@pytest.fixture(scope="module")
def saved(demo, tmp_path_factory):
    result = gail.train(_tiny(total_steps=2048), demo)
    path = tmp_path_factory.mktemp("gail") / "gail.pt"
    gail.save_policy(result, path, {"command": "test"})
    return result, path


def test_a_saved_policy_round_trips(saved):
    result, path = saved
    loaded = gail.load_policy(path, ENV)
    obs = np.random.default_rng(0).normal(size=(50, 4)).astype(np.float32)
    np.testing.assert_array_equal(loaded(obs), result.policy()(obs))
    assert loaded.provenance["command"] == "test"


def test_a_policy_of_another_env_or_kind_is_refused(saved, tmp_path):
    _, path = saved
    with pytest.raises(OneshotError, match="is for CartPole-v1, not Pendulum-v1"):
        gail.load_policy(path, "Pendulum-v1")
    with pytest.raises(OneshotError, match="a 'gail' checkpoint, expected 'trpo'"):
        trpo.load_expert(path)
    expert = shipped.expert_dir(ENV) / "expert.pt"
    with pytest.raises(OneshotError, match="a 'trpo' checkpoint, expected 'gail'"):
        gail.load_policy(expert)


def test_a_corrupted_policy_is_refused(saved, tmp_path):
    _, path = saved
    record = torch.load(path, weights_only=True)
    bad = tmp_path / "bad.pt"
    save_checkpoint(bad, "gail", ENV, {**record["config"], "reward": "env"},
                    record["state_dict"], {})
    with pytest.raises(OneshotError, match="reward"):
        gail.load_policy(bad)
    save_checkpoint(bad, "gail", ENV, {"env_id": ENV}, record["state_dict"], {})
    with pytest.raises(OneshotError, match="GAIL settings are not valid"):
        gail.load_policy(bad)
    weights = dict(record["state_dict"])
    weights["actor.net.0.weight"] = weights["actor.net.0.weight"][:, :2]
    save_checkpoint(bad, "gail", ENV, record["config"], weights, {})
    with pytest.raises(OneshotError, match="has shape"):
        gail.load_policy(bad)
    data = path.read_bytes()
    bad.write_bytes(data[: len(data) // 2])
    with pytest.raises(OneshotError, match="not a readable checkpoint"):
        gail.load_policy(bad)


def test_a_checkpoint_of_a_retired_gail_setting_loads_only_at_its_old_default(saved, tmp_path):
    result, path = saved
    record = torch.load(path, weights_only=True)
    old = tmp_path / "old.pt"
    obs = np.random.default_rng(0).normal(size=(50, 4)).astype(np.float32)
    save_checkpoint(old, "gail", ENV, {**record["config"], "gradient_penalty": 0.0},
                    record["state_dict"], {})
    np.testing.assert_array_equal(gail.load_policy(old)(obs), result.policy()(obs))
    save_checkpoint(old, "gail", ENV, {**record["config"], "gradient_penalty": 0.1},
                    record["state_dict"], {})
    with pytest.raises(OneshotError, match=r"gradient_penalty=0\.1 is no longer supported"):
        gail.load_policy(old)


def test_the_committed_gail_policies_still_load():
    from oneshot import results_dir
    from oneshot.lab import reproduce

    for env_id in ("CartPole-v1", "Pendulum-v1"):
        for seed in reproduce.training_seeds(reproduce.FULL):
            path = results_dir() / "reproduction" / "policies" / env_id / f"gail_seed{seed}.pt"
            assert callable(gail.load_policy(path, env_id))


def test_on_the_fast_engine_trpo_sees_d_rewards_too(demo, monkeypatch):
    seen, collect, advantages = [], fast_trpo.collect_rollout, fast_trpo.gae
    rollouts = []

    def collect_spy(*args):
        rollout, obs = collect(*args)
        rollouts.append(rollout)
        return rollout, obs

    def gae_spy(rewards, *args):
        seen.append(rewards.copy())
        return advantages(rewards, *args)

    monkeypatch.setattr(fast_trpo, "collect_rollout", collect_spy)
    monkeypatch.setattr(fast_trpo, "gae", gae_spy)
    config = _tiny(total_steps=1024, reward="gail")
    assert config.policy is not None
    result = gail.train(config, demo, engine=fast_trpo.engine(config.policy))
    (rollout,), (rewards,) = rollouts, seen
    torch.testing.assert_close(torch.from_numpy(rewards), _d_rewards(result, rollout))
