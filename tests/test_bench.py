"""The benchmark against sb3-contrib's TRPO, at a size a test affords."""

from oneshot.lab import bench, cli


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
