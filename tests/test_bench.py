"""The benchmark against sb3-contrib's TRPO, at a size a test affords."""

import statistics

import pytest

from oneshot.fast import gan as fast_gan
from oneshot.lab import bench, cli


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


def test_reference_options_belong_to_bench_trpo(capsys):
    assert cli.main(["bench", "gan", "--env", "Hopper-v5"]) == 2
    assert cli.main(["bench", "trpo", "--steps", "100"]) == 2
    assert cli.main(["bench", "trpo", "--env", "NoSuchEnv-v0"]) == 2
    errors = capsys.readouterr().err.strip().splitlines()
    assert len(errors) == 3 and "--env and --steps are for bench trpo" in errors[0]
    assert "--steps needs --env" in errors[1] and "NoSuchEnv-v0" in errors[2]


@pytest.mark.slow
def test_the_gan_benchmark_reports_every_run_and_derives_its_ratios_from_its_medians(
        monkeypatch):
    # What only a long budget makes affordable stands in here: compilation (timed by
    # test_fast's compiled runs) and the cold compile in a fresh process are skipped, each
    # policy is scored on 3 test episodes, not 100, and five seeds train on one thread (on
    # a machine that others share, two threads can take ten times as long)
    monkeypatch.setattr(bench, "cores", lambda: 1)
    train = fast_gan.train
    monkeypatch.setattr(fast_gan, "train", lambda *args, **kwargs: train(
        *args, **{**kwargs, "compile": False}))
    monkeypatch.setattr(bench, "cold_compile_seconds", lambda env_id: 42.0)
    scored = bench.evaluate
    monkeypatch.setattr(bench, "evaluate", lambda env_id, policy: scored(env_id, policy, 3))
    samples, repeats = 60_000, 3
    report = bench.bench_gan(repeats=repeats, samples=samples, plain_samples=2_000,
                             quality_samples=400, command="test")
    assert report["benchmark"] == "gan" and report["provenance"]["command"] == "test"
    assert report["targets"] == bench.GAN_TARGETS and report["five_seed_threads"] == 1
    assert set(report["environments"]) == {"CartPole-v1", "Pendulum-v1"}
    for env_id, found in report["environments"].items():
        runs, row = found["runs"], found["median"]
        assert len(runs) == repeats, env_id
        for key in runs[0]:
            assert row[key] == statistics.median(run[key] for run in runs), key
        assert all(run["one_seed_seconds"] > 0 for run in runs)
        for ratio, (top, bottom) in RATIOS.items():
            assert row[ratio] == pytest.approx(row[top] / row[bottom], abs=0.005), ratio
        per_1e7 = 10_000_000 / samples
        assert row["meets"] == {
            "one_seed_seconds": row["one_seed_seconds"] * per_1e7
            <= bench.GAN_TARGETS["one_seed_seconds"],
            "speedup_vs_plain_loop": row["speedup_vs_plain_loop"]
            >= bench.GAN_TARGETS["speedup_vs_plain_loop"],
            "five_over_one_seed": row["five_over_one_seed"]
            <= bench.GAN_TARGETS["five_over_one_seed"],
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


RATIOS = {"speedup_vs_plain_loop": ("plain_loop_seconds_extrapolated", "one_seed_seconds"),
          "speedup_vs_plain_trainer": ("plain_trainer_seconds_extrapolated", "one_seed_seconds"),
          "five_over_one_seed": ("five_seeds_seconds", "one_seed_seconds")}
"""Each ratio of the GAN benchmark's medians: (numerator, denominator)."""
