"""The command line: ``python -m oneshot SUBCOMMAND ...``.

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
from typing import TYPE_CHECKING

from oneshot.errors import OneshotError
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
from oneshot.storage.writing import (
    check_replaceable,
    claim_folder,
    json_text,
    writable_folder,
    write_json,
)

# The parser reads only oneshot.protocol: --help and a bad argument answer before torch and
# gymnasium are imported (seconds), and an interruption or a failed import while they load
# falls inside main's handlers.  The subcommands import what they need when they run.
if TYPE_CHECKING:
    from oneshot.demos import Demonstration


class _Parser(argparse.ArgumentParser):
    """argparse, but a usage error is one line on stderr and exit status 2."""

    def error(self, message: str) -> None:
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
    from oneshot.lab.methods import train_expert
    from oneshot.lab.provenance import run_record

    result, evaluation = train_expert(args.env, args.seed, args.steps, args.out / "expert.pt",
                                      {"command": args.command_line}, progress=True)
    summary = {
        "env": args.env, "seed": args.seed, "steps": result.steps,
        "seconds": round(result.seconds, 2),
        "steps_per_second": round(result.steps / result.seconds),
        "evaluation_seeds": evaluation.seeds, "eval_mean": evaluation.mean,
        "eval_std": evaluation.std, "provenance": run_record(args.command_line),
    }
    write_json(args.out / "curve.json", result.curve)
    write_json(args.out / "summary.json", summary)
    print(f"{args.env}: {result.steps} steps in {result.seconds:.1f} s; deterministic return "
          f"{evaluation.mean:.2f} +- {evaluation.std:.2f} over {len(evaluation.returns)} episodes")
    return summary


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
    from oneshot import trpo
    from oneshot.demos import record_demonstration
    from oneshot.lab import shipped

    if args.out is None and args.export_minari is None:
        raise OneshotError("say where the demonstration goes: --out FILE.npz, "
                           "--export-minari DIR, or both")
    if args.out is not None:
        check_replaceable(args.out)
        if args.out.exists() and not args.overwrite:
            raise OneshotError(f"{args.out} exists; pass --overwrite to replace it")
        writable_folder(args.out.parent)
    if args.export_minari is not None:  # before the episode is played, not after
        from oneshot.lab.datasets import check_new_folder

        check_new_folder(args.export_minari)
    path = args.expert or str(shipped.expert_dir(args.env).relative_to(shipped.DATA.parent.parent)
                              / "expert.pt")
    expert = trpo.load_expert(
        args.expert or shipped.expert_dir(args.env) / "expert.pt", args.env
    )
    from oneshot.lab.provenance import demonstration_record

    demo = record_demonstration(args.env, expert, args.seed, provenance={
        **demonstration_record(args.command_line), "policy": f"TRPO expert {path}",
        "expert": expert.provenance,
    })
    written = []
    if args.out is not None:
        demo.save(args.out)
        written.append(str(args.out))
    if args.export_minari is not None:
        from oneshot.lab.datasets import export_minari

        export_minari([demo], args.export_minari)
        written.append(f"the Minari dataset {args.export_minari}")
    print(f"{args.env}: recorded {len(demo)} pairs from reset(seed={args.seed}), "
          f"return {demo.total_return:.2f}, saved to {' and '.join(written)}")
    return {"env": args.env, "seed": args.seed, "length": len(demo),
            "return": demo.total_return, "out": None if args.out is None else str(args.out),
            "minari": None if args.export_minari is None else str(args.export_minari)}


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
                        help="where the units of work run: this machine's cores, or a Ray "
                        "cluster (default: %(default)s)")
    parser.add_argument("--address", help="with --executor ray: the cluster's address, "
                        "e.g. 10.0.0.5:6379 (default: start Ray on this machine)")


DEMO_HELP = ("demonstration: a .npz file, or minari:DIR for the first episode of a local "
             "Minari dataset (default: the shipped one)")


def _demonstration(args: argparse.Namespace) -> tuple[str, "Demonstration"]:
    """The --demo file or Minari dataset, or the shipped demonstration."""
    from oneshot.demos import Demonstration
    from oneshot.lab import shipped
    from oneshot.lab.datasets import PREFIX, load_minari

    if args.demo and args.demo.startswith(PREFIX):
        folder = args.demo.removeprefix(PREFIX)
        if not folder:
            raise OneshotError(f"--demo {args.demo}: name the dataset folder after {PREFIX}")
        return args.demo, load_minari(folder, args.env)[0]
    demo_path = args.demo or shipped.demo_path(args.env)
    return str(demo_path), Demonstration.load(demo_path, env_id=args.env)


def _run_imitate(args: argparse.Namespace) -> dict:
    import time

    import numpy as np

    from oneshot.imitation import check_demonstrations
    from oneshot.lab import methods, sweeps
    from oneshot.storage.writing import set_aside
    from oneshot.symmetry import mirror

    if args.seed + args.seeds > 2**32:
        raise OneshotError(f"seeds {args.seed}..{args.seed + args.seeds - 1} pass 2**32 - 1")
    demo_path, demo = _demonstration(args)
    overrides = {k: v for k, v in {"window": args.window, "samples": args.samples}.items() if v}
    method = args.method + ("+mirror" if args.mirror else "")
    # what a unit would find only in a worker, found here: a failed unit's advice, to run
    # the same command again, cannot help with a window longer than the demonstration
    check_demonstrations(demo, args.env, methods.imitation_config(method, args.env,
                                                                  overrides)["window"])
    if args.mirror:
        mirror(args.env)
    seeds = list(range(args.seed, args.seed + args.seeds))
    outputs = [*(f"policy_seed{seed}.pt" for seed in seeds), "curves.json", "summary.json"]
    provenance = {"command": args.command_line, "demo": str(demo_path)}
    start = time.perf_counter()
    with sweeps.Sweep(args.out, sweeps.executor(args.executor, args.address),
                      progress=True, command=args.command_line) as sweep:
        _refuse_half_set_aside(args.out, args.overwrite)
        if (args.out / outputs[-1]).exists() and not args.overwrite:
            raise OneshotError(f"{args.out / outputs[-1]} exists; pass --overwrite to replace it")
        for name in outputs:
            check_replaceable(args.out / name)
        # as many batched groups of seeds as the executor runs units at once
        groups = [group.tolist() for group in
                  np.array_split(seeds, min(len(seeds), sweep.slots))]
        units = [methods.imitation_unit(
            f"units/seeds{group[0]}-{group[-1]}", method, args.env, demo, group, overrides,
            [f"policy_seed{seed}.pt" for seed in group], None, provenance) for group in groups]
        if args.overwrite:  # before the new run writes anything, so that no file mixes in
            replaced = set_aside(args.out, _replaced(args.out, units))
            if replaced:
                print(f"{args.out}: what the new run replaces is set aside in {replaced}")
        _refuse_other_groups(args.out, units)
        records = list(sweep.run(units, desc="imitate").values())
        seconds = sum(record["seconds"] for record in records)
        compiling = sum(record["compile_seconds"] for record in records)
        samples = records[0]["samples"]
        summary = {
            "env": args.env, "method": args.method, "seeds": seeds, "samples": samples,
            "seconds": round(seconds, 2), "compile_seconds": round(compiling, 2),
            "training_seconds": round(seconds - compiling, 2),
            "samples_per_second": round(samples * len(seeds) / (seconds - compiling)),
            "wall_seconds": round(time.perf_counter() - start, 2), "units": len(units),
            "config": records[0]["config"], "demo": str(demo_path), "mirror": args.mirror,
            "policies": [str(args.out / name) for name in outputs[:-2]],
            "command": args.command_line,
        }
        write_json(args.out / "curves.json", [c for record in records for c in record["curves"]])
        write_json(args.out / "summary.json", summary)
    compiled = f", {compiling:.1f} s of it compiling" if compiling else ""
    print(f"{args.env} {args.method}: {len(seeds)} seed(s) x {samples} samples in "
          f"{seconds:.1f} s of training in {len(units)} unit(s){compiled}; policies in {args.out}")
    return summary


def _refuse_half_set_aside(folder: Path, overwrite: bool) -> None:
    """A run that an interrupted --overwrite was setting aside is finished by --overwrite alone."""
    from oneshot.storage.writing import SETTING_ASIDE

    if (folder / SETTING_ASIDE).exists() and not overwrite:
        raise OneshotError(f"{folder / SETTING_ASIDE} holds a run an interrupted "
                           "--overwrite was setting aside; pass --overwrite to finish")


def _replaced(out: Path, units: list) -> list[str]:
    """What ``imitate --overwrite`` sets aside: a finished run whole, its summary first; of an
    unfinished run, all but the records of these very units and their policies, which resume
    (so that an overwrite killed half-way resumes, by the same command or the plain one)."""
    from oneshot.lab.sweeps import read_record
    from oneshot.storage.writing import SETTING_ASIDE

    finished = any((place / "summary.json").exists() for place in (out, out / SETTING_ASIDE))
    keys = {f"{unit.name}.json": unit.key for unit in units}
    kept: list[str] = []
    vouched: set[str] = set()
    for path in sorted((out / "units").glob("*.json")):
        name = path.relative_to(out).as_posix()
        try:
            meta = read_record(path)["unit"]
        except OneshotError:  # unreadable: it cannot resume, so it goes too
            continue
        if not finished and meta.get("key") == keys.get(name):
            kept.append(name)
            vouched |= set(meta.get("files") or {})
    records = ([path.relative_to(out).as_posix() for path in sorted((out / "units").iterdir())
                if path.relative_to(out).as_posix() not in kept] if kept else ["units"])
    policies = [path.name for path in sorted(out.glob("policy_seed*.pt"))
                if path.name not in vouched]
    return ["summary.json", "curves.json", *records, *policies]


def _refuse_other_groups(out: Path, units: list) -> None:
    """A folder holding seed groups of another split (another executor's slots) is refused."""
    planned = {f"{unit.name.split('/')[-1]}.json" for unit in units}
    others = sorted(path.name for path in (out / "units").glob("seeds*.json")
                    if path.name not in planned)
    if others:
        raise OneshotError(f"{out / 'units'} holds seed groups of another split ({others[0]}): "
                           "resume with the same executor, or use another --out")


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
    from oneshot.lab.methods import train_gail
    from oneshot.lab.provenance import run_record
    from oneshot.symmetry import augment, mirror

    demo_path, demo = _demonstration(args)
    demos = augment([demo], mirror(args.env)) if args.mirror else [demo]
    result, evaluation = train_gail(args.env, demos, args.seed, args.steps,
                                    args.out / "policy.pt",
                                    {"command": args.command_line, "demo": str(demo_path)},
                                    progress=True)
    agent = result.agent
    summary = {
        "env": args.env, "seed": args.seed, "steps": agent.steps,
        "seconds": round(agent.seconds, 2), "demo": str(demo_path), "mirror": args.mirror,
        "evaluation_seeds": evaluation.seeds, "eval_mean": evaluation.mean,
        "eval_std": evaluation.std, "provenance": run_record(args.command_line),
    }
    write_json(args.out / "curve.json", agent.curve)
    write_json(args.out / "summary.json", summary)
    print(f"{args.env} GAIL: {agent.steps} steps in {agent.seconds:.1f} s; deterministic "
          f"return {evaluation.mean:.2f} +- {evaluation.std:.2f} over {len(evaluation.returns)} "
          "episodes")
    return summary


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
    import json
    import subprocess

    from oneshot.lab.sweeps import die_with_parent
    from oneshot.storage.writing import atomic_path, check_in_place

    for notebook in args.notebooks:
        if notebook.suffix != ".ipynb" or not (notebook.is_file() or notebook.is_symlink()):
            raise OneshotError(f"{notebook} is not a notebook file")
        check_in_place(notebook)
    for notebook in args.notebooks:
        # executed onto stdout, then written beside the notebook and renamed over it: a failed
        # cell or a full disk leaves the notebook as it was (--inplace left it truncated)
        command = [sys.executable, "-m", "jupyter", "nbconvert", "--to", "notebook", "--execute",
                   "--stdout", "--ExecutePreprocessor.timeout=900", str(notebook)]
        run = subprocess.run(command, capture_output=True, preexec_fn=die_with_parent)
        if run.returncode != 0:
            raise OneshotError(f"{notebook} failed to execute "
                               f"({_last_error(run.stderr.decode(errors='replace'))}); "
                               "its file is unchanged")
        try:
            executed = json.loads(run.stdout)
        except ValueError:
            executed = None
        if not isinstance(executed, dict) or "cells" not in executed:
            raise OneshotError(f"{notebook}: nbconvert printed no notebook; its file is unchanged")
        before = notebook.stat().st_ino
        check_in_place(notebook)  # nothing may have taken its place while it ran
        try:
            with atomic_path(notebook) as tmp:
                tmp.write_bytes(run.stdout)
        except OSError as error:
            # the rename is the last step but one: after it, the file holds the executed notebook
            state = ("its file is unchanged" if notebook.stat().st_ino == before
                     else "its file holds the executed notebook")
            raise OneshotError(f"cannot write {notebook} ({error.strerror or error}); "
                               f"{state}") from None
        print(f"executed {notebook}")
    return {"executed": [str(n) for n in args.notebooks]}


def _last_error(stderr: str) -> str:
    """nbconvert's traceback reduced to its last line: the exception and its message."""
    lines = [line.strip() for line in stderr.splitlines() if line.strip()
             and "WARNING" not in line]
    return lines[-1] if lines else "no error message"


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


def _run_bench(args: argparse.Namespace) -> dict:
    from oneshot.lab import bench

    if args.which == "gan" and (args.env or args.steps):
        raise OneshotError("--env and --steps are for bench trpo")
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
                                    command=args.command_line)
        for env_id, row in report["environments"].items():
            verdict = "meets" if row["meets_targets"] else "MISSES"
            print(f"{env_id}: median {row['median_steps_per_second']} steps/s "
                  f"(target {row['target_steps_per_second']}), {row['median_seconds']} s, "
                  f"return {row['median_eval_mean']} (target {row['target_eval_mean']}): "
                  f"{verdict}")
        return report
    report = bench.bench_gan(repeats=args.repeats, samples=args.samples, progress=True,
                                 command=args.command_line)
    for env_id, entry in report["environments"].items():
        row, quality = entry["median"], entry["quality"]
        missed = [name for name, met in row["meets"].items() if not met]
        print(f"{env_id}, {args.samples:,} iterations per seed: plain loop "
              f"{row['plain_loop_seconds_extrapolated']} s, plain trainer "
              f"{row['plain_trainer_seconds_extrapolated']} s (both extrapolated); fast, one "
              f"seed {row['one_seed_seconds']} s ({row['one_seed_compile_seconds']} s "
              f"compiling, {row['cold_compile_seconds']} s with an empty cache), "
              f"x{row['speedup_vs_plain_loop']} the plain loop; five seeds "
              f"{row['five_seeds_seconds']} s, x{row['five_over_one_seed']} one seed; returns "
              f"fast {quality['fast_mean']}, plain {quality['plain_mean']}; "
              + (f"MISSES {', '.join(missed)}" if missed else "meets every target"))
    return report


@contextmanager
def _output_folder(folder: Path, outputs: list[str], overwrite: bool) -> Iterator[None]:
    """--out checked and claimed before the work: writable, not held by another run, without
    the run's last output (it finished) unless --overwrite, and with every output replaceable.
    With --overwrite a finished run is set aside whole first, its last output first, so that a
    run killed half-way never leaves the old summary beside a new file."""
    from oneshot.storage.writing import SETTING_ASIDE, set_aside

    with claim_folder(folder):
        _refuse_half_set_aside(folder, overwrite)
        pending, finished = (folder / SETTING_ASIDE).exists(), (folder / outputs[-1]).exists()
        if finished and not overwrite:
            raise OneshotError(f"{folder / outputs[-1]} exists; pass --overwrite to replace it")
        for name in outputs:
            check_replaceable(folder / name)
        if pending or finished:
            replaced = set_aside(folder, [outputs[-1], *outputs[:-1]])
            print(f"{folder}: the run replaced is set aside in {replaced}")
        yield


def _outputs(args: argparse.Namespace) -> list[str]:
    """The files a one-run subcommand writes into --out, the one written last at the end."""
    return [{"expert": "expert.pt", "gail": "policy.pt"}[args.command], "curve.json",
            "summary.json"]


RESUMABLE = ("reproduce", "study", "imitate")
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
    "execute": ("execute chapters in place, as nbval runs them",
                _add_execute, _run_execute),
    "study": ("run the study behind the GAN's defaults, or chapter 6's ablations", _add_study,
              _run_study),
    "bench": ("measure speed and quality against the targets", _add_bench, _run_bench),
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
        if args.command in ("expert", "gail"):
            with _output_folder(args.out, _outputs(args), args.overwrite):
                summary = args.run(args)
        else:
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
        return _fail(args, f"cannot load {error.name or 'a library'} ({_first_line(error)}); "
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


def _first_line(error: BaseException) -> str:
    text = str(error).strip()
    return text.splitlines()[0] if text else type(error).__name__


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
