"""TRPO's benchmarks: speed and quality in one run (``python -m oneshot bench trpo``).

The GAN's are in ``oneshot.lab.bench_gan``.

Timed unit tests would be flaky on a shared machine; instead each benchmark
repeats its measurement, reports every run and the median, and compares the
median with the target it was written for.
"""

import statistics
import time
from dataclasses import replace
from typing import Any, NamedTuple

import torch

from oneshot import trpo
from oneshot.envs import make_vector_env
from oneshot.evaluate import EPISODES, TEST_SEED, episode_seeds, evaluate, training_resets
from oneshot.fast import trpo as fast_trpo
from oneshot.lab.provenance import run_record


class TRPOTarget(NamedTuple):
    """What ``bench trpo`` trains on one environment and the targets it compares with."""

    steps: int | None
    """The budget of each run; None trains the tuned expert (``trpo.default_config``)."""
    steps_per_second: int | None
    """The minimum steps per second of the whole loop, or None for none."""
    env_ratio: float
    """The minimum ratio of that rate to the environment's own, stepped alone."""
    eval_mean: float | None
    """The minimum mean test return, or None where the budget is too short to score."""


TRPO_TARGETS = {
    "CartPole-v1": TRPOTarget(None, 30_000, 0.5, 495.0),
    "Pendulum-v1": TRPOTarget(None, 48_000, 0.5, -160.0),
    # Hopper's expert takes hours; a short run times the loop around MuJoCo's own step
    "Hopper-v5": TRPOTarget(20_000, None, 0.7, None),
}


EVALUATION_SEEDS = episode_seeds(TEST_SEED, EPISODES)
"""The episodes every benchmark scores its policies on (it chooses nothing)."""

ENV_STEPS = 20_480
"""Steps, summed over the copies, of each timing of an environment alone."""


def env_steps_per_second(env_id: str, num_envs: int, seed: int, steps: int = ENV_STEPS) -> float:
    """The rate at which ``make_vector_env(env_id, num_envs)`` steps alone, on random actions.

    The environment is the one TRPO trains on, reset from the same seeds; the actions
    are drawn before the clock starts, so only the environment's steps are timed.
    """
    envs = make_vector_env(env_id, num_envs)
    envs.reset(seed=training_resets(seed, num_envs))  # type: ignore[arg-type]
    envs.action_space.seed(seed)
    actions = [envs.action_space.sample() for _ in range(-(-steps // num_envs))]
    start = time.perf_counter()
    for action in actions:
        envs.step(action)
    seconds = time.perf_counter() - start
    envs.close()
    return len(actions) * num_envs / seconds


PLAIN_UPDATES = 16
"""Updates of the plain trainer timed beside each run of the fast one (``bench trpo --fast``):
its rate, not its quality, is what the fast one is compared with, and its whole Pendulum
expert would take the benchmark six more minutes a repeat."""


def bench_trpo(repeats: int = 3, progress: bool = False, command: str = "",
               fast: bool = False) -> dict:
    """Train TRPO ``repeats`` times per environment (seeds 0, 1, ...) and time the
    environment alone after each run.

    Steps per second cover the whole training loop, rollouts and updates; the
    environment's rate is :func:`env_steps_per_second` with as many copies, and their
    ratio is the share of the loop's time that the environment's own steps take.  Each repeat
    times both, one after the other, so the two see the same machine; the report gives
    every run and the medians (of the ratios, the median of each repeat's own ratio).
    The return is the deterministic policy's mean over the 100 test episodes, for the
    tuned experts only.  ``command`` is recorded in the report's provenance.

    With ``fast``, the runs are the fast trainer's (``oneshot.fast.trpo``), and each is
    followed by :data:`PLAIN_UPDATES` updates of the plain one from the same seed (or
    its whole budget, if shorter), so that each repeat also gives the speed-up: the fast
    run's rate over those same first updates against the plain one's.
    """
    torch.set_num_threads(1)  # as every training run does (oneshot.envs.seed_everything)
    report: dict[str, Any]  # a JSON report: values of every kind
    report = {"benchmark": "trpo-fast" if fast else "trpo", "provenance": run_record(command),
              "evaluation_seeds": EVALUATION_SEEDS, "env_steps": ENV_STEPS, "environments": {}}
    keys = ["steps_per_second", "env_steps_per_second", "env_ratio", "seconds"]
    for env_id, target in TRPO_TARGETS.items():
        runs = []
        for seed in range(repeats):
            overrides = {} if target.steps is None else {"total_steps": target.steps}
            config = trpo.default_config(env_id, seed=seed, **overrides)
            result = (fast_trpo.train if fast else trpo.train)(config, progress=progress)
            speed = result.steps / result.seconds
            run = {"seed": seed, "steps": result.steps, "seconds": round(result.seconds, 2),
                   "steps_per_second": round(speed)}
            if fast:
                # both rates over the same first updates: a run's rate drifts as it
                # learns (CartPole's episodes lengthen), so a whole run would not compare
                batch = config.num_envs * config.rollout_steps
                plain = trpo.train(replace(config, total_steps=min(config.total_steps,
                                                                   PLAIN_UPDATES * batch)))
                plain_speed = plain.steps / plain.seconds
                first = result.curve[len(plain.curve) - 1]
                first_speed = first["steps"] / first["seconds"]
                run |= {"plain_steps_per_second": round(plain_speed),
                        "first_updates": len(plain.curve),
                        "first_steps_per_second": round(first_speed),
                        "speedup": round(first_speed / plain_speed, 2)}
            env_speed = env_steps_per_second(env_id, config.num_envs, seed, ENV_STEPS)
            run |= {"env_steps_per_second": round(env_speed),
                    "env_ratio": round(speed / env_speed, 3)}
            if target.eval_mean is not None:
                evaluation = evaluate(env_id, result.policy())
                run |= {"eval_mean": round(evaluation.mean, 2),
                        "eval_std": round(evaluation.std, 2)}
            runs.append(run)
        row: dict[str, Any] = {
            "runs": runs, "num_envs": config.num_envs,
            **{f"median_{key}": statistics.median(r[key] for r in runs)
               for key in keys + (["plain_steps_per_second", "first_steps_per_second",
                                   "speedup"] if fast else [])},
            "median_eval_mean": (statistics.median(r["eval_mean"] for r in runs)
                                 if target.eval_mean is not None else None),
            "target_steps_per_second": target.steps_per_second,
            "target_env_ratio": target.env_ratio, "target_eval_mean": target.eval_mean,
        }
        row["meets_targets"] = (
            (target.steps_per_second is None
             or row["median_steps_per_second"] >= target.steps_per_second)
            and row["median_env_ratio"] >= target.env_ratio
            and (target.eval_mean is None or row["median_eval_mean"] >= target.eval_mean))
        report["environments"][env_id] = row
    return report


REFERENCE_STEPS = 50_000
"""The budget on which ``bench trpo --env`` times this TRPO against sb3-contrib's."""


def bench_trpo_against_reference(env_id: str, steps: int = REFERENCE_STEPS, repeats: int = 3,
                                 progress: bool = False, command: str = "") -> dict:
    """Time this package's TRPO and sb3-contrib's on ``env_id`` for ``steps`` steps each,
    ``repeats`` times, alternating, in one process (chapter 7's cost of an expert).

    Both get the settings of ``trpo.default_config(env_id)`` (batch, discount, GAE, KL
    bound, conjugate-gradient iterations, value epochs and minibatch, 64 x 64 tanh
    networks, observation normalisation) on one thread of the CPU; steps per second
    cover the whole loop, rollouts and updates.  The training returns of the last
    episodes are reported beside the speed only to show both learned alike on this
    budget: no policy is scored, and nothing is chosen by this benchmark.
    """
    import warnings
    from importlib import metadata

    from sb3_contrib import TRPO
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import VecNormalize

    from oneshot.envs import make_env

    torch.set_num_threads(1)
    config = trpo.default_config(env_id, total_steps=steps)
    report: dict[str, Any]  # a JSON report: values of every kind
    report = {"benchmark": "trpo-reference", "env": env_id, "steps": steps,
              "reference": "sb3-contrib TRPO " + metadata.version("sb3-contrib"),
              "settings": {k: v for k, v in vars(config).items() if k != "seed"},
              "provenance": run_record(command), "runs": []}
    for seed in range(repeats):
        ours = trpo.train(replace(config, seed=seed), progress=progress)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            envs = VecNormalize(make_vec_env(lambda: make_env(env_id), n_envs=config.num_envs,
                                             seed=seed),
                                norm_obs=config.normalize_observations,
                                norm_reward=config.scale_rewards, gamma=config.gamma)
            reference = TRPO(
                "MlpPolicy", envs, learning_rate=config.value_lr, n_steps=config.rollout_steps,
                batch_size=config.value_minibatch, gamma=config.gamma,
                gae_lambda=config.gae_lambda, target_kl=config.max_kl,
                cg_max_steps=config.cg_iterations, cg_damping=config.damping,
                line_search_shrinking_factor=config.backtrack_ratio,
                line_search_max_iter=config.backtrack_steps,
                n_critic_updates=config.value_epochs,
                policy_kwargs={"net_arch": list(config.hidden),
                               "log_std_init": config.init_log_std},
                seed=seed, device="cpu")
            start = time.perf_counter()
            reference.learn(steps, progress_bar=False)
            seconds = time.perf_counter() - start
        assert reference.ep_info_buffer is not None  # learn() starts the buffer
        episodes = [info["r"] for info in reference.ep_info_buffer]
        ours_last = [r["mean_return"] for r in ours.curve[-5:] if r["mean_return"] is not None]
        report["runs"].append({
            "seed": seed,
            "ours": {"steps": ours.steps, "seconds": round(ours.seconds, 2),
                     "steps_per_second": round(ours.steps / ours.seconds),
                     "last_training_return": round(statistics.mean(ours_last), 1)
                     if ours_last else None},
            "reference": {"steps": int(reference.num_timesteps), "seconds": round(seconds, 2),
                          "steps_per_second": round(reference.num_timesteps / seconds),
                          "last_training_return": round(statistics.mean(episodes), 1)
                          if episodes else None},
        })
        envs.close()
    for side in ("ours", "reference"):
        report[f"median_{side}_steps_per_second"] = statistics.median(
            r[side]["steps_per_second"] for r in report["runs"])
    report["median_speed_ratio"] = round(statistics.median(
        r["ours"]["steps_per_second"] / r["reference"]["steps_per_second"]
        for r in report["runs"]), 2)
    return report
