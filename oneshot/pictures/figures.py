"""The book's figures that are more than a line of matplotlib (chapters 3 to 6).

Each function draws from results the package computed; none trains or
evaluates anything itself.  The explorers are made by
``oneshot.pictures.widgets.explorer``, so a saved notebook carries their pictures.
"""

import dataclasses
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.figure import Figure

from oneshot.demos import Demonstration
from oneshot.evaluate import return_statistics
from oneshot.falls import distance_to_demonstration
from oneshot.gan import GANResult, discriminator_output
from oneshot.imitation import DemoTensors
from oneshot.lab.reporting import Shortcut, markdown_table
from oneshot.lab.study import Ablation
from oneshot.pictures.render import comparison_filmstrip, sized_animation
from oneshot.pictures.style import COLUMN, DPI, RETINA
from oneshot.pictures.widgets import explorer
from oneshot.policies import Policy
from oneshot.windows import window_count

if TYPE_CHECKING:
    import ipywidgets


def plot_window(demo: Demonstration, m: int, k: int, state_labels: Sequence[str],
                action_label: str, fig: Figure | None = None) -> Figure:
    """The demonstration's states and actions over t, with window tau_k of length m shaded.

    Chapter 3, eq. (3.1): tau_k holds the pairs t = k, ..., k+m-1.
    """
    count = window_count(len(demo), m)
    if not 0 <= k < count:
        raise ValueError(f"k={k} is outside 0..{count - 1} for m={m}")
    fig = fig or plt.figure(figsize=(COLUMN, 2.8), layout="constrained")
    fig.clear()
    states_ax, action_ax = fig.subplots(2, 1, sharex=True, height_ratios=[2, 1])
    steps = np.arange(len(demo))
    for column, label in enumerate(state_labels):
        states_ax.plot(steps, demo.observations[:, column], label=label, lw=1.2)
    actions = np.reshape(demo.actions, (len(demo), -1))[:, 0]
    action_ax.step(steps, actions, where="post", color="tab:red", lw=1.2)
    for ax in (states_ax, action_ax):
        ax.axvspan(k - 0.5, k + m - 0.5, color="gold", alpha=0.35, lw=0)
    states_ax.legend(loc="upper right", ncol=len(state_labels), framealpha=0.9)
    states_ax.set_ylabel("state")
    states_ax.set_title(f"window $\\tau_{{{k}}}$, m = {m}: pairs t = {k} to {k + m - 1}, "
                        f"one of T − m + 1 = {count}")
    action_ax.set_ylabel(action_label)
    action_ax.set_xlabel("timestep t")
    return fig


def window_explorer(demo: Demonstration, state_labels: Sequence[str], action_label: str,
                    m: int = 50) -> "ipywidgets.VBox":
    """Sliders for m and k driving :func:`plot_window` (live Jupyter).

    k's range follows m, since there are T - m + 1 windows.
    """
    import ipywidgets

    length = len(demo)
    m_slider = ipywidgets.IntSlider(value=m, min=1, max=length, description="m",
                                    continuous_update=False,
                                    layout=ipywidgets.Layout(width="60%"))
    k_slider = ipywidgets.IntSlider(value=0, min=0, max=length - m, description="k",
                                    continuous_update=False,
                                    layout=ipywidgets.Layout(width="60%"))

    def view() -> Figure:
        # the slider moves a k past the new end to the end, a change that draws the
        # same window once more
        k_slider.max = length - m_slider.value
        return plot_window(demo, m_slider.value, k_slider.value, state_labels, action_label)

    return explorer([m_slider, k_slider], view)


def window_small_multiples(demo: Demonstration, windows: Sequence[tuple[int, int]],
                           state_labels: Sequence[str], action_label: str) -> Figure:
    """:func:`plot_window` for several (m, k), one row each: the explorer's static form."""
    fig = plt.figure(figsize=(COLUMN, 2.3 * len(windows)), layout="constrained")
    # unsqueezed, so that one window is a column of one subfigure too, not a bare subfigure
    rows = fig.subfigures(len(windows), 1, squeeze=False)[:, 0]
    for sub_fig, (m, k) in zip(rows, windows, strict=True):
        plot_window(demo, m, k, state_labels, action_label, fig=sub_fig)
    return fig


def window_counts_table(demos: Mapping[str, Demonstration], lengths: Sequence[int]) -> str:
    """Chapter 3's table of T - m + 1 windows of each length m, a column per demonstration."""
    return markdown_table(["window length $m$", *demos],
                          [[m, *(window_count(len(demo), m) for demo in demos.values())]
                           for m in lengths])


def order_table(agreements: Mapping[str, Sequence[float]],
                returns: Mapping[str, Sequence[float]]) -> str:
    """Chapter 3's table of the window orders: per seed, agreement with the expert and return.

    ``agreements[order][k]`` is seed k's share of the demonstration's actions
    it repeats, ``returns[order][k]`` its mean return; the last row is the
    means over the seeds.
    """
    names = list(agreements)
    header = ["seed", *(f"agreement, {name}" for name in names),
              *(f"return, {name}" for name in names)]
    lines = [(str(k), [agreements[name][k] for name in names],
              [returns[name][k] for name in names])
             for k in range(len(agreements[names[0]]))]
    lines.append(("mean", [float(np.mean(agreements[name])) for name in names],
                  [float(np.mean(returns[name])) for name in names]))
    return markdown_table(header, [[label, *(f"{share:.1%}" for share in shares),
                                    *(f"{mean:.1f}" for mean in means)]
                                   for label, shares, means in lines])


def block_reading(unlike: Mapping[str, Sequence[np.ndarray]], demo: Demonstration,
                  block: int) -> dict[str, float]:
    """Chapter 3's reading of its figure of the demonstration's blocks of ``block`` steps.

    ``unlike[order]`` holds each generator's share of actions unlike the
    expert's in each block.  Over all the generators: the first block's mean
    share and its range, the largest mean of the later blocks, of the middle
    ones (neither first nor last) and the last block's; and the mean distance
    (:func:`~oneshot.falls.distance_to_demonstration`) of the first and the
    last block's states to the middle blocks' states.
    """
    shares = [share for runs in unlike.values() for share in runs]
    mean = np.mean(shares, axis=0)
    last = block * (len(mean) - 1)
    middle = dataclasses.replace(demo, observations=demo.observations[block:last],
                                 actions=demo.actions[block:last],
                                 rewards=demo.rewards[block:last])
    return {
        "first_block_mean": float(mean[0]),
        "first_block_low": float(min(share[0] for share in shares)),
        "first_block_high": float(max(share[0] for share in shares)),
        "later_block_max": float(mean[1:].max()),
        "middle_block_max": float(mean[1:-1].max()),
        "last_block": float(mean[-1]),
        "start_distance": float(
            distance_to_demonstration(demo.observations[:block], middle).mean()),
        "end_distance": float(
            distance_to_demonstration(demo.observations[last:], middle).mean()),
    }


def loss_curves(curves: list[dict], title: str) -> Figure:
    """A GAN run's record (``GANResult.curves``): the two losses and D's two mean outputs.

    Chapter 4: D's loss is -L of eq. (4.1); at the game's equilibrium D
    outputs 1/2 everywhere, so both of its outputs meet at 0.5, and D's loss
    at 2 log 2 = 1.386.
    """
    samples = [point["samples"] for point in curves]
    # one panel above the other, so that the figure is read at a page's width
    fig, (loss_ax, output_ax) = plt.subplots(2, 1, figsize=(COLUMN, 4.8), sharex=True,
                                             layout="constrained")
    seeds = len(curves[0]["d_loss"])
    for k in range(seeds):
        alpha = 0.9 if seeds == 1 else 0.5
        loss_ax.plot(samples, [p["d_loss"][k] for p in curves], color="tab:blue", alpha=alpha,
                     lw=1, label="D's loss" if k == 0 else None)
        loss_ax.plot(samples, [p["g_loss"][k] for p in curves], color="tab:orange", alpha=alpha,
                     lw=1, label="G's loss" if k == 0 else None)
        output_ax.plot(samples, [p["d_expert"][k] for p in curves], color="tab:green",
                       alpha=alpha, lw=1, label="D(s, expert action)" if k == 0 else None)
        output_ax.plot(samples, [p["d_generated"][k] for p in curves], color="tab:red",
                       alpha=alpha, lw=1, label="D(s, G(s))" if k == 0 else None)
    loss_ax.axhline(2 * np.log(2), color="gray", lw=0.8, ls="--")
    output_ax.axhline(0.5, color="gray", lw=0.8, ls="--")
    for ax, label in ((loss_ax, "loss"), (output_ax, "mean output of D")):
        ax.set_ylabel(label)
        ax.legend(loc="upper right")
    output_ax.set_xlabel("iterations (state-action samples)")
    output_ax.ticklabel_format(axis="x", style="sci", scilimits=(0, 0), useMathText=True)
    fig.suptitle(title, fontsize=10)
    return fig


def discriminator_maps(snapshots: list[dict], data: DemoTensors, env_id: str,
                       velocity: float = 0.0, k: int = 0) -> list[np.ndarray]:
    """D of seed ``k`` on Pendulum's grid of pole angle and torque at angular velocity
    ``velocity``, one map per snapshot: what :func:`discriminator_animation` plays.

    Each map has a row per torque (81, from -2 to 2) and a column per angle
    (121, from -180 to 180 degrees).
    """
    grid_angle, grid_torque = np.meshgrid(np.linspace(-np.pi, np.pi, 121),
                                          np.linspace(-2.0, 2.0, 81))
    observations = np.stack([np.cos(grid_angle), np.sin(grid_angle),
                             np.full_like(grid_angle, velocity)], -1).astype(np.float32)
    actions = grid_torque[..., None].astype(np.float32)
    return [discriminator_output(s["discriminator"][k], data, env_id, observations, actions)
            for s in snapshots]


def discriminator_departures(result: GANResult, demo: Demonstration, k: int = 0
                             ) -> dict[str, float]:
    """How far D departs from 1/2, the text's reading of :func:`discriminator_animation`.

    ``start`` and ``end``, the largest departure on the animation's first and
    last map of seed ``k`` of ``result`` (a run with snapshots); ``expert``,
    that of D's mean over the demonstration's own pairs at the last snapshot.
    """
    first, last = result.snapshots[0], result.snapshots[-1]
    maps = discriminator_maps([first, last], result.data, demo.env_id, k=k)
    on_expert = discriminator_output(last["discriminator"][k], result.data, demo.env_id,
                                     demo.observations, demo.actions)
    return {"start": float(np.abs(maps[0] - 0.5).max()),
            "end": float(np.abs(maps[1] - 0.5).max()),
            "expert": float(abs(on_expert.mean() - 0.5))}


def shortcut_figure(paths: dict[str, GANResult], measured: Shortcut) -> Figure:
    """Chapter 4's shortcut: per discrete path G's distance from a one-hot action, and
    the softmax path's D margin, per snapshot and seed (``oneshot.gan.shortcut_measures``).

    ``paths`` holds each path's run (``oneshot.fast.gan.train`` with
    snapshots), ``measured`` the measures of each of its seeds.
    """
    fig, (near_ax, margin_ax) = plt.subplots(2, 1, figsize=(COLUMN, 5.6), sharex=True,
                                             layout="constrained")
    colours = ("tab:blue", "tab:green", "tab:red")
    for (kind, runs), colour in zip(measured.items(), colours, strict=True):
        samples = [snapshot["samples"] for snapshot in paths[kind].snapshots]
        for k, (distance, margin) in enumerate(runs):
            near_ax.plot(samples, distance, color=colour, lw=1,
                         label=kind if k == 0 else None)
            if kind == "softmax":
                margin_ax.plot(samples, margin, color=colour, lw=1,
                               label="softmax path, one line a seed" if k == 0 else None)
    margin_ax.axhline(0, color="gray", lw=0.8, ls="--", label="one-hot paths: the same input, 0")
    near_ax.set_yscale("log")
    near_ax.set_ylabel("median of 1 − max p(a | s)")
    near_ax.set_title("G's distance from a one-hot action")
    margin_ax.set_ylabel("D(expert's pair) − D(G's pair)")
    margin_ax.set_title("D on the states where G takes the expert's action")
    margin_ax.set_xlabel("iterations (state-action samples)")
    margin_ax.ticklabel_format(axis="x", style="sci", scilimits=(0, 0), useMathText=True)
    for ax in (near_ax, margin_ax):
        ax.legend()
    return fig


def discriminator_animation(snapshots: list[dict], data: DemoTensors, demo: Demonstration,
                            velocity: float = 0.0, band: float = 1.0, k: int = 0) -> str:
    """D over Pendulum's angle and torque at angular velocity ``velocity``, through training.

    One frame per snapshot of seed k (``oneshot.fast.gan.train(..., snapshots=N)``);
    the expert's pairs whose angular velocity lies within ``band`` of
    ``velocity`` are drawn on top.  Returns playable HTML (``to_jshtml``).
    """
    from matplotlib import animation

    maps = discriminator_maps(snapshots, data, demo.env_id, velocity, k)
    demo_angle = np.arctan2(demo.observations[:, 1], demo.observations[:, 0])
    near = np.abs(demo.observations[:, 2] - velocity) <= band

    fig, ax = plt.subplots(figsize=(COLUMN, 3.4), layout="constrained")
    # D stays near 1/2, so the colour scale spans the largest departure from it
    spread = max(float(np.abs(m - 0.5).max()) for m in maps)
    image = ax.imshow(maps[0], origin="lower", aspect="auto", cmap="RdBu",
                      vmin=0.5 - spread, vmax=0.5 + spread, extent=(-180, 180, -2, 2))
    ax.scatter(np.degrees(demo_angle[near]), demo.actions[near, 0], s=9, c="black",
               label=f"expert pairs, |angular velocity − {velocity:g}| ≤ {band:g}")
    fig.colorbar(image, ax=ax, label="D(s, a): blue expert-like, red generated")
    ax.set_xlabel("pole angle (degrees, 0 = upright)")
    ax.set_ylabel("torque")
    ax.legend(loc="lower left")
    title = ax.set_title("", fontsize=10)

    def show(i: int):
        image.set_data(maps[i])
        title.set_text(f"D after {snapshots[i]['samples']:,} iterations")
        return image, title

    show(0)
    movie = animation.FuncAnimation(fig, show, frames=len(maps), interval=400)
    with plt.rc_context({"savefig.dpi": DPI * RETINA}):
        html = movie.to_jshtml(default_mode="once")
    plt.close(fig)
    return sized_animation(html, fig)


def state_distribution(demo: Demonstration, visited: dict[str, np.ndarray],
                       dims: tuple[int, int], dim_labels: tuple[str, str],
                       angle_from: tuple[int, int] | None = None) -> Figure:
    """States visited by policies (one panel each) against the demonstration's states.

    ``dims`` picks two observation columns; with ``angle_from=(cos, sin)``
    the first axis is the angle recovered from those two columns instead.
    """
    def project(observations: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if angle_from is None:
            return observations[:, dims[0]], observations[:, dims[1]]
        cos, sin = angle_from
        return np.degrees(np.arctan2(observations[:, sin], observations[:, cos])), \
            observations[:, dims[1]]

    fig, axes = plt.subplots(1, len(visited), figsize=(COLUMN, 3.0 if len(visited) > 2 else 3.2),
                             squeeze=False, sharex=True, sharey=True, layout="constrained")
    demo_x, demo_y = project(demo.observations)
    if angle_from is not None:  # break the path where the angle wraps from 180 to -180 degrees
        wraps = np.flatnonzero(np.abs(np.diff(demo_x)) > 180) + 1
        demo_x, demo_y = np.insert(demo_x, wraps, np.nan), np.insert(demo_y, wraps, np.nan)
    for ax, (name, observations) in zip(axes[0], visited.items(), strict=True):
        x, y = project(observations)
        ax.scatter(x, y, s=2, alpha=0.25, color="tab:orange", label=f"{name}: visited")
        ax.plot(demo_x, demo_y, color="black", lw=1.2, label="the demonstration")
        ax.set_title(name)
        ax.set_xlabel(dim_labels[0])
        ax.legend(loc="upper right", markerscale=4)
    axes[0, 0].set_ylabel(dim_labels[1])
    return fig


def expert_against_gan(env_id: str, expert: Policy, learned: Mapping[int, Policy],
                       training_seed: int, start: int, steps: Sequence[int]) -> Figure:
    """The paper's Figures 3 and 4: the expert's filmstrip (top) over the GAN's of one
    training seed (``learned`` maps a seed to its policy), from ``reset(seed=start)``."""
    return comparison_filmstrip(env_id, {"TRPO\nexpert": expert,
                                         f"GAN\nseed {training_seed}": learned[training_seed]},
                                start, steps)


def reproduction_explorer(env_id: str, expert: Policy, learned: dict[int, Policy],
                          start_seeds: Sequence[int], steps: Sequence[int]) -> "ipywidgets.VBox":
    """Pick a GAN training seed and a start state; redraws the Figure 3/4 layout (live Jupyter).

    ``learned`` maps a training seed to its policy; each view is
    :func:`expert_against_gan` of the expert against that policy.
    """
    import ipywidgets

    training = ipywidgets.SelectionSlider(options=list(learned), description="GAN seed",
                                          continuous_update=False)
    start = ipywidgets.SelectionSlider(options=list(start_seeds), description="reset seed",
                                       continuous_update=False)

    def view() -> Figure:
        return expert_against_gan(env_id, expert, learned, training.value, start.value, steps)

    return explorer([training, start], view)


def _setting_label(value: float) -> str:
    """A tick label for a numeric setting: 300000 as $3 \\times 10^{5}$, never 3e+05."""
    if value < 10_000:
        return f"{value:g}"
    mantissa, exponent = f"{value:.0e}".split("e")
    power = f"10^{{{int(exponent)}}}"
    return f"${power}$" if mantissa == "1" else rf"${mantissa} \times {power}$"


def ablation_plot(ax, ablation: Ablation, rows: dict[str, dict], expert: float,
                  title: str | None = None) -> None:
    """One of chapter 6's ablations: per series the mean return across seeds against the
    setting, with its 95% bootstrap interval (seeds, then episodes) and every seed's mean.

    ``rows`` maps a variant's name to its study row; ``expert`` is drawn as a line;
    ``title`` names the panel (default: the ablation's title).
    """
    for number, (label, points) in enumerate(ablation.series.items()):
        if ablation.scale == "log":
            x = np.array([value for value, _ in points], dtype=float)
        else:  # side by side around each category
            x = np.arange(len(points)) + 0.12 * (number - (len(ablation.series) - 1) / 2)
        stats = [return_statistics(rows[variant.name]["returns"]) for _, variant in points]
        means = np.array([s["mean"] for s in stats])
        low, high = np.array([s["ci95"] for s in stats]).T
        line = ax.errorbar(x, means, yerr=[means - low, high - means], marker="o", ms=4,
                           capsize=3, lw=1.2, ls="-" if ablation.scale == "log" else "none",
                           label=f"{label} (95% interval)")
        for xi, s in zip(x, stats, strict=True):
            ax.scatter(np.full(len(s["seed_means"]), xi), s["seed_means"], s=9, alpha=0.45,
                       color=line[0].get_color(), linewidths=0)
    if ablation.scale == "log":
        ax.set_xscale("log")
        # a log-scaled setting is numeric (scale 'log')
        values = [float(value) for value, _ in next(iter(ablation.series.values()))]
        ax.set_xticks(values, [_setting_label(v) for v in values])
        ax.minorticks_off()
    else:
        labels = [str(value) for value, _ in next(iter(ablation.series.values()))]
        ax.set_xticks(np.arange(len(labels)), labels)
    ax.axhline(expert, color="tab:green", ls="--", lw=1, label="TRPO expert")
    ax.set_xlabel(ablation.axis)
    ax.set_ylabel("mean return (100 episodes per seed)")
    ax.set_title(title or ablation.title)
    ax.legend(fontsize=8)


def policy_explorer(env_id: str, expert: Policy, policies: dict[tuple[str, str], Policy],
                    start_seeds: Sequence[int], steps: Sequence[int],
                    ingredient_label: str = "data") -> "ipywidgets.VBox":
    """Pick a method, an ingredient and a start state; the expert against that policy.

    ``policies`` maps (method, ingredient) to a trained policy: chapter 6's
    ingredient is the data (with or without the mirror image), chapter 7's the
    training seed, named by ``ingredient_label``.  The layout is
    ``oneshot.pictures.render.comparison_filmstrip``, live in Jupyter.
    A pair that was never trained keeps the last picture, under a note that says so.
    """
    import ipywidgets

    method = ipywidgets.ToggleButtons(options=list(dict.fromkeys(m for m, _ in policies)),
                                      description="method")
    ingredient = ipywidgets.ToggleButtons(options=list(dict.fromkeys(i for _, i in policies)),
                                          description=ingredient_label)
    start = ipywidgets.SelectionSlider(options=list(start_seeds), description="reset seed",
                                       continuous_update=False)
    note = ipywidgets.HTML()

    def view() -> Figure | None:
        chosen = policies.get((method.value, ingredient.value))
        if chosen is None:
            note.value = f"{method.value} was not trained on {ingredient.value}."
            return None
        note.value = ""
        return comparison_filmstrip(env_id, {"TRPO expert": expert,
                                             f"{method.value}\n{ingredient.value}": chosen},
                                    start.value, steps)

    return explorer([method, ingredient, start], view, notes=[note])
