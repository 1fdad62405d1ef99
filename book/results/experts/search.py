"""How Pendulum-v1-search.json was made: one candidate TRPO expert, scored on validation.

This is the script that ran, less the lines that also kept each candidate's weights and
curve.  Each line it prints now also carries the episodes' seeds and the run record
(commit, CPU and its vector extensions, cores, threads); the committed search record, made
before, has those facts as its ``made_by`` line stated them.

Run as ``python search.py NAME SEED 'JSON_OVERRIDES'`` from the checkout; it trains
``trpo.default_config("Pendulum-v1", seed=SEED, **OVERRIDES)`` (the defaults of commit
f5109d9's ``trpo.TUNED``), scores the deterministic policy on the 100 validation episodes,
and prints one JSON line.  The five candidates were ``g98 0 '{"gamma": 0.98}'``,
``g99 0 '{"gamma": 0.99}'``, ``g98-4m 0 '{"gamma": 0.98, "total_steps": 4000000}'`` and
``g98-4m-e32 0 '{"gamma": 0.98, "total_steps": 4000000, "num_envs": 32}'``, beside the
shipped expert of that commit.
"""

import json
import sys
import time

import torch

from oneshot import trpo
from oneshot.evaluate import VALIDATION_SEED, evaluate
from oneshot.lab.provenance import run_record

if __name__ == "__main__":
    torch.set_num_threads(1)
    name, seed, overrides = sys.argv[1], int(sys.argv[2]), json.loads(sys.argv[3])
    made = run_record("python book/results/experts/search.py " + " ".join(
        f"'{arg}'" if " " in arg else arg for arg in sys.argv[1:]))
    start = time.time()
    result = trpo.train(trpo.default_config("Pendulum-v1", seed=seed, **overrides))
    score = evaluate("Pendulum-v1", result.policy(), episodes=100, seed=VALIDATION_SEED)
    print(json.dumps({"name": name, "seed": seed, "overrides": overrides,
                      "val_mean": score.mean, "seconds": time.time() - start,
                      "evaluation_seeds": score.seeds, "provenance": made}))
