"""The explorers: each shows the view its controls choose, and draws it again when they move."""

import ipywidgets
import matplotlib
import matplotlib.pyplot as plt
import numpy as np
import pytest

from oneshot.demos import record_demonstration
from oneshot.pictures import figures, render
from oneshot.pictures.widgets import explorer, figure_png
from oneshot.policies import Policy, RandomPolicy

matplotlib.use("Agg")

ENV = "Pendulum-v1"
STEPS = [0, 5]


def bar(height: int) -> plt.Figure:
    fig, ax = plt.subplots(figsize=(2, 2))
    ax.bar([0], [height])
    ax.set_ylim(0, 10)
    return fig


def png(fig: plt.Figure) -> bytes:
    """A figure drawn directly, as the explorer would show it."""
    data = figure_png(fig)
    plt.close(fig)
    return data


def test_an_explorer_draws_now_and_again_when_any_control_moves():
    open_before = plt.get_fignums()  # another test on this worker may have left one open
    height = ipywidgets.IntSlider(value=3, max=10)
    shown = ipywidgets.Checkbox(value=True)
    note = ipywidgets.HTML("a note")
    box = explorer([height, shown], lambda: bar(height.value) if shown.value else None,
                   notes=[note])
    image = box.children[-1]
    assert list(box.children[:-1]) == [height, shown, note]
    assert image.value[:8] == b"\x89PNG\r\n\x1a\n" and image.value == png(bar(3))
    height.value = 7
    assert image.value == png(bar(7))
    shown.value = False  # draw() has nothing to show: the last picture stays
    height.value = 2
    assert image.value == png(bar(7))
    shown.value = True
    assert image.value == png(bar(2))
    assert plt.get_fignums() == open_before  # every figure drawn was closed


def constant_torque(torque: float) -> Policy:
    # deterministic, unlike a random policy, so that an episode filmed twice is the same film
    return lambda observations: np.full((len(observations), 1), torque, dtype=np.float32)


@pytest.fixture(scope="module")
def policies() -> dict[str, Policy]:
    return {name: constant_torque(torque) for name, torque in
            (("expert", 0.0), ("first", 2.0), ("second", -2.0), ("third", 1.0))}


def test_the_episode_explorer_shows_the_view_at_its_slider():
    episode = render.render_episode(ENV, RandomPolicy(ENV, seed=0), seed=0, max_steps=20)
    labels = ["cos", "sin", "velocity"]
    box = render.episode_explorer(episode, labels, "torque")
    slider, image = box.children
    assert image.value == png(render.explorer_view(episode, 0, labels, "torque"))
    slider.value = 13
    assert image.value == png(render.explorer_view(episode, 13, labels, "torque"))


def test_the_start_state_explorer_films_the_chosen_start(policies):
    chosen = {"random": policies["first"]}
    box = render.start_state_explorer(ENV, chosen, [0, 4], STEPS)
    slider, image = box.children
    assert image.value == png(render.comparison_filmstrip(ENV, chosen, 0, STEPS))
    slider.value = 4
    assert image.value == png(render.comparison_filmstrip(ENV, chosen, 4, STEPS))


def test_the_window_explorer_keeps_k_within_the_windows_of_m():
    demo = record_demonstration(ENV, RandomPolicy(ENV, seed=0), seed=5)
    labels = ["cos", "sin", "velocity"]
    box = figures.window_explorer(demo, labels, "torque", m=50)
    m_slider, k_slider, image = box.children
    assert image.value == png(figures.plot_window(demo, 50, 0, labels, "torque"))
    k_slider.value = len(demo) - 50
    m_slider.value = 120  # the last window of m = 50 starts past the last of m = 120
    assert k_slider.max == k_slider.value == len(demo) - 120
    assert image.value == png(figures.plot_window(demo, 120, len(demo) - 120, labels, "torque"))


def test_the_reproduction_explorer_films_the_chosen_seed_from_the_chosen_start(policies):
    learned = {10: policies["first"], 11: policies["second"]}
    box = figures.reproduction_explorer(ENV, policies["expert"], learned, [0, 4], STEPS)
    training, start, image = box.children

    def expected(seed: int, reset: int) -> bytes:
        return png(render.comparison_filmstrip(
            ENV, {"TRPO\nexpert": policies["expert"], f"GAN\nseed {seed}": learned[seed]},
            reset, STEPS))

    assert image.value == expected(10, 0)
    training.value = 11
    start.value = 4
    assert image.value == expected(11, 4)


def test_the_policy_explorer_says_when_a_pair_was_never_trained(policies):
    trained = {("GAN", "demo"): policies["first"], ("BC", "demo"): policies["second"],
               ("GAN", "mirror"): policies["third"]}
    box = figures.policy_explorer(ENV, policies["expert"], trained, [0, 4], STEPS)
    method, ingredient, start, note, image = box.children

    def expected(chosen: tuple[str, str], reset: int) -> bytes:
        return png(render.comparison_filmstrip(
            ENV, {"TRPO expert": policies["expert"], "\n".join(chosen): trained[chosen]},
            reset, STEPS))

    assert image.value == expected(("GAN", "demo"), 0)
    assert note.value == ""
    method.value = "BC"
    ingredient.value = "mirror"
    assert image.value == expected(("BC", "demo"), 0)
    assert note.value == "BC was not trained on mirror."
    method.value = "GAN"
    start.value = 4
    assert image.value == expected(("GAN", "mirror"), 4)
    assert note.value == ""
