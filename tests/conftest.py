"""Shared fixtures: tiny environments with spaces oneshot must refuse or accept, a C++
compiler for the compiled updates, recorded demonstrations."""

import os
import shutil

import gymnasium as gym
import numpy as np
import pytest


class _SpacesEnv(gym.Env):
    """An environment that only exists to carry a pair of spaces."""

    def __init__(self, observation_space, action_space):
        self.observation_space = observation_space
        self.action_space = action_space

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return self.observation_space.sample(), {}

    def step(self, action):
        return self.observation_space.sample(), 0.0, False, False, {}


_BOX = gym.spaces.Box(-1.0, 1.0, shape=(3,), dtype=np.float32)
TEST_ENVS = {
    "DictObs-v0": (gym.spaces.Dict({"a": _BOX}), gym.spaces.Discrete(2), 10),
    "ImageObs-v0": (
        gym.spaces.Box(0, 255, shape=(4, 4, 3), dtype=np.uint8), gym.spaces.Discrete(2), 10
    ),
    "MultiDiscreteAct-v0": (_BOX, gym.spaces.MultiDiscrete([2, 3]), 10),
    "UnboundedAct-v0": (_BOX, gym.spaces.Box(-np.inf, np.inf, shape=(1,)), 10),
    "ShiftedDiscrete-v0": (_BOX, gym.spaces.Discrete(3, start=1), 10),
    "NoHorizon-v0": (_BOX, gym.spaces.Discrete(2), None),
}
for _id, (_obs, _act, _horizon) in TEST_ENVS.items():
    if _id not in gym.registry:
        gym.register(
            id=_id,
            entry_point=lambda obs=_obs, act=_act: _SpacesEnv(obs, act),
            max_episode_steps=_horizon,
        )


def _one_of(names: tuple[str, ...], message: str) -> None:
    """Skip unless one of the commands ``names`` is on the path (fail, under
    ONESHOT_REQUIRE_COMPILER)."""
    if not any(shutil.which(name) for name in names):
        if os.environ.get("ONESHOT_REQUIRE_COMPILER"):
            pytest.fail(message, pytrace=False)
        pytest.skip(message)


@pytest.fixture
def compiler() -> None:
    """A C++ compiler for inductor."""
    _one_of(("g++", "c++", "clang++"), "no C++ compiler: inductor cannot build the fast update "
            "here (apt-get install -y g++); the fallback test covers this machine")


@pytest.fixture(params=["CartPole-v1", "Pendulum-v1"])
def env_id(request) -> str:
    return request.param


def lean_policy(observations: np.ndarray) -> np.ndarray:
    """A hand-written CartPole controller: push the cart under the falling pole."""
    angle, angular_velocity = observations[:, 2], observations[:, 3]
    return (angle + 0.5 * angular_velocity > 0).astype(np.int64)


@pytest.fixture(scope="session")
def cartpole_demo():
    from oneshot.demos import record_demonstration

    return record_demonstration("CartPole-v1", lean_policy, seed=0, provenance={"policy": "lean"})


@pytest.fixture(scope="session")
def pendulum_demo():
    from oneshot.demos import record_demonstration
    from oneshot.policies import RandomPolicy

    policy = RandomPolicy("Pendulum-v1", seed=0)
    return record_demonstration("Pendulum-v1", policy, seed=0, provenance={"policy": "random"})


# The longest scopes, handed out first: xdist (--dist loadscope) gives the scopes to the workers
# in collection order, and a long one started last leaves the other worker idle. The site test
# (the book's build, then every page) and the live JupyterLab run are the longest, then the
# notebooks (pyproject.toml's testpaths list them before tests/).
FIRST = ("tests/test_site.py", "tests/test_lab.py")

SLOW_FILES = (*FIRST, "tests/test_ray.py")
"""Modules whose every test is slow: the book's build, a live JupyterLab, Ray clusters.

Every chapter's cells are slow too (nbval executes the notebook); so is each test marked
``@pytest.mark.slow`` in its module, one that takes more than a few seconds.  ``pytest -m
"not slow"`` leaves them all out."""


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    def rank(item: pytest.Item) -> int:
        path = item.nodeid.split("::")[0]
        return FIRST.index(path) if path in FIRST else len(FIRST)

    for item in items:
        if item.path.suffix == ".ipynb" or item.nodeid.split("::")[0] in SLOW_FILES:
            item.add_marker(pytest.mark.slow)
    items.sort(key=rank)  # stable: every other test keeps its place


@pytest.fixture
def c_compiler() -> None:
    """A C compiler for the native update."""
    _one_of(("gcc", "cc"), "no C compiler: the native update cannot be built here "
            "(apt-get install -y gcc); the fallback test covers this machine")
