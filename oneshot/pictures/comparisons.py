"""Chapter 6's figures that set methods or settings side by side, from committed results.

Each is the text column wide (``oneshot.pictures.style``) and draws records
the package computed: a reproduction's GAIL curves, and the ablations of the
study, one panel per environment (:func:`oneshot.pictures.figures.ablation_plot`).
"""

from collections.abc import Mapping, Sequence

import matplotlib.pyplot as plt
from matplotlib.figure import Figure

from oneshot.lab.study import Ablation
from oneshot.pictures.figures import ablation_plot
from oneshot.pictures.style import COLUMN


def gail_curves(results: dict, envs: Sequence[str]) -> Figure:
    """GAIL's learning curves of a reproduction: one row per environment, the true mean
    return of the training episodes against environment steps (left) and wall minutes
    (right), one line per training seed, with the expert's test return dashed."""
    fig, axes = plt.subplots(len(envs), 2, figsize=(COLUMN, 2.6 * len(envs)), squeeze=False,
                             layout="constrained")
    for row, env_id in zip(axes, envs, strict=True):
        methods = results["environments"][env_id]["methods"]
        for seed, curve in zip(results["training_seeds"], methods["gail"]["curves"],
                               strict=True):
            # the record has a point per rollout; the return is logged at some of them
            points = [c for c in curve if c["mean_return"] is not None]
            returns = [c["mean_return"] for c in points]
            row[0].plot([c["steps"] for c in points], returns, lw=1, label=f"seed {seed}")
            row[1].plot([c["seconds"] / 60 for c in points], returns, lw=1)
        for ax, label in zip(row, ("environment steps", "wall minutes"), strict=True):
            ax.axhline(methods["trpo"]["mean"], color="tab:green", ls="--", lw=1,
                       label="TRPO expert")
            ax.set_xlabel(label)
            ax.set_title(f"GAIL on {env_id}")
        row[0].set_ylabel("training return")
        row[0].ticklabel_format(axis="x", style="sci", scilimits=(0, 0), useMathText=True)
    axes[0, 0].legend(ncols=2)
    return fig


def ablation_figure(ablations: Mapping[str, Ablation], rows: Mapping[str, Sequence[dict]],
                    experts: Mapping[str, float], height: float = 3.4) -> Figure:
    """One ablation in every environment it was run in, one panel each, titled by the
    environment: ``ablations``, ``rows`` (the study's rows) and ``experts`` (the
    expert's return on the same episodes) are keyed by environment."""
    fig, axes = plt.subplots(1, len(ablations), figsize=(COLUMN, height), squeeze=False,
                             layout="constrained")
    for number, (ax, (env_id, ablation)) in enumerate(zip(axes[0], ablations.items(),
                                                           strict=True)):
        by_name = {row["name"]: row for row in rows[env_id]}
        ablation_plot(ax, ablation, by_name, experts[env_id],
                      title=env_id if len(ablations) > 1 else None)
        if number:  # the panels share the first one's y label
            ax.set_ylabel("")
    return fig
