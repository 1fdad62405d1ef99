"""Chapter 7's figures (oneshot.pictures.hopper): drawn from the committed Hopper results
and small made-up or random episodes, each at most the text column wide."""

import matplotlib
import matplotlib.pyplot as plt
import numpy as np
import pytest

from oneshot import results_dir
from oneshot.demos import Demonstration
from oneshot.falls import TIME_LIMIT, Ending
from oneshot.lab import hopper_numbers, shipped
from oneshot.lab.hopper_numbers import HOPPER, TARGET
from oneshot.lab.reporting import SHORT_LABELS
from oneshot.pictures import hopper, style
from oneshot.policies import RandomPolicy

matplotlib.use("Agg")


@pytest.fixture(scope="module")
def committed() -> hopper_numbers.Committed:
    return hopper_numbers.load(results_dir())


@pytest.fixture(scope="module")
def demo() -> Demonstration:
    return Demonstration.load(shipped.demo_path(HOPPER), HOPPER)


@pytest.fixture(scope="module")
def played(demo: Demonstration) -> dict[str, list[Ending]]:
    """Two made-up episodes a method: one on the demonstration, one falling off it."""
    on_it, off_it = demo.observations[:40], demo.observations[:15] + 5.0
    return {m: [Ending(0, on_it, 40.0, TIME_LIMIT), Ending(1, off_it, 5.0, "torso too low")]
            for m in ("trpo", "gan", "gail")}


def _fits(fig) -> None:
    width, _ = fig.get_size_inches()
    assert width <= style.COLUMN
    plt.close(fig)


def test_the_expert_s_curve_draws_its_training_and_both_scores(committed) -> None:
    fig = hopper.expert_curve(committed)
    (ax,) = fig.axes
    lines = ax.get_lines()
    assert len(lines) == 3
    assert lines[1].get_ydata()[0] == committed.summary["eval_mean"]
    assert lines[2].get_ydata()[0] == hopper_numbers.unscaled_candidate(committed)["val_mean"]
    _fits(fig)


def test_the_demonstration_has_its_four_panels_and_the_limits(demo) -> None:
    fig = hopper.demonstration(demo)
    assert len(fig.axes) == 4
    height = fig.axes[0]
    assert len(height.get_lines()) == 2  # the height and the lowest healthy one
    assert len(fig.axes[3].get_lines()) == 3  # one torque a joint
    _fits(fig)


def test_gail_s_curves_are_one_a_seed_with_the_expert_and_the_target(committed) -> None:
    fig = hopper.gail_curves(committed)
    lines = fig.axes[0].get_lines()
    seeds = len(committed.results["training_seeds"])
    assert len(lines) == seeds + 2
    assert lines[-1].get_ydata()[0] == pytest.approx(TARGET * committed.expert_mean)
    _fits(fig)


def test_the_number_of_demonstrations_figure_is_one_panel(committed) -> None:
    fig = hopper.demo_counts_figure(committed)
    assert len(fig.axes) == 1 and fig.axes[0].get_title() == HOPPER
    _fits(fig)


def test_the_falls_draw_every_episode_and_stack_its_ending(demo, played) -> None:
    reading = hopper_numbers.read_falls(played, demo)
    fig = hopper.falls_figure(played, reading)
    top, bottom = fig.axes[:2]
    # a line and a cross an episode, and a blank line a method for the legend
    assert len(top.get_lines()) == 3 * 2 * 2 + 3 + 1
    bars = bottom.patches
    assert len(bars) == 2 * 3  # two reasons, three methods
    assert sorted(bar.get_width() for bar in bars) == [1] * 6
    assert bottom.get_xlabel() == "test episodes (of 2)"
    _fits(fig)


def test_the_coverage_draws_the_imitators_without_a_legend(demo, played) -> None:
    fig = hopper.coverage(demo, played)
    assert all(ax.get_legend() is None for ax in fig.axes)
    titles = " ".join(ax.get_title() for ax in fig.axes)
    assert "GAN, chosen" in titles and "TRPO expert" not in titles
    _fits(fig)


def test_the_strips_and_the_animation_are_the_column_wide(demo) -> None:
    policies = {m: RandomPolicy(HOPPER, seed=0) for m in ("trpo", "bc")}
    fig = hopper.demonstration_frames(policies["trpo"], demo, [0, 5])
    assert [ax.get_title() for ax in fig.axes if ax.get_title()] == ["t = 0", "t = 5"]
    _fits(fig)
    _fits(hopper.every_method(policies, 0, [0, 5]))
    movie = hopper.play(policies, 0, every=5, steps=10)
    assert movie.count('id="_anim_img') == 1
    assert hopper.animation_width(movie) <= style.COLUMN_PX
    with pytest.raises(ValueError, match="no animation frame"):
        hopper.animation_width("<div></div>")


def test_the_short_names_cover_every_method_of_the_table(committed) -> None:
    assert set(committed.rows) <= set(SHORT_LABELS)
    assert np.all([len(SHORT_LABELS[method]) <= 12 for method in committed.rows])
