import numpy as np
import pytest

from oneshot import results_dir
from oneshot.demos import record_demonstration
from oneshot.envs import make_vector_env, step_running
from oneshot.errors import OneshotError
from oneshot.evaluate import TEST_SEED, episode_seeds, evaluate, evaluate_on
from oneshot.lab import methods
from oneshot.policies import RandomPolicy
from tests.conftest import lean_policy


def test_vector_evaluation_matches_episodes_played_one_by_one():
    result = evaluate("CartPole-v1", lean_policy, episodes=7, seed=100)
    one_by_one = [record_demonstration("CartPole-v1", lean_policy, seed=100 + i) for i in range(7)]
    np.testing.assert_array_equal(result.returns, [d.total_return for d in one_by_one])
    np.testing.assert_array_equal(result.lengths, [len(d) for d in one_by_one])


def test_evaluation_is_repeatable_and_summarised(env_id):
    first = evaluate(env_id, RandomPolicy(env_id, seed=0), episodes=10, seed=5)
    second = evaluate(env_id, RandomPolicy(env_id, seed=0), episodes=10, seed=5)
    np.testing.assert_array_equal(first.returns, second.returns)
    summary = first.summary()
    assert summary["evaluation_seeds"] == {"first": 5, "count": 10}
    assert len(summary["returns"]) == 10
    assert summary["mean"] == pytest.approx(np.mean(summary["returns"]))
    assert summary["std"] == pytest.approx(np.std(summary["returns"]))


def test_a_block_of_episodes_is_named_by_its_first_seed_and_count_and_played_as_named():
    block = episode_seeds(100, 7)
    assert block == {"first": 100, "count": 7} and list(block) == ["first", "count"]
    played = evaluate_on("CartPole-v1", lean_policy, block)
    assert played.seeds == block
    np.testing.assert_array_equal(
        played.returns, evaluate("CartPole-v1", lean_policy, episodes=7, seed=100).returns)


def test_more_episodes_than_run_at_once_keep_their_seeds():
    many = evaluate("CartPole-v1", lean_policy, episodes=130, seed=0)
    tail = evaluate("CartPole-v1", lean_policy, episodes=30, seed=100)
    np.testing.assert_array_equal(many.returns[100:], tail.returns)


def test_pendulum_episodes_run_to_the_horizon():
    result = evaluate("Pendulum-v1", RandomPolicy("Pendulum-v1"), episodes=3)
    assert list(result.lengths) == [200, 200, 200]
    assert np.all(result.returns < 0)


@pytest.mark.parametrize("episodes", [0, -3, 2.5, True])
def test_bad_episode_counts(episodes):
    with pytest.raises(OneshotError, match="positive integer"):
        evaluate("CartPole-v1", lean_policy, episodes=episodes)


def _every_copy_stepped(env_id, policy, episodes, seed):
    """The evaluation loop that steps every copy until the last episode ends."""
    envs = make_vector_env(env_id, episodes)
    obs, _ = envs.reset(seed=[seed + i for i in range(episodes)])
    returns, lengths = np.zeros(episodes), np.zeros(episodes, dtype=np.int64)
    running = np.ones(episodes, dtype=bool)
    while running.any():
        obs, reward, terminated, truncated, _ = envs.step(np.asarray(policy(obs)))
        returns[running] += reward[running]
        lengths[running] += 1
        running &= ~(terminated | truncated)
    envs.close()
    return returns, lengths


def test_a_mujoco_evaluation_plays_each_episode_as_every_copy_stepped_would():
    # a clone that falls early in some episodes and hops on in others: copies stop apart
    clone = methods.load_policy(
        str(results_dir() / "hopper" / "policies" / "Hopper-v5" / "bc_seed1000.pt"),
        "Hopper-v5")
    played = evaluate("Hopper-v5", clone, episodes=12, seed=TEST_SEED)
    returns, lengths = _every_copy_stepped("Hopper-v5", clone, 12, TEST_SEED)
    assert lengths.min() < 0.5 * lengths.max(), lengths
    np.testing.assert_array_equal(played.lengths, lengths)
    np.testing.assert_array_equal(played.returns, returns)


def test_a_stopped_copy_is_not_stepped(monkeypatch):
    envs, alike = make_vector_env("Hopper-v5", 3), make_vector_env("Hopper-v5", 3)
    obs, _ = envs.reset(seed=[7, 8, 9])
    alike.reset(seed=[7, 8, 9])
    actions = np.full((3, 3), 0.3, dtype=np.float32)

    def refuse(action):
        raise AssertionError("a stopped copy was stepped")

    monkeypatch.setattr(envs.envs[1], "step", refuse)
    running = np.array([True, False, True])
    stepped, reward, terminated, truncated = step_running(envs, actions, running, obs)
    expected, expected_reward, expected_terminated, expected_truncated, _ = alike.step(actions)
    np.testing.assert_array_equal(stepped[[0, 2]], expected[[0, 2]])
    np.testing.assert_array_equal(reward[[0, 2]], expected_reward[[0, 2]])
    np.testing.assert_array_equal(terminated[[0, 2]], expected_terminated[[0, 2]])
    np.testing.assert_array_equal(truncated[[0, 2]], expected_truncated[[0, 2]])
    np.testing.assert_array_equal(stepped[1], obs[1])
    assert reward[1] == 0 and not terminated[1] and not truncated[1]
