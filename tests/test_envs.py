import numpy as np
import pytest
import torch

from oneshot.envs import env_spaces, make_env, make_vector_env, seed_everything
from oneshot.errors import OneshotError


def test_paper_environments_are_described_with_their_real_numbers():
    cartpole = env_spaces("CartPole-v1")
    assert (cartpole.obs_dim, cartpole.discrete, cartpole.act_dim) == (4, True, 2)
    assert cartpole.max_episode_steps == 500
    pendulum = env_spaces("Pendulum-v1")
    assert (pendulum.obs_dim, pendulum.discrete, pendulum.act_dim) == (3, False, 1)
    assert pendulum.max_episode_steps == 200
    np.testing.assert_array_equal(pendulum.action_low, [-2.0])
    np.testing.assert_array_equal(pendulum.action_high, [2.0])


@pytest.mark.parametrize(
    ("env_id", "words"),
    [
        ("DictObs-v0", "observation space Dict"),
        ("ImageObs-v0", "observation space Box"),
        ("MultiDiscreteAct-v0", "action space MultiDiscrete"),
        ("UnboundedAct-v0", "unbounded"),
        ("ShiftedDiscrete-v0", "action space Discrete"),
        ("NoHorizon-v0", "no time limit"),
    ],
)
def test_unsupported_spaces_are_named_in_the_error(env_id, words):
    with pytest.raises(OneshotError, match=words):
        env_spaces(env_id)


@pytest.mark.parametrize("bad", ["NoSuchEnv-v0", "CartPole-v999", "", None])
def test_unknown_environment_ids_are_a_clear_error(bad):
    with pytest.raises(OneshotError, match="environment"):
        env_spaces(bad)


def test_make_env_seeds_the_action_space(env_id):
    first = [make_env(env_id, seed=3).action_space.sample() for _ in range(2)]
    np.testing.assert_array_equal(first[0], first[1])


def test_vector_env_reset_is_seeded(env_id):
    obs_a, _ = make_vector_env(env_id, 4).reset(seed=[1, 2, 3, 4])
    obs_b, _ = make_vector_env(env_id, 4).reset(seed=[1, 2, 3, 4])
    np.testing.assert_array_equal(obs_a, obs_b)
    assert obs_a.shape == (4, env_spaces(env_id).obs_dim)


def test_vector_env_needs_at_least_one_env():
    with pytest.raises(OneshotError, match="at least 1"):
        make_vector_env("CartPole-v1", 0)


def test_seed_everything_repeats_numpy_torch_and_python_draws():
    import random

    def draws():
        return random.random(), np.random.rand(), torch.rand(1).item()

    seed_everything(7)
    first = draws()
    seed_everything(7)
    assert draws() == first
    assert torch.get_num_threads() == 1


def test_float64_observations_reach_the_package_as_float32():
    # MuJoCo's Hopper observes float64; the networks and demonstrations are float32
    env = make_env("Hopper-v5")
    obs, _ = env.reset(seed=0)
    assert obs.dtype == np.float32 and env.observation_space.dtype == np.float32
    assert env_spaces("Hopper-v5").obs_dim == 11 and env_spaces("Hopper-v5").act_dim == 3
    vector = make_vector_env("Hopper-v5", 2)
    obs, _ = vector.reset(seed=[0, 1])
    assert obs.dtype == np.float32 and obs.shape == (2, 11)
