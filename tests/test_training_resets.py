"""No training run starts from a test or a validation episode, whatever its seed and its
number of environments; and the demonstrations are recorded off them too."""

import numpy as np
import pytest

from oneshot import trpo
from oneshot.errors import OneshotError
from oneshot.evaluate import (
    MAX_ENVS,
    TEST_SEED,
    VALIDATION_SEED,
    evaluation_starts,
    training_resets,
)
from oneshot.lab import methods

SEED_LIMIT = 2**32
"""The command line's seeds are 0 .. 2**32 - 1 (``cli._seed``)."""


def _evaluation_seeds() -> np.ndarray:
    return np.concatenate([np.asarray(starts) for starts in evaluation_starts()])


def test_every_seed_near_the_evaluation_episodes_trains_off_them():
    # Only a seed whose block of MAX_ENVS resets could reach an evaluation start matters;
    # every other seed's block lies wholly below, between or above the evaluation starts.
    evaluation = _evaluation_seeds()
    near = range(min(evaluation) // MAX_ENVS - 1, max(evaluation) // MAX_ENVS + 2)
    blocks = np.concatenate([training_resets(seed, MAX_ENVS) for seed in near])
    assert not np.isin(blocks, evaluation).any()
    assert len(np.unique(blocks)) == len(blocks)  # no two seeds share a start


def test_moved_blocks_lie_past_every_seed_and_every_evaluation_start():
    highest = training_resets(SEED_LIMIT - 1, MAX_ENVS)[-1]
    for seed in (TEST_SEED // MAX_ENVS, VALIDATION_SEED // MAX_ENVS):
        moved = training_resets(seed, MAX_ENVS)
        assert moved[0] > highest and moved[0] > SEED_LIMIT + max(_evaluation_seeds())
    assert training_resets(SEED_LIMIT - 1, 1) != training_resets(TEST_SEED // MAX_ENVS, 1)


@pytest.mark.parametrize("seed", [0, 4, 999, 1001, 1004, 1999, 2001, SEED_LIMIT - 1])
def test_the_other_seeds_keep_the_block_their_results_were_recorded_from(seed):
    assert training_resets(seed, 3) == [seed * 1000, seed * 1000 + 1, seed * 1000 + 2]
    assert "first_reset_seed" not in methods.learner_config("gail", "CartPole-v1", seed, None)


def test_a_moved_seed_has_another_key_than_its_old_records():
    config = methods.learner_config("gail", "CartPole-v1", 1000, None)
    assert config["first_reset_seed"] == training_resets(1000, 1)[0]


def test_no_run_steps_more_environments_than_its_block():
    with pytest.raises(OneshotError, match="out of range"):
        trpo.TRPOConfig("CartPole-v1", num_envs=MAX_ENVS + 1)
    with pytest.raises(OneshotError, match="environments"):
        training_resets(0, MAX_ENVS + 1)


def test_training_resets_its_environments_from_its_own_block(monkeypatch):
    seen = []
    make = trpo.make_vector_env

    def recording(env_id, num_envs):
        envs = make(env_id, num_envs)
        reset = envs.reset

        def reset_and_record(*args, seed=None, **kwargs):
            seen.append(seed)
            return reset(*args, seed=seed, **kwargs)

        envs.reset = reset_and_record
        return envs

    monkeypatch.setattr(trpo, "make_vector_env", recording)
    trpo.train(trpo.TRPOConfig("CartPole-v1", total_steps=64, num_envs=2, rollout_steps=32,
                               seed=1000))
    assert seen[0] == training_resets(1000, 2)
    assert not np.isin(seen[0], _evaluation_seeds()).any()


@pytest.mark.parametrize("seed", [TEST_SEED, TEST_SEED + 999, VALIDATION_SEED + 5])
def test_a_demonstration_is_never_recorded_from_an_evaluation_start(seed):
    from oneshot.demos import record_demonstration
    from oneshot.policies import RandomPolicy

    with pytest.raises(OneshotError, match="test or validation"):
        record_demonstration("CartPole-v1", RandomPolicy("CartPole-v1", 0), seed)
    assert len(record_demonstration("CartPole-v1", RandomPolicy("CartPole-v1", 0),
                                    TEST_SEED + 1000)) >= 1


def test_the_states_a_policy_visits_may_come_from_test_episodes():
    from oneshot.demos import record_demonstration, visited_states
    from oneshot.policies import RandomPolicy

    policy = RandomPolicy("CartPole-v1", 0)
    states = visited_states("CartPole-v1", policy, [TEST_SEED, TEST_SEED + 1])
    first = record_demonstration("CartPole-v1", RandomPolicy("CartPole-v1", 0), 5)
    assert np.array_equal(visited_states("CartPole-v1", RandomPolicy("CartPole-v1", 0), [5]),
                          first.observations)
    assert states.shape[1] == 4 and len(states) >= 2
