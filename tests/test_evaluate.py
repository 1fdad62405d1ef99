import numpy as np
import pytest

from oneshot.demos import record_demonstration
from oneshot.errors import OneshotError
from oneshot.evaluate import episode_seeds, evaluate, evaluate_on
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
