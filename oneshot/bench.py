"""Benchmarks: the speed and quality targets, measured in one run (``python -m oneshot bench``).

Timed unit tests would be flaky on a shared machine; instead each benchmark
repeats its measurement, reports every run and the median, and compares the
median with the target it was written for.
"""

import statistics
from dataclasses import replace

import torch

from oneshot import gan, paper, shipped, trpo
from oneshot.demos import Demonstration
from oneshot.evaluate import evaluate
from oneshot.provenance import machine

TRPO_TARGETS = {
    # environment: (minimum steps per second of the whole loop, minimum mean return)
    "CartPole-v1": (11_000, 495.0),
    "Pendulum-v1": (6_500, -160.0),
}


def bench_trpo(repeats: int = 3, progress: bool = False) -> dict:
    """Train the tuned TRPO expert ``repeats`` times per environment (seeds 0, 1, ...).

    Steps per second cover the whole training loop, rollouts and updates; the
    return is the deterministic policy's mean over the 100 evaluation episodes.
    """
    torch.set_num_threads(1)  # as every training run does (oneshot.envs.seed_everything)
    report = {"benchmark": "trpo", "machine": machine(), "environments": {}}
    for env_id, (speed_target, return_target) in TRPO_TARGETS.items():
        runs = []
        for seed in range(repeats):
            result = trpo.train(trpo.default_config(env_id, seed=seed), progress=progress)
            evaluation = evaluate(env_id, result.policy())
            runs.append({
                "seed": seed, "steps": result.steps, "seconds": round(result.seconds, 2),
                "steps_per_second": round(result.steps / result.seconds),
                "eval_mean": round(evaluation.mean, 2), "eval_std": round(evaluation.std, 2),
            })
        speed = statistics.median(r["steps_per_second"] for r in runs)
        quality = statistics.median(r["eval_mean"] for r in runs)
        report["environments"][env_id] = {
            "runs": runs,
            "median_steps_per_second": speed, "target_steps_per_second": speed_target,
            "median_seconds": statistics.median(r["seconds"] for r in runs),
            "median_eval_mean": quality, "target_eval_mean": return_target,
            "meets_targets": speed >= speed_target and quality >= return_target,
        }
    return report


GAN_TARGETS = {
    # seconds for 10^7 iterations (a shorter run is scaled linearly): one seed, and five together
    "one_seed_seconds": 60.0,
    "five_seeds_seconds": 120.0,
    # the paper's Table 1: the mean return to reach, per environment
    **{env_id: paper.TABLE1[env_id]["gan"].mean for env_id in paper.ENVIRONMENTS},
}


def bench_gan(repeats: int = 3, samples: int = 10_000_000, plain_samples: int = 1_000_000,
              progress: bool = False) -> dict:
    """Time the GAN's trainers for one seed and for five.

    Per environment and repeat: the plain trainer ``oneshot.gan.train_plain``
    for ``plain_samples`` (its seconds for ``samples`` are extrapolated
    linearly, and marked so), and the batched ``oneshot.gan.train`` with
    one seed and with seeds 0..4, the way ``imitate --seeds 5`` trains them,
    for ``samples`` each.  Every trained policy is evaluated over the 100 evaluation
    episodes, so the same run reports quality against the paper's Table 1.
    """
    torch.set_num_threads(1)  # as every training run does (oneshot.envs.seed_everything)
    plain_samples = min(plain_samples, samples)
    report = {"benchmark": "gan", "machine": machine(), "samples": samples,
              "plain_samples": plain_samples, "targets": GAN_TARGETS, "environments": {}}
    for env_id in ("CartPole-v1", "Pendulum-v1"):
        demo = Demonstration.load(shipped.demo_path(env_id), env_id=env_id)
        config = gan.default_config(env_id, samples=samples)
        runs = []
        for repeat in range(repeats):
            plain = gan.train_plain(replace(config, samples=plain_samples), demo, repeat).seconds
            one = gan.train(config, demo, [repeat], progress=progress)
            five = gan.train(config, demo, list(range(5)), progress=progress)
            five_returns = [evaluate(env_id, five.policy(k)).mean for k in range(5)]
            runs.append({
                "plain_samples_per_second": round(plain_samples / plain),
                "plain_seconds_extrapolated": round(plain * samples / plain_samples, 1),
                "one_seed_seconds": round(one.seconds, 1),
                "one_seed_samples_per_second": round(samples / one.seconds),
                "five_seeds_seconds": round(five.seconds, 1),
                "five_seeds_samples_per_second": round(5 * samples / five.seconds),
                "one_seed_eval_mean": round(evaluate(env_id, one.policy()).mean, 2),
                "five_seeds_eval_means": [round(r, 2) for r in five_returns],
                "five_seeds_eval_mean": round(statistics.mean(five_returns), 2),
            })
        row = {key: statistics.median(r[key] for r in runs) for key in runs[0]
               if not isinstance(runs[0][key], list)}
        row["speedup_one_seed_vs_plain"] = round(
            row["plain_seconds_extrapolated"] / row["one_seed_seconds"], 2)
        row["speedup_five_seeds_vs_five_plain"] = round(
            5 * row["plain_seconds_extrapolated"] / row["five_seeds_seconds"], 2)
        per_1e7 = 10_000_000 / samples  # the targets are for 10^7 iterations
        row["meets_speed_targets"] = (
            row["one_seed_seconds"] * per_1e7 <= GAN_TARGETS["one_seed_seconds"]
            and row["five_seeds_seconds"] * per_1e7 <= GAN_TARGETS["five_seeds_seconds"])
        row["meets_quality_target"] = row["five_seeds_eval_mean"] >= GAN_TARGETS[env_id]
        report["environments"][env_id] = {"runs": runs, "median": row}
    return report
