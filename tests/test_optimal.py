"""The Pendulum planner: gymnasium's dynamics, a monotone backup, a policy near the optimum."""

import gymnasium as gym
import numpy as np

from oneshot import optimal_pendulum, trpo
from oneshot.evaluate import VALIDATION_SEED, evaluate
from oneshot.lab import shipped


def test_the_step_is_gymnasiums_to_the_last_bit():
    env = gym.make("Pendulum-v1").unwrapped
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    for _ in range(100):
        theta, speed, torque = rng.uniform(-7, 7), rng.uniform(-8, 8), rng.uniform(-3, 3)
        env.state = np.array([theta, speed])
        _, reward, *_ = env.step(np.array([torque]))
        next_theta, next_speed, planned = optimal_pendulum.pendulum_step(
            np.array(theta), np.array(speed), np.array(torque))
        assert env.state.tolist() == [next_theta, next_speed] and reward == planned


def test_interpolation_is_exact_on_the_grid_and_wraps_the_angle():
    table = optimal_pendulum.value_table(31, 21, 5, horizon=3)
    theta, speed = np.meshgrid(table.angles, table.speeds, indexing="ij")
    np.testing.assert_allclose(table(theta, speed), table.values, atol=1e-9)
    np.testing.assert_allclose(table(theta + 2 * np.pi, speed), table.values, atol=1e-9)


def test_a_coarse_greedy_policy_beats_the_expert_and_a_longer_horizon_costs_more():
    short = optimal_pendulum.value_table(61, 61, 9, horizon=20)
    table = optimal_pendulum.value_table(61, 61, 9)
    assert (table.values <= short.values + 1e-9).all()  # rewards are <= 0: more steps, more cost
    policy = optimal_pendulum.GreedyPolicy(table)
    assert policy(np.zeros((4, 3), np.float32)).shape == (4, 1)
    planned = evaluate("Pendulum-v1", policy, episodes=20, seed=VALIDATION_SEED).mean
    expert = trpo.load_expert(shipped.expert_dir("Pendulum-v1") / "expert.pt", "Pendulum-v1")
    assert planned > evaluate("Pendulum-v1", expert, episodes=20, seed=VALIDATION_SEED).mean
