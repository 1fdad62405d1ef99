"""The GAN's own parts: its chosen settings, G's action as D sees it, eq. 4.6, D's verdicts."""

import numpy as np
import pytest
import torch

from oneshot import gan
from oneshot.envs import env_spaces
from oneshot.errors import OneshotError
from oneshot.nets import mlp


def test_the_study_chooses_per_environment_and_overrides_win():
    assert gan.default_config("CartPole-v1").discrete_input == "softmax"
    assert gan.default_config("CartPole-v1", discrete_input="gumbel").discrete_input == "gumbel"
    hopper = gan.default_config("Hopper-v5", samples=10)
    assert (hopper.window, hopper.windows_per_update, hopper.samples) == (50, 8, 10)
    assert gan.default_config("Pendulum-v1") == gan.GANConfig("Pendulum-v1")  # the base
    pendulum = gan.default_config("Pendulum-v1", window=100, windows_per_update=4)
    assert (pendulum.window, pendulum.windows_per_update) == (100, 4)
    assert pendulum == gan.GANConfig("Pendulum-v1", window=100, windows_per_update=4)
    with pytest.raises(OneshotError, match="discrete_input must be one of"):
        gan.GANConfig("CartPole-v1", discrete_input="hard")


def test_box_actions_reach_the_discriminator_squashed_by_tanh():
    raw = torch.tensor([[-3.0], [0.2], [4.0]])
    torch.testing.assert_close(gan.generated_actions(raw, env_spaces("Pendulum-v1"), "gumbel",
                                                     torch.Generator()), torch.tanh(raw))


def test_gumbel_noise_is_minus_log_minus_log_of_the_uniform_draw():
    raw = torch.tensor([0.5, -1.0, 2.0])
    uniform = torch.tensor([0.3, 0.9, 0.0])
    noisy = gan.gumbel_perturbed(raw, uniform)
    torch.testing.assert_close(noisy[:2], raw[:2] - torch.log(-torch.log(uniform[:2])))
    # a draw of exactly 0 is clamped to 1e-10, not sent to minus infinity
    assert noisy[2].item() == pytest.approx(2.0 - np.log(-np.log(1e-10)))


def test_gumbel_actions_are_one_hot_samples_of_the_softmax():
    spaces = env_spaces("CartPole-v1")
    logits = torch.log(torch.tensor([0.2, 0.8])).expand(20_000, 2)
    actions = gan.generated_actions(logits, spaces, "gumbel", torch.Generator().manual_seed(0))
    assert torch.equal(actions.sum(-1), torch.ones(20_000))
    assert set(actions.flatten().tolist()) == {0.0, 1.0}
    assert actions[:, 1].mean().item() == pytest.approx(0.8, abs=0.015)
    repeat = gan.generated_actions(logits, spaces, "gumbel", torch.Generator().manual_seed(0))
    assert torch.equal(actions, repeat)


def test_the_two_generator_losses_are_the_two_lines_of_eq_4_6():
    logits = torch.tensor([[[-1.0], [0.5]], [[2.0], [0.0]]])
    d = torch.sigmoid(logits)
    torch.testing.assert_close(gan.generator_loss(logits, "non-saturating"),
                               -torch.log(d).mean(dim=(1, 2)))
    torch.testing.assert_close(gan.generator_loss(logits, "saturating"),
                               torch.log(1 - d).mean(dim=(1, 2)))


def test_the_discriminator_sees_a_state_and_an_action_encoded_as_the_experts(cartpole_demo):
    config = gan.default_config("CartPole-v1")
    data = gan.prepare(cartpole_demo)
    _, discriminator = gan.initial_networks(config, data, seed=0)
    assert discriminator[0].in_features == 4 + 2 and discriminator[-1].out_features == 1


def test_a_one_seed_result_is_its_own_policy_and_its_snapshots_are_policies(cartpole_demo):
    config = gan.default_config("CartPole-v1", samples=400, window=10, windows_per_update=4)
    result = gan.train_plain(config, cartpole_demo, seed=1)
    assert result.samples == 400 and result.seeds == [1] and result.seconds > 0
    states = cartpole_demo.observations
    np.testing.assert_array_equal(result.policy()(states), result.policy(0)(states))
    default_seed = gan.train_plain(gan.default_config("CartPole-v1", samples=10), cartpole_demo)
    assert default_seed.seeds == [0]
    untrained, _ = gan.initial_networks(config, result.data, seed=1)
    result.snapshots = [{"samples": 0, "generator": [untrained.state_dict()]}]
    generator = mlp([4, 32, 32, 2])
    generator.load_state_dict(untrained.state_dict())
    with torch.no_grad():
        expected = generator((torch.as_tensor(states) - result.data.state_mean)
                             / result.data.state_std).argmax(-1).numpy()
    np.testing.assert_array_equal(result.policy(snapshot=0)(states), expected)


def test_the_discriminators_output_is_its_probability_on_raw_pairs(pendulum_demo):
    config = gan.default_config("Pendulum-v1", samples=200, hidden=(6, 5))
    result = gan.train_plain(config, pendulum_demo, seed=0)
    weights = result.discriminators[0]
    observations, actions = pendulum_demo.observations[:9], pendulum_demo.actions[:9]
    network = mlp([3 + 1, 6, 5, 1])
    network.load_state_dict(weights)
    states = (torch.as_tensor(observations) - result.data.state_mean) / result.data.state_std
    pairs = torch.cat([states, torch.as_tensor(actions) / 2], -1)
    with torch.no_grad():
        expected = torch.sigmoid(network(pairs))[:, 0].numpy()
    output = gan.discriminator_output(weights, result.data, "Pendulum-v1", observations, actions)
    np.testing.assert_allclose(output, expected, rtol=1e-6)


def test_the_shortcut_measures_read_each_snapshot(cartpole_demo):
    config = gan.default_config("CartPole-v1", samples=200, hidden=(4,))
    result = gan.train_plain(config, cartpole_demo, seed=0)
    generator, discriminator = gan.initial_networks(config, result.data, seed=0)
    with torch.no_grad():  # a generator that mostly prefers action 1, more on some states
        generator[-1].bias.copy_(torch.tensor([-1.0, 1.0]))
    result.snapshots = [{"generator": [generator.state_dict()],
                         "discriminator": [discriminator.state_dict()]}]
    distance, margin = gan.shortcut_measures(result, 0)
    assert distance.shape == margin.shape == (1,)
    states, expert = result.data.states, result.data.expert_actions
    with torch.no_grad():
        probabilities = torch.softmax(generator(states), -1)
        assert 0 < probabilities[:, 0].mean() < 0.5  # both actions are chosen somewhere
        d_expert = torch.sigmoid(discriminator(torch.cat([states, expert], -1)))
        d_soft = torch.sigmoid(discriminator(torch.cat([states, probabilities], -1)))
    same = probabilities.argmax(-1) == expert.argmax(-1)
    assert distance[0] == pytest.approx(torch.median(1 - probabilities.max(-1).values).item())
    assert margin[0] == pytest.approx((d_expert[same] - d_soft[same]).mean().item(), abs=1e-6)
