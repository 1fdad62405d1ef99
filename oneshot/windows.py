"""Sub-demonstrations: one episode cut into overlapping windows (chapter 3).

The paper trains on sub-demonstrations tau_k = {(s_t, a_t) : t in [k, k+m]}
"with the same length 0 < m <= T", k = 0, 1, ..., T-m+1.  Read literally the
two ranges disagree: [k, k+m] holds m+1 timesteps, and a window starting at
k = T-m+1 would run past the episode's end.  The consistent reading, used
everywhere in this book:

    a demonstration has T pairs, indexed t = 0, ..., T-1;
    tau_k holds the m pairs t = k, ..., k+m-1  (the half-open range [k, k+m));
    k = 0, ..., T-m, so there are exactly T-m+1 windows, each of exactly m pairs.

m = T gives the one window that is the whole episode; m = 1 gives every pair
on its own.  Every pair belongs to at least one window.
"""

import itertools
from collections.abc import Iterator

import numpy as np

from oneshot.demos import Demonstration
from oneshot.errors import OneshotError


def window_count(length: int, m: int) -> int:
    """The number of windows T-m+1; an error unless 0 < m <= T."""
    if isinstance(m, bool) or not isinstance(m, int | np.integer):
        raise OneshotError(f"window length m must be an integer, got {m!r}")
    if not 0 < m <= length:
        raise OneshotError(
            f"window length m={m} must satisfy 0 < m <= T, the demonstration's length T={length}"
        )
    return length - m + 1


def window_indices(length: int, m: int) -> np.ndarray:
    """Timestep indices of every window: row k is [k, k+1, ..., k+m-1].

    Shape (T-m+1, m).  Indexing a demonstration's arrays with it gives all
    windows at once without copying the episode into Python lists.
    """
    count = window_count(length, m)
    return np.arange(count)[:, None] + np.arange(m)[None, :]


def demonstration_windows(lengths: list[int], m: int) -> np.ndarray:
    """Every window of several demonstrations laid end to end, as rows of timestep indices.

    The demonstrations' arrays are concatenated in order (``oneshot.imitation.prepare``);
    row j holds one tau_k's m indices into that concatenation, and no window
    crosses from one demonstration into the next.  One demonstration gives
    :func:`window_indices`.
    """
    offsets = np.cumsum([0, *lengths[:-1]])
    return np.concatenate([window_indices(length, m) + offset
                           for length, offset in zip(lengths, offsets, strict=True)])


def sub_demonstrations(demo: Demonstration, m: int) -> tuple[np.ndarray, np.ndarray]:
    """All windows tau_k of ``demo``: states (T-m+1, m, obs_dim) and actions (T-m+1, m, ...)."""
    index = window_indices(len(demo), m)
    return demo.observations[index], demo.actions[index]


def random_passes(count: int, rng: np.random.Generator) -> Iterator[int]:
    """Window starts in a fresh random order on every pass, forever.

    This is the paper's "sub-demonstrations are fed into the model in random
    order": each pass visits every window exactly once, and no two passes
    share an order.
    """
    if count < 1:
        raise OneshotError(f"need at least one window, got {count}")
    while True:
        yield from rng.permutation(count).tolist()


ORDERS = ("random", "sequential")


def window_order(count: int, order: str, seed: int) -> Iterator[int]:
    """The window starts one training run reads, forever.

    'random' is the paper's order (:func:`random_passes`, drawn from
    ``seed``); 'sequential' is the episode's own, k = 0, 1, 2, ... and
    around again, chapter 3's counter-example.
    """
    if order == "sequential":
        return itertools.cycle(range(count))
    if order == "random":
        return random_passes(count, np.random.default_rng(seed))
    raise OneshotError(
        f"window order must be one of {ORDERS}, got {order!r}")
