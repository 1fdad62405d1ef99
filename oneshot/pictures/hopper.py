"""Chapter 7's figures: the expert, its demonstration, GAIL on Hopper, the falls, the strip.

Each is the text column wide (``oneshot.pictures.style``).  The figures of the
committed results draw :class:`oneshot.lab.hopper_numbers.Committed`; those of
the episodes played live draw what the chapter played
(:func:`oneshot.lab.hopper_numbers.read_falls`).
"""

import re
from collections.abc import Mapping, Sequence
from typing import Any

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.figure import Figure

from oneshot.demos import Demonstration
from oneshot.envs import make_env
from oneshot.falls import Ending
from oneshot.lab import hopper_numbers
from oneshot.lab.hopper_numbers import HOPPER, TARGET, Committed, Falls
from oneshot.lab.reporting import SHORT_LABELS
from oneshot.pictures import render
from oneshot.pictures.figures import ablation_plot, state_distribution
from oneshot.pictures.render import filmstrip, render_episode
from oneshot.pictures.style import COLUMN
from oneshot.policies import Policy


def _curve(ax, curve: Sequence[dict], **style: object) -> None:
    # the record has a point per batch; the return is logged at some of them
    points = [c for c in curve if c["mean_return"] is not None]
    ax.plot([c["steps"] for c in points], [c["mean_return"] for c in points], lw=1, **style)


def expert_curve(c: Committed) -> Figure:
    """The shipped expert's training curve, its test score and the unscaled candidate's."""
    fig, ax = plt.subplots(figsize=(COLUMN, 3.2), layout="constrained")
    _curve(ax, c.curve, label="training episodes (stochastic actions)")
    ax.axhline(c.summary["eval_mean"], color="black", ls="--", lw=1,
               label="the shipped expert, test episodes")
    ax.axhline(hopper_numbers.unscaled_candidate(c)["val_mean"], color="tab:red", ls=":", lw=1,
               label="the candidate without reward scaling, validation")
    ax.set(xlabel="environment steps", ylabel="mean return", ylim=(0, None))
    ax.legend(loc="lower right")
    return fig


def demonstration(demo: Demonstration) -> Figure:
    """The demonstration over time: torso height and angle with the limits that would end
    the episode, forward velocity, and the three torques."""
    hopper: Any = make_env(demo.env_id).unwrapped  # its time step and healthy limits
    t = np.arange(len(demo.actions)) * hopper.dt
    fig, axes = plt.subplots(2, 2, figsize=(COLUMN, 4.0), sharex=True, layout="constrained")
    panels = [(demo.observations[:, 0], "torso height $z$ (m)", [hopper._healthy_z_range[0]]),
              (demo.observations[:, 1], r"torso angle $\theta$ (rad)",
               hopper._healthy_angle_range),
              (demo.observations[:, 5], r"forward velocity $\dot x$ (m/s)", [])]
    for ax, (values, label, limits) in zip(axes.flat, panels, strict=False):
        ax.plot(t, values, lw=0.8, color="black")
        for limit in limits:
            ax.axhline(limit, color="tab:red", ls="--", lw=1)
        ax.set_ylabel(label)
    for joint, name in enumerate(("thigh", "leg", "foot")):
        axes[1, 1].plot(t, demo.actions[:, joint], lw=0.6, label=name)
    axes[1, 1].set_ylabel("torque")
    axes[1, 1].legend(ncol=3, loc="lower right")
    for ax in axes[1]:
        ax.set_xlabel("time (s)")
    return fig


def demonstration_frames(expert: Policy, demo: Demonstration, steps: Sequence[int]) -> Figure:
    """The expert from the demonstration's start, a frame at each of ``steps``, titled
    with its step."""
    episode = render_episode(demo.env_id, expert, demo.seed, frames_at=steps)
    fig = filmstrip(episode.frames, list(range(len(steps))))
    for ax, step in zip(fig.axes, steps, strict=False):
        ax.set_title(f"t = {step}")
    return fig


def gail_curves(c: Committed) -> Figure:
    """GAIL's learning curves on Hopper, one per training seed, with the expert's test
    score (dashed) and the target (dotted)."""
    fig, ax = plt.subplots(figsize=(COLUMN, 3.4), layout="constrained")
    for seed, run in zip(c.results["training_seeds"], c.rows["gail"]["curves"], strict=True):
        _curve(ax, run, label=f"training seed {seed}")
    ax.axhline(c.expert_mean, color="black", ls="--", lw=1, label="expert (test episodes)")
    ax.axhline(TARGET * c.expert_mean, color="black", ls=":", lw=1,
               label=f"{TARGET:.0%} of the expert")
    ax.set(xlabel="environment steps", ylabel="true mean return of the training episodes",
           ylim=(0, None))
    ax.legend(ncol=2)
    return fig


def demo_counts_figure(c: Committed) -> Figure:
    """The GAN's and BC's mean return against the number of demonstrations, with the
    expert on the validation episodes."""
    fig, ax = plt.subplots(figsize=(COLUMN, 3.2), layout="constrained")
    ablation_plot(ax, hopper_numbers.demo_counts(c), hopper_numbers.study_rows(c),
                  c.search["chosen"]["val_mean"], title=HOPPER)
    return fig


def falls_figure(played: Mapping[str, Sequence[Ending]], falls: Falls) -> Figure:
    """Top: each episode's distance to the demonstration, step by step, a cross where it
    ends. Bottom: what ended each method's episodes."""
    fig, axes = plt.subplots(2, 1, figsize=(COLUMN, 5.4), layout="constrained",
                             height_ratios=(3, 2))
    for number, (method, runs) in enumerate(falls.distances.items()):
        for run in runs:
            axes[0].plot(run, color=f"C{number}", lw=0.5, alpha=0.5)
            axes[0].plot(len(run) - 1, run[-1], "x", color=f"C{number}", ms=4)
        axes[0].plot([], [], color=f"C{number}", label=SHORT_LABELS[method])
    axes[0].set(yscale="log", xlabel="step", ylabel="distance to the demonstration")
    axes[0].axhline(1, color="grey", lw=0.8, ls=":")
    axes[0].legend(ncol=5, loc="lower center", bbox_to_anchor=(0.5, 1), frameon=False)
    reasons = sorted({e.reason for endings in played.values() for e in endings})
    bottom = np.zeros(len(played))
    for number, reason in enumerate(reasons):
        counts = np.array([sum(e.reason == reason for e in endings)
                           for endings in played.values()])
        axes[1].barh([SHORT_LABELS[m] for m in played], counts, left=bottom, label=reason,
                     color=f"C{number + 5}")
        bottom += counts
    axes[1].invert_yaxis()
    axes[1].set(xlabel=f"test episodes (of {len(next(iter(played.values())))})")
    axes[1].legend(loc="upper left", bbox_to_anchor=(1, 1), title="what ended it")
    return fig


def coverage(demo: Demonstration, played: Mapping[str, Sequence[Ending]]) -> Figure:
    """The imitators' visited torso heights and angles against the demonstration's, no
    legend (the caption names the colours: a legend would hide the states)."""
    visited = {SHORT_LABELS[m]: np.concatenate([e.observations for e in endings])
               for m, endings in played.items() if m != "trpo"}
    fig = state_distribution(demo, visited, dims=(0, 1),
                             dim_labels=("torso height z (m)", "torso angle (rad)"))
    for ax in fig.axes:
        legend = ax.get_legend()
        if legend is not None:
            legend.remove()
    return fig


def every_method(policies: Mapping[str, Policy], seed: int, steps: Sequence[int]) -> Figure:
    """Each method's episode from ``reset(seed=seed)`` at the same ``steps``, one row per
    method, named on two lines."""
    return render.comparison_filmstrip(HOPPER, {SHORT_LABELS[m].replace(", ", "\n"): policy
                                         for m, policy in policies.items()}, seed, steps)


def play(policies: Mapping[str, Policy], seed: int, every: int, steps: int) -> str:
    """Every method's episode from ``reset(seed=seed)``, a frame every ``every`` of the
    first ``steps``, side by side under one play button at real time; each panel titled
    with the method, the episode's length and return, the strip the column wide."""
    episodes = {m: render_episode(HOPPER, policy, seed, frames_at=range(0, steps, every))
                for m, policy in policies.items()}
    first = next(iter(episodes.values())).frames
    # square panels in one row, the whole strip the text column wide
    size = COLUMN / len(episodes) * first.shape[1] / first.shape[2]
    hopper: Any = make_env(HOPPER).unwrapped
    dt = hopper.dt
    return render.animations_side_by_side(
        [e.frames for e in episodes.values()],
        # two short lines: a title is not wrapped to its panel
        [f"{SHORT_LABELS[m]}\n{len(e.rewards)} steps, {e.rewards.sum():,.0f}"
         for m, e in episodes.items()],
        fps=1 / (every * dt), size=size, frame_format="jpeg")


def animation_width(markup: str) -> int:
    """The CSS width in pixels of an animation's frames (``render.animations_side_by_side``)."""
    match = re.search(r'<img style="width: (\d+)px"', markup)
    if match is None:
        raise ValueError("the markup holds no animation frame of a set width")
    return int(match[1])
