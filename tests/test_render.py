import matplotlib

from oneshot.policies import RandomPolicy
from oneshot.render import animation_html, filmstrip, render_episode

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
