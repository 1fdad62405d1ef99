"""The command line, run as a reader runs it: a subprocess."""

import json
import subprocess
import sys

import pytest

from oneshot.cli import build_parser


def run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "oneshot", *args], capture_output=True, text=True, timeout=300
    )


def test_evaluate_random_cartpole_prints_json_with_100_returns():
    result = run("evaluate", "--env", "CartPole-v1", "--policy", "random", "--episodes", "100",
                 "--json")
    assert result.returncode == 0, result.stderr
    summary = json.loads(result.stdout.strip().splitlines()[-1])
    assert summary["env"] == "CartPole-v1" and summary["episodes"] == 100
    assert len(summary["returns"]) == 100
    assert 10 < summary["mean"] < 50  # a random CartPole policy lasts about 22 steps
    assert set(summary) >= {"env", "episodes", "mean", "std", "returns"}


@pytest.mark.parametrize(
    ("args", "words"),
    [
        (["evaluate", "--env", "NoSuchEnv-v0", "--policy", "random"], "NoSuchEnv-v0"),
        (["evaluate", "--env", "CartPole-v1", "--policy", "random", "--episodes", "0"],
         "positive integer"),
        (["evaluate", "--env", "CartPole-v1", "--policy", "random", "--episodes", "x"],
         "not an integer"),
        (["evaluate", "--env", "CartPole-v1", "--policy", "random", "--seed", "-1"], "seed"),
        (["evaluate", "--env", "CartPole-v1", "--policy", "missing.pt"], "missing.pt"),
        (["evaluate", "--policy", "random"], "--env"),
        (["nosuchcommand"], "invalid choice"),
        ([], "COMMAND"),
    ],
)
def test_bad_arguments_exit_2_with_one_line(args, words):
    result = run(*args)
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert words in lines[0] and "Traceback" not in result.stderr


def test_every_subcommand_has_help_and_json():
    parser = build_parser()
    commands = parser._subparsers._group_actions[0].choices
    assert set(commands) == {"expert", "demo", "imitate", "evaluate", "reproduce", "bench"}
    for name, sub in commands.items():
        assert sub.description, name
        assert "--json" in sub.format_help(), name
