"""The built-in mirrors commute with the simulators, and augmentation keeps episodes whole."""

import numpy as np
import pytest

from oneshot.envs import make_env
from oneshot.errors import OneshotError
from oneshot.fast import bc as fast_bc
from oneshot.fast import gan as fast_gan
from oneshot.symmetry import Symmetry, augment, mirror, transformed, transition_error


def rollout(env_id: str, state: np.ndarray, actions: list) -> np.ndarray:
    """Observations after each action, starting the simulator from ``state``."""
    env = make_env(env_id, seed=0)
    env.reset(seed=0)
    env.unwrapped.state = state.copy()
    observations = []
    for action in actions:
        obs, _, terminated, _, _ = env.step(action)
        observations.append(obs)
        if terminated:  # stepping on would be undefined; the mirror must end here too
            break
    env.close()
    return np.asarray(observations)


def test_the_pendulum_mirror_commutes_with_the_dynamics():
    rng = np.random.default_rng(0)
    symmetry = mirror("Pendulum-v1")
    for _ in range(5):
        state = np.array([rng.uniform(-np.pi, np.pi), rng.uniform(-8, 8)])
        torques = [rng.uniform(-2, 2, size=1).astype(np.float32) for _ in range(50)]
        original = rollout("Pendulum-v1", state, torques)
        mirrored = rollout("Pendulum-v1", -state,
                           [symmetry.action(t[None])[0] for t in torques])
        np.testing.assert_allclose(symmetry.observation(original), mirrored, atol=1e-5)


def test_the_cartpole_mirror_commutes_with_the_dynamics():
    rng = np.random.default_rng(1)
    symmetry = mirror("CartPole-v1")
    for _ in range(5):
        state = rng.uniform(-0.05, 0.05, size=4)
        pushes = rng.integers(0, 2, size=30)
        original = rollout("CartPole-v1", state, [int(a) for a in pushes])
        mirrored = rollout("CartPole-v1", -state, [int(a) for a in symmetry.action(pushes)])
        assert len(original) == len(mirrored) > 5
        np.testing.assert_allclose(symmetry.observation(original), mirrored, atol=1e-6)


def test_a_wrong_map_is_caught_by_the_same_check():
    rng = np.random.default_rng(2)
    state = np.array([1.0, 0.5])
    torques = [rng.uniform(-2, 2, size=1).astype(np.float32) for _ in range(20)]
    original = rollout("Pendulum-v1", state, torques)
    unmapped_torques = rollout("Pendulum-v1", -state, torques)  # mirror the state only
    assert not np.allclose(mirror("Pendulum-v1").observation(original), unmapped_torques,
                           atol=1e-3)


def test_augmentation_doubles_the_episodes_and_keeps_them_valid(cartpole_demo, pendulum_demo):
    for demo in (cartpole_demo, pendulum_demo):
        symmetry = mirror(demo.env_id)
        both = augment([demo], symmetry)
        assert len(both) == 2 and both[0] is demo
        image = both[1]
        assert image.actions.dtype == demo.actions.dtype and len(image) == len(demo)
        back = transformed(image, symmetry)
        np.testing.assert_array_equal(back.observations, demo.observations)
        np.testing.assert_array_equal(back.actions, demo.actions)
        assert image.provenance["transformed_by"] == symmetry.name


def test_an_environment_without_a_builtin_mirror_is_a_clear_error():
    with pytest.raises(OneshotError, match="no built-in symmetry for Acrobot-v1"):
        mirror("Acrobot-v1")


def test_windows_of_several_demonstrations_never_cross_between_them(cartpole_demo):
    from oneshot.windows import demonstration_windows

    lengths = [len(cartpole_demo), 37]
    index = demonstration_windows(lengths, 20)
    starts, ends = index[:, 0], index[:, -1]
    assert len(index) == (lengths[0] - 19) + (lengths[1] - 19)
    assert not np.any((starts < lengths[0]) & (ends >= lengths[0]))


def test_gan_and_bc_train_on_a_demonstration_and_its_mirror_image(pendulum_demo):
    from oneshot import gan

    both = augment([pendulum_demo], mirror("Pendulum-v1"))
    config = gan.default_config("Pendulum-v1", samples=2_000)
    for trainer in (fast_gan.train, fast_bc.train):
        result = trainer(config, both, [0])
        assert result.samples == 2_000
        assert len(result.data.states) == 2 * len(pendulum_demo)
        assert abs(float(result.data.state_mean[1])) < 1e-6  # sin theta is balanced by its mirror


def test_a_mirrored_demonstration_is_an_episode_the_simulator_allows(cartpole_demo,
                                                                    pendulum_demo):
    for demo in (cartpole_demo, pendulum_demo):
        assert transition_error(demo) < 1e-5
        assert transition_error(transformed(demo, mirror(demo.env_id))) < 1e-5
    states_only = Symmetry("states only", mirror("Pendulum-v1").observation, lambda a: a)
    assert transition_error(transformed(pendulum_demo, states_only)) > 0.01
