import numpy as np
import pytest
import torch

from oneshot import bc, gan
from oneshot.demos import record_demonstration
from oneshot.envs import env_spaces
from oneshot.errors import OneshotError
from oneshot.evaluate import evaluate
from oneshot.policies import RandomPolicy, load_policy


def test_generator_and_discriminator_have_the_papers_shapes(cartpole_demo):
    result = gan.train(gan.default_config("CartPole-v1", samples=100), cartpole_demo, [0])
    shapes = [tuple(w.shape[1:]) for w in result.generator.weights]
    assert shapes == [(4, 32), (32, 32), (32, 2)]
    shapes = [tuple(w.shape[1:]) for w in result.discriminator.weights]
    assert shapes == [(4 + 2, 32), (32, 32), (32, 1)]
    config = gan.GANConfig("CartPole-v1")
    assert config.hidden == (32, 32) and config.learning_rate == 3e-4


def test_one_discriminator_step_moves_toward_separating_the_pairs(cartpole_demo):
    spaces = env_spaces("CartPole-v1")
    data = gan.prepare(cartpole_demo)
    generators = [torch.Generator().manual_seed(0)]
    generator = gan.StackedMLP([4, 32, 32, 2], generators)
    discriminator = gan.StackedMLP([6, 32, 32, 1], generators)
    optimizer = torch.optim.Adam(discriminator.parameters(), lr=3e-4)
    states, expert = data.states[None], data.expert_actions[None]
    fake = gan.generated_actions(generator(states), spaces, "straight-through", generators)

    def loss():
        return gan.discriminator_loss(discriminator(torch.cat([states, expert], -1)),
                                      discriminator(torch.cat([states, fake.detach()], -1)))

    before = loss()
    optimizer.zero_grad()
    before.sum().backward()
    optimizer.step()
    assert loss().item() < before.item()


def test_straight_through_is_one_hot_forward_and_softmax_backward():
    spaces = env_spaces("CartPole-v1")
    logits = torch.tensor([[[0.3, -0.2], [-1.0, 2.0]]], requires_grad=True)
    action = gan.generated_actions(logits, spaces, "straight-through", [])
    torch.testing.assert_close(action.detach(), torch.tensor([[[1.0, 0.0], [0.0, 1.0]]]))
    action[..., 1].sum().backward()
    probabilities = torch.softmax(logits.detach(), -1)
    expected = probabilities[..., 1:] * (torch.eye(2)[1] - probabilities)
    torch.testing.assert_close(logits.grad, expected)


def test_softmax_input_is_never_exactly_one_hot():
    spaces = env_spaces("CartPole-v1")
    action = gan.generated_actions(torch.tensor([[[5.0, -5.0]]]), spaces, "softmax", [])
    assert 0 < action[0, 0, 1].item() < 1e-3


def test_the_saturating_loss_vanishes_where_the_discriminator_rejects():
    confident_reject = torch.full((1, 4, 1), -8.0, requires_grad=True)  # D(s, G(s)) ~ 3e-4
    for kind, expect_small in [("saturating", True), ("non-saturating", False)]:
        logits = confident_reject.detach().clone().requires_grad_()
        gan.generator_loss(logits, kind).sum().backward()
        assert (logits.grad.abs().max().item() < 1e-3) == expect_small, kind


def test_samples_are_honoured_exactly(cartpole_demo):
    config = gan.default_config("CartPole-v1", samples=1_000, window=20, windows_per_update=3)
    result = gan.train(config, cartpole_demo, [0])
    assert result.samples == 1_000 and result.curves[-1]["samples"] == 1_000
    assert bc.train(config, cartpole_demo, [0]).samples == 1_000


@pytest.mark.parametrize(("window", "per_update", "samples", "discrete_input"),
                         [(10, 4, 3_000, "straight-through"), (7, 3, 2_999, "gumbel"),
                          (50, 8, 4_000, "softmax")])
def test_batched_seeds_equal_separate_runs(cartpole_demo, pendulum_demo, window, per_update,
                                           samples, discrete_input):
    for demo in (cartpole_demo, pendulum_demo):
        config = gan.default_config(demo.env_id, samples=samples, window=window,
                                    windows_per_update=per_update, discrete_input=discrete_input)
        together = gan.train(config, demo, [3, 4, 5])
        for k, seed in enumerate([3, 4, 5]):
            alone = gan.train(config, demo, [seed])
            for name, weight in alone.generator.export(0).items():
                assert torch.equal(together.generator.export(k)[name], weight), (seed, name)
        cloned = bc.train(config, demo, [3, 4, 5])
        alone = bc.train(config, demo, [5])
        for name, weight in alone.generator.export(0).items():
            assert torch.equal(cloned.generator.export(2)[name], weight), name


def test_gumbel_runs_are_deterministic_per_seed(cartpole_demo):
    config = gan.default_config("CartPole-v1", samples=2_000, discrete_input="gumbel")
    first = gan.train(config, cartpole_demo, [1, 2])
    second = gan.train(config, cartpole_demo, [2])
    for name, weight in second.generator.export(0).items():
        torch.testing.assert_close(first.generator.export(1)[name], weight, rtol=0, atol=0)


def test_a_demonstration_of_another_env_or_a_window_too_long(cartpole_demo, pendulum_demo):
    with pytest.raises(OneshotError, match="is for Pendulum-v1, not CartPole-v1"):
        gan.train(gan.default_config("CartPole-v1"), pendulum_demo)
    with pytest.raises(OneshotError, match="longer than the demonstration"):
        gan.train(gan.default_config("Pendulum-v1", window=201), pendulum_demo)
    with pytest.raises(OneshotError, match="window must be a positive integer"):
        gan.default_config("Pendulum-v1", window=0)
    with pytest.raises(OneshotError, match="generator_loss"):
        gan.default_config("Pendulum-v1", generator_loss="wasserstein")


def test_a_short_seeded_run_on_cartpole_beats_random_by_a_wide_margin(cartpole_demo):
    config = gan.default_config("CartPole-v1", samples=300_000)
    result = gan.train(config, cartpole_demo, [0])
    random_mean = evaluate("CartPole-v1", RandomPolicy("CartPole-v1")).mean
    assert evaluate("CartPole-v1", result.policy(0)).mean > 3 * random_mean


def test_behavioural_cloning_fits_the_demonstration(cartpole_demo):
    result = bc.train(gan.default_config("CartPole-v1", samples=1_000_000), cartpole_demo, [0])
    agreement = (result.policy(0)(cartpole_demo.observations) == cartpole_demo.actions).mean()
    assert agreement > 0.95


def test_box_policies_stay_inside_the_bounds(pendulum_demo):
    result = gan.train(gan.default_config("Pendulum-v1", samples=2_000), pendulum_demo, [0])
    actions = result.policy(0)(np.random.default_rng(0).normal(size=(500, 3)).astype(np.float32))
    assert actions.shape == (500, 1) and np.all(np.abs(actions) <= 2.0)


def test_saved_policies_round_trip_through_the_policy_loader(tmp_path, pendulum_demo):
    result = gan.train(gan.default_config("Pendulum-v1", samples=2_000), pendulum_demo, [0])
    path = tmp_path / "policy.pt"
    gan.save_policy(result.policy(0), path, "gan", {}, {"command": "test"})
    loaded = load_policy(str(path), "Pendulum-v1")
    states = pendulum_demo.observations
    np.testing.assert_array_equal(loaded(states), result.policy(0)(states))
    with pytest.raises(OneshotError, match="is for Pendulum-v1, not CartPole-v1"):
        load_policy(str(path), "CartPole-v1")


def test_record_then_imitate_is_deterministic():
    demo = record_demonstration("Pendulum-v1", RandomPolicy("Pendulum-v1", 1), seed=1)
    config = gan.default_config("Pendulum-v1", samples=1_000)
    first = gan.train(config, demo, [0]).policy(0)(demo.observations)
    second = gan.train(config, demo, [0]).policy(0)(demo.observations)
    np.testing.assert_array_equal(first, second)


def test_stacks_are_padded_to_even_only_where_a_lone_network_rounds_differently(monkeypatch):
    from oneshot import stacked

    shapes = [((4, 32, 32, 2), 400)]
    monkeypatch.setattr(stacked, "lone_network_is_exact", lambda sizes, batch: False)
    assert stacked.stack_seeds([1, 2, 3], shapes) == [1, 2, 3, 3]
    assert stacked.stack_seeds([1, 2], shapes) == [1, 2]
    monkeypatch.setattr(stacked, "lone_network_is_exact", lambda sizes, batch: True)
    assert stacked.stack_seeds([1, 2, 3], shapes) == [1, 2, 3]


@pytest.mark.parametrize("padded", ["generator", "discriminator", "both"])
def test_seeds_stay_identical_whichever_network_gets_the_pair_copy(cartpole_demo, monkeypatch,
                                                                  padded):
    from oneshot import stacked

    obs_dim = cartpole_demo.observations.shape[1]

    def exact(sizes, batch):
        is_generator = sizes[0] == obs_dim
        return not (padded == "both" or (padded == "generator") == is_generator)

    monkeypatch.setattr(stacked, "lone_network_is_exact", exact)
    config = gan.default_config("CartPole-v1", samples=1_200)
    together = gan.train(config, cartpole_demo, [3, 4, 5])
    alone = gan.train(config, cartpole_demo, [5])
    for name, weight in alone.generator.export(0).items():
        assert torch.equal(together.generator.export(2)[name], weight), name


class _AutogradTanh(torch.autograd.Function):
    """The activation as autograd would see it, node by node: the reference."""

    @staticmethod
    def forward(ctx, x):
        y = torch.sigmoid(x * 2).mul_(2).sub_(1)
        ctx.save_for_backward(y)
        return y

    @staticmethod
    def backward(ctx, grad):
        return torch.ops.aten.tanh_backward(grad, ctx.saved_tensors[0])


def _autograd_forward(network, x):
    for i, (weight, bias) in enumerate(zip(network.weights, network.biases, strict=True)):
        x = torch.baddbmm(bias, x, weight)
        if i < len(network.weights) - 1:
            x = _AutogradTanh.apply(x)
    return x


@pytest.mark.parametrize("count", [1, 2, 5])
def test_the_written_out_backward_equals_autograd_bit_for_bit(count):
    from oneshot import stacked

    generators = [torch.Generator().manual_seed(seed) for seed in range(count)]
    network = stacked.StackedMLP([6, 32, 32, 1], generators)
    x = torch.randn(count, 48, 6, generator=generators[0])
    upstream = torch.randn(count, 48, 1, generator=generators[0])
    gradients = []
    for forward in (network.forward, lambda inputs: _autograd_forward(network, inputs)):
        inputs = x.clone().requires_grad_(True)
        network.zero_grad()
        out = forward(inputs)
        (out * upstream).sum().backward()
        gradients.append([out, inputs.grad, *(p.grad.clone() for p in network.parameters())])
    for written, reference in zip(*gradients, strict=True):
        assert torch.equal(written, reference)

    inputs = x.clone().requires_grad_(True)
    network.zero_grad(set_to_none=True)
    (network(inputs, frozen=True) * upstream).sum().backward()
    assert torch.equal(inputs.grad, gradients[1][1])
    assert all(p.grad is None for p in network.parameters())
