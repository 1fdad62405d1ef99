"""The paper's Tables 1 and 2, regenerated end to end (chapters 5 and 6; ``oneshot reproduce``).

Per environment the protocol is: the TRPO expert (the shipped one, or one
retrained with ``retrain_expert``) and its single demonstration; the GAN, in
two readings (eq. (2) taken literally, and the settings chapter 4's study
chose on the validation episodes), and behavioural cloning trained on it for
the budget, from several seeds, and (chapter 6's rows) GAN and BC again on
the demonstration plus its mirror image, and GAIL; every policy, the expert
included, scored over the *test* episodes (``oneshot.evaluate.TEST_SEED``),
which no choice has seen, from training seeds the study never used
(:data:`TRAINING_SEED` on); for Pendulum, the near-optimal reference of
dynamic programming (``oneshot.optimal_pendulum``) on the same episodes; and Table 2's
timing of 10^7 iterations, several runs each for TRPO and for the GAN.
For TRPO an iteration is one environment step; 10^7 of them do not fit the
time budget, so a shorter run is timed and extrapolated linearly, and the
table says so and shows the measured throughput.

Every unit of work (the expert, one method's training and its evaluations,
one GAIL seed, one timing run) is a unit of ``oneshot.lab.sweeps``: its record is
``out/units/NAME.json``, written when it finishes, and a run started again
with the same arguments skips what is done.  The units run in three stages:
a retrained expert first (the others learn from its demonstration), then
the trainings, then the timing runs, one at a time, so that no other unit
shares the machine with a run being timed.
"""

import json
from dataclasses import asdict, dataclass
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

from oneshot import gan, optimal_pendulum, paper, symmetry, trpo
from oneshot.demos import Demonstration
from oneshot.errors import OneshotError
from oneshot.evaluate import TEST_SEED, episode_seeds, evaluate_on, return_statistics
from oneshot.fast import gan as fast_gan
from oneshot.lab import methods, reporting, shipped, study
from oneshot.lab.sweeps import Executor, Sweep, Unit, Worker, read_record
from oneshot.policies import Policy
from oneshot.protocol import ALL_ENVIRONMENTS, ENVIRONMENTS
from oneshot.storage.writing import write_json

REFERENCE_ENV = "Pendulum-v1"
"""The task small enough to solve by dynamic programming (``oneshot.optimal_pendulum``)."""
PAPER_METHODS = ("trpo", "gan-literal", "gan", "bc")
"""Chapter 5's Table 1: the expert, the paper's model in two readings, and behavioural
cloning."""
BEYOND_METHODS = ("gan+mirror", "bc+mirror", "gail")
"""Chapter 6's rows: the same trainers on the demonstration plus its mirror image, and GAIL."""
METHODS = PAPER_METHODS + BEYOND_METHODS
LABELS = {"trpo": "TRPO expert", "gan-literal": "GAN, literal eq. (2)",
          "gan": "GAN, chosen on validation episodes", "bc": "behavioural cloning",
          "gan+mirror": "GAN + mirror image", "bc+mirror": "BC + mirror image", "gail": "GAIL",
          "optimal": "near-optimal reference (dynamic programming)"}
"""How the tables of chapters 5 and 6 (and ``table1.md``) name each method, and Pendulum's
reference row."""
LITERAL_SETTINGS = {**{name: value for name, value in study.BASE.items() if name != "samples"},
                    **gan.LITERAL}
"""The literal GAN's settings: eq. (2) as written (``oneshot.gan.LITERAL``), and for each
setting the paper leaves open, the study's base, the plainest choice."""
IMITATORS = {"gan-literal": ("gan", LITERAL_SETTINGS), "gan": ("gan", {}), "bc": ("bc", {}),
             "gan+mirror": ("gan+mirror", {}), "bc+mirror": ("bc+mirror", {})}
"""The rows trained by ``oneshot.lab.methods.imitate``, all seeds of a row in one unit: each
row's method and its settings against the defaults (the study's choice)."""


def table_methods(env_id: str) -> tuple[str, ...]:
    """The rows ``env_id``'s Table 1 has: every method, less the mirror rows where the task
    has no mirror image (``oneshot.symmetry.MIRRORS``)."""
    if env_id in symmetry.MIRRORS:
        return METHODS
    return tuple(m for m in METHODS if not m.endswith("+mirror"))


def timed(env_id: str) -> bool:
    """Whether ``env_id`` gets Table 2's timing runs: the paper's tasks only."""
    return env_id in paper.ENVIRONMENTS


TRAINING_SEED = 1_000
"""The reported runs train from seeds TRAINING_SEED, TRAINING_SEED + 1, ...: the study's
choices were made on seeds 0 to 4, and a table must not report the seeds that chose."""
SCHEMA = "oneshot-reproduction/3"


@dataclass(frozen=True)
class Budget:
    """How much work the protocol does; FULL is the paper's, QUICK a rehearsal."""

    samples: int
    """Iterations per seed for the GAN and BC policies of Table 1."""
    seeds: int
    episodes: int
    """Evaluation episodes per policy."""
    timing_runs: int
    gan_timing_samples: int
    """Iterations of one timed GAN run (Table 2); 10^7 in the full protocol."""
    trpo_timing_steps: int
    """Environment steps of one timed TRPO run, extrapolated to 10^7."""
    gail_steps: int | None
    """Environment steps of each GAIL run; None: ``gail.default_config``'s, per environment."""
    expert_steps: int | None
    """Environment steps of a retrained expert (``retrain_expert``); None: the tuned budget."""
    optimal_grid: tuple[int, int, int]
    """Angles, velocities and torques of Pendulum's dynamic-programming reference
    (``oneshot.optimal_pendulum``)."""
    quick: bool


FULL = Budget(samples=10_000_000, seeds=5, episodes=100, timing_runs=3,
              gan_timing_samples=10_000_000, trpo_timing_steps=200_000, gail_steps=None,
              expert_steps=None, optimal_grid=(361, 321, 41), quick=False)
QUICK = Budget(samples=200_000, seeds=2, episodes=20, timing_runs=2,
               gan_timing_samples=200_000, trpo_timing_steps=4_096, gail_steps=8_192,
               expert_steps=16_384, optimal_grid=(61, 61, 9), quick=True)


def run(out: Path, budget: Budget = FULL, envs: tuple[str, ...] = ENVIRONMENTS,
        retrain_expert: bool = False, command: str = "", progress: bool = False,
        executor: Executor | None = None) -> dict:
    """Run (or resume) the protocol into ``out`` on ``executor`` (this machine's cores by
    default); returns the results (see :func:`summarise`).

    ``out`` is claimed for the whole run (``oneshot.storage.writing.claim_folder``): a
    second run into it, with any arguments, is refused while this one lives.
    """
    with Sweep(out, executor, progress, command) as sweep:
        sweep.check_arguments({"budget": asdict(budget), "envs": list(envs),
                               "retrain_expert": retrain_expert})
        if retrain_expert:
            sweep.run([expert_unit(env_id, budget) for env_id in envs], desc="experts")
        sweep.run([unit for env_id in envs
                   for unit in training_units(out, env_id, budget, retrain_expert)],
                  desc="reproduce")
        sweep.run([unit for env_id in envs
                   for unit in timing_units(out, env_id, budget, retrain_expert)],
                  concurrency=1, desc="timing")
    results = summarise(out, budget, envs, retrain_expert)
    write_json(out / "results.json", results)
    reporting.write_tables(out, results, LABELS)
    return results


def _unit(name: str) -> str:
    return f"units/{name}"


def _policy_path(env_id: str, method: str, seed: int) -> str:
    return f"policies/{env_id}/{method}_seed{seed}.pt"


def training_seeds(budget: Budget) -> list[int]:
    """The reported runs' training seeds, disjoint from the study's."""
    return list(range(TRAINING_SEED, TRAINING_SEED + budget.seeds))


def _test_episodes(budget: Budget) -> dict:
    return episode_seeds(TEST_SEED, budget.episodes)


def expert_unit(env_id: str, budget: Budget) -> Unit:
    """A new TRPO expert, its evaluation and its demonstration, from the shipped one's start."""
    demo_seed = Demonstration.load(shipped.demo_path(env_id), env_id).seed
    settings = {"env": env_id, "seed": 0, "steps": budget.expert_steps,
                "config": methods.learner_config("trpo", env_id, 0, budget.expert_steps),
                "evaluation_seeds": _test_episodes(budget), "demo_seed": demo_seed}
    return Unit(_unit(f"{env_id}-trpo"), methods.expert_task, settings,
                lambda: {"provenance": {"command": "reproduce --retrain-expert"}})


def _demonstration(out: Path, env_id: str, retrained: bool) -> Demonstration:
    if retrained:
        return Demonstration.load(out / "demos" / f"{env_id}.npz", env_id)
    return Demonstration.load(shipped.demo_path(env_id), env_id)


def training_units(out: Path, env_id: str, budget: Budget, retrained: bool) -> list[Unit]:
    """The shipped expert's evaluation (unless retrained), each imitator's seeds and GAIL's."""
    return [unit for units in _training_rows(out, env_id, budget, retrained).values()
            for unit in units]


def _training_rows(out: Path, env_id: str, budget: Budget, retrained: bool
                   ) -> dict[str, list[Unit]]:
    """:func:`training_units` by the row of Table 1 each one makes (``optimal`` is
    Pendulum's reference), so that the summary reads exactly the units that ran."""
    demo = _demonstration(out, env_id, retrained)
    learns = {"env": env_id, "demo": demo.digest(), "evaluation_seeds": _test_episodes(budget)}
    inputs: dict[str, Any] = {"demos": [demo], "provenance": {"demo_seed": demo.seed}}
    rows: dict[str, list[Unit]] = {}
    if not retrained:
        rows["trpo"] = [Unit(_unit(f"{env_id}-trpo"), expert_evaluation_task,
                             {"env": env_id, "evaluation_seeds": _test_episodes(budget),
                              "expert": shipped.expert_digest(env_id)})]
    if env_id == REFERENCE_ENV:
        rows["optimal"] = [Unit(_unit(f"{env_id}-optimal"), optimal_task,
                                {"env": env_id, "grid": list(budget.optimal_grid),
                                 "evaluation_seeds": _test_episodes(budget)})]
    seeds = training_seeds(budget)
    for row, (method, settings) in IMITATORS.items():
        if row not in table_methods(env_id):
            continue
        rows[row] = [methods.imitation_unit(
            _unit(f"{env_id}-{row}"), method, env_id, demo, seeds,
            {**settings, "samples": budget.samples},
            [_policy_path(env_id, row, s) for s in seeds], _test_episodes(budget),
            inputs["provenance"])]
    # one unit per seed: each is minutes of acting in the environment
    rows["gail"] = [Unit(_unit(f"{env_id}-gail-seed{seed}"), methods.gail_task,
                         {**learns, "seed": seed, "steps": budget.gail_steps,
                          "config": methods.learner_config("gail", env_id, seed,
                                                           budget.gail_steps),
                          "policy": _policy_path(env_id, "gail", seed)},
                         partial(dict, inputs, provenance={"seed": seed,
                                                           "demo_seed": demo.seed}))
                    for seed in seeds]
    return rows


def timing_units(out: Path, env_id: str, budget: Budget, retrained: bool) -> list[Unit]:
    """Table 2's timed runs of TRPO and of the GAN (none for a task beyond the paper), the
    two methods' runs taking turns."""
    rows = _timing_rows(out, env_id, budget, retrained)
    return [unit for turn in zip(*rows.values(), strict=True) for unit in turn]


def _timing_rows(out: Path, env_id: str, budget: Budget, retrained: bool
                 ) -> dict[str, list[Unit]]:
    """:func:`timing_units` by the row of Table 2 each one makes."""
    if not timed(env_id):
        return {}
    demo = _demonstration(out, env_id, retrained)
    runs = range(budget.timing_runs)
    return {
        "trpo": [Unit(_unit(f"{env_id}-trpo-timing-run{run_index}"), trpo_timing_task,
                      {"env": env_id, "run": run_index, "steps": budget.trpo_timing_steps,
                       "config": methods.learner_config("trpo", env_id, run_index,
                                                        budget.trpo_timing_steps)})
                 for run_index in runs],
        "gan": [Unit(_unit(f"{env_id}-gan-timing-run{run_index}"), gan_timing_task,
                     {"env": env_id, "run": run_index, "demo": demo.digest(),
                      "samples": budget.gan_timing_samples,
                      "config": methods.imitation_config(
                          "gan", env_id, {"samples": budget.gan_timing_samples})},
                     lambda: {"demo": demo})
                for run_index in runs],
    }


def load_policy(out: Path, env_id: str, method: str, seed: int) -> Policy:
    """One trained policy of a reproduction in ``out`` (any method but the expert), by its
    training seed (:func:`training_seeds`)."""
    return methods.load_policy(str(out / _policy_path(env_id, method, seed)), env_id)


# --- the units' tasks (oneshot.lab.sweeps runs them in a worker's folder) -------------------


def expert_evaluation_task(settings: dict, inputs: dict, worker: Worker) -> dict:
    """The shipped expert over the test episodes."""
    env_id = settings["env"]
    expert = trpo.load_expert(shipped.expert_dir(env_id) / "expert.pt", env_id)
    return evaluate_on(env_id, expert, settings["evaluation_seeds"], worker.progress).summary()


def optimal_task(settings: dict, inputs: dict, worker: Worker) -> dict:
    """Pendulum's near-optimal reference: the dynamic-programming policy over the test episodes."""
    policy = optimal_pendulum.GreedyPolicy(optimal_pendulum.value_table(*settings["grid"]))
    return evaluate_on(settings["env"], policy, settings["evaluation_seeds"],
                       worker.progress).summary()


def trpo_timing_task(settings: dict, inputs: dict, worker: Worker) -> dict:
    """One timed TRPO run of ``settings['steps']`` steps, extrapolated to Table 2's 10^7,
    on ``oneshot.lab.methods.ENGINE``, the engine GAIL's runs train on; at this length its
    value fit runs uncompiled (``oneshot.fast.compiled.by_budget``)."""
    config = trpo.default_config(settings["env"], seed=settings["run"],
                                 total_steps=settings["steps"])
    result = trpo.train(config, progress=worker.progress,
                        engine=methods.trpo_engine(config))
    return _timing("trpo", settings["run"], result.steps, result.seconds)


def gan_timing_task(settings: dict, inputs: dict, worker: Worker) -> dict:
    """One timed GAN run of ``settings['samples']`` iterations (one seed, one thread)."""
    config = gan.default_config(settings["env"], samples=settings["samples"])
    result = fast_gan.train(config, inputs["demo"], [settings["run"]], progress=worker.progress)
    return _timing("gan", settings["run"], result.samples, result.seconds)


def _timing(method: str, run_index: int, iterations: int, seconds: float) -> dict:
    rate = iterations / seconds
    return {"method": method, "run": run_index, "measured_iterations": iterations,
            "seconds": seconds, "iterations_per_second": rate,
            "minutes_for_table2": paper.TABLE2_ITERATIONS / rate / 60,
            "extrapolated": iterations != paper.TABLE2_ITERATIONS}


# --- the results file --------------------------------------------------------


def summarise(out: Path, budget: Budget, envs: tuple[str, ...], retrained: bool = False
              ) -> dict:
    """Collect the units into one results record (schema ``oneshot-reproduction/3``).

    It reads the very units :func:`run` ran (with ``retrained``, the retrained
    experts in place of the shipped one's evaluation), and nothing else.  It is
    made of the units alone: ``made_by`` lists the commits and CPUs that
    made them, with how many units each, so a summary made again from the same
    units is the same file, stamped by no one.

    ``environments[env]["methods"][method]`` holds ``returns`` (per seed, per
    episode), ``seed_means``, ``mean``, ``std_episodes`` (over all episodes,
    as the paper reports), ``std_seeds``, ``ci95`` (bootstrap over seeds and
    episodes) and ``train_minutes`` (all seeds); GAIL's row adds ``env_steps``
    and ``curves`` per seed.  ``environments[env]["timing"][method]``
    holds each timing run and the mean and std of the minutes for 10^7.
    Pendulum's ``environments[env]["optimal"]`` is the dynamic-programming
    reference (``oneshot.optimal_pendulum``) over the same episodes.
    """
    results = {"schema": SCHEMA, "quick": budget.quick,
               "budget": json.loads(json.dumps(asdict(budget))),  # as the file will read
               "training_seeds": training_seeds(budget), "evaluation_seeds": _test_episodes(budget),
               "environments": {}}
    read: list[Path] = []

    def read_unit(unit: Unit, returns: tuple[int, ...] | None = None,
                  **fields: type | tuple[type, ...]) -> dict:
        """One finished unit, noted for ``made_by``.  A missing one is a clear error, and so
        is one (edited by hand, or by another version) whose returns are not finite numbers
        of the shape ``returns`` (episodes, or seeds by episodes), or without the ``fields``
        of these types that the results read."""
        path = unit.record_path(out)
        record = read_record(path, **fields)
        read.append(path)
        if returns is not None:
            _check_returns(path, record.get("returns"), returns)
        return record

    number = (int, float)
    episodes, seeds = (budget.episodes,), (budget.seeds, budget.episodes)
    for env_id in envs:
        rows = _training_rows(out, env_id, budget, retrained)
        if retrained:
            rows["trpo"] = [expert_unit(env_id, budget)]
        methods = {}
        for method in table_methods(env_id):
            if method == "gail":
                runs = [read_unit(unit, episodes, seconds=number, steps=int, curve=list)
                        for unit in rows["gail"]]
                row = return_statistics([run["returns"] for run in runs])
                row["train_minutes"] = sum(run["seconds"] for run in runs) / 60
                row["env_steps"] = [run["steps"] for run in runs]
                row["curves"] = [run["curve"] for run in runs]
            elif method == "trpo":
                (expert,) = rows["trpo"]
                row = return_statistics([read_unit(expert, episodes)["returns"]])
            else:
                (unit,) = rows[method]
                trained = read_unit(unit, seeds, seconds=number, samples=int)
                row = return_statistics(trained["returns"])
                row["train_minutes"] = trained["seconds"] / 60
                row["samples"] = trained["samples"]
            methods[method] = row
        timing = {}
        for method, units in _timing_rows(out, env_id, budget, retrained).items():
            runs = [read_unit(unit, minutes_for_table2=number, extrapolated=bool,
                              iterations_per_second=number, measured_iterations=int)
                    for unit in units]
            minutes = [r["minutes_for_table2"] for r in runs]
            timing[method] = {"runs": runs, "minutes_mean": float(np.mean(minutes)),
                              "minutes_std": float(np.std(minutes)),
                              "extrapolated": any(r["extrapolated"] for r in runs)}
        results["environments"][env_id] = {"methods": methods, "timing": timing}
        if "optimal" in rows:
            (reference,) = rows["optimal"]
            results["environments"][env_id]["optimal"] = return_statistics(
                [read_unit(reference, episodes)["returns"]])
    results["made_by"] = made_by(read)
    return results


def _check_returns(path: Path, returns: object, shape: tuple[int, ...]) -> None:
    try:
        table = np.asarray(returns, dtype=float)
    except (TypeError, ValueError):  # a ragged table, or strings among the numbers
        table = None
    if table is None or table.shape != shape or not np.isfinite(table).all():
        raise OneshotError(f"{path}: the unit's returns are not finite numbers of shape "
                           f"{shape}; delete the file to run the unit again")


def made_by(paths: list[Path]) -> list[dict]:
    """The commits (dirty or not) and CPUs that made these unit records, with a count each."""
    counts: dict[tuple, int] = {}
    for path in dict.fromkeys(paths):
        made = read_record(path)["unit"].get("provenance")
        made = made if isinstance(made, dict) else {}
        key = (made.get("git_commit", "unknown"), made.get("git_dirty"), made.get("cpu"))
        counts[key] = counts.get(key, 0) + 1
    return [{"git_commit": commit, "git_dirty": dirty, "cpu": cpu, "units": count}
            for (commit, dirty, cpu), count in sorted(counts.items(), key=str)]


def load_results(path: Path) -> dict:
    """A results file, checked against the schema before use."""
    try:
        record = json.loads(path.read_text())
    except (OSError, ValueError) as error:
        raise OneshotError(f"{path}: results missing or unreadable ({error})") from None
    if not isinstance(record, dict):
        raise OneshotError(f"{path}: not a {SCHEMA} results file")
    if record.get("schema") != SCHEMA:
        raise OneshotError(f"{path}: not a {SCHEMA} results file")
    for env_id, entry in record.get("environments", {}).items():
        if env_id not in ALL_ENVIRONMENTS:
            raise OneshotError(f"{path}: results for {env_id}, which no protocol covers")
        for method in table_methods(env_id):
            row = entry.get("methods", {}).get(method)
            if not row or not np.isfinite(row.get("mean", np.nan)):
                raise OneshotError(f"{path}: {env_id} lacks a finite result for {method}")
    return record
