"""How the shipped Hopper-v5 expert was chosen among candidates and shipped (chapter 7).

Run as ``python ship.py ENV CANDIDATE_DIR [CANDIDATE_DIR ...]`` from the checkout, each
folder written by ``candidate.py``.  It picks the candidate with the best mean return on
the validation episodes, writes every candidate's validation score to
``book/results/experts/ENV-search.json`` (with the validation episodes' seeds and this
run's record: commit, CPU, cores, threads), copies the chosen one's weights and learning
curve into ``oneshot/data/experts/ENV/``, and only then scores it on the 100 test
episodes for its ``summary.json``, in the format ``oneshot expert`` writes.

The shipped demonstration was then recorded from the shipped expert by
``python -m oneshot demo --env Hopper-v5 --seed 6``: seed 6 is the first reset seed,
counting from 0, whose episode reached the 1,000-step time limit on the Intel Xeon that
recorded it (from seeds 0 to 5 the expert fell there between steps 743 and 831), as chapter 7
wants a whole episode.  Which seeds reach the limit depends on the CPU: ``demo_seeds.py``
records them where it runs.

The candidates were saved by a commit whose run record held ``torch.__version__`` as
torch's own ``TorchVersion`` (a ``str`` subclass, since made a plain ``str``); loading
such a file with ``weights_only=True`` needs that one class allowed, and the copy
is written with plain strings, so it loads as every other checkpoint does.
"""

import json
import shutil
import sys
from pathlib import Path

import torch
from torch.torch_version import TorchVersion

from oneshot import trpo
from oneshot.evaluate import TEST_SEED, evaluate
from oneshot.lab import shipped
from oneshot.lab.provenance import run_record
from oneshot.storage.checkpoints import save_checkpoint
from oneshot.storage.writing import write_json

if __name__ == "__main__":
    torch.set_num_threads(1)
    env_id, folders = sys.argv[1], [Path(arg) for arg in sys.argv[2:]]
    made = run_record("python book/results/experts/ship.py " + " ".join(sys.argv[1:]))
    scores = [json.loads((folder / "validation.json").read_text()) for folder in folders]
    search = [{"folder": str(folder), "overrides": score["overrides"], "steps": score["steps"],
               "seconds": score["seconds"], "val_mean": score["val_mean"],
               "val_std": score["val_std"]} for folder, score in zip(folders, scores, strict=True)]
    best = max(range(len(folders)), key=lambda k: scores[k]["val_mean"])
    write_json(Path("book/results/experts") / f"{env_id}-search.json",
               {"env": env_id, "validation_seed": scores[best]["validation_seed"],
                "episodes": len(scores[best]["val_returns"]),
                "evaluation_seeds": {"first": scores[best]["validation_seed"],
                                     "count": len(scores[best]["val_returns"])},
                "candidates": search, "chosen": search[best], "provenance": made})

    destination = shipped.DATA / "experts" / env_id
    destination.mkdir(parents=True, exist_ok=True)
    with torch.serialization.safe_globals([TorchVersion]):
        saved = torch.load(folders[best] / "expert.pt", weights_only=True)
    provenance = json.loads(json.dumps(saved["provenance"]))  # every string a plain str
    save_checkpoint(destination / "expert.pt", "trpo", env_id, saved["config"],
                    saved["state_dict"], provenance)
    shutil.copyfile(folders[best] / "curve.json", destination / "curve.json")

    expert = trpo.load_expert(destination / "expert.pt", env_id)
    evaluation = evaluate(env_id, expert, episodes=100, seed=TEST_SEED)
    curve = json.loads((destination / "curve.json").read_text())
    seconds = curve[-1]["seconds"]
    write_json(destination / "summary.json", {
        "env": env_id, "seed": saved["config"]["seed"], "steps": curve[-1]["steps"],
        "seconds": round(seconds, 2), "steps_per_second": round(curve[-1]["steps"] / seconds),
        "evaluation_seeds": evaluation.seeds, "eval_mean": evaluation.mean,
        "eval_std": evaluation.std, "chosen_on_validation": search[best],
        "provenance": {**provenance, "shipped_by": made}})
    print(f"{env_id}: shipped {folders[best]} (validation {scores[best]['val_mean']:.1f}); "
          f"test {evaluation.mean:.1f} +- {evaluation.std:.1f} over 100 episodes")
