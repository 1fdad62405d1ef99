import matplotlib
import matplotlib.pyplot as plt
import pytest

from oneshot.pictures.figures import window_small_multiples

matplotlib.use("Agg")


@pytest.mark.parametrize("windows", [[(10, 0)], [(10, 0), (50, 20), (5, 3)]])
def test_small_multiples_draw_one_row_per_window(cartpole_demo, windows):
    fig = window_small_multiples(cartpole_demo, windows, ["x", "v", "theta", "omega"], "push")
    rows = fig.subfigs
    assert len(rows) == len(windows)
    for row, (m, k) in zip(rows, windows, strict=True):
        assert f"m = {m}: pairs t = {k} to {k + m - 1}" in row.axes[0].get_title()
    plt.close(fig)
