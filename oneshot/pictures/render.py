"""Pictures of episodes: frames, filmstrips, animations, an explorer (chapter 1).

Frames come from gymnasium's ``rgb_array`` rendering (pygame, headless).  An
episode is rendered by playing the policy again from the same seed, which
reproduces a recorded demonstration exactly because both are deterministic.
"""

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import matplotlib.pyplot as plt
import numpy as np
from matplotlib import animation
from matplotlib.figure import Figure, SubFigure

from oneshot.demos import play_episode
from oneshot.envs import env_spaces, make_env
from oneshot.pictures.widgets import explorer
from oneshot.policies import Policy

if TYPE_CHECKING:
    import ipywidgets


@dataclass(frozen=True)
class RenderedEpisode:
    """One episode, with a frame of the states at ``frame_steps``: frames[i] shows
    observations[frame_steps[i]] (every state, unless fewer were asked for)."""

    frames: np.ndarray
    """Shape (frames, H, W, 3), uint8."""
    frame_steps: np.ndarray
    observations: np.ndarray
    actions: np.ndarray
    rewards: np.ndarray

    def frame(self, t: int) -> np.ndarray:
        """The frame of timestep t, which must be one of ``frame_steps``."""
        (index,) = np.flatnonzero(self.frame_steps == t)
        return self.frames[index]


def render_episode(
    env_id: str, policy: Policy, seed: int, max_steps: int | None = None, shrink: int = 2,
    frames_at: Sequence[int] | None = None,
) -> RenderedEpisode:
    """Play ``policy`` from ``reset(seed=seed)`` and keep the frames of ``frames_at`` (all).

    Drawing a frame costs more than the step itself, so a filmstrip of a few
    timesteps asks for those alone.  ``shrink`` averages shrink x shrink
    blocks of pixels, so a 200-frame animation stays a few hundred kilobytes
    in the notebook, and the frames are cropped to what they ever draw.
    """
    env = make_env(env_id, seed=seed, render_mode="rgb_array")
    _follow_the_body(env)
    wanted = range(env_spaces(env_id).max_episode_steps) if frames_at is None else set(frames_at)
    steps = []
    for step in play_episode(env, policy, seed, render=wanted):
        steps.append(step)
        if max_steps is not None and len(steps) >= max_steps:
            break
    env.close()
    observations, actions, rewards, frames = zip(*steps, strict=True)
    frame_steps = [t for t, frame in enumerate(frames) if frame is not None]
    return RenderedEpisode(
        crop_to_content(_downscale(np.stack([frames[t] for t in frame_steps]), shrink)),
        np.asarray(frame_steps),
        np.asarray(observations),
        np.asarray(actions),
        np.asarray(rewards),
    )


def _follow_the_body(env) -> None:
    """Film a MuJoCo robot through its model's own camera ``track``, which follows it.

    Gymnasium's default view names a body to track but leaves the camera free,
    so a hopper that moves forward leaves the frame within a second (chapter 7).
    """
    renderer = getattr(env.unwrapped, "mujoco_renderer", None)
    if renderer is None:
        return
    model = env.unwrapped.model
    cameras = [model.camera(i).name for i in range(model.ncam)]
    if "track" in cameras:
        renderer.camera_id, renderer.default_cam_config = cameras.index("track"), None


def _downscale(frames: np.ndarray, factor: int) -> np.ndarray:
    # Averaging blocks, unlike striding, keeps one-pixel lines such as CartPole's track.
    count, height, width, channels = frames.shape
    height, width = height - height % factor, width - width % factor
    blocks = frames[:, :height, :width].reshape(
        count, height // factor, factor, width // factor, factor, channels
    )
    # summed offset by offset in integers: a strided float mean of a 500-frame episode
    # took half a minute; the sum is exact, so the rounding is the mean's
    total = np.zeros((count, height // factor, width // factor, channels), dtype=np.uint32)
    for i in range(factor):
        for j in range(factor):
            total += blocks[:, :, i, :, j]
    return np.round(total / factor**2).astype(np.uint8)


def crop_to_content(frames: np.ndarray, margin: int = 8) -> np.ndarray:
    """Cut away the background that no frame of the episode ever draws on.

    The background colour is read from the top-left pixel; the crop is the
    same for every frame, so an animation does not jump.
    """
    background = frames[0, 0, 0]
    drawn = np.any(frames != background, axis=(0, 3))
    rows, cols = np.flatnonzero(drawn.any(axis=1)), np.flatnonzero(drawn.any(axis=0))
    if len(rows) == 0:
        return frames
    top, bottom = max(rows[0] - margin, 0), min(rows[-1] + margin + 1, frames.shape[1])
    left, right = max(cols[0] - margin, 0), min(cols[-1] + margin + 1, frames.shape[2])
    return frames[:, top:bottom, left:right]


def filmstrip(
    frames: np.ndarray, steps: Sequence[int], title: str | None = None, width: float = 9.0,
    columns: int = 6,
) -> Figure:
    """Frames at the given timesteps, ``columns`` to a row, each titled with its step.

    The book's text column shows a 9-inch figure at about three quarters of its
    size, so the labels are set large enough to read there; more than about six
    frames to a row get too small on a phone, so ask for fewer columns and more rows.
    """
    rows = -(-len(steps) // columns)
    height, frame_width = frames.shape[1:3]
    panel = width / columns
    fig, axes = plt.subplots(
        rows, columns, layout="constrained", squeeze=False,
        figsize=(width, rows * (panel * height / frame_width + 0.35) + 0.4 * bool(title)),
    )
    for ax in axes.flat:
        ax.set_axis_off()
    for ax, step in zip(axes.flat, steps, strict=False):
        ax.imshow(frames[step])
        ax.set_title(f"t = {step}", fontsize=11)
    if title:
        fig.suptitle(title, fontsize=12)
    return fig


def animation_html(
    frames: np.ndarray, fps: float = 25, every: int = 1, size: float = 3.0,
    title: str | None = None, frame_format: str = "png",
) -> str:
    """A playable HTML animation of ``frames`` (matplotlib's ``to_jshtml``).

    The HTML carries the frames as images plus a few lines of JavaScript, so
    it plays on the static site with no kernel.  ``frame_format="jpeg"`` stores
    a MuJoCo scene, whose textured floor PNG compresses badly, in about a third
    of the bytes (chapter 7).
    """
    shown = frames[::every]
    height, width = shown.shape[1:3]
    fig = plt.figure(figsize=(size * width / height, size))
    # a white margin, the paper every figure of the book keeps in dark mode: a MuJoCo
    # frame's own edges are its dark sky and floor (chapter 7)
    ax = fig.add_axes((0.03, 0.03, 0.94, 0.94))
    image = ax.imshow(shown[0])
    ax.set_axis_off()
    if title:
        # Inside the frame, wrapped to its width: a title above a small figure was
        # cut at both ends once it was longer than the frame is wide.
        ax.text(0.5, 0.98, title, transform=ax.transAxes, ha="center", va="top", fontsize=9,
                wrap=True, bbox={"facecolor": "white", "alpha": 0.8, "edgecolor": "none"})

    def show(i: int):
        image.set_data(shown[i])
        return (image,)

    movie = animation.FuncAnimation(fig, show, frames=len(shown), interval=1000 * every / fps)
    with plt.rc_context({"animation.frame_format": frame_format}):
        html = movie.to_jshtml(default_mode="once")
    plt.close(fig)
    return html


def explorer_view(
    episode: RenderedEpisode, t: int, state_labels: Sequence[str], action_label: str,
    fig: Figure | SubFigure | None = None,
) -> Figure | SubFigure:
    """The explorer at timestep ``t``: the frame, and the states and actions with a cursor.

    Pass ``fig`` to draw into an existing figure or subfigure (small multiples).
    The cursor's dots mark the values at ``t``, so a single view can be read
    without the slider.
    """
    fig = fig or plt.figure(figsize=(9, 3), layout="constrained")
    fig.clear()
    grid = fig.add_gridspec(2, 2, width_ratios=(1, 2.4))
    frame_ax = fig.add_subplot(grid[:, 0])
    states_ax = fig.add_subplot(grid[0, 1])
    action_ax = fig.add_subplot(grid[1, 1], sharex=states_ax)
    frame_ax.imshow(episode.frame(t))
    frame_ax.set_axis_off()
    frame_ax.set_title(f"t = {t}", fontsize=12)
    steps = np.arange(len(episode.observations))
    for column, label in enumerate(state_labels):
        (line,) = states_ax.plot(steps, episode.observations[:, column], label=label, lw=1.2)
        states_ax.plot(t, episode.observations[t, column], "o", color=line.get_color(), ms=5)
    # above the axes, where it hides no curve
    states_ax.legend(fontsize=10, loc="lower right", bbox_to_anchor=(1, 1), ncol=len(state_labels),
                     frameon=False, borderaxespad=0.2)
    states_ax.set_ylabel("state", fontsize=10)
    actions = np.reshape(episode.actions, (len(steps), -1))[:, 0]
    action_ax.step(steps, actions, where="post", color="tab:red", lw=1.2)
    action_ax.plot(t, actions[t], "o", color="black", ms=5)
    action_ax.set_ylabel(action_label, fontsize=10)
    action_ax.set_xlabel("timestep t", fontsize=10)
    for ax in (states_ax, action_ax):
        ax.axvline(t, color="black", lw=1, alpha=0.6)
        ax.tick_params(labelsize=9)
    return fig


def episode_explorer(episode: RenderedEpisode, state_labels: Sequence[str],
                     action_label: str) -> "ipywidgets.VBox":
    """A slider over the episode's timesteps driving :func:`explorer_view` (live Jupyter).

    Made by ``oneshot.pictures.widgets.explorer``, so the notebook's saved
    widget state carries the view at the slider's saved timestep.
    """
    import ipywidgets

    slider = ipywidgets.IntSlider(
        value=0, min=0, max=len(episode.observations) - 1, description="t",
        continuous_update=False, layout=ipywidgets.Layout(width="60%"),
    )

    def view() -> Figure:
        fig = plt.figure(figsize=(9, 3), layout="constrained")
        explorer_view(episode, slider.value, state_labels, action_label, fig=fig)
        return fig

    return explorer([slider], view)


def comparison_filmstrip(
    env_id: str, policies: dict[str, Policy], seed: int, steps: Sequence[int],
    width: float = 12.0,
) -> Figure:
    """Each policy's episode from the same ``reset(seed=seed)``, one row per policy.

    The same timesteps in every row, so the rows can be compared column by
    column: the layout of the paper's Figures 3 and 4.  Each frame is labelled
    with the return collected up to its step.  Past about eight steps the frames
    get too small to read on a phone: show fewer, or split the steps in two.
    """
    episodes = {name: render_episode(env_id, policy, seed, frames_at=steps)
                for name, policy in policies.items()}
    height, frame_width = next(iter(episodes.values())).frames.shape[1:3]
    panel = width / len(steps)
    fig, axes = plt.subplots(
        len(policies), len(steps), squeeze=False, layout="constrained",
        figsize=(width, len(policies) * (panel * height / frame_width + 0.45) + 0.3),
    )
    for column, step in zip(axes[0], steps, strict=True):
        column.set_title(f"t = {step}", fontsize=10)
    for row, (name, episode) in zip(axes, episodes.items(), strict=True):
        returns = np.cumsum(episode.rewards)
        for ax, step in zip(row, steps, strict=True):
            ax.set_xticks([])
            ax.set_yticks([])
            if step < len(episode.rewards):
                ax.imshow(episode.frame(step))
                # round() first: a format of -0.3 prints "-0"
                ax.set_xlabel(f"return {round(float(returns[step]))}", fontsize=9)
            else:
                ax.set_xlabel("episode over", fontsize=9)
        row[0].set_ylabel(name, fontsize=10)
    return fig


def start_state_explorer(
    env_id: str, policies: dict[str, Policy], seeds: Sequence[int], steps: Sequence[int]
) -> "ipywidgets.VBox":
    """A slider over start-state seeds redrawing :func:`comparison_filmstrip` (live Jupyter)."""
    import ipywidgets

    slider = ipywidgets.SelectionSlider(options=list(seeds), value=seeds[0],
                                        description="reset seed", continuous_update=False)
    return explorer([slider], lambda: comparison_filmstrip(env_id, policies, slider.value, steps))
