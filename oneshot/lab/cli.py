"""The command line: ``python -m oneshot SUBCOMMAND ...``, the arguments and nothing else.

Every subcommand takes ``--json`` and then prints one JSON object as the last
line of stdout.  Every failure that input or the machine can cause (a bad
argument or file, an unwritable or full output, a folder another run holds,
an environment that cannot be built) exits with status 2 and one line on
stderr, never a traceback; long work shows a progress bar on stderr.  Output
folders are checked, and claimed, before any work starts.
"""

import argparse
import importlib
import shlex
import signal
import sys
import threading
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import NoReturn

from oneshot.errors import OneshotError, first_line
from oneshot.protocol import (
    ALL_ENVIRONMENTS,
    ENVIRONMENTS,
    EPISODES,
    MAX_EPISODES,
    SAMPLES,
    TEST_SEED,
    VALIDATION_SEED,
    WINDOW,
)
from oneshot.storage.writing import json_text

# The parser reads only oneshot.protocol: --help and a bad argument answer before torch and
# gymnasium are imported (seconds), and an interruption or a failed import while they load
# falls inside main's handlers.  The subcommands import what they need when they run, and
# do it through oneshot.lab.runs, which holds their work.


class _Parser(argparse.ArgumentParser):
    """argparse, but a usage error is one line on stderr and exit status 2."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message}\n")


MAX_SEEDS = 1_000
"""Seeds trained as one batch: each holds two small networks and their Adam state."""
MAX_SAMPLES = 10**11
"""Iterations per seed: some days of training at today's speed."""
MAX_STEPS = 10**9
"""Environment steps of one TRPO or GAIL run."""


def _count(maximum: int) -> Callable[[str], int]:
    """An argparse type: an integer from 1 to ``maximum``."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
        if not 1 <= value <= maximum:
            raise argparse.ArgumentTypeError(f"{value} is outside 1..{maximum:,}")
        return value

    return parse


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
    parser.add_argument("--env", required=True, help="gymnasium environment id, e.g. CartPole-v1")
    parser.add_argument(
        "--policy", required=True, help="'random', 'expert' (the shipped expert) or a policy file"
    )
    parser.add_argument(
        "--episodes", type=_count(MAX_EPISODES), default=EPISODES, help="default: %(default)s"
    )
    parser.add_argument(
        "--seed", type=_seed, default=TEST_SEED,
        help="episode i starts from reset(seed=SEED+i); default: %(default)s, the test "
        f"episodes ({VALIDATION_SEED} on are the validation episodes)",
    )


def _run_evaluate(args: argparse.Namespace) -> dict:
    from oneshot.evaluate import evaluate
    from oneshot.lab.methods import load_policy

    policy = load_policy(args.policy, args.env, seed=args.seed)
    result = evaluate(args.env, policy, episodes=args.episodes, seed=args.seed, progress=True)
    print(f"{args.env} {args.policy}: {result.mean:.2f} +- {result.std:.2f} "
          f"over {args.episodes} episodes")
    return {"policy": args.policy, **result.summary()}


# --- expert -------------------------------------------------------------------


def _add_expert(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--env", required=True, help="gymnasium environment id")
    parser.add_argument("--seed", type=_seed, required=True, help="training seed")
    parser.add_argument(
        "--steps", type=_count(MAX_STEPS), help="environment steps (default: the tuned budget)"
    )
    parser.add_argument("--out", type=Path, required=True,
                        help="folder for expert.pt, curve.json and summary.json")
    parser.add_argument("--overwrite", action="store_true", help="replace an existing expert")


def _run_expert(args: argparse.Namespace) -> dict:
    from oneshot.lab import runs

    return runs.expert(args.env, args.seed, args.steps, args.out, args.overwrite,
                       args.command_line)

# --- demo ---------------------------------------------------------------------


def _add_demo(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--env", required=True, help="gymnasium environment id")
    parser.add_argument("--expert", help="expert checkpoint (default: the shipped expert)")
    parser.add_argument("--seed", type=_seed, required=True, help="reset seed of the episode")
    parser.add_argument("--out", type=Path, help="the .npz file to write")
    parser.add_argument("--overwrite", action="store_true",
                        help="replace an existing --out file (in one rename, once written)")
    parser.add_argument("--export-minari", type=Path, metavar="DIR",
                        help="also (or instead) write the episode as a Minari dataset in the "
                        "new folder DIR")


def _run_demo(args: argparse.Namespace) -> dict:
    from oneshot.lab import runs

    return runs.record_demo(args.env, args.expert, args.seed, args.out, args.overwrite,
                            args.export_minari, args.command_line)

# --- imitate ------------------------------------------------------------------


def _add_imitate(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--env", required=True, help="gymnasium environment id")
    parser.add_argument("--demo", help=DEMO_HELP)
    parser.add_argument("--method", choices=["gan", "bc"], default="gan",
                        help="the paper's GAN or behavioural cloning (default: %(default)s)")
    parser.add_argument("--window", type=_count(10**6), help="window length m (default: "
                        f"{WINDOW}, or the GAN's as the study chose it for --env: "
                        "oneshot.gan.CHOSEN)")
    parser.add_argument("--samples", type=_count(MAX_SAMPLES),
                        help=f"iterations per seed (default: {SAMPLES:,})")
    parser.add_argument("--seeds", type=_count(MAX_SEEDS), default=1,
                        help="train K seeds, SEED .. SEED+K-1, in one batched computation per "
                        "executor slot (default: 1)")
    parser.add_argument("--seed", type=_seed, required=True, help="first training seed")
    parser.add_argument("--out", type=Path, required=True, help="folder for the policies")
    parser.add_argument("--mirror", action="store_true",
                        help="add the demonstration's mirror image (chapter 6)")
    parser.add_argument("--overwrite", action="store_true",
                        help="replace a finished run; nothing is deleted: it is first moved, "
                        "whole, into the hidden folder OUT/.replaced-N")
    _add_executor(parser)


def _add_executor(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--executor", choices=["local", "serial", "ray"], default="local",
                        help="where the units of work run: this machine's cores, one at a "
                        "time in this process (serial), or a Ray cluster (default: %(default)s)")
    parser.add_argument("--address", help="with --executor ray: the cluster's address, "
                        "e.g. 10.0.0.5:6379 (default: start Ray on this machine)")


DEMO_HELP = ("demonstration: a .npz file, or minari:DIR for the first episode of a local "
             "Minari dataset (default: the shipped one)")


def _run_imitate(args: argparse.Namespace) -> dict:
    from oneshot.lab import runs, sweeps

    overrides = {k: v for k, v in {"window": args.window, "samples": args.samples}.items() if v}
    return runs.imitate(args.env, args.method, args.demo, args.seed, args.seeds, overrides,
                        args.mirror, args.out, args.overwrite,
                        sweeps.executor(args.executor, args.address), args.command_line)


# --- gail -----------------------------------------------------------------------


def _add_gail(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--env", required=True, help="gymnasium environment id")
    parser.add_argument("--demo", help=DEMO_HELP)
    parser.add_argument("--mirror", action="store_true",
                        help="add the demonstration's mirror image")
    parser.add_argument("--steps", type=_count(MAX_STEPS),
                        help="environment steps (default: the expert's budget)")
    parser.add_argument("--seed", type=_seed, required=True, help="training seed")
    parser.add_argument("--out", type=Path, required=True,
                        help="folder for policy.pt, curve.json and summary.json")
    parser.add_argument("--overwrite", action="store_true", help="replace an existing policy")


def _run_gail(args: argparse.Namespace) -> dict:
    from oneshot.lab import runs

    return runs.gail(args.env, args.demo, args.mirror, args.seed, args.steps, args.out,
                     args.overwrite, args.command_line)

# --- reproduce ------------------------------------------------------------------


def _add_reproduce(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--quick", action="store_true",
                        help="the same pipeline at a small budget; results are marked quick")
    parser.add_argument("--out", type=Path, help="output folder; an unfinished run resumes "
                        "(default: reproduction, or reproduction-quick with --quick)")
    parser.add_argument("--env", action="append", choices=list(ALL_ENVIRONMENTS),
                        help="environment (repeatable; default: the paper's, "
                        f"{' and '.join(ENVIRONMENTS)})")
    parser.add_argument("--retrain-expert", action="store_true",
                        help="train a new TRPO expert and demonstration instead of the shipped")
    _add_executor(parser)


def _run_reproduce(args: argparse.Namespace) -> dict:
    from oneshot.lab import reproduce, sweeps

    budget = reproduce.QUICK if args.quick else reproduce.FULL
    out = args.out = args.out or Path("reproduction-quick" if args.quick else "reproduction")
    envs = tuple(dict.fromkeys(args.env or reproduce.ENVIRONMENTS))
    results = reproduce.run(out, budget, envs, args.retrain_expert, args.command_line,
                            progress=True, executor=sweeps.executor(args.executor, args.address))
    tables = ["table1.md"] + (["table2.md"] if any(map(reproduce.timed, envs)) else [])
    print("\n".join((out / name).read_text() for name in tables))
    print(f"results in {out / 'results.json'}")
    return {"out": str(out), "quick": budget.quick,
            "table1": {env: {m: row["mean"] for m, row in entry["methods"].items()}
                       for env, entry in results["environments"].items()},
            "table2_minutes": {env: {m: t["minutes_mean"] for m, t in entry["timing"].items()}
                               for env, entry in results["environments"].items()}}


# --- dagger -------------------------------------------------------------------


def _add_dagger(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--env", action="append", choices=list(ALL_ENVIRONMENTS),
                        help="environment (repeatable; default: all three)")
    parser.add_argument("--out", type=Path, required=True,
                        help="output folder; an unfinished run resumes")
    parser.add_argument("--quick", action="store_true",
                        help="the same pipeline at a small budget; results are marked quick")
    parser.add_argument("--seeds", type=_count(MAX_SEEDS),
                        help="training seeds, from 1000 (default: 5, or 2 with --quick)")
    parser.add_argument("--iterations", type=_count(20),
                        help="DAgger iterations after BC; the labels double each one "
                        "(default: 4, or 2 with --quick)")
    parser.add_argument("--samples", type=_count(MAX_SAMPLES),
                        help="iterations of every refit (default: 2,000,000)")
    parser.add_argument("--episodes", type=_count(MAX_EPISODES),
                        help=f"test episodes per policy (default: {EPISODES})")
    _add_executor(parser)


def _run_dagger(args: argparse.Namespace) -> dict:
    from dataclasses import replace

    from oneshot.lab import dagger_runs, sweeps

    budget = dagger_runs.QUICK if args.quick else dagger_runs.FULL
    overrides = {name: getattr(args, name) for name in
                 ("seeds", "iterations", "samples", "episodes") if getattr(args, name)}
    budget = replace(budget, **overrides)
    envs = tuple(dict.fromkeys(args.env or dagger_runs.ENVIRONMENTS))
    results = dagger_runs.run(args.out, budget, envs, args.command_line, progress=True,
                              executor=sweeps.executor(args.executor, args.address))
    means = {env: {row["labels"]: round(row["mean"], 1) for row in entry["iterations"]}
             for env, entry in results["environments"].items()}
    for env_id, row in means.items():
        print(f"{env_id}: mean test return by expert labels {row}")
    print(f"results in {args.out / 'results.json'}")
    return {"out": str(args.out), "quick": budget.quick, "means": means}


# --- study --------------------------------------------------------------------


def _add_study(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", type=Path, required=True,
                        help="folder of per-variant results; an unfinished study resumes")
    parser.add_argument("--env", action="append", choices=list(ALL_ENVIRONMENTS),
                        help="environment to study (repeatable; default: all)")
    parser.add_argument("--seeds", type=_count(MAX_SEEDS),
                        help="training seeds per variant (default: 5, or 2 with --quick)")
    parser.add_argument("--part", choices=["defaults", "ablations"], default="defaults",
                        help="chapter 4's study of the defaults, or chapter 6's ablations "
                             "(default: %(default)s)")
    parser.add_argument("--quick", action="store_true", help="the same pipeline at a small "
                        "budget (iterations / 500, 5 episodes), for trying a cluster")
    _add_executor(parser)


def _run_study(args: argparse.Namespace) -> dict:
    from dataclasses import replace

    from oneshot.lab import sweeps
    from oneshot.lab.study import FULL_BUDGET, QUICK_BUDGET, VARIANTS, chosen_variant, run_study

    budget = QUICK_BUDGET if args.quick else FULL_BUDGET
    if args.seeds:
        budget = replace(budget, seeds=args.seeds)
    rows = run_study(args.out, args.env or list(VARIANTS), part=args.part, budget=budget,
                     executor=sweeps.executor(args.executor, args.address), progress=True,
                     command=args.command_line)
    for env_id, env_rows in rows.items():
        for row in env_rows:
            print(f"{env_id:12s} {row['name']:38s} mean {row['mean']:8.2f} "
                  f"(seeds: {', '.join(f'{m:.1f}' for m in row['seed_means'])})")
        if args.part == "defaults" and budget == FULL_BUDGET:
            chosen = chosen_variant(env_rows, env_id)
            print(f"{env_id}: chosen on the validation episodes: {chosen.name} "
                  f"{chosen.changes} (oneshot.gan.CHOSEN[{env_id!r}])")
    return {env_id: [{k: row[k] for k in ("name", "mean", "seed_means", "train_seconds")}
                     for row in env_rows] for env_id, env_rows in rows.items()}


# --- execute ------------------------------------------------------------------


def _add_execute(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("notebooks", type=Path, nargs="+",
                        help="chapters to execute; each is replaced by its executed version in "
                        "one rename, only once it has run to the end and been written in full")


def _run_execute(args: argparse.Namespace) -> dict:
    from oneshot.lab import runs

    return runs.execute(args.notebooks)

# --- stale --------------------------------------------------------------------


def _add_stale(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--results", type=Path, default=None,
                        help="the results folder (default: the book's, book/results)")


def _run_stale(args: argparse.Namespace) -> dict:
    from oneshot.lab import shipped, staleness

    folder = args.results or shipped.results_dir()
    if not folder.is_dir():
        raise OneshotError(f"{folder}: no such folder")
    stale = staleness.stale_results(folder)
    for entry in stale:
        why = entry.reason or "changed since: " + ", ".join(entry.changed)
        print(f"{entry.path.relative_to(folder)} ({entry.commit[:7]}): {why}")
    print(f"{len(stale)} stale result(s) in {folder}")
    return {"stale": [entry.path.relative_to(folder).as_posix() for entry in stale]}


# --- bench --------------------------------------------------------------------


def _add_bench(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("which", choices=["trpo", "gan"], help="what to measure")
    parser.add_argument("--repeats", type=_count(100), default=3,
                        help="runs per environment; the median is reported (default: %(default)s)")
    parser.add_argument("--samples", type=_count(MAX_SAMPLES), default=10_000_000,
                        help="gan: iterations per seed (default: %(default)s)")
    parser.add_argument("--env", help="trpo: time this TRPO against sb3-contrib's on this "
                        "environment instead of checking the paper's two against their targets")
    parser.add_argument("--steps", type=_count(MAX_STEPS),
                        help="trpo --env: steps each trainer runs (default: 50,000)")
    parser.add_argument("--fast", action="store_true",
                        help="trpo: time the fast trainer (oneshot.fast.trpo), each run beside "
                        "a short run of the plain one")


def _run_bench(args: argparse.Namespace) -> dict:
    from oneshot.lab import bench

    if args.which == "gan" and (args.env or args.steps or args.fast):
        raise OneshotError("--env, --steps and --fast are for bench trpo")
    if args.fast and args.env:
        raise OneshotError("--fast times the paper's two environments and Hopper, not --env")
    if args.which == "trpo" and args.steps and not args.env:
        raise OneshotError("--steps needs --env (the reference comparison)")
    if args.which == "trpo" and args.env:
        from oneshot.envs import env_spaces

        env_spaces(args.env)
        report = bench.bench_trpo_against_reference(
            args.env, args.steps or bench.REFERENCE_STEPS, repeats=args.repeats,
            progress=True, command=args.command_line)
        print(f"{args.env}, {report['steps']:,} steps: this TRPO median "
              f"{report['median_ours_steps_per_second']} steps/s, {report['reference']} "
              f"{report['median_reference_steps_per_second']} steps/s; ratio "
              f"x{report['median_speed_ratio']} (median of {args.repeats})")
        return report
    if args.which == "trpo":
        report = bench.bench_trpo(repeats=args.repeats, progress=True,
                                  command=args.command_line, fast=args.fast)
        for env_id, row in report["environments"].items():
            verdict = "meets" if row["meets_targets"] else "MISSES"
            speedup = (f" (over the first updates x{row['median_speedup']} the plain "
                       f"trainer's {row['median_plain_steps_per_second']})" if args.fast else "")
            print(f"{env_id}: median {row['median_steps_per_second']} steps/s{speedup} "
                  f"(target {row['target_steps_per_second']}), the environment alone "
                  f"{row['median_env_steps_per_second']} steps/s, ratio {row['median_env_ratio']} "
                  f"(target {row['target_env_ratio']}), {row['median_seconds']} s, "
                  f"return {row['median_eval_mean']} (target {row['target_eval_mean']}): "
                  f"{verdict}")
        return report
    from oneshot.lab import bench_gan

    report = bench_gan.bench_gan(repeats=args.repeats, samples=args.samples, progress=True,
                                 command=args.command_line)
    for env_id, entry in report["environments"].items():
        row, quality = entry["median"], entry["quality"]
        missed = [name for name, met in row["meets"].items() if not met]
        print(f"{env_id}, {args.samples:,} samples per seed: floor {row['floor_seconds']} s, "
              f"the products alone {row['products_seconds']} s; "
              f"training {row['training_seconds']} s (x{row['training_over_floor']} the floor, "
              f"{row['package_wait_seconds']} s waiting for the update, "
              f"{row['cold_compile_seconds']} s to build it cold; compiled in torch "
              f"{row['compiled_seconds']} s); imitate "
              f"{row['imitate_seconds']} s, five seeds {row['five_seeds_imitate_seconds']} s "
              f"(x{row['five_over_one_seed']}); plain {row['plain_seconds_extrapolated']} s, "
              f"a short run x{row['short_over_plain']} it; returns fast {quality['fast_mean']}, "
              f"plain {quality['plain_mean']}; "
              + (f"MISSES {', '.join(missed)}" if missed else "meets every target"))
    return report


RESUMABLE = ("reproduce", "study", "imitate", "dagger")
"""The commands that run through ``oneshot.lab.sweeps`` and resume where they stopped."""


# --- the table of subcommands -------------------------------------------------


_COMMANDS: dict[str, tuple[str, Callable, Callable]] = {
    "expert": ("train a TRPO expert on an environment", _add_expert, _run_expert),
    "demo": ("record one expert episode as a demonstration", _add_demo, _run_demo),
    "imitate": ("train the paper's GAN (or BC) on one demonstration", _add_imitate,
                _run_imitate),
    "gail": ("imitate one demonstration by GAIL, acting without a reward", _add_gail,
             _run_gail),
    "evaluate": ("evaluate a policy over N seeded episodes", _add_evaluate, _run_evaluate),
    "reproduce": ("reproduce the paper's Tables 1 and 2", _add_reproduce, _run_reproduce),
    "dagger": ("DAgger: BC on one demonstration, then the expert labels the learner's "
               "states", _add_dagger, _run_dagger),
    "execute": ("execute chapters in place, as nbval runs them",
                _add_execute, _run_execute),
    "study": ("run the study behind the GAN's defaults, or chapter 6's ablations", _add_study,
              _run_study),
    "bench": ("measure speed and quality against the targets", _add_bench, _run_bench),
    "stale": ("list the committed results the code has moved past", _add_stale, _run_stale),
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
    argv = list(sys.argv[1:] if argv is None else argv)
    args = None  # until parsed: argparse's own errors exit 2 from parse_args, in one line
    try:
        args = build_parser().parse_args(argv)
        args.command_line = "python -m oneshot " + shlex.join(argv)
        if args.command != "execute":  # the one subcommand that runs without torch
            with _interrupt_deferred():
                # numpy first: its OpenBLAS, which exits the process when it cannot
                # allocate its buffers, then loads before torch has taken the address
                # space, and a small ulimit -v fails in torch's import, as one line
                for name in ("numpy", "torch"):
                    importlib.import_module(name)
        summary = args.run(args)
    except OneshotError as error:
        return _fail(args, str(error))
    except OSError as error:  # unwritable, read-only or full: the machine, not a bug
        # a write that fails on a full disk names no file; the output it was writing does
        where = error.filename if error.filename is not None else _destination(args)
        return _fail(args, (f"{where}: " if where else "") + str(error.strerror or error))
    except MemoryError:
        return _fail(args, "out of memory; ask for fewer seeds, episodes or samples")
    except ImportError as error:  # torch's libraries fail to load under a small ulimit -v
        return _fail(args, f"cannot load {error.name or 'a library'} ({first_line(error)}); "
                     "is memory limited (ulimit -v) or the installation broken?")
    except KeyboardInterrupt:
        return _interrupted(args.command if args else None)
    if args.json:
        print(json_text(summary))
    return 0


@contextmanager
def _interrupt_deferred() -> Iterator[None]:
    """Ctrl-C held back until the block ends, then raised.  A KeyboardInterrupt raised
    inside torch's C++ initialisation cannot pass through it: the process is terminated
    (SIGABRT, 'pybind11::error_already_set'), with no line of ours."""
    if (threading.current_thread() is not threading.main_thread()
            or signal.getsignal(signal.SIGINT) is not signal.default_int_handler):
        yield  # no signal handlers off the main thread; an ignored Ctrl-C stays ignored
        return
    received = []
    previous = signal.signal(signal.SIGINT, lambda *_: received.append(True))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
    if received:
        raise KeyboardInterrupt


def _interrupted(command: str | None) -> int:
    """Say that Ctrl-C stopped ``command`` (None: before it was known); the exit status."""
    if command is None:
        print("oneshot: interrupted", file=sys.stderr)
    else:
        again = ("run the same command again to resume" if command in RESUMABLE
                 else "finished files are complete, nothing is half-written")
        print(f"oneshot {command}: interrupted; {again}", file=sys.stderr)
    return 130


def _destination(args: argparse.Namespace | None) -> str:
    """What the command writes, for an error that names no file; empty if it writes nothing."""
    outputs = [getattr(args, name, None) for name in ("out", "export_minari")]
    return " or ".join(str(path) for path in outputs if path is not None)


def _fail(args: argparse.Namespace | None, message: str) -> int:
    command = "oneshot" if args is None else f"oneshot {args.command}"
    print(f"{command}: error: {_printable(message.strip())}", file=sys.stderr)
    return 2


def _printable(text: str) -> str:
    """``text`` on one line that any stream can print: control characters (a newline in a
    path) escaped as ``repr`` escapes them, and a file name's undecodable bytes, which
    Python holds as lone surrogates, as ``\\xNN``."""
    return "".join(char if char.isprintable()
                   else f"\\x{ord(char) - 0xDC00:02x}" if "\udc80" <= char <= "\udcff"
                   else char.encode("unicode_escape").decode("ascii") for char in text)
