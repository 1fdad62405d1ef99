import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from oneshot.errors import OneshotError
from oneshot.windows import random_passes, sub_demonstrations, window_count, window_indices


@st.composite
def length_and_window(draw):
    length = draw(st.integers(min_value=1, max_value=600))
    return length, draw(st.integers(min_value=1, max_value=length))


@given(length_and_window())
def test_every_window_has_exactly_m_consecutive_pairs(case):
    length, m = case
    index = window_indices(length, m)
    assert index.shape == (length - m + 1, m) == (window_count(length, m), m)
    assert np.all(np.diff(index, axis=1) == 1)


@given(length_and_window())
def test_window_starts_are_consecutive_from_zero(case):
    length, m = case
    np.testing.assert_array_equal(window_indices(length, m)[:, 0], np.arange(length - m + 1))


@given(length_and_window())
def test_windows_cover_the_demonstration_and_stay_inside_it(case):
    length, m = case
    index = window_indices(length, m)
    assert index.min() == 0 and index.max() == length - 1
    np.testing.assert_array_equal(np.unique(index), np.arange(length))


def test_extreme_windows():
    np.testing.assert_array_equal(window_indices(5, 5), [[0, 1, 2, 3, 4]])
    np.testing.assert_array_equal(window_indices(3, 1), [[0], [1], [2]])


@pytest.mark.parametrize(("length", "m"), [(10, 0), (10, -1), (10, 11), (0, 1)])
def test_window_length_out_of_range_is_a_clear_error(length, m):
    with pytest.raises(OneshotError, match="0 < m <= T"):
        window_indices(length, m)


@pytest.mark.parametrize("m", [2.5, "3", True])
def test_window_length_must_be_an_integer(m):
    with pytest.raises(OneshotError, match="integer"):
        window_count(10, m)


def test_sub_demonstrations_slice_the_episode(cartpole_demo):
    states, actions = sub_demonstrations(cartpole_demo, 7)
    count = len(cartpole_demo) - 6
    assert states.shape == (count, 7, 4) and actions.shape == (count, 7)
    np.testing.assert_array_equal(states[3], cartpole_demo.observations[3:10])
    np.testing.assert_array_equal(actions[-1], cartpole_demo.actions[-7:])


@given(st.integers(min_value=1, max_value=50), st.integers(min_value=0, max_value=2**32 - 1))
def test_each_pass_visits_every_window_once_in_a_fresh_order(count, seed):
    stream = random_passes(count, np.random.default_rng(seed))
    passes = [[next(stream) for _ in range(count)] for _ in range(3)]
    for order in passes:
        assert sorted(order) == list(range(count))
    if count >= 6:
        assert len({tuple(order) for order in passes}) > 1


def test_random_passes_need_a_window():
    with pytest.raises(OneshotError):
        next(random_passes(0, np.random.default_rng(0)))
