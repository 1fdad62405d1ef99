"""The command line: ``python -m oneshot SUBCOMMAND ...``.

Every subcommand takes ``--json`` and then prints one JSON object as the last
line of stdout.  A bad argument or input file exits with status 2 and one line
on stderr, never a traceback; long work shows a progress bar on stderr.
"""

import argparse
import json
import sys
from collections.abc import Callable, Sequence

from oneshot.errors import OneshotError


class _Parser(argparse.ArgumentParser):
    """argparse, but a usage error is one line on stderr and exit status 2."""

    def error(self, message: str) -> None:
        self.exit(2, f"{self.prog}: error: {message}\n")


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"{value} is not a positive integer")
    return value


def _seed(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if not 0 <= value < 2**32:
        raise argparse.ArgumentTypeError(f"seed {value} is outside 0..2**32-1")
    return value


# --- evaluate ---------------------------------------------------------------


def _add_evaluate(parser: argparse.ArgumentParser) -> None:
    from oneshot.evaluate import EPISODES, EVALUATION_SEED

    parser.add_argument("--env", required=True, help="gymnasium environment id, e.g. CartPole-v1")
    parser.add_argument(
        "--policy", required=True, help="'random', 'expert' (the shipped expert) or a policy file"
    )
    parser.add_argument(
        "--episodes", type=_positive_int, default=EPISODES, help="default: %(default)s"
    )
    parser.add_argument(
        "--seed", type=_seed, default=EVALUATION_SEED,
        help="episode i starts from reset(seed=SEED+i); default: %(default)s",
    )


def _run_evaluate(args: argparse.Namespace) -> dict:
    from oneshot.evaluate import evaluate
    from oneshot.policies import load_policy

    policy = load_policy(args.policy, args.env, seed=args.seed)
    result = evaluate(args.env, policy, episodes=args.episodes, seed=args.seed, progress=True)
    print(f"{args.env} {args.policy}: {result.mean:.2f} +- {result.std:.2f} "
          f"over {args.episodes} episodes")
    return {"policy": args.policy, **result.summary()}


# --- the table of subcommands -------------------------------------------------


def _not_yet(name: str) -> Callable[[argparse.Namespace], dict]:
    def run(args: argparse.Namespace) -> dict:
        raise OneshotError(f"'{name}' is not available in this version of oneshot")

    return run


_COMMANDS: dict[str, tuple[str, Callable, Callable]] = {
    "expert": ("train a TRPO expert on an environment", lambda p: None, _not_yet("expert")),
    "demo": ("record one expert episode as a demonstration", lambda p: None, _not_yet("demo")),
    "imitate": ("train the paper's GAN on one demonstration", lambda p: None, _not_yet("imitate")),
    "evaluate": ("evaluate a policy over N seeded episodes", _add_evaluate, _run_evaluate),
    "reproduce": ("reproduce the paper's Tables 1 and 2", lambda p: None, _not_yet("reproduce")),
    "bench": ("measure speed against the targets", lambda p: None, _not_yet("bench")),
}


def build_parser() -> argparse.ArgumentParser:
    """The ``oneshot`` parser with one subparser per command."""
    parser = _Parser(prog="oneshot", description=__doc__.splitlines()[0])
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name, (summary, add_arguments, run) in _COMMANDS.items():
        sub = commands.add_parser(name, help=summary, description=summary)
        add_arguments(sub)
        sub.add_argument(
            "--json", action="store_true", help="print a JSON summary as the last line"
        )
        sub.set_defaults(run=run)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run one subcommand; return the process exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        summary = args.run(args)
    except OneshotError as error:
        print(f"oneshot {args.command}: error: {error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"oneshot {args.command}: interrupted", file=sys.stderr)
        return 130
    if args.json:
        print(json.dumps(summary))
    return 0
