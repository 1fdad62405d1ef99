"""Demonstrations in Minari's format (oneshot.lab.datasets): written, read back, and refused.

Every dataset here is built offline in a temporary folder; nothing is downloaded.
"""

import json
import os

import gymnasium as gym
import numpy as np
import pytest

from oneshot.demos import Demonstration
from oneshot.errors import OneshotError
from oneshot.lab import cli
from oneshot.lab.datasets import dataset_id, export_minari, load_minari
from tests.conftest import lean_policy


def minari_dataset(root, env, episodes, observation_space=None, action_space=None, seeds=True):
    """A dataset written with Minari's own API, as a user of Minari would write it:
    episodes of the lean CartPole controller (or of random actions), stepped here."""
    import minari
    from minari.data_collector import EpisodeBuffer

    buffers = []
    for k in range(episodes):
        sim = gym.make("CartPole-v1")
        obs, _ = sim.reset(seed=k)
        observations, actions, rewards, terminations, truncations = [obs], [], [], [], []
        done = False
        while not done:
            action = int(lean_policy(obs[None])[0])
            obs, reward, terminated, truncated, _ = sim.step(action)
            observations.append(obs)
            actions.append(action)
            rewards.append(reward)
            terminations.append(terminated)
            truncations.append(truncated)
            done = terminated or truncated
        buffers.append(EpisodeBuffer(
            id=k, seed=k if seeds else None, observations=np.array(observations),
            actions=np.array(actions), rewards=np.array(rewards),
            terminations=np.array(terminations), truncations=np.array(truncations)))
    name = "tests/cartpole/lean-v0"
    before = os.environ.get("MINARI_DATASETS_PATH")
    os.environ["MINARI_DATASETS_PATH"] = str(root)  # where Minari writes; put back after
    try:
        minari.create_dataset_from_buffers(name, buffers, env=env,
                                           observation_space=observation_space,
                                           action_space=action_space, data_format="hdf5")
    finally:
        if before is None:
            del os.environ["MINARI_DATASETS_PATH"]
        else:
            os.environ["MINARI_DATASETS_PATH"] = before
    return root / name


def test_a_dataset_written_with_minaris_own_api_loads(tmp_path):
    folder = minari_dataset(tmp_path, "CartPole-v1", episodes=3)
    demos = load_minari(folder, "CartPole-v1")
    assert len(demos) == 3
    for k, demo in enumerate(demos):
        again = Demonstration(env_id="CartPole-v1", observations=demo.observations,
                              actions=demo.actions, rewards=demo.rewards, seed=k)
        assert demo.seed == k and again.total_return == demo.total_return
        assert demo.observations.dtype == np.float32 and demo.actions.dtype == np.int64
        assert demo.provenance["episode"] == k and demo.provenance["seed_recorded"]
    # the lean controller balances the pole for the whole episode from these starts
    assert [len(d) for d in demos] == [500, 500, 500]
    assert load_minari(folder / "data", "CartPole-v1")[0].total_return == 500.0


def test_export_then_load_gives_back_the_demonstration(tmp_path, cartpole_demo):
    folder = export_minari([cartpole_demo], tmp_path / "cp")
    assert (folder / "data" / "metadata.json").is_file()
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no scratch left
    [loaded] = load_minari(folder, "CartPole-v1")
    np.testing.assert_array_equal(loaded.observations, cartpole_demo.observations)
    np.testing.assert_array_equal(loaded.actions, cartpole_demo.actions)
    np.testing.assert_array_equal(loaded.rewards, cartpole_demo.rewards)
    assert loaded.seed == cartpole_demo.seed
    assert loaded.provenance["dataset_id"] == dataset_id("CartPole-v1")
    metadata = json.loads((folder / "data" / "metadata.json").read_text())
    assert metadata["total_episodes"] == 1 and metadata["total_steps"] == len(cartpole_demo)
    with pytest.raises(OneshotError, match="exists"):
        export_minari([cartpole_demo], folder)


def test_a_pendulum_demonstration_round_trips_with_box_actions(tmp_path):
    from oneshot.demos import record_demonstration

    def push(observations):
        return np.clip(-2.0 * observations[:, 2:3], -2.0, 2.0).astype(np.float32)

    demo = record_demonstration("Pendulum-v1", push, seed=3)
    [loaded] = load_minari(export_minari([demo], tmp_path / "pd"), "Pendulum-v1")
    np.testing.assert_array_equal(loaded.actions, demo.actions)
    assert loaded.actions.dtype == np.float32 and len(loaded) == 200


def test_datasets_without_seeds_load_and_say_so(tmp_path):
    [demo, *_] = load_minari(minari_dataset(tmp_path, "CartPole-v1", 2, seeds=False),
                             "CartPole-v1")
    assert demo.provenance["seed_recorded"] is False


@pytest.mark.parametrize(
    ("make", "words"),
    [
        (lambda root: minari_dataset(root, "CartPole-v1", 1), "is of CartPole-v1, not Pendulum"),
        (lambda root: minari_dataset(
            root, None, 1, observation_space=gym.spaces.Box(-1, 1, (5,)),
            action_space=gym.spaces.Discrete(2)), "observation space"),
        (lambda root: minari_dataset(
            root, None, 1, observation_space=gym.spaces.Box(-np.inf, np.inf, (4,)),
            action_space=gym.spaces.Discrete(3)), "action space"),
        (lambda root: root, "not a Minari dataset"),
        (lambda root: _with_metadata(minari_dataset(root, "CartPole-v1", 1), "{not json"),
         "unreadable Minari dataset"),
        (lambda root: _with_episodes(minari_dataset(root, "CartPole-v1", 1), 0),
         "no episodes"),
    ],
)
def test_bad_datasets_are_refused_in_one_line(tmp_path, make, words):
    folder = make(tmp_path)
    env = "Pendulum-v1" if "Pendulum" in words else "CartPole-v1"
    with pytest.raises(OneshotError, match=words) as error:
        load_minari(folder, env)
    assert "\n" not in str(error.value)


def _with_metadata(folder, text):
    (folder / "data" / "metadata.json").write_text(text)
    return folder


def _with_episodes(folder, count):
    path = folder / "data" / "metadata.json"
    metadata = json.loads(path.read_text())
    path.write_text(json.dumps({**metadata, "total_episodes": count, "total_steps": 0}))
    return folder


def test_the_command_line_exports_and_imitates_from_a_minari_dataset(tmp_path, capsys):
    folder = minari_dataset(tmp_path / "root", "CartPole-v1", 1)
    status = cli.main(["imitate", "--env", "CartPole-v1", "--demo", f"minari:{folder}",
                       "--method", "bc", "--samples", "200", "--seed", "0",
                       "--out", str(tmp_path / "bc")])
    assert status == 0 and (tmp_path / "bc" / "policy_seed0.pt").is_file()
    summary = json.loads((tmp_path / "bc" / "summary.json").read_text())
    assert summary["demo"] == f"minari:{folder}"

    exported = tmp_path / "exported"
    status = cli.main(["demo", "--env", "CartPole-v1", "--seed", "4",
                       "--export-minari", str(exported)])
    assert status == 0
    [demo] = load_minari(exported, "CartPole-v1")
    assert demo.seed == 4 and len(demo) == 500  # the shipped expert balances the pole


@pytest.mark.parametrize(
    ("args", "words"),
    [
        (["imitate", "--env", "Pendulum-v1", "--demo", "minari:{cp}", "--seed", "0"],
         "is of CartPole-v1, not Pendulum-v1"),
        (["imitate", "--env", "CartPole-v1", "--demo", "minari:", "--seed", "0"],
         "name the dataset folder"),
        (["gail", "--env", "CartPole-v1", "--demo", "minari:{tmp}/none", "--seed", "0"],
         "not a Minari dataset"),
        (["demo", "--env", "CartPole-v1", "--seed", "0", "--export-minari", "{cp}"],
         "exists"),
        (["demo", "--env", "CartPole-v1", "--seed", "0"], "say where"),
    ],
)
def test_bad_dataset_arguments_exit_2_with_one_line(tmp_path, capsys, args, words):
    cp = minari_dataset(tmp_path / "root", "CartPole-v1", 1)
    args = [a.format(cp=cp, tmp=tmp_path) for a in args]
    if args[0] != "demo":
        args += ["--out", str(tmp_path / "out")]
    assert cli.main(args) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and words in err, err
