"""The command line, run as a reader runs it: a subprocess."""

import json
import subprocess
import sys

import pytest

from oneshot.fast import gan as fast_gan
from oneshot.lab import cli
from oneshot.lab.cli import build_parser


def run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "oneshot", *args], capture_output=True, text=True, timeout=300
    )


@pytest.mark.slow
def test_evaluate_random_cartpole_prints_json_with_100_returns():
    result = run("evaluate", "--env", "CartPole-v1", "--policy", "random", "--episodes", "100",
                 "--json")
    assert result.returncode == 0, result.stderr
    summary = json.loads(result.stdout.strip().splitlines()[-1])
    assert summary["env"] == "CartPole-v1"
    assert summary["evaluation_seeds"] == {"first": 1_000_000, "count": 100}  # the test set
    assert len(summary["returns"]) == 100
    assert 10 < summary["mean"] < 50  # a random CartPole policy lasts about 22 steps
    assert set(summary) >= {"env", "evaluation_seeds", "mean", "std", "returns"}


@pytest.mark.parametrize(
    ("args", "words"),
    [
        (["evaluate", "--env", "NoSuchEnv-v0", "--policy", "random"], "NoSuchEnv-v0"),
        (["evaluate", "--env", "CartPole-v1", "--policy", "random", "--episodes", "0"],
         "outside 1.."),
        (["evaluate", "--env", "CartPole-v1", "--policy", "random", "--episodes", "x"],
         "not an integer"),
        (["evaluate", "--env", "CartPole-v1", "--policy", "random", "--seed", "-1"], "seed"),
        (["evaluate", "--env", "CartPole-v1", "--policy", "missing.pt"], "missing.pt"),
        (["evaluate", "--policy", "random"], "--env"),
        (["nosuchcommand"], "invalid choice"),
        (["reproduce", "--env", "Acrobot-v1"], "invalid choice"),
        (["bench", "gan", "--samples", "0"], "outside 1.."),
        (["study", "--out", "x", "--seeds", "-3"], "outside 1.."),
        (["study", "--out", "x", "--part", "everything"], "invalid choice"),
        (["gail", "--env", "CartPole-v1", "--seed", "0", "--steps", "0", "--out", "x"],
         "outside 1.."),
        (["gail", "--env", "CartPole-v1", "--seed", "0", "--demo", "missing.npz", "--out", "x"],
         "missing.npz"),
        (["gail", "--env", "Acrobot-v1", "--seed", "0", "--mirror", "--out", "x"], "Acrobot-v1"),
        ([], "COMMAND"),
    ],
)
def test_bad_arguments_exit_2_with_one_line(capsys, args, words):
    try:
        status = cli.main(args)
    except SystemExit as exit:  # argparse's own errors end the process
        status = exit.code
    assert status == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1, lines
    assert words in lines[0]


@pytest.mark.parametrize(("args", "words"), [
    (["evaluate", "--env", "NoSuchEnv-v0", "--policy", "random"], "NoSuchEnv-v0"),
    (["evaluate", "--env", "CartPole-v1", "--policy", "random", "--episodes", "0"], "outside 1.."),
    (["gail", "--env", "CartPole-v1", "--seed", "0", "--demo", "missing.npz", "--out", "x"],
     "missing.npz"),
])
@pytest.mark.slow
def test_bad_arguments_in_a_process_of_their_own_give_no_traceback(args, words):
    result = run(*args)  # the same as above, as a reader's shell sees it
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert words in lines[0] and "Traceback" not in result.stderr


def test_every_subcommand_has_help_and_json():
    parser = build_parser()
    commands = parser._subparsers._group_actions[0].choices
    assert set(commands) == {"expert", "demo", "imitate", "gail", "evaluate", "reproduce", "dagger",
                             "study", "execute", "bench", "stale"}
    for name, sub in commands.items():
        assert sub.description, name
        assert "--json" in sub.format_help(), name


@pytest.mark.slow
def test_expert_then_demo_then_evaluate(tmp_path):
    out = tmp_path / "expert"
    result = run("expert", "--env", "CartPole-v1", "--seed", "1", "--steps", "4096", "--out",
                 str(out), "--json")
    assert result.returncode == 0, result.stderr
    summary = json.loads(result.stdout.strip().splitlines()[-1])
    assert summary["steps"] == 4096 and summary["evaluation_seeds"]["count"] == 100
    assert set(summary["provenance"]) >= {"git_commit", "git_dirty", "cpu", "command"}
    assert {p.name for p in out.iterdir()} == {"expert.pt", "curve.json", "summary.json"}
    again = run("expert", "--env", "CartPole-v1", "--seed", "1", "--steps", "4096", "--out",
                str(out))
    assert again.returncode == 2 and "--overwrite" in again.stderr

    demo = tmp_path / "demo.npz"
    result = run("demo", "--env", "CartPole-v1", "--expert", str(out / "expert.pt"), "--seed", "5",
                 "--out", str(demo), "--json")
    assert result.returncode == 0, result.stderr
    from oneshot.demos import Demonstration

    loaded = Demonstration.load(demo, "CartPole-v1")
    assert loaded.seed == 5 and "demo --env CartPole-v1" in loaded.provenance["command"]

    result = run("evaluate", "--env", "CartPole-v1", "--policy", str(out / "expert.pt"), "--json")
    assert result.returncode == 0, result.stderr
    # the saved expert, reloaded, scores exactly what training reported on the same 100 seeds
    assert json.loads(result.stdout.splitlines()[-1])["mean"] == summary["eval_mean"]


@pytest.mark.parametrize(
    ("args", "words"),
    [
        (["demo", "--env", "CartPole-v1", "--expert", "nope.pt", "--seed", "0", "--out", "x.npz"],
         "nope.pt does not exist"),
        (["expert", "--env", "CartPole-v1", "--seed", "0", "--steps", "-5", "--out", "x"],
         "outside 1.."),
        (["evaluate", "--env", "MountainCar-v0", "--policy", "expert"], "no shipped expert"),
    ],
)
@pytest.mark.slow
def test_bad_expert_and_demo_arguments(args, words):
    result = run(*args)
    assert result.returncode == 2 and words in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1


@pytest.mark.slow
def test_gail_trains_saves_and_the_policy_evaluates(tmp_path):
    result = run("gail", "--env", "CartPole-v1", "--seed", "0", "--steps", "2048", "--mirror",
                 "--out", str(tmp_path), "--json")
    assert result.returncode == 0, result.stderr
    summary = json.loads(result.stdout.strip().splitlines()[-1])
    assert summary["steps"] == 2048 and summary["mirror"] is True
    evaluated = run("evaluate", "--env", "CartPole-v1", "--policy", str(tmp_path / "policy.pt"),
                    "--json")
    assert evaluated.returncode == 0, evaluated.stderr
    assert json.loads(evaluated.stdout.strip().splitlines()[-1])["mean"] == summary["eval_mean"]



@pytest.mark.slow
def test_imitate_trains_a_batch_of_seeds_per_core_and_saves_each_seeds_policy(tmp_path):
    import torch

    from oneshot import gan, generator
    from oneshot.demos import Demonstration
    from oneshot.lab import shipped
    from oneshot.lab.provenance import cores

    out = tmp_path / "gan"
    result = run("imitate", "--env", "CartPole-v1", "--samples", "2000", "--seeds", "3", "--seed",
                 "3", "--out", str(out), "--json")
    assert result.returncode == 0, result.stderr
    summary = json.loads(result.stdout.strip().splitlines()[-1])
    assert summary["seeds"] == [3, 4, 5] and summary["samples"] == 2000
    assert summary["units"] == min(cores(), 3)
    # the C update's wait (its build, or its loading) is reported apart from training
    assert 0 <= summary["compile_seconds"] < 30
    assert summary["training_seconds"] == pytest.approx(
        summary["seconds"] - summary["compile_seconds"], abs=0.02)
    if summary["units"] > 1:  # one unit runs in the driver, without a bar over units
        assert "imitate: 100%" in result.stderr  # the progress bar over units
    demo = Demonstration.load(shipped.demo_path("CartPole-v1"), "CartPole-v1")
    states = torch.as_tensor(demo.observations)
    config = gan.default_config("CartPole-v1", samples=2000)
    # each unit's seeds, on one thread as each unit trains: the same numbers exactly
    groups = [[3, 4], [5]] if cores() >= 2 else [[3, 4, 5]]
    for group in groups:
        trained = fast_gan.train(config, demo, group, threads=1)
        for k, seed in enumerate(group):
            saved = generator.load_policy(out / f"policy_seed{seed}.pt", "CartPole-v1")
            with torch.no_grad():
                assert torch.equal(saved.generator(states), trained.policy(k).generator(states))
    again = ["imitate", "--env", "CartPole-v1", "--samples", "2000", "--seeds", "3", "--seed", "3",
             "--out", str(out)]
    assert cli.main(again) == 2  # a finished run is not redone
