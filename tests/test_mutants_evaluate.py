"""The evaluation's summary, its limits, a policy that returns no number, and the bootstrap."""

import numpy as np
import pytest

from oneshot.errors import OneshotError
from oneshot.evaluate import (
    MAX_EPISODES,
    Evaluation,
    evaluate,
    evaluate_on,
    return_statistics,
)
from oneshot.policies import RandomPolicy
from tests.conftest import lean_policy


def test_a_summary_names_the_environment_the_episodes_and_their_returns():
    result = Evaluation("CartPole-v1", 7, np.array([10.0, 30.0, 20.0]), np.array([10, 30, 20]))
    summary = result.summary()
    assert summary == {"env": "CartPole-v1", "evaluation_seeds": {"first": 7, "count": 3},
                       "mean": 20.0, "std": pytest.approx(np.sqrt(200 / 3)),
                       "returns": [10.0, 30.0, 20.0]}
    assert all(type(r) is float for r in summary["returns"])


def test_the_episodes_a_record_names_are_the_episodes_played():
    named = evaluate_on("CartPole-v1", lean_policy, {"first": 40, "count": 3})
    direct = evaluate("CartPole-v1", lean_policy, episodes=3, seed=40)
    assert named.seeds == {"first": 40, "count": 3}
    np.testing.assert_array_equal(named.returns, direct.returns)


def test_the_episode_count_and_the_seeds_have_their_limits():
    with pytest.raises(OneshotError, match=f"more than the {MAX_EPISODES:,} allowed"):
        evaluate("CartPole-v1", lean_policy, episodes=MAX_EPISODES + 1)
    with pytest.raises(OneshotError, match=r"episode seeds 4294967295\.\.4294967296 pass"):
        evaluate("CartPole-v1", lean_policy, episodes=2, seed=2**32 - 1)
    last = evaluate("CartPole-v1", lean_policy, episodes=1, seed=2**32 - 1)  # the last seed plays
    assert last.seeds == {"first": 2**32 - 1, "count": 1}


@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_a_policy_that_returns_no_number_is_refused(bad):
    def broken(observations):
        return np.full((len(observations), 1), bad, dtype=np.float32)

    with pytest.raises(OneshotError, match="NaN or infinite"):
        evaluate("Pendulum-v1", broken, episodes=2)


def test_each_episode_counts_its_own_steps_and_rewards_until_it_ends():
    result = evaluate("CartPole-v1", RandomPolicy("CartPole-v1", 0), episodes=6, seed=100)
    # CartPole pays 1 a step, so an episode's return is its length
    np.testing.assert_array_equal(result.returns, result.lengths)
    assert len(set(result.lengths.tolist())) > 1


def test_return_statistics_summarise_seeds_and_episodes():
    table = [[1.0, 2.0, 3.0, 6.0], [5.0, 5.0, 7.0, 7.0], [0.0, 0.0, 0.0, 4.0]]
    stats = return_statistics(table, resamples=2_000)
    array = np.array(table)
    assert stats["returns"] == table
    assert stats["seed_means"] == [3.0, 6.0, 1.0]
    assert stats["mean"] == pytest.approx(array.mean())
    assert stats["std_episodes"] == pytest.approx(array.std())
    assert stats["std_seeds"] == pytest.approx(np.std([3.0, 6.0, 1.0]))
    low, high = stats["ci95"]
    assert 1.0 <= low < stats["mean"] < high <= 6.0


def test_whole_number_returns_come_back_as_floats():
    stats = return_statistics([[1, 2], [3, 5]], resamples=10)
    assert stats["returns"] == [[1.0, 2.0], [3.0, 5.0]]
    assert all(type(r) is float for row in stats["returns"] for r in row)


def test_the_interval_resamples_seeds_then_episodes():
    # seeds 0 and 1 return 0 and 1 on every episode: a draw of two seeds averages 0, 0.5 or 1
    two = return_statistics([[0.0] * 3, [1.0] * 3])
    assert two["ci95"] == [0.0, 1.0]
    # one seed, episodes 0 and 1: the draws average k/4 over four episodes, k binomial(4, 1/2)
    one = return_statistics([[0.0, 1.0, 0.0, 1.0]])
    assert one["ci95"] == [0.0, 1.0]
    steady = return_statistics([[2.0, 2.0], [2.0, 2.0]])
    assert steady["ci95"] == [2.0, 2.0]
