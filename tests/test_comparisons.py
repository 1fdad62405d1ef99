"""Chapter 6's comparisons of methods: its tables and numbers (oneshot.lab.comparisons) and
its figures (oneshot.pictures.comparisons), on small made-up results and the committed ones."""

import matplotlib
import matplotlib.pyplot as plt
import numpy as np
import pytest

from oneshot import paper, results_dir
from oneshot.evaluate import Evaluation
from oneshot.lab import comparisons, reproduce, study
from oneshot.lab.reporting import listing
from oneshot.lab.study import Ablation, Variant
from oneshot.pictures import comparisons as pictures
from oneshot.pictures import style
from oneshot.pictures.comparisons import ablation_figure, gail_curves

matplotlib.use("Agg")

ENV = "Pendulum-v1"
EPISODES = {"first": 1_000, "count": 3}


def _row(returns: list[list[float]], **extra) -> dict:
    table = np.asarray(returns)
    return {"returns": returns, "mean": float(table.mean()),
            "std_episodes": float(table.std()), "std_seeds": float(table.mean(1).std()),
            "seed_means": table.mean(1).tolist(), "ci95": [float(table.min()),
                                                          float(table.max())], **extra}


@pytest.fixture
def results() -> dict:
    """A reproduction of three test episodes: the expert, a GAN 5% short of it, BC 20%."""
    methods = {"trpo": _row([[-100.0, -100.0, -100.0]]),
               "gan": _row([[-105.0, -104.0, -106.0], [-105.0, -106.0, -104.0]],
                           train_minutes=2.0),
               "bc": _row([[-120.0, -110.0, -130.0], [-120.0, -130.0, -110.0]],
                          train_minutes=0.5),
               "gail": _row([[-150.0, -150.0, -150.0], [-150.0, -150.0, -150.0]],
                            train_minutes=9.0, env_steps=[4_000, 6_000],
                            curves=[[{"mean_return": -150.0, "steps": s}
                                     for s in (1, 2, 3, 4)]] * 2)}
    timing = {"trpo": {"runs": [{"iterations_per_second": 100.0},
                                {"iterations_per_second": 300.0}]}}
    return {"quick": False, "training_seeds": [1000, 1001], "evaluation_seeds": EPISODES,
            "environments": {ENV: {"methods": methods, "timing": timing}},
            "made_by": [{"git_commit": "0123456789abcdef", "git_dirty": False, "cpu": "A",
                         "units": 3},
                        {"git_commit": "fedcba9876543210", "git_dirty": True, "cpu": "B",
                         "units": 1}]}


def _cells(markdown: str) -> list[list[str]]:
    """A pipe table's rows, header first, separator dropped, each as its stripped cells."""
    lines = markdown.strip().splitlines()
    return [[cell.strip() for cell in line.strip("|").split("|")]
            for number, line in enumerate(lines) if number != 1]


def test_provenance_names_every_commit_and_marks_a_dirty_one(results):
    lines = comparisons.provenance(results).splitlines()
    assert lines[0] == ("full run: True; training seeds 1000 to 1001; 3 test episodes from "
                        "reset(seed=1,000) on")
    assert lines[1] == "3 units: commit 0123456789, A"
    assert lines[2] == "1 units: commit fedcba9876 (with uncommitted changes), B"


def test_the_gap_is_a_share_of_the_experts_magnitude_and_the_target_its_bound(results):
    assert comparisons.gap(results, ENV, "gan") == pytest.approx(0.05)
    assert comparisons.gap(results, ENV, "bc") == pytest.approx(0.20)
    assert comparisons.meets_target(results, ENV, "gan")  # 5% is within Pendulum's 10%
    assert not comparisons.meets_target(results, ENV, "bc")
    labels = {"gan": "the GAN", "bc": "BC", "gail": "GAIL"}
    assert comparisons.met_by(results, ENV, labels) == "the GAN"
    results["environments"][ENV]["methods"]["gan"]["mean"] = -130.0
    assert comparisons.met_by(results, ENV, labels) == "no method"


def test_the_quoted_numbers_are_each_methods_mean_gap_and_spread_by_name(results):
    numbers = comparisons.quoted_numbers(results, ENV, "pend")
    assert numbers["expert_pend"] == -100.0
    assert numbers["target_pend"] == pytest.approx(-110.0)  # Pendulum's target: 10%
    assert numbers["gan_pend"] == pytest.approx(-105.0)
    assert numbers["bc_pend_gap"] == pytest.approx(0.20)
    assert numbers["gail_pend_std_seeds"] == 0.0
    results["environments"][ENV]["methods"]["gan+mirror"] = _row([[-101.0, -101.0, -101.0]])
    assert comparisons.quoted_numbers(results, ENV, "pend")["gan_mirror_pend"] == -101.0


def test_the_extended_table_has_the_papers_rows_every_method_and_the_random_policy(results):
    random = Evaluation(ENV, EPISODES["first"], np.array([-1000.0, -1200.0, -1100.0]),
                        np.array([200, 200, 200]))
    labels = {"trpo": "expert", "gan": "GAN", "bc": "BC", "gail": "GAIL"}
    rows = _cells(comparisons.extended_table1(results, ENV, labels, random))
    assert rows[0] == ["method", "mean ± std", "seeds' std", "95% interval", "gap", "met"]
    assert [row[0] for row in rows[1:]] == ["paper: TRPO expert", "paper: GAN", "expert",
                                            "GAN", "BC", "GAIL", "random actions"]
    assert rows[4][4:] == ["5.0%", "yes"] and rows[5][4:] == ["20.0%", "no"]
    assert rows[3][5] == "" and rows[-1][5] == ""  # neither the expert nor chance is judged
    assert rows[-1][1] == f"-1100.00 ± {np.std([-1000, -1200, -1100]):.2f}"
    assert rows[-1][2] == "" and rows[-1][4] == "1000.0%"  # one policy: no spread of seeds


def test_the_extended_table_refuses_a_random_policy_played_on_other_episodes(results):
    elsewhere = Evaluation(ENV, 7, np.zeros(3), np.zeros(3, dtype=int))
    with pytest.raises(ValueError, match="not the test episodes"):
        comparisons.extended_table1(results, ENV, {}, elsewhere)


def test_the_costs_charge_the_expert_its_steps_at_the_measured_rate(results):
    labels = {"gan": "GAN", "bc": "BC", "gail": "GAIL"}
    rows = _cells(comparisons.costs_table(results, ENV, labels, expert_steps=24_000))
    assert rows[1] == ["TRPO expert (one seed, at Table 2's rate)", "24,000", "2.00", "-100.0"]
    assert rows[2] == ["GAN", "0", "2.00", "-105.0"]
    assert rows[4] == ["GAIL", "5,000", "9.00", "-150.0"]  # the mean of its seeds' steps


def _ablation() -> tuple[Ablation, list[dict]]:
    short, long = Variant("m = 10"), Variant("m = 100")
    bc = Variant("BC, m = 10", method="bc")
    ablation = Ablation("window length", "m", {"GAN": [(10, short), (100, long)],
                                               "BC": [(10, bc)]})
    rows = [{"name": variant.name, "returns": [[value, value], [value + 2, value + 2]],
             "mean": value + 1, "train_seconds": 120.0}
            for variant, value in ((short, 10.0), (long, 20.0), (bc, 30.0))]
    return ablation, rows


def test_an_ablations_means_and_table_follow_its_series():
    ablation, rows = _ablation()
    assert comparisons.ablation_means(rows, ablation) == {"GAN": {10: 11.0, 100: 21.0},
                                                          "BC": {10: 31.0}}
    table = _cells(comparisons.ablation_table(rows, [ablation]))
    assert [row[:4] for row in table[1:]] == [["window length", "GAN", "10", "11.0"],
                                              ["window length", "GAN", "100", "21.0"],
                                              ["window length", "BC", "10", "31.0"]]
    assert {row[4] for row in table[1:]} == {"1.0"} and {row[6] for row in table[1:]} == {"2.0"}


def test_the_ablation_numbers_name_each_quoted_point():
    ablations = study.ABLATIONS["CartPole-v1"]
    variants = {v.name: v for a in ablations for points in a.series.values() for _, v in points}
    # every point's mean is its number in the study's order, so each quote can be traced
    rows = [{"name": name, "mean": float(number), "seed_means": [number - 1.0, number + 1.0]}
            for number, name in enumerate(variants)]
    mean = {row["name"]: row["mean"] for row in rows}
    by_title = {a.title: a for a in ablations}
    numbers = comparisons.ablation_numbers(rows, ablations, "cart")
    assert (numbers["budget_base_seed_min_cart"], numbers["budget_base_seed_max_cart"]) == (
        mean["base"] - 1, mean["base"] + 1)
    demos_bc = [mean[v.name] for _, v in by_title["number of demonstrations"].series["BC"]]
    assert numbers["demos_bc_worst_cart"] == min(demos_bc)
    assert numbers["study_bc_mirror_cart"] == mean["BC + mirror image (beyond the paper)"]
    assert not any(name.startswith("start") for name in numbers)  # CartPole's start: not run
    windows = [mean[v.name] for _, v in by_title["window length"].series["GAN"]]
    assert numbers["window_best_cart"] == max(windows)
    assert numbers["window_worst_cart"] == min(windows)
    demos = dict(by_title["number of demonstrations"].series["BC"])
    assert numbers["demos_bc_5_cart"] == mean[demos[5].name]
    budget = dict(by_title["training budget"].series["GAN"])
    beyond = [mean[v.name] for samples, v in budget.items() if samples > study.BASE["samples"]]
    assert numbers["budget_beyond_best_cart"] == max(beyond)
    symmetry = dict(by_title["symmetry"].series["GAN"])
    assert numbers["symmetry_gan_cart"] == mean[symmetry["+ mirror image"].name]
    assert numbers["symmetry_gan_plain_cart"] == mean[symmetry["demonstration"].name]


def test_the_verdict_sets_the_gan_and_bc_on_the_same_data_side_by_side(results):
    methods = results["environments"][ENV]["methods"]
    methods["gan+mirror"] = {**methods["gan"], "mean": -101.0}
    methods["bc+mirror"] = {**methods["bc"], "mean": -102.0}
    study_rows = [{"name": f"{method}, {count} demonstrations", "mean": -float(count),
                   "train_seconds": 60.0 * count}
                  for method in ("GAN", "BC") for count in comparisons.STUDY_DEMOS]
    rows = _cells(comparisons.verdict_table(results, ENV, study_rows))
    assert rows[1] == ["the demonstration", "test", "-105.0", "-120.0", "2.00", "0.50"]
    assert rows[2][2:4] == ["-101.0", "-102.0"]
    assert rows[-1] == ["10 demonstrations", "validation", "-10.0", "-10.0", "10.00", "10.00"]


def test_an_episodes_returns_are_each_methods_on_that_start(results):
    returns = comparisons.episode_returns(results, ENV, start=1_002, seed_index=1)
    assert returns == {"trpo": -100.0, "gan": -104.0, "bc": -110.0, "gail": -150.0}
    with pytest.raises(ValueError, match="not one of the 3 test episodes"):
        comparisons.episode_returns(results, ENV, start=1_003)


def test_the_training_return_over_a_share_of_the_run_averages_the_seeds():
    def curve(values):
        return [{"steps": 10 * (i + 1), "mean_return": v} for i, v in enumerate(values)]

    curves = [curve([0.0, 1.0, 2.0, 3.0]), [*curve([0.0, 3.0, 4.0, 5.0]),
                                            {"steps": 45, "mean_return": None}]]
    # the second seed's run ends at 45 steps: (22.5, 45] holds its 30 and 40
    assert comparisons.training_return_over(curves, 0.5, 1.0) == pytest.approx((2.5 + 4.5) / 2)
    with pytest.raises(ValueError, match="no return was logged"):
        comparisons.training_return_over(curves, 0.0, 0.1)


def test_the_starts_table_has_a_row_per_start_from_the_committed_ablation():
    rows = study.load_study(results_dir() / "study", part="ablations")[ENV]
    starts = next(a for a in study.ABLATIONS[ENV]
                  if a.title == "start state of the demonstration")
    table = _cells(comparisons.starts_table(rows, starts))
    assert table[0][4:] == list(starts.series)
    assert [row[0] for row in table[1:]] == [f"reset(seed={seed})"
                                             for seed, _ in starts.series["GAN"]]
    shipped = table[1]  # the shipped demonstration starts hanging down
    assert shipped[0] == "reset(seed=416)" and abs(float(shipped[1].rstrip("°"))) > 170


@pytest.fixture
def styled():
    with plt.rc_context():
        style.use()
        yield


def test_gails_curves_are_a_row_per_environment_at_the_columns_width(styled):
    results = reproduce.load_results(results_dir() / "reproduction" / "results.json")
    envs = ("CartPole-v1", "Pendulum-v1")
    fig = gail_curves(results, envs)
    assert fig.get_figwidth() == pytest.approx(style.COLUMN)
    assert [ax.get_title() for ax in fig.axes] == [f"GAIL on {e}" for e in envs for _ in "ab"]
    seeds = len(results["training_seeds"])
    assert all(len(ax.get_lines()) == seeds + 1 for ax in fig.axes)  # and the expert's line
    assert style.smallest_text(fig) >= style.SMALLEST_PT
    plt.close(fig)


def test_an_ablation_figure_has_a_panel_per_environment(styled):
    ablation, rows = _ablation()
    fig = ablation_figure({"CartPole-v1": ablation, ENV: ablation},
                          {"CartPole-v1": rows, ENV: rows}, {"CartPole-v1": 40.0, ENV: 40.0})
    assert [ax.get_title() for ax in fig.axes] == ["CartPole-v1", ENV]
    assert fig.axes[0].get_ylabel() and not fig.axes[1].get_ylabel()
    assert fig.get_figwidth() == pytest.approx(style.COLUMN)
    assert style.smallest_text(fig) >= style.SMALLEST_PT
    plt.close(fig)
    alone = ablation_figure({ENV: ablation}, {ENV: rows}, {ENV: 40.0})
    assert alone.axes[0].get_title() == "window length"  # one panel: the ablation's title
    plt.close(alone)


def test_the_returns_figure_names_every_imitators_seeds_under_their_dots(styled):
    results = reproduce.load_results(results_dir() / "reproduction" / "results.json")
    fig = pictures.returns_by_policy(results)
    assert fig.get_figwidth() == pytest.approx(style.COLUMN)
    assert [ax.get_title() for ax in fig.axes] == list(results["environments"])
    shown = pictures.shown_seed_labels(fig)
    # three imitators per panel, each a tick per training seed
    assert all(shown.count(str(seed)) == 2 * 3 for seed in results["training_seeds"])
    assert style.smallest_text(fig) >= style.SMALLEST_PT
    plt.close(fig)


def test_the_minutes_figure_has_the_papers_bar_and_ours_per_timed_method(styled):
    results = reproduce.load_results(results_dir() / "reproduction" / "results.json")
    fig = pictures.minutes_against_paper(results)
    timed = sum(len(entry["timing"]) for entry in results["environments"].values())
    bars = fig.axes[0].patches
    assert len(bars) == 2 * timed
    ours = sorted(bar.get_height() for bar in bars[timed:])
    assert ours == sorted(timing["minutes_mean"] for entry in results["environments"].values()
                          for timing in entry["timing"].values())
    assert fig.get_figwidth() == pytest.approx(style.COLUMN)
    plt.close(fig)


def test_pendulums_start_ablation_gives_each_starts_numbers_and_its_angle():
    ablations = study.ABLATIONS[ENV]
    starts = comparisons.start_ablation(ENV)
    assert starts.title == "start state of the demonstration"
    variants = {v.name: v for a in ablations for points in a.series.values() for _, v in points}
    rows = [{"name": name, "mean": float(number), "seed_means": [float(number)]}
            for number, name in enumerate(variants)]
    mean = {row["name"]: row["mean"] for row in rows}
    numbers = comparisons.ablation_numbers(rows, ablations, "pend")
    for suffix, series in (("", "GAN"), ("_mirror", "GAN + mirror")):
        values = [mean[v.name] for _, v in starts.series[series]]
        assert [numbers[f"start_{seed}{suffix}"] for seed, _ in starts.series[series]] == values
        assert numbers[f"starts{suffix}_best"] == max(values)
        assert numbers[f"starts{suffix}_worst"] == min(values)


def test_the_closest_imitator_is_the_first_of_the_highest_and_ranked_the_lowest_first(results):
    assert comparisons.key("CartPole-v1") == "cartpole"
    assert comparisons.ranked(results, ENV) == ["gail", "bc", "gan"]
    assert comparisons.ranked(results, ENV, expert=True) == ["gail", "bc", "gan", "trpo"]
    assert comparisons.closest(results, ENV) == "gan"
    results["environments"][ENV]["methods"]["bc"]["mean"] = -105.0  # level with the GAN
    assert comparisons.closest(results, ENV) == "gan"  # which comes first


def test_the_quoted_numbers_add_each_methods_seeds_interval_and_gails_curves(results):
    gail = results["environments"][ENV]["methods"]["gail"]
    gail["curves"] = [[{"mean_return": r, "steps": s}
                       for r, s in ((None, 1), (-160.0, 3), (-140.0, 4))],
                      [{"mean_return": r, "steps": s} for r, s in ((-130.0, 3), (-150.0, 4))]]
    numbers = comparisons.quoted_numbers(results, ENV, "pend")
    assert (numbers["bc_pend_seed_min"], numbers["bc_pend_seed_max"]) == (-120.0, -120.0)
    assert (numbers["gan_pend_ci_low"], numbers["gan_pend_ci_high"]) == (-106.0, -104.0)
    assert (numbers["closest_pend_mean"], numbers["closest_pend_gap"]) == pytest.approx(
        (-105.0, 0.05))
    assert numbers["gail_steps_pend"] == 5_000
    assert numbers["gail_peak_worst_pend"] == -140.0  # the first seed's best, the lower
    assert numbers["paper_gan_pend"] == paper.TABLE1[ENV]["gan"].mean
    # the third quarter of each run is its step 3, the fourth its step 4
    assert numbers["gail_third_quarter_pend"] == pytest.approx((-160.0 - 130.0) / 2)
    assert numbers["gail_fourth_quarter_pend"] == pytest.approx((-140.0 - 150.0) / 2)


def test_the_quoted_words_name_the_closest_the_met_and_the_gans_ablation_means(results):
    ablations = study.ABLATIONS[ENV]
    variants = {v.name: v for a in ablations for points in a.series.values() for _, v in points}
    rows = [{"name": name, "mean": float(number)} for number, name in enumerate(variants)]
    mean = {row["name"]: row["mean"] for row in rows}
    labels = {"gan": "the GAN", "bc": "BC", "gail": "GAIL"}
    words = comparisons.quoted_words(results, ENV, labels, rows, ablations)
    assert words["best_pendulum"] == words["closest_pendulum"] == "the GAN"
    assert words["met_pendulum"] == "the GAN"
    budget = next(a for a in ablations if a.title == "training budget").series["GAN"]
    assert words["budget_all_pendulum"] == listing([f"{mean[v.name]:.0f}" for _, v in budget])


def test_behind_and_level_with_the_expert_are_shares_of_its_magnitude():
    returns = {"trpo": -100.0, "gan": -101.0, "bc": -99.0, "gail": -120.0, "bc+mirror": -80.0}
    assert comparisons.behind_expert(returns, 0.02) == ["gail"]
    assert comparisons.level_with_expert(returns, 0.02) == ["gan", "bc"]


def test_every_ablation_table_is_glued_under_its_environments_name():
    rows = study.load_study(results_dir() / "study", part="ablations")
    both = {env_id: rows[env_id] for env_id in ("CartPole-v1", ENV)}
    tables = comparisons.ablation_tables(both)
    assert list(tables) == ["tab-beyond-ablations-cartpole", "tab-beyond-ablations-pendulum"]
    assert tables["tab-beyond-ablations-pendulum"] == comparisons.ablation_table(
        rows[ENV], study.ABLATIONS[ENV])


def test_every_methods_filmstrip_names_a_row_per_method_under_the_expert(styled, monkeypatch):
    drawn = {}

    def filmstrip(env_id, shown, start, steps):
        drawn.update(env_id=env_id, rows=list(shown), start=start, steps=steps)
        return "figure"

    monkeypatch.setattr(pictures, "comparison_filmstrip", filmstrip)
    choices = {("GAN", "demonstration"): "gan", ("GAN", "+ mirror image"): "gan+mirror",
               ("BC", "demonstration"): "bc"}
    assert pictures.every_method_filmstrip(ENV, "expert", choices, 7, [0, 5]) == "figure"
    assert drawn == {"env_id": ENV, "rows": ["TRPO\nexpert", "GAN", "GAN\n+ mirror", "BC"],
                     "start": 7, "steps": [0, 5]}


def test_a_hard_starts_numbers_are_every_methods_return_from_it(results):
    numbers = comparisons.hard_start_numbers(results, ENV, 1_001, "gan")
    assert numbers["hard_pendulum"] == 1_001
    assert numbers["hard_trpo_pendulum"] == numbers["hard_expert_pendulum"] == -100.0
    assert numbers["hard_gan_pendulum"] == numbers["hard_best_pendulum"] == -104.0
    assert numbers["hard_bc_pendulum"] == -110.0


def test_the_chapters_numbers_and_words_are_each_environments_by_name():
    results = reproduce.load_results(results_dir() / "reproduction" / "results.json")
    rows = study.load_study(results_dir() / "study", part="ablations")
    envs = ("CartPole-v1", ENV)
    numbers = comparisons.chapter_numbers(results, rows, envs)
    for env_id in envs:
        key = comparisons.key(env_id)
        assert comparisons.quoted_numbers(results, env_id, key).items() <= numbers.items()
        assert comparisons.ablation_numbers(rows[env_id], study.ABLATIONS[env_id],
                                            key).items() <= numbers.items()
    assert not any(name.endswith("_hopper") for name in numbers)  # only the envs asked for
    words = comparisons.chapter_words(results, rows, envs, reproduce.LABELS)
    assert set(words) == {f"{name}_{comparisons.key(e)}" for e in envs for name in
                          ("best", "closest", "met", "demos_gan_all", "budget_all")}
