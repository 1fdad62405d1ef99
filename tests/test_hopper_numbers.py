"""Chapter 7's numbers, tables and checks (oneshot.lab.hopper_numbers), on the committed
Hopper results and on small made-up episodes."""

from dataclasses import replace

import numpy as np
import pytest

from oneshot import published, results_dir
from oneshot.demos import Demonstration
from oneshot.falls import TIME_LIMIT, Ending
from oneshot.lab import anchors, hopper_numbers, reproduce, shipped, study
from oneshot.lab.hopper_numbers import HOPPER, TARGET, Committed


@pytest.fixture(scope="module")
def committed() -> Committed:
    return hopper_numbers.load(results_dir())


@pytest.fixture(scope="module")
def demo() -> Demonstration:
    return Demonstration.load(shipped.demo_path(HOPPER), HOPPER)


def _with_rows(c: Committed, **rows: dict) -> Committed:
    """``c`` with some of its reproduction's rows replaced."""
    results = {**c.results, "environments": {HOPPER: {"methods": {**c.rows, **rows}}}}
    return replace(c, results=results)


def test_the_best_and_the_methods_that_meet_the_target(committed: Committed) -> None:
    rows = committed.rows
    assert hopper_numbers.imitators(committed) == [m for m in rows if m != "trpo"]
    best = hopper_numbers.best(committed)
    assert all(rows[best]["mean"] >= rows[m]["mean"] for m in hopper_numbers.imitators(committed))
    bar = TARGET * committed.expert_mean
    # an imitator just short of the bar does not meet it, one on it does
    short = _with_rows(committed, bc={**rows["bc"], "mean": bar - 0.01},
                       gail={**rows["gail"], "mean": bar})
    assert "bc" not in hopper_numbers.met(short) and "gail" in hopper_numbers.met(short)


def test_every_number_the_chapter_quotes_is_named_once(committed: Committed,
                                                        demo: Demonstration) -> None:
    parts = [hopper_numbers.reproduction_numbers(committed),
             hopper_numbers.expert_numbers(committed),
             hopper_numbers.demo_numbers(committed, demo, 1_000),
             hopper_numbers.study_numbers(committed), hopper_numbers.gail_numbers(committed),
             hopper_numbers.demos_numbers(committed), hopper_numbers.cost_numbers(committed)]
    numbers = hopper_numbers.numbers(committed, demo, 1_000)
    assert len(numbers) == sum(len(part) for part in parts)  # no name given twice
    assert numbers["expert_test"] == committed.expert_mean
    assert numbers["gan_literal_share"] == (committed.rows["gan-literal"]["mean"]
                                            / committed.expert_mean)
    assert numbers["target_return"] == pytest.approx(TARGET * committed.expert_mean)
    assert numbers["first_seed"] == committed.results["training_seeds"][0]
    assert numbers["demo_return"] == demo.total_return
    # the runner-up: the best candidate but the chosen, and never above it
    candidates = {v.name for v in study.candidates("Hopper-v5")}
    assert numbers["study_runner_up_name"] in candidates - {numbers["study_chosen_name"]}
    assert numbers["study_runner_up"] == max(
        row["mean"] for row in committed.study
        if row["name"] in candidates - {numbers["study_chosen_name"]})
    assert numbers["study_runner_up"] <= numbers["study_chosen"]
    # the appendix's costs: every unit of the reproduction, GAIL's seeds among them
    assert numbers["cost_reproduce_units"] == len(committed.unit_seconds)
    assert numbers["cost_gail_minutes_low"] <= numbers["cost_gail_minutes_high"]
    assert numbers["gail_paper_millions"] == published.anchor("GAIL").env_steps / 1e6


def test_the_demonstration_starts_split_at_the_time_limit(committed: Committed) -> None:
    at_limit, falling = hopper_numbers.demo_starts(committed, 1_000)
    episodes = committed.demo_seeds["episodes"]
    assert sorted(at_limit + falling) == sorted(e["seed"] for e in episodes)
    steps = {e["seed"]: e["steps"] for e in episodes}
    assert all(steps[s] == 1_000 for s in at_limit) and all(steps[s] < 1_000 for s in falling)


def test_gail_crossings_are_the_first_logged_step_at_the_target(committed: Committed) -> None:
    bar = TARGET * committed.expert_mean
    curve = [{"steps": 10, "mean_return": None}, {"steps": 20, "mean_return": bar - 1},
             {"steps": 30, "mean_return": bar}, {"steps": 40, "mean_return": bar + 1}]
    never = [{"steps": 10, "mean_return": bar - 1}]
    made = _with_rows(committed, gail={**committed.rows["gail"], "curves": [curve, never]})
    assert hopper_numbers.gail_crossings(made) == [30, None]


def test_the_checks_numbers_on_made_up_rows(committed: Committed) -> None:
    expert = committed.expert_mean
    gail = {**committed.rows["gail"], "seed_means": [expert, 0.8 * expert, TARGET * expert],
            "returns": [[expert, expert], [0.1 * expert, expert], [expert, 0.05 * expert]],
            "ci95": [0.5 * expert, 0.95 * expert]}
    made = _with_rows(committed, gail=gail,
                      trpo={**committed.rows["trpo"], "ci95": [0.96 * expert, expert]})
    assert hopper_numbers.gail_seeds_met(made) == 2  # the third seed is on the bar
    assert hopper_numbers.gail_worst_episode(made) == 0.05 * expert  # not the lowest seed's
    assert hopper_numbers.gail_episode_spreads(made) == [0.0, pytest.approx(0.45 * expert),
                                                         pytest.approx(0.475 * expert)]
    assert not hopper_numbers.intervals_overlap(made, "gail", "trpo")
    touching = _with_rows(made, gail={**gail, "ci95": [0.5 * expert, 0.96 * expert]})
    assert hopper_numbers.intervals_overlap(touching, "gail", "trpo")
    assert hopper_numbers.intervals_overlap(touching, "trpo", "gail")


def test_the_tables_are_the_chapter_s_six(committed: Committed) -> None:
    tables = hopper_numbers.tables(committed)
    assert set(tables) == {"hopper-made-by", "tab-hopper-study", "tab-hopper-table",
                           "tab-hopper-seeds", "tab-hopper-anchors", "hopper-anchor-notes"}
    # one row per method, per study variant, per anchor (header and rule above)
    assert len(tables["tab-hopper-table"].splitlines()) == 2 + len(committed.rows)
    assert len(tables["tab-hopper-study"].splitlines()) == 2 + len(committed.study)
    assert tables["tab-hopper-study"].count("**(chosen)**") == 1
    rows = hopper_numbers.anchor_rows(committed)
    assert rows[:len(published.HOPPER)] == list(published.HOPPER)
    best = reproduce.LABELS[hopper_numbers.best(committed)]
    assert [row.method for row in rows[-2:]] == ["this book: TRPO expert", f"this book: {best}"]
    assert not anchors.not_numbers(tables["tab-hopper-anchors"])


def test_first_stray_is_the_first_step_past_the_threshold() -> None:
    assert hopper_numbers.first_stray(np.array([0.1, 0.5, 1.5, 0.2, 3.0])) == 2
    assert hopper_numbers.first_stray(np.array([0.1, 1.0, 0.9])) == 2  # never: the last
    assert hopper_numbers.first_stray(np.array([0.1, 0.5]), threshold=0.2) == 1


def test_read_falls_measures_each_episode_against_the_demonstration(demo: Demonstration
                                                                     ) -> None:
    # an episode's states include the one after its last step: 30 states, 29 steps
    on_it = demo.observations[:30]
    off_it = demo.observations[:20] + 100.0  # far from every state of the demonstration
    played = {"trpo": [Ending(0, on_it, 30.0, TIME_LIMIT)],
              "gan-literal": [Ending(1, off_it, 2.0, "torso too low")],
              "gan": [Ending(2, on_it[:10], 1.0, "torso too low")]}
    reading = hopper_numbers.read_falls(played, demo)
    assert reading.median_length("trpo") == 29 and reading.median_length("gan") == 9
    assert reading.strays["trpo"].tolist() == [29]  # on the demonstration to the end
    assert reading.strays["gan-literal"].tolist() == [0]
    assert reading.stray_share() == 0.5  # one of the two GANs' episodes strays first
    numbers = reading.numbers()
    assert numbers["falls_gan_literal_median"] == 19.0
    assert numbers["falls_gan_stray_share"] == 0.5
    assert set(numbers) == {f"falls_{m}_{what}" for m in ("trpo", "gan_literal", "gan")
                            for what in ("median", "stray")} | {"falls_gan_stray_share"}
