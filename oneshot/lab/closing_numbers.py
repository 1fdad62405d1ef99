"""The closing chapter's tables and numbers: every method on every task, from committed results.

The book's two reproductions (``book/results/reproduction``, the paper's
CartPole and Pendulum, and ``book/results/hopper``) score every method on
the same 100 test episodes.  :func:`load` reads both into one record of the
reproduction's shape, so chapter 6's measures (``oneshot.lab.comparisons``:
the gap to the expert) apply to all three tasks.  The functions here turn
it into what the closing chapter shows: one table per task beside the
paper's Table 1 (:func:`task_table`), an overview of every method's gap to
the expert (:func:`overview_table`), and the numbers its cheat sheet and
the introduction's findings quote (:func:`numbers`), each under the name the
text reads.  Nothing here trains or plays a policy.
"""

from pathlib import Path

import numpy as np

from oneshot import paper
from oneshot.lab import comparisons, reproduce
from oneshot.lab.comparisons import gap, key, meets_target, methods_of
from oneshot.lab.reporting import SHORT_LABELS, Cell, Interval, listing, markdown_table
from oneshot.lab.reproduction_numbers import table2_numbers

TASKS = ("CartPole-v1", "Pendulum-v1", "Hopper-v5")
"""The book's three tasks, in the order its chapters meet them."""

METHODS = ("trpo", "gan-literal", "gan", "gan+mirror", "bc", "bc+mirror", "gail")
"""The rows of every table, in this order; a task shows those its results hold."""

PAIRS = (("gan", "bc"), ("gan+mirror", "bc+mirror"))
"""The GAN and BC trained on the same data: the demonstration, and it with its mirror image."""

OFFLINE = ("gan-literal", "gan", "gan+mirror", "bc", "bc+mirror")
"""The methods that learn from the demonstration alone, with no step in the environment."""


def load(book: Path) -> dict:
    """The two reproductions in ``book`` (the book's results folder) as one record: the
    test episodes, the training seeds and every task's rows, CartPole, Pendulum, Hopper.

    Raises ``ValueError`` if the two were not scored on the same test episodes from the
    same training seeds, which would make their rows incomparable.
    """
    paper_run = reproduce.load_results(book / "reproduction" / "results.json")
    hopper = reproduce.load_results(book / "hopper" / "results.json")
    for field in ("evaluation_seeds", "training_seeds"):
        if paper_run[field] != hopper[field]:
            raise ValueError(f"the reproductions differ in {field}: {paper_run[field]} "
                             f"and {hopper[field]}")
    environments = {**paper_run["environments"], **hopper["environments"]}
    return {"evaluation_seeds": paper_run["evaluation_seeds"],
            "training_seeds": paper_run["training_seeds"],
            "environments": {env_id: environments[env_id] for env_id in TASKS},
            "paper_run": paper_run}


def methods(results: dict, env_id: str) -> list[str]:
    """The methods of :data:`METHODS` that one task's results hold, in that order."""
    rows = methods_of(results, env_id)
    return [method for method in METHODS if method in rows]


def _paper(env_id: str, method: str) -> str | None:
    """The paper's Table 1 entry a row faces: its expert, or its one GAN for both
    readings of it; None where it reports none."""
    if env_id not in paper.TABLE1 or method not in ("trpo", "gan-literal", "gan"):
        return None
    return paper.table1_text(env_id, "trpo" if method == "trpo" else "gan")


def task_table(results: dict, env_id: str) -> str:
    """One task's rows as a bare Markdown table: per method the paper's number where it
    has one (a task of the paper only), the mean return over the test episodes, its 95%
    interval, and the gap to the expert (``oneshot.lab.comparisons.gap``)."""
    rows = methods_of(results, env_id)
    quoted = env_id in paper.TABLE1
    table: list[list[Cell]] = []
    for method in methods(results, env_id):
        row = rows[method]
        table.append([SHORT_LABELS[method], *([_paper(env_id, method)] if quoted else []),
                      row["mean"], Interval(*row["ci95"]),
                      f"{gap(results, env_id, method):.1%}"])
    header = ["method", *(["paper"] if quoted else []), "mean", "95% interval", "gap"]
    precision = [0, *([0] if quoted else []), 1, 1, 0]
    return markdown_table(header, table, precision=precision, align="l" + "r" * (len(header) - 1),
                          thousands=True)


def overview_table(results: dict) -> str:
    """Every imitator's gap to the expert on every task, as a bare Markdown table, marked
    ✓ where it meets the task's target; a blank where the method was not run."""
    table: list[list[Cell]] = []
    for method in (m for m in METHODS if m != "trpo"):
        cells: list[Cell] = []
        for env_id in TASKS:
            if method not in methods_of(results, env_id):
                cells.append(None)
                continue
            mark = " ✓" if meets_target(results, env_id, method) else ""
            cells.append(f"{gap(results, env_id, method):.1%}{mark}")
        table.append([SHORT_LABELS[method], *cells])
    return markdown_table(["method", *TASKS], table, align="l" + "r" * len(TASKS))


def tables(results: dict) -> dict[str, str]:
    """The chapter's tables by glued name: ``tab-closing-overview`` and one per task,
    ``tab-closing-KEY`` (``cartpole``, ``pendulum``, ``hopper``)."""
    return {"tab-closing-overview": overview_table(results),
            **{f"tab-closing-{key(env_id)}": task_table(results, env_id) for env_id in TASKS}}


def _name(method: str, env_id: str) -> str:
    return f"{method.replace('-', '_').replace('+', '_')}_{key(env_id)}"


def pairings(results: dict) -> list[tuple[str, str, str]]:
    """Every (task, GAN, BC) of :data:`PAIRS` whose two methods the task's results hold."""
    return [(env_id, gan, bc) for env_id in TASKS for gan, bc in PAIRS
            if {gan, bc} <= set(methods_of(results, env_id))]


def best_offline(results: dict, env_id: str) -> list[str]:
    """The methods of :data:`OFFLINE` with the highest mean return on one task, in the
    order of :data:`OFFLINE`: more than one where they tie (at 500 on CartPole, say)."""
    rows = methods_of(results, env_id)
    held = [m for m in OFFLINE if m in rows]
    top = max(rows[m]["mean"] for m in held)
    return [m for m in held if rows[m]["mean"] == top]


def numbers(results: dict) -> dict[str, object]:
    """Every number the closing chapter and the introduction's findings quote, by name.

    Per task and method (``gan_mirror_pendulum``: a ``-`` or ``+`` is written ``_``) the
    mean, the ends of its 95% interval (``_ci_low``, ``_ci_high``), its gap to the expert
    (``_gap``) and, where the expert's return is positive, its share of it (``_share``);
    per task the target (``target_KEY``), the methods that meet it (``met_KEY``, as prose
    lists them), the best methods without environment steps (``offline_best_KEY``, their
    labels as prose lists them, more than one where they tie, with the ``_gap`` they
    share), and GAIL's environment steps per seed (``gail_steps_KEY``).  Over the tasks,
    how many pairings of the GAN and BC on the same data there are (``pairings``), in how
    many BC scores higher (``bc_ahead``) and in how many the GAN (``gan_ahead``), the most
    minutes, all seeds, BC took in any (``bc_minutes_max``) against the fewest the GAN took
    (``gan_minutes_min``).  From chapter 5's Table 2, the least and most times TRPO's
    minutes per iteration are the GAN's (``ratio_min``, ``ratio_max``) and the paper's
    (``paper_ratio_min``, ``_max``).
    """
    found: dict[str, object] = {}
    for env_id in TASKS:
        rows = methods_of(results, env_id)
        expert = rows["trpo"]["mean"]
        for method in methods(results, env_id):
            row, name = rows[method], _name(method, env_id)
            found |= {name: row["mean"], f"{name}_ci_low": row["ci95"][0],
                      f"{name}_ci_high": row["ci95"][1],
                      f"{name}_gap": gap(results, env_id, method)}
            if expert > 0:  # a share of a cost (Pendulum's) would read upside down
                found[f"{name}_share"] = row["mean"] / expert
        met = [SHORT_LABELS[m] for m in methods(results, env_id)
               if m != "trpo" and meets_target(results, env_id, m)]
        offline = best_offline(results, env_id)
        found |= {f"target_{key(env_id)}": comparisons.TARGETS[env_id],
                  f"met_{key(env_id)}": listing(met) if met else "no method",
                  f"offline_best_{key(env_id)}": listing([SHORT_LABELS[m] for m in offline]),
                  f"offline_best_{key(env_id)}_gap": gap(results, env_id, offline[0]),
                  f"gail_steps_{key(env_id)}": int(np.mean(rows["gail"]["env_steps"]))}
    paired = pairings(results)
    rows_of = {env_id: methods_of(results, env_id) for env_id in TASKS}
    timing = table2_numbers(results["paper_run"])
    return found | {
        "pairings": len(paired),
        "bc_ahead": sum(rows_of[e][bc]["mean"] > rows_of[e][gan]["mean"]
                        for e, gan, bc in paired),
        "gan_ahead": sum(rows_of[e][gan]["mean"] > rows_of[e][bc]["mean"]
                         for e, gan, bc in paired),
        "bc_minutes_max": max(rows_of[e][bc]["train_minutes"] for e, _, bc in paired),
        "gan_minutes_min": min(rows_of[e][gan]["train_minutes"] for e, gan, _ in paired),
        **{name: timing[name] for name in ("ratio_min", "ratio_max", "paper_ratio_min",
                                           "paper_ratio_max")}}

