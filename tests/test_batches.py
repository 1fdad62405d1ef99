"""The batches of sub-demonstrations every imitator of the demonstration trains on (chapter 3).

``WindowBatches`` hands out the timesteps of each update's batch: windows
tau_k of m consecutive pairs, ``windows_per_update`` of them at a time.  The
windows expected here are written out from their definition, t = k, ..., k+m-1
within one demonstration, not taken from ``oneshot.windows``.
"""

import numpy as np
import pytest

from oneshot.demos import Demonstration
from oneshot.imitation import ImitationConfig, WindowBatches

M = 5
PER_UPDATE = 3  # 19 and 32 windows are no multiple of it: passes end inside a batch
PASSES = 3


def demonstration(length: int) -> Demonstration:
    """A CartPole demonstration of ``length`` pairs; its values do not matter here."""
    return Demonstration("CartPole-v1", np.zeros((length, 4), np.float32),
                         np.zeros(length, np.int64), np.ones(length), seed=0)


def expected_windows(lengths: list[int], m: int) -> list[tuple[int, ...]]:
    """Every window of the demonstrations laid end to end, k = 0, 1, ... in each, in order."""
    windows, offset = [], 0
    for length in lengths:
        windows += [tuple(range(offset + k, offset + k + m)) for k in range(length - m + 1)]
        offset += length
    return windows


def drawn_windows(batches: WindowBatches, count: int) -> list[tuple[int, ...]]:
    """The first ``count`` windows the batches hand out, each as its m timesteps."""
    size = M * PER_UPDATE
    steps = np.concatenate([batches.next(size).numpy() for _ in range(-(-count // PER_UPDATE))])
    return [tuple(row) for row in steps.reshape(-1, M)[:count].tolist()]


LENGTHS = {"one demonstration": [23], "two end to end": [23, 17]}


@pytest.mark.parametrize("order", ["random", "sequential"])
@pytest.mark.parametrize("lengths", LENGTHS.values(), ids=LENGTHS.keys())
def test_every_window_once_a_pass_and_every_pair_in_one(lengths, order):
    config = ImitationConfig("CartPole-v1", window=M, windows_per_update=PER_UPDATE, order=order)
    expected = expected_windows(lengths, M)
    assert len(expected) == sum(length - M + 1 for length in lengths)  # T - m + 1 each
    drawn = drawn_windows(WindowBatches(config, [demonstration(n) for n in lengths], 7),
                          PASSES * len(expected))
    passes = [drawn[i:i + len(expected)] for i in range(0, len(drawn), len(expected))]
    for one_pass in passes:
        assert sorted(one_pass) == expected, "each window exactly once in every pass"
        covered = {t for window in one_pass for t in window}
        assert covered == set(range(sum(lengths))), "every pair lies in some window"
    if order == "sequential":
        assert passes == [expected] * PASSES, "k = 0, 1, 2, ... and around again"
    else:
        assert len({tuple(one_pass) for one_pass in passes}) == PASSES, "a fresh order each pass"


def test_no_window_crosses_from_one_demonstration_into_the_next():
    config = ImitationConfig("CartPole-v1", window=M, windows_per_update=PER_UPDATE)
    lengths = LENGTHS["two end to end"]
    drawn = drawn_windows(WindowBatches(config, [demonstration(n) for n in lengths], 0),
                          len(expected_windows(lengths, M)))
    for window in drawn:
        assert list(window) == list(range(window[0], window[0] + M))
        assert window[-1] < lengths[0] or window[0] >= lengths[0], window


def test_one_demonstration_alone_is_the_same_as_a_list_of_it():
    config = ImitationConfig("CartPole-v1", window=M, windows_per_update=PER_UPDATE)
    alone, listed = (WindowBatches(config, demos, 3) for demos in
                     (demonstration(23), [demonstration(23)]))
    for _ in range(10):
        assert alone.next(M * PER_UPDATE).tolist() == listed.next(M * PER_UPDATE).tolist()


@pytest.mark.parametrize("size", [M * PER_UPDATE - 1, M + 2, 1])
def test_the_budgets_short_last_batch_is_cut_to_size(size):
    config = ImitationConfig("CartPole-v1", window=M, windows_per_update=PER_UPDATE)
    whole, cut = (WindowBatches(config, demonstration(23), 5) for _ in range(2))
    for batches in (whole, cut):
        for _ in range(4):  # into the second pass
            batches.next(M * PER_UPDATE)
    full, short = whole.next(M * PER_UPDATE), cut.next(size)
    assert len(full) == M * PER_UPDATE and len(short) == size
    assert short.dtype == full.dtype and short.tolist() == full[:size].tolist()
