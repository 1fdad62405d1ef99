"""Chapters 1 and 2's figures and tables (oneshot.pictures.experts)."""

import io

import matplotlib
import matplotlib.pyplot as plt
import numpy as np
import pytest
import torch
from PIL import Image

from oneshot import falls, paper, trpo
from oneshot.envs import make_env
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


def test_the_settings_table_lists_the_shown_settings_by_default():
    configs = {env_id: trpo.default_config(env_id) for env_id in experts.EXPERT_ENVS}
    rows = experts.settings_table(configs).splitlines()
    assert [row.split(" | ")[0] for row in rows[2:]] == [
        f"| `{name}`" for name in experts.SHOWN_SETTINGS]


def test_the_best_run_of_the_search_is_the_best_on_validation():
    search = {"runs": [{"val_mean": -200.0}, {"val_mean": -150.0}, {"val_mean": -170.0}]}
    assert experts.best_run(search) is search["runs"][1]


def test_the_training_returns_leave_out_updates_without_an_episode():
    curve = [{"mean_return": None}, {"mean_return": 10.0}, {"mean_return": 30.0}]
    assert experts.training_returns(curve) == [10.0, 30.0]


def test_the_parameter_count_adds_weights_and_biases():
    assert experts.parameter_count(torch.nn.Linear(3, 2)) == 3 * 2 + 2


def bench_report(cartpole_eval=500.0):
    def row(eval_mean, target, met):
        return {"median_steps_per_second": 9000.0, "median_env_steps_per_second": 20000.0,
                "median_env_ratio": 0.5, "num_envs": 8, "target_env_ratio": 0.6,
                "median_eval_mean": eval_mean, "target_eval_mean": target,
                "target_steps_per_second": 30000, "meets_targets": met, "runs": [{}, {}, {}]}

    return {"environments": {"CartPole-v1": row(cartpole_eval, 475.0, True),
                             "Pendulum-v1": row(-150.0, -200.0, False),
                             "Hopper-v5": row(1000.0, 3000.0, False)}}


def test_the_trpo_bench_numbers_are_named_as_the_appendix_glues_them():
    numbers = experts.trpo_bench_numbers(bench_report())
    assert numbers["trpo-bench-runs"] == 3
    assert numbers["trpo-bench-Hopper-v5-median_env_ratio"] == 0.5
    assert numbers["trpo-bench-CartPole-v1-verdict"] == "met"
    assert numbers["trpo-bench-Pendulum-v1-verdict"] == "missed"
    assert numbers["trpo-bench-Pendulum-v1-eval"] == -150.0
    assert numbers["trpo-bench-CartPole-v1-target_steps"] == 30000
    assert "trpo-bench-Hopper-v5-eval" not in numbers  # Hopper has no shipped expert
    assert len(numbers) == 1 + 3 * 6 + 2 * 2


def test_the_fast_trpo_numbers_are_named_as_the_appendix_glues_them():
    report = bench_report()
    for row, speed in zip(report["environments"].values(), (31000.0, 47000.0, 3000.0),
                          strict=True):
        row |= {"median_steps_per_second": speed, "median_plain_steps_per_second": 10000.0,
                "median_first_steps_per_second": speed, "median_speedup": speed / 10000.0}
    report["environments"]["Pendulum-v1"]["target_steps_per_second"] = 48000
    numbers = experts.trpo_fast_numbers(report)
    assert numbers["trpo-fast-runs"] == 3
    assert numbers["trpo-fast-CartPole-v1-speed"] == "meets"  # 31,000 against 30,000
    assert numbers["trpo-fast-Pendulum-v1-speed"] == "misses"  # 47,000 against 48,000
    assert numbers["trpo-fast-Pendulum-v1-median_speedup"] == 4.7
    assert numbers["trpo-fast-Hopper-v5-median_plain_steps_per_second"] == 10000.0
    assert numbers["trpo-fast-Pendulum-v1-eval"] == -150.0
    assert "trpo-fast-Hopper-v5-eval" not in numbers  # Hopper has no shipped expert
    assert len(numbers) == 1 + 3 * 6 + 2 * 2


def test_the_trpo_bench_margins_are_the_experts_evaluations_above_their_targets():
    assert experts.trpo_bench_margins(bench_report()) == {"CartPole-v1": 25.0,
                                                          "Pendulum-v1": 50.0}
    assert experts.trpo_bench_margins(bench_report(400.0))["CartPole-v1"] == -75.0


def test_the_training_curve_figure_marks_the_paper_and_the_plateau():
    steps, returns = np.arange(1, 11) * 100_000, np.linspace(-1200, -150, 10)
    fig = experts.training_curve_figure(steps, returns, plateau=600_000)
    curve, paper_line, plateau = fig.axes[0].get_lines()
    assert list(curve.get_xdata()) == list(steps / 1e6)
    assert paper_line.get_ydata()[0] == paper.TABLE1["Pendulum-v1"]["trpo"].mean
    assert plateau.get_xdata()[0] == 0.6
    fits_the_column(fig)


def evaluations():
    return {name: Evaluation("Pendulum-v1", 0, np.array(returns), np.full(3, 200))
            for name, returns in (("planner", [-100.0, -300.0, -120.0]),
                                  ("expert", [-110.0, -400.0, -120.0]))}


def test_the_scores_table_sets_each_expert_beside_the_paper():
    rows = experts.scores_table({"Pendulum-v1": evaluations()["expert"]}).splitlines()
    assert rows[0] == "|  | this book's TRPO (100 episodes) | paper's TRPO |"
    published = paper.TABLE1["Pendulum-v1"]["trpo"].mean
    assert rows[2] == f"| Pendulum-v1 | -210.00 ± 134.41 | {published} |"


def test_a_start_angle_is_the_resets_distance_from_upright():
    observation, _ = make_env("Pendulum-v1").reset(seed=7)
    assert experts.start_angle(7) == pytest.approx(
        abs(falls.pendulum_degrees(observation)))
    assert 0 <= experts.start_angle(7) <= 180
    angles = experts.episode_start_angles(evaluations()["expert"])
    assert list(angles) == [experts.start_angle(seed) for seed in range(3)]


def test_the_planner_gap_is_won_where_the_start_is_far_from_upright():
    gap = experts.planner_gap(np.array([10.0, 170.0, 30.0]), evaluations())
    assert gap["planner_expert_gap"] == pytest.approx(110 / 3)
    assert gap["swing_share"] == pytest.approx(100 / 110)
    assert gap["paper_above_planner"] == pytest.approx(
        paper.TABLE1["Pendulum-v1"]["trpo"].mean + 520 / 3)
    fig = experts.planner_figure(np.array([10.0, 170.0, 30.0]), evaluations())
    assert fig.axes[0].get_legend().get_texts()[-1].get_text() == "paper's TRPO (mean)"
    fits_the_column(fig)


def test_the_starts_figure_stacks_a_strip_per_target_angle():
    from oneshot.policies import RandomPolicy

    seeds = range(10)
    picture = experts.starts_figure(RandomPolicy("Pendulum-v1", seed=0), seeds, (45, 135),
                                    [0, 5])
    assert picture.width == style.COLUMN_PX
    one = experts.starts_figure(RandomPolicy("Pendulum-v1", seed=0), seeds, (45,), [0, 5])
    assert picture.height == 2 * one.height
