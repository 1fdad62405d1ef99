"""The commands' work called without the command line (oneshot.lab.runs)."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from oneshot.errors import OneshotError
from oneshot.lab import runs, sweeps
from oneshot.storage.writing import SETTING_ASIDE


@given(st.integers(1, 60), st.integers(0, 70))
def test_seed_groups_split_like_array_split_and_never_leave_one_empty(count, slots):
    seeds = list(range(7, 7 + count))
    groups = runs.seed_groups(seeds, slots)
    assert groups == [g.tolist() for g in np.array_split(seeds, min(count, max(1, slots)))]
    assert [s for group in groups for s in group] == seeds and all(groups)


def test_a_finished_run_is_refused_unless_overwritten(tmp_path):
    outputs = ["policy.pt", "summary.json"]
    assert runs.check_outputs(tmp_path, outputs, overwrite=False) is False
    (tmp_path / "summary.json").write_text("{}")
    with pytest.raises(OneshotError, match="pass --overwrite"):
        runs.check_outputs(tmp_path, outputs, overwrite=False)
    assert runs.check_outputs(tmp_path, outputs, overwrite=True) is True


def test_a_half_set_aside_run_and_an_unreplaceable_output_are_refused(tmp_path):
    (tmp_path / SETTING_ASIDE).mkdir()
    with pytest.raises(OneshotError, match="interrupted --overwrite"):
        runs.check_outputs(tmp_path, ["summary.json"], overwrite=False)
    (tmp_path / SETTING_ASIDE).rmdir()
    (tmp_path / "policy.pt").symlink_to(tmp_path / "elsewhere")
    with pytest.raises(OneshotError, match="symlink"):
        runs.check_outputs(tmp_path, ["policy.pt", "summary.json"], overwrite=True)


def test_imitate_trains_every_seed_and_refuses_another_split(tmp_path, capsys):
    out = tmp_path / "out"
    summary = runs.imitate("CartPole-v1", "bc", None, 3, 3, {"samples": 400}, False, out,
                           False, sweeps.executor("serial"), "test")
    assert summary["seeds"] == [3, 4, 5] and summary["samples"] == 400
    assert sorted(p.name for p in out.glob("policy_seed*.pt")) == [
        "policy_seed3.pt", "policy_seed4.pt", "policy_seed5.pt"]
    assert "3 seed(s) x 400 samples" in capsys.readouterr().out
    (out / "summary.json").unlink()
    (out / "units" / "seeds90-99.json").write_text("{}")  # a group of some other split
    with pytest.raises(OneshotError, match="another split"):
        runs.imitate("CartPole-v1", "bc", None, 3, 3, {"samples": 400}, False, out, False,
                     sweeps.executor("serial"), "test")


def test_execute_refuses_what_is_not_a_notebook_before_running_anything(tmp_path):
    (tmp_path / "a.ipynb").write_text("{}")
    with pytest.raises(OneshotError, match="not a notebook file"):
        runs.execute([tmp_path / "a.ipynb", tmp_path / "b.txt"])
    assert (tmp_path / "a.ipynb").read_text() == "{}"
