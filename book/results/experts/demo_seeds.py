"""Which reset seeds the shipped Hopper-v5 expert plays to the time limit, on this CPU (chapter 7).

Run as ``python book/results/experts/demo_seeds.py`` from the checkout.  It plays the
shipped expert from ``reset(seed=0)`` to ``reset(seed=9)`` and writes, for each, the
episode's length, return and what ended it, with this machine's run record, to
``book/results/experts/Hopper-v5-demo-seeds.json``.  The shipped demonstration is the
episode from seed 6, the first that reached the limit on the machine that recorded it;
MuJoCo's contacts amplify the last bit a CPU rounds differently, so on another CPU other
seeds may reach it too, and this record says which did where.
"""

from pathlib import Path

import torch

from oneshot import falls, trpo
from oneshot.lab import shipped
from oneshot.lab.provenance import run_record
from oneshot.storage.writing import write_json

ENV = "Hopper-v5"
SEEDS = range(10)

if __name__ == "__main__":
    torch.set_num_threads(1)
    expert = trpo.load_expert(shipped.expert_dir(ENV) / "expert.pt", ENV)
    episodes = []
    for seed in SEEDS:
        ending = falls.play_until_it_ends(ENV, expert, seed)
        episodes.append({"seed": seed, "steps": len(ending.observations) - 1,
                         "return": ending.total_return, "ended_by": ending.reason})
        print(f"seed {seed}: {episodes[-1]['steps']} steps, {ending.reason}")
    write_json(Path("book/results/experts") / f"{ENV}-demo-seeds.json",
               {"env": ENV, "policy": "the shipped expert", "episodes": episodes,
                "provenance": run_record("python book/results/experts/demo_seeds.py")})
