"""Chapter 4's study numbers: the committed study's rows, read as the text quotes them."""

import numpy as np
import pytest

from oneshot import paper, results_dir
from oneshot.lab import study
from oneshot.lab.study_numbers import (
    VARIANT_KEYS,
    environment_numbers,
    paper_study,
    study_numbers,
    study_tables,
)


@pytest.fixture(scope="module")
def results():
    return paper_study(results_dir() / "study")


def test_the_paper_study_holds_the_two_tasks_in_study_order(results):
    assert list(results) == ["CartPole-v1", "Pendulum-v1"]
    assert [row["name"] for row in results["Pendulum-v1"]] == \
        [variant.name for variant in study.VARIANTS["Pendulum-v1"]]


def test_every_variant_key_names_a_variant_of_the_study():
    names = {variant.name for variants in study.VARIANTS.values() for variant in variants}
    assert set(VARIANT_KEYS.values()) <= names


def test_an_environments_numbers_are_read_from_its_rows(results):
    rows = results["Pendulum-v1"]
    numbers = environment_numbers(rows, "Pendulum-v1")
    named = {row["name"]: row for row in rows}
    full = [row for row in rows if row["method"] == "gan" and not row["mirrored"]
            and row["name"] != "budget 10^6"]
    assert {row["name"] for row in full} >= {"base", "m = 100, 4 windows per update",
                                             "demonstration from reset(seed=0)"}
    best = max(full, key=lambda row: row["mean"])
    assert numbers["best"] == best["mean"] and numbers["best_name"] == best["name"]
    assert numbers["worst"] == min(row["mean"] for row in full)
    assert numbers["others_worst"] == min(row["mean"] for row in full if row["name"] != "base")
    assert numbers["best_over_base"] == best["mean"] - named["base"]["mean"]
    second = max((row for row in full if row is not best), key=lambda row: row["mean"])
    assert numbers["second_name"] == second["name"]
    assert numbers["best_over_second"] == best["mean"] - second["mean"] >= 0
    assert numbers["fit_high"] == max(np.mean(row["demo_fit"]) for row in full)
    assert numbers["start0"] == named["demonstration from reset(seed=0)"]["mean"]
    assert numbers["base_low"] == min(named["base"]["seed_means"])
    assert numbers["bc_seeds"] == len(named["behavioural cloning"]["seed_means"])
    assert numbers["bc_faster"] == pytest.approx(
        named["base"]["train_seconds"] / named["behavioural cloning"]["train_seconds"])
    assert numbers["chosen_name"] == study.chosen_variant(rows, "Pendulum-v1").name


def test_the_quoted_numbers_are_prefixed_per_environment_and_name_the_pick(results):
    numbers = study_numbers(results)
    cartpole = environment_numbers(results["CartPole-v1"], "CartPole-v1")
    assert all(numbers[f"study_cp_{key}"] == value for key, value in cartpole.items())
    chosen = study.chosen_variant(results["CartPole-v1"], "CartPole-v1")
    assert numbers["chosen_cartpole"] == f"the {chosen.name}"
    assert numbers["paper_pendulum"] == paper.table1_text("Pendulum-v1")
    hours = sum(row["unit"]["seconds"] for rows in results.values() for row in rows) / 3600
    assert numbers["study_hours"] == pytest.approx(hours)


def test_each_study_table_has_a_row_per_variant(results):
    tables = study_tables(results)
    assert list(tables) == ["tab-gan-study-cartpole", "tab-gan-study-pendulum"]
    lines = tables["tab-gan-study-cartpole"].splitlines()
    assert len(lines) == 2 + len(results["CartPole-v1"])
    assert lines[2].startswith("| base | ") and lines[2].endswith(" |")
