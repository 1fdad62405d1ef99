import json
import zipfile

import numpy as np
import pytest

from oneshot.demos import Demonstration, play_episode, record_demonstration
from oneshot.envs import make_env
from oneshot.errors import OneshotError
from oneshot.policies import RandomPolicy
from tests.conftest import lean_policy


def test_recording_is_deterministic_for_a_seed(cartpole_demo):
    again = record_demonstration("CartPole-v1", lean_policy, seed=0)
    np.testing.assert_array_equal(again.observations, cartpole_demo.observations)
    np.testing.assert_array_equal(again.actions, cartpole_demo.actions)
    other = record_demonstration("CartPole-v1", lean_policy, seed=1)
    assert not np.array_equal(other.observations[0], cartpole_demo.observations[0])


@pytest.mark.parametrize(("env_id", "action", "terminated"),
                         [("CartPole-v1", 0, True), ("Pendulum-v1", [0.0], False)])
def test_the_end_of_an_episode_is_handed_on_with_its_last_state(env_id, action, terminated):
    env, ends = make_env(env_id), []

    def at_end(last, was_terminated):
        ends.append((last, was_terminated, np.array(env.unwrapped.state)))

    steps = list(play_episode(env, lambda obs: np.array([action]), 3, at_end=at_end))
    by_hand, _ = env.reset(seed=3)  # the same episode, stepped here
    for state, _, _, _ in steps:
        np.testing.assert_array_equal(state, by_hand)
        by_hand, _, ended, _, _ = env.step(action)
    ((last, was_terminated, state_then),) = ends
    np.testing.assert_array_equal(last, by_hand)
    np.testing.assert_array_equal(state_then, env.unwrapped.state)  # env was still in s_T
    assert was_terminated is ended is terminated
    assert len(steps) < 50 if terminated else len(steps) == 200  # the pole falls; the limit


def test_recorded_arrays_have_the_documented_shapes(cartpole_demo, pendulum_demo):
    length = len(cartpole_demo)
    assert cartpole_demo.observations.shape == (length, 4)
    assert cartpole_demo.actions.shape == (length,) and cartpole_demo.actions.dtype == np.int64
    assert cartpole_demo.total_return == length  # CartPole pays 1 per step
    assert pendulum_demo.observations.shape == (200, 3)
    assert pendulum_demo.actions.shape == (200, 1) and pendulum_demo.actions.dtype == np.float32
    assert pendulum_demo.provenance["policy"] == "random"


def test_save_and_load_round_trip(tmp_path, pendulum_demo):
    path = tmp_path / "demo.npz"
    pendulum_demo.save(path)
    loaded = Demonstration.load(path, env_id="Pendulum-v1")
    for name in ("observations", "actions", "rewards"):
        np.testing.assert_array_equal(getattr(loaded, name), getattr(pendulum_demo, name))
    assert (loaded.env_id, loaded.seed, loaded.provenance) == (
        "Pendulum-v1", 0, pendulum_demo.provenance)
    assert not list(tmp_path.glob(".*tmp")), "atomic save left a temporary file"


def _write(path, **arrays):
    np.savez(path, **arrays)
    return path


def _arrays(demo):
    return {
        "format_version": np.int64(1),
        "env_id": np.str_(demo.env_id),
        "seed": np.int64(demo.seed),
        "observations": demo.observations,
        "actions": demo.actions,
        "rewards": demo.rewards,
        "provenance": np.str_(json.dumps(demo.provenance)),
    }


def test_loading_a_missing_file(tmp_path):
    with pytest.raises(OneshotError, match="does not exist"):
        Demonstration.load(tmp_path / "nope.npz")


def test_loading_a_truncated_file(tmp_path, cartpole_demo):
    path = tmp_path / "demo.npz"
    cartpole_demo.save(path)
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(OneshotError, match="unreadable"):
        Demonstration.load(path)


def test_loading_a_file_that_is_not_an_archive(tmp_path):
    path = tmp_path / "demo.npz"
    path.write_text("hello")
    with pytest.raises(OneshotError, match="unreadable"):
        Demonstration.load(path)


def test_a_pickled_object_array_is_refused(tmp_path, cartpole_demo):
    arrays = _arrays(cartpole_demo)
    arrays["observations"] = np.array([object()] * 3, dtype=object)
    path = _write(tmp_path / "demo.npz", **arrays)
    with pytest.raises(OneshotError, match="unreadable"):
        Demonstration.load(path)


@pytest.mark.parametrize("key", ["actions", "env_id", "provenance"])
def test_a_missing_key_is_named(tmp_path, cartpole_demo, key):
    arrays = _arrays(cartpole_demo)
    del arrays[key]
    with pytest.raises(OneshotError, match=f"missing key '{key}'"):
        Demonstration.load(_write(tmp_path / "demo.npz", **arrays))


def test_an_extra_key_is_named(tmp_path, cartpole_demo):
    path = _write(tmp_path / "demo.npz", **_arrays(cartpole_demo), secret=np.zeros(1))
    with pytest.raises(OneshotError, match="unexpected key 'secret'"):
        Demonstration.load(path)


def test_a_demonstration_of_another_environment_is_refused(tmp_path, cartpole_demo):
    path = tmp_path / "demo.npz"
    cartpole_demo.save(path)
    with pytest.raises(OneshotError, match="is for CartPole-v1, not Pendulum-v1"):
        Demonstration.load(path, env_id="Pendulum-v1")


def test_a_relabelled_environment_id_fails_against_the_spaces(tmp_path, cartpole_demo):
    arrays = _arrays(cartpole_demo) | {"env_id": np.str_("Pendulum-v1")}
    with pytest.raises(OneshotError, match=r"observations must be float32 of shape \(T, 3\)"):
        Demonstration.load(_write(tmp_path / "demo.npz", **arrays))


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"observations": "nan"}, "NaN"),
        ({"rewards": "inf"}, "NaN or infinite"),
        ({"actions": "out_of_range"}, r"actions must lie in 0\.\.1"),
        ({"actions": "float"}, "actions must be int64"),
        ({"observations": "float64"}, "observations must be float32"),
        ({"rewards": "short"}, "rewards must be float64 of shape"),
        ({"all": "empty"}, "length 0 is outside"),
        ({"env_id": "unknown"}, "cannot make environment"),
        ({"format_version": "future"}, "format version"),
        ({"provenance": "garbage"}, "not valid JSON"),
    ],
)
def test_bad_contents_are_named(tmp_path, cartpole_demo, change, message):
    arrays = _arrays(cartpole_demo)
    ((key, how),) = change.items()
    if how == "nan":
        arrays[key] = arrays[key].copy()
        arrays[key][5, 1] = np.nan
    elif how == "inf":
        arrays[key] = arrays[key].copy()
        arrays[key][3] = np.inf
    elif how == "out_of_range":
        arrays[key] = arrays[key].copy()
        arrays[key][0] = 2
    elif how == "float":
        arrays[key] = arrays[key].astype(np.float32)
    elif how == "float64":
        arrays[key] = arrays[key].astype(np.float64)
    elif how == "short":
        arrays[key] = arrays[key][:-1]
    elif how == "empty":
        for name in ("observations", "actions", "rewards"):
            arrays[name] = arrays[name][:0]
    elif how == "unknown":
        arrays[key] = np.str_("NoSuchEnv-v0")
    elif how == "future":
        arrays[key] = np.int64(99)
    elif how == "garbage":
        arrays[key] = np.str_("{not json")
    path = _write(tmp_path / "demo.npz", **arrays)
    with pytest.raises(OneshotError, match=message) as error:
        Demonstration.load(path)
    assert str(path) in str(error.value) and "\n" not in str(error.value)


def test_a_box_action_outside_the_bounds_is_refused(pendulum_demo):
    actions = pendulum_demo.actions.copy()
    actions[0] = 2.5
    with pytest.raises(OneshotError, match="outside the action bounds"):
        Demonstration("Pendulum-v1", pendulum_demo.observations, actions, pendulum_demo.rewards, 0)


def test_a_demonstration_longer_than_the_horizon_is_refused(pendulum_demo):
    doubled = {name: np.concatenate([getattr(pendulum_demo, name)] * 2)
               for name in ("observations", "actions", "rewards")}
    with pytest.raises(OneshotError, match=r"outside 1\.\.200"):
        Demonstration("Pendulum-v1", seed=0, **doubled)


def test_a_corrupted_member_is_unreadable(tmp_path, cartpole_demo):
    path = tmp_path / "demo.npz"
    cartpole_demo.save(path)
    with zipfile.ZipFile(path) as archive:
        info = archive.getinfo("observations.npy")
    data = bytearray(path.read_bytes())
    data[info.header_offset + 200] ^= 0xFF  # flip a byte inside the stored array
    path.write_bytes(bytes(data))
    with pytest.raises(OneshotError, match="unreadable"):
        Demonstration.load(path)


def test_random_policy_demonstration_respects_the_bounds():
    demo = record_demonstration("Pendulum-v1", RandomPolicy("Pendulum-v1", seed=1), seed=2)
    assert np.all(np.abs(demo.actions) <= 2.0)
