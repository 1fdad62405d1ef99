"""Chapters 5 and 6's figures that set methods or settings side by side, from committed results.

Each is the text column wide (``oneshot.pictures.style``) and draws records
the package computed: a reproduction's test returns and training minutes
beside the paper's (chapter 5), its GAIL curves, every method's filmstrip
from one start, and the ablations of the study, one panel per environment
(:func:`oneshot.pictures.figures.ablation_plot`).
"""

from collections.abc import Mapping, Sequence

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from oneshot import paper
from oneshot.lab.reproduce import PAPER_METHODS
from oneshot.lab.study import Ablation
from oneshot.pictures.figures import ablation_plot
from oneshot.pictures.render import comparison_filmstrip
from oneshot.pictures.style import COLUMN
from oneshot.policies import Policy


def gail_curves(results: dict, envs: Sequence[str]) -> Figure:
    """GAIL's learning curves of a reproduction: one row per environment, the true mean
    return of the training episodes against environment steps (left) and wall minutes
    (right), one line per training seed, with the expert's test return dashed."""
    fig, axes = plt.subplots(len(envs), 2, figsize=(COLUMN, 2.6 * len(envs)), squeeze=False,
                             layout="constrained")
    for row, env_id in zip(axes, envs, strict=True):
        methods = results["environments"][env_id]["methods"]
        for seed, curve in zip(results["training_seeds"], methods["gail"]["curves"],
                               strict=True):
            # the record has a point per rollout; the return is logged at some of them
            points = [c for c in curve if c["mean_return"] is not None]
            returns = [c["mean_return"] for c in points]
            row[0].plot([c["steps"] for c in points], returns, lw=1, label=f"seed {seed}")
            row[1].plot([c["seconds"] / 60 for c in points], returns, lw=1)
        for ax, label in zip(row, ("environment steps", "wall minutes"), strict=True):
            ax.axhline(methods["trpo"]["mean"], color="tab:green", ls="--", lw=1,
                       label="TRPO expert")
            ax.set_xlabel(label)
            ax.set_title(f"GAIL on {env_id}")
        row[0].set_ylabel("training return")
        row[0].ticklabel_format(axis="x", style="sci", scilimits=(0, 0), useMathText=True)
    axes[0, 0].legend(ncols=2)
    return fig


def ablation_figure(ablations: Mapping[str, Ablation], rows: Mapping[str, Sequence[dict]],
                    experts: Mapping[str, float], height: float = 3.4) -> Figure:
    """One ablation in every environment it was run in, one panel each, titled by the
    environment: ``ablations``, ``rows`` (the study's rows) and ``experts`` (the
    expert's return on the same episodes) are keyed by environment."""
    fig, axes = plt.subplots(1, len(ablations), figsize=(COLUMN, height), squeeze=False,
                             layout="constrained")
    for number, (ax, (env_id, ablation)) in enumerate(zip(axes[0], ablations.items(),
                                                           strict=True)):
        by_name = {row["name"]: row for row in rows[env_id]}
        ablation_plot(ax, ablation, by_name, experts[env_id],
                      title=env_id if len(ablations) > 1 else None)
        if number:  # the panels share the first one's y label
            ax.set_ylabel("")
    return fig


COLOURS = {"trpo": "tab:green", "gan-literal": "tab:purple", "gan": "tab:blue",
           "bc": "tab:orange"}
"""Each of the paper's methods' colour in chapter 5's figures."""

_RETURN_NAMES = {"trpo": "TRPO", "gan-literal": "GAN literal", "gan": "GAN chosen", "bc": "BC"}
# the paper's lines: one GAN, drawn once, after both readings of it
_PAPER_LINES = {"trpo": "paper, TRPO expert", "gan": "paper, GAN (both readings)"}


def _returns_panel(ax: Axes, env_id: str, entry: dict, training_seeds: Sequence[int],
                   rng: np.random.Generator) -> None:
    """Every test episode's return, a column per policy, the method's name under its group."""
    position, ticks, seeds, groups = 0.0, [], [], {}
    for method in PAPER_METHODS:
        group_start = position
        # one shipped expert; every other row a policy per training seed
        names = [""] if method == "trpo" else training_seeds
        for seed, returns in zip(names, entry["methods"][method]["returns"], strict=True):
            jitter = rng.uniform(-0.3, 0.3, len(returns))
            ax.scatter(position + jitter, returns, s=4, alpha=0.5, color=COLOURS[method])
            ax.plot([position - 0.35, position + 0.35], [np.mean(returns)] * 2, color="black",
                    lw=1.2)
            ticks.append(position)
            seeds.append(str(seed))
            position += 1
        groups[method] = (group_start + position - 1) / 2
        position += 0.6
        if method in _PAPER_LINES:
            ax.axhline(paper.TABLE1[env_id][method].mean, color=COLOURS[method], ls="--",
                       lw=0.9, label=_PAPER_LINES[method])
    # a tick per policy, labelled by its training seed, and the method's name under each
    # group, whose middle seed's label matplotlib would otherwise drop as hidden by the name
    ax.xaxis.remove_overlapping_locs = False
    ax.set_xticks(ticks, seeds, minor=True)
    ax.set_xticks(list(groups.values()), [_RETURN_NAMES[m] for m in groups])
    ax.tick_params(axis="x", which="major", length=0, pad=14)
    ax.set_title(env_id)
    ax.set_ylabel("episode return")
    ax.legend()


def returns_by_policy(results: dict) -> Figure:
    """Every test episode's return of a reproduction, one panel per environment and one
    column of dots per policy (the expert, then each imitator's training seeds, labelled by
    seed), each policy's mean as a black bar and the paper's means dashed."""
    environments = results["environments"]
    fig, axes = plt.subplots(len(environments), 1, figsize=(COLUMN, 3.2 * len(environments)),
                             squeeze=False, layout="constrained")
    rng = np.random.default_rng(0)  # the jitter of the dots, the same on every build
    for ax, (env_id, entry) in zip(axes[:, 0], environments.items(), strict=True):
        _returns_panel(ax, env_id, entry, results["training_seeds"], rng)
    axes[-1, 0].set_xlabel("policy (method and training seed)")
    return fig


def shown_seed_labels(fig: Figure) -> list[str]:
    """The minor tick labels a drawn figure shows (:func:`returns_by_policy`'s seeds)."""
    fig.canvas.draw()
    return [label.get_text() for ax in fig.axes
            for label in ax.get_xticklabels(minor=True) if label.get_visible()]


def minutes_against_paper(results: dict) -> Figure:
    """Table 2 as bars: per environment and timed method the paper's training minutes and
    the reproduction's, on a log scale."""
    fig, ax = plt.subplots(figsize=(COLUMN, 3), layout="constrained")
    names = {"trpo": "TRPO expert", "gan": "GAN, chosen"}
    labels, paper_minutes, our_minutes = [], [], []
    for env_id, entry in results["environments"].items():
        for method, timing in entry["timing"].items():
            labels.append(f"{env_id}\n{names[method]}")
            paper_minutes.append(paper.TABLE2[env_id][method].mean)
            our_minutes.append(timing["minutes_mean"])
    x = np.arange(len(labels))
    ax.bar(x - 0.2, paper_minutes, 0.4, label=f"paper ({paper.MACHINE.split(' @')[0]})")
    ax.bar(x + 0.2, our_minutes, 0.4, label="this reproduction")
    ax.set_yscale("log")
    ax.set_xticks(x, labels)
    ax.set_ylabel("minutes for $10^7$ iterations")
    ax.legend()
    return fig


def every_method_filmstrip(env_id: str, expert: Policy,
                           choices: Mapping[tuple[str, str], Policy], start: int,
                           steps: Sequence[int]) -> Figure:
    """The expert's filmstrip (top) over every method's from ``reset(seed=start)``.

    ``choices`` maps a method and its data (``"demonstration"`` or the mirror image added)
    to its policy, as :func:`oneshot.pictures.figures.policy_explorer` takes them; a row
    is named by the method, and ``+ mirror`` under it where the mirror image was added.
    """
    shown = {"TRPO\nexpert": expert}
    for (method, data), policy in choices.items():
        shown[method if data == "demonstration" else f"{method}\n+ mirror"] = policy
    return comparison_filmstrip(env_id, shown, start, steps)
