"""Chapter 4's tables and quoted numbers of the committed study (``oneshot.lab.study``).

The study's rows, one per variant and environment, become the chapter's two
tables (:func:`study_table`) and every number its prose quotes about them
(:func:`study_numbers`), under the names the text reads.  The numbers the
chapter's checks compare (the worst row at the full budget, the base's
lowest seed, ...) are among them, so a check asserts a claim on the numbers
the text prints rather than deriving them again.
"""

from pathlib import Path
from typing import Any

import numpy as np

from oneshot import paper
from oneshot.lab import study
from oneshot.lab.reporting import markdown_name, markdown_table

SHORT = {"CartPole-v1": "cp", "Pendulum-v1": "pd"}
"""The prefix of an environment's numbers: ``study_cp_base`` is CartPole's base."""

VARIANT_KEYS = {
    "base": "base", "saturating": "saturating G loss",
    "batch": "16 windows per update (batch 800)", "budget": "budget 10^6",
    "bc": "behavioural cloning", "gan_mirror": study.GAN_MIRROR.name,
    "bc_mirror": study.BC_MIRROR.name, "gumbel": "Gumbel-softmax action into D",
    "softmax": "softmax action into D (shortcut)",
    "m25": "m = 25, 16 windows per update", "m100": "m = 100, 4 windows per update",
    "start0": "demonstration from reset(seed=0)", "start2": "demonstration from reset(seed=2)"}
"""The key of each variant in the names of its numbers: ``study_pd_start0`` is the mean
return of Pendulum's variant "demonstration from reset(seed=0)"."""


def paper_study(folder: Path) -> dict[str, list[dict]]:
    """The committed study of the paper's two tasks (chapter 7 reads Hopper's), in study
    order: CartPole, then Pendulum."""
    return {env_id: rows for env_id, rows in study.load_study(folder).items()
            if env_id in paper.ENVIRONMENTS}


def study_tables(results: dict[str, list[dict]]) -> dict[str, str]:
    """Each environment's :func:`study_table`, under the name chapter 4 glues it:
    ``tab-gan-study-cartpole``, ``tab-gan-study-pendulum``."""
    return {f"tab-gan-study-{env_id.split('-')[0].lower()}": study_table(rows)
            for env_id, rows in results.items()}


def study_table(rows: list[dict]) -> str:
    """One environment's study as a bare Markdown table: per variant its mean return,
    the spread of its seeds' means, the means themselves and its mean fit to the
    demonstration."""
    header = ["variant", "mean return", "std across seeds", "per-seed means",
              "fit to the demo"]
    table = [[markdown_name(row["name"]), row["mean"], row["std_across_seeds"],
              ", ".join(f"{m:.0f}" for m in row["seed_means"]),
              float(np.mean(row["demo_fit"]))] for row in rows]
    return markdown_table(header, table, [0, 2, 2, 0, 3], align="lrrrr")


def _full_budget(rows: dict[str, dict]) -> list[dict]:
    """The rows of the paper's model at the paper's budget: the GAN, no mirror image."""
    return [row for name, row in rows.items() if row["method"] == "gan"
            and not row["mirrored"] and name != study.BUDGET_1E6.name]


def environment_numbers(listed: list[dict], env_id: str) -> dict[str, Any]:
    """One environment's numbers of the study, as chapter 4 quotes and checks them.

    Each variant's mean return under its key (:data:`VARIANT_KEYS`); the
    base's lowest and highest seed and its spread; among the GAN rows at the
    full budget the best and worst mean and their names, the worst but the
    base's (``others_worst``), the best's lead over the base and over the
    next best (``second_name``, ``best_over_second``), the lowest and highest
    mean fit; the 10^6 budget's fit, the mirror's lowest and highest seed,
    BC's lowest seed and its count of seeds, the base's and BC's training
    seconds and their ratio, and the study's pick (``chosen_name``).
    """
    rows = {row["name"]: row for row in listed}
    base, bc, mirror = rows["base"], rows[study.BC_BASE.name], rows[study.GAN_MIRROR.name]
    full = sorted(_full_budget(rows), key=lambda row: row["mean"])
    fits = [float(np.mean(row["demo_fit"])) for row in full]
    numbers: dict[str, Any] = {key: rows[name]["mean"] for key, name in VARIANT_KEYS.items()
                               if name in rows}
    return numbers | {
        "base_low": min(base["seed_means"]), "base_high": max(base["seed_means"]),
        "base_spread": base["std_across_seeds"],
        "best": full[-1]["mean"], "best_name": full[-1]["name"],
        "worst": full[0]["mean"], "worst_name": full[0]["name"],
        "others_worst": min(row["mean"] for row in full if row is not base),
        "best_over_base": full[-1]["mean"] - base["mean"],
        "second_name": full[-2]["name"], "best_over_second": full[-1]["mean"] - full[-2]["mean"],
        "fit_low": min(fits), "fit_high": max(fits),
        "budget_fit": float(np.mean(rows[study.BUDGET_1E6.name]["demo_fit"])),
        "mirror_low": min(mirror["seed_means"]), "mirror_high": max(mirror["seed_means"]),
        "bc_low": min(bc["seed_means"]), "bc_seeds": len(bc["seed_means"]),
        "gan_seconds": base["train_seconds"], "bc_seconds": bc["train_seconds"],
        "bc_faster": base["train_seconds"] / bc["train_seconds"],
        "chosen_name": study.chosen_variant(listed, env_id).name}


def study_numbers(results: dict[str, list[dict]]) -> dict[str, object]:
    """Every number chapter 4 quotes or checks from the study, by the name it reads.

    Each environment's :func:`environment_numbers`, prefixed (``study_cp_``,
    ``study_pd_``: :data:`SHORT`); then ``chosen_cartpole`` and
    ``chosen_pendulum``, the pick as the text names it, the paper's Table 1
    entries (``paper_cartpole``, ...) and the study's hours of work.
    """
    numbers: dict[str, object] = {}
    for env_id, listed in results.items():
        numbers |= {f"study_{SHORT[env_id]}_{key}": value
                    for key, value in environment_numbers(listed, env_id).items()}
        chosen = study.chosen_variant(listed, env_id)
        task = env_id.split("-")[0].lower()
        numbers[f"chosen_{task}"] = f"the {chosen.name}" if chosen.changes else "the base itself"
        numbers[f"paper_{task}"] = paper.table1_text(env_id)
    # each row's unit records how long it took
    numbers["study_hours"] = sum(row["unit"]["seconds"]
                                 for rows in results.values() for row in rows) / 3600
    return numbers
