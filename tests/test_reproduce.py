"""The reproduction pipeline and the study: end to end on tiny budgets, resume, refusals."""

import json
import math
import shutil

import numpy as np
import pytest

from oneshot.errors import OneshotError
from oneshot.evaluate import TEST_SEED, VALIDATION_SEED, return_statistics
from oneshot.lab import methods, reproduce, shipped, study
from oneshot.lab.sweeps import Worker, read_record

TINY = reproduce.Budget(samples=2_000, seeds=2, episodes=3, timing_runs=1,
                        gan_timing_samples=2_000, trpo_timing_steps=2_048, gail_steps=2_048,
                        expert_steps=2_048, optimal_grid=(21, 21, 5), quick=True)


@pytest.mark.slow
def test_the_pipeline_runs_end_to_end_resumes_and_refuses_other_arguments(tmp_path):
    results = reproduce.run(tmp_path, TINY, envs=("CartPole-v1",), command="test")
    assert results == reproduce.load_results(tmp_path / "results.json")
    assert results["schema"] == reproduce.SCHEMA and results["quick"] is True
    # reported on the test episodes, from training seeds the study never uses
    assert results["evaluation_seeds"] == {"first": TEST_SEED, "count": TINY.episodes}
    assert results["training_seeds"] == [1_000, 1_001]
    assert not set(results["training_seeds"]) & set(range(study.FULL_BUDGET.seeds))
    # every unit says where it came from; the summary lists them and stamps nothing itself
    units = tmp_path / "units"
    for path in units.glob("*.json"):
        made = json.loads(path.read_text())["unit"]["provenance"]
        assert set(made) >= {"git_commit", "git_dirty", "packages", "cpu", "cores",
                             "torch_threads", "date", "command"}
        assert made["command"] == "test"
    assert sum(entry["units"] for entry in results["made_by"]) == 10
    assert "provenance" not in results
    methods = results["environments"]["CartPole-v1"]["methods"]
    assert set(methods) == {"trpo", "gan-literal", "gan", "bc", "gan+mirror", "bc+mirror",
                            "gail"}
    literal = json.loads((units / "CartPole-v1-gan-literal.json").read_text())
    assert literal["config"]["generator_loss"] == "saturating"
    assert literal["config"]["discrete_input"] == "softmax"
    assert literal["evaluation_seeds"] == results["evaluation_seeds"]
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
    policy = reproduce.load_policy(tmp_path, "CartPole-v1", "gail", 1_001)
    assert policy(np.zeros((1, 4), np.float32)).shape == (1,)

    # a unit whose record is gone is done again, and only that one
    stamps = {path.name: path.stat().st_mtime_ns for path in units.iterdir()}
    assert len(stamps) == 10  # the expert, five imitators, two GAIL seeds, two timings
    (units / "CartPole-v1-bc.json").unlink()
    again = reproduce.run(tmp_path, TINY, envs=("CartPole-v1",), command="again")
    assert again["environments"]["CartPole-v1"]["methods"]["bc"]["returns"] == \
        methods["bc"]["returns"]
    after = {path.name: path.stat().st_mtime_ns for path in units.iterdir()}
    assert [name for name in stamps if after[name] != stamps[name]] == ["CartPole-v1-bc.json"]
    # summarising again restamps no unit: only the one run again says "again"
    commands = {path.name: json.loads(path.read_text())["unit"]["provenance"]["command"]
                for path in units.glob("*.json")}
    assert [name for name, command in commands.items() if command == "again"] == \
        ["CartPole-v1-bc.json"]
    assert not list(tmp_path.rglob("*.tmp"))  # no half-written file left

    with pytest.raises(OneshotError, match="other arguments"):
        reproduce.run(tmp_path, TINY, envs=("CartPole-v1", "Pendulum-v1"))
    with pytest.raises(OneshotError, match="other arguments"):
        reproduce.run(tmp_path, reproduce.QUICK, envs=("CartPole-v1",))


@pytest.mark.parametrize("retrained", [False, True])
def test_the_summary_reads_the_units_the_run_makes_under_the_names_they_are_made_with(
        tmp_path, monkeypatch, retrained):
    made = reproduce._unit
    monkeypatch.setattr(reproduce, "_unit", lambda name: made(f"renamed/{name}"))
    env_id = "Pendulum-v1"  # every kind of row: expert, imitators, GAIL, reference, timing
    units = []
    if retrained:
        (tmp_path / "demos").mkdir()
        shutil.copy(shipped.demo_path(env_id), tmp_path / "demos" / f"{env_id}.npz")
        units.append(reproduce.expert_unit(env_id, TINY))
    units += [*reproduce.training_units(tmp_path, env_id, TINY, retrained),
              *reproduce.timing_units(tmp_path, env_id, TINY, retrained)]
    for value, unit in enumerate(units):  # each unit's returns are its own number
        imitator = unit.task is methods.imitation_task
        shape = (TINY.seeds, TINY.episodes) if imitator else (TINY.episodes,)
        record = {"returns": np.full(shape, float(value)).tolist(), "seconds": 60.0,
                  "steps": 1, "curve": [], "samples": 1, "minutes_for_table2": float(value),
                  "extrapolated": True, "iterations_per_second": 1.0, "measured_iterations": 1,
                  "unit": {"name": unit.name}}
        unit.record_path(tmp_path).parent.mkdir(parents=True, exist_ok=True)
        unit.record_path(tmp_path).write_text(json.dumps(record))
    value = {unit.name.removeprefix(made(f"renamed/{env_id}-")): float(k)
             for k, unit in enumerate(units)}
    results = reproduce.summarise(tmp_path, TINY, (env_id,), retrained)
    assert sum(maker["units"] for maker in results["made_by"]) == len(units)
    entry = results["environments"][env_id]
    assert {row: entry["methods"][row]["mean"] for row in entry["methods"]} == {
        **{row: value[row] for row in reproduce.table_methods(env_id) if row != "gail"},
        "gail": np.mean([value[f"gail-seed{seed}"] for seed in reproduce.training_seeds(TINY)])}
    assert entry["optimal"]["mean"] == value["optimal"]
    assert {method: timing["minutes_mean"] for method, timing in entry["timing"].items()} == {
        method: value[f"{method}-timing-run0"] for method in ("trpo", "gan")}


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
    rows = study.run_study(tmp_path, ["CartPole-v1"], budget=budget, command="study")
    row = rows["CartPole-v1"][0]
    assert row["settings"]["samples"] == 2_000 and len(row["seed_means"]) == 2
    assert len(row["returns"][0]) == 3
    assert row["evaluation_seeds"] == {"first": VALIDATION_SEED, "count": 3}  # choices: validation
    assert row["unit"]["provenance"]["command"] == "study"
    assert study.run_study(tmp_path, ["CartPole-v1"], budget=budget) == rows
    assert read_record(tmp_path / "CartPole-v1" / "tiny.json", returns=list) == row
    monkeypatch.setitem(study.VARIANTS, "CartPole-v1",
                        [study.Variant("tiny", changes={"samples": 3_000})])
    with pytest.raises(OneshotError, match=r"other settings \(config, settings\)"):
        study.run_study(tmp_path, ["CartPole-v1"], budget=budget)


def test_the_chosen_variant_is_the_best_on_the_validation_episodes_and_only_those():
    validation = {"first": VALIDATION_SEED, "count": 100}
    rows = [{"name": v.name, "mean": float(i), "evaluation_seeds": validation}
            for i, v in enumerate(study.candidates("CartPole-v1"))]
    rows.append({"name": study.BC_BASE.name, "mean": 1e9, "evaluation_seeds": validation})
    best = study.chosen_variant(rows, "CartPole-v1")
    assert best == study.candidates("CartPole-v1")[-1]  # BC's higher score is no candidate
    assert all(v.method == "gan" and not v.mirrored and "samples" not in v.changes
               for v in study.candidates("CartPole-v1"))
    rows[0]["evaluation_seeds"] = {"first": TEST_SEED, "count": 100}
    with pytest.raises(OneshotError, match="not scored on the validation"):
        study.chosen_variant(rows, "CartPole-v1")
    with pytest.raises(OneshotError, match="lacks the variant"):
        study.chosen_variant(rows[1:], "CartPole-v1")


def test_test_and_validation_episodes_never_meet():
    from oneshot.evaluate import MAX_EPISODES
    assert TEST_SEED + MAX_EPISODES <= VALIDATION_SEED


def test_pendulum_adds_its_dynamic_programming_reference_on_the_test_episodes(tmp_path):
    units = {unit.name: unit for unit in
             reproduce.training_units(tmp_path, "Pendulum-v1", TINY, retrained=False)}
    reference = units["units/Pendulum-v1-optimal"]
    assert reference.settings["evaluation_seeds"] == {"first": TEST_SEED, "count": TINY.episodes}
    record = reference.task(reference.settings, {}, Worker(tmp_path, 1, False))
    assert len(record["returns"]) == TINY.episodes and record["mean"] > -400
