"""The tables and quoted numbers: Markdown that renders as meant, and a run's table files."""

import csv
import json

import numpy as np
import pytest
from markdown_it import MarkdownIt

from oneshot import gan, imitation, results_dir
from oneshot.evaluate import Evaluation, return_statistics
from oneshot.lab import reproduce
from oneshot.lab.reporting import (
    Interval,
    PlusMinus,
    bench_numbers,
    bench_sizes,
    curve_reading,
    demo_fit,
    listing,
    listing_mismatches,
    markdown_name,
    markdown_table,
    score_reading,
    scores_table,
    shortcut_reading,
    state_reading,
    table1_against_paper,
    table1_markdown,
    table2_against_paper,
    write_tables,
)


def rendered(markdown: str) -> tuple[list[list[str]], list[str | None]]:
    """The cells of a table as a Markdown renderer reads them, header first, and the
    columns' alignments (the renderer of MyST, with GitHub's tables)."""
    tokens = MarkdownIt("commonmark").enable("table").parse(markdown)
    assert [t.type for t in tokens].count("table_open") == 1, markdown
    rows, cells, alignments = [], [], []
    for token in tokens:
        if token.type == "tr_open":
            cells = []
        elif token.type in ("th_open", "td_open"):
            cells.append("")
            if token.type == "th_open":
                style = token.attrGet("style")
                alignments.append(str(style).removeprefix("text-align:") if style else None)
        elif token.type == "inline":
            cells[-1] = token.content
        elif token.type == "tr_close":
            rows.append(cells)
    return rows, alignments


def test_a_table_renders_its_cells_with_the_precision_asked_for():
    table = markdown_table(
        ["name", "mean", "spread", "interval", "count", "missing"],
        [["a", 1.23456, PlusMinus(-2.0, 0.5), Interval(-3.14159, 2.71828), np.int64(100), None],
         ["b", np.float32(0.5), PlusMinus.of_interval(10.0, (7.0, 12.0)), Interval(0, 1), 3,
          "text"]],
        precision=2)
    rows, alignments = rendered(table)
    assert rows == [["name", "mean", "spread", "interval", "count", "missing"],
                    ["a", "1.23", "-2.00 ± 0.50", "[-3.14, 2.72]", "100", ""],
                    ["b", "0.50", "10.00 ± 2.50", "[0.00, 1.00]", "3", "text"]]
    assert alignments == [None] * 6
    assert table.endswith(" |\n") and not table.startswith("#")


def test_each_column_can_have_its_own_precision_alignment_and_grouped_digits():
    table = markdown_table(["setting", "return", "interval"],
                           [[300_000, 1234.5678, Interval(1000.04, 1500.06)], [True, 2.0, None]],
                           precision=[0, 1, 0], align="lrc", thousands=True)
    rows, alignments = rendered(table)
    assert rows[1:] == [["300,000", "1,234.6", "[1,000, 1,500]"], ["True", "2.0", ""]]
    assert alignments == ["left", "right", "center"]
    assert markdown_table(["a", "b"], [], align="-r").splitlines()[1] == "| --- | ---: |"


def test_a_pipe_in_a_cell_stays_in_its_cell():
    rows, _ = rendered(markdown_table(["a | b", "c"], [["x | y", "$|x|$"]]))
    assert rows == [["a | b", "c"], ["x | y", "$|x|$"]]


def test_a_table_refuses_rows_and_settings_that_do_not_match_its_columns():
    with pytest.raises(ValueError, match="row 1 has 1 cells for 2 columns"):
        markdown_table(["a", "b"], [[1, 2], [3]])
    with pytest.raises(ValueError, match="3 alignments"):
        markdown_table(["a", "b"], [[1, 2]], align="lrr")
    with pytest.raises(ValueError, match="1 precisions"):
        markdown_table(["a", "b"], [[1, 2]], precision=[1])


def test_a_list_is_joined_as_prose_joins_it():
    assert listing(["a"]) == "a"
    assert listing(["a", "b"]) == "a and b"
    assert listing(["a", "b", "c"]) == "a, b and c"
    with pytest.raises(ValueError):
        listing([])


def test_a_variants_powers_of_ten_become_math():
    assert markdown_name("budget 10^6") == "budget $10^{6}$"
    assert markdown_name("budget 3 x 10^5") == "budget $3 \\times 10^{5}$"
    assert markdown_name("16 windows per update (batch 800)") == \
        "16 windows per update (batch 800)"


def test_table1_lists_the_reference_after_the_methods_where_there_is_one():
    row = return_statistics([[1.0, 2.0]])
    results = {"environments": {"Pendulum-v1": {"methods": {"trpo": row}, "optimal": row},
                                "CartPole-v1": {"methods": {"trpo": row}}}}
    labels = {"trpo": "the expert", "optimal": "the reference"}
    rows, _ = rendered(table1_markdown(results, labels))
    assert [cells[:2] for cells in rows[1:]] == [
        ["Pendulum-v1", "the expert"], ["Pendulum-v1", "the reference"],
        ["CartPole-v1", "the expert"]]
    low, high = row["ci95"]
    assert rows[1][2:] == [f"1.50 ± {row['std_episodes']:.2f}", "0.00",
                           f"[{low:.1f}, {high:.1f}]", "1 × 2"]


def test_the_table_files_of_a_run_hold_its_results(tmp_path):
    results = json.loads((results_dir() / "reproduction" / "results.json").read_text())
    results["quick"] = True
    write_tables(tmp_path, results, reproduce.LABELS)
    table1 = (tmp_path / "table1.md").read_text()
    assert table1.startswith("# Table 1: mean return (quick)\n\n")
    assert table1.removeprefix("# Table 1: mean return (quick)\n\n") == \
        table1_markdown(results, reproduce.LABELS)
    with (tmp_path / "table1.csv").open(newline="") as handle:
        table = list(csv.reader(handle))
    pendulum = results["environments"]["Pendulum-v1"]
    assert table[1][:3] == ["Pendulum-v1", "trpo", f"{pendulum['methods']['trpo']['mean']:.2f}"]
    assert len(table) == 1 + sum(len(entry["methods"]) + ("optimal" in entry)
                                 for entry in results["environments"].values())
    rows, _ = rendered((tmp_path / "table2.md").read_text().split("\n\n", 1)[1])
    timing = pendulum["timing"]["gan"]
    assert rows[2][:5] == ["Pendulum-v1", "gan", f"{timing['minutes_mean']:.2f}",
                           f"{timing['minutes_std']:.2f}", str(len(timing["runs"]))]


def test_table1_against_the_paper_leaves_blank_what_the_paper_or_one_policy_lacks():
    one, five = return_statistics([[1.0, 3.0]]), return_statistics([[1.0, 2.0], [3.0, 6.0]])
    entry = {"methods": {"trpo": one, "gan": five, "bc": five}, "optimal": one}
    labels = {"trpo": "expert", "gan": "GAN", "bc": "BC", "optimal": "reference"}
    table = table1_against_paper(entry, ["trpo", "gan", "bc"], labels,
                                 {"trpo": (4.0, None), "gan": (2.0, 0.5)},
                                 others={"random policy": one})
    rows, alignments = rendered(table)
    assert [cells[0] for cells in rows] == ["method", "expert", "GAN", "BC", "reference",
                                            "random policy"]
    low, high = five["ci95"]
    assert rows[2] == ["GAN", "2.00 ± 0.50", f"3.00 ± {five['std_episodes']:.2f}",
                       f"{five['std_seeds']:.2f}", f"[{low:.1f}, {high:.1f}]", "1.50"]
    # the paper gives the expert no spread; one policy has no spread over seeds
    assert rows[1][1] == "4.00" and rows[1][3] == "" and rows[1][5] == "0.50"
    for cells in rows[3:]:  # rows the paper does not report
        assert cells[1] == "" and cells[5] == "", cells
    assert rows[4][3] == rows[5][3] == ""
    assert alignments == ["left"] + ["right"] * 5


def test_table2_against_the_paper_compares_minutes_and_names_the_rate():
    runs = [{"iterations_per_second": 1000.0}, {"iterations_per_second": 3000.0}]
    results = {"environments": {"Pendulum-v1": {"timing": {
        "gan": {"minutes_mean": 5.0, "minutes_std": 0.25, "runs": runs}}}}}
    rows, _ = rendered(table2_against_paper(results, {"gan": "GAN"},
                                            {"Pendulum-v1": {"gan": (20.0, 2.0)}}))
    assert rows == [["environment", "method", "paper (min)", "reproduction (min)",
                     "iterations per s", "ratio"],
                    ["Pendulum-v1", "GAN", "20.00 ± 2.00", "5.00 ± 0.25", "2,000", "0.250"]]


def test_the_benchmarks_numbers_are_its_medians_ranges_and_verdicts():
    bench = json.loads((results_dir() / "bench" / "gan.json").read_text())
    numbers = bench_numbers(bench)
    medians = {env_id: entry["median"] for env_id, entry in bench["environments"].items()}
    for env_id, row in medians.items():
        assert numbers[f"bench-{env_id}-training_seconds"] == row["training_seconds"]
        assert numbers[f"bench-{env_id}-kflops"] == row["flops_per_sample"] / 1000
    minutes = [row["plain_seconds_extrapolated"] / 60 for row in medians.values()]
    assert (numbers["bench-plain-minutes-low"], numbers["bench-plain-minutes-high"]) == \
        (min(minutes), max(minutes))
    for key in bench["targets"]:
        missed = [env_id for env_id, row in medians.items() if not row["meets"][key]]
        verdict = numbers[f"bench-verdict-{key}"]
        assert verdict == "met on both environments" if not missed else \
            all(env_id in verdict for env_id in missed)
    assert numbers["bench-samples"] == bench["samples"] and numbers["bench-runs"] == 3


def test_the_bench_sizes_are_the_default_batch_its_updates_and_the_networks_weights(
        cartpole_demo, pendulum_demo):
    sizes = bench_sizes({"samples": 10_000}, [cartpole_demo, pendulum_demo])
    batch = gan.default_config("CartPole-v1").batch_size
    assert sizes["bench-batch"] == batch and sizes["bench-updates"] == 10_000 // batch
    weights = [sum(p.numel() for p in network.parameters())
               for demo in (cartpole_demo, pendulum_demo)
               for network in gan.initial_networks(gan.default_config(demo.env_id),
                                                   imitation.prepare(demo), 0)]
    assert (sizes["bench-weights-low"], sizes["bench-weights-high"]) == \
        (min(weights), max(weights))
    assert len(set(weights)) == 4  # G and D differ, and so do the tasks


def _quoted():
    """A function whose listing a walk-through may quote."""
    first = 1
    return first


def test_a_walk_through_is_held_to_its_listings_line_numbers():
    assert listing_mismatches(_quoted, {1: "def _quoted", 3: "first = 1"}, 4) == []
    missed = listing_mismatches(_quoted, {3: "return", 9: "anything"}, 5)
    assert missed == ["line 3 lacks 'return'", "line 9 lacks 'anything'", "4 lines, not 5"]


def test_a_runs_curves_read_as_the_text_quotes_them():
    # the gap d_expert - d_generated per point: 0.01, 0, 0.1, 0.3, 0.2 at 0 to 4 million
    curves = [{"samples": s * 1_000_000, "d_loss": [1.38 + d], "d_expert": [0.5 + g / 2],
               "d_generated": [0.5 - g / 2]}
              for s, d, g in zip(range(5), (0.0, 0.05, -0.02, 0.0, 0.01),
                                 (0.01, 0.0, 0.1, 0.3, 0.2), strict=True)]
    curve = curve_reading(curves)
    assert curve["d_loss_departure"] == pytest.approx(abs(1.43 - 2 * np.log(2)))
    assert curve["widest_departure"] == pytest.approx(0.15)
    assert curve["widest_gap"] == pytest.approx(0.3) and curve["widest_gap_at"] == 3.0
    assert curve["widest_gap_share"] == 0.75 and curve["final_gap"] == pytest.approx(0.2)
    assert curve["early_gap"] == pytest.approx(0.01)  # only the first point is in the tenth


def test_the_shortcut_reads_the_softmax_margin_after_the_first_snapshot_and_the_distances():
    distance = np.array([0.3, 0.2, 0.1])
    measured = {"softmax": [(distance * 0.1, np.array([-5.0, 0.02, -0.01])),
                            (distance * 0.3, np.array([-5.0, 0.04, 0.03]))],
                "gumbel": [(distance, np.zeros(3))] * 2,
                "straight-through": [(distance * 10, np.zeros(3))] * 2}
    reading = shortcut_reading(measured)
    assert reading["shortcut_margin_positive"] == 0.75
    assert reading["shortcut_margin_mean"] == pytest.approx(0.02)
    assert reading["shortcut_closer_than_gumbel"] == pytest.approx(0.1 / 0.02)
    assert reading["shortcut_closer_than_straight"] == pytest.approx(1 / 0.02)


def test_the_visited_states_are_read_by_distance_share_and_speed():
    states = np.array([[1.0, 0.0, -3.0], [1.0, 0.0, 1.0], [1.0, 0.0, 4.0]])
    reading = state_reading({"GAN": states}, {"GAN": np.array([0.1, 0.6, 0.9])},
                            {"GAN": "gan"})
    assert reading == {"gan_median_distance": 0.6, "gan_far_share": pytest.approx(2 / 3),
                       "gan_median_speed": 3.0}


def test_the_fit_to_a_demonstration_is_the_share_or_the_mean_error(cartpole_demo,
                                                                   pendulum_demo):
    assert demo_fit(lambda states: cartpole_demo.actions.copy(), cartpole_demo) == 1.0
    flipped = demo_fit(lambda states: 1 - cartpole_demo.actions, cartpole_demo)
    assert flipped == 0.0
    assert demo_fit(lambda states: pendulum_demo.actions + 0.25, pendulum_demo) == \
        pytest.approx(0.25)


def _scored(env_id, returns):
    return Evaluation(env_id, 0, np.array(returns, dtype=float), np.full(len(returns), 1))


def test_the_live_scores_are_read_and_tabulated_per_environment(cartpole_demo):
    scores = {"CartPole-v1": {"expert": _scored("CartPole-v1", [500.0, 500.0]),
                              "gan": _scored("CartPole-v1", [400.0, 450.0])}}
    reading = score_reading(scores, {"CartPole-v1": lambda s: cartpole_demo.actions},
                            {"CartPole-v1": cartpole_demo})
    assert reading == {"live_cartpole_gan": 425.0, "live_cartpole_expert": 500.0,
                       "live_cartpole_loss_ratio": 0.85, "live_cartpole_fit": 1.0}
    rows, alignments = rendered(scores_table(scores, ["TRPO expert", "GAN"]))
    assert rows == [["environment", "TRPO expert", "GAN"],
                    ["CartPole-v1", "500.00 ± 0.00", "425.00 ± 25.00"]]
    assert alignments == ["left", "right", "right"]
