"""Where the shipped artefacts and the book's committed results are found."""

import pytest

from oneshot import results_dir
from oneshot.errors import OneshotError
from oneshot.lab import shipped


def test_the_results_are_found_from_the_checkout_and_from_a_chapters_folder(monkeypatch,
                                                                              tmp_path):
    monkeypatch.delenv(shipped.RESULTS_VARIABLE, raising=False)
    found = results_dir()
    assert (found / "reproduction" / "results.json").is_file()
    monkeypatch.chdir(found.parent)  # as a chapter runs, in book/
    assert results_dir() == found.parent / "results"


def test_the_results_folder_can_be_named(monkeypatch, tmp_path):
    (tmp_path / "reproduction").mkdir()
    (tmp_path / "reproduction" / "results.json").write_text("{}")
    monkeypatch.setenv(shipped.RESULTS_VARIABLE, str(tmp_path))
    assert results_dir() == tmp_path


def test_a_named_folder_without_results_is_a_clear_error(monkeypatch, tmp_path):
    monkeypatch.setenv(shipped.RESULTS_VARIABLE, str(tmp_path))
    with pytest.raises(OneshotError, match=r"holds no reproduction/results\.json"):
        results_dir()


def test_no_results_anywhere_is_a_clear_error(monkeypatch, tmp_path):
    monkeypatch.delenv(shipped.RESULTS_VARIABLE, raising=False)
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(shipped, "__file__", str(tmp_path / "site-packages" / "oneshot" / "x.py"))
    with pytest.raises(OneshotError, match="results were not found"):
        results_dir()


@pytest.mark.parametrize("env_id", ["Acrobot-v1", "MountainCar-v0"])
def test_an_environment_with_nothing_shipped_is_a_clear_error(env_id):
    with pytest.raises(OneshotError, match=f"no shipped expert for {env_id}"):
        shipped.expert_dir(env_id)
