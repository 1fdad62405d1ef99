"""The GAN's speed against the machine's limit, in one run (``python -m oneshot bench gan``).

Timed unit tests would be flaky on a shared machine; instead each measurement
is repeated, every run is reported with the median, and each median is
compared with the limit that bounds it, measured in the same run:

- the **arithmetic floor**: the update's matrix products (:func:`update_flops`)
  at the rate one thread reaches on a large matrix product (:func:`product_rate`);
- the **products alone** at the update's own small shapes (:func:`products_seconds`),
  which no update built on the library's products can go below;
- the **plain trainer** ``oneshot.gan.train_plain`` (``nn.Sequential``,
  ``torch.optim.Adam``, autograd), the reference every fast path is held to;
- the fast trainer's default, **native** update (``oneshot.fast.native``): its
  training, its wait for the kept library, and a **cold** first build in a
  fresh process with empty caches; on a short budget (a **short** run), and on
  the full one;
- the fast trainer's torch update, **eager** and **compiled** by inductor with
  its package kept (``oneshot.fast.compiled``), the path before the native one;
- the whole ``imitate`` command as a fresh process, one seed and five seeds,
  the package kept, against the floor of five seeds on this machine's cores.

Quality: five seeds of the fast and the plain trainer, every policy scored
over the 100 test episodes; the two agree when their means differ by no more
than the larger of their spreads over seeds.
"""

import os
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from itertools import pairwise
from typing import Any

import torch

from oneshot import gan
from oneshot.demos import Demonstration
from oneshot.envs import env_spaces
from oneshot.evaluate import evaluate
from oneshot.fast import gan as fast_gan
from oneshot.lab import shipped
from oneshot.lab.bench import EVALUATION_SEEDS
from oneshot.lab.provenance import cores, run_record

GAN_TARGETS = {
    "training_over_floor": 2.0,  # one seed's training over the arithmetic floor, at most
    "imitate_seconds": 15.0,  # the whole warm imitate process for 10^7 samples, at most
    "cold_compile_seconds": 30.0,  # a machine's first build of the update, at most
    "five_over_one_seed": 1.5,  # imitate --seeds 5 over one seed, at most
    "short_over_plain": 3.0,  # a short run's speed-up over the plain trainer, at least
}
"""What each median is held to; the first four for 10^7 samples per seed."""

FIVE = 5
"""The seeds of the five-seed runs."""


def update_products(env_id: str, config: gan.GANConfig) -> list[tuple[int, int, int]]:
    """The matrix products of one update of one seed, each as (rows, inner, columns).

    D's step: G forward; D forward on the expert's and G's pairs (two rows per
    sample); D backward on both, its weights' gradient and, past its first
    layer, its input's.  G's step: D forward on G's pairs and backward to its
    input through every layer; G backward, weights and, past its first layer,
    input.  Element-wise work (tanh, Adam) is not here: the products bound the update.
    """
    spaces = env_spaces(env_id)
    action_features = spaces.act_dim  # one-hot for Discrete, the vector for Box
    g = list(pairwise((spaces.obs_dim, *config.hidden, spaces.act_dim)))
    d = list(pairwise((spaces.obs_dim + action_features, *config.hidden, 1)))
    b = config.batch_size
    return [*((b, i, o) for i, o in g),  # G forward
            *((2 * b, i, o) for i, o in d),  # D forward, both pairs
            *((i, 2 * b, o) for i, o in d),  # D backward: weights
            *((2 * b, o, i) for i, o in d[1:]),  # D backward: inputs, past the first layer
            *((b, i, o) for i, o in d),  # D forward on G's pairs
            *((b, o, i) for i, o in d),  # D backward to its action input, every layer
            *((i, b, o) for i, o in g),  # G backward: weights
            *((b, o, i) for i, o in g[1:])]  # G backward: inputs, past the first layer


def update_flops(env_id: str, config: gan.GANConfig) -> int:
    """Floating-point operations of the update's matrix products (:func:`update_products`)
    per sample: 2 rows x inner x columns for each."""
    products = update_products(env_id, config)
    return sum(2 * rows * inner * columns for rows, inner, columns in products) // (
        config.batch_size)


def products_seconds(products: list[tuple[int, int, int]], updates: int,
                     repeats: int = 20) -> float:
    """Seconds of ``updates`` updates' matrix products alone, each at its own shape through
    ``torch.mm`` into a kept output, one after another: the fastest of ``repeats`` passes
    of 100 updates, after one to warm up.  What the products cost at the update's sizes,
    where the floor counts them at a large product's rate."""
    operands = [(torch.randn(m, k), torch.randn(k, n), torch.empty(m, n))
                for m, k, n in products]

    def updates_of_products(count: int) -> float:
        start = time.perf_counter()
        for _ in range(count):
            for a, b, out in operands:
                torch.mm(a, b, out=out)
        return time.perf_counter() - start

    updates_of_products(100)
    return min(updates_of_products(100) for _ in range(repeats)) / 100 * updates


def figures(seconds: float, digits: int = 3) -> float:
    """``seconds`` to ``digits`` significant figures: a short test run's times stay
    above zero, which a fixed number of decimals would round them to."""
    return float(f"{seconds:.{digits}g}")


def product_rate(size: int = 1024, repeats: int = 20) -> float:
    """FLOP per second of a (size x size) float32 matrix product on this thread: the
    fastest of ``repeats``, after one to warm up, so the floor is the lowest the machine allows."""
    a, b = torch.randn(size, size), torch.randn(size, size)
    torch.mm(a, b)
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        torch.mm(a, b)
        best = min(best, time.perf_counter() - start)
    return 2 * size ** 3 / best


def bench_gan(repeats: int = 3, samples: int = 10_000_000, plain_samples: int = 400_000,
              quality_samples: int = 1_000_000, progress: bool = False, command: str = ""
              ) -> dict:
    """Every measurement of the module docstring, ``repeats`` times per environment.

    The plain trainer, the eager one and the short run take ``plain_samples`` and are
    extrapolated linearly to ``samples`` (marked so); the rest run ``samples`` per
    seed.  Before the first repeat the updates the runs need are built, so that
    every timed run finds them, as every run after a machine's first does (the
    compiled run's own wait is counted apart and left out of its training).
    """
    torch.set_num_threads(1)  # what every one-seed run uses (oneshot.envs.seed_everything)
    report: dict[str, Any]  # a JSON report: values of every kind
    report = {"benchmark": "gan", "provenance": run_record(command),
              "evaluation_seeds": EVALUATION_SEEDS, "samples": samples,
              "plain_samples": plain_samples, "quality_samples": quality_samples,
              "cores": cores(), "targets": GAN_TARGETS, "environments": {}}
    per_1e7 = 10_000_000 / samples  # the time targets are for 10^7 samples per seed
    for env_id in ("CartPole-v1", "Pendulum-v1"):
        demo = Demonstration.load(shipped.demo_path(env_id), env_id=env_id)
        config = gan.default_config(env_id, samples=samples)
        short = replace(config, samples=plain_samples)
        scale = samples / plain_samples
        flops = update_flops(env_id, config)
        for seeds in (1, FIVE):  # build the packages before anything is timed
            imitate_seconds(env_id, samples, seeds)
        runs = []
        for repeat in range(repeats):
            torch.set_num_threads(1)
            rate = product_rate()
            products = products_seconds(update_products(env_id, config),
                                        -(-samples // config.batch_size))
            plain = gan.train_plain(short, demo, repeat).seconds
            short_run = fast_gan.train(short, demo, [repeat]).seconds
            eager = fast_gan.train(short, demo, [repeat], native=False, compile=False).seconds
            compiled = fast_gan.train(config, demo, [repeat], progress=progress, native=False,
                                      compile=True)
            warm = fast_gan.train(config, demo, [repeat], progress=progress)
            runs.append({
                "product_gflops": round(rate / 1e9, 1),
                "floor_seconds": figures(flops * samples / rate),
                "products_seconds": figures(products),
                "plain_seconds_extrapolated": figures(plain * scale),
                "short_seconds_extrapolated": figures(short_run * scale),
                "eager_seconds_extrapolated": figures(eager * scale),
                "compiled_seconds": figures(compiled.seconds - compiled.compile_seconds),
                "training_seconds": figures(warm.seconds - warm.compile_seconds),
                "package_wait_seconds": round(warm.compile_seconds, 3),
                "imitate_seconds": imitate_seconds(env_id, samples, 1),
                "five_seeds_imitate_seconds": imitate_seconds(env_id, samples, FIVE),
                "cold_compile_seconds": cold_compile_seconds(env_id),
            })
        row: dict[str, Any] = {key: statistics.median(r[key] for r in runs) for key in runs[0]}
        row["flops_per_sample"] = flops
        row["training_over_floor"] = round(row["training_seconds"] / row["floor_seconds"], 2)
        row["products_over_floor"] = round(row["products_seconds"] / row["floor_seconds"], 2)
        row["training_over_products"] = round(
            row["training_seconds"] / row["products_seconds"], 2)
        row["eager_over_plain"] = round(
            row["plain_seconds_extrapolated"] / row["eager_seconds_extrapolated"], 2)
        row["short_over_plain"] = round(
            row["plain_seconds_extrapolated"] / row["short_seconds_extrapolated"], 2)
        row["fast_over_plain"] = round(
            row["plain_seconds_extrapolated"] / row["training_seconds"], 2)
        row["native_over_compiled"] = round(
            row["compiled_seconds"] / row["training_seconds"], 2)
        row["five_over_one_seed"] = round(
            row["five_seeds_imitate_seconds"] / row["imitate_seconds"], 2)
        # five seeds' products shared out over the cores, against one seed's whole process
        row["five_seed_floor_over_one_seed"] = round(
            FIVE * row["floor_seconds"] / min(FIVE, report["cores"]) / row["imitate_seconds"], 2)
        row["meets"] = {
            "training_over_floor": row["training_over_floor"] <= GAN_TARGETS[
                "training_over_floor"],
            "imitate_seconds": row["imitate_seconds"] * per_1e7 <= GAN_TARGETS[
                "imitate_seconds"],
            "cold_compile_seconds": row["cold_compile_seconds"] <= GAN_TARGETS[
                "cold_compile_seconds"],
            "five_over_one_seed": row["five_over_one_seed"] <= GAN_TARGETS["five_over_one_seed"],
            "short_over_plain": row["short_over_plain"] >= GAN_TARGETS["short_over_plain"],
        }
        quality = _quality(env_id, demo, quality_samples, progress)
        row["meets"]["quality"] = quality["agree"]
        report["environments"][env_id] = {"runs": runs, "median": row, "quality": quality}
    torch.set_num_threads(1)
    return report


def imitate_seconds(env_id: str, samples: int, seeds: int) -> float:
    """Wall seconds of ``python -m oneshot imitate`` as a fresh process, start to end, with
    the built update where this user's cache keeps it."""
    with tempfile.TemporaryDirectory() as out:
        start = time.perf_counter()
        subprocess.run([sys.executable, "-m", "oneshot", "imitate", "--env", env_id,
                        "--seed", "0", "--seeds", str(seeds), "--samples", str(samples),
                        "--out", os.path.join(out, "run")],
                       check=True, capture_output=True)
        return round(time.perf_counter() - start, 2)


def cold_compile_seconds(env_id: str) -> float:
    """The build of a reader's very first run: a fresh process, empty caches (this
    package's and inductor's), the update of one seed at the default batch."""
    script = ("from oneshot import gan; from oneshot.lab import shipped; "
              "from oneshot.demos import Demonstration; from oneshot.fast import gan as fast_gan; "
              f"demo = Demonstration.load(shipped.demo_path({env_id!r}), env_id={env_id!r}); "
              f"config = gan.default_config({env_id!r}, samples=4_000); "
              "print(fast_gan.train(config, demo, [0]).compile_seconds)")
    with tempfile.TemporaryDirectory() as cache:
        run = subprocess.run(
            [sys.executable, "-c", script], capture_output=True, text=True, check=True,
            env={**os.environ, "ONESHOT_CACHE": os.path.join(cache, "oneshot"),
                 "TORCHINDUCTOR_CACHE_DIR": os.path.join(cache, "inductor")})
    return round(float(run.stdout.split()[-1]), 1)


def _quality(env_id: str, demo: Demonstration, samples: int, progress: bool) -> dict:
    config = gan.default_config(env_id, samples=samples)
    fast = fast_gan.train(config, demo, range(FIVE), progress=progress)
    returns = {"fast": [evaluate(env_id, fast.policy(k)).mean for k in range(FIVE)],
               "plain": [evaluate(env_id, gan.train_plain(config, demo, k).policy()).mean
                         for k in range(FIVE)]}
    spread = max(statistics.stdev(values) for values in returns.values())
    difference = statistics.mean(returns["fast"]) - statistics.mean(returns["plain"])
    return {"samples": samples, "seeds": FIVE,
            **{f"{name}_seed_means": [round(r, 2) for r in values]
               for name, values in returns.items()},
            **{f"{name}_mean": round(statistics.mean(values), 2)
               for name, values in returns.items()},
            "difference": round(difference, 2), "spread": round(spread, 2),
            "agree": abs(difference) <= spread}
