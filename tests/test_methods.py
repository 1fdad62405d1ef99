"""The registry of methods: one train-and-save, one loader for every checkpoint kind."""

import numpy as np
import pytest
import torch

from oneshot import gan, trpo
from oneshot.demos import Demonstration
from oneshot.errors import OneshotError
from oneshot.fast import gan as fast_gan
from oneshot.fast import trpo as fast_trpo
from oneshot.lab import methods, reproduce, shipped
from oneshot.lab.sweeps import Worker
from oneshot.policies import RandomPolicy
from oneshot.symmetry import augment, mirror

ENV = "Pendulum-v1"


@pytest.fixture(scope="module")
def demo() -> Demonstration:
    return Demonstration.load(shipped.demo_path(ENV), ENV)


def test_imitate_trains_saves_and_records_the_method(demo, tmp_path):
    paths = [tmp_path / "a.pt", tmp_path / "b.pt"]
    result = methods.imitate("gan+mirror", ENV, [demo], [3, 4], {"samples": 2_000}, paths,
                             {"command": "test"})
    alone = fast_gan.train(gan.default_config(ENV, samples=2_000),
                      augment([demo], mirror(ENV)), [3, 4])
    for k, path in enumerate(paths):
        record = torch.load(path, weights_only=True)
        assert record["config"]["method"] == "gan+mirror" and record["config"]["samples"] == 2_000
        assert record["provenance"]["seed"] == [3, 4][k]
        assert record["provenance"]["command"] == "test"
        loaded = methods.load_policy(str(path), ENV)
        np.testing.assert_array_equal(loaded(demo.observations),
                                      alone.policy(k)(demo.observations))
    assert result.config == alone.config


def test_bc_has_no_gan_settings(demo):
    with pytest.raises(OneshotError, match="'generator_loss' is not a setting of BCConfig"):
        methods.imitate("bc", ENV, [demo], [0], {"samples": 500, "generator_loss": "saturating"})


@pytest.mark.parametrize("method", ["gail", "gan+noise", "GAN"])
def test_an_unknown_imitation_method_is_refused(demo, method):
    with pytest.raises(OneshotError, match="unknown imitation method"):
        methods.imitate(method, ENV, [demo], [0])


def test_every_checkpoint_kind_and_name_has_one_loader():
    assert set(methods.CHECKPOINT_LOADERS) == {"trpo", "generator", "gail"}
    assert isinstance(methods.load_policy("random", ENV), RandomPolicy)
    expert = methods.load_policy("expert", ENV)
    assert expert(np.zeros((2, 3), dtype=np.float32)).shape == (2, 1)
    with pytest.raises(OneshotError, match="neither 'random', 'expert' nor an existing file"):
        methods.load_policy("nowhere.pt", ENV)


def test_the_lab_trains_every_trpo_learner_on_the_fast_engine(tmp_path, monkeypatch):
    made, used = [], []

    def engine_spy(config, compile=None):
        made.append(config)
        used.append(engine(config, compile))
        return used[-1]

    def train_spy(config, progress=False, reward=None, engine=None):
        assert engine is used[-1], "trpo.train is not given the engine just made"
        return train(config, progress, reward, engine)

    engine, train = fast_trpo.engine, trpo.train
    monkeypatch.setattr(fast_trpo, "engine", engine_spy)
    monkeypatch.setattr(trpo, "train", train_spy)
    env_id = "CartPole-v1"
    cartpole = Demonstration.load(shipped.demo_path(env_id), env_id)
    gail_run, _ = methods.train_gail(env_id, [cartpole], 3, 1024, tmp_path / "g.pt", {},
                                     episodes=1)
    expert, _ = methods.train_expert(env_id, 4, 1024, tmp_path / "e.pt", {}, episodes=1)
    timed = reproduce.trpo_timing_task({"env": env_id, "run": 5, "steps": 1024}, {},
                                       Worker(tmp_path, threads=1, progress=False))
    assert made == [gail_run.config.policy, expert.config,
                    trpo.default_config(env_id, seed=5, total_steps=1024)]
    assert timed["measured_iterations"] == 2048  # one batch of 8 copies × 256 steps
    for learner in ("trpo", "gail"):  # the key says which engine made a record
        assert methods.learner_config(learner, env_id, 0, None)["engine"] == methods.ENGINE
