"""Chapter 7's numbers, tables and checks, from the committed Hopper results.

The chapter quotes four committed records: the reproduction
(``book/results/hopper``), the expert's search and its shipped training
(``book/results/experts``, ``oneshot/data/experts``), chapter 4's study run on
Hopper (``book/results/study``) and the benchmark of TRPO
(``book/results/bench``).  :func:`load` reads them once; the functions here
turn them into the names the text glues and the tables it shows, and give
the checks of its claims the numbers they assert.  What the chapter plays
live (the test episodes until each policy falls) is read by :func:`read_falls`.
Nothing here trains or plays a policy.
"""

import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from oneshot import published
from oneshot.demos import Demonstration
from oneshot.falls import Ending, distance_to_demonstration
from oneshot.lab import anchors, reproduce, shipped, study
from oneshot.lab.reporting import listing, markdown_name, markdown_table

HOPPER = "Hopper-v5"
TARGET = 0.9
"""The chapter's bar: an imitator's mean return at least this share of the expert's."""


@dataclass(frozen=True)
class Committed:
    """Chapter 7's committed records, as read from the book's results."""

    results: dict
    """The reproduction (:func:`oneshot.lab.reproduce.load_results`)."""
    search: dict
    """The expert's search: its candidates' validation scores and the chosen one."""
    summary: dict
    """The shipped expert's training: steps, seconds, test score, provenance."""
    curve: list[dict]
    """The shipped expert's training curve, a point per batch."""
    demo_seeds: dict
    """The expert's episodes from the candidate start seeds of the demonstration."""
    study: list[dict]
    """Chapter 4's study run on Hopper, in study order."""
    ablations: dict[str, dict]
    """The study's ablations on Hopper, by variant name."""
    bench: dict
    """The benchmark of this TRPO against the reference one."""
    unit_seconds: dict[str, float]
    """The reproduction's units' wall seconds, by unit name."""

    @property
    def rows(self) -> dict[str, dict]:
        """The reproduction's rows of Hopper, by method."""
        return self.results["environments"][HOPPER]["methods"]

    @property
    def expert_mean(self) -> float:
        """The expert's mean return over the test episodes."""
        return self.rows["trpo"]["mean"]


def _json(path: Path) -> dict:
    return json.loads(path.read_text())


def load(book: Path) -> Committed:
    """Chapter 7's records from ``book`` (the book's results folder)."""
    expert = shipped.expert_dir(HOPPER)
    units = sorted((book / "hopper" / "units").glob("*.json"))
    return Committed(
        results=reproduce.load_results(book / "hopper" / "results.json"),
        search=_json(book / "experts" / f"{HOPPER}-search.json"),
        summary=_json(expert / "summary.json"),
        curve=json.loads((expert / "curve.json").read_text()),
        demo_seeds=_json(book / "experts" / f"{HOPPER}-demo-seeds.json"),
        study=study.load_study(book / "study")[HOPPER],
        ablations={row["name"]: row
                   for row in study.load_study(book / "study", part="ablations")[HOPPER]},
        bench=_json(book / "bench" / f"trpo-{HOPPER}.json"),
        unit_seconds={path.stem: _json(path)["unit"]["seconds"] for path in units})


def imitators(c: Committed) -> list[str]:
    """The methods that learn from the demonstration: every row but the expert's."""
    return [method for method in c.rows if method != "trpo"]


def best(c: Committed) -> str:
    """The imitator with the highest mean return."""
    return max(imitators(c), key=lambda method: c.rows[method]["mean"])


def met(c: Committed) -> list[str]:
    """The imitators whose mean return reaches :data:`TARGET` of the expert's."""
    return [m for m in imitators(c) if c.rows[m]["mean"] >= TARGET * c.expert_mean]


def _key(method: str) -> str:
    return method.replace("-", "_")


def reproduction_numbers(c: Committed) -> dict[str, object]:
    """The table's numbers the text quotes: the expert's, and each method's mean, share of
    the expert, lowest and highest seed and best episode (``gan_literal_mean``, ...)."""
    names = reproduce.LABELS
    numbers: dict[str, object] = {
        "expert_test": c.expert_mean, "expert_test_std": c.rows["trpo"]["std_episodes"],
        "target_return": TARGET * c.expert_mean}
    for method, row in c.rows.items():
        key = _key(method)
        numbers |= {f"{key}_mean": row["mean"], f"{key}_share": row["mean"] / c.expert_mean,
                    f"{key}_seed_low": min(row["seed_means"]),
                    f"{key}_seed_high": max(row["seed_means"]),
                    f"{key}_best_episode": float(np.max(row["returns"]))}
    reached = met(c)
    return numbers | {
        "best_method": names[best(c)], "best_share": c.rows[best(c)]["mean"] / c.expert_mean,
        "met": listing([names[m] for m in reached]) if reached else "no method",
        "first_seed": c.results["training_seeds"][0],
        "training_seeds": listing([str(s) for s in c.results["training_seeds"]])}


def unscaled_candidate(c: Committed) -> dict:
    """The expert search's candidate trained without reward scaling."""
    return next(candidate for candidate in c.search["candidates"]
                if not candidate["overrides"].get("scale_rewards"))


def expert_numbers(c: Committed) -> dict[str, object]:
    """The expert's search and shipped training, and the zoo's anchor it is set against."""
    scaled = next(candidate for candidate in c.search["candidates"]
                  if candidate["overrides"].get("scale_rewards"))
    zoo = published.anchor("TRPO (sb3-contrib)")
    return {"search_unscaled": unscaled_candidate(c)["val_mean"],
            "search_scaled": scaled["val_mean"], "expert_steps": c.summary["steps"],
            "expert_minutes": c.summary["seconds"] / 60,
            "expert_rate": c.summary["steps_per_second"],
            "expert_shipped_test": c.summary["eval_mean"],
            "expert_shipped_cpu": c.summary["provenance"]["cpu"].split(" Processor")[0],
            "zoo_anchor": f"{zoo.mean_return:,.1f} ± {zoo.return_std:.1f}"}


def demo_starts(c: Committed, time_limit: int) -> tuple[list[int], list[int]]:
    """The candidate start seeds whose expert episode lasts ``time_limit`` steps, and the
    others (where the expert falls)."""
    episodes = c.demo_seeds["episodes"]
    return ([e["seed"] for e in episodes if e["steps"] == time_limit],
            [e["seed"] for e in episodes if e["steps"] != time_limit])


def demo_numbers(c: Committed, demo: Demonstration, time_limit: int) -> dict[str, object]:
    """The demonstration's return and the start seeds the expert lasts or falls from."""
    at_limit, falling = demo_starts(c, time_limit)
    return {"demo_return": demo.total_return, "seeds_cpu": c.demo_seeds["provenance"]["cpu"],
            "seeds_at_limit": ", ".join(map(str, at_limit)),
            "seeds_falling": ", ".join(map(str, falling)) or "none"}


def study_numbers(c: Committed) -> dict[str, object]:
    """The study's numbers the text quotes: the base GAN, the chosen one and the next best
    candidate, BC, the spread across seeds and the hours it took."""
    named = {row["name"]: row for row in c.study}
    chosen = study.chosen_variant(c.study, HOPPER).name
    others = [variant.name for variant in study.candidates(HOPPER) if variant.name != chosen]
    runner_up = max(others, key=lambda name: named[name]["mean"])
    return {"study_base": named["base"]["mean"], "study_chosen": named[chosen]["mean"],
            "study_chosen_name": chosen, "study_runner_up_name": runner_up,
            "study_runner_up": named[runner_up]["mean"],
            "study_bc": named["behavioural cloning"]["mean"],
            "study_seed_spread": named["base"]["std_across_seeds"],
            "study_hours": sum(row["unit"]["seconds"] for row in c.study) / 3600,
            "gail_steps": c.rows["gail"]["env_steps"][0]}


def _returns(curve: Sequence[dict]) -> list[dict]:
    """A learning curve's points that logged a return."""
    return [point for point in curve if point["mean_return"] is not None]


def gail_crossings(c: Committed) -> list[int | None]:
    """Per training seed, the first logged step at which GAIL's training return reaches
    :data:`TARGET` of the expert's (None if it never does)."""
    return [next((p["steps"] for p in _returns(run)
                  if p["mean_return"] >= TARGET * c.expert_mean), None)
            for run in c.rows["gail"]["curves"]]


def intervals_overlap(c: Committed, method: str, other: str) -> bool:
    """Whether two methods' 95% intervals of the mean return overlap."""
    (low, high), (other_low, other_high) = c.rows[method]["ci95"], c.rows[other]["ci95"]
    return low <= other_high and high >= other_low


def gail_seeds_met(c: Committed) -> int:
    """How many of GAIL's training seeds reach :data:`TARGET` on their own test mean."""
    return sum(mean >= TARGET * c.expert_mean for mean in c.rows["gail"]["seed_means"])


def gail_episode_spreads(c: Committed) -> list[float]:
    """Per training seed, the standard deviation of GAIL's returns over the test episodes."""
    return [float(np.std(returns)) for returns in c.rows["gail"]["returns"]]


def gail_worst_episode(c: Committed) -> float:
    """The worst test episode of any of GAIL's training seeds."""
    return float(min(min(returns) for returns in c.rows["gail"]["returns"]))


def gail_numbers(c: Committed) -> dict[str, object]:
    """GAIL's numbers the text quotes: its budget against the paper's, the final training
    returns, when the seeds pass the target, how many meet it, the seeds' spreads over the
    episodes and the worst episode."""
    finals = [run[-1]["mean_return"] for run in c.rows["gail"]["curves"]]
    spreads = gail_episode_spreads(c)
    crossed = [step for step in gail_crossings(c) if step is not None]
    paper = published.anchor("GAIL").env_steps
    if paper is None:
        raise ValueError("the GAIL anchor gives no number of environment steps")
    return {"gail_paper_ratio": paper / c.rows["gail"]["env_steps"][0],
            "gail_paper_millions": paper / 1e6,
            "gail_final_low": min(finals), "gail_final_high": max(finals),
            "gail_cross_low": min(crossed), "gail_cross_high": max(crossed),
            "gail_seeds_met": gail_seeds_met(c),
            "gail_steadiest_std": min(spreads), "gail_widest_std": max(spreads),
            "gail_worst_episode": gail_worst_episode(c)}


def demo_counts(c: Committed) -> study.Ablation:
    """The study's ablation of the number of demonstrations on Hopper."""
    return next(a for a in study.ABLATIONS[HOPPER] if a.title == "number of demonstrations")


def study_rows(c: Committed) -> dict[str, dict]:
    """Every row of the study and its ablations on Hopper, by variant name."""
    return {**c.ablations, **{row["name"]: row for row in c.study}}


def demos_numbers(c: Committed) -> dict[str, object]:
    """The mean return of the GAN and BC for each number of demonstrations
    (``demos_gan_2``, ``demos_bc_5``, ...) and the best of each."""
    rows = study_rows(c)
    means = {label: {n: rows[variant.name]["mean"] for n, variant in points}
             for label, points in demo_counts(c).series.items()}
    numbers: dict[str, object] = {f"demos_{label.lower()}_{n}": mean
                                  for label, series in means.items()
                                  for n, mean in series.items()}
    return numbers | {"demos_bc_best": max(means["BC"].values()),
                      "demos_bc_best_share": max(means["BC"].values())
                      / c.search["chosen"]["val_mean"],
                      "demos_gan_best": max(means["GAN"].values())}


def cost_numbers(c: Committed) -> dict[str, object]:
    """What the chapter's results cost, for the appendix (a Markdown page runs no code):
    the benchmark, the expert's search, the study and the reproduction's units."""
    bench, seconds = c.bench, c.unit_seconds
    study_seconds = [row["unit"]["seconds"] for row in [*c.study, *c.ablations.values()]]
    gail = [s for name, s in seconds.items() if "-gail-" in name]
    return {"cost_bench_ours": bench["median_ours_steps_per_second"],
            "cost_bench_reference": bench["median_reference_steps_per_second"],
            "cost_bench_ratio": bench["median_speed_ratio"],
            "cost_bench_steps": bench["steps"], "cost_bench_runs": len(bench["runs"]),
            "cost_bench_reference_name": bench["reference"],
            "cost_search_hours": sum(x["seconds"] for x in c.search["candidates"]) / 3600,
            "cost_study_units": len(study_seconds),
            "cost_study_hours": sum(study_seconds) / 3600,
            "cost_reproduce_units": len(seconds),
            "cost_reproduce_hours": sum(seconds.values()) / 3600,
            "cost_gail_minutes_low": min(gail) / 60, "cost_gail_minutes_high": max(gail) / 60,
            **{f"cost_{_key(m)}_minutes": seconds[f"{HOPPER}-{m}"] / 60
               for m in ("gan-literal", "gan", "bc")}}


def numbers(c: Committed, demo: Demonstration, time_limit: int) -> dict[str, object]:
    """Every number of the committed results the chapter (and the appendix) quotes."""
    return (reproduction_numbers(c) | expert_numbers(c) | demo_numbers(c, demo, time_limit)
            | study_numbers(c) | gail_numbers(c) | demos_numbers(c) | cost_numbers(c))


def made_by_table(c: Committed) -> str:
    """Where the reproduction comes from: its units' commit, changes and CPU."""
    return markdown_table(
        ("units", "commit", "uncommitted changes", "CPU"),
        [(made["units"], f"`{made['git_commit'][:10]}`", "yes" if made["git_dirty"] else "no",
          made["cpu"]) for made in c.results["made_by"]])


def study_table(c: Committed) -> str:
    """The study's variants: validation mean, spread across seeds, lowest and highest seed;
    the chosen GAN marked."""
    chosen = study.chosen_variant(c.study, HOPPER).name
    return markdown_table(
        ("variant", "mean return (validation)", "std across seeds", "lowest seed",
         "highest seed"),
        [(markdown_name(row["name"]) + (" **(chosen)**" if row["name"] == chosen else ""),
          row["mean"], row["std_across_seeds"], min(row["seed_means"]),
          max(row["seed_means"])) for row in c.study],
        precision=(0, 1, 1, 0, 0), align="lrrrr", thousands=True)


def results_table(c: Committed) -> str:
    """The reproduction's table: each method's mean, spreads, interval and share."""
    return markdown_table(
        ("method", "mean", "std, episodes", "std, seeds", "95% low", "95% high",
         "share of the expert"),
        [(reproduce.LABELS[m], row["mean"], row["std_episodes"], row["std_seeds"],
          *row["ci95"], f"{row['mean'] / c.expert_mean:.1%}") for m, row in c.rows.items()],
        precision=(0, 1, 1, 1, 0, 0, 0), align="lrrrrrr", thousands=True)


def seeds_table(c: Committed) -> str:
    """Each imitator's mean return per training seed."""
    seeds = c.results["training_seeds"]
    return markdown_table(
        ("method", *(f"seed {seed}" for seed in seeds)),
        [(reproduce.LABELS[m], *c.rows[m]["seed_means"]) for m in imitators(c)],
        precision=0, align="l" + "r" * len(seeds), thousands=True)


def anchor_rows(c: Committed) -> list[published.Anchor]:
    """The published anchors, then the book's expert and best imitator beside them."""
    rows, top = c.rows, best(c)
    ours = [anchors.book_row("TRPO expert", HOPPER, 0, c.summary["steps"], c.expert_mean,
                             rows["trpo"]["std_episodes"],
                             "one policy, over the 100 test episodes", "tab-hopper-table"),
            anchors.book_row(reproduce.LABELS[top], HOPPER, 1,
                             rows[top].get("env_steps", [0])[0], rows[top]["mean"], None,
                             "the best imitator from one demonstration: five training "
                             "seeds, each over the 100 test episodes", "tab-hopper-table")]
    return [*published.HOPPER, *ours]


def tables(c: Committed) -> dict[str, str]:
    """Every table of the chapter, Markdown by glue name."""
    return {"hopper-made-by": made_by_table(c), "tab-hopper-study": study_table(c),
            "tab-hopper-table": results_table(c), "tab-hopper-seeds": seeds_table(c),
            "tab-hopper-anchors": anchors.anchors_markdown(anchor_rows(c)),
            "hopper-anchor-notes": anchors.anchors_notes(anchor_rows(c))}


def first_stray(distances: np.ndarray, threshold: float = 1.0) -> int:
    """The first step whose distance to the demonstration exceeds ``threshold`` (the
    episode's last step if none does)."""
    far = np.flatnonzero(distances > threshold)
    return int(far[0]) if len(far) else len(distances) - 1


@dataclass(frozen=True)
class Falls:
    """Test episodes played until they end, read against the demonstration."""

    lengths: dict[str, np.ndarray]
    """Per method, each episode's steps."""
    distances: dict[str, list[np.ndarray]]
    """Per method and episode, each state's distance to the demonstration."""
    strays: dict[str, np.ndarray]
    """Per method, each episode's first step out of the demonstration's tube."""

    def median_length(self, method: str) -> float:
        """The method's median episode length."""
        return float(np.median(self.lengths[method]))

    def stray_share(self, methods: Sequence[str] = ("gan-literal", "gan")) -> float:
        """The share of the methods' episodes whose states leave the tube before they end."""
        return float(np.mean(np.concatenate([self.strays[m] < self.lengths[m]
                                             for m in methods])))

    def numbers(self) -> dict[str, object]:
        """The text's numbers: each method's median length and first stray step, and the
        share of the GANs' episodes that stray before they fall."""
        numbers: dict[str, object] = {}
        for method in self.lengths:
            numbers |= {f"falls_{_key(method)}_median": self.median_length(method),
                        f"falls_{_key(method)}_stray": float(np.median(self.strays[method]))}
        return numbers | {"falls_gan_stray_share": self.stray_share()}


def read_falls(played: Mapping[str, Sequence[Ending]], demo: Demonstration) -> Falls:
    """Each method's episodes (``oneshot.falls.play_until_it_ends``), their distances to
    the demonstration and where they leave it."""
    distances = {m: [distance_to_demonstration(e.observations, demo) for e in endings]
                 for m, endings in played.items()}
    return Falls(lengths={m: np.array([e.steps for e in endings])
                          for m, endings in played.items()},
                 distances=distances,
                 strays={m: np.array([first_stray(run) for run in runs])
                         for m, runs in distances.items()})
