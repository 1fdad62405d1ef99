"""The tables and quoted numbers of the book, made from committed results (chapters 4 to 7).

The experiments write records; this module turns them into what a page
shows: Markdown tables a chapter glues under a caption of its own
(:func:`markdown_table`), the tables a run writes beside its results
(``table1.md`` and ``table2.md``, with their CSV twins: :func:`write_tables`),
and the names, lists and readings the prose quotes (chapter 4 reads its live
runs through :func:`curve_reading`, :func:`shortcut_reading`,
:func:`score_reading` and :func:`state_reading`).  Nothing here trains,
evaluates or reads a record; every function takes the results it formats, and
at most runs a given policy, or a fresh network, on a demonstration's states.
"""

import csv
import inspect
import re
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from oneshot import gan, imitation
from oneshot.demos import Demonstration
from oneshot.evaluate import Evaluation
from oneshot.policies import Policy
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

SHORT_LABELS = {"trpo": "TRPO expert", "gan-literal": "GAN, literal", "gan": "GAN, chosen",
                "gan+mirror": "GAN + mirror", "bc": "BC", "bc+mirror": "BC + mirror",
                "gail": "GAIL", "optimal": "near-optimal planner"}
"""The methods' short names, where a column, a legend or a strip's titles are narrow (the
long ones are ``oneshot.lab.reproduce.LABELS``)."""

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

BENCH_MEDIANS = ("floor_seconds", "products_seconds", "plain_seconds_extrapolated",
                 "short_seconds_extrapolated", "eager_seconds_extrapolated",
                 "compiled_seconds", "training_seconds", "package_wait_seconds",
                 "cold_compile_seconds", "imitate_seconds", "five_seeds_imitate_seconds",
                 "training_over_floor", "short_over_plain", "eager_over_plain",
                 "fast_over_plain", "native_over_compiled", "five_over_one_seed",
                 "five_seed_floor_over_one_seed", "product_gflops", "products_over_floor",
                 "training_over_products")
"""The medians of a benchmark report the appendix quotes per environment."""
BENCH_SPREADS = ("fast_over_plain", "training_over_floor", "short_over_plain",
                 "eager_over_plain", "native_over_compiled", "imitate_seconds",
                 "five_over_one_seed", "five_seed_floor_over_one_seed",
                 "cold_compile_seconds", "package_wait_seconds", "products_over_floor",
                 "training_over_products")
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


def bench_sizes(bench: dict, demos: Iterable[Demonstration]) -> dict[str, int]:
    """The sizes the appendix quotes beside a GAN benchmark report.

    ``bench-batch``, the default batch of pairs; ``bench-updates``, the
    updates of the report's budget at that batch; ``bench-weights-low`` and
    ``-high``, the fewest and most weights of a network, G or D, at the
    default settings on each of ``demos``' tasks.
    """
    demos = list(demos)
    batch = gan.default_config(demos[0].env_id).batch_size
    weights = [sum(p.numel() for p in network.parameters()) for demo in demos
               for network in gan.initial_networks(gan.default_config(demo.env_id),
                                                   imitation.prepare(demo), 0)]
    return {"bench-batch": batch, "bench-updates": bench["samples"] // batch,
            "bench-weights-low": min(weights), "bench-weights-high": max(weights)}


# --- What chapter 4 reads in its live runs -------------------------------------------


def listing_mismatches(function: Callable, quoted: Mapping[int, str], length: int) -> list[str]:
    """Where a walk-through's line numbers miss ``function``'s listing; empty where none do.

    ``quoted`` maps a line number, counted from 1 as a numbered
    ``literalinclude`` counts, to text that line holds; ``length`` is the
    listing's number of lines.
    """
    lines = inspect.getsource(function).splitlines()
    missed = [f"line {number} lacks {text!r}" for number, text in quoted.items()
              if number > len(lines) or text not in lines[number - 1]]
    return missed + ([f"{len(lines)} lines, not {length}"] if len(lines) != length else [])


def curve_reading(curves: list[dict], k: int = 0) -> dict[str, float]:
    """What chapter 4 reads in seed ``k``'s curves of a GAN run (``GANResult.curves``).

    ``d_loss_departure``, D's loss's largest distance from the equilibrium's
    2 log 2; ``widest_departure``, either mean output's largest from 1/2; of
    the gap ``d_expert - d_generated``, the widest (``widest_gap``), where it
    is in millions of iterations (``widest_gap_at``) and as a share of the run
    (``widest_gap_share``), the last (``final_gap``), and the largest
    absolute one over the first tenth of the run (``early_gap``).
    """
    curve = {key: np.array([point[key][k] for point in curves])
             for key in ("d_loss", "d_expert", "d_generated")}
    samples = np.array([point["samples"] for point in curves])
    gap = curve["d_expert"] - curve["d_generated"]
    widest = int(np.argmax(gap))
    return {"d_loss_departure": float(np.abs(curve["d_loss"] - 2 * np.log(2)).max()),
            "widest_departure": float(max(np.abs(curve[side] - 0.5).max()
                                          for side in ("d_expert", "d_generated"))),
            "widest_gap": float(gap[widest]), "widest_gap_at": float(samples[widest] / 1e6),
            "widest_gap_share": float(samples[widest] / samples[-1]),
            "final_gap": float(gap[-1]),
            "early_gap": float(np.abs(gap[samples <= 0.1 * samples[-1]]).max())}


Shortcut = Mapping[str, Sequence[tuple[np.ndarray, np.ndarray]]]
"""Per discrete path, per seed, ``oneshot.gan.shortcut_measures``: the distance from
one-hot and D's margin, per snapshot."""


def shortcut_reading(measured: Shortcut) -> dict[str, float]:
    """What chapter 4 reads in its shortcut figure, by the names the text quotes.

    ``shortcut_margin_positive``, the share of the softmax path's snapshots
    after the first (every seed's) where D rates the expert's pair above G's,
    ``shortcut_margin_mean`` the margin's mean there; and how many times
    closer to one-hot the softmax path's G ends than the Gumbel path's
    (``shortcut_closer_than_gumbel``) and straight-through's
    (``shortcut_closer_than_straight``), each from its seeds' mean last
    distance.
    """
    final = {kind: float(np.mean([distance[-1] for distance, _ in runs]))
             for kind, runs in measured.items()}
    margins = np.concatenate([margin[1:] for _, margin in measured["softmax"]])
    return {"shortcut_margin_positive": float(np.mean(margins > 0)),
            "shortcut_margin_mean": float(margins.mean()),
            "shortcut_closer_than_gumbel": final["gumbel"] / final["softmax"],
            "shortcut_closer_than_straight": final["straight-through"] / final["softmax"]}


def state_reading(visited: Mapping[str, np.ndarray], distances: Mapping[str, np.ndarray],
                  names: Mapping[str, str], speed: int = 2, far: float = 0.5
                  ) -> dict[str, float]:
    """Where each policy's visited states lie, by the names a text quotes.

    For each policy of ``visited``, under its prefix in ``names``
    (``gan_...``): ``median_distance`` and ``far_share`` (farther than
    ``far``) of its states' distances to the demonstration
    (``oneshot.falls.distance_to_demonstration``), and ``median_speed``, the
    median absolute value of observation column ``speed`` (Pendulum's
    angular velocity).
    """
    numbers: dict[str, float] = {}
    for name, states in visited.items():
        prefix = names[name]
        numbers |= {f"{prefix}_median_distance": float(np.median(distances[name])),
                    f"{prefix}_far_share": float(np.mean(distances[name] > far)),
                    f"{prefix}_median_speed": float(np.median(np.abs(states[:, speed])))}
    return numbers


def demo_fit(policy: Policy, demo: Demonstration) -> float:
    """How closely ``policy`` acts as the expert did on the demonstration's own states.

    The measure of the study's "fit to the demo" (``oneshot.lab.study``): for
    a discrete action the share of the expert's actions it takes, for a
    continuous one the mean absolute difference from the expert's (a torque,
    on Pendulum's range of 4).
    """
    actions, expert = policy(demo.observations).reshape(-1), demo.actions.reshape(-1)
    if demo.actions.ndim == 1:
        return float(np.mean(actions == expert))
    return float(np.mean(np.abs(actions - expert)))


def score_reading(scores: Mapping[str, Mapping[str, Evaluation]],
                  policies: Mapping[str, Policy],
                  demos: Mapping[str, Demonstration]) -> dict[str, float]:
    """What chapter 4 reads in the scores of its live runs, by the names it quotes.

    Per environment (``live_cartpole_...``): the GAN's (``scores[env_id]["gan"]``)
    and the expert's mean return, the GAN's loss over the expert's
    (``loss_ratio``; for rewards that are costs, how many times as much it
    loses), and the GAN policy's :func:`demo_fit` to the environment's
    demonstration.
    """
    numbers: dict[str, float] = {}
    for env_id, by_policy in scores.items():
        prefix, gan_mean = f"live_{env_id.split('-')[0].lower()}_", by_policy["gan"].mean
        numbers |= {f"{prefix}gan": gan_mean, f"{prefix}expert": by_policy["expert"].mean,
                    f"{prefix}loss_ratio": gan_mean / by_policy["expert"].mean,
                    f"{prefix}fit": demo_fit(policies[env_id], demos[env_id])}
    return numbers


def scores_table(scores: Mapping[str, Mapping[str, Evaluation]], labels: Sequence[str]) -> str:
    """Scores as a bare Markdown table: a row per environment, a column per policy.

    ``scores`` maps an environment to each policy's
    :class:`oneshot.evaluate.Evaluation`, its mean ± standard deviation over
    the episodes shown; ``labels`` names the policies' columns, in the order
    of each environment's policies.
    """
    rows: list[list[Cell]] = [
        [env_id, *(PlusMinus(score.mean, score.std) for score in by_policy.values())]
        for env_id, by_policy in scores.items()]
    return markdown_table(["environment", *labels], rows, align="l" + "r" * len(labels))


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
