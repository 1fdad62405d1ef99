"""Benchmarks: the speed and quality targets, measured in one run (``python -m oneshot bench``).

Timed unit tests would be flaky on a shared machine; instead each benchmark
repeats its measurement, reports every run and the median, and compares the
median with the target it was written for.
"""

import platform
import statistics
import time
from dataclasses import replace

import numpy as np
import torch
import torch.nn.functional as F

from oneshot import gan, shipped
from oneshot.cores import cores, train_on_cores
from oneshot.demos import Demonstration
from oneshot.envs import env_spaces, seed_everything
from oneshot.evaluate import evaluate
from oneshot.nets import mlp
from oneshot.windows import random_passes, window_indices

TRPO_TARGETS = {
    # environment: (minimum steps per second of the whole loop, minimum mean return)
    "CartPole-v1": (11_000, 495.0),
    "Pendulum-v1": (6_500, -160.0),
}


def machine() -> dict:
    """What the numbers were measured on."""
    return {
        "cpu": _cpu_model(), "cores": cores(),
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


GAN_TARGETS = {
    # seconds for 10^7 iterations: one seed alone, and five seeds together
    "one_seed_seconds": 60.0,
    "five_seeds_seconds": 120.0,
    # the paper's Table 1: the mean return to reach, per environment
    "CartPole-v1": 318.0,
    "Pendulum-v1": -313.0,
}


def plain_gan_loop(config: gan.GANConfig, demo: Demonstration, seed: int) -> float:
    """The same GAN update written the plain eager way; returns its wall seconds.

    One ``nn.Sequential`` per network, ``torch.optim.Adam`` with its defaults,
    two discriminator passes and a fresh generator pass per update, a batch of
    ``config.batch_size`` pairs from windows in random order: what one would
    write first, kept here only as the yardstick for ``oneshot.gan.train``.
    """
    seed_everything(seed)
    spaces = env_spaces(config.env_id)
    data = gan.prepare(demo)
    width = data.expert_actions.shape[1]
    generator = mlp([spaces.obs_dim, *config.hidden, spaces.act_dim])
    discriminator = mlp([spaces.obs_dim + width, *config.hidden, 1])
    g_optimizer = torch.optim.Adam(generator.parameters(), lr=config.learning_rate)
    d_optimizer = torch.optim.Adam(discriminator.parameters(), lr=config.learning_rate)
    windows = torch.as_tensor(window_indices(len(demo), config.window))
    order = random_passes(len(windows), np.random.default_rng(seed))
    torch_generator = [torch.Generator().manual_seed(seed)]
    start, done = time.perf_counter(), 0
    while done < config.samples:
        index = windows[[next(order) for _ in range(config.windows_per_update)]].reshape(-1)
        states, expert = data.states[index], data.expert_actions[index]
        fake = gan.generated_actions(generator(states)[None], spaces, config.discrete_input,
                                 torch_generator)[0]
        d_loss = (F.softplus(-discriminator(torch.cat([states, expert], -1))).mean()
                  + F.softplus(discriminator(torch.cat([states, fake.detach()], -1))).mean())
        d_optimizer.zero_grad()
        d_loss.backward()
        d_optimizer.step()
        fake = gan.generated_actions(generator(states)[None], spaces, config.discrete_input,
                                 torch_generator)[0]
        g_loss = F.softplus(-discriminator(torch.cat([states, fake], -1))).mean()
        g_optimizer.zero_grad()
        g_loss.backward()
        g_optimizer.step()
        done += len(index)
    return time.perf_counter() - start


def bench_gan(repeats: int = 3, samples: int = 10_000_000, plain_samples: int = 1_000_000,
              progress: bool = False) -> dict:
    """Time ``oneshot.gan.train`` for one seed and for five, against the plain loop.

    Per environment and repeat: the plain loop for ``plain_samples`` (its
    seconds for ``samples`` are extrapolated linearly, and marked so), the
    trainer with one seed, and with seeds 0..4 for ``samples`` each, twice:
    as one stack in this process, and split over the cores
    (``oneshot.cores``), which must give the same weights.  The five-seed
    target is checked against the split run, the way ``imitate`` trains
    several seeds.  Every trained policy is evaluated over the 100 evaluation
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
            plain = plain_gan_loop(replace(config, samples=plain_samples), demo, repeat)
            one = gan.train(config, demo, [repeat], progress=progress)
            five = gan.train(config, demo, list(range(5)), progress=progress)
            split = train_on_cores(gan.train, config, demo, list(range(5)), progress=progress)
            five_returns = [evaluate(env_id, five.policy(k)).mean for k in range(5)]
            runs.append({
                "plain_samples_per_second": round(plain_samples / plain),
                "plain_seconds_extrapolated": round(plain * samples / plain_samples, 1),
                "one_seed_seconds": round(one.seconds, 1),
                "one_seed_samples_per_second": round(samples / one.seconds),
                "five_seeds_one_process_seconds": round(five.seconds, 1),
                "five_seeds_seconds": round(split.seconds, 1),
                "five_seeds_samples_per_second": round(5 * samples / split.seconds),
                "five_seeds_split_is_identical": same_networks(five, split),
                "one_seed_eval_mean": round(evaluate(env_id, one.policy()).mean, 2),
                "five_seeds_eval_means": [round(r, 2) for r in five_returns],
                "five_seeds_eval_mean": round(statistics.mean(five_returns), 2),
            })
        row = {key: statistics.median(r[key] for r in runs) for key in runs[0]
               if not isinstance(runs[0][key], list | bool)}
        row["five_seeds_split_is_identical"] = all(r["five_seeds_split_is_identical"]
                                                   for r in runs)
        row["speedup_one_seed_vs_plain"] = round(
            row["plain_seconds_extrapolated"] / row["one_seed_seconds"], 2)
        row["speedup_five_seeds_vs_five_plain"] = round(
            5 * row["plain_seconds_extrapolated"] / row["five_seeds_seconds"], 2)
        row["meets_speed_targets"] = (row["one_seed_seconds"] <= GAN_TARGETS["one_seed_seconds"]
                                      and row["five_seeds_seconds"]
                                      <= GAN_TARGETS["five_seeds_seconds"]
                                      and row["five_seeds_split_is_identical"])
        row["meets_quality_target"] = row["five_seeds_eval_mean"] >= GAN_TARGETS[env_id]
        report["environments"][env_id] = {"runs": runs, "median": row}
    return report


def same_networks(first: gan.GANResult, second: gan.GANResult) -> bool:
    """Whether two runs of the same seeds ended with bit-identical G and D weights."""
    return all(
        torch.equal(a[name], b[name])
        for network in ("generator", "discriminator")
        for k in range(len(first.seeds))
        for a, b in [(getattr(first, network).export(k), getattr(second, network).export(k))]
        for name in a)
