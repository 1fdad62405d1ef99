"""How the committed expert summaries, search records and demonstrations got their provenance.

Run once as ``python book/results/experts/migrate_provenance.py`` from a clean checkout.
Each record made before every one of them carried a full run record is given the fields
it lacked: the commit that produced it, the CPU (model, vendor, family, model, stepping,
vector extensions, torch's kernel set), the cores, torch's threads and the evaluation
episodes' seeds (a demonstration's: the test and validation blocks its start lies outside,
checked here, as ``demo`` now records them).  Nothing already in a record changes: fields
are only added, and their names are listed under ``added_later`` in the record they were
added to.

A fact nobody wrote down is not guessed.  It is taken from git where git proves it (the
commit that added the file is ``committed_in``, which is not the commit that produced it),
from another record that names it (the Hopper search record's run is the shipped summary's
``shipped_by``; the Pendulum search record's ``made_by`` line), and is otherwise
``provenance.NOT_RECORDED``.  The CartPole expert's evaluation seeds are the one fact taken
from the code: its summary was written by ``oneshot expert`` as of the commit that added it,
which scored on ``evaluate``'s default episodes (``EVALUATION_SEED = 1_000_000``,
``EPISODES = 100``); the shipped expert, whose weights are that commit's, is scored on them
again here and that score is recorded with this machine's run record beside it.

A demonstration's arrays, and so its digest (what a unit's key knows of it), are left as
they are; only its ``provenance`` field is rewritten.  Every write is atomic.
"""

import dataclasses
import json
import subprocess
import sys
from pathlib import Path

import torch

from oneshot import trpo
from oneshot.demos import Demonstration
from oneshot.errors import OneshotError
from oneshot.evaluate import evaluate, evaluation_starts
from oneshot.lab.provenance import CPU_FIELDS, NOT_RECORDED, evaluation_blocks, run_record
from oneshot.storage.writing import write_json

ROOT = Path(__file__).resolve().parents[3]
COMMAND = "python book/results/experts/migrate_provenance.py"
CARTPOLE_ADDED = "308263fbeb7873454a613c2917242088b91d64a5"
"""The commit that added the CartPole expert, its summary and its demonstration."""
CARTPOLE_SEEDS = {"first": 1_000_000, "count": 100}
"""``evaluate``'s default episodes at that commit (``EVALUATION_SEED``, ``EPISODES``)."""
COMMITTED_IN = {
    "oneshot/data/experts/CartPole-v1/summary.json": CARTPOLE_ADDED,
    "oneshot/data/experts/Pendulum-v1/summary.json": "e2511ba3a650db58212bc2026c9de456ecd0f167",
    "oneshot/data/experts/Hopper-v5/summary.json": "66276ddff4a880fa1245ecf921191ec9a919be18",
    "book/results/experts/Pendulum-v1-search.json": "610e340cc5f2bda99ea37f3e03b5feffd34bcf97",
    "book/results/experts/Hopper-v5-search.json": "66276ddff4a880fa1245ecf921191ec9a919be18",
    "oneshot/data/demos/CartPole-v1.npz": CARTPOLE_ADDED,
    "oneshot/data/demos/Pendulum-v1.npz": "e2511ba3a650db58212bc2026c9de456ecd0f167",
    "oneshot/data/demos/Hopper-v5.npz": "66276ddff4a880fa1245ecf921191ec9a919be18",
}
"""The commit that added each record as it stands (its last change before this migration)."""
PENDULUM_SEARCH_COMMIT = "ebeae011d544921147746c75943f1e8070894f9f"
"""The commit the Pendulum search record's ``made_by`` names (as ebeae01): search.py ran on
that commit's checkout, and was committed beside its record in 610e340 afterwards."""
HOPPER_CANDIDATE_B = "24b094a49331f631960d2f8211a9ec8dec1fb5b8"
"""The commit candidate.py ran at for /tmp/hopper-B, the shipped expert (its provenance)."""


def git(*args: str) -> str:
    return subprocess.run(["git", *args], cwd=ROOT, capture_output=True, text=True,
                          check=True).stdout


def check_history() -> None:
    """Stop unless git proves what this migration takes from it: every record as the commit
    in :data:`COMMITTED_IN` left it, and the CartPole summary's episodes in that commit's code;
    and unless the checkout is clean, so that ``added_by`` names the code that ran."""
    if git("status", "--porcelain", "--untracked-files=no"):
        sys.exit("the checkout has uncommitted changes; commit them first")
    for relative, commit in COMMITTED_IN.items():
        if (last := git("log", "-1", "--format=%H", "--", relative).strip()) != commit:
            sys.exit(f"{relative} was last changed in {last}, not {commit}: this migration is "
                     "for the records as that commit left them, and has been run already")
    code = git("show", f"{CARTPOLE_ADDED}:oneshot/evaluate.py")
    if "EVALUATION_SEED = 1_000_000" not in code or "EPISODES = 100" not in code:
        sys.exit(f"oneshot/evaluate.py of {CARTPOLE_ADDED} does not score on {CARTPOLE_SEEDS}")


def add(record: dict, fields: dict) -> dict:
    """``record`` with those of ``fields`` it lacks, their names listed under ``added_later``;
    a field it has is never replaced."""
    new = {name: value for name, value in fields.items() if name not in record}
    return {**record, **new, "added_later": list(new),
            "added_by": f"{COMMAND} at {git('rev-parse', 'HEAD').strip()}"}


def unrecorded_machine(record: dict) -> dict:
    """The machine fields an old run record lacks, each :data:`NOT_RECORDED`."""
    return {name: NOT_RECORDED for name in ("cpu", *CPU_FIELDS, "cores", "torch_threads")
            if name not in record}


def migrate_searches() -> None:
    """The search records, before the Hopper summary they take their run from is migrated."""
    path = ROOT / "book/results/experts/Hopper-v5-search.json"
    search = json.loads(path.read_text())
    summary = json.loads((ROOT / "oneshot/data/experts/Hopper-v5/summary.json").read_text())
    shipped_by = summary["provenance"]["shipped_by"]
    provenance = {**shipped_by, **unrecorded_machine(shipped_by),
                  "committed_in": COMMITTED_IN["book/results/experts/Hopper-v5-search.json"],
                  "recovered_from": "oneshot/data/experts/Hopper-v5/summary.json's "
                                    "provenance.shipped_by: ship.py wrote this record and that "
                                    "summary in one run",
                  "candidates_made_at": {
                      "/tmp/hopper-A": NOT_RECORDED,
                      "/tmp/hopper-B": f"{HOPPER_CANDIDATE_B} (the shipped expert's "
                                       "provenance, candidate.py's run record)"}}
    write_json(path, add(search, {
        "evaluation_seeds": {"first": search["validation_seed"], "count": search["episodes"]},
        "provenance": provenance}))

    path = ROOT / "book/results/experts/Pendulum-v1-search.json"
    search = json.loads(path.read_text())
    provenance = {"git_commit": PENDULUM_SEARCH_COMMIT,
                  "cpu": "Intel(R) Xeon(R) Processor @ 2.00GHz", "cores": 2, "torch_threads": 1}
    provenance = {**provenance, **unrecorded_machine(provenance),
                  "committed_in": COMMITTED_IN["book/results/experts/Pendulum-v1-search.json"],
                  "recovered_from": "this record's made_by line"}
    write_json(path, add(search, {"provenance": provenance}))


def migrate_summaries(cartpole: dict) -> None:
    """The summaries; ``cartpole`` is the CartPole expert's :func:`rescored` seeds."""
    for env_id in ("CartPole-v1", "Pendulum-v1", "Hopper-v5"):
        relative = f"oneshot/data/experts/{env_id}/summary.json"
        summary = json.loads((ROOT / relative).read_text())
        if "provenance" in summary:
            provenance = add(summary["provenance"], {
                "git_commit": NOT_RECORDED, **unrecorded_machine(summary["provenance"]),
                "committed_in": COMMITTED_IN[relative]})
            if "shipped_by" in provenance:
                provenance["shipped_by"] = add(provenance["shipped_by"],
                                               unrecorded_machine(provenance["shipped_by"]))
            write_json(ROOT / relative, {**summary, "provenance": provenance})
        else:  # CartPole's: no run record, its command kept beside the numbers, no seeds
            write_json(ROOT / relative, add(summary, {
                **cartpole, "provenance": {
                    "git_commit": NOT_RECORDED, **unrecorded_machine({}),
                    "committed_in": COMMITTED_IN[relative], "command": summary["command"]}}))


def rescored(env_id: str) -> dict:
    """The evaluation seeds ``oneshot expert`` used when it wrote the summary of ``env_id``,
    confirmed by scoring the shipped expert on them again; refused unless the recorded mean
    and std are matched.  Run before anything is written, so its run record is of a clean
    checkout."""
    summary = json.loads((ROOT / f"oneshot/data/experts/{env_id}/summary.json").read_text())
    if summary["eval_episodes"] != CARTPOLE_SEEDS["count"]:
        raise OneshotError(f"{env_id}: {summary['eval_episodes']} episodes recorded, not 100")
    torch.set_num_threads(1)
    expert = trpo.load_expert(ROOT / f"oneshot/data/experts/{env_id}/expert.pt", env_id)
    score = evaluate(env_id, expert, episodes=CARTPOLE_SEEDS["count"],
                     seed=CARTPOLE_SEEDS["first"])
    if score.mean != summary["eval_mean"] or score.std != summary["eval_std"]:
        raise OneshotError(f"{env_id}: the shipped expert scores {score.mean} +- {score.std} on "
                           f"episodes {CARTPOLE_SEEDS}, not the recorded {summary['eval_mean']}")
    return {"evaluation_seeds": CARTPOLE_SEEDS, "evaluation_seeds_recovered": {
        "how": f"not recorded when made: oneshot expert as of {CARTPOLE_ADDED[:7]}, the commit "
               "that added this summary, scored on evaluate's default episodes, EVALUATION_SEED "
               "1,000,000 and EPISODES 100; the shipped expert, whose weights are that "
               "commit's, scored on them again: 500.0, as recorded (it scores 500.0 on other "
               "blocks too, so the re-score agrees with the record; the code names the seeds)",
        "rescore": {"evaluation_seeds": score.seeds, "eval_mean": score.mean,
                    "eval_std": score.std, "provenance": run_record(COMMAND)}}}


def migrate_demos() -> None:
    for env_id in ("CartPole-v1", "Pendulum-v1", "Hopper-v5"):
        relative = f"oneshot/data/demos/{env_id}.npz"
        demo = Demonstration.load(ROOT / relative, env_id)
        if any(demo.seed in starts for starts in evaluation_starts()):
            raise OneshotError(f"{relative}: reset seed {demo.seed} starts an evaluation episode")
        migrated = dataclasses.replace(demo, provenance=add(demo.provenance, {
            "git_commit": NOT_RECORDED, **unrecorded_machine(demo.provenance),
            "committed_in": COMMITTED_IN[relative], "evaluation_seeds": evaluation_blocks()}))
        if migrated.digest() != demo.digest():
            raise OneshotError(f"{relative}: the migration would change the arrays")
        migrated.save(ROOT / relative)


if __name__ == "__main__":
    check_history()
    cartpole = rescored("CartPole-v1")
    migrate_searches()
    migrate_summaries(cartpole)
    migrate_demos()
