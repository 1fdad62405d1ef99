"""One candidate TRPO expert, trained, saved and scored on validation episodes (chapter 7).

Run as ``python candidate.py ENV SEED 'JSON_OVERRIDES' OUT`` from the checkout.  It
trains ``trpo.default_config(ENV, seed=SEED, **OVERRIDES)``, writes ``OUT/expert.pt``
(with its provenance) and ``OUT/curve.json``, scores the deterministic policy on the
100 validation episodes (``oneshot.evaluate.VALIDATION_SEED``, never the test ones),
and writes that score to ``OUT/validation.json``.  The candidate with the best
validation score is the one shipped; its test score is taken afterwards, once.
"""

import json
import sys
from pathlib import Path

import torch

from oneshot import trpo
from oneshot.evaluate import VALIDATION_SEED, evaluate
from oneshot.lab.provenance import run_record
from oneshot.storage.writing import write_json

if __name__ == "__main__":
    torch.set_num_threads(1)
    env_id, seed, overrides, out = sys.argv[1], int(sys.argv[2]), json.loads(sys.argv[3]), \
        Path(sys.argv[4])
    out.mkdir(parents=True, exist_ok=True)
    command = "python book/results/experts/candidate.py " + " ".join(
        f"'{arg}'" if " " in arg else arg for arg in sys.argv[1:])
    provenance = run_record(command)
    result = trpo.train(trpo.default_config(env_id, seed=seed, **overrides), progress=True)
    trpo.save_expert(result, out / "expert.pt", provenance)
    write_json(out / "curve.json", result.curve)
    score = evaluate(env_id, result.policy(), episodes=100, seed=VALIDATION_SEED)
    write_json(out / "validation.json", {
        "env": env_id, "seed": seed, "overrides": overrides, "steps": result.steps,
        "seconds": round(result.seconds, 1), "validation_seed": VALIDATION_SEED,
        "evaluation_seeds": score.seeds,
        "val_mean": score.mean, "val_std": score.std,
        "val_returns": [float(r) for r in score.returns],
        "provenance": provenance})
    print(json.dumps({"env": env_id, "overrides": overrides, "val_mean": score.mean}))
