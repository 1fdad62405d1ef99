"""The benchmarks (TRPO's, the fast TRPO's, the one against sb3-contrib's, the GAN's), at a
size a test affords."""

import statistics

import pytest
import torch

from oneshot import gan
from oneshot.fast import gan as fast_gan
from oneshot.lab import bench, bench_gan, cli


@pytest.mark.slow
def test_the_reference_benchmark_times_both_trainers_on_the_same_budget(capsys):
    report = bench.bench_trpo_against_reference("CartPole-v1", steps=4096, repeats=2,
                                                command="test")
    assert report["reference"].startswith("sb3-contrib TRPO 2.")
    assert report["settings"]["env_id"] == "CartPole-v1" and report["provenance"]["cpu"]
    assert len(report["runs"]) == 2
    for run in report["runs"]:
        for side in ("ours", "reference"):
            assert run[side]["steps"] >= 4096 and run[side]["seconds"] > 0
            rate = run[side]["steps"] / run[side]["seconds"]  # seconds rounded to 0.01
            assert abs(run[side]["steps_per_second"] - rate) <= 0.02 * rate
    ratios = sorted(r["ours"]["steps_per_second"] / r["reference"]["steps_per_second"]
                    for r in report["runs"])
    assert report["median_speed_ratio"] == round((ratios[0] + ratios[1]) / 2, 2)


@pytest.mark.slow
def test_the_trpo_benchmark_times_the_loop_and_the_environment_alone(monkeypatch):
    # short budgets stand in for the tuned experts', and 3 test episodes for 100
    monkeypatch.setattr(bench, "TRPO_TARGETS", {
        "CartPole-v1": bench.TRPOTarget(4096, 1_000, 0.01, 0.0),
        "Hopper-v5": bench.TRPOTarget(2048, None, 0.7, None)})
    monkeypatch.setattr(bench, "ENV_STEPS", 2048)
    scored = bench.evaluate
    monkeypatch.setattr(bench, "evaluate", lambda env_id, policy: scored(env_id, policy, 3))
    timed = []
    alone = bench.env_steps_per_second
    monkeypatch.setattr(bench, "env_steps_per_second", lambda *args: timed.append(args) or alone(
        *args))
    stepped = []
    make = bench.make_vector_env

    def counted(env_id, num_envs):
        envs = make(env_id, num_envs)
        step = envs.step
        envs.step = lambda actions: stepped.append(len(actions)) or step(actions)
        return envs

    monkeypatch.setattr(bench, "make_vector_env", counted)
    report = bench.bench_trpo(repeats=2, command="test")
    # every timing stepped its copies 2,048 times in all
    assert stepped == [8] * 256 * 2 + [2] * 1024 * 2
    assert report["benchmark"] == "trpo" and report["provenance"]["command"] == "test"
    assert timed == [(env_id, envs, seed, 2048) for env_id, envs in
                     (("CartPole-v1", 8), ("Hopper-v5", 2)) for seed in (0, 1)]
    for env_id, row in report["environments"].items():
        runs, target = row["runs"], bench.TRPO_TARGETS[env_id]
        assert len(runs) == 2 and [r["seed"] for r in runs] == [0, 1]
        for run in runs:
            assert run["steps"] >= target.steps and run["env_steps_per_second"] > 0
            assert run["env_ratio"] == pytest.approx(
                run["steps_per_second"] / run["env_steps_per_second"], abs=0.001)
        for key in ("steps_per_second", "env_steps_per_second", "env_ratio", "seconds"):
            assert row[f"median_{key}"] == statistics.median(r[key] for r in runs), key
        assert row["target_env_ratio"] == target.env_ratio
        scored_runs = target.eval_mean is not None
        assert all(("eval_mean" in r) == scored_runs for r in runs)
        assert row["meets_targets"] == (
            (target.steps_per_second is None
             or row["median_steps_per_second"] >= target.steps_per_second)
            and row["median_env_ratio"] >= target.env_ratio
            and (not scored_runs or row["median_eval_mean"] >= target.eval_mean))
    # the environment alone is faster than the loop around it
    assert all(r["env_ratio"] < 1 for row in report["environments"].values()
               for r in row["runs"])


@pytest.mark.slow
def test_the_fast_trpo_benchmark_sets_each_fast_run_beside_a_short_plain_one(monkeypatch):
    from oneshot import trpo
    from oneshot.fast import trpo as fast_trpo

    monkeypatch.setattr(bench, "TRPO_TARGETS", {
        "CartPole-v1": bench.TRPOTarget(6144, 1_000, 0.01, 0.0),
        "Pendulum-v1": bench.TRPOTarget(8192, None, 0.01, None)})
    monkeypatch.setattr(bench, "ENV_STEPS", 2048)
    monkeypatch.setattr(bench, "PLAIN_UPDATES", 2)
    scored = bench.evaluate
    monkeypatch.setattr(bench, "evaluate", lambda env_id, policy: scored(env_id, policy, 3))
    trained = []
    for module, name in ((fast_trpo, "fast"), (trpo, "plain")):
        train = module.train

        def counted(config, *args, train=train, name=name, **kwargs):
            if "engine" not in kwargs:  # not the fast trainer's own call of trpo.train
                trained.append((name, config.env_id, config.total_steps))
            return train(config, *args, **kwargs)

        monkeypatch.setattr(module, "train", counted)
    report = bench.bench_trpo(repeats=2, command="test", fast=True)
    assert report["benchmark"] == "trpo-fast"
    # each fast run at the full budget, then the plain one for two updates (or the budget)
    assert trained == [run for env_id, steps, plain in (("CartPole-v1", 6144, 4096),
                                                        ("Pendulum-v1", 8192, 8192))
                       for run in [("fast", env_id, steps), ("plain", env_id, plain)] * 2]
    for env_id, row in report["environments"].items():
        for run in row["runs"]:
            # the same first updates of both: two, or Pendulum's whole budget of one
            assert run["first_updates"] == {"CartPole-v1": 2, "Pendulum-v1": 1}[env_id]
            assert run["speedup"] == pytest.approx(
                run["first_steps_per_second"] / run["plain_steps_per_second"], rel=0.01)
        for key in ("steps_per_second", "plain_steps_per_second", "first_steps_per_second",
                    "speedup", "env_ratio"):
            assert row[f"median_{key}"] == statistics.median(r[key] for r in row["runs"]), key
    assert "eval_mean" in report["environments"]["CartPole-v1"]["runs"][0]


def test_reference_options_belong_to_bench_trpo(capsys):
    assert cli.main(["bench", "gan", "--env", "Hopper-v5"]) == 2
    assert cli.main(["bench", "trpo", "--steps", "100"]) == 2
    assert cli.main(["bench", "trpo", "--env", "NoSuchEnv-v0"]) == 2
    assert cli.main(["bench", "trpo", "--fast", "--env", "Hopper-v5"]) == 2
    errors = capsys.readouterr().err.strip().splitlines()
    assert len(errors) == 4 and "not --env" in errors[3]
    assert "--env, --steps and --fast are for bench trpo" in errors[0]
    assert "--steps needs --env" in errors[1] and "NoSuchEnv-v0" in errors[2]


@pytest.mark.slow
def test_the_gan_benchmark_reports_every_run_and_derives_its_ratios_from_its_medians(
        monkeypatch):
    # What only a long budget makes affordable stands in here: the compiled runs (timed by
    # test_fast's), the imitate processes and the cold build are replaced by fixed or eager
    # stand-ins, and each policy is scored on 3 test episodes, not 100
    train, paths = fast_gan.train, []

    def uncompiled(*args, **kwargs):
        paths.append((kwargs.get("native", True), kwargs.get("compile")))
        return train(*args, **{**kwargs, "compile": False})

    monkeypatch.setattr(fast_gan, "train", uncompiled)
    processes = iter(range(1, 1000))
    monkeypatch.setattr(bench_gan, "imitate_seconds",
                        lambda env_id, samples, seeds: float(seeds * next(processes)))
    monkeypatch.setattr(bench_gan, "cold_compile_seconds", lambda env_id: 42.0)
    scored = bench_gan.evaluate
    monkeypatch.setattr(bench_gan, "evaluate", lambda env_id, policy: scored(env_id, policy, 3))
    samples, repeats = 60_000, 3
    report = bench_gan.bench_gan(repeats=repeats, samples=samples, plain_samples=2_000,
                                 quality_samples=400, command="test")
    assert report["benchmark"] == "gan" and report["provenance"]["command"] == "test"
    assert report["targets"] == bench_gan.GAN_TARGETS
    assert set(report["environments"]) == {"CartPole-v1", "Pendulum-v1"}
    for env_id, found in report["environments"].items():
        runs, row = found["runs"], found["median"]
        assert len(runs) == repeats, env_id
        for key in runs[0]:
            assert row[key] == statistics.median(run[key] for run in runs), key
        for run in runs:
            assert run["training_seconds"] > 0 and run["floor_seconds"] > 0
            assert run["products_seconds"] > 0
            assert run["five_seeds_imitate_seconds"] > run["imitate_seconds"]
        for ratio, (top, bottom) in RATIOS.items():
            assert row[ratio] == pytest.approx(row[top] / row[bottom], abs=0.005), ratio
        per_1e7 = 10_000_000 / samples
        targets = bench_gan.GAN_TARGETS
        assert row["meets"] == {
            "training_over_floor": row["training_over_floor"] <= targets["training_over_floor"],
            "imitate_seconds": row["imitate_seconds"] * per_1e7 <= targets["imitate_seconds"],
            "cold_compile_seconds": row["cold_compile_seconds"] <= targets[
                "cold_compile_seconds"],
            "five_over_one_seed": row["five_over_one_seed"] <= targets["five_over_one_seed"],
            "short_over_plain": row["short_over_plain"] >= targets["short_over_plain"],
            "quality": found["quality"]["agree"]}
        assert row["cold_compile_seconds"] == 42.0
        quality = found["quality"]
        for side in ("fast", "plain"):
            assert len(quality[f"{side}_seed_means"]) == 5
            assert quality[f"{side}_mean"] == pytest.approx(
                statistics.mean(quality[f"{side}_seed_means"]), abs=0.01)
        assert quality["difference"] == pytest.approx(
            quality["fast_mean"] - quality["plain_mean"], abs=0.02)
        assert quality["agree"] == (abs(quality["difference"]) <= quality["spread"])
    # per repeat and environment: the short and the full native run, torch's eager and
    # compiled ones; then the quality's five seeds, native
    per_repeat = [(True, None), (False, False), (False, True), (True, None)]
    assert paths == 2 * (repeats * per_repeat + [(True, None)])


RATIOS = {"training_over_floor": ("training_seconds", "floor_seconds"),
          "eager_over_plain": ("plain_seconds_extrapolated", "eager_seconds_extrapolated"),
          "short_over_plain": ("plain_seconds_extrapolated", "short_seconds_extrapolated"),
          "fast_over_plain": ("plain_seconds_extrapolated", "training_seconds"),
          "native_over_compiled": ("compiled_seconds", "training_seconds"),
          "five_over_one_seed": ("five_seeds_imitate_seconds", "imitate_seconds"),
          "products_over_floor": ("products_seconds", "floor_seconds"),
          "training_over_products": ("training_seconds", "products_seconds")}
"""Each ratio of the GAN benchmark's medians: (numerator, denominator)."""


def test_the_update_is_counted_layer_by_layer():
    """Pendulum: G is 3-32-32-1, D 4-32-32-1; CartPole: G 4-32-32-2, D 6-32-32-1."""
    pendulum = bench_gan.update_flops("Pendulum-v1", gan.default_config("Pendulum-v1"))
    g, d = 96 + 1024 + 32, 128 + 1024 + 32
    assert pendulum == 2 * (g + 2 * d + 2 * d + 2 * (d - 128) + 2 * d + g + (g - 96))
    cartpole = bench_gan.update_flops("CartPole-v1", gan.default_config("CartPole-v1"))
    g, d = 128 + 1024 + 64, 192 + 1024 + 32
    assert cartpole == 2 * (g + 2 * d + 2 * d + 2 * (d - 192) + 2 * d + g + (g - 128))


def test_the_products_alone_are_the_updates_own_shapes_each_into_its_output(monkeypatch):
    products = bench_gan.update_products("CartPole-v1", gan.default_config("CartPole-v1"))
    assert products[0] == (400, 4, 32) and (800, 6, 32) in products  # G's input, D's pairs
    assert (32, 800, 32) in products and (400, 32, 6) in products  # D's weights, its input
    calls = []
    multiply = torch.mm

    def counted(a, b, out):
        calls.append((a.shape[0], a.shape[1], b.shape[1]))
        assert b.shape[0] == a.shape[1] and out.shape == (a.shape[0], b.shape[1])
        return multiply(a, b, out=out)

    monkeypatch.setattr(bench_gan.torch, "mm", counted)
    seconds = bench_gan.products_seconds(products, updates=1_000, repeats=2)
    assert calls == products * 100 * 3  # a warm-up pass and two timed ones, 100 updates each
    assert seconds > 0


def test_times_keep_three_figures_so_short_runs_stay_above_zero():
    # a 2,000-sample run on a fast machine takes about a millisecond: two decimals made it 0
    assert bench_gan.figures(0.0012345) == 0.00123
    assert bench_gan.figures(103.27) == 103.0 and bench_gan.figures(7.371) == 7.37
