"""Why a hopping episode ends and how far it strays (oneshot.falls, chapter 7)."""

import numpy as np
import pytest

from oneshot import falls
from oneshot.demos import Demonstration
from oneshot.envs import make_env
from oneshot.errors import OneshotError
from oneshot.evaluate import TEST_SEED, evaluate
from oneshot.lab import shipped
from oneshot.policies import RandomPolicy

HOPPER = "Hopper-v5"


def _hopper_in(qpos_changes: dict[int, float]):
    env = make_env(HOPPER, seed=0)
    env.reset(seed=0)
    hopper = env.unwrapped
    qpos, qvel = hopper.data.qpos.copy(), hopper.data.qvel.copy()
    for index, value in qpos_changes.items():
        qpos[index] = value
    hopper.set_state(qpos, qvel)
    return env


def test_a_standing_hopper_is_healthy_and_each_condition_is_named():
    assert falls.unhealthy_reasons(_hopper_in({})) == []
    assert falls.unhealthy_reasons(_hopper_in({1: 0.5})) == ["torso height outside (0.7, inf) m"]
    assert falls.unhealthy_reasons(_hopper_in({2: 0.3})) == [
        "torso angle outside (-0.2, 0.2) rad"]
    assert falls.unhealthy_reasons(_hopper_in({3: 150.0})) == [
        "a joint angle or velocity outside (-100, 100)"]
    assert len(falls.unhealthy_reasons(_hopper_in({1: 0.5, 2: -0.5}))) == 2


def test_an_environment_without_a_hoppers_health_is_refused():
    env = make_env("Pendulum-v1", seed=0)
    with pytest.raises(OneshotError, match="no hopper's health"):
        falls.unhealthy_reasons(env)


def test_an_episode_is_played_as_evaluate_plays_it_and_its_ending_is_named():
    policy = RandomPolicy(HOPPER, seed=3)
    ending = falls.play_until_it_ends(HOPPER, policy, TEST_SEED)
    scored = evaluate(HOPPER, RandomPolicy(HOPPER, seed=3), episodes=1, seed=TEST_SEED)
    assert ending.steps == scored.lengths[0] < 1000  # a random hopper falls within a second
    assert ending.total_return == pytest.approx(scored.returns[0])
    assert ending.observations.shape == (ending.steps + 1, 11)
    assert ending.reason != falls.TIME_LIMIT


def test_the_shipped_demonstration_replayed_never_strays_and_runs_to_the_time_limit():
    demo = Demonstration.load(shipped.demo_path(HOPPER), HOPPER)
    replay = iter(demo.actions)
    ending = falls.play_until_it_ends(HOPPER, lambda obs: next(replay)[None], demo.seed)
    assert ending.reason == falls.TIME_LIMIT and ending.steps == len(demo.actions)
    distances = falls.distance_to_demonstration(ending.observations[:-1], demo)
    assert distances.max() < 1e-4  # the same states, up to the float32 of the file


def test_the_distance_is_in_units_of_the_demonstrations_spread():
    demo = Demonstration.load(shipped.demo_path(HOPPER), HOPPER)
    spread = demo.observations.std(axis=0)
    far = demo.observations[:1].copy()
    far[0, 4] += 1000 * spread[4]  # far along one coordinate: the nearest state is this one's
    nearest = falls.distance_to_demonstration(far, demo)[0]
    assert 990 < nearest <= 1000  # another state of the demonstration may be a little nearer
    assert np.all(falls.distance_to_demonstration(demo.observations, demo) == 0)


def test_the_pendulum_angle_is_zero_upright_and_180_hanging_down():
    observations = np.array([[1.0, 0.0, 0.3], [-1.0, 1e-9, 0.0], [0.0, -1.0, 2.0]])
    assert np.allclose(falls.pendulum_degrees(observations), [0.0, 180.0, -90.0])
    assert falls.pendulum_degrees(observations[2]) == pytest.approx(-90.0)
