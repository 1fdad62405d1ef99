"""The reproduction pipeline and the study: end to end on tiny budgets, resume, refusals."""

import json
import math

import pytest

from oneshot import gan, reproduce, study
from oneshot.errors import OneshotError
from oneshot.evaluate import return_statistics

TINY = reproduce.Budget(samples=2_000, seeds=2, episodes=3, timing_runs=1,
                        gan_timing_samples=2_000, trpo_timing_steps=2_048, gail_steps=2_048,
                        expert_steps=2_048, quick=True)


def test_the_pipeline_runs_end_to_end_and_writes_the_documented_schema(tmp_path):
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
    assert "(quick)" in table1 and "CartPole-v1 | gan" in table1
    assert (tmp_path / "table2.csv").read_text().count("\n") == 3  # header and two methods


def test_an_interrupted_run_resumes_without_redoing_finished_units(tmp_path, monkeypatch):
    calls = []
    real_train = gan.train

    def train_then_interrupt(*args, **kwargs):
        calls.append("gan")
        if len(calls) == 1:
            raise KeyboardInterrupt  # the first GAN training is cut off
        return real_train(*args, **kwargs)

    monkeypatch.setattr(gan, "train", train_then_interrupt)
    with pytest.raises(KeyboardInterrupt):
        reproduce.run(tmp_path, TINY, envs=("CartPole-v1",))
    finished = sorted(p.name for p in (tmp_path / "units").glob("*.json"))
    assert finished == ["CartPole-v1-trpo-eval-seed0.json"]
    stamp = (tmp_path / "units" / finished[0]).stat().st_mtime_ns
    assert not list((tmp_path / "units").glob(".*.tmp"))  # no half-written unit left

    reproduce.run(tmp_path, TINY, envs=("CartPole-v1",))
    assert (tmp_path / "units" / finished[0]).stat().st_mtime_ns == stamp
    calls.clear()
    reproduce.run(tmp_path, TINY, envs=("CartPole-v1",))
    assert calls == []  # a finished run does nothing again


def test_changed_arguments_are_refused(tmp_path):
    reproduce.run(tmp_path, TINY, envs=("CartPole-v1",))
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
    monkeypatch.setitem(study.VARIANTS, "CartPole-v1", [tiny])
    rows = study.run_study(tmp_path, ["CartPole-v1"], seeds=2)
    row = rows["CartPole-v1"][0]
    assert row["settings"]["samples"] == 2_000 and len(row["seed_means"]) == 2
    assert study.run_study(tmp_path, ["CartPole-v1"], seeds=2) == rows
    monkeypatch.setitem(study.VARIANTS, "CartPole-v1",
                        [study.Variant("tiny", changes={"samples": 3_000})])
    with pytest.raises(OneshotError, match="other settings"):
        study.run_study(tmp_path, ["CartPole-v1"], seeds=2)
