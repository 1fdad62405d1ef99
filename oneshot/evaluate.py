"""Evaluating a policy the way the paper's Table 1 does (chapter 1).

Table 1 reports "the cumulative rewards obtained from executing a learned
policy in the simulator, averaged over 100 episodes".  :func:`evaluate` runs
those episodes side by side in one vector environment, episode i starting
from ``reset(seed=seed + i)``, so every method in the book is scored on the
very same 100 start states, and a rerun gives the same numbers.

Two sets of episodes never meet.  Every choice the book makes (chapter 4's
study, chapter 6's ablations, the expert's settings) is scored on the
*validation* episodes, from ``reset(seed=VALIDATION_SEED)`` on; the tables
that report (Table 1, the extended table, the verdicts) on the *test*
episodes, from ``TEST_SEED`` on, which no choice has seen.  A table that
reports the best of several variants on the episodes that chose it would be
biased upward.
"""

from dataclasses import dataclass

import numpy as np
from tqdm.auto import tqdm

from oneshot.envs import make_vector_env, step_running
from oneshot.errors import OneshotError
from oneshot.policies import Policy

# the numbers of the protocol live in oneshot.protocol, light enough for the command line's
# parser; the chapters and tests name them here, beside the episodes they seed
from oneshot.protocol import (
    EPISODES,
    MAX_ENVS,
    MAX_EPISODES,
    TEST_SEED,
    VALIDATION_SEED,
)

_MOVED = 2**32 * MAX_ENVS
"""Where a block that would meet the evaluation episodes goes: past the block of every
seed a command accepts (below 2**32), and past every evaluation start."""
_MAX_PARALLEL = 100


def evaluation_starts() -> tuple[range, range]:
    """The reset seeds of every test and every validation episode the code can play."""
    return (range(TEST_SEED, TEST_SEED + MAX_EPISODES),
            range(VALIDATION_SEED, VALIDATION_SEED + MAX_EPISODES))


def training_resets(seed: int, num_envs: int) -> list[int]:
    """The reset seeds a training run from ``seed`` starts its ``num_envs`` environments from.

    Run ``seed`` owns the block ``seed * MAX_ENVS + i``.  The blocks of seeds 1,000 and
    2,000 hold the test and the validation starts, so those two move past every other
    block: no training run ever starts from an episode that scores it.  Every other
    seed keeps the block it always had, and with it every result recorded from it.
    """
    if not 1 <= num_envs <= MAX_ENVS:
        raise OneshotError(f"{num_envs} environments is outside 1..{MAX_ENVS:,}")
    first = seed * MAX_ENVS
    if any(_overlaps(first, starts) for starts in evaluation_starts()):
        first += _MOVED
    return [first + i for i in range(num_envs)]


def _overlaps(first: int, starts: range) -> bool:
    return first < starts.stop and starts.start < first + MAX_ENVS


@dataclass(frozen=True)
class Evaluation:
    """Every episode's return and length; the mean and std are over episodes."""

    env_id: str
    seed: int
    returns: np.ndarray
    lengths: np.ndarray

    @property
    def seeds(self) -> dict:
        """The episodes' reset seeds, as :func:`episode_seeds` names them."""
        return episode_seeds(self.seed, len(self.returns))

    @property
    def mean(self) -> float:
        return float(self.returns.mean())

    @property
    def std(self) -> float:
        """Standard deviation over episodes (population form, ddof=0)."""
        return float(self.returns.std())

    def summary(self) -> dict:
        """A JSON-ready record: env, the episodes' seeds, mean, std, returns."""
        return {
            "env": self.env_id,
            "evaluation_seeds": self.seeds,
            "mean": self.mean,
            "std": self.std,
            "returns": [float(r) for r in self.returns],
        }


def evaluate(
    env_id: str,
    policy: Policy,
    episodes: int = EPISODES,
    seed: int = TEST_SEED,
    progress: bool = False,
) -> Evaluation:
    """Run ``policy`` for ``episodes`` episodes seeded ``seed, seed+1, ...``.

    Up to 100 episodes run at once in one vector environment; each episode
    counts until its own termination or truncation, after which its copy is
    no longer stepped (``oneshot.envs.step_running``).
    """
    if isinstance(episodes, bool) or not isinstance(episodes, int) or episodes < 1:
        raise OneshotError(f"number of episodes must be a positive integer, got {episodes!r}")
    if episodes > MAX_EPISODES:
        raise OneshotError(f"{episodes} episodes is more than the {MAX_EPISODES:,} allowed")
    if seed + episodes > 2**32:
        raise OneshotError(f"episode seeds {seed}..{seed + episodes - 1} pass 2**32 - 1")
    returns = np.zeros(episodes)
    lengths = np.zeros(episodes, dtype=np.int64)
    bar = tqdm(total=episodes, desc=f"evaluate {env_id}", unit="episode", disable=not progress)
    for start in range(0, episodes, _MAX_PARALLEL):
        count = min(_MAX_PARALLEL, episodes - start)
        envs = make_vector_env(env_id, count)
        obs, _ = envs.reset(seed=[seed + start + i for i in range(count)])
        running = np.ones(count, dtype=bool)
        wave = slice(start, start + count)
        while running.any():
            actions = np.asarray(policy(obs))
            if len(actions) != count:
                raise OneshotError(f"the policy returned {len(actions)} actions for "
                                   f"{count} observations")
            # a stopped copy holds its last observation, which no episode acts on
            if actions.dtype.kind == "f" and not np.isfinite(actions[running]).all():
                raise OneshotError("the policy returned NaN or infinite actions")
            obs, reward, terminated, truncated = step_running(envs, actions, running, obs)
            returns[wave][running] += reward[running]
            lengths[wave][running] += 1
            finished = running & (terminated | truncated)
            bar.update(int(finished.sum()))
            running &= ~finished
        envs.close()
    bar.close()
    return Evaluation(env_id, seed, returns, lengths)


def episode_seeds(first: int, count: int) -> dict:
    """``count`` episodes from the reset seeds ``first``, ``first + 1``, ..., as every record
    names them: ``{"first": first, "count": count}`` (the settings of a unit, and so its key,
    hold this very dictionary)."""
    return {"first": first, "count": count}


def evaluate_on(env_id: str, policy: Policy, episodes: dict, progress: bool = False
                ) -> Evaluation:
    """:func:`evaluate` on the episodes a record names (:func:`episode_seeds`)."""
    return evaluate(env_id, policy, episodes=episodes["count"], seed=episodes["first"],
                    progress=progress)


def return_statistics(returns: list[list[float]], resamples: int = 10_000) -> dict:
    """Means and spreads of per-seed, per-episode returns, with a 95% bootstrap interval.

    The interval resamples seeds, then episodes within each drawn seed, so
    it reflects both sources of variation.
    """
    table = np.asarray(returns, dtype=float)
    rng = np.random.default_rng(0)
    seeds = rng.integers(0, table.shape[0], size=(resamples, table.shape[0]))
    episodes = rng.integers(0, table.shape[1], size=(resamples, table.shape[0], table.shape[1]))
    draws = table[seeds[..., None], episodes].mean(axis=(1, 2))
    return {"returns": table.tolist(), "seed_means": table.mean(1).tolist(),
            "mean": float(table.mean()), "std_episodes": float(table.std()),
            "std_seeds": float(table.mean(1).std()),
            "ci95": [float(np.percentile(draws, 2.5)), float(np.percentile(draws, 97.5))]}
