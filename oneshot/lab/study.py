"""The study behind the GAN's defaults: the choices the paper leaves open (chapters 4 and 6).

The paper fixes the networks (2 x 32 units) and Adam's learning rate, and
leaves open the window length m, the batch, the generator's loss, how a
discrete action enters D, and which episode is the demonstration.  Each
variant below changes one of these against a fixed base, and is trained for
the full budget from five seeds, evaluated per seed over the 100 *validation*
episodes (``oneshot.evaluate.VALIDATION_SEED``): every choice made here is
made on them, and the tables that report (``oneshot.lab.reproduce``) score the
chosen settings on the test episodes, from other training seeds.
``python -m oneshot study --out DIR`` runs it, and with
``--part ablations`` chapter 6's ablations (:data:`ABLATIONS`: the window
length, the number of demonstrations, the budget, the mirror image, and
Pendulum's start state), whose points are variants too.  Each variant is
one unit of work of ``oneshot.lab.sweeps`` (:func:`variant_unit`), written to
``DIR/ENV/NAME.json`` when it finishes, so an interrupted study resumes where
it stopped, a variant whose settings changed is refused rather than mixed in,
and the variants can run on a Ray cluster.
"""

import functools
import re
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from oneshot import trpo
from oneshot.demos import Demonstration, record_demonstration
from oneshot.errors import OneshotError
from oneshot.evaluate import EPISODES, VALIDATION_SEED, episode_seeds, evaluate_on
from oneshot.lab import methods, shipped
from oneshot.lab.sweeps import Executor, Sweep, Unit, Worker, read_record

BASE: dict[str, Any] = {
    "window": 50, "windows_per_update": 8, "generator_loss": "non-saturating",
    "discrete_input": "straight-through", "order": "random", "samples": 10_000_000}
"""The reference point every variant changes one thing of."""

EXTRA_DEMO_SEED = 100
"""reset seed of a multi-demonstration variant's second episode; the next ones count up."""

GAN_ONLY = ("generator_loss", "discrete_input")
"""Settings of BASE that BC, which has no D, does not have."""


@dataclass(frozen=True)
class Variant:
    """One row of the study: a method, its settings, and the demonstration it learns from."""

    name: str
    method: str = "gan"
    changes: dict = field(default_factory=dict)
    demo_seed: int | None = None
    """reset seed of a demonstration recorded from the shipped expert; None: the shipped one."""
    mirrored: bool = False
    """Add the demonstration's mirror image (``oneshot.symmetry``): beyond the paper."""
    demos: int = 1
    """How many demonstrations: the one above, then ones from reset(seed=EXTRA_DEMO_SEED + i)."""

    def spec(self, env_id: str, seeds: int) -> dict:
        return {"env": env_id, "name": self.name, "method": self.method, "seeds": seeds,
                "settings": {**BASE, **self.changes}, "demo_seed": self.demo_seed,
                "mirrored": self.mirrored, "demos": self.demos}


GAN_BASE = Variant("base")
BUDGET_1E6 = Variant("budget 10^6", changes={"samples": 1_000_000})
BC_BASE = Variant("behavioural cloning", method="bc")
GAN_MIRROR = Variant("GAN + mirror image (beyond the paper)", mirrored=True)
BC_MIRROR = Variant("BC + mirror image (beyond the paper)", method="bc", mirrored=True)

SHARED = [
    Variant("saturating G loss", changes={"generator_loss": "saturating"}),
    Variant("m = 25, 16 windows per update", changes={"window": 25, "windows_per_update": 16}),
    Variant("m = 100, 4 windows per update", changes={"window": 100, "windows_per_update": 4}),
    Variant("16 windows per update (batch 800)", changes={"windows_per_update": 16}),
    BUDGET_1E6,
    BC_BASE,
]
"""The variants both environments study, after the base and any of their own."""
VARIANTS = {
    "CartPole-v1": [
        GAN_BASE,
        Variant("Gumbel-softmax action into D", changes={"discrete_input": "gumbel"}),
        Variant("softmax action into D (shortcut)", changes={"discrete_input": "softmax"}),
        *SHARED,
        GAN_MIRROR, BC_MIRROR,
    ],
    "Pendulum-v1": [
        GAN_BASE,
        *SHARED,
        Variant("demonstration from reset(seed=0)", demo_seed=0),
        Variant("demonstration from reset(seed=2)", demo_seed=2),
        GAN_MIRROR, BC_MIRROR,
    ],
    # chapter 7's locomotion task: the shared variants (no discrete action, no mirror image)
    "Hopper-v5": [
        GAN_BASE,
        *SHARED,
    ],
}


# --- chapter 6's ablations: one setting varied at a time, each point a Variant ---


@dataclass(frozen=True)
class Ablation:
    """One plot of chapter 6: a setting varied over values, per method a series of variants."""

    title: str
    axis: str
    series: dict[str, list[tuple[float | str, Variant]]]
    scale: str = "log"
    """'log' for a numeric setting, 'categorical' for named choices."""


def _window(m: int) -> Variant:
    """m-pair windows, as many per update as keep the batch at the base's 400 pairs."""
    if m == BASE["window"]:
        return GAN_BASE
    per_update = BASE["window"] * BASE["windows_per_update"] // m
    return Variant(f"m = {m}, {per_update} windows per update",
                   changes={"window": m, "windows_per_update": per_update})


def _budget(samples: int) -> Variant:
    if samples == BASE["samples"]:
        return GAN_BASE
    if samples == 1_000_000:
        return BUDGET_1E6
    mantissa, exponent = f"{samples:.0e}".split("e")
    factor = "" if mantissa == "1" else f"{mantissa} x "
    return Variant(f"budget {factor}10^{int(exponent)}", changes={"samples": samples})


def _demos(method: str, count: int) -> Variant:
    first = GAN_BASE if method == "gan" else BC_BASE
    if count == 1:
        return first
    return Variant(f"{method.upper()}, {count} demonstrations", method=method, demos=count)


def _start(seed: int | None, mirrored: bool) -> Variant:
    """The demonstration from ``reset(seed=seed)`` (None: the shipped one, seed 416)."""
    if seed is None:
        return GAN_MIRROR if mirrored else GAN_BASE
    name = f"demonstration from reset(seed={seed})"
    return Variant(f"GAN + mirror, {name}" if mirrored else name, demo_seed=seed,
                   mirrored=mirrored)


START_SEEDS = (None, 34, 39, 0, 1, 2, 3)
"""Pendulum's start-state study: two starts hanging down (the shipped 416, and 34), one at
the top (39), and the first four reset seeds, as a random start would draw them."""


def _ablations(env_id: str) -> list[Ablation]:
    demonstrations = Ablation(
        "number of demonstrations", "demonstrations",
        {label: [(n, _demos(method, n)) for n in (1, 2, 5, 10)]
         for label, method in (("GAN", "gan"), ("BC", "bc"))})
    if env_id not in ("CartPole-v1", "Pendulum-v1"):
        # beyond the paper's tasks, only how much more than one demonstration holds
        return [demonstrations]
    ablations = [
        Ablation("window length", "m (pairs per window; batch 400 pairs)",
                 {"GAN": [(m, _window(m)) for m in (10, 25, 50, 100, 200)]}),
        demonstrations,
        Ablation("training budget", "iterations (state-action samples)",
                 {"GAN": [(n, _budget(n)) for n in (300_000, 1_000_000, 3_000_000,
                                                     10_000_000, 30_000_000, 100_000_000)]}),
        Ablation("symmetry", "training data",
                 {"GAN": [("demonstration", GAN_BASE), ("+ mirror image", GAN_MIRROR)],
                  "BC": [("demonstration", BC_BASE), ("+ mirror image", BC_MIRROR)]},
                 scale="categorical"),
    ]
    if env_id == "Pendulum-v1":
        ablations.append(Ablation(
            "start state of the demonstration", "reset seed of the demonstration",
            {label: [(416 if seed is None else seed, _start(seed, mirrored))
                     for seed in START_SEEDS]
             for label, mirrored in (("GAN", False), ("GAN + mirror", True))},
            scale="categorical"))
    return ablations


ABLATIONS = {env_id: _ablations(env_id) for env_id in VARIANTS}
"""Chapter 6's ablations per environment, each plot a :class:`Ablation` of variants."""


def ablation_variants(env_id: str) -> list[Variant]:
    """Every variant the ablations of ``env_id`` need, each once, in plot order."""
    unique: dict[str, Variant] = {}
    for ablation in ABLATIONS[env_id]:
        for points in ablation.series.values():
            for _, variant in points:
                unique.setdefault(variant.name, variant)
    return list(unique.values())


PARTS = {"defaults": lambda env_id: VARIANTS[env_id], "ablations": ablation_variants}
"""The study's two parts: chapter 4's choice of defaults, chapter 6's ablations."""


# many variants share a demonstration: record each once
@functools.cache
def study_demonstration(env_id: str, demo_seed: int | None) -> Demonstration:
    """The shipped demonstration, or one recorded from the shipped expert at ``demo_seed``."""
    if demo_seed is None:
        return Demonstration.load(shipped.demo_path(env_id), env_id=env_id)
    expert = trpo.load_expert(shipped.expert_dir(env_id) / "expert.pt", env_id)
    return record_demonstration(env_id, expert, demo_seed)


def study_demonstrations(env_id: str, variant: Variant) -> list[Demonstration]:
    """The variant's first demonstration, then ``demos - 1`` more from the shipped expert."""
    extra = [study_demonstration(env_id, EXTRA_DEMO_SEED + i) for i in range(variant.demos - 1)]
    return [study_demonstration(env_id, variant.demo_seed), *extra]


@dataclass(frozen=True)
class StudyBudget:
    """How much work each variant does: FULL_BUDGET is the book's, QUICK_BUDGET a rehearsal."""

    seeds: int
    episodes: int
    """Evaluation episodes per seed."""
    samples_divisor: int
    """Each variant's iterations per seed are divided by this (the budget ablation keeps
    its proportions)."""


FULL_BUDGET = StudyBudget(seeds=5, episodes=EPISODES, samples_divisor=1)
QUICK_BUDGET = StudyBudget(seeds=2, episodes=5, samples_divisor=500)


@functools.cache
def demonstration_sources(env_id: str) -> dict:
    """The committed files every study demonstration of ``env_id`` comes from, by digest.

    A unit's key holds these, so that a unit made from another shipped expert or
    demonstration is refused rather than mixed in. It does not hold a recorded
    demonstration's own bytes: the expert's forward pass and the simulator round differently
    on another CPU (a recorded Pendulum episode's return differs in its sixth decimal
    between Intel and AMD), and the recipe, this expert from the variant's reset seeds, is what the
    settings name. The record keeps the bytes' digests (``demo_digests``) as provenance.
    """
    demo = Demonstration.load(shipped.demo_path(env_id), env_id=env_id)
    return {"shipped_demo": demo.digest(), "shipped_expert": shipped.expert_digest(env_id)}


def variant_unit(env_id: str, variant: Variant, budget: StudyBudget = FULL_BUDGET) -> Unit:
    """The unit of work that trains ``variant`` from every seed and evaluates each policy."""
    settings = variant.spec(env_id, budget.seeds)
    samples = max(1, settings["settings"]["samples"] // budget.samples_divisor)
    settings["settings"] = {**settings["settings"], "samples": samples}
    settings["evaluation_seeds"] = episode_seeds(VALIDATION_SEED, budget.episodes)
    settings["config"] = methods.imitation_config(_method(settings), env_id,
                                                  _trained(settings))
    settings["sources"] = demonstration_sources(env_id)
    return Unit(f"{env_id}/{_slug(variant.name)}", variant_task, settings,
                lambda: {"demos": study_demonstrations(env_id, variant)})


def _method(settings: dict) -> str:
    """The variant's method as ``oneshot.lab.methods`` names it: 'gan', 'bc', maybe '+mirror'."""
    return settings["method"] + ("+mirror" if settings["mirrored"] else "")


def _trained(settings: dict) -> dict:
    """The variant's settings that its trainer has (BC has no D)."""
    return {name: value for name, value in settings["settings"].items()
            if settings["method"] == "gan" or name not in GAN_ONLY}


def variant_task(settings: dict, inputs: dict, worker: Worker) -> dict:
    """Train one variant from seeds 0..seeds-1 and evaluate every policy (a unit's task)."""
    env_id, seeds, demos = settings["env"], settings["seeds"], inputs["demos"]
    demo, episodes = demos[0], settings["evaluation_seeds"]
    result = methods.imitate(_method(settings), env_id, demos, range(seeds), _trained(settings),
                             progress=worker.progress, threads=min(worker.threads, seeds))
    returns, agreement = [], []
    for k in range(seeds):
        policy = result.policy(k)
        returns.append(evaluate_on(env_id, policy, episodes).returns.tolist())
        acted = policy(demo.observations)
        agreement.append(float(np.mean(acted == demo.actions)) if demo.actions.ndim == 1
                         else float(np.mean(np.abs(acted - demo.actions))))
    seed_means = [float(np.mean(r)) for r in returns]
    return {
        **settings, "config": asdict(result.config), "demo_return": demo.total_return,
        "demo_digests": [d.digest() for d in demos],
        "train_seconds": round(result.seconds, 2), "returns": returns,
        "seed_means": seed_means, "mean": float(np.mean(seed_means)),
        "std_across_seeds": float(np.std(seed_means)),
        "std_across_episodes": float(np.std(np.concatenate(returns))),
        "demo_fit": agreement,
        "demo_fit_meaning": ("share of the demonstration's actions reproduced" if
                             demo.actions.ndim == 1 else
                             "mean absolute torque error on the demonstration's states"),
    }


def run_study(out: Path, env_ids: list[str], part: str = "defaults",
              budget: StudyBudget = FULL_BUDGET, executor: Executor | None = None,
              progress: bool = False, command: str = "") -> dict[str, list[dict]]:
    """Every variant of ``part`` for ``env_ids``, one unit each; returns {env: [row, ...]}.

    The units run on ``executor`` (this machine's cores by default) through
    :class:`oneshot.lab.sweeps.Sweep`, which claims ``out``, skips the variants
    already there and refuses one made with other settings.
    """
    units = [variant_unit(env_id, variant, budget)
             for env_id in env_ids for variant in PARTS[part](env_id)]
    with Sweep(out, executor, progress, command) as sweep:
        records = sweep.run(units, desc="study")
    rows: dict[str, list[dict]] = {}
    for unit in units:
        rows.setdefault(unit.settings["env"], []).append(records[unit.name])
    return rows


def candidates(env_id: str) -> list[Variant]:
    """The variants of chapter 4's study that Table 1's chosen GAN may be: the GAN at the
    paper's budget on the shipped demonstration, with nothing from beyond the paper."""
    return [v for v in VARIANTS[env_id] if v.method == "gan" and not v.mirrored
            and v.demos == 1 and v.demo_seed is None and "samples" not in v.changes]


def chosen_variant(rows: list[dict], env_id: str) -> Variant:
    """The candidate with the highest mean return over the validation episodes and seeds.

    ``rows`` are the study's results for ``env_id`` (:func:`load_study`); a row scored on
    other episodes than the validation ones is refused, so no choice sees a test episode.
    """
    by_name = {row["name"]: row for row in rows}
    scores = {}
    for variant in candidates(env_id):
        row = by_name.get(variant.name)
        if row is None:
            raise OneshotError(f"the study of {env_id} lacks the variant {variant.name!r}")
        if row.get("evaluation_seeds", {}).get("first") != VALIDATION_SEED:
            raise OneshotError(f"{env_id} {variant.name!r} was not scored on the validation "
                               f"episodes (reset seeds from {VALIDATION_SEED:,})")
        scores[variant.name] = row["mean"]
    best = max(scores, key=scores.__getitem__)
    return next(v for v in candidates(env_id) if v.name == best)


def load_study(folder: Path, part: str = "defaults") -> dict[str, list[dict]]:
    """The committed study, in study order, for the chapter's tables and plots."""
    return {env_id: [read_record(folder / env_id / f"{_slug(v.name)}.json", returns=list)
                     for v in PARTS[part](env_id)] for env_id in VARIANTS}


def _slug(name: str) -> str:
    return re.sub(r"[^a-z0-9]+", "-", name.lower()).strip("-")
