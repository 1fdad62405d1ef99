"""Benchmarks: the speed and quality targets, measured in one run (``python -m oneshot bench``).

Timed unit tests would be flaky on a shared machine; instead each benchmark
repeats its measurement, reports every run and the median, and compares the
median with the target it was written for.
"""

import os
import platform
import statistics
import time

import torch

from oneshot.evaluate import evaluate

TRPO_TARGETS = {
    # environment: (minimum steps per second of the whole loop, minimum mean return)
    "CartPole-v1": (11_000, 495.0),
    "Pendulum-v1": (6_500, -160.0),
}


def machine() -> dict:
    """What the numbers were measured on."""
    return {
        "cpu": _cpu_model(), "cores": _core_count(),
        "torch_threads": torch.get_num_threads(), "python": platform.python_version(),
        "torch": torch.__version__, "date": time.strftime("%Y-%m-%d %H:%M:%S %Z"),
    }


def _cpu_model() -> str:
    try:
        with open("/proc/cpuinfo") as cpuinfo:
            for line in cpuinfo:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def _core_count() -> int:
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()


def bench_trpo(repeats: int = 3, progress: bool = False) -> dict:
    """Train the tuned TRPO expert ``repeats`` times per environment (seeds 0, 1, ...).

    Steps per second cover the whole training loop, rollouts and updates; the
    return is the deterministic policy's mean over the 100 evaluation episodes.
    """
    from oneshot import trpo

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
