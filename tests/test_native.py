"""The native GAN update (``oneshot.fast.native``, ``gan_update.c``) against torch's.

The C update is held to ``oneshot.fast.gan.update``, the torch update whose
gradients are written out, variant by variant, and the trainer on it to the
plain trainer (``nn.Sequential``, ``torch.optim.Adam``, autograd), with
tolerances: another order of sums and another tanh round differently.
"""

import os
from functools import partial

import pytest
import torch

from oneshot import gan
from oneshot.envs import env_spaces
from oneshot.fast import compiled, native
from oneshot.fast import gan as fast_gan
from oneshot.fast.batched import Stack, adam_corrections
from oneshot.imitation import WindowBatches, prepare

VARIANTS = [("CartPole-v1", "softmax", "non-saturating"),
            ("CartPole-v1", "straight-through", "saturating"),
            ("CartPole-v1", "gumbel", "non-saturating"),
            ("Pendulum-v1", "straight-through", "non-saturating"),
            ("Pendulum-v1", "straight-through", "saturating")]


def _updates(demo, discrete_input, generator_loss, seeds, hidden=(32, 32)):
    """Both updates of one variant, and the inputs of its first update for ``seeds``."""
    config = gan.default_config(demo.env_id, discrete_input=discrete_input,
                                generator_loss=generator_loss, hidden=hidden)
    spaces, data = env_spaces(demo.env_id), prepare(demo)
    networks = [gan.initial_networks(config, data, seed) for seed in seeds]
    g_stack = Stack((spaces.obs_dim, *config.hidden, spaces.act_dim))
    d_stack = Stack((spaces.obs_dim + data.expert_actions.shape[1], *config.hidden, 1))
    g, d = g_stack.stack([G for G, _ in networks]), d_stack.stack([D for _, D in networks])
    torch_update = partial(fast_gan.update, config, spaces, g_stack, d_stack)
    c_update = native.NativeUpdate(spaces, data.expert_actions.shape[1], config.hidden,
                                   discrete_input, generator_loss, config.batch_size)
    state = [g, d, torch.zeros(2, *g.shape), torch.zeros(2, *d.shape),
             torch.zeros(4, len(seeds))]
    batches = [WindowBatches(config, demo, seed) for seed in seeds]
    return config, spaces, data, torch_update, c_update, state, batches


@pytest.mark.parametrize("env, discrete_input, generator_loss", VARIANTS)
def test_the_native_update_is_torch_s_for_every_variant(
        c_compiler, env, discrete_input, generator_loss, cartpole_demo, pendulum_demo):
    """Ten updates of two seeds, the last on a short batch, from the same inputs."""
    demo = cartpole_demo if env == "CartPole-v1" else pendulum_demo
    config, spaces, data, torch_update, c_update, state, batches = _updates(
        demo, discrete_input, generator_loss, [0, 7])
    ours, theirs = [x.clone() for x in state], [x.clone() for x in state]
    corrections = adam_corrections(10, config.learning_rate)
    noise = torch.Generator().manual_seed(0)
    for step in range(10):
        size = config.batch_size if step < 9 else 37
        t = torch.stack([b.next(size) for b in batches])
        uniform = torch.rand((2, size, spaces.act_dim), generator=noise)
        inputs = (data.states, data.expert_actions)
        g, d, gm, dm, totals = ours
        ours = list(c_update(*inputs, g, d, gm, dm, corrections[step], totals, t, uniform))
        g, d, gm, dm, totals = theirs
        theirs = list(torch_update(*inputs, g, d, gm, dm, corrections[step], totals, t, uniform))
    for name, mine, reference in zip(("g", "d", "g moments", "d moments", "totals"),
                                     ours, theirs, strict=True):
        scale = reference.abs().max().item()
        assert (mine - reference).abs().max().item() <= 1e-5 * max(scale, 1.0), name
    assert not torch.equal(ours[0], state[0])  # it moved the weights


def test_the_native_update_takes_other_widths_and_depths(c_compiler, pendulum_demo):
    """A 3-layer 20-unit network: widths that are not a multiple of the vector's lanes."""
    config, _, data, torch_update, c_update, state, batches = _updates(
        pendulum_demo, "straight-through", "non-saturating", [1], hidden=(20, 20, 20))
    t = torch.stack([b.next(config.batch_size) for b in batches])
    step = adam_corrections(1, config.learning_rate)[0]
    args = (data.states, data.expert_actions)
    theirs = torch_update(*args, *[x.clone() for x in state[:4]], step, state[4].clone(), t,
                          torch.zeros(()))
    ours = c_update(*args, *state[:4], step, state[4], t, torch.zeros(()))
    for mine, reference in zip(ours, theirs, strict=True):
        assert (mine - reference).abs().max().item() < 1e-5


def test_the_native_tanh_is_torch_s_to_3e_7(c_compiler, pendulum_demo):
    c_update = _updates(pendulum_demo, "straight-through", "non-saturating", [0])[4]
    x = torch.cat([torch.linspace(-30, 30, 200_001), torch.tensor([0.0, 1e-30, -1e-8, 88.0,
                                                                   -88.0, 1e30, -1e30])])
    assert (c_update.tanh(x) - torch.tanh(x)).abs().max().item() < 3e-7
    assert c_update.tanh(torch.tensor([1e30, -1e30])).tolist() == [1.0, -1.0]


@pytest.mark.slow
@pytest.mark.parametrize("discrete_input", ["gumbel", "straight-through"])
def test_the_native_trainer_follows_the_plain_trainer(c_compiler, discrete_input,
                                                      cartpole_demo, pendulum_demo):
    """About 100 updates, two seeds side by side: seed 4 against the plain trainer's."""
    for demo in (cartpole_demo, pendulum_demo):
        config = gan.default_config(demo.env_id, samples=4_037, window=10,
                                    windows_per_update=4, discrete_input=discrete_input)
        fast = fast_gan.train(config, demo, [3, 4])
        plain = gan.train_plain(config, demo, seed=4)
        for name in ("generators", "discriminators"):
            reference, ours = getattr(plain, name)[0], getattr(fast, name)[1]
            assert max((reference[k] - ours[k]).abs().max().item() for k in reference) < 1e-5
        for plain_point, fast_point in zip(plain.curves, fast.curves, strict=True):
            assert abs(plain_point["d_loss"][0] - fast_point["d_loss"][1]) < 1e-5


def test_a_kept_library_is_loaded_not_built_again(c_compiler, monkeypatch, tmp_path,
                                                   pendulum_demo):
    monkeypatch.setenv(compiled.CACHE_ENV, str(tmp_path / "cache"))
    built = _updates(pendulum_demo, "straight-through", "non-saturating", [0])[4]
    libraries = list((tmp_path / "cache").glob("gan-*.so"))
    assert len(libraries) == 1 and oct(libraries[0].stat().st_mode & 0o777) != "0o777"
    runs = []
    real = native.subprocess.run
    monkeypatch.setattr(native.subprocess, "run", lambda command, **kw: (
        runs.append(command), real(command, **kw))[1])
    again = _updates(pendulum_demo, "straight-through", "non-saturating", [0])[4]
    assert [command[1:] for command in runs] == [["--version"]]  # asked, not built
    assert again.compile_seconds < built.compile_seconds


@pytest.mark.parametrize("plant", ["symlink", "writable"])
def test_a_library_or_folder_not_this_user_s_own_is_refused_with_one_line(
        c_compiler, plant, monkeypatch, tmp_path, capfd, pendulum_demo):
    monkeypatch.setenv(compiled.CACHE_ENV, str(tmp_path / "cache"))
    _updates(pendulum_demo, "straight-through", "non-saturating", [0])
    (library,) = (tmp_path / "cache").glob("gan-*.so")
    if plant == "symlink":  # the kept library's name pointing at a file of someone's choosing
        os.replace(library, tmp_path / "elsewhere.so")
        library.symlink_to(tmp_path / "elsewhere.so")
    else:
        (tmp_path / "cache").chmod(0o777)
    monkeypatch.setattr(native, "_warned", False)
    config = gan.default_config("Pendulum-v1", samples=800)
    result = fast_gan.train(config, pendulum_demo, [0])
    lines = [line for line in capfd.readouterr().err.splitlines() if line.startswith("oneshot:")]
    assert len(lines) == 1 and "cannot be built here" in lines[0] and "refusing" in lines[0]
    in_torch = fast_gan.train(config, pendulum_demo, [0], native=False)
    assert all(torch.equal(result.generators[0][k], in_torch.generators[0][k])
               for k in in_torch.generators[0])


def test_without_a_c_compiler_training_runs_in_torch_with_one_line(
        monkeypatch, capfd, pendulum_demo):
    monkeypatch.setenv("CC", "/nonexistent/gcc")
    monkeypatch.setattr(native, "_warned", False)
    config = gan.default_config("Pendulum-v1", samples=800)
    first = fast_gan.train(config, pendulum_demo, [0])
    second = fast_gan.train(config, pendulum_demo, [0])
    lines = [line for line in capfd.readouterr().err.splitlines() if line.startswith("oneshot:")]
    assert len(lines) == 1 and "cannot be built here" in lines[0], lines
    in_torch = fast_gan.train(config, pendulum_demo, [0], native=False)
    for result in (first, second):
        assert all(torch.equal(result.generators[0][k], in_torch.generators[0][k])
                   for k in in_torch.generators[0])


def test_a_kept_library_the_loader_cannot_read_is_built_again(c_compiler, monkeypatch,
                                                              tmp_path, pendulum_demo):
    monkeypatch.setenv(compiled.CACHE_ENV, str(tmp_path / "cache"))
    spaces = env_spaces("Pendulum-v1")
    constants = native.defines(spaces, 1, (32, 32), "straight-through", "non-saturating")
    path = native.library_path(native.compiler(), constants)
    path.parent.mkdir(mode=0o700)
    path.write_bytes(b"half a library")  # a crash mid-write by some other program
    path.chmod(0o600)
    c_update = _updates(pendulum_demo, "straight-through", "non-saturating", [0])[4]
    assert path.read_bytes()[:4] == b"\x7fELF"
    assert c_update.tanh(torch.tensor([0.5])).item() == pytest.approx(0.46211716, abs=3e-7)
