"""The tables and quoted numbers of the book, made from committed results (chapters 4 to 7).

The experiments write records; this module turns them into what a page
shows: Markdown tables a chapter glues under a caption of its own
(:func:`markdown_table`), the tables a run writes beside its results
(``table1.md`` and ``table2.md``, with their CSV twins: :func:`write_tables`),
and the names and lists the prose quotes.  Nothing here runs an experiment or
reads a record; every function takes the results it formats.
"""

import csv
import re
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from oneshot.storage.writing import atomic_path


@dataclass(frozen=True)
class PlusMinus:
    """A number and its spread, shown as ``mean ± spread``.

    The spread is a standard deviation, or half the width of an interval
    (:meth:`of_interval`).
    """

    mean: float
    spread: float

    @classmethod
    def of_interval(cls, mean: float, interval: Sequence[float]) -> "PlusMinus":
        """``mean ± half-width`` of an interval such as a 95% one, ``(low, high)``.

        The half-width says how wide the interval is, not where it lies: a
        bootstrap interval need not be centred on the mean, and a table that
        must show where it lies shows an :class:`Interval` instead.
        """
        low, high = interval
        return cls(mean, (high - low) / 2)


@dataclass(frozen=True)
class Interval:
    """An interval shown by its ends, ``[low, high]``."""

    low: float
    high: float


Cell = str | int | float | np.integer | np.floating | PlusMinus | Interval | None
"""What a table's cell may hold: text as it is, a number, a spread, an interval, or nothing."""

_SEPARATORS = {"l": ":---", "c": ":---:", "r": "---:", "-": "---"}
"""The separator under a column's header for each letter of ``align``: left, centre, right,
and the renderer's default (left, in every renderer the book meets)."""


def markdown_table(header: Sequence[str], rows: Iterable[Sequence[Cell]],
                   precision: int | Sequence[int] = 2, align: str | None = None,
                   thousands: bool = False) -> str:
    """A GitHub and MyST pipe table: the header, a separator, one line per row.

    Numbers, spreads and intervals are written with ``precision`` decimals, one
    for the whole table or one per column; integers are written whole.
    ``align`` has a letter per column (``l``, ``c``, ``r``, or ``-`` for the
    default); none leaves every column to the renderer.  ``thousands`` groups
    digits by commas.  A ``|`` in a cell is escaped, so it cannot split the
    cell in two.  The table ends with a newline and has no heading, so a page
    can put it under a caption of its own.
    """
    columns = len(header)
    digits = [precision] * columns if isinstance(precision, int) else list(precision)
    separators = ["---"] * columns if align is None else [_SEPARATORS[a] for a in align]
    if len(digits) != columns or len(separators) != columns:
        raise ValueError(f"{columns} columns, {len(digits)} precisions and "
                         f"{len(separators)} alignments")
    lines = [_line(header), _line(separators)]
    for number, row in enumerate(rows):
        if len(row) != columns:
            raise ValueError(f"row {number} has {len(row)} cells for {columns} columns: {row}")
        lines.append(_line([_cell(value, places, thousands)
                            for value, places in zip(row, digits, strict=True)]))
    return "\n".join(lines) + "\n"


def _line(cells: Sequence[str]) -> str:
    return "| " + " | ".join(cell.replace("|", "\\|") for cell in cells) + " |"


def _cell(value: Cell, places: int, thousands: bool) -> str:
    group = "," if thousands else ""
    if value is None:
        return ""
    if isinstance(value, PlusMinus):
        return f"{value.mean:{group}.{places}f} ± {value.spread:{group}.{places}f}"
    if isinstance(value, Interval):
        return f"[{value.low:{group}.{places}f}, {value.high:{group}.{places}f}]"
    # numpy's integers and floats count too; a bool is a word, not the number 1
    if isinstance(value, bool | np.bool_):
        return str(value)
    if isinstance(value, int | np.integer):
        return f"{value:{group}d}"
    if isinstance(value, float | np.floating):
        return f"{value:{group}.{places}f}"
    return str(value)


def listing(words: Sequence[str]) -> str:
    """Words as prose lists them: ``a``, ``a and b``, ``a, b and c``."""
    if not words:
        raise ValueError("an empty list has no words to join")
    return words[0] if len(words) == 1 else ", ".join(words[:-1]) + " and " + words[-1]


def markdown_name(name: str) -> str:
    """A study variant's name as a MyST table shows it, its powers of ten as math.

    ``budget 10^6`` becomes ``budget $10^{6}$``, and ``3 x 10^5`` a product.
    """
    def power(match: re.Match) -> str:
        factor = f"{match[1]} \\times " if match[1] else ""
        return f"${factor}10^{{{match[2]}}}$"

    return re.sub(r"(?:(\d+) x )?10\^(\d+)", power, name)


# --- The GAN benchmark's numbers (``oneshot.lab.bench_gan``) --------------------------

BENCH_MEDIANS = ("floor_seconds", "plain_seconds_extrapolated", "eager_seconds_extrapolated",
                 "training_seconds", "package_wait_seconds", "cold_compile_seconds",
                 "imitate_seconds", "five_seeds_imitate_seconds", "training_over_floor",
                 "eager_over_plain", "compiled_over_plain", "five_over_one_seed",
                 "five_seed_floor_over_one_seed", "product_gflops")
"""The medians of a benchmark report the appendix quotes per environment."""
BENCH_SPREADS = ("compiled_over_plain", "training_over_floor", "eager_over_plain",
                 "imitate_seconds", "five_over_one_seed", "five_seed_floor_over_one_seed",
                 "cold_compile_seconds", "package_wait_seconds")
"""The medians the text quotes as a range over the environments, lowest to highest."""


def bench_numbers(bench: dict) -> dict[str, object]:
    """The numbers the appendix quotes from a GAN benchmark report, by the names it reads.

    ``bench-ENV-KEY`` for each of :data:`BENCH_MEDIANS` (and the thousands of
    flops per sample, the plain and the fast policies' mean returns),
    ``bench-KEY-low`` and ``-high`` over the environments for each of
    :data:`BENCH_SPREADS` and for the plain trainer's extrapolated minutes
    (``plain-minutes``), the report's budgets, runs, processor, targets, and
    each target's verdict as the report judges it.
    """
    environments = bench["environments"]
    medians = {env_id: entry["median"] for env_id, entry in environments.items()}
    numbers: dict[str, object] = {}
    for env_id, entry in environments.items():
        for key in BENCH_MEDIANS:
            numbers[f"bench-{env_id}-{key}"] = entry["median"][key]
        numbers[f"bench-{env_id}-kflops"] = entry["median"]["flops_per_sample"] / 1000
        for name in ("plain", "fast"):
            numbers[f"bench-{env_id}-{name}_mean"] = entry["quality"][f"{name}_mean"]
    for key in ("samples", "plain_samples", "quality_samples"):
        numbers[f"bench-{key}"] = bench[key]
    numbers["bench-runs"] = len(next(iter(environments.values()))["runs"])
    numbers["bench-cpu"] = bench["provenance"]["cpu"]
    numbers["bench-cores"] = bench["provenance"]["cores"]
    spreads = {"plain-minutes": [row["plain_seconds_extrapolated"] / 60
                                 for row in medians.values()]}
    spreads |= {key: [row[key] for row in medians.values()] for key in BENCH_SPREADS}
    for name, values in spreads.items():
        numbers[f"bench-{name}-low"] = min(values)
        numbers[f"bench-{name}-high"] = max(values)
    for key, value in bench["targets"].items():
        numbers[f"bench-target-{key}"] = value
        missed = [env_id for env_id, row in medians.items() if not row["meets"][key]]
        numbers[f"bench-verdict-{key}"] = ("met on both environments" if not missed
                                           else "missed on " + listing(missed))
    return numbers


# --- Tables 1 and 2 of a reproduction (``oneshot.lab.reproduce``) ------------------


def table1_rows(entry: dict) -> list[tuple[str, dict]]:
    """One environment's rows of Table 1: every method, then the reference where there is one."""
    reference = [("optimal", entry["optimal"])] if "optimal" in entry else []
    return [*entry["methods"].items(), *reference]


def table1_markdown(results: dict, labels: Mapping[str, str]) -> str:
    """Table 1 of a reproduction's results as a bare Markdown table, each method named by
    ``labels`` (``oneshot.lab.reproduce.LABELS``).

    Nothing but the table (no heading), so a page can put it under a caption of its own.
    """
    header = ["environment", "method", "mean ± std over episodes", "std over seeds",
              "95% interval", "seeds × episodes"]
    rows = [[env_id, labels[method], PlusMinus(row["mean"], row["std_episodes"]),
             row["std_seeds"], Interval(*row["ci95"]),
             f"{len(row['returns'])} × {len(row['returns'][0])}"]
            for env_id, entry in results["environments"].items()
            for method, row in table1_rows(entry)]
    # the text columns' zeros are never used
    return markdown_table(header, rows, precision=[0, 0, 2, 2, 1, 0])


Published = tuple[float, float | None]
"""A number a paper prints, its mean and the spread beside it (None where it gives none);
``oneshot.paper.Score`` is one."""


def _published(number: Published) -> Cell:
    mean, spread = number
    return mean if spread is None else PlusMinus(mean, spread)


def table1_against_paper(entry: dict, methods: Sequence[str], labels: Mapping[str, str],
                         published: Mapping[str, Published],
                         others: Mapping[str, dict] | None = None) -> str:
    """One environment's rows of Table 1 beside the paper's numbers, as a bare Markdown table.

    ``entry`` is the environment's part of a reproduction's results; its
    ``methods`` are shown in that order, named by ``labels``, then its
    reference where there is one, then ``others``: rows that are no method of
    the run (a random policy), each a :func:`oneshot.evaluate.return_statistics`
    record under the name the table shows.  ``published`` holds the paper's
    number for the rows it reports; the others leave the paper's column and
    the ratio (reproduction over paper) empty.  A row of one policy (the
    expert, the reference, a random policy) has no spread over seeds.
    """
    header = ["method", "paper", "reproduction", "std over seeds", "95% interval",
              "ratio"]
    named = [(labels[method], entry["methods"][method], published.get(method))
             for method in methods]
    named += [(labels[name], row, None) for name, row in table1_rows(entry)
              if name not in entry["methods"]]
    named += [(name, row, None) for name, row in (others or {}).items()]
    rows: list[list[Cell]] = []
    for label, row, paper in named:
        rows.append([label, None if paper is None else _published(paper),
                     PlusMinus(row["mean"], row["std_episodes"]),
                     row["std_seeds"] if len(row["returns"]) > 1 else None,
                     Interval(*row["ci95"]),
                     None if paper is None else row["mean"] / paper[0]])
    return markdown_table(header, rows, precision=[0, 2, 2, 2, 1, 2], align="lrrrrr")


def table2_against_paper(results: dict, labels: Mapping[str, str],
                         published: Mapping[str, Mapping[str, Published]]) -> str:
    """Table 2 of a reproduction's results beside the paper's, as a bare Markdown table.

    Per environment and timed method: the paper's minutes (``published``, by
    environment and method, as ``oneshot.paper.TABLE2``), the reproduction's,
    both mean ± std over the timed runs, the iterations per second those runs
    ran at, and the ratio of the two means (reproduction over paper).
    """
    header = ["environment", "method", "paper (min)", "reproduction (min)",
              "iterations per s", "ratio"]
    rows = [[env_id, labels[method], _published(published[env_id][method]),
             PlusMinus(timing["minutes_mean"], timing["minutes_std"]),
             float(np.mean([run["iterations_per_second"] for run in timing["runs"]])),
             timing["minutes_mean"] / published[env_id][method][0]]
            for env_id, entry in results["environments"].items()
            for method, timing in entry["timing"].items()]
    return markdown_table(header, rows, precision=[0, 0, 2, 2, 0, 3], align="llrrrr",
                          thousands=True)


def write_tables(out: Path, results: dict, labels: Mapping[str, str]) -> None:
    """Tables 1 and 2 of a reproduction's results as CSV and Markdown files in ``out``.

    The CSV files name the methods as the results do, for a program to read;
    ``table1.md`` names them by ``labels``.  A quick run's titles say so.
    """
    mark = " (quick)" if results["quick"] else ""
    header1 = ["environment", "method", "mean", "std over episodes", "std over seeds",
               "ci95 low", "ci95 high", "seeds", "episodes per seed"]
    header2 = ["environment", "method", "minutes for 1e7 iterations (mean)", "std", "runs",
               "measured iterations per run", "iterations per second", "extrapolated"]
    table1: list[list[str | int]] = []
    table2: list[list[str | int]] = []
    for env_id, entry in results["environments"].items():
        for method, row in table1_rows(entry):
            table1.append([env_id, method, f"{row['mean']:.2f}", f"{row['std_episodes']:.2f}",
                           f"{row['std_seeds']:.2f}", f"{row['ci95'][0]:.2f}",
                           f"{row['ci95'][1]:.2f}", len(row["returns"]),
                           len(row["returns"][0])])
        for method, timing in entry["timing"].items():
            rates = [r["iterations_per_second"] for r in timing["runs"]]
            table2.append([env_id, method, f"{timing['minutes_mean']:.2f}",
                           f"{timing['minutes_std']:.2f}", len(timing["runs"]),
                           timing["runs"][0]["measured_iterations"], f"{np.mean(rates):.0f}",
                           "yes" if timing["extrapolated"] else "no"])
    for name, header, table in (("table1", header1, table1), ("table2", header2, table2)):
        with atomic_path(out / f"{name}.csv") as tmp, tmp.open("w", newline="") as handle:
            csv.writer(handle).writerows([header, *table])
    for name, title, body in (
            ("table1", "Table 1: mean return", table1_markdown(results, labels)),
            ("table2", "Table 2: training minutes", markdown_table(header2, table2))):
        with atomic_path(out / f"{name}.md") as tmp:
            tmp.write_text(f"# {title}{mark}\n\n{body}")
