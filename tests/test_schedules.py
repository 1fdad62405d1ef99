"""The sweeps page's tables and figure (oneshot.lab.schedules), on records made here."""

import json

import matplotlib
import matplotlib.pyplot as plt
import pytest

from oneshot.lab import schedules, study
from oneshot.lab.sweeps import Unit

matplotlib.use("Agg")


def record(path, seconds):
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps({"unit": {"seconds": seconds}}))


def test_a_units_seeds_are_one_or_the_ends_of_a_run():
    assert schedules.seeds_label({"seeds": [0, 1, 2, 3, 4]}) == "0–4"
    assert schedules.seeds_label({"seeds": [7]}) == "7"
    assert schedules.seeds_label({"seed": 3}) == "3"
    assert schedules.seeds_label({"method": "expert"}) == ""


def test_the_units_table_names_each_unit_without_its_prefix():
    def train(settings, inputs, worker):
        return {}

    units = [Unit("units/CartPole-v1-gan", train, {"method": "gan", "seeds": [0, 1]}),
             Unit("units/CartPole-v1-expert", train, {})]
    lines = schedules.units_table(units, "CartPole-v1").splitlines()
    assert lines[0] == "| unit | task | key | method | seeds |"
    assert lines[2] == f"| `gan` | `train` | `{units[0].key[:8]}` | gan | 0–1 |"
    assert lines[3] == f"| `expert` | `train` | `{units[1].key[:8]}` |  |  |"


def test_the_schedule_puts_the_timing_runs_after_the_trainings_longest_first():
    schedule = schedules.Schedule(trainings=(5.0, 4.0, 3.0, 3.0, 1.0), timed=(2.0, 2.0))
    assert schedule.units == 7 and schedule.one_machine == 20.0
    assert schedule.floor == 9.0
    # 2 cores: 5 then 3 on one, 4, 3 and 1 on the other; then the timing runs
    assert schedule.wall(1) == 8.0 + 4.0
    assert schedule.wall(64) == schedule.floor
    assert schedule.speed_up(1) == pytest.approx(20 / 12)


def test_the_committed_schedule_reads_every_units_seconds(tmp_path):
    record(tmp_path / "study" / "CartPole-v1" / "a.json", 10)
    record(tmp_path / "reproduction" / "units" / "CartPole-v1-gan.json", 20)
    record(tmp_path / "reproduction" / "units" / "CartPole-v1-gan-timing-0.json", 3)
    record(tmp_path / "hopper" / "units" / "Hopper-v5-bc.json", 30)
    record(tmp_path / "reproduction" / "other.json", 99)  # not a unit: not counted
    schedule = schedules.committed_schedule(tmp_path)
    assert sorted(schedule.trainings) == [10.0, 20.0, 30.0]
    assert schedule.timed == (3.0,)


def test_the_study_counts_split_variants_from_ablations(tmp_path):
    variants = len(study.VARIANTS["CartPole-v1"])
    for i in range(variants + 2):
        record(tmp_path / "study" / "CartPole-v1" / f"{i}.json", 1)
    assert schedules.study_counts(tmp_path) == (variants, 2)


def test_the_schedule_table_and_figure():
    schedule = schedules.Schedule(trainings=(7200.0, 3600.0), timed=(360.0,))
    lines = schedules.schedule_table(schedule, (1, 2)).splitlines()
    assert lines[0] == "| machines (2 cores each) | wall time (hours) | speed-up |"
    assert lines[2] == "| 1 | 2.10 | 1.5 |" and lines[3] == "| 2 | 2.10 | 1.5 |"
    fig = schedules.schedule_figure(schedule, 6.0, (1, 2))
    assert fig.get_figwidth() == 6.0
    [simulated, one_machine, floor] = fig.axes[0].get_lines()
    assert list(simulated.get_ydata()) == [2.1, 2.1]
    assert one_machine.get_ydata()[0] == pytest.approx(3.1)
    assert floor.get_ydata()[0] == pytest.approx(2.1)
    plt.close(fig)
