"""The reproduction pipeline and the study: end to end on tiny budgets, resume, refusals."""

import json
import math

import numpy as np
import pytest

from oneshot import reproduce, study
from oneshot.errors import OneshotError
from oneshot.evaluate import return_statistics

TINY = reproduce.Budget(samples=2_000, seeds=2, episodes=3, timing_runs=1,
                        gan_timing_samples=2_000, trpo_timing_steps=2_048, gail_steps=2_048,
                        expert_steps=2_048, quick=True)


def test_the_pipeline_runs_end_to_end_resumes_and_refuses_other_arguments(tmp_path):
    results = reproduce.run(tmp_path, TINY, envs=("CartPole-v1",), command="test")
    assert results == reproduce.load_results(tmp_path / "results.json")
    assert results["schema"] == reproduce.SCHEMA and results["quick"] is True
    assert set(results["provenance"]) >= {"git_commit", "packages", "cpu", "cores",
                                          "torch_threads", "date", "command"}
    methods = results["environments"]["CartPole-v1"]["methods"]
    assert set(methods) == {"trpo", "gan", "bc", "gan+mirror", "bc+mirror", "gail"}
    assert methods["gail"]["env_steps"] == [2_048] * TINY.seeds
    for method, row in methods.items():
        seeds = 1 if method == "trpo" else TINY.seeds
        assert len(row["returns"]) == seeds and len(row["returns"][0]) == TINY.episodes
        assert math.isclose(row["mean"], sum(map(sum, row["returns"])) / (seeds * TINY.episodes))
        assert row["ci95"][0] <= row["mean"] <= row["ci95"][1]
    assert methods["trpo"]["mean"] == 500.0  # the shipped expert
    timing = results["environments"]["CartPole-v1"]["timing"]
    assert timing["gan"]["runs"][0]["measured_iterations"] == TINY.gan_timing_samples
    assert timing["trpo"]["extrapolated"] is True
    table1 = (tmp_path / "table1.md").read_text()
    assert "(quick)" in table1 and f"| CartPole-v1 | {reproduce.LABELS['gan']} |" in table1
    assert (tmp_path / "table2.csv").read_text().count("\n") == 3  # header and two methods
    policy = reproduce.load_policy(tmp_path, "CartPole-v1", "gail", 1)
    assert policy(np.zeros((1, 4), np.float32)).shape == (1,)

    # a unit whose record is gone is done again, and only that one
    units = tmp_path / "units"
    stamps = {path.name: path.stat().st_mtime_ns for path in units.iterdir()}
    assert len(stamps) == 9  # the expert, four imitators, two GAIL seeds, two timings
    (units / "CartPole-v1-bc.json").unlink()
    assert reproduce.run(tmp_path, TINY, envs=("CartPole-v1",), command="test")[
        "environments"]["CartPole-v1"]["methods"]["bc"]["returns"] == methods["bc"]["returns"]
    after = {path.name: path.stat().st_mtime_ns for path in units.iterdir()}
    assert [name for name in stamps if after[name] != stamps[name]] == ["CartPole-v1-bc.json"]
    assert not list(tmp_path.rglob("*.tmp"))  # no half-written file left

    with pytest.raises(OneshotError, match="other arguments"):
        reproduce.run(tmp_path, TINY, envs=("CartPole-v1", "Pendulum-v1"))
    with pytest.raises(OneshotError, match="other arguments"):
        reproduce.run(tmp_path, reproduce.QUICK, envs=("CartPole-v1",))


def test_results_are_validated_before_use(tmp_path):
    path = tmp_path / "results.json"
    path.write_text(json.dumps({"schema": "something-else"}))
    with pytest.raises(OneshotError, match="not a"):
        reproduce.load_results(path)
    path.write_text(json.dumps({"schema": reproduce.SCHEMA, "environments": {
        "CartPole-v1": {"methods": {"trpo": {"mean": 1.0}, "gan": {"mean": float("nan")}}}}}))
    with pytest.raises(OneshotError, match="finite result for gan"):
        reproduce.load_results(path)
    path.write_text("{truncated")
    with pytest.raises(OneshotError, match="unreadable"):
        reproduce.load_results(path)


def test_the_bootstrap_interval_covers_the_mean_and_widens_with_spread():
    tight = return_statistics([[10.0, 10.5, 9.5]] * 3)
    loose = return_statistics([[0.0, 20.0, 10.0], [5.0, 15.0, 10.0], [10, 10, 10]])
    assert tight["ci95"][0] <= 10.0 <= tight["ci95"][1]
    assert loose["ci95"][1] - loose["ci95"][0] > tight["ci95"][1] - tight["ci95"][0]
    assert loose["std_seeds"] == 0.0 and loose["std_episodes"] > 0


def test_the_study_resumes_and_refuses_a_changed_variant(tmp_path, monkeypatch):
    tiny = study.Variant("tiny", changes={"samples": 2_000})
    budget = study.StudyBudget(seeds=2, episodes=3, samples_divisor=1)
    monkeypatch.setitem(study.VARIANTS, "CartPole-v1", [tiny])
    rows = study.run_study(tmp_path, ["CartPole-v1"], budget=budget)
    row = rows["CartPole-v1"][0]
    assert row["settings"]["samples"] == 2_000 and len(row["seed_means"]) == 2
    assert len(row["returns"][0]) == 3
    assert study.run_study(tmp_path, ["CartPole-v1"], budget=budget) == rows
    assert study.read_row(tmp_path / "CartPole-v1" / "tiny.json") == row
    monkeypatch.setitem(study.VARIANTS, "CartPole-v1",
                        [study.Variant("tiny", changes={"samples": 3_000})])
    with pytest.raises(OneshotError, match=r"other settings \(config, settings\)"):
        study.run_study(tmp_path, ["CartPole-v1"], budget=budget)
