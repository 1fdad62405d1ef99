"""BC's two losses against torch's own, and a plain run's budget, curve and policy."""

import numpy as np
import torch
import torch.nn.functional as F

from oneshot import bc


def test_the_discrete_loss_is_the_cross_entropy_against_the_experts_action():
    raw = torch.tensor([[[0.3, -1.2], [2.0, 0.1], [-0.5, 0.5]],
                        [[1.0, 1.0], [0.0, -3.0], [0.7, 0.2]]])
    chosen = torch.tensor([[1, 0, 1], [0, 1, 0]])
    loss = bc.supervised_loss(raw, F.one_hot(chosen, 2).float(), discrete=True)
    expected = torch.stack([F.cross_entropy(raw[k], chosen[k]) for k in range(2)])
    torch.testing.assert_close(loss, expected)


def test_the_box_loss_is_the_squared_error_of_the_squashed_action_summed_over_its_parts():
    raw = torch.tensor([[0.2, -0.4], [1.5, 0.0], [-2.0, 0.3]])
    expert = torch.tensor([[0.1, -0.1], [0.9, 0.2], [-1.0, 0.0]])
    loss = bc.supervised_loss(raw, expert, discrete=False)
    torch.testing.assert_close(loss, ((torch.tanh(raw) - expert) ** 2).sum(-1).mean())


def test_a_clone_is_trained_for_its_budget_and_is_its_own_policy(cartpole_demo):
    config = bc.default_config("CartPole-v1", samples=300, window=10, windows_per_update=4,
                               records=3)
    result = bc.train_plain(config, cartpole_demo, seed=2)
    assert result.samples == 300 and result.seeds == [2] and result.seconds > 0
    assert [record["samples"] for record in result.curves] == [120, 200, 300]
    states = cartpole_demo.observations
    np.testing.assert_array_equal(result.policy()(states), result.policy(0)(states))
    assert bc.train_plain(bc.default_config("CartPole-v1", samples=10), cartpole_demo).seeds == [0]
    assert bc.default_config("CartPole-v1", window=9) == bc.BCConfig("CartPole-v1", window=9)
