"""MuJoCo's Hopper-v5 through the package's generic path (chapter 7).

The shipped expert's committed figures are checked as committed; what runs here
live (a few test episodes, tiny trainings) is checked by bands that hold on any CPU.
"""

import json
import math
from dataclasses import replace

import numpy as np
import pytest

from oneshot import trpo
from oneshot.demos import Demonstration
from oneshot.evaluate import TEST_SEED, VALIDATION_SEED, evaluate
from oneshot.lab import cli, reproduce, shipped

HOPPER = "Hopper-v5"
EXPERT_TARGET = 3_500.0  # the bar; rl-baselines3-zoo's TRPO reaches 3,673 on Hopper-v3


def test_the_shipped_expert_reaches_the_target_on_the_test_episodes():
    folder = shipped.expert_dir(HOPPER)
    summary = json.loads((folder / "summary.json").read_text())
    assert summary["evaluation_seeds"] == {"first": TEST_SEED, "count": 100}
    assert summary["eval_mean"] >= EXPERT_TARGET
    assert summary["steps"] <= 2_000_000 + 2 * 1024  # the budget, rounded up to whole batches
    made = summary["provenance"]
    assert made["git_commit"] and made["cpu"] and made["shipped_by"]["command"]
    # chosen on the validation episodes among the candidates, never on the test ones
    search = json.loads((shipped.DATA.parent.parent / "book" / "results" / "experts"
                         / f"{HOPPER}-search.json").read_text())
    assert search["validation_seed"] == VALIDATION_SEED
    best = max(search["candidates"], key=lambda c: c["val_mean"])
    assert summary["chosen_on_validation"] == best == search["chosen"]
    # the tuned settings are the chosen candidate's, so `oneshot expert` makes it again
    expert = trpo.load_expert(folder / "expert.pt", HOPPER)
    config = trpo.default_config(HOPPER, seed=summary["seed"])
    assert expert.provenance["command"].startswith("python book/results/experts/candidate.py")
    assert config == trpo.TRPOConfig(**{**vars(config), **best["overrides"]})
    curve = json.loads((folder / "curve.json").read_text())
    assert curve[-1]["steps"] == summary["steps"]


def test_the_shipped_expert_hops_live_and_its_demonstration_is_one_of_its_episodes():
    expert = trpo.load_expert(shipped.expert_dir(HOPPER) / "expert.pt", HOPPER)
    live = evaluate(HOPPER, expert, episodes=3, seed=TEST_SEED)
    # physics on another CPU rounds differently and the episodes drift apart, but an
    # expert this far above the bar stays well above a fall (a fallen hopper earns < 1,000)
    assert live.mean >= 0.7 * EXPERT_TARGET
    demo = Demonstration.load(shipped.demo_path(HOPPER), HOPPER)
    assert len(demo) == 1_000 and demo.observations.shape == (1_000, 11)
    assert demo.actions.shape == (1_000, 3) and np.abs(demo.actions).max() <= 1.0
    assert demo.provenance["expert"]["git_commit"]
    assert demo.total_return >= 0.7 * EXPERT_TARGET


@pytest.mark.slow
def test_every_command_accepts_hopper(tmp_path, capsys):
    demo = tmp_path / "demo.npz"
    steps = ["expert", "--env", HOPPER, "--seed", "0", "--steps", "2048",
             "--out", str(tmp_path / "expert")]
    assert cli.main(steps) == 0
    assert cli.main(["demo", "--env", HOPPER, "--seed", "7", "--out", str(demo),
                     "--export-minari", str(tmp_path / "minari")]) == 0
    for method in ("gan", "bc"):
        assert cli.main(["imitate", "--env", HOPPER, "--demo", f"minari:{tmp_path / 'minari'}",
                         "--method", method, "--samples", "2000", "--seed", "0",
                         "--out", str(tmp_path / method)]) == 0
    assert cli.main(["gail", "--env", HOPPER, "--demo", str(demo), "--steps", "2048",
                     "--seed", "0", "--out", str(tmp_path / "gail")]) == 0
    assert cli.main(["evaluate", "--env", HOPPER, "--policy",
                     str(tmp_path / "bc" / "policy_seed0.pt"), "--episodes", "2"]) == 0
    # Hopper has no mirror image: refused in one line, not a traceback
    assert cli.main(["imitate", "--env", HOPPER, "--mirror", "--seed", "0",
                     "--out", str(tmp_path / "m")]) == 2
    assert "no built-in symmetry for Hopper-v5" in capsys.readouterr().err


TINY = replace(reproduce.QUICK, samples=2_000, seeds=1, episodes=2, gail_steps=2_048)


@pytest.mark.slow
def test_reproduce_runs_hoppers_rows_without_mirror_or_timing(tmp_path):
    results = reproduce.run(tmp_path, TINY, envs=(HOPPER,), command="test")
    entry = results["environments"][HOPPER]
    assert tuple(entry["methods"]) == ("trpo", "gan-literal", "gan", "bc", "gail")
    assert entry["timing"] == {} and "optimal" not in entry
    assert results == reproduce.load_results(tmp_path / "results.json")
    for row in entry["methods"].values():
        assert math.isfinite(row["mean"]) and len(row["returns"][0]) == TINY.episodes
    assert not list((tmp_path / "units").glob("*timing*"))
    # a protocol it does not know is refused
    results["environments"]["Walker2d-v5"] = entry
    (tmp_path / "results.json").write_text(json.dumps(results))
    with pytest.raises(Exception, match="no protocol covers"):
        reproduce.load_results(tmp_path / "results.json")


def test_the_committed_hopper_table_has_every_row_at_the_full_protocol():
    # chapter 7 reads this file; book/results/hopper/units holds what it summarises
    from oneshot import gail, results_dir

    results = reproduce.load_results(results_dir() / "hopper" / "results.json")
    assert list(results["environments"]) == [HOPPER] and not results["quick"]
    assert results["evaluation_seeds"] == {"first": TEST_SEED, "count": 100}
    rows = results["environments"][HOPPER]["methods"]
    assert tuple(rows) == reproduce.table_methods(HOPPER)
    for method, row in rows.items():
        seeds = 1 if method == "trpo" else 5
        assert np.shape(row["returns"]) == (seeds, 100), method
    # the shipped expert on the same test episodes; MuJoCo's contacts amplify the CPU's
    # rounding (3,585.3 on the Intel that shipped it, 3,598.4 on an AMD), and the
    # reproduction need not run where the expert was shipped
    assert rows["trpo"]["mean"] == pytest.approx(
        json.loads((shipped.expert_dir(HOPPER) / "summary.json").read_text())["eval_mean"],
        rel=0.02)
    # whole TRPO batches of 2 x 1,024 steps, up to the budget
    assert all(gail.BUDGETS[HOPPER] <= steps < gail.BUDGETS[HOPPER] + 2_048
               for steps in rows["gail"]["env_steps"])
