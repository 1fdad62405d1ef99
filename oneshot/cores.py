"""The seeds of one stacked training run, split over the machine's cores (chapter 4).

A training run is pinned to one torch thread (``oneshot.envs.seed_everything``):
at these sizes a second thread does not speed up any kernel, and a fixed
thread count is part of what makes a seed reproducible.  A 2-core machine
therefore runs a K-seed stack on half of itself.  Because slice k of a stack
follows exactly the trajectory of seed k trained alone (``oneshot.stacked``),
the seeds can instead be split into one stack per core, trained in separate
processes and merged: the policies, the curves and every number computed from
them are the same bit for bit; only the wall time changes.
"""

import multiprocessing
import os
import time
from dataclasses import fields, replace
from typing import TypeVar

import torch
from torch import nn

from oneshot.stacked import StackedMLP

Result = TypeVar("Result")


def cores() -> int:
    """The cores this process may run on."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()


def seed_groups(seeds: list[int], processes: int) -> list[list[int]]:
    """``seeds`` in at most ``processes`` consecutive groups, the larger groups first."""
    count = max(1, min(processes, len(seeds)))
    size, extra = divmod(len(seeds), count)
    groups, start = [], 0
    for i in range(count):
        end = start + size + (i < extra)
        groups.append(seeds[start:end])
        start = end
    return groups


def train_on_cores(train, config, demo, seeds: list[int], processes: int | None = None,
                   progress: bool = False) -> Result:
    """``train(config, demo, group)`` for each group of seeds in its own process, merged.

    ``train`` is ``oneshot.gan.train`` or ``oneshot.bc.train``; ``processes``
    defaults to the number of cores.  With one group, it is a plain call.
    The merged result's ``seconds`` is the wall time of the whole split run.
    """
    groups = seed_groups(list(seeds), processes or cores())
    if len(groups) == 1:
        return train(config, demo, groups[0], progress=progress)
    start = time.perf_counter()
    # spawn, not fork: a forked copy of a process that has started torch's
    # thread pools may hang
    context = multiprocessing.get_context("spawn")
    with context.Pool(len(groups)) as pool:
        pending = [pool.apply_async(train, (config, demo, group), {"progress": progress and i == 0})
                   for i, group in enumerate(groups)]
        parts = [job.get() for job in pending]
    return replace(merge(parts), seconds=time.perf_counter() - start)


def merge(parts: list[Result]) -> Result:
    """One result from the results of consecutive seed groups, in order."""
    changes = {}
    for field in fields(parts[0]):
        values = [getattr(part, field.name) for part in parts]
        if isinstance(values[0], StackedMLP):
            changes[field.name] = concatenate(values, [len(part.seeds) for part in parts])
        elif field.name == "seeds":
            changes[field.name] = [seed for value in values for seed in value]
        elif field.name == "curves":
            changes[field.name] = [merge_record(records) for records in zip(*values, strict=True)]
    return replace(parts[0], **changes)


def merge_record(records: tuple[dict, ...]) -> dict:
    """One curve point: per-seed lists joined, shared values (the sample count) kept."""
    return {key: ([x for record in records for x in record[key]]
                  if isinstance(value, list) else value)
            for key, value in records[0].items()}


def concatenate(networks: list[StackedMLP], counts: list[int]) -> StackedMLP:
    """One stack of the first ``counts[i]`` networks of each stack (a copy kept for
    pairing, ``oneshot.stacked.stack_seeds``, is dropped)."""
    merged = StackedMLP(networks[0].sizes, [torch.Generator()])
    for name in ("weights", "biases"):
        layers = zip(*(getattr(network, name) for network in networks), strict=True)
        setattr(merged, name, nn.ParameterList(
            nn.Parameter(torch.cat([stack[:count] for stack, count in zip(layer, counts,
                                                                         strict=True)]).detach())
            for layer in layers))
    return merged
