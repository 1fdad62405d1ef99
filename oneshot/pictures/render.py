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
from oneshot.pictures.style import COLUMN, DPI, RETINA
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
    in the notebook, and the frames are cut to the environment's :data:`FRAME_BOX`.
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
        crop_frames(_downscale(np.stack([frames[t] for t in frame_steps]), shrink), env_id),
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


FRAME_BOX: dict[str, tuple[float, float, float, float]] = {
    "Pendulum-v1": (0.234, 0.766, 0.234, 0.766),
    "CartPole-v1": (0.41, 0.805, 0.0, 1.0),
}
"""The part of a frame an environment can ever draw on, as fractions of its height and
width (top, bottom, left, right): the pendulum's whole circle, the cart's track and its
pole up to the 12 degrees at which the episode ends.  One box per environment, so that
every filmstrip and animation of a task frames it at the same scale; an environment
not listed (a MuJoCo robot, which the camera follows) keeps its whole frame."""


def crop_frames(frames: np.ndarray, env_id: str) -> np.ndarray:
    """``frames`` cut to the environment's :data:`FRAME_BOX`, the same box for every frame."""
    if env_id not in FRAME_BOX:
        return frames
    top, bottom, left, right = FRAME_BOX[env_id]
    height, width = frames.shape[1:3]
    return frames[:, round(top * height):round(bottom * height),
                  round(left * width):round(right * width)]


def filmstrip(
    frames: np.ndarray, steps: Sequence[int], title: str | None = None, columns: int = 5,
) -> Figure:
    """Frames at the given timesteps, ``columns`` to a row, each titled with its step.

    The strip is the text column wide; more than five frames wrap into more
    rows, so that a frame stays large enough to see on a phone.
    """
    rows = -(-len(steps) // columns)
    height, frame_width = frames.shape[1:3]
    panel = COLUMN / columns
    fig, axes = plt.subplots(
        rows, columns, layout="constrained", squeeze=False,
        figsize=(COLUMN, rows * (panel * height / frame_width + 0.25) + 0.3 * bool(title)),
    )
    for ax in axes.flat:
        ax.set_axis_off()
    for ax, step in zip(axes.flat, steps, strict=False):
        ax.imshow(frames[step])
        ax.set_title(f"t = {step}")
    if title:
        fig.suptitle(title)
    return fig


def animation_html(
    frames: np.ndarray, fps: float = 25, every: int = 1, size: float = 3.0,
    title: str | None = None, frame_format: str = "png",
) -> str:
    """A playable HTML animation of ``frames`` (matplotlib's ``to_jshtml``), ``size`` inches tall.

    The HTML carries the frames as images plus a few lines of JavaScript, so
    it plays on the static site with no kernel.  ``frame_format="jpeg"`` stores
    a MuJoCo scene, whose textured floor PNG compresses badly, in about a third
    of the bytes (chapter 7).
    """
    return animations_side_by_side([frames], [title], fps, every, size, frame_format)


def animations_side_by_side(
    episodes: Sequence[np.ndarray], titles: Sequence[str | None], fps: float = 25,
    every: int = 1, size: float = 3.0, frame_format: str = "png",
) -> str:
    """Several episodes' frames as one animation, side by side: one play button, one clock.

    Each panel is ``size`` inches tall and titled inside its frame; an episode
    that ends first keeps its last frame.  The frames are saved at
    :data:`~oneshot.pictures.style.RETINA` times the CSS size the page shows.
    """
    shown = [frames[::every] for frames in episodes]
    height, width = shown[0].shape[1:3]
    if any(frames.shape[1:3] != (height, width) for frames in shown):
        raise ValueError("the episodes' frames must all be the same size")
    panel = size * width / height
    fig = plt.figure(figsize=(panel * len(shown), size))
    images = []
    for i, (frames, title) in enumerate(zip(shown, titles, strict=True)):
        # a white margin, the paper every figure of the book keeps in dark mode: a MuJoCo
        # frame's own edges are its dark sky and floor (chapter 7)
        ax = fig.add_axes(((i + 0.03) / len(shown), 0.03, 0.94 / len(shown), 0.94))
        images.append(ax.imshow(frames[0]))
        ax.set_axis_off()
        if title:
            # Inside the frame, wrapped to its width: a title above a small figure was
            # cut at both ends once it was longer than the frame is wide.
            ax.text(0.5, 0.98, title, transform=ax.transAxes, ha="center", va="top",
                    fontsize=9, wrap=True,
                    bbox={"facecolor": "white", "alpha": 0.8, "edgecolor": "none"})

    def show(t: int):
        for image, frames in zip(images, shown, strict=True):
            image.set_data(frames[min(t, len(frames) - 1)])
        return images

    count = max(len(frames) for frames in shown)
    movie = animation.FuncAnimation(fig, show, frames=count, interval=1000 * every / fps)
    with plt.rc_context({"animation.frame_format": frame_format, "savefig.dpi": DPI * RETINA}):
        html = movie.to_jshtml(default_mode="once")
    plt.close(fig)
    return sized_animation(html, fig)


def sized_animation(html: str, fig: Figure) -> str:
    """``to_jshtml``'s animation of ``fig`` shown at the figure's CSS width.

    Its ``<img>`` has no size of its own, so the page would show the frames at
    their saved pixels, :data:`~oneshot.pictures.style.RETINA` times too wide.
    """
    tag = '<img id="_anim_img'
    if html.count(tag) != 1:
        raise RuntimeError("matplotlib's animation HTML has changed: its frame was not found")
    return html.replace(tag, f'<img style="width: {round(fig.get_figwidth() * DPI)}px" '
                             'id="_anim_img')


def explorer_view(
    episode: RenderedEpisode, t: int, state_labels: Sequence[str], action_label: str,
    fig: Figure | SubFigure | None = None,
) -> Figure | SubFigure:
    """The explorer at timestep ``t``: the frame, and the states and actions with a cursor.

    Pass ``fig`` to draw into an existing figure or subfigure (small multiples).
    The cursor's dots mark the values at ``t``, so a single view can be read
    without the slider.
    """
    fig = fig or plt.figure(figsize=(COLUMN, 2.6), layout="constrained")
    fig.clear()
    grid = fig.add_gridspec(2, 2, width_ratios=(1, 2.4))
    frame_ax = fig.add_subplot(grid[:, 0])
    states_ax = fig.add_subplot(grid[0, 1])
    action_ax = fig.add_subplot(grid[1, 1], sharex=states_ax)
    frame_ax.imshow(episode.frame(t))
    frame_ax.set_axis_off()
    frame_ax.set_title(f"t = {t}")
    steps = np.arange(len(episode.observations))
    for column, label in enumerate(state_labels):
        (line,) = states_ax.plot(steps, episode.observations[:, column], label=label, lw=1.2)
        states_ax.plot(t, episode.observations[t, column], "o", color=line.get_color(), ms=5)
    # above the axes, where it hides no curve
    states_ax.legend(loc="lower right", bbox_to_anchor=(1, 1), ncol=len(state_labels),
                     frameon=False, borderaxespad=0.2)
    states_ax.set_ylabel("state")
    actions = np.reshape(episode.actions, (len(steps), -1))[:, 0]
    action_ax.step(steps, actions, where="post", color="tab:red", lw=1.2)
    action_ax.plot(t, actions[t], "o", color="black", ms=5)
    action_ax.set_ylabel(action_label)
    action_ax.set_xlabel("timestep t")
    for ax in (states_ax, action_ax):
        ax.axvline(t, color="black", lw=1, alpha=0.6)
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
        fig = plt.figure(figsize=(COLUMN, 2.6), layout="constrained")
        explorer_view(episode, slider.value, state_labels, action_label, fig=fig)
        return fig

    return explorer([slider], view)


def comparison_filmstrip(
    env_id: str, policies: dict[str, Policy], seed: int, steps: Sequence[int],
) -> Figure:
    """Each policy's episode from the same ``reset(seed=seed)``, one row per policy.

    The same timesteps in every row, so the rows can be compared column by
    column: the layout of the paper's Figures 3 and 4.  Each frame is labelled
    with the return collected up to its step; a step after the episode ended
    shows a blank frame of the same size.  The strip is the text column wide,
    so past about seven steps a frame gets too small to read: show fewer.
    """
    episodes = {name: render_episode(env_id, policy, seed, frames_at=steps)
                for name, policy in policies.items()}
    height, frame_width = next(iter(episodes.values())).frames.shape[1:3]
    label = 1.2  # inches the row labels take at the left
    panel = (COLUMN - label) / len(steps)
    fig, axes = plt.subplots(
        len(policies), len(steps), squeeze=False, layout="constrained",
        figsize=(COLUMN, len(policies) * (panel * height / frame_width + 0.3) + 0.3),
    )
    blank = np.full((height, frame_width, 3), 255, dtype=np.uint8)
    for column, step in zip(axes[0], steps, strict=True):
        column.set_title(f"t = {step}")
    for row, (name, episode) in zip(axes, episodes.items(), strict=True):
        returns = np.cumsum(episode.rewards)
        for ax, step in zip(row, steps, strict=True):
            ax.set_xticks([])
            ax.set_yticks([])
            if step < len(episode.rewards):
                ax.imshow(episode.frame(step))
                # round() first: a format of -0.3 prints "-0"
                ax.set_xlabel(f"return {round(float(returns[step]))}")
            else:
                ax.imshow(blank)
                ax.set_xlabel("episode over")
        row[0].set_ylabel(name, rotation=0, ha="right", va="center")
    return fig


def start_state_explorer(
    env_id: str, policies: dict[str, Policy], seeds: Sequence[int], steps: Sequence[int]
) -> "ipywidgets.VBox":
    """A slider over start-state seeds redrawing :func:`comparison_filmstrip` (live Jupyter)."""
    import ipywidgets

    slider = ipywidgets.SelectionSlider(options=list(seeds), value=seeds[0],
                                        description="reset seed", continuous_update=False)
    return explorer([slider], lambda: comparison_filmstrip(env_id, policies, slider.value, steps))
