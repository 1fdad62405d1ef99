import matplotlib
import numpy as np

from oneshot.pictures.render import animation_html, filmstrip, render_episode
from oneshot.policies import RandomPolicy

matplotlib.use("Agg")


def test_rendered_episode_has_one_frame_per_state(env_id):
    episode = render_episode(env_id, RandomPolicy(env_id), seed=0, max_steps=12)
    assert episode.frames.shape[0] == len(episode.observations) == 12
    assert episode.frames.dtype.name == "uint8" and episode.frames.shape[-1] == 3
    assert episode.frames.std() > 0  # not a blank canvas


def test_filmstrip_and_animation():
    episode = render_episode("Pendulum-v1", RandomPolicy("Pendulum-v1"), seed=0, max_steps=6)
    fig = filmstrip(episode.frames, [0, 2, 5], title="x")
    assert fig.axes[1].get_title() == "t = 2" and not fig.axes[4].images
    html = animation_html(episode.frames, fps=10)
    assert html.count("data:image/png;base64") == 6
    jpeg = animation_html(episode.frames, fps=10, frame_format="jpeg")
    assert jpeg.count("data:image/jpeg;base64") == 6 and "image/png" not in jpeg


def test_an_episode_can_draw_only_the_frames_asked_for():
    policy = RandomPolicy("CartPole-v1", seed=0)
    every = render_episode("CartPole-v1", policy, seed=3)
    some = render_episode("CartPole-v1", RandomPolicy("CartPole-v1", seed=0), seed=3,
                          frames_at=[0, 4, 9, 10_000])
    np.testing.assert_array_equal(some.observations, every.observations)
    assert some.frame_steps.tolist() == [0, 4, 9] and len(some.frames) == 3
    assert len(every.frames) == len(every.observations)
    assert some.frame(4).shape[2] == 3


def test_hopper_draws_headless_through_egl():
    # MuJoCo's frames need EGL and Mesa (installed by .ci/run), not a screen or a GPU.
    import os

    assert os.environ["MUJOCO_GL"] == "egl"
    episode = render_episode("Hopper-v5", RandomPolicy("Hopper-v5", seed=0), seed=0,
                             max_steps=3, shrink=1)
    assert len(episode.observations) == 3
    frame = episode.frame(0)
    assert frame.ndim == 3 and frame.shape[-1] == 3 and min(frame.shape[:2]) >= 200
    # the sky-and-floor scene has a body on it: more than a few distinct colours
    assert len(np.unique(frame.reshape(-1, 3), axis=0)) > 50
    assert not np.array_equal(episode.frame(0), episode.frame(2))  # the hopper moved


def test_a_hopper_that_moves_forward_stays_in_the_frame():
    from oneshot import trpo
    from oneshot.lab import shipped

    expert = trpo.load_expert(shipped.expert_dir("Hopper-v5") / "expert.pt", "Hopper-v5")
    episode = render_episode("Hopper-v5", expert, seed=6, frames_at=[0, 300], shrink=1)
    assert episode.observations[:300, 5].mean() > 1  # it hopped forward, more than a metre
    start, later = episode.frame(0), episode.frame(300)
    # the robot (brown) is in both frames, and near the middle of the picture in each
    for frame in (start, later):
        red, green, blue = (frame[..., i].astype(int) for i in range(3))
        body = (red > green + 40) & (red > blue + 40)
        columns = np.flatnonzero(body.any(axis=0))
        assert body.sum() > 500 and abs(columns.mean() - frame.shape[1] / 2) < frame.shape[1] / 4
