"""The fast trainers' parts against the plain ones: gradients, Adam, the compiled update."""

import contextlib
import io
import os

import pytest
import torch
import torch._dynamo
import torch._inductor.config
from torch import nn

from oneshot import bc, gan
from oneshot.envs import env_spaces
from oneshot.fast import batched, compiled
from oneshot.fast import bc as fast_bc
from oneshot.fast import gan as fast_gan
from oneshot.fast.compiled import Update
from oneshot.imitation import WindowBatches, initial_generator, prepare
from oneshot.nets import mlp


def _networks(sizes, count):
    torch.manual_seed(0)
    return [mlp(list(sizes)) for _ in range(count)]


def test_the_stack_round_trips_the_networks_weights():
    stack = batched.Stack((3, 32, 32, 2))
    networks = _networks(stack.sizes, 3)
    flat = stack.stack(networks)
    assert flat.shape == (3, stack.count) == (3, 3 * 32 + 32 + 32 * 32 + 32 + 32 * 2 + 2)
    for network, weights in zip(networks, stack.state_dicts(flat), strict=True):
        assert all(torch.equal(network.state_dict()[name], weights[name]) for name in weights)


def test_forward_and_the_hand_written_backward_agree_with_autograd():
    stack = batched.Stack((4, 32, 32, 1))
    networks = _networks(stack.sizes, 2)
    flat = stack.stack(networks)
    x = torch.randn(2, 50, 4)
    outputs = batched.forward(stack.layers(flat), x)
    grad_output = torch.randn(2, 50, 1)
    grad, grad_input = batched.backward(stack.layers(flat), outputs, grad_output)
    for k, network in enumerate(networks):
        x_k = x[k].clone().requires_grad_()
        out = network(x_k)
        assert torch.allclose(out, outputs[-1][k], atol=1e-6)
        (out * grad_output[k]).sum().backward()
        # the network's own gradients, laid out as the stack lays out weights
        for m in network:
            if isinstance(m, nn.Linear):
                m.weight.data, m.bias.data = m.weight.grad, m.bias.grad
        expected = stack.stack([network])[0]
        assert torch.allclose(grad[k], expected, atol=1e-5)
        assert torch.allclose(grad_input[k], x_k.grad, atol=1e-6)
    _, only_input = batched.backward(stack.layers(flat), outputs, grad_output, weights=False)
    assert torch.equal(only_input, grad_input)


def _adam_runs(learning_rate: float) -> tuple[torch.Tensor, torch.Tensor]:
    """A thousand steps of batched.adam at ``learning_rate``, and of torch.optim.Adam at 3e-4."""
    torch.manual_seed(1)
    weights = torch.randn(1, 20)
    parameter = nn.Parameter(weights[0].clone())
    optimizer = torch.optim.Adam([parameter], lr=3e-4)
    moments = torch.zeros(2, 1, 20)
    for correction in batched.adam_corrections(1000, learning_rate):
        grad = torch.randn(1, 20)
        parameter.grad = grad[0].clone()
        optimizer.step()
        weights, moments = batched.adam(weights, grad, moments, correction)
    return weights[0], parameter.detach()


def test_adam_follows_torch_optim_adam_over_a_thousand_steps():
    assert torch.allclose(*_adam_runs(3e-4), atol=1e-6)
    assert not torch.allclose(*_adam_runs(3.3e-4), atol=1e-6)


def test_the_fast_tanh_is_tanh():
    x = torch.linspace(-100, 100, 200_001)
    assert (batched.tanh(x) - torch.tanh(x)).abs().max() < 3e-7


def test_the_fast_bc_update_reports_the_plain_supervised_loss(cartpole_demo, pendulum_demo):
    for demo in (cartpole_demo, pendulum_demo):
        config = bc.default_config(demo.env_id, window=10, windows_per_update=4)
        spaces, data = env_spaces(demo.env_id), prepare(demo)
        stack = batched.Stack((spaces.obs_dim, *config.hidden, spaces.act_dim))
        G = initial_generator(config, 0)
        g = stack.stack([G])
        t = WindowBatches(config, demo, 0).next(config.batch_size)
        *_, totals = fast_bc.update(config, spaces, stack, data.states, data.expert_actions, g,
                                    torch.zeros(2, *g.shape),
                                    batched.adam_corrections(1, config.learning_rate)[0],
                                    torch.zeros(1), t[None])
        raw, expert = G(data.states[t]), data.expert_actions[t]
        assert totals.item() == pytest.approx(
            bc.supervised_loss(raw, expert, spaces.discrete).item(), abs=1e-6)
    # a Box action is squashed by the function given, the fast tanh for the fast update
    assert bc.supervised_loss(raw, expert, False, squash=lambda x: x) == \
        ((raw - expert) ** 2).sum(-1).mean(-1)


def _max_difference(first: dict, second: dict) -> float:
    return max((first[name] - second[name]).abs().max().item() for name in first)


@pytest.mark.slow
def test_the_compiled_update_follows_the_plain_trainer(compiler, cartpole_demo, pendulum_demo):
    """One compilation per environment (tens of seconds cold): Gumbel CartPole, and Pendulum."""
    for demo in (cartpole_demo, pendulum_demo):
        config = gan.default_config(demo.env_id, samples=4_037, window=10, windows_per_update=4)
        fast = fast_gan.train(config, demo, [3, 4], native=False, compile=True)
        plain = gan.train_plain(config, demo, seed=4)
        assert fast.compile_seconds > 0  # it did compile, here or from inductor's cache
        for name in ("generators", "discriminators"):
            assert _max_difference(getattr(plain, name)[0], getattr(fast, name)[1]) < 1e-5
        for plain_point, fast_point in zip(plain.curves, fast.curves, strict=True):
            assert abs(plain_point["d_loss"][0] - fast_point["d_loss"][1]) < 1e-5


def test_compiled_bc_follows_the_plain_one(compiler, pendulum_demo):
    config = bc.default_config("Pendulum-v1", samples=4_037, window=10, windows_per_update=4)
    fast = fast_bc.train(config, pendulum_demo, [5, 6], compile=True)
    assert fast.compile_seconds > 0
    assert _max_difference(bc.train_plain(config, pendulum_demo, 5).generators[0],
                           fast.generators[0]) < 1e-5


@pytest.mark.slow
def test_without_a_compiler_training_falls_back_to_eager_with_one_line(
        capfd, monkeypatch, tmp_path, cartpole_demo):
    monkeypatch.setenv(compiled.CACHE_ENV, str(tmp_path))  # no package of an earlier run
    monkeypatch.setattr(compiled, "_warned", False)
    config = gan.default_config("CartPole-v1", samples=2_037, window=10, windows_per_update=4)
    # inductor's own patch: monkeypatch's undo left cpp.cxx missing, and every later build in
    # this test's process failed
    compilers = torch._inductor.config.cpp.cxx
    with torch._inductor.config.patch({"cpp.cxx": ("/nonexistent/g++",)}):
        fallen = fast_gan.train(config, cartpole_demo, [0], native=False, compile=True)
        again = fast_gan.train(config, cartpole_demo, [0], native=False, compile=True)
    assert torch._inductor.config.cpp.cxx == compilers
    lines = [line for line in capfd.readouterr().err.splitlines() if line.startswith("oneshot:")]
    assert len(lines) == 1 and "training eagerly" in lines[0] and "C++ compiler" in lines[0]
    eager = fast_gan.train(config, cartpole_demo, [0], native=False, compile=False)
    for result in (fallen, again):
        assert result.compile_seconds == 0
        assert _max_difference(result.generators[0], eager.generators[0]) == 0
    assert not list(tmp_path.iterdir())  # no package, and no half-built one


def test_a_failing_update_still_fails_after_the_fallback():
    """The fallback reruns the update eagerly, so an error of the update itself surfaces."""
    def broken(x):
        return x @ torch.ones(3, 3)

    with pytest.raises(RuntimeError, match="cannot be multiplied"):
        Update(broken, compile=True)(torch.ones(2, 2))


@pytest.mark.slow
def test_two_threads_repeat_exactly(cartpole_demo):
    config = gan.default_config("CartPole-v1", samples=4_000)
    first, second = (fast_gan.train(config, cartpole_demo, [1, 2], threads=2) for _ in range(2))
    assert first.curves == second.curves
    assert _max_difference(first.generators[1], second.generators[1]) == 0
    torch.set_num_threads(1)


# --- the compiled update kept on disk ---------------------------------------------------


def _double(x: torch.Tensor) -> tuple[torch.Tensor]:
    return (2 * x,)


def test_a_package_is_named_by_all_it_depends_on():
    x = torch.ones(3)
    name = compiled.package_key(_double, "a", (x,))
    assert name == compiled.package_key(_double, "a", (torch.zeros(3),))  # values do not count
    others = {compiled.package_key(_double, "b", (x,)),  # a setting
              compiled.package_key(_double, "a", (torch.ones(4),)),  # a shape
              compiled.package_key(_double, "a", (torch.ones(3, dtype=torch.float64),)),
              compiled.package_key(lambda x: (x,), "a", (x,))}  # another function
    assert name not in others and len(others) == 4


@pytest.mark.parametrize("unsafe", ["symlinked folder", "open folder", "linked package",
                                    "symlinked package"])
def test_a_cache_another_user_could_write_is_refused(unsafe, tmp_path, monkeypatch, capfd):
    """Loading a package runs its code: refused, and training goes on eagerly, in one line."""
    folder = tmp_path / "cache"
    folder.mkdir(mode=0o700)
    monkeypatch.setattr(compiled, "_warned", False)
    x = torch.ones(3)
    package = folder / f"{compiled.package_key(_double, '', (x,))}.pt2"
    if unsafe == "symlinked folder":
        (tmp_path / "link").symlink_to(folder)
        folder = tmp_path / "link"
    elif unsafe == "open folder":
        folder.chmod(0o777)
    elif unsafe == "linked package":
        (tmp_path / "other.pt2").write_bytes(b"code")
        os.link(tmp_path / "other.pt2", package)
    else:
        (tmp_path / "other.pt2").write_bytes(b"code")
        package.symlink_to(tmp_path / "other.pt2")
    monkeypatch.setenv(compiled.CACHE_ENV, str(folder))
    update = Update(_double, compile=True)
    assert torch.equal(update(x)[0], 2 * x)
    assert update.compiled is None and update.compile_seconds == 0
    lines = [line for line in capfd.readouterr().err.splitlines() if line.startswith("oneshot:")]
    assert len(lines) == 1 and "refusing a compiled-update" in lines[0], lines


COMPILED_RUN = """
import hashlib
from oneshot import gan
from oneshot.lab import shipped
from oneshot.demos import Demonstration
from oneshot.fast import gan as fast_gan

demo = Demonstration.load(shipped.demo_path("CartPole-v1"), "CartPole-v1")
config = gan.default_config("CartPole-v1", samples=8_000)
result = fast_gan.train(config, [demo], [0], native=False, compile=True)
weights = b"".join(t.numpy().tobytes() for t in result.generators[0].values())
print(result.compile_seconds, hashlib.sha256(weights).hexdigest())
"""


@pytest.mark.slow
def test_a_second_process_loads_the_package_built_by_the_first(compiler, tmp_path, monkeypatch):
    """The second run compiles nothing: it loads the first one's package and computes alike."""
    import subprocess
    import sys
    env = {**os.environ, compiled.CACHE_ENV: str(tmp_path)}
    runs = [subprocess.run([sys.executable, "-c", COMPILED_RUN], env=env, capture_output=True,
                           text=True, check=True) for _ in range(2)]
    (package,) = tmp_path.iterdir()  # one package, no temporary file left
    (first_seconds, first), (second_seconds, second) = (run.stdout.split() for run in runs)
    assert first == second
    assert float(second_seconds) < float(first_seconds)
    assert runs[1].stderr.count("oneshot:") == 0
    # a package the loader cannot read is built again in its place: here in this process,
    # the build standing in for a second cold compile by writing back the bytes it made
    # (the first process above ran the real build, whose rename into place is atomic)
    good = package.read_bytes()
    package.write_bytes(b"not a package")
    builds = []

    def build(function, args, path):
        builds.append(path)
        path.write_bytes(good)

    monkeypatch.setenv(compiled.CACHE_ENV, str(tmp_path))
    monkeypatch.setattr(compiled, "_build", build)
    namespace: dict = {}
    with contextlib.redirect_stdout(io.StringIO()) as printed:
        exec(COMPILED_RUN, namespace)
    assert builds == [package] and printed.getvalue().split()[1] == first
    assert package.read_bytes() == good and [*tmp_path.iterdir()] == [package]
