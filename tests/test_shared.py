"""What the plain and the fast trainers share, tested on its own.

A test that the fast trainer matches the plain one cannot see a mistake in
the code both call: the demonstration as tensors (``prepare``), the
discriminator's loss, and the trained G as a policy (``export_policy``).
Each is checked here against the formula it implements, computed
independently in numpy or float64.
"""

from dataclasses import replace

import gymnasium as gym
import numpy as np
import pytest
import torch

from oneshot.demos import Demonstration
from oneshot.envs import env_spaces
from oneshot.generator import export_policy
from oneshot.imitation import ImitationConfig, discriminator_loss, encode_actions, prepare
from oneshot.nets import mlp

# --- the discriminator's loss, eq. 4.1 -----------------------------------------------------


def naive_loss(expert: torch.Tensor, generated: torch.Tensor) -> torch.Tensor:
    """-mean(log D(expert) + log(1 - D(generated))), D = sigmoid, in float64 over the batch."""
    d_expert, d_generated = torch.sigmoid(expert.double()), torch.sigmoid(generated.double())
    return -(torch.log(d_expert) + torch.log(1 - d_generated)).mean(dim=(-2, -1))


def test_the_discriminator_loss_is_eq_4_1():
    noise = torch.Generator().manual_seed(0)
    expert = 3 * torch.randn(64, 1, generator=noise)
    generated = 3 * torch.randn(64, 1, generator=noise) + 1
    loss = discriminator_loss(expert, generated)
    assert loss.shape == ()
    assert loss.item() == pytest.approx(naive_loss(expert, generated).item(), rel=1e-6)
    # D calls the expert real and the generated fake: swapped, the loss is another number
    assert discriminator_loss(generated, expert).item() != pytest.approx(loss.item(), rel=1e-3)


def test_the_discriminator_loss_is_each_seeds_own_mean():
    noise = torch.Generator().manual_seed(1)
    expert, generated = (2 * torch.randn(3, 50, 1, generator=noise) for _ in range(2))
    loss = discriminator_loss(expert, generated)
    assert loss.shape == (3,)
    for k in range(3):
        assert loss[k].item() == pytest.approx(
            naive_loss(expert[k], generated[k]).item(), rel=1e-6)


def test_a_discriminator_sure_and_right_costs_nothing_sure_and_wrong_costs_much():
    sure = torch.full((4, 1), 30.0)
    assert discriminator_loss(sure, -sure).item() == pytest.approx(0, abs=1e-12)
    # softplus, not log(sigmoid): no overflow to infinity where D is wrong and certain
    assert discriminator_loss(-sure, sure).item() == pytest.approx(60, rel=1e-6)


# --- the demonstration as the networks see it ------------------------------------------------


def demonstration(env_id: str, length: int, seed: int) -> Demonstration:
    """A demonstration of the environment's own random states and actions, off-centre."""
    env = gym.make(env_id)
    env.action_space.seed(seed)
    rng = np.random.default_rng(seed)
    dim = env.observation_space.shape[0]
    observations = (rng.normal(size=(length, dim)) * rng.uniform(0.1, 3, dim)
                    + rng.uniform(-1, 1, dim)).astype(np.float32)
    actions = np.array([env.action_space.sample() for _ in range(length)])
    env.close()
    return Demonstration(env_id, observations, actions, np.zeros(length), seed=seed)


@pytest.mark.parametrize("env_id", ["CartPole-v1", "Pendulum-v1"])
def test_states_are_standardised_by_the_demonstrations_own_statistics(env_id):
    demos = [demonstration(env_id, 40, 0), demonstration(env_id, 25, 1)]
    data = prepare(demos)
    states = np.concatenate([demo.observations for demo in demos]).astype(np.float64)
    mean, std = states.mean(axis=0), states.std(axis=0)
    np.testing.assert_allclose(data.state_mean.numpy(), mean, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(data.state_std.numpy(), std, rtol=1e-4)
    np.testing.assert_allclose(data.states.numpy(), (states - mean) / std, rtol=1e-4, atol=1e-5)
    np.testing.assert_allclose(data.states.numpy().mean(axis=0), 0, atol=1e-5)
    np.testing.assert_allclose(data.states.numpy().std(axis=0), 1, rtol=1e-4)


def test_discrete_actions_are_one_hot():
    demo = demonstration("CartPole-v1", 30, 2)
    actions = prepare(demo).expert_actions.numpy()
    assert actions.shape == (30, 2)
    expected = np.zeros((30, 2))
    expected[np.arange(30), demo.actions] = 1
    np.testing.assert_array_equal(actions, expected)


def test_box_actions_are_mapped_from_their_bounds_to_minus_one_one():
    demo = demonstration("Pendulum-v1", 30, 3)
    space = gym.make("Pendulum-v1").action_space  # torques in [-2, 2]
    actions = prepare(demo).expert_actions.numpy()
    expected = (demo.actions - space.low) / (space.high - space.low) * 2 - 1
    np.testing.assert_allclose(actions, expected, rtol=1e-6, atol=1e-7)
    assert actions.min() >= -1 and actions.max() <= 1
    bounds = np.array([[-2.0], [2.0], [0.0]], np.float32)
    edges = Demonstration("Pendulum-v1", demo.observations[:3], bounds, np.zeros(3), seed=0)
    np.testing.assert_allclose(prepare(edges).expert_actions.numpy(), [[-1], [1], [0]])


def test_box_bounds_that_are_not_symmetric_are_mapped_as_well():
    spaces = replace(env_spaces("Pendulum-v1"), act_dim=2, action_low=np.array([0.0, -3.0]),
                     action_high=np.array([4.0, -1.0]))
    actions = torch.tensor([[0.0, -3.0], [4.0, -1.0], [1.0, -2.5]])
    np.testing.assert_allclose(encode_actions(actions, spaces).numpy(),
                               [[-1, -1], [1, 1], [-0.5, -0.5]], atol=1e-7)


# --- the trained G as a policy -----------------------------------------------------------------


@pytest.mark.parametrize("env_id", ["CartPole-v1", "Pendulum-v1"])
def test_the_exported_policy_standardises_raw_observations_as_g_was_trained(env_id):
    demo = demonstration(env_id, 60, 4)
    data = prepare(demo)
    config = ImitationConfig(env_id, hidden=(16, 16))
    torch.manual_seed(0)
    net = mlp([demo.observations.shape[1], 16, 16, data.expert_actions.shape[1]])
    policy = export_policy(net.state_dict(), data, config)

    raw = demonstration(env_id, 200, 5).observations  # states G has not seen, unstandardised
    mean = demo.observations.astype(np.float64).mean(axis=0)
    std = demo.observations.astype(np.float64).std(axis=0)
    with torch.no_grad():
        outputs = net(torch.as_tensor((raw - mean) / std, dtype=torch.float32)).numpy()
    actions = policy(raw)
    if env_id == "CartPole-v1":
        assert actions.shape == (200,)
        agreed = (outputs.argmax(axis=1) == actions).mean()
        # the argmax may flip where G's two logits all but tie
        margin = np.abs(outputs[:, 0] - outputs[:, 1])
        assert agreed == 1 or (margin[outputs.argmax(axis=1) != actions] < 1e-5).all()
    else:
        low, high = -2.0, 2.0  # Pendulum's torque bounds
        np.testing.assert_allclose(actions, low + (np.tanh(outputs) + 1) / 2 * (high - low),
                                   rtol=1e-4, atol=1e-5)
