import matplotlib
import matplotlib.pyplot as plt
import pytest

from oneshot.pictures.figures import window_small_multiples

matplotlib.use("Agg")


@pytest.mark.parametrize("windows", [[(10, 0)], [(10, 0), (50, 20), (5, 3)]])
def test_small_multiples_draw_one_row_per_window(cartpole_demo, windows):
    fig = window_small_multiples(cartpole_demo, windows, ["x", "v", "theta", "omega"], "push")
    rows = fig.subfigs
    assert len(rows) == len(windows)
    for row, (m, k) in zip(rows, windows, strict=True):
        assert f"m = {m}: pairs t = {k} to {k + m - 1}" in row.axes[0].get_title()
    plt.close(fig)


# --- the house style (oneshot.pictures.style) ----------------------------------

import base64  # noqa: E402
import io  # noqa: E402
import re  # noqa: E402
from types import SimpleNamespace  # noqa: E402

import numpy as np  # noqa: E402
import torch  # noqa: E402
from PIL import Image  # noqa: E402

from oneshot.pictures import page, render, style  # noqa: E402
from oneshot.pictures.figures import (  # noqa: E402
    discriminator_departures,
    discriminator_maps,
    loss_curves,
    plot_window,
    shortcut_figure,
    state_distribution,
)
from oneshot.policies import RandomPolicy  # noqa: E402


@pytest.fixture
def styled():
    with plt.rc_context():
        style.use()
        yield


def test_the_style_draws_a_column_wide_figure_and_saves_it_at_twice_its_size(styled):
    fig = plt.figure()
    assert fig.get_figwidth() == pytest.approx(style.COLUMN)
    assert fig.dpi == style.DPI and plt.rcParams["savefig.dpi"] == style.DPI * style.RETINA
    sizes = [value for key, value in style.RC.items()
             if key.endswith(("fontsize", "labelsize", "titlesize", "font.size"))]
    assert min(sizes) >= style.SMALLEST_PT and style.px(style.SMALLEST_PT) >= 10
    plt.close(fig)


def _drawn(cartpole_demo) -> dict:
    curves = [{"samples": s, "d_loss": [1.3], "g_loss": [0.7], "d_expert": [0.5],
               "d_generated": [0.5]}
              for s in (0, 100, 200)]
    episode = render.render_episode("CartPole-v1", RandomPolicy("CartPole-v1", seed=0), 0,
                                    frames_at=[0, 5, 9])
    labels = ["x", "v", "theta", "omega"]
    return {
        "explorer": lambda: render.explorer_view(episode, 0, labels, "push"),
        "plot_window": lambda: plot_window(cartpole_demo, 10, 0, labels, "push"),
        "small multiples": lambda: window_small_multiples(cartpole_demo, [(10, 0), (5, 3)],
                                                          labels, "push"),
        "loss curves": lambda: loss_curves(curves, "a run"),
        "shortcut": lambda: shortcut_figure(
            {kind: SimpleNamespace(snapshots=[{"samples": 0}, {"samples": 400}])
             for kind in ("straight-through", "gumbel", "softmax")},
            {kind: [(np.array([0.3, 0.1]), np.array([0.0, 0.01]))] * 2
             for kind in ("straight-through", "gumbel", "softmax")}),
        "state distribution": lambda: state_distribution(
            cartpole_demo, {"a": cartpole_demo.observations, "b": cartpole_demo.observations},
            (0, 2), ("x", "theta")),
        "filmstrip": lambda: render.filmstrip(episode.frames, [0, 1, 2], title="t"),
        "comparison": lambda: render.comparison_filmstrip(
            "CartPole-v1", {"one": RandomPolicy("CartPole-v1", seed=0),
                            "two": RandomPolicy("CartPole-v1", seed=1)}, 0, [0, 5, 400]),
    }


def test_every_picture_is_drawn_within_the_column_with_readable_text(styled, cartpole_demo):
    for name, draw in _drawn(cartpole_demo).items():
        fig = draw()
        assert fig.get_figwidth() <= style.COLUMN + 1e-9, name
        assert style.smallest_text(fig) >= style.SMALLEST_PT, name
        plt.close(fig)


def test_an_ended_episode_shows_a_blank_frame_as_tall_as_the_others(styled, cartpole_demo):
    fig = _drawn(cartpole_demo)["comparison"]()
    fig.canvas.draw()
    heights = {round(ax.get_window_extent().height) for ax in fig.axes}
    assert len(heights) == 1, heights
    plt.close(fig)


def test_every_frame_of_a_task_is_cut_to_the_same_box():
    a = render.render_episode("Pendulum-v1", RandomPolicy("Pendulum-v1", seed=0), 0, max_steps=3)
    b = render.render_episode("Pendulum-v1", RandomPolicy("Pendulum-v1", seed=1), 7, max_steps=3)
    assert a.frames.shape == b.frames.shape == (3, 134, 134, 3)


def test_an_animation_is_shown_at_its_css_width_with_twice_the_pixels():
    frames = np.zeros((2, 40, 60, 3), np.uint8)
    html = render.animations_side_by_side([frames, frames[:1]], ["a", None], size=1.0)
    (shown,) = re.findall(r'<img style="width: (\d+)px" id="_anim_img', html)
    first = re.search(r'data:image/png;base64,([^"]+)"', html).group(1)
    with Image.open(io.BytesIO(base64.b64decode(first))) as png:
        assert png.width == style.RETINA * int(shown) == style.RETINA * 2 * 150


def test_a_glued_figure_is_closed(monkeypatch):
    glued = {}
    monkeypatch.setattr("myst_nb.glue", lambda name, value, display: glued.update({name: value}))
    fig = plt.figure()
    page.figure("fig-x", fig)
    assert glued == {"fig-x": fig} and not plt.fignum_exists(fig.number)


def test_the_discriminators_reading_is_its_departure_from_a_half(pendulum_demo):
    from oneshot import gan

    config = gan.default_config("Pendulum-v1", samples=200, hidden=(6, 5))
    result = gan.train_plain(config, pendulum_demo, seed=0)
    _, flat = gan.initial_networks(config, result.data, seed=0)
    with torch.no_grad():  # a D that says 1/2 everywhere, then the trained one
        for parameter in flat.parameters():
            parameter.zero_()
    result.snapshots = [{"discriminator": [flat.state_dict()], "samples": 0},
                        {"discriminator": [result.discriminators[0]], "samples": 200}]
    maps = discriminator_maps(result.snapshots, result.data, "Pendulum-v1")
    assert [m.shape for m in maps] == [(81, 121)] * 2
    np.testing.assert_allclose(maps[0], 0.5)
    angle, torque = -np.pi + 2 * np.pi * 30 / 120, -2.0 + 4.0 * 50 / 80
    at = gan.discriminator_output(result.discriminators[0], result.data, "Pendulum-v1",
                                  np.array([[np.cos(angle), np.sin(angle), 0.0]], np.float32),
                                  np.array([[torque]], np.float32))
    assert maps[1][50, 30] == pytest.approx(at[0], abs=1e-6)
    reading = discriminator_departures(result, pendulum_demo)
    on_expert = gan.discriminator_output(result.discriminators[0], result.data,
                                         "Pendulum-v1", pendulum_demo.observations,
                                         pendulum_demo.actions)
    assert reading["start"] == pytest.approx(0.0, abs=1e-7)
    assert reading["end"] == pytest.approx(np.abs(maps[1] - 0.5).max())
    assert reading["expert"] == pytest.approx(abs(on_expert.mean() - 0.5))


def test_numbers_and_tables_are_glued_each_under_its_name(monkeypatch):
    glued = {}
    monkeypatch.setattr("myst_nb.glue", lambda name, value, display: glued.update({name: value}))
    page.numbers({"a": 1.5, "b": "word"})
    page.tables({"t": "| x |\n| --- |\n| 1 |"})
    assert glued["a"] == 1.5 and glued["b"] == "word"
    assert glued["t"].data == "| x |\n| --- |\n| 1 |"


# --- chapter 3's window tables and its reading of the blocks ---------------------

import dataclasses  # noqa: E402

from oneshot.falls import distance_to_demonstration  # noqa: E402
from oneshot.pictures import figures  # noqa: E402


def test_the_window_counts_table_has_t_minus_m_plus_1_per_demonstration(
        cartpole_demo, pendulum_demo):
    demos = {"CartPole-v1": cartpole_demo, "Pendulum-v1": pendulum_demo}
    lines = figures.window_counts_table(demos, (1, len(pendulum_demo))).splitlines()
    assert lines[:2] == ["| window length $m$ | CartPole-v1 | Pendulum-v1 |",
                         "| --- | --- | --- |"]
    assert lines[2] == f"| 1 | {len(cartpole_demo)} | {len(pendulum_demo)} |"
    assert lines[3].endswith(" | 1 |") and len(lines) == 4


def test_the_order_table_has_a_row_per_seed_and_the_means():
    table = figures.order_table({"random": [0.9, 0.8], "sequential": [0.5, 0.6]},
                                {"random": [500.0, 400.0], "sequential": [10.0, 20.0]})
    lines = table.splitlines()
    assert lines[0] == ("| seed | agreement, random | agreement, sequential "
                        "| return, random | return, sequential |")
    assert lines[2] == "| 0 | 90.0% | 50.0% | 500.0 | 10.0 |"
    assert lines[4] == "| mean | 85.0% | 55.0% | 450.0 | 15.0 |" and len(lines) == 5


def test_the_block_reading_averages_the_generators_and_measures_the_ends(cartpole_demo):
    demo = cartpole_demo
    blocks = -(-len(demo) // 10)  # blocks of 10 steps, the last maybe shorter
    first, second = np.full(blocks, 0.1), np.full(blocks, 0.3)
    first[0], second[0], second[-1] = 0.5, 0.9, 0.0
    reading = figures.block_reading({"a": [first], "b": [second]}, demo, 10)
    assert reading["first_block_mean"] == pytest.approx(0.7)
    assert (reading["first_block_low"], reading["first_block_high"]) == (0.5, 0.9)
    assert reading["later_block_max"] == pytest.approx(0.2)
    assert reading["middle_block_max"] == pytest.approx(0.2)
    assert reading["last_block"] == pytest.approx(0.05)
    last = 10 * (blocks - 1)
    middle = dataclasses.replace(demo, observations=demo.observations[10:last],
                                 actions=demo.actions[10:last],
                                 rewards=demo.rewards[10:last])
    assert reading["end_distance"] == pytest.approx(
        distance_to_demonstration(demo.observations[last:], middle).mean())
    assert reading["start_distance"] == pytest.approx(
        distance_to_demonstration(demo.observations[:10], middle).mean())
