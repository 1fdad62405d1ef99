"""Windows of several demonstrations, the two window orders and the lengths a window may have."""

import itertools

import numpy as np
import pytest

from oneshot.errors import OneshotError
from oneshot.windows import (
    demonstration_windows,
    random_passes,
    window_count,
    window_indices,
    window_order,
)


def test_windows_of_several_demonstrations_never_cross_from_one_to_the_next():
    rows = demonstration_windows([3, 4, 2], 2)
    np.testing.assert_array_equal(rows, [[0, 1], [1, 2], [3, 4], [4, 5], [5, 6], [7, 8]])
    np.testing.assert_array_equal(demonstration_windows([6], 4), window_indices(6, 4))


def test_a_window_too_long_for_one_of_the_demonstrations_is_refused():
    with pytest.raises(OneshotError, match="0 < m <= T"):
        demonstration_windows([5, 2], 3)


def test_a_numpy_integer_is_a_window_length():
    assert window_count(10, np.int64(4)) == 7


def test_the_sequential_order_is_the_episodes_own_over_and_over():
    assert list(itertools.islice(window_order(3, "sequential", seed=5), 7)) == [0, 1, 2, 0, 1, 2, 0]


def test_the_random_order_is_the_seeds_fresh_passes():
    drawn = list(itertools.islice(window_order(6, "random", seed=11), 18))
    again = list(itertools.islice(window_order(6, "random", seed=11), 18))
    expected = list(itertools.islice(random_passes(6, np.random.default_rng(11)), 18))
    assert drawn == again == expected
    other = list(itertools.islice(window_order(6, "random", seed=12), 18))
    assert other != drawn


def test_an_unknown_order_is_a_clear_error():
    with pytest.raises(OneshotError, match="window order must be one of"):
        window_order(3, "backwards", seed=0)


def test_one_window_is_enough_for_random_passes():
    assert list(itertools.islice(random_passes(1, np.random.default_rng(0)), 3)) == [0, 0, 0]
