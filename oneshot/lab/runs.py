"""What each command does, without the command line: plain values in, a summary out.

``oneshot.lab.cli`` parses the arguments and turns failures into one line; the
work itself is here, so that it can be called and tested without argparse.
Every function checks and claims its output folder before the work starts
(:func:`output_folder`, or the sweep's own claim for :func:`imitate`), returns
the JSON summary the command prints with ``--json``, and says what it did
through ``say`` (``print`` on the command line).
"""

import json
import subprocess
import sys
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING

from oneshot.errors import OneshotError
from oneshot.storage.writing import (
    SETTING_ASIDE,
    atomic_path,
    check_in_place,
    check_replaceable,
    claim_folder,
    set_aside,
    write_json,
)

if TYPE_CHECKING:  # the command line imports this module; torch loads only when work starts
    from oneshot.demos import Demonstration
    from oneshot.evaluate import Evaluation
    from oneshot.lab.sweeps import Executor, Unit

Say = Callable[[str], None]


# --- output folders -------------------------------------------------------------------


def check_outputs(folder: Path, outputs: Sequence[str], overwrite: bool) -> bool:
    """Refuse ``folder`` unless its run may be written: not finished (its last output,
    ``outputs[-1]``, absent) unless ``overwrite``, every output replaceable, and no run that an
    interrupted ``--overwrite`` was setting aside unless ``overwrite``.  Whether there is a run
    to set aside first."""
    pending = (folder / SETTING_ASIDE).exists()
    if pending and not overwrite:
        raise OneshotError(f"{folder / SETTING_ASIDE} holds a run an interrupted "
                           "--overwrite was setting aside; pass --overwrite to finish")
    finished = (folder / outputs[-1]).exists()
    if finished and not overwrite:
        raise OneshotError(f"{folder / outputs[-1]} exists; pass --overwrite to replace it")
    for name in outputs:
        check_replaceable(folder / name)
    return pending or finished


@contextmanager
def output_folder(folder: Path, outputs: Sequence[str], overwrite: bool,
                  say: Say = print) -> Iterator[None]:
    """``folder`` checked (:func:`check_outputs`) and claimed for a one-run command.  With
    ``overwrite`` a finished run is set aside whole first, its last output first, so that a
    run killed half-way never leaves the old summary beside a new file."""
    with claim_folder(folder):
        if check_outputs(folder, outputs, overwrite):
            replaced = set_aside(folder, [outputs[-1], *outputs[:-1]])
            say(f"{folder}: the run replaced is set aside in {replaced}")
        yield


# --- expert, gail, demo -----------------------------------------------------------------


def demonstration(env_id: str, demo: str | None) -> tuple[str, "Demonstration"]:
    """The demonstration named by ``demo`` (a .npz file, or ``minari:DIR``), or the shipped
    one for ``env_id``; and the name its records give it."""
    from oneshot.demos import Demonstration
    from oneshot.lab import shipped
    from oneshot.lab.datasets import PREFIX, load_minari

    if demo and demo.startswith(PREFIX):
        folder = demo.removeprefix(PREFIX)
        if not folder:
            raise OneshotError(f"--demo {demo}: name the dataset folder after {PREFIX}")
        return demo, load_minari(folder, env_id)[0]
    path = demo or shipped.demo_path(env_id)
    return str(path), Demonstration.load(path, env_id=env_id)


def expert(env_id: str, seed: int, steps: int | None, out: Path, overwrite: bool,
           command: str, say: Say = print) -> dict:
    """Train a TRPO expert into ``out``: expert.pt, curve.json, summary.json (chapter 2)."""
    with output_folder(out, ["expert.pt", "curve.json", "summary.json"], overwrite, say):
        from oneshot.lab.methods import train_expert

        result, evaluation = train_expert(env_id, seed, steps, out / "expert.pt",
                                          {"command": command}, progress=True)
        summary = _finish_one_run(out, result.curve, {
            "env": env_id, "seed": seed, "steps": result.steps,
            "seconds": round(result.seconds, 2),
            "steps_per_second": round(result.steps / result.seconds),
        }, evaluation, command)
    say(f"{env_id}: {result.steps} steps in {result.seconds:.1f} s; {_scored(evaluation)}")
    return summary


def gail(env_id: str, demo: str | None, mirrored: bool, seed: int, steps: int | None,
         out: Path, overwrite: bool, command: str, say: Say = print) -> dict:
    """Imitate one demonstration by GAIL into ``out``: policy.pt, curve.json, summary.json."""
    with output_folder(out, ["policy.pt", "curve.json", "summary.json"], overwrite, say):
        from oneshot.lab.methods import train_gail
        from oneshot.symmetry import augment, mirror

        name, recorded = demonstration(env_id, demo)
        demos = augment([recorded], mirror(env_id)) if mirrored else [recorded]
        result, evaluation = train_gail(env_id, demos, seed, steps, out / "policy.pt",
                                        {"command": command, "demo": name}, progress=True)
        agent = result.agent
        summary = _finish_one_run(out, agent.curve, {
            "env": env_id, "seed": seed, "steps": agent.steps,
            "seconds": round(agent.seconds, 2), "demo": name, "mirror": mirrored,
        }, evaluation, command)
    say(f"{env_id} GAIL: {agent.steps} steps in {agent.seconds:.1f} s; {_scored(evaluation)}")
    return summary


def _finish_one_run(out: Path, curve: list, summary: dict, evaluation: "Evaluation",
                    command: str) -> dict:
    """``summary`` with the evaluation and the provenance added, written with the curve: the
    summary last, since its presence says the run finished."""
    from oneshot.lab.provenance import run_record

    summary = {**summary, "evaluation_seeds": evaluation.seeds, "eval_mean": evaluation.mean,
               "eval_std": evaluation.std, "provenance": run_record(command)}
    write_json(out / "curve.json", curve)
    write_json(out / "summary.json", summary)
    return summary


def _scored(evaluation: "Evaluation") -> str:
    return (f"deterministic return {evaluation.mean:.2f} +- {evaluation.std:.2f} over "
            f"{len(evaluation.returns)} episodes")


def record_demo(env_id: str, expert_file: str | None, seed: int, out: Path | None,
                overwrite: bool, minari: Path | None, command: str, say: Say = print) -> dict:
    """Play one episode of the expert (the shipped one by default) from ``reset(seed)`` and
    save it to ``out`` (.npz), to the new Minari dataset folder ``minari``, or both."""
    from oneshot import trpo
    from oneshot.demos import record_demonstration
    from oneshot.lab import datasets, shipped
    from oneshot.lab.provenance import demonstration_record
    from oneshot.storage.writing import writable_folder

    if out is None and minari is None:
        raise OneshotError("say where the demonstration goes: --out FILE.npz, "
                           "--export-minari DIR, or both")
    if out is not None:
        check_replaceable(out)
        if out.exists() and not overwrite:
            raise OneshotError(f"{out} exists; pass --overwrite to replace it")
        writable_folder(out.parent)
    if minari is not None:  # before the episode is played, not after
        datasets.check_new_folder(minari)
    shipped_file = shipped.expert_dir(env_id) / "expert.pt"
    named = str(expert_file or shipped_file.relative_to(shipped.DATA.parent.parent))
    policy = trpo.load_expert(expert_file or shipped_file, env_id)
    demo = record_demonstration(env_id, policy, seed, provenance={
        **demonstration_record(command), "policy": f"TRPO expert {named}",
        "expert": policy.provenance,
    })
    written = []
    if out is not None:
        demo.save(out)
        written.append(str(out))
    if minari is not None:
        datasets.export_minari([demo], minari)
        written.append(f"the Minari dataset {minari}")
    say(f"{env_id}: recorded {len(demo)} pairs from reset(seed={seed}), "
        f"return {demo.total_return:.2f}, saved to {' and '.join(written)}")
    return {"env": env_id, "seed": seed, "length": len(demo), "return": demo.total_return,
            "out": None if out is None else str(out),
            "minari": None if minari is None else str(minari)}


# --- imitate: K seeds as batched groups, one unit of work each -------------------------


def seed_groups(seeds: Sequence[int], slots: int) -> list[list[int]]:
    """``seeds`` in as many contiguous, near-equal groups as the executor runs units at once
    (each group one batched computation), never an empty one."""
    import numpy as np

    count = min(len(seeds), max(1, slots))
    return [group.tolist() for group in np.array_split(np.asarray(seeds), count)]


def imitate(env_id: str, method: str, demo: str | None, first_seed: int, count: int,
            overrides: dict, mirrored: bool, out: Path, overwrite: bool,
            executor: "Executor", command: str, say: Say = print) -> dict:
    """Train ``method`` ('gan' or 'bc') from seeds ``first_seed`` on, ``count`` of them, as
    one sweep of batched seed groups, into ``out``: a policy per seed, curves.json,
    summary.json; an unfinished run resumes."""
    from oneshot.imitation import check_demonstrations
    from oneshot.lab import methods, sweeps
    from oneshot.symmetry import mirror

    if first_seed + count > 2**32:
        raise OneshotError(f"seeds {first_seed}..{first_seed + count - 1} pass 2**32 - 1")
    name, recorded = demonstration(env_id, demo)
    full = method + ("+mirror" if mirrored else "")
    # what a unit would find only in a worker, found here: a failed unit's advice, to run
    # the same command again, cannot help with a window longer than the demonstration
    check_demonstrations(recorded, env_id,
                         methods.imitation_config(full, env_id, overrides)["window"])
    if mirrored:
        mirror(env_id)
    seeds = list(range(first_seed, first_seed + count))
    outputs = [*(f"policy_seed{seed}.pt" for seed in seeds), "curves.json", "summary.json"]
    provenance = {"command": command, "demo": name}
    start = time.perf_counter()
    with sweeps.Sweep(out, executor, progress=True, command=command) as sweep:
        check_outputs(out, outputs, overwrite)
        units = [methods.imitation_unit(
            f"units/seeds{group[0]}-{group[-1]}", full, env_id, recorded, group, overrides,
            [f"policy_seed{seed}.pt" for seed in group], None, provenance)
            for group in seed_groups(seeds, sweep.slots)]
        if overwrite:  # before the new run writes anything, so that no file mixes in
            replaced = set_aside(out, replaced_by(out, units))
            if replaced:
                say(f"{out}: what the new run replaces is set aside in {replaced}")
        refuse_other_groups(out, units)
        records = list(sweep.run(units, desc="imitate").values())
        seconds = sum(record["seconds"] for record in records)
        compiling = sum(record["compile_seconds"] for record in records)
        samples = records[0]["samples"]
        summary = {
            "env": env_id, "method": method, "seeds": seeds, "samples": samples,
            "seconds": round(seconds, 2), "compile_seconds": round(compiling, 2),
            "training_seconds": round(seconds - compiling, 2),
            "samples_per_second": round(samples * len(seeds) / (seconds - compiling)),
            "wall_seconds": round(time.perf_counter() - start, 2), "units": len(units),
            "config": records[0]["config"], "demo": name, "mirror": mirrored,
            "policies": [str(out / policy) for policy in outputs[:-2]], "command": command,
        }
        write_json(out / "curves.json", [c for record in records for c in record["curves"]])
        write_json(out / "summary.json", summary)
    compiled = f", {compiling:.1f} s of it compiling" if compiling else ""
    say(f"{env_id} {method}: {len(seeds)} seed(s) x {samples} samples in {seconds:.1f} s of "
        f"training in {len(units)} unit(s){compiled}; policies in {out}")
    return summary


def replaced_by(out: Path, units: Sequence["Unit"]) -> list[str]:
    """What ``imitate --overwrite`` sets aside: a finished run whole, its summary first; of an
    unfinished run, all but the records of these very units and their policies, which resume
    (so that an overwrite killed half-way resumes, by the same command or the plain one)."""
    from oneshot.lab.sweeps import read_record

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


def refuse_other_groups(out: Path, units: Sequence["Unit"]) -> None:
    """A folder holding seed groups of another split (another executor's slots) is refused."""
    planned = {f"{unit.name.split('/')[-1]}.json" for unit in units}
    others = sorted(path.name for path in (out / "units").glob("seeds*.json")
                    if path.name not in planned)
    if others:
        raise OneshotError(f"{out / 'units'} holds seed groups of another split ({others[0]}): "
                           "resume with the same executor, or use another --out")


# --- execute ----------------------------------------------------------------------------


def execute(notebooks: Sequence[Path], say: Say = print) -> dict:
    """Execute each chapter as nbval runs it and put the executed version in its place, in
    one rename, only once it has run to the end and been written in full."""
    for notebook in notebooks:
        if notebook.suffix != ".ipynb" or not (notebook.is_file() or notebook.is_symlink()):
            raise OneshotError(f"{notebook} is not a notebook file")
        check_in_place(notebook)
    for notebook in notebooks:
        # executed onto stdout, then written beside the notebook and renamed over it: a failed
        # cell or a full disk leaves the notebook as it was (--inplace left it truncated)
        command = [sys.executable, "-m", "jupyter", "nbconvert", "--to", "notebook", "--execute",
                   "--stdout", "--ExecutePreprocessor.timeout=900", str(notebook)]
        run = subprocess.run(command, capture_output=True, preexec_fn=die_with_parent)
        if run.returncode != 0:
            raise OneshotError(f"{notebook} failed to execute "
                               f"({last_error(run.stderr.decode(errors='replace'))}); "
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
        say(f"executed {notebook}")
    return {"executed": [str(n) for n in notebooks]}


def last_error(stderr: str) -> str:
    """nbconvert's traceback reduced to its last line: the exception and its message."""
    lines = [line.strip() for line in stderr.splitlines() if line.strip()
             and "WARNING" not in line]
    return lines[-1] if lines else "no error message"


def die_with_parent() -> None:
    """In a child process: ask Linux to end it when its parent dies, even by SIGKILL."""
    import contextlib
    import ctypes
    import signal

    with contextlib.suppress(OSError, AttributeError):  # not Linux: it may outlive its parent
        ctypes.CDLL(None).prctl(1, signal.SIGTERM)  # 1 is PR_SET_PDEATHSIG
