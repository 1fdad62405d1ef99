"""The sweeps page's account of the committed units: which they are, and what a cluster gives.

Every number here is read from the committed unit records (their
``unit.seconds``); the wall time on a cluster is
:func:`~oneshot.lab.sweeps.longest_first` over them.  The figure takes its
width from the caller, since the figure style sits above this room.
"""

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import matplotlib.pyplot as plt
from matplotlib.figure import Figure

from oneshot.lab import reporting, study
from oneshot.lab.sweeps import Unit, longest_first, recorded_seconds

NODES = (1, 4, 16, 64)
"""The cluster sizes the sweeps page simulates, in machines of 2 cores."""

CORES = 2
"""Cores of one machine: each runs one unit at a time."""


def seeds_label(settings: dict) -> str:
    """The training seeds a unit's settings name: one, or the ends of a run of them."""
    given = settings.get("seeds", [settings["seed"]] if "seed" in settings else [])
    return f"{given[0]}–{given[-1]}" if len(given) > 1 else "".join(map(str, given))


def units_table(units: Sequence[Unit], env_id: str) -> str:
    """The sweeps page's table of ``reproduce``'s units of ``env_id``, as Markdown.

    A unit is named without its ``units/ENV-`` prefix; its key is cut to 8 hex digits.
    """
    return reporting.markdown_table(
        ("unit", "task", "key", "method", "seeds"),
        [(f"`{unit.name.removeprefix(f'units/{env_id}-')}`", f"`{unit.task.__name__}`",
          f"`{unit.key[:8]}`", unit.settings.get("method", ""), seeds_label(unit.settings))
         for unit in units], align="lllll")


@dataclass(frozen=True)
class Schedule:
    """The recorded seconds of the committed units: trainings, and timing runs apart."""

    trainings: tuple[float, ...]
    timed: tuple[float, ...]
    """Table 2's timing runs, which go one at a time at the end of any schedule."""

    @property
    def units(self) -> int:
        return len(self.trainings) + len(self.timed)

    @property
    def one_machine(self) -> float:
        """Seconds of every unit run one after another, as the committed ones were made."""
        return sum(self.trainings) + sum(self.timed)

    @property
    def floor(self) -> float:
        """Seconds no cluster goes below: the longest training, then the timing runs."""
        return max(self.trainings) + sum(self.timed)

    def wall(self, machines: int) -> float:
        """Seconds on ``machines`` of :data:`CORES` cores, the trainings longest first."""
        return longest_first(self.trainings, CORES * machines) + sum(self.timed)

    def speed_up(self, machines: int) -> float:
        return self.one_machine / self.wall(machines)


def committed_schedule(results: Path) -> Schedule:
    """The seconds of every committed unit: the study's and both reproductions' records.

    A record whose name holds ``-timing-`` is a timing run.
    """
    files = sorted((results / "study").glob("*/*.json"))
    for reproduction in ("reproduction", "hopper"):  # the paper's tasks, and chapter 7's
        files += sorted((results / reproduction / "units").glob("*.json"))
    seconds = {path: recorded_seconds(path) for path in files}
    return Schedule(
        trainings=tuple(s for path, s in seconds.items() if "-timing-" not in path.name),
        timed=tuple(s for path, s in seconds.items() if "-timing-" in path.name))


def study_counts(results: Path) -> tuple[int, int]:
    """The committed study's variants and, beyond them, its ablations' variants.

    Each environment's folder under ``results/study`` holds a record per
    variant of ``oneshot.lab.study.VARIANTS`` and one per ablation.
    """
    folders = [folder for folder in (results / "study").iterdir() if folder.is_dir()]
    variants = sum(len(study.VARIANTS[folder.name]) for folder in folders)
    records = sum(len(list(folder.glob("*.json"))) for folder in folders)
    return variants, records - variants


def schedule_table(schedule: Schedule, nodes: Sequence[int] = NODES) -> str:
    """The wall time and speed-up on each cluster size of ``nodes``, as Markdown."""
    return reporting.markdown_table(
        (f"machines ({CORES} cores each)", "wall time (hours)", "speed-up"),
        [(n, schedule.wall(n) / 3600, schedule.speed_up(n)) for n in nodes],
        precision=(0, 2, 1), align="rrr")


def schedule_figure(schedule: Schedule, width: float,
                    nodes: Sequence[int] = NODES) -> Figure:
    """The simulated wall time against the cluster size, with one machine's and the floor.

    ``width`` is the figure's, in inches (the book's text column).
    """
    fig, ax = plt.subplots(figsize=(width, 3.2), layout="constrained")
    ax.plot(nodes, [schedule.wall(n) / 3600 for n in nodes], "o-",
            label="longest first, simulated")
    ax.axhline(schedule.one_machine / 3600, color="grey", ls="--",
               label="one unit after another (measured)")
    ax.axhline(schedule.floor / 3600, color="grey", ls=":",
               label="the longest unit, then the timing runs")
    ax.set(xscale="log", xticks=nodes, xticklabels=[str(n) for n in nodes], ylim=(0, None),
           xlabel=f"machines of {CORES} cores", ylabel="wall time (hours)")
    ax.minorticks_off()  # a log axis's minor ticks would mark machine counts never simulated
    ax.legend()
    return fig
