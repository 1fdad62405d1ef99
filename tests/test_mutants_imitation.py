"""What the GAN and BC share, checked setting by setting and against the formulas it implements."""

from dataclasses import replace

import numpy as np
import pytest
import torch

from oneshot import imitation
from oneshot.envs import env_spaces
from oneshot.errors import OneshotError
from oneshot.imitation import Curves, ImitationConfig, WindowBatches


@pytest.mark.parametrize(("name", "value"), [("samples", 0), ("window", 0),
                                             ("windows_per_update", 0), ("records", 0)])
def test_counts_below_one_are_refused_by_name(name, value):
    with pytest.raises(OneshotError, match=f"{name} must be a positive integer, got 0"):
        ImitationConfig("CartPole-v1", **{name: value})
    ImitationConfig("CartPole-v1", **{name: 1})  # one is the least of each


@pytest.mark.parametrize(("overrides", "message"), [
    ({"learning_rate": 0.0}, "learning_rate must be positive"),
    ({"hidden": ()}, "hidden must be positive layer sizes"),
    ({"hidden": (32, 0)}, "hidden must be positive layer sizes"),
    ({"order": "backwards"}, "order must be one of"),
])
def test_impossible_settings_are_refused(overrides, message):
    with pytest.raises(OneshotError, match=message):
        ImitationConfig("CartPole-v1", **overrides)
    ImitationConfig("CartPole-v1", learning_rate=1e-9, hidden=(1,), order="sequential")


def test_settings_are_replaced_by_name_and_a_wrong_name_is_named():
    config = ImitationConfig("CartPole-v1")
    changed = imitation.with_settings(config, {"window": 7, "records": 3})
    assert (changed.window, changed.records, changed.samples) == (7, 3, config.samples)
    with pytest.raises(OneshotError, match="'bogus' is not a setting of ImitationConfig"):
        imitation.with_settings(config, {"zzz": 1, "bogus": 2})


def test_demonstrations_are_checked_for_presence_environment_and_length(cartpole_demo):
    with pytest.raises(OneshotError, match="no demonstration to learn from"):
        imitation.check_demonstrations([], "CartPole-v1")
    with pytest.raises(OneshotError, match="is for CartPole-v1, not Pendulum-v1"):
        imitation.check_demonstrations([cartpole_demo], "Pendulum-v1")
    one_step = replace(cartpole_demo, observations=cartpole_demo.observations[:1],
                       actions=cartpole_demo.actions[:1], rewards=cartpole_demo.rewards[:1])
    imitation.check_demonstrations(one_step, "CartPole-v1")  # no window asked: one step will do
    length = len(cartpole_demo)
    imitation.check_demonstrations(cartpole_demo, "CartPole-v1", window=length)
    with pytest.raises(OneshotError, match=f"window m={length + 1} is longer"):
        imitation.check_demonstrations(cartpole_demo, "CartPole-v1", window=length + 1)


def test_states_are_standardised_by_the_demonstrations_own_statistics(cartpole_demo, pendulum_demo):
    for demos in (cartpole_demo, [pendulum_demo, pendulum_demo]):
        demos = imitation.as_list(demos)
        raw = torch.as_tensor(np.concatenate([demo.observations for demo in demos]))
        data = imitation.prepare(demos)
        torch.testing.assert_close(data.state_mean, raw.mean(0))
        torch.testing.assert_close(data.state_std, raw.std(0, unbiased=False) + 1e-6)
        torch.testing.assert_close(data.states, (raw - raw.mean(0)) / data.state_std)
        assert len(data.expert_actions) == len(raw)


def test_expert_actions_are_one_hot_or_on_the_unit_scale(cartpole_demo, pendulum_demo):
    data = imitation.prepare(cartpole_demo)
    np.testing.assert_array_equal(data.expert_actions.argmax(-1).numpy(), cartpole_demo.actions)
    assert torch.equal(data.expert_actions.sum(-1), torch.ones(len(cartpole_demo)))
    spaces = env_spaces("Pendulum-v1")  # torques in [-2, 2]
    unit = imitation.to_unit(torch.tensor([[-2.0], [0.0], [1.0], [2.0]]), spaces)
    torch.testing.assert_close(unit, torch.tensor([[-1.0], [0.0], [0.5], [1.0]]))
    torch.testing.assert_close(imitation.prepare(pendulum_demo).expert_actions,
                               torch.as_tensor(pendulum_demo.actions) / 2)


def test_the_discriminator_loss_is_minus_the_log_likelihood_of_its_verdicts():
    expert = torch.tensor([[[0.5], [2.0]], [[-1.0], [0.0]]])
    generated = torch.tensor([[[-0.5], [1.0]], [[3.0], [-2.0]]])
    loss = imitation.discriminator_loss(expert, generated)
    expected = -(torch.log(torch.sigmoid(expert)) + torch.log(1 - torch.sigmoid(generated)))
    torch.testing.assert_close(loss, expected.mean(dim=(1, 2)))
    torch.testing.assert_close(imitation.discriminator_loss(expert[0], generated[0]), loss[0])


def test_one_seed_draws_one_initial_generator_of_the_papers_shape():
    config = ImitationConfig("CartPole-v1", hidden=(5, 6))
    first, again = imitation.initial_generator(config, 3), imitation.initial_generator(config, 3)
    other = imitation.initial_generator(config, 4)
    shapes = [tuple(layer.weight.shape) for layer in first if hasattr(layer, "weight")]
    assert shapes == [(5, 4), (6, 5), (2, 6)]
    assert all(torch.equal(a, b) for a, b in zip(first.parameters(), again.parameters(),
                                                 strict=True))
    assert not torch.equal(first[0].weight, other[0].weight)


def test_a_batch_is_the_next_windows_in_order_cut_to_the_budget(cartpole_demo):
    config = ImitationConfig("CartPole-v1", window=3, windows_per_update=2, order="sequential")
    short = replace(cartpole_demo, observations=cartpole_demo.observations[:6],
                    actions=cartpole_demo.actions[:6], rewards=cartpole_demo.rewards[:6])
    batches = WindowBatches(config, short, seed=0)
    assert batches.next(100).tolist() == [0, 1, 2, 1, 2, 3]
    assert batches.next(4).tolist() == [2, 3, 4, 3]
    assert batches.next(100).tolist() == [0, 1, 2, 1, 2, 3]  # four windows, and round again
    two = WindowBatches(config, [short, short], seed=0)
    assert [two.next(6).tolist() for _ in range(4)][2:] == [[6, 7, 8, 7, 8, 9],
                                                           [8, 9, 10, 9, 10, 11]]


def test_curves_average_each_stretch_of_updates():
    curves = Curves(ImitationConfig("CartPole-v1", samples=100, records=4))  # one per 25
    for update in range(10):
        curves.add(10 * (update + 1), loss=torch.tensor(float(update + 1)),
                   pair=torch.tensor([update, -update], dtype=torch.float32))
    assert [record["samples"] for record in curves.records] == [30, 50, 80, 100]
    assert [record["loss"] for record in curves.records] == [[2.0], [4.5], [7.0], [9.5]]
    assert curves.records[0]["pair"] == [1.0, -1.0]


def test_curves_record_every_update_when_records_outnumber_samples():
    curves = Curves(ImitationConfig("CartPole-v1", samples=3, records=10))
    for samples in (1, 2, 3):
        curves.add(samples, loss=torch.tensor(float(samples)))
    assert [record["loss"] for record in curves.records] == [[1.0], [2.0], [3.0]]
