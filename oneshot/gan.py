"""The paper's model: a GAN that imitates one demonstration (chapters 3 and 4).

A generator G(s) -> a and a discriminator D(s, a), each a feed-forward network
with 2 hidden layers of 32 units trained by Adam at learning rate 3e-4, play
the game of the paper's eq. (2),

    L(G, D) = E[log D(s, a_D)] + E[log(1 - D(s, G(s)))],                   (eq. 4.1)

over the states s of ONE expert episode, fed as sub-demonstrations tau_k
(``oneshot.windows``) in a fresh random order on every pass.  No reward is
read and the environment is never stepped during training.

Sign convention.  The paper writes max_G min_D L.  Read literally, the inner
problem is unbounded: D -> 0 on expert pairs sends log D to minus infinity.
The well-posed game is the usual one, D maximises L and G minimises it, so
D(s, a) is the probability that (s, a) is the expert's.  The generator's loss
is either that minimax term itself, which saturates (vanishing gradient) when D
confidently rejects G's actions, or the non-saturating form of Goodfellow et
al., which is what is used in practice:

    saturating:      minimise  E[log(1 - D(s, G(s)))]             (eq. 4.6, first line)
    non-saturating:  minimise -E[log D(s, G(s))]                  (eq. 4.6, second line)

Actions.  A ``Box`` action is G's output squashed by tanh into the bounds.  A
``Discrete`` action enters D one-hot.  For G's action there are three choices:
its softmax probabilities (which gives D a shortcut: expert inputs are exactly
one-hot, G's never are), a straight-through one-hot (the argmax in the forward
pass, the softmax's gradient in the backward pass), or a hard Gumbel-softmax
sample.  The trained policy is deterministic: the squashed output, or the argmax.

Work is counted in iterations = state-action samples processed by one update
(one discriminator step and one generator step on the same batch), so 10^7
iterations is a definite budget.

Two trainers run this one algorithm.  :func:`train_plain` is one seed written
the plain way, two ``nn.Sequential`` networks, ``torch.optim.Adam`` and
autograd: chapter 4's listing.  :func:`oneshot.fast.gan.train` is K seeds
at once, fast: the same update with its gradients written out, on the stacked
networks of ``oneshot.fast.batched``, compiled for long runs; the tests hold
it to the plain one within tolerances.  What the GAN shares with BC and GAIL
(the demonstration as tensors, the windows) is in ``oneshot.imitation``, the
trained G as a policy and its checkpoint in ``oneshot.generator``; this
module holds the GAN's own parts.
"""

import time
from dataclasses import dataclass, field

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from oneshot.envs import EnvSpaces, env_spaces, seed_everything
from oneshot.errors import OneshotError
from oneshot.generator import GeneratorPolicy, export_policy
from oneshot.imitation import (
    Curves,
    Demonstrations,
    DemoTensors,
    ImitationConfig,
    WindowBatches,
    check_demonstrations,
    discriminator_loss,
    encode_actions,
    initial_generator,
    prepare,
    with_settings,
)
from oneshot.nets import mlp

GENERATOR_LOSSES = ("non-saturating", "saturating")
DISCRETE_INPUTS = ("straight-through", "gumbel", "softmax")


@dataclass(frozen=True)
class GANConfig(ImitationConfig):
    """Every setting of one GAN run: the shared ones, and the two only a GAN has.

    The defaults are the base of chapter 4's study (``oneshot.lab.study.BASE``);
    :func:`default_config` applies the study's choice for the environment.
    """

    generator_loss: str = "non-saturating"
    """'non-saturating' or 'saturating', the two forms of eq. 4.6."""
    discrete_input: str = "straight-through"
    """How G's discrete action enters D: 'straight-through', 'gumbel' or 'softmax'."""

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.generator_loss not in GENERATOR_LOSSES:
            raise OneshotError(f"generator_loss must be one of {GENERATOR_LOSSES}")
        if self.discrete_input not in DISCRETE_INPUTS:
            raise OneshotError(f"discrete_input must be one of {DISCRETE_INPUTS}")


CHOSEN: dict[str, dict] = {
    "CartPole-v1": {"discrete_input": "softmax"},
    "Pendulum-v1": {},
    "Hopper-v5": {},
}
"""Per environment, the settings chapter 4's study chose on the validation episodes: the
change of its best variant against the base (``oneshot.lab.study.chosen_variant``; a test
holds this to the committed study).  Any other environment runs the base."""

LITERAL = {"generator_loss": "saturating", "discrete_input": "softmax"}
"""The paper's eq. (2) read literally (chapter 5): G minimises the very term D maximises,
the saturating form, and a discrete G hands D its action probabilities as they are."""


def default_config(env_id: str, **overrides) -> GANConfig:
    """The study's choice for ``env_id`` (:data:`CHOSEN`), with ``overrides`` applied."""
    env_spaces(env_id)
    return with_settings(GANConfig(env_id), {**CHOSEN.get(env_id, {}), **overrides})


def generated_actions(raw: torch.Tensor, spaces: EnvSpaces, discrete_input: str,
                      noise: torch.Generator) -> torch.Tensor:
    """G's output as D's action input, differentiable in G's weights.

    Box: tanh, i.e. the action squashed into the bounds and expressed on D's
    [-1, 1] scale.  Discrete: see the module docstring.  ``noise`` draws the
    Gumbel noise.
    """
    if not spaces.discrete:
        return torch.tanh(raw)
    logits = raw
    if discrete_input == "gumbel":
        logits = gumbel_perturbed(raw, torch.rand(raw.shape, generator=noise))
    probabilities = torch.softmax(logits, dim=-1)
    if discrete_input == "softmax":
        return probabilities
    hard = F.one_hot(probabilities.argmax(-1), spaces.act_dim).to(raw.dtype)
    return probabilities + (hard - probabilities).detach()


def gumbel_perturbed(raw: torch.Tensor, uniform: torch.Tensor) -> torch.Tensor:
    """Logits plus Gumbel noise -log(-log u), from uniform draws u: a sample of the softmax."""
    return raw - torch.log(-torch.log(uniform.clamp_min(1e-10)))


# --- the objective ---------------------------------------------------------------


def generator_loss(generated_logits: torch.Tensor, kind: str) -> torch.Tensor:
    """G's loss, eq. 4.6: non-saturating, or saturating; shapes as for D's."""
    if kind == "saturating":
        return -F.softplus(generated_logits).mean(dim=(-2, -1))
    return F.softplus(-generated_logits).mean(dim=(-2, -1))


# --- training --------------------------------------------------------------------


@dataclass
class GANResult:
    """K trained generators (one per seed), their discriminators, loss curves and the cost."""

    config: GANConfig
    seeds: list[int]
    generators: list[dict[str, torch.Tensor]]
    """Per seed, G's weights as the ``state_dict`` of ``oneshot.nets.mlp``."""
    discriminators: list[dict[str, torch.Tensor]]
    data: DemoTensors
    curves: list[dict] = field(default_factory=list)
    """Per record: samples so far and, per seed, mean D and G losses and D's outputs."""
    snapshots: list[dict] = field(default_factory=list)
    samples: int = 0
    seconds: float = 0.0
    """Wall time of training, compilation included."""
    compile_seconds: float = 0.0
    """Of which compiling the update (``oneshot.fast.compiled``); 0 when run eagerly."""

    def policy(self, k: int = 0, snapshot: int | None = None) -> GeneratorPolicy:
        """The deterministic policy of the k-th seed, at the end or at a snapshot."""
        weights = (self.generators[k] if snapshot is None
                   else self.snapshots[snapshot]["generator"][k])
        return export_policy(weights, self.data, self.config)


def initial_networks(config: GANConfig, data: DemoTensors, seed: int
                     ) -> tuple[nn.Sequential, nn.Sequential]:
    """G and D as their seed makes them: ``torch.manual_seed(seed)``, then G, then D.

    Both trainers start from here, so seed k of :func:`oneshot.fast.gan.train` starts from the
    weights :func:`train_plain` starts from; BC (``oneshot.bc``) starts from
    the same G, through ``oneshot.imitation.initial_generator``.
    """
    spaces = env_spaces(config.env_id)
    generator = initial_generator(config, seed)
    discriminator = mlp([spaces.obs_dim + data.expert_actions.shape[1], *config.hidden, 1])
    return generator, discriminator


def train_plain(config: GANConfig, demos: Demonstrations,
                seed: int = 0) -> GANResult:
    """The paper's GAN for one seed, written plainly: eqs. 4.1, 4.3, 4.6.

    Chapter 4's listing.  :func:`oneshot.fast.gan.train` is the same
    algorithm for several seeds at once.
    """
    check_demonstrations(demos, config.env_id, config.window)
    spaces = env_spaces(config.env_id)
    seed_everything(seed)
    # standardised states, and the expert's actions as D sees them
    data = prepare(demos)
    G, D = initial_networks(config, data, seed)
    g_optimizer = torch.optim.Adam(G.parameters(), lr=config.learning_rate)
    d_optimizer = torch.optim.Adam(D.parameters(), lr=config.learning_rate)
    # windows tau_k, a fresh random order each pass
    batches = WindowBatches(config, demos, seed)
    noise = torch.Generator().manual_seed(seed)  # Gumbel noise (Discrete)
    curves, samples, start = Curves(config), 0, time.perf_counter()
    while samples < config.samples:
        # timesteps of this update's windows
        t = batches.next(config.samples - samples)
        s, a_expert = data.states[t], data.expert_actions[t]
        a_generated = generated_actions(G(s), spaces,
                                        config.discrete_input, noise)

        # D's step: descend eq. 4.3, i.e. ascend L of eq. 4.1: the
        # expert's pairs to 1, G's to 0
        expert_logits = D(torch.cat([s, a_expert], -1))
        generated_logits = D(torch.cat([s, a_generated.detach()], -1))
        d_loss = discriminator_loss(expert_logits, generated_logits)
        d_optimizer.zero_grad()
        d_loss.backward()
        d_optimizer.step()

        # G's step, through the updated D: descend eq. 4.6, non-saturating
        # (or saturating)
        g_logits = D(torch.cat([s, a_generated], -1))
        g_loss = generator_loss(g_logits, config.generator_loss)
        g_optimizer.zero_grad()
        # D's weights get gradients too; its next step zeroes them
        g_loss.backward()
        g_optimizer.step()

        samples += len(t)
        curves.add(samples, d_loss=d_loss, g_loss=g_loss,
                   d_expert=torch.sigmoid(expert_logits).mean(),
                   d_generated=torch.sigmoid(generated_logits).mean())
    return GANResult(config, [seed], [G.state_dict()], [D.state_dict()],
                     data, curves.records, samples=samples,
                     seconds=time.perf_counter() - start)


def discriminator_output(weights: dict[str, torch.Tensor], data: DemoTensors, env_id: str,
                         observations: np.ndarray, actions: np.ndarray) -> np.ndarray:
    """D(s, a), the probability that (s, a) is the expert's, for raw states and actions.

    ``weights`` is one discriminator's (a snapshot's, or
    ``result.discriminators[k]``); states are standardised and actions
    encoded exactly as in training (chapter 4's heatmap of D).
    """
    spaces = env_spaces(env_id)
    states = (torch.as_tensor(observations, dtype=torch.float32) - data.state_mean) / data.state_std
    encoded = encode_actions(torch.as_tensor(actions), spaces)
    network = mlp([spaces.obs_dim + encoded.shape[-1], *_hidden_sizes(weights), 1])
    network.load_state_dict(weights)
    with torch.inference_mode():
        return torch.sigmoid(network(torch.cat([states, encoded], -1)))[..., 0].numpy()


def shortcut_measures(result: GANResult, k: int) -> tuple[np.ndarray, np.ndarray]:
    """What chapter 4's shortcut figure plots, per snapshot of seed ``k`` of a discrete GAN.

    Form: the median over the demonstration's states of 1 - max_a p(a|s), G's
    distance from a one-hot action.  Margin: the mean of D(expert's pair) -
    D(s, p), G's probabilities as the softmax path hands them to D, over the
    states where G's most probable action is the expert's, so that only the
    action's form, not its choice, separates the two pairs.
    """
    spaces = env_spaces(result.config.env_id)
    states, expert_actions = result.data.states, result.data.expert_actions
    generator = mlp([spaces.obs_dim, *result.config.hidden, spaces.act_dim])
    discriminator = mlp([spaces.obs_dim + spaces.act_dim, *result.config.hidden, 1])
    distance, margin = [], []
    for snapshot in result.snapshots:
        generator.load_state_dict(snapshot["generator"][k])
        discriminator.load_state_dict(snapshot["discriminator"][k])
        with torch.no_grad():
            probabilities = torch.softmax(generator(states), -1)
            same = probabilities.argmax(-1) == expert_actions.argmax(-1)
            d_expert = torch.sigmoid(discriminator(torch.cat([states, expert_actions], -1)))
            d_soft = torch.sigmoid(discriminator(torch.cat([states, probabilities], -1)))
        distance.append(float(torch.median(1 - probabilities.max(-1).values)))
        margin.append(float((d_expert[same] - d_soft[same]).mean()))
    return np.array(distance), np.array(margin)


def _hidden_sizes(weights: dict[str, torch.Tensor]) -> list[int]:
    return [weights[f"{2 * i}.weight"].shape[0] for i in range(len(weights) // 2 - 1)]
