"""The paper's GAN for K seeds at once, fast: chapter 4's algorithm, gradients by hand.

:func:`train` runs :func:`oneshot.gan.train_plain`'s algorithm for several
seeds side by side: the K generators and discriminators as rows of one tensor
(``oneshot.fast.batched``), the update's gradients written out (:func:`update`),
run as C built for the networks' shape (``oneshot.fast.native``), or in torch,
compiled ahead of time by inductor for long runs (``oneshot.fast.compiled``).
Seed k starts from the plain trainer's weights and reads its windows and noise;
``tests/test_gan.py``, ``tests/test_fast.py`` and ``tests/test_native.py`` hold
the paths to the plain trainer within tolerances.  The appendix's section "The
fast trainer" explains each step.
"""

import time
from collections.abc import Sequence
from functools import partial

import torch
import torch.nn.functional as F
from tqdm.auto import tqdm

from oneshot.envs import EnvSpaces, env_spaces, seed_everything
from oneshot.fast.batched import Stack, adam, adam_corrections, backward, forward, tanh
from oneshot.fast.compiled import Update, by_budget
from oneshot.fast.native import native_update
from oneshot.gan import (
    GANConfig,
    GANResult,
    generator_loss,
    gumbel_perturbed,
    initial_networks,
)
from oneshot.imitation import (
    Curves,
    Demonstrations,
    WindowBatches,
    check_demonstrations,
    discriminator_loss,
    prepare,
)


def train(config: GANConfig, demos: Demonstrations, seeds: Sequence[int] = (0,),
          progress: bool = False, snapshots: int = 0, compile: bool | None = None,
          threads: int = 1, native: bool = True) -> GANResult:
    """:func:`oneshot.gan.train_plain`'s algorithm for K seeds at once, fast (appendix).

    Seed k starts from the weights, and reads the windows and the noise, that
    ``oneshot.gan.train_plain(config, demos, seeds[k])`` would; the update is
    :func:`update`, the plain one's arithmetic with the gradients written
    out, for all K seeds in one call.  With ``native`` (the default) that update
    runs as C (``oneshot.fast.native``), built for the networks' shape in a few
    seconds once per machine; without it, or where no C compiler builds it, it runs in torch,
    compiled by inductor (``oneshot.fast.compiled``) when ``compile`` is true,
    or by default when the budget is at least ``oneshot.fast.compiled.COMPILE_FROM``
    samples.  ``snapshots`` > 0 keeps that many copies of the networks along
    training (chapter 4's animation of D).  ``threads``: torch's thread count
    (the C update runs on one).  Deterministic per seed on one machine for one
    set of seeds and one thread count.
    """
    check_demonstrations(demos, config.env_id, config.window)
    spaces = env_spaces(config.env_id)
    seeds = list(seeds)
    seed_everything(seeds[0], threads)  # a fixed thread count: the same numbers on one machine
    data = prepare(demos)
    networks = [initial_networks(config, data, seed) for seed in seeds]
    g_stack = Stack((spaces.obs_dim, *config.hidden, spaces.act_dim))
    d_stack = Stack((spaces.obs_dim + data.expert_actions.shape[1], *config.hidden, 1))
    g, d = g_stack.stack([G for G, _ in networks]), d_stack.stack([D for _, D in networks])
    g_moments, d_moments = torch.zeros(2, *g.shape), torch.zeros(2, *d.shape)
    fused = (native_update(config, spaces, data) if native else None) or Update(
        partial(update, config, spaces, g_stack, d_stack), by_budget(config.samples, compile),
        key=repr((config.discrete_input, config.generator_loss, spaces)))
    batches = [WindowBatches(config, demos, seed) for seed in seeds]
    noise = [torch.Generator().manual_seed(seed) for seed in seeds]
    gumbel = spaces.discrete and config.discrete_input == "gumbel"
    result = GANResult(config, seeds, [], [], data)
    curves, totals = Curves(config), torch.zeros(4, len(seeds))
    pending = 0  # updates since the last record
    snapshot_every, next_snapshot = (config.samples // snapshots if snapshots else 0), 0
    corrections = adam_corrections(-(-config.samples // config.batch_size), config.learning_rate)
    no_noise = torch.zeros(())
    bar = tqdm(total=config.samples, desc=f"GAN {config.env_id}", unit="sample",
               unit_scale=True, disable=not progress)
    start = time.perf_counter()
    for correction in corrections:
        if snapshot_every and result.samples >= next_snapshot:
            result.snapshots.append(_snapshot(result.samples, g_stack, g, d_stack, d))
            next_snapshot += snapshot_every
        size = min(config.batch_size, config.samples - result.samples)
        t = torch.stack([b.next(size) for b in batches])  # (K, B): each seed's own windows
        uniform = (torch.stack([torch.rand((size, spaces.act_dim), generator=n) for n in noise])
                   if gumbel else no_noise)
        g, d, g_moments, d_moments, totals = fused(data.states, data.expert_actions, g, d,
                                                    g_moments, d_moments, correction, totals, t,
                                                    uniform)
        result.samples += size
        pending += 1
        if curves.due(result.samples):  # the loss records are read only here
            curves.record(result.samples, **dict(zip(CURVE_NAMES, totals / pending, strict=True)))
            totals, pending = torch.zeros_like(totals), 0
        if progress:
            bar.update(size)
    bar.close()
    result.seconds, result.compile_seconds = time.perf_counter() - start, fused.compile_seconds
    if snapshots:
        result.snapshots.append(_snapshot(result.samples, g_stack, g, d_stack, d))
    result.generators, result.discriminators = g_stack.state_dicts(g), d_stack.state_dicts(d)
    result.curves = curves.records
    return result


CURVE_NAMES = ("d_loss", "g_loss", "d_expert", "d_generated")


def update(config: GANConfig, spaces: EnvSpaces, g_stack: Stack, d_stack: Stack,
           states: torch.Tensor, expert_actions: torch.Tensor, g: torch.Tensor,
           d: torch.Tensor, g_moments: torch.Tensor, d_moments: torch.Tensor,
           correction: torch.Tensor, totals: torch.Tensor, t: torch.Tensor, uniform: torch.Tensor
           ) -> tuple[torch.Tensor, ...]:
    """One update of :func:`oneshot.gan.train_plain` for K seeds, gradients by hand (appendix).

    ``states`` and ``expert_actions`` are the demonstration's (``DemoTensors``),
    arguments rather than constants so that one compiled update serves every
    demonstration of a length; ``g`` and ``d`` are the K generators and
    discriminators (``oneshot.fast.batched.Stack``), the moments their Adam
    states, ``correction`` this step's row of ``batched.adam_corrections``,
    ``t`` (K, B) the timesteps of each seed's batch and ``uniform`` its Gumbel
    noise.  Returns the new weights and moments, and ``totals`` plus this
    update's (D loss, G loss, mean D on the
    expert's pairs, mean D on G's), each (K,).  Pure: no input is modified.
    """
    s, a_expert = states[t], expert_actions[t]
    size = t.shape[1]
    G = g_stack.layers(g)
    g_outputs = forward(G, s)
    a_generated, saved = _squash(g_outputs[-1], uniform, spaces, config.discrete_input)

    # D's step, eq. 4.3: d/dz softplus(-z) = -sigmoid(-z), d/dz softplus(z) = sigmoid(z)
    D = d_stack.layers(d)
    pairs = torch.cat([torch.cat([s, a_expert], -1), torch.cat([s, a_generated], -1)], dim=1)
    d_outputs = forward(D, pairs)
    expert_logits, generated_logits = d_outputs[-1].split(size, dim=1)
    d_loss = discriminator_loss(expert_logits, generated_logits)
    grad_logits = torch.cat([-torch.sigmoid(-expert_logits), torch.sigmoid(generated_logits)],
                            dim=1) / size
    d_grad, _ = backward(D, d_outputs, grad_logits)
    d, d_moments = adam(d, d_grad, d_moments, correction)

    # G's step, eq. 4.6, through the updated D to its action input, then through G
    D = d_stack.layers(d)
    outputs = forward(D, torch.cat([s, a_generated], -1))
    logits = outputs[-1]
    g_loss = generator_loss(logits, config.generator_loss)
    sign = 1 if config.generator_loss == "saturating" else -1
    _, grad_pairs = backward(D, outputs, -torch.sigmoid(sign * logits) / size, weights=False)
    grad_raw = _squash_backward(grad_pairs[..., spaces.obs_dim:], saved, spaces)
    g_grad, _ = backward(G, g_outputs, grad_raw)
    g, g_moments = adam(g, g_grad, g_moments, correction)
    records = torch.stack([d_loss, g_loss, torch.sigmoid(expert_logits).mean(dim=(1, 2)),
                           torch.sigmoid(generated_logits).mean(dim=(1, 2))])
    return g, d, g_moments, d_moments, totals + records


def _squash(raw: torch.Tensor, uniform: torch.Tensor, spaces: EnvSpaces, discrete_input: str
            ) -> tuple[torch.Tensor, torch.Tensor]:
    """``oneshot.gan.generated_actions`` for pre-drawn noise, and what its backward needs."""
    if not spaces.discrete:
        actions = tanh(raw)
        return actions, actions
    logits = gumbel_perturbed(raw, uniform) if discrete_input == "gumbel" else raw
    probabilities = torch.softmax(logits, dim=-1)
    if discrete_input == "softmax":
        return probabilities, probabilities
    return F.one_hot(probabilities.argmax(-1), spaces.act_dim).to(raw.dtype), probabilities


def _squash_backward(grad_actions: torch.Tensor, saved: torch.Tensor, spaces: EnvSpaces
                     ) -> torch.Tensor:
    """d loss / d raw output of G: through tanh, or through the softmax (straight-through too)."""
    if not spaces.discrete:
        return grad_actions * (1 - saved ** 2)
    return saved * (grad_actions - (grad_actions * saved).sum(-1, keepdim=True))


def _snapshot(samples: int, g_stack: Stack, g: torch.Tensor, d_stack: Stack, d: torch.Tensor
              ) -> dict:
    return {"samples": samples, "generator": g_stack.state_dicts(g),
            "discriminator": d_stack.state_dicts(d)}
