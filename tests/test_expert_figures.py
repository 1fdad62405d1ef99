"""Chapters 1 and 2's figures and tables (oneshot.pictures.experts)."""

import io

import matplotlib
import matplotlib.pyplot as plt
import numpy as np
import pytest
import torch
from PIL import Image

from oneshot import trpo
from oneshot.evaluate import Evaluation
from oneshot.pictures import experts, style

matplotlib.use("Agg")


@pytest.fixture(autouse=True)
def styled():
    with plt.rc_context():
        style.use()
        yield


def fits_the_column(fig) -> None:
    assert fig.get_figwidth() <= style.COLUMN + 1e-9
    assert style.smallest_text(fig) >= style.SMALLEST_PT
    plt.close(fig)


def test_an_interval_is_open_where_gymnasium_declares_it_infinite():
    assert experts.interval(-2.0, 2.0) == "$[-2, 2]$"
    assert experts.interval(-np.inf, np.inf) == r"$(-\infty, \infty)$"
    assert experts.interval(0.0, np.inf) == r"$[0, \infty)$"


def test_the_spaces_table_reads_each_part_of_the_mdp_from_gymnasium():
    table = experts.spaces_table(
        {"Pendulum-v1": ["c", "s", "v"], "CartPole-v1": ["x", "dx", "a", "da"]},
        {"Pendulum-v1": ("$u$", None), "CartPole-v1": ("push", ["left", "right"])},
    )
    rows = table.splitlines()
    # a header, its rule, then per environment its states, its action and its horizon
    assert len(rows) == 2 + (3 + 2) + (4 + 2)
    assert "| Pendulum-v1 | $S$: `Box` of 3 | c | $[-1, 1]$ | float32 |" in rows
    assert "|  | $A$: `Box` of 1 | $u$ | $[-2, 2]$ | float32 |" in rows
    assert "|  | $A$: `Discrete(2)` | push | 0 (left), 1 (right) | int64 |" in rows
    assert r"|  |  | dx | $(-\infty, \infty)$ | float32 |" in rows
    assert "|  | $T$ |  | 500 steps |  |" in rows and "|  | $T$ |  | 200 steps |  |" in rows


def test_conjugate_gradient_reaches_the_solution_in_two_steps_and_the_figure_fits():
    a = torch.tensor([[3.0, 1.4], [1.4, 1.0]], dtype=torch.float64)
    b = torch.tensor([1.0, -0.6], dtype=torch.float64)
    fig = experts.conjugate_gradient_figure(a, b, steepest_steps=5)
    steepest, cg, _ = fig.axes[0].get_lines()
    assert len(steepest.get_xdata()) == 6 and len(cg.get_xdata()) == 3
    exact = torch.linalg.solve(a, b).numpy()
    assert np.allclose([cg.get_xdata()[-1], cg.get_ydata()[-1]], exact)
    # steepest descent zig-zags: five steps are still away from the solution
    assert not np.allclose([steepest.get_xdata()[-1], steepest.get_ydata()[-1]], exact,
                           atol=1e-2)
    fits_the_column(fig)


SEARCH = {
    "base": "the earlier settings: total_steps 2,000,000, num_envs 16, rollout_steps 256, "
            "gamma 0.95, max_kl 0.02",
    "runs": [
        {"name": "first", "overrides": {}, "val_mean": -148.9},
        {"name": "g98-4m-e32", "overrides": {"gamma": 0.98, "total_steps": 4_000_000,
                                             "num_envs": 32}, "val_mean": -146.0},
    ],
}


def test_the_search_table_names_each_run_by_its_settings_and_marks_the_best():
    rows = experts.search_table(SEARCH).splitlines()
    assert rows[2] == "| 0.95 | 2,000,000 | 16 | -148.9 |"
    assert rows[3] == "| 0.98 | 4,000,000 | 32 | **-146.0** |"
    assert "g98" not in "\n".join(rows)


def test_the_search_table_refuses_a_base_that_does_not_name_every_setting():
    with pytest.raises(ValueError, match="does not name"):
        experts.search_table({**SEARCH, "base": "gamma 0.95"})


def test_a_shown_command_leaves_out_an_absolute_folder_only():
    assert (experts.shown_command("python -m oneshot expert --env X --out /work/regen/x --json")
            == "python -m oneshot expert --env X --json")
    relative = "python -m oneshot demo --env X --out oneshot/data/demos/X.npz"
    assert experts.shown_command(relative) == relative


def test_the_demonstrations_figure_has_a_column_per_environment(cartpole_demo, pendulum_demo):
    demos = {"CartPole-v1": cartpole_demo, "Pendulum-v1": pendulum_demo}
    fig = experts.demonstrations_figure(
        demos, {"CartPole-v1": ["x", "dx", "a", "da"], "Pendulum-v1": ["c", "s", "v"]},
        {"CartPole-v1": "push", "Pendulum-v1": "torque"},
    )
    assert [ax.get_title() for ax in fig.axes[:2]] == ["CartPole-v1: the states",
                                                        "Pendulum-v1: the states"]
    assert len(fig.axes[0].get_lines()) == 4 and len(fig.axes[1].get_lines()) == 3
    fits_the_column(fig)


def test_the_start_angle_figure_puts_each_mean_in_its_legend():
    evaluations = {name: Evaluation("Pendulum-v1", 0, np.array(returns), np.full(2, 200))
                   for name, returns in (("planner", [-100.0, -200.0]),
                                         ("expert", [-110.0, -230.0]))}
    fig = experts.start_angle_figure(np.array([10.0, 170.0]), evaluations,
                                     {"planner": "green", "expert": "red"}, -143.95, "paper")
    labels = [text.get_text() for text in fig.axes[0].get_legend().get_texts()]
    assert labels == ["planner: -150.0", "expert: -170.0", "paper"]
    fits_the_column(fig)


def test_stacked_figures_are_one_retina_picture_of_their_css_size():
    plt.close("all")
    figures = [plt.figure(figsize=(style.COLUMN, height)) for height in (1.0, 2.0)]
    picture = experts.stacked(figures)
    pixels = Image.open(io.BytesIO(picture.data))
    assert pixels.size == (style.COLUMN_PX * style.RETINA, 300 * style.RETINA)
    assert (picture.width, picture.height) == (style.COLUMN_PX, 300)
    assert not plt.get_fignums()  # each figure is closed


def test_only_figures_of_one_width_stack():
    with pytest.raises(ValueError, match="one width"):
        experts.stacked([plt.figure(figsize=(3, 1)), plt.figure(figsize=(4, 1))])


def test_the_settings_table_has_a_column_per_environment():
    configs = {env_id: trpo.default_config(env_id) for env_id in ("CartPole-v1", "Pendulum-v1")}
    rows = experts.settings_table(configs, ["total_steps", "gamma", "hidden"]).splitlines()
    assert rows[0] == "| setting | CartPole-v1 | Pendulum-v1 |"
    cartpole, pendulum = configs.values()
    assert rows[2] == f"| `total_steps` | {cartpole.total_steps:,} | {pendulum.total_steps:,} |"
    assert rows[3] == f"| `gamma` | {cartpole.gamma} | {pendulum.gamma} |"
    assert rows[4] == f"| `hidden` | {cartpole.hidden} | {pendulum.hidden} |"


def test_the_pendulum_angle_is_zero_upright_and_180_hanging_down():
    observations = np.array([[1.0, 0.0, 0.3], [-1.0, 1e-9, 0.0], [0.0, -1.0, 2.0]])
    assert np.allclose(experts.pendulum_degrees(observations), [0.0, 180.0, -90.0])
    assert experts.pendulum_degrees(observations[2]) == pytest.approx(-90.0)
