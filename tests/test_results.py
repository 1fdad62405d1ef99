"""The committed results say where they came from, and no table reports what chose it.

Every file under ``book/results`` was made by the current code through
``oneshot.lab.sweeps`` (or a bench), so each records its commit, machine and
command, and each evaluation records the episodes it was scored on.  The study
chose on the validation episodes from training seeds 0..4; the reproduction
reports on the test episodes from other seeds; and the GAN's defaults are the
study's choice.
"""

import json
from pathlib import Path

import pytest

from oneshot import gan
from oneshot.evaluate import TEST_SEED, VALIDATION_SEED
from oneshot.lab import bench, reproduce, study

RESULTS = Path(__file__).resolve().parent.parent / "book" / "results"
PROVENANCE = {"git_commit", "git_dirty", "packages", "cpu", "cores", "torch_threads", "date",
              "command"}
REPRODUCTIONS = ["reproduction", "hopper"]
"""The committed runs of ``reproduce``: the paper's tasks (chapters 5, 6) and Hopper (chapter 7)."""
UNITS = sorted([*(RESULTS / "study").rglob("*.json"),
                *(unit for name in REPRODUCTIONS
                  for unit in (RESULTS / name / "units").glob("*.json"))])


@pytest.mark.parametrize("path", UNITS, ids=lambda path: str(path.relative_to(RESULTS)))
def test_every_unit_records_its_provenance_and_its_episodes(path):
    record = json.loads(path.read_text())
    made = record["unit"]["provenance"]
    assert set(made) >= PROVENANCE
    assert len(made["git_commit"]) == 40 and made["git_dirty"] is False
    if record.get("returns"):
        seeds = record["evaluation_seeds"]
        assert seeds["first"] in (TEST_SEED, VALIDATION_SEED)
        assert seeds["count"] == len(record["returns"] if isinstance(record["returns"][0], float)
                                     else record["returns"][0])


@pytest.mark.parametrize("path", sorted((RESULTS / "bench").glob("*.json")),
                         ids=lambda path: path.name)
def test_every_bench_report_records_its_provenance(path):
    report = json.loads(path.read_text())
    assert set(report["provenance"]) >= PROVENANCE
    if report["benchmark"] == "trpo-reference":  # times two trainers, scores no policy
        assert "evaluation_seeds" not in report and report["runs"]
    else:
        assert report["evaluation_seeds"] == bench.EVALUATION_SEEDS


@pytest.mark.parametrize("env_id", list(study.VARIANTS))
def test_the_study_chose_on_validation_and_the_defaults_are_its_choice(env_id):
    rows = study.load_study(RESULTS / "study")[env_id]
    assert all(row["evaluation_seeds"]["first"] == VALIDATION_SEED for row in rows)
    assert gan.CHOSEN[env_id] == study.chosen_variant(rows, env_id).changes


@pytest.mark.parametrize("name", REPRODUCTIONS)
def test_the_reproduction_reports_on_test_episodes_from_seeds_the_study_never_used(name):
    folder = RESULTS / name
    results = reproduce.load_results(folder / "results.json")
    assert results["quick"] is False
    assert results["evaluation_seeds"]["first"] == TEST_SEED
    study_seeds = {seed for path in (RESULTS / "study").rglob("*.json")
                   for seed in range(json.loads(path.read_text())["seeds"])}
    assert study_seeds and not study_seeds & set(results["training_seeds"])
    units = sorted((folder / "units").glob("*.json"))
    assert sum(entry["units"] for entry in results["made_by"]) == len(units)
    assert results == reproduce.summarise(folder, reproduce.FULL,
                                          tuple(results["environments"]))  # no restamping


@pytest.mark.parametrize("env_id", reproduce.ENVIRONMENTS)  # beyond them, no budget curve
def test_the_budget_curve_reaches_ten_to_the_eighth(env_id):
    rows = {row["name"]: row for row in study.load_study(RESULTS / "study", "ablations")[env_id]}
    assert rows["budget 10^8"]["settings"]["samples"] == 100_000_000
    assert len(rows["budget 10^8"]["seed_means"]) == 5


@pytest.mark.parametrize("name", REPRODUCTIONS)
def test_every_committed_reproduction_unit_matches_the_unit_the_code_makes_now(name):
    # a resumed `reproduce` skips a unit only when its key matches; a setting added to a
    # trainer must leave the keys of the records made before it alone
    # (oneshot.trpo.ADDED_SETTINGS), or every such unit would be refused
    folder = RESULTS / name
    results = reproduce.load_results(folder / "results.json")
    units = [unit for env_id in results["environments"]
             for unit in (*reproduce.training_units(folder, env_id, reproduce.FULL, False),
                          *reproduce.timing_units(folder, env_id, reproduce.FULL, False))]
    assert len(units) == len(list((folder / "units").glob("*.json")))
    for unit in units:
        record = json.loads((folder / f"{unit.name}.json").read_text())
        assert record["unit"]["key"] == unit.key, unit.name


@pytest.mark.parametrize("part", list(study.PARTS))
def test_every_committed_study_unit_matches_the_unit_the_code_makes_now(part):
    for env_id in study.VARIANTS:
        for variant in study.PARTS[part](env_id):
            unit = study.variant_unit(env_id, variant)
            record = json.loads((RESULTS / "study" / f"{unit.name}.json").read_text())
            assert record["unit"]["key"] == unit.key, unit.name
