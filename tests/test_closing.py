"""The closing chapter's tables and numbers (``oneshot.lab.closing_numbers``) against the
committed results, read here straight from their JSON files, not through the module."""

import json
import shutil
from pathlib import Path

import pytest

from oneshot import paper
from oneshot.lab import closing_numbers as closing
from oneshot.lab import comparisons, hopper_numbers
from oneshot.lab.reporting import SHORT_LABELS

ROOT = Path(__file__).resolve().parents[1]
BOOK = ROOT / "book" / "results"
FILES = {"CartPole-v1": "reproduction", "Pendulum-v1": "reproduction", "Hopper-v5": "hopper"}
TARGETS = {"CartPole-v1": 0.05, "Pendulum-v1": 0.10, "Hopper-v5": 0.10}
"""Chapter 6's targets and chapter 7's 90% bar, as the chapters state them."""


def raw_rows(env_id: str) -> dict[str, dict]:
    record = json.loads((BOOK / FILES[env_id] / "results.json").read_text())
    return record["environments"][env_id]["methods"]


def cells(table: str) -> list[list[str]]:
    """A bare Markdown table's body, row by row, each cell stripped."""
    return [[cell.strip() for cell in line.strip().strip("|").split("|")]
            for line in table.splitlines()[2:]]


def header(table: str) -> list[str]:
    return [cell.strip() for cell in table.splitlines()[0].strip("|").split("|")]


def number(text: str) -> float:
    return float(text.replace(",", ""))


@pytest.fixture(scope="module")
def results() -> dict:
    return closing.load(BOOK)


@pytest.mark.parametrize("env_id", closing.TASKS)
def test_a_task_table_shows_every_method_its_results_hold_in_order(results, env_id):
    held = raw_rows(env_id)
    assert set(held) <= set(closing.METHODS), "a method the tables would not show"
    shown = [row[0] for row in cells(closing.task_table(results, env_id))]
    assert shown == [SHORT_LABELS[m] for m in closing.METHODS if m in held]


@pytest.mark.parametrize("env_id", closing.TASKS)
def test_a_task_tables_numbers_are_the_results_files(results, env_id):
    table = closing.task_table(results, env_id)
    columns = header(table)
    held = raw_rows(env_id)
    expert = held["trpo"]["mean"]
    for method, row in zip([m for m in closing.METHODS if m in held], cells(table),
                           strict=True):
        entry = dict(zip(columns, row, strict=True))
        assert number(entry["mean"]) == round(held[method]["mean"], 1)
        low, high = (number(x) for x in entry["95% interval"].strip("[]").split(", "))
        assert (low, high) == tuple(round(x, 1) for x in held[method]["ci95"])
        assert entry["gap"] == f"{(expert - held[method]['mean']) / abs(expert):.1%}"
        if env_id in paper.TABLE1:
            quoted = {"trpo": "trpo", "gan-literal": "gan", "gan": "gan"}.get(method)
            assert entry["paper"] == ("" if quoted is None
                                      else paper.table1_text(env_id, quoted))
        else:
            assert "paper" not in columns


def test_the_overview_holds_every_imitators_gap_and_marks_the_targets_met(results):
    table = cells(closing.overview_table(results))
    imitators = [m for m in closing.METHODS if m != "trpo"]
    assert [row[0] for row in table] == [SHORT_LABELS[m] for m in imitators]
    assert header(closing.overview_table(results))[1:] == list(closing.TASKS)
    for method, row in zip(imitators, table, strict=True):
        for env_id, cell in zip(closing.TASKS, row[1:], strict=True):
            held = raw_rows(env_id)
            if method not in held:
                assert cell == ""
                continue
            expert = held["trpo"]["mean"]
            gap = (expert - held[method]["mean"]) / abs(expert)
            assert cell == f"{gap:.1%}" + (" ✓" if gap <= TARGETS[env_id] else "")


def test_the_quoted_numbers_are_the_results_files(results):
    numbers = closing.numbers(results)
    for env_id in closing.TASKS:
        held, task = raw_rows(env_id), env_id.split("-")[0].lower()
        for method, row in held.items():
            name = f"{method.replace('-', '_').replace('+', '_')}_{task}"
            assert numbers[name] == row["mean"]
            assert [numbers[f"{name}_ci_low"], numbers[f"{name}_ci_high"]] == row["ci95"]
        assert numbers[f"gail_steps_{task}"] == held["gail"]["env_steps"][0]
    pairs = [(rows["gan"], rows["bc"]) for rows in map(raw_rows, closing.TASKS)]
    pairs += [(rows["gan+mirror"], rows["bc+mirror"])
              for rows in map(raw_rows, closing.TASKS) if "bc+mirror" in rows]
    assert numbers["pairings"] == len(pairs) == 5
    assert numbers["bc_ahead"] == sum(bc["mean"] > gan["mean"] for gan, bc in pairs)
    assert numbers["gan_ahead"] == sum(gan["mean"] > bc["mean"] for gan, bc in pairs)
    assert numbers["met_hopper"] == "GAIL" and numbers["met_pendulum"] == "no method"
    assert "gan_pendulum_share" not in numbers  # no share of a cost


def test_the_overview_marks_a_gap_at_the_target_as_met(results):
    # a row exactly at the target counts, one a hair beyond does not
    record = json.loads(json.dumps({k: v for k, v in results.items() if k != "paper_run"}))
    rows = record["environments"]["Pendulum-v1"]["methods"]
    rows["trpo"]["mean"], rows["bc"]["mean"], rows["gan"]["mean"] = -100.0, -110.0, -110.01
    assert comparisons.meets_target(record, "Pendulum-v1", "bc")
    assert not comparisons.meets_target(record, "Pendulum-v1", "gan")


def test_the_hopper_target_is_chapter_7s(results):
    committed = hopper_numbers.load(BOOK)
    assert [m for m in hopper_numbers.imitators(committed)
            if comparisons.meets_target(results, "Hopper-v5", m)] == hopper_numbers.met(committed)


def test_two_reproductions_scored_on_different_episodes_are_refused(tmp_path):
    for folder in ("reproduction", "hopper"):
        (tmp_path / folder).mkdir()
        shutil.copy(BOOK / folder / "results.json", tmp_path / folder / "results.json")
    hopper = tmp_path / "hopper" / "results.json"
    record = json.loads(hopper.read_text())
    record["evaluation_seeds"]["first"] += 1
    hopper.write_text(json.dumps(record))
    with pytest.raises(ValueError, match="evaluation_seeds"):
        closing.load(tmp_path)


def test_every_table_fits_the_column(results):
    # chapter 6's widest table has 6 columns; a row of more than 70 characters of text
    # would not fit 664 px at the theme's table font
    for name, table in closing.tables(results).items():
        widest = max(len(" ".join(row)) for row in cells(table))
        assert widest <= 70, (name, widest)


def test_the_best_offline_method_names_every_one_tied_at_the_top(results):
    record = json.loads(json.dumps({k: v for k, v in results.items() if k != "paper_run"}))
    rows = record["environments"]["Pendulum-v1"]["methods"]
    for method in closing.OFFLINE:
        rows[method]["mean"] = -500.0
    rows["bc"]["mean"] = rows["gan+mirror"]["mean"] = -150.0
    assert closing.best_offline(record, "Pendulum-v1") == ["gan+mirror", "bc"]
    rows["bc"]["mean"] = -149.0
    assert closing.best_offline(record, "Pendulum-v1") == ["bc"]
