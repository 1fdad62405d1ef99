"""The paper's own numbers, in one place (Nguyen Duc et al. 2021, Tables 1 and 2).

Every chapter, benchmark and study that compares with the paper reads them
from here, so a typo can only be made once.  They are the paper's, copied
from its text; nothing in this module was measured by this repository.
"""

from typing import NamedTuple, TypedDict


class Score(NamedTuple):
    """A mean with the spread the paper gives beside it (None where it gives none)."""

    mean: float
    std: float | None


ENVIRONMENTS = ("Pendulum-v1", "CartPole-v1")
"""The paper's two environments, in its tables' order."""

TABLE1 = {
    "Pendulum-v1": {"trpo": Score(-143.95, None), "gan": Score(-313.35, 137.58)},
    "CartPole-v1": {"trpo": Score(497.13, None), "gan": Score(317.97, 174.06)},
}
"""Table 1: mean return over 100 episodes of TRPO and of the proposed model (mean ± std)."""

TABLE2 = {
    "Pendulum-v1": {"trpo": Score(123.62, 2.43), "gan": Score(23.31, 3.34)},
    "CartPole-v1": {"trpo": Score(148.42, 2.80), "gan": Score(20.31, 3.27)},
}
"""Table 2: minutes to train with 10^7 iterations, mean ± std over 3 runs."""

TABLE2_ITERATIONS = 10_000_000
"""The budget Table 2 times."""

MACHINE = "Intel i7-8750H @ 2.20GHz, 16 GB RAM"
"""The personal computer the paper's times were measured on."""

class Network(TypedDict):
    """A network's shape and its learning rate, each under its own type."""

    hidden: tuple[int, ...]
    learning_rate: float


NETWORK: Network = {"hidden": (32, 32), "learning_rate": 3e-4}
"""G's and D's shape and Adam's learning rate, as the paper fixes them."""


def table1_text(env_id: str, method: str = "gan") -> str:
    """A Table 1 entry as the paper prints it, e.g. '317.97 ± 174.06'."""
    score = TABLE1[env_id][method]
    return f"{score.mean:.2f}" if score.std is None else f"{score.mean:.2f} ± {score.std:.2f}"
