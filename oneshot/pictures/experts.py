"""The figures and tables of chapters 1 and 2: the MDP's spaces, the expert and its demonstrations.

Each function draws or formats what the package computed or read, or
reads off what it quotes (a reset's start angle, a report's numbers); none
trains or scores a policy itself, and :func:`starts_figure` only plays the
episodes it shows.  Figures are at most the text column wide
(:data:`~oneshot.pictures.style.COLUMN`).
"""

import io
import re
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING

import matplotlib.pyplot as plt
import numpy as np
import torch
from gymnasium import spaces
from matplotlib.figure import Figure

from oneshot import paper, trpo
from oneshot.demos import Demonstration
from oneshot.envs import env_spaces, make_env
from oneshot.evaluate import Evaluation
from oneshot.falls import pendulum_degrees
from oneshot.lab.reporting import markdown_table
from oneshot.pictures.render import comparison_filmstrip
from oneshot.pictures.style import COLUMN, width
from oneshot.pictures.widgets import figure_png
from oneshot.policies import Policy

if TYPE_CHECKING:
    from IPython.display import Image


EXPERT_ENVS = ("CartPole-v1", "Pendulum-v1")
"""The tasks chapter 2 trains and ships an expert for."""

SHOWN_SETTINGS = ("total_steps", "num_envs", "rollout_steps", "gamma", "gae_lambda", "max_kl",
                  "damping", "cg_iterations", "backtrack_steps", "backtrack_ratio", "hidden",
                  "init_log_std")
"""The TRPO settings chapter 2's Table 2.2 lists, in its order."""

STATE_LABELS = {"CartPole-v1": ["cart position $x$", r"cart velocity $\dot x$",
                                r"pole angle $\theta$", r"pole velocity $\dot\theta$"],
                "Pendulum-v1": [r"$\cos\theta$", r"$\sin\theta$", r"$\dot\theta$"]}
"""The names chapter 2's figures give each component of a state."""

ACTION_LABELS = {"CartPole-v1": "action (0 left, 1 right)", "Pendulum-v1": "torque $u$"}
"""The names chapter 2's figures give the action."""


def _table(header: Sequence[object], rows: Sequence[Sequence[object]]) -> str:
    """A Markdown table of cells written as they are (``str``), by the package's one writer."""
    return markdown_table([str(cell) for cell in header],
                          [[str(cell) for cell in row] for row in rows])


def _bound(x: float) -> str:
    return {np.inf: r"\infty", -np.inf: r"-\infty"}.get(float(x), f"{x:.4g}")


def interval(low: float, high: float) -> str:
    """The interval ``[low, high]`` in TeX, open at an end that gymnasium declares infinite."""
    left = "(" if np.isinf(low) else "["
    right = ")" if np.isinf(high) else "]"
    return f"${left}{_bound(low)}, {_bound(high)}{right}$"


def spaces_table(
    state_names: Mapping[str, Sequence[str]],
    action_names: Mapping[str, tuple[str, Sequence[str] | None]],
) -> str:
    """Chapter 1's table of eq. (1.1)'s parts, one block of rows per environment, as Markdown.

    ``state_names[env_id]`` names the observation's components;
    ``action_names[env_id]`` is the action's name and, for a ``Discrete`` space,
    the meaning of each action (``None`` for a ``Box``).  The ranges, dtypes
    and horizon are read from gymnasium.
    """
    rows: list[tuple[object, ...]] = []
    for env_id, names in state_names.items():
        env = make_env(env_id)
        space = env.observation_space
        assert isinstance(space, spaces.Box)  # env_spaces refuses any other
        for i, name in enumerate(names):
            part = f"$S$: `Box` of {space.shape[0]}" if i == 0 else ""
            rows.append((env_id if i == 0 else "", part, name,
                         interval(space.low[i], space.high[i]), space.dtype))
        action_space = env.action_space
        name, meanings = action_names[env_id]
        if isinstance(action_space, spaces.Discrete):  # actions start, ..., start + n - 1
            values = ", ".join(f"{a} ({meaning})" for a, meaning
                               in enumerate(meanings or [], int(action_space.start)))
            part = f"$A$: `Discrete({action_space.n})`"
        else:
            assert isinstance(action_space, spaces.Box)  # env_spaces refuses any other
            values = interval(action_space.low[0], action_space.high[0])
            part = f"$A$: `Box` of {action_space.shape[0]}"
        rows.append(("", part, name, values, action_space.dtype))
        horizon = env_spaces(env_id).max_episode_steps
        rows.append(("", "$T$", "", f"{horizon} steps", ""))
        env.close()
    return _table(("", "part of $\\mathcal{M}$", "", "values", "dtype"), rows)


def cg_example() -> tuple[torch.Tensor, torch.Tensor]:
    """Chapter 2's ``Q`` and ``b`` (float64): a stretched bowl, where steepest descent zigzags."""
    return (torch.tensor([[3.0, 1.4], [1.4, 1.0]], dtype=torch.float64),
            torch.tensor([1.0, -0.6], dtype=torch.float64))


def conjugate_gradient_figure(a: torch.Tensor, b: torch.Tensor, steepest_steps: int = 12,
                              cg_steps: int = 2) -> Figure:
    """Chapter 2's Fig. 2.1: steepest descent and conjugate gradient on ``0.5 x'Qx - b'x``.

    ``a`` is a 2 x 2 symmetric positive-definite matrix (float64).  Conjugate
    gradient is :func:`~oneshot.trpo.conjugate_gradient`, given only the
    products ``Q v``; steepest descent takes exact line-search steps along the
    residual.  Both start at 0.
    """
    zero = torch.zeros(2, dtype=a.dtype)
    cg_path = [zero] + [trpo.conjugate_gradient(lambda v: a @ v, b, iterations=k)
                        for k in range(1, cg_steps + 1)]
    steepest = [zero]
    for _ in range(steepest_steps):
        residual = b - a @ steepest[-1]
        length = (residual @ residual) / (residual @ a @ residual)
        steepest.append(steepest[-1] + length * residual)
    path = np.array(steepest + cg_path)
    # the contours span both paths and the solution, with a margin around them
    exact = torch.linalg.solve(a, b).numpy()
    low = np.minimum(path.min(0), exact) - 0.6
    high = np.maximum(path.max(0), exact) + 0.6
    x, y = np.meshgrid(np.linspace(low[0], high[0], 200), np.linspace(low[1], high[1], 200))
    points = np.stack([x, y], -1)
    z = 0.5 * np.einsum("...i,ij,...j", points, a.numpy(), points) - points @ b.numpy()
    fig, ax = plt.subplots(figsize=(width(0.7), 4.2), layout="constrained")
    ax.contour(x, y, z, levels=20, cmap="Greys", linewidths=0.7)
    ax.plot(*np.array(steepest).T, "o-", color="tab:orange", ms=3,
            label=f"steepest descent, {steepest_steps} steps")
    ax.plot(*np.array(cg_path).T, "o-", color="tab:blue", lw=2,
            label=f"conjugate gradient, {cg_steps} steps")
    ax.plot(*exact, "k*", ms=14, label="exact solution $A^{-1}b$")
    ax.set_xlabel("$x_1$")
    ax.set_ylabel("$x_2$")
    ax.legend(loc="lower left")
    return fig


_SEARCHED = ("gamma", "total_steps", "num_envs")
"""The settings chapter 2's Pendulum search varied, in the order of its table's columns."""


def search_table(search: dict) -> str:
    """Chapter 2's Table 2.3: each run of the Pendulum search named by its settings, as Markdown.

    ``search`` is ``book/results/experts/Pendulum-v1-search.json``: its
    ``base`` names the settings every run starts from, and a run's
    ``overrides`` what it changed.  The best validation return is bold.
    """
    base = {name: float(value.replace(",", "")) for name, value in
            re.findall(r"\b(" + "|".join(_SEARCHED) + r") ([\d.,]*\d)", search["base"])}
    if set(base) != set(_SEARCHED):
        raise ValueError(f"the search's base does not name {_SEARCHED}: {search['base']!r}")
    best = best_run(search)["val_mean"]
    rows = []
    for run in search["runs"]:
        settings = {**base, **run["overrides"]}
        score = f"{run['val_mean']:.1f}"
        rows.append((f"{settings['gamma']:g}", f"{settings['total_steps']:,.0f}",
                     f"{settings['num_envs']:.0f}",
                     f"**{score}**" if run["val_mean"] == best else score))
    return _table(("$\\gamma$", "environment steps", "environments", "validation return"),
                  rows)


def best_run(search: dict) -> dict:
    """The run of the Pendulum search (as :func:`search_table` reads it) best on validation."""
    return max(search["runs"], key=lambda run: run["val_mean"])


def shown_command(command: str) -> str:
    """A recorded command as a reader can run it: an absolute ``--out`` folder left out.

    An absolute folder is where the machine that made a result wrote it,
    not a place in the reader's copy of the book.
    """
    return re.sub(r"\s--out\s+/\S+", "", command)


def demonstrations_figure(demos: Mapping[str, Demonstration],
                          labels: Mapping[str, Sequence[str]] = STATE_LABELS,
                          action_labels: Mapping[str, str] = ACTION_LABELS) -> Figure:
    """Chapter 2's figure of the shipped demonstrations: states on top, actions below.

    One column per environment, in the order of ``demos``.
    """
    fig, axes = plt.subplots(2, len(demos), figsize=(COLUMN, 4.6), sharex="col",
                             squeeze=False, layout="constrained")
    for column, (env_id, demo) in zip(axes.T, demos.items(), strict=True):
        for i, label in enumerate(labels[env_id]):
            column[0].plot(demo.observations[:, i], label=label, lw=1.2)
        column[0].legend(ncol=2)
        column[0].set_title(f"{env_id}: the states")
        actions = np.reshape(demo.actions, (len(demo), -1))[:, 0]
        column[1].step(np.arange(len(demo)), actions, where="post", color="tab:red", lw=1)
        column[1].set_xlabel("timestep $t$")
        column[1].set_ylabel(action_labels[env_id])
    return fig


def start_angle_figure(angles: np.ndarray, evaluations: Mapping[str, Evaluation],
                       colours: Mapping[str, str], reference: float,
                       reference_label: str) -> Figure:
    """Every test episode's return against its start angle from upright, one colour a policy.

    Chapter 2's comparison of the dynamic-programming planner and the expert;
    ``reference`` (the paper's mean) is dashed.
    """
    fig, ax = plt.subplots(figsize=(COLUMN, 3.0), layout="constrained")
    for name, evaluation in evaluations.items():
        ax.scatter(angles, evaluation.returns, s=12, color=colours[name], alpha=0.7,
                   label=f"{name}: {evaluation.mean:.1f}")
    ax.axhline(reference, color="black", ls="--", lw=1, label=reference_label)
    ax.set_xlabel("start angle from upright (degrees)")
    ax.set_ylabel("episode return")
    ax.legend(loc="lower left")
    return fig


def stacked(figures: Sequence[Figure]) -> "Image":
    """Figures of one width as one retina picture, one above the other, each closed.

    One picture, so that one caption and one figure number cover all of them
    (chapter 2's expert from three start states).  Its metadata gives the CSS
    size, half its pixels, as the style's figures have.
    """
    from IPython.display import Image
    from PIL import Image as PILImage

    pictures = []
    for fig in figures:
        pictures.append(PILImage.open(io.BytesIO(figure_png(fig))).convert("RGB"))
        plt.close(fig)
    if len({picture.width for picture in pictures}) != 1:
        raise ValueError("the figures to stack must be of one width")
    picture = PILImage.new("RGB", (pictures[0].width, sum(p.height for p in pictures)),
                           "white")
    top = 0
    for part in pictures:
        picture.paste(part, (0, top))
        top += part.height
    png = io.BytesIO()
    picture.save(png, format="png")
    return Image(png.getvalue(), retina=True)


def settings_table(configs: Mapping[str, trpo.TRPOConfig],
                   names: Sequence[str] | None = None) -> str:
    """Chapter 2's Table 2.2: the settings ``names`` of each environment's config, as Markdown.

    One column per environment, in the order of ``configs``; integers get
    thousands separators.  ``names`` defaults to :data:`SHOWN_SETTINGS`.
    """
    rows = []
    for name in names or SHOWN_SETTINGS:
        values = [getattr(config, name) for config in configs.values()]
        rows.append((f"`{name}`", *(f"{value:,}" if isinstance(value, int) else value
                                    for value in values)))
    return _table(("setting", *configs), rows)


def training_returns(curve: Sequence[dict]) -> list[float]:
    """A TRPO run's mean training returns (its ``curve``), for the updates that have one.

    An update in which no episode ended has no return (``None``).
    """
    return [point["mean_return"] for point in curve if point["mean_return"] is not None]


def parameter_count(module: torch.nn.Module) -> int:
    """The number of weights and biases of a network."""
    return sum(parameter.numel() for parameter in module.parameters())


_BENCH_FIELDS = ("median_steps_per_second", "median_env_steps_per_second", "median_env_ratio",
                 "num_envs", "target_env_ratio")


def trpo_bench_numbers(report: dict) -> dict[str, object]:
    """The numbers the appendix quotes from TRPO's benchmark report, by the names it glues.

    ``report`` is ``book/results/bench/trpo.json``: per environment its
    medians, targets and verdict (``trpo-bench-ENV-FIELD``); the number of
    runs; and for the experts' tasks the median evaluation and the target speed.
    """
    rows = report["environments"]
    numbers: dict[str, object] = {"trpo-bench-runs": len(rows["CartPole-v1"]["runs"])}
    for env_id, row in rows.items():
        numbers |= {f"trpo-bench-{env_id}-{field}": row[field] for field in _BENCH_FIELDS}
        numbers[f"trpo-bench-{env_id}-verdict"] = "met" if row["meets_targets"] else "missed"
    for env_id in EXPERT_ENVS:
        numbers[f"trpo-bench-{env_id}-eval"] = rows[env_id]["median_eval_mean"]
        numbers[f"trpo-bench-{env_id}-target_steps"] = rows[env_id]["target_steps_per_second"]
    return numbers


_FAST_FIELDS = ("median_steps_per_second", "median_plain_steps_per_second",
                "median_first_steps_per_second", "median_speedup", "median_env_ratio",
                "target_steps_per_second")


def trpo_fast_numbers(report: dict) -> dict[str, object]:
    """The numbers the appendix quotes from the fast TRPO's benchmark, by the names it glues.

    ``report`` is ``book/results/bench/trpo-fast.json`` (``bench trpo --fast``):
    per environment the fast trainer's medians (over the whole run and over the
    first updates), the plain one's over those updates and the ratio
    (``trpo-fast-ENV-FIELD``), and for the experts' tasks the fast
    experts' median test return and the verdict on the speed bound.
    """
    rows = report["environments"]
    numbers: dict[str, object] = {"trpo-fast-runs": len(rows["CartPole-v1"]["runs"])}
    for env_id, row in rows.items():
        numbers |= {f"trpo-fast-{env_id}-{field}": row[field] for field in _FAST_FIELDS}
    for env_id in EXPERT_ENVS:
        row = rows[env_id]
        numbers[f"trpo-fast-{env_id}-eval"] = row["median_eval_mean"]
        numbers[f"trpo-fast-{env_id}-speed"] = (
            "meets" if row["median_steps_per_second"] >= row["target_steps_per_second"]
            else "misses")
    return numbers


def trpo_bench_margins(report: dict) -> dict[str, float]:
    """Per expert task, how far the benchmark's median evaluation is above its target."""
    rows = report["environments"]
    return {env_id: rows[env_id]["median_eval_mean"] - rows[env_id]["target_eval_mean"]
            for env_id in EXPERT_ENVS}


def _paper_trpo(env_id: str) -> float:
    return paper.TABLE1[env_id]["trpo"].mean


def training_curve_figure(steps: np.ndarray, returns: np.ndarray, plateau: int) -> Figure:
    """Chapter 2's Pendulum training curve, the paper's TRPO dashed and the plateau dotted.

    ``plateau`` is the step from which the curve stays near its final level.
    """
    fig, ax = plt.subplots(figsize=(COLUMN, 3), layout="constrained")
    ax.plot(steps / 1e6, returns, color="tab:red", lw=1)
    published = _paper_trpo("Pendulum-v1")
    ax.axhline(published, color="black", ls="--", lw=1, label=f"paper's TRPO, {published}")
    ax.axvline(plateau / 1e6, color="tab:gray", ls=":", lw=1.5,
               label="within 10% of the final level from here")
    ax.set_xlabel("environment steps (millions)")
    ax.set_ylabel("mean training return")
    ax.set_ylim(-1500, 0)
    ax.legend(loc="lower right")
    return fig


def scores_table(evaluations: Mapping[str, Evaluation]) -> str:
    """Chapter 2's table of the shipped experts' test scores beside the paper's TRPO."""
    return _table(("", "this book's TRPO (100 episodes)", "paper's TRPO"),
                  [(env_id, f"{result.mean:.2f} ± {result.std:.2f}", _paper_trpo(env_id))
                   for env_id, result in evaluations.items()])


def start_angle(seed: int) -> float:
    """How far from upright (degrees, 0 to 180) Pendulum's ``reset(seed)`` puts the pole."""
    observation, _ = make_env("Pendulum-v1").reset(seed=seed)
    return abs(float(pendulum_degrees(observation)))


def episode_start_angles(evaluation: Evaluation) -> np.ndarray:
    """:func:`start_angle` of each of a Pendulum evaluation's episodes, in order."""
    return np.array([start_angle(evaluation.seed + i) for i in range(len(evaluation.returns))])


def planner_gap(angles: np.ndarray, evaluations: Mapping[str, Evaluation]) -> dict[str, float]:
    """Chapter 2's comparison of the planner and the expert on the same test episodes.

    ``evaluations`` has a ``"planner"`` and an ``"expert"``; ``angles`` are the
    episodes' start angles.  Both means, the planner's lead, the share of
    that lead won in swing-ups (a start more than 90 degrees from upright),
    and how far the paper's TRPO is above the planner.
    """
    planner, expert = evaluations["planner"], evaluations["expert"]
    gap = planner.returns - expert.returns
    return {"expert_test_mean": expert.mean, "planner_test_mean": planner.mean,
            "planner_expert_gap": planner.mean - expert.mean,
            "swing_share": float(gap[angles > 90].sum() / gap.sum()),
            "paper_above_planner": _paper_trpo("Pendulum-v1") - planner.mean}


def planner_figure(angles: np.ndarray, evaluations: Mapping[str, Evaluation]) -> Figure:
    """:func:`start_angle_figure` of the planner (green) and the expert (red), the paper dashed."""
    return start_angle_figure(angles, evaluations, {"planner": "tab:green", "expert": "tab:red"},
                              _paper_trpo("Pendulum-v1"), "paper's TRPO (mean)")


def starts_figure(policy: Policy, seeds: Sequence[int], targets: Sequence[float],
                  steps: Sequence[int]) -> "Image":
    """The Pendulum policy's episodes from the seeds whose starts are nearest ``targets``.

    One filmstrip of ``steps`` per target angle (degrees from upright),
    stacked into one picture under one caption.  Chapter 2 leaves out the
    hanging start (its demonstration's, shown already) and a start near
    upright, which shows little but balancing.
    """
    angles = {seed: start_angle(seed) for seed in seeds}
    shown = [min(seeds, key=lambda seed: abs(angles[seed] - target)) for target in targets]
    return stacked([comparison_filmstrip("Pendulum-v1",
                                         {f"seed {seed}, {angles[seed]:.0f}°": policy},
                                         seed, list(steps))
                    for seed in shown])
