"""The paper's Tables 1 and 2, regenerated end to end (chapters 5 and 6; ``oneshot reproduce``).

Per environment the protocol is: the TRPO expert (the shipped one, or one
retrained with ``retrain_expert``) and its single demonstration; the GAN and
behavioural cloning trained on it for the budget, from several seeds, and
(chapter 6's rows) both again on the demonstration plus its mirror image,
and GAIL; every policy, the expert included, scored over the evaluation
episodes; and Table 2's timing of 10^7 iterations, several runs each for TRPO and for the GAN.
For TRPO an iteration is one environment step; 10^7 of them do not fit the
time budget, so a shorter run is timed and extrapolated linearly, and the
table says so and shows the measured throughput.

Every unit of work (an expert, one method's training, one policy's
evaluation, one timing run) is a JSON file under ``out/units`` written
atomically when it finishes.  Started again with the same arguments, the
run skips what is done; with other arguments, it refuses to mix them in.
"""

import csv
import json
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch
from tqdm.auto import tqdm

from oneshot import gail, gan, methods, paper, shipped, trpo
from oneshot.demos import Demonstration, record_demonstration
from oneshot.errors import OneshotError
from oneshot.evaluate import evaluate, return_statistics
from oneshot.files import atomic_path, claim_folder, write_json
from oneshot.policies import Policy
from oneshot.provenance import run_record

ENVIRONMENTS = paper.ENVIRONMENTS
PAPER_METHODS = ("trpo", "gan", "bc")
"""Chapter 5's Table 1: the expert, the paper's model, and behavioural cloning."""
BEYOND_METHODS = ("gan+mirror", "bc+mirror", "gail")
"""Chapter 6's rows: the same trainers on the demonstration plus its mirror image, and GAIL."""
METHODS = PAPER_METHODS + BEYOND_METHODS
SCHEMA = "oneshot-reproduction/2"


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
    quick: bool


FULL = Budget(samples=10_000_000, seeds=5, episodes=100, timing_runs=3,
              gan_timing_samples=10_000_000, trpo_timing_steps=200_000, gail_steps=None,
              expert_steps=None, quick=False)
QUICK = Budget(samples=200_000, seeds=2, episodes=20, timing_runs=2,
               gan_timing_samples=200_000, trpo_timing_steps=4_096, gail_steps=8_192,
               expert_steps=16_384, quick=True)


def run(out: Path, budget: Budget = FULL, envs: tuple[str, ...] = ENVIRONMENTS,
        retrain_expert: bool = False, command: str = "", progress: bool = False) -> dict:
    """Run (or resume) the protocol into ``out``; returns the results (see :func:`summarise`).

    ``out`` is claimed for the whole run (``oneshot.files.claim_folder``): a
    second run into it, with any arguments, is refused while this one lives.
    """
    with claim_folder(out):
        return _run(out, budget, envs, retrain_expert, command, progress)


def _run(out: Path, budget: Budget, envs: tuple[str, ...], retrain_expert: bool, command: str,
         progress: bool) -> dict:
    arguments = {"budget": asdict(budget), "envs": list(envs), "retrain_expert": retrain_expert}
    _check_arguments(out, arguments)
    # as every unit's training sets it (oneshot.envs.seed_everything), so that the
    # provenance reports it even when every unit was already done
    torch.set_num_threads(1)
    units = out / "units"
    plan: list[tuple[str, Callable[[], dict]]] = []
    for env_id in envs:
        plan += _env_plan(out, units, env_id, budget, retrain_expert, progress)
    # the timing runs last, so that a run can be resumed on a quiet machine for them
    plan.sort(key=lambda unit: "-timing-" in unit[0])
    for name, work in tqdm(plan, desc="reproduce", unit="unit", disable=not progress):
        path = units / f"{name}.json"
        if not path.exists():
            write_json(path, work())
    results = summarise(out, budget, envs, command)
    write_json(out / "results.json", results)
    write_tables(out, results)
    return results


def _check_arguments(out: Path, arguments: dict) -> None:
    """Record the arguments of a new run, or check that a resumed run has the same ones."""
    manifest = out / "arguments.json"
    if manifest.exists():
        try:
            previous = json.loads(manifest.read_text())
        except ValueError:
            raise OneshotError(f"{manifest} is not valid JSON; use another --out") from None
        if previous != arguments:
            raise OneshotError(f"{out} holds a run with other arguments ({manifest}); "
                               "use another --out or the same arguments")
    else:
        write_json(manifest, arguments)


def _env_plan(out: Path, units: Path, env_id: str, budget: Budget, retrain: bool,
              progress: bool) -> list[tuple[str, Callable[[], dict]]]:
    expert_file = out / "experts" / env_id / "expert.pt"

    def expert():
        if retrain:
            return trpo.load_expert(expert_file, env_id)
        return trpo.load_expert(shipped.expert_dir(env_id) / "expert.pt", env_id)

    def demo() -> Demonstration:
        if retrain:
            return Demonstration.load(out / "demos" / f"{env_id}.npz", env_id)
        return Demonstration.load(shipped.demo_path(env_id), env_id)

    plan = []
    if retrain:
        plan.append((f"{env_id}-expert",
                     lambda: _retrain(env_id, out, expert_file, budget, progress)))
    plan.append((f"{env_id}-trpo-eval-seed0",
                 lambda: _evaluation(env_id, expert(), budget, progress)))
    for method in METHODS[1:]:
        if method == "gail":  # one seed at a time: each is minutes of acting in the environment
            plan += [(f"{env_id}-gail-train-seed{seed}",
                      lambda s=seed: _train_gail(env_id, s, demo(), out, budget, progress))
                     for seed in range(budget.seeds)]
        else:
            plan.append((f"{env_id}-{method}-train",
                         lambda m=method: _train(env_id, m, demo(), out, budget, progress)))
        for seed in range(budget.seeds):
            plan.append((f"{env_id}-{method}-eval-seed{seed}",
                         lambda m=method, s=seed: _evaluation(
                             env_id, load_policy(out, env_id, m, s), budget, progress)))
    for run_index in range(budget.timing_runs):
        plan.append((f"{env_id}-trpo-timing-run{run_index}",
                     lambda r=run_index: _time_trpo(env_id, r, budget, progress)))
        plan.append((f"{env_id}-gan-timing-run{run_index}",
                     lambda r=run_index: _time_gan(env_id, r, demo(), budget, progress)))
    return plan


def _policy_file(out: Path, env_id: str, method: str, seed: int) -> Path:
    return out / "policies" / env_id / f"{method}_seed{seed}.pt"


def load_policy(out: Path, env_id: str, method: str, seed: int) -> Policy:
    """One trained policy of a reproduction in ``out`` (any method but the expert)."""
    return methods.load_policy(str(_policy_file(out, env_id, method, seed)), env_id)


def _retrain(env_id: str, out: Path, expert_file: Path, budget: Budget, progress: bool) -> dict:
    steps = {} if budget.expert_steps is None else {"total_steps": budget.expert_steps}
    result = trpo.train(trpo.default_config(env_id, seed=0, **steps), progress=progress)
    trpo.save_expert(result, expert_file, {"command": "reproduce --retrain-expert"})
    shipped_demo = Demonstration.load(shipped.demo_path(env_id), env_id)
    demo = record_demonstration(env_id, result.policy(), shipped_demo.seed,
                                {"policy": f"TRPO expert {expert_file}"})
    demo.save(out / "demos" / f"{env_id}.npz")
    return {"steps": result.steps, "seconds": result.seconds, "demo_seed": shipped_demo.seed,
            "demo_return": demo.total_return}


def _train(env_id: str, method: str, demo: Demonstration, out: Path, budget: Budget,
           progress: bool) -> dict:
    """All seeds of one method ('gan' or 'bc', maybe '+mirror'), trained together and saved."""
    seeds = list(range(budget.seeds))
    result = methods.imitate(method, env_id, [demo], seeds, {"samples": budget.samples},
                             [_policy_file(out, env_id, method, seed) for seed in seeds],
                             {"demo_seed": demo.seed}, progress=progress)
    return {"method": method, "seeds": budget.seeds, "samples": result.samples,
            "seconds": result.seconds, "config": asdict(result.config), "demo_seed": demo.seed,
            "demo_return": demo.total_return}


def _train_gail(env_id: str, seed: int, demo: Demonstration, out: Path, budget: Budget,
                progress: bool) -> dict:
    """One seed of GAIL on the demonstration; the policy is saved atomically."""
    steps = {} if budget.gail_steps is None else {"total_steps": budget.gail_steps}
    config = gail.default_config(env_id, seed=seed, **steps)
    result = gail.train(config, [demo], progress=progress)
    gail.save_policy(result, _policy_file(out, env_id, "gail", seed),
                     {"seed": seed, "demo_seed": demo.seed})
    return {"method": "gail", "seed": seed, "steps": result.agent.steps,
            "seconds": result.agent.seconds, "config": asdict(config),
            "curve": result.agent.curve, "demo_seed": demo.seed,
            "demo_return": demo.total_return}


def _evaluation(env_id: str, policy, budget: Budget, progress: bool) -> dict:
    return evaluate(env_id, policy, episodes=budget.episodes, progress=progress).summary()


def _time_trpo(env_id: str, run_index: int, budget: Budget, progress: bool) -> dict:
    config = trpo.default_config(env_id, seed=run_index, total_steps=budget.trpo_timing_steps)
    result = trpo.train(config, progress=progress)
    rate = result.steps / result.seconds
    return {"method": "trpo", "run": run_index, "measured_iterations": result.steps,
            "seconds": result.seconds, "iterations_per_second": rate,
            "minutes_for_table2": paper.TABLE2_ITERATIONS / rate / 60,
            "extrapolated": result.steps != paper.TABLE2_ITERATIONS}


def _time_gan(env_id: str, run_index: int, demo: Demonstration, budget: Budget,
              progress: bool) -> dict:
    config = gan.default_config(env_id, samples=budget.gan_timing_samples)
    result = gan.train(config, demo, [run_index], progress=progress)
    rate = result.samples / result.seconds
    return {"method": "gan", "run": run_index, "measured_iterations": result.samples,
            "seconds": result.seconds, "iterations_per_second": rate,
            "minutes_for_table2": paper.TABLE2_ITERATIONS / rate / 60,
            "extrapolated": result.samples != paper.TABLE2_ITERATIONS}


# --- the results file --------------------------------------------------------


def summarise(out: Path, budget: Budget, envs: tuple[str, ...], command: str) -> dict:
    """Collect the units into one results record (schema ``oneshot-reproduction/2``).

    ``environments[env]["methods"][method]`` holds ``returns`` (per seed, per
    episode), ``seed_means``, ``mean``, ``std_episodes`` (over all episodes,
    as the paper reports), ``std_seeds``, ``ci95`` (bootstrap over seeds and
    episodes) and ``train_minutes`` (all seeds); GAIL's row adds ``env_steps``
    and ``curves`` per seed.  ``environments[env]["timing"][method]``
    holds each timing run and the mean and std of the minutes for 10^7.
    """
    units = out / "units"
    results = {"schema": SCHEMA, "quick": budget.quick, "budget": asdict(budget),
               "provenance": run_record(command), "environments": {}}
    for env_id in envs:
        methods = {}
        for method in METHODS:
            seeds = 1 if method == "trpo" else budget.seeds
            returns = [read_unit(units / f"{env_id}-{method}-eval-seed{s}.json")["returns"]
                       for s in range(seeds)]
            row = return_statistics(returns)
            if method == "gail":
                runs = [read_unit(units / f"{env_id}-gail-train-seed{s}.json")
                        for s in range(budget.seeds)]
                row["train_minutes"] = sum(run["seconds"] for run in runs) / 60
                row["env_steps"] = [run["steps"] for run in runs]
                row["curves"] = [run["curve"] for run in runs]
            elif method != "trpo":
                trained = read_unit(units / f"{env_id}-{method}-train.json")
                row["train_minutes"] = trained["seconds"] / 60
                row["samples"] = trained["samples"]
            methods[method] = row
        timing = {}
        for method in ("trpo", "gan"):
            runs = [read_unit(units / f"{env_id}-{method}-timing-run{r}.json")
                    for r in range(budget.timing_runs)]
            minutes = [r["minutes_for_table2"] for r in runs]
            timing[method] = {"runs": runs, "minutes_mean": float(np.mean(minutes)),
                              "minutes_std": float(np.std(minutes)),
                              "extrapolated": any(r["extrapolated"] for r in runs)}
        results["environments"][env_id] = {"methods": methods, "timing": timing}
    return results


def read_unit(path: Path) -> dict:
    """One finished unit; a missing or unreadable file is a clear error."""
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError) as error:
        raise OneshotError(f"{path}: unit missing or unreadable ({error})") from None


def load_results(path: Path) -> dict:
    """A results file, checked against the schema before use."""
    record = read_unit(path)
    if record.get("schema") != SCHEMA:
        raise OneshotError(f"{path}: not a {SCHEMA} results file")
    for env_id, entry in record.get("environments", {}).items():
        for method in METHODS:
            row = entry.get("methods", {}).get(method)
            if not row or not np.isfinite(row.get("mean", np.nan)):
                raise OneshotError(f"{path}: {env_id} lacks a finite result for {method}")
    return record


# --- the tables ----------------------------------------------------------------


def write_tables(out: Path, results: dict) -> None:
    """Tables 1 and 2 as CSV and Markdown beside the results."""
    mark = " (quick)" if results["quick"] else ""
    table1 = [["environment", "method", "mean", "std over episodes", "std over seeds",
               "ci95 low", "ci95 high", "seeds", "episodes per seed"]]
    table2 = [["environment", "method", "minutes for 1e7 iterations (mean)", "std", "runs",
               "measured iterations per run", "iterations per second", "extrapolated"]]
    for env_id, entry in results["environments"].items():
        for method, row in entry["methods"].items():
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
    for name, table, title in (("table1", table1, "Table 1: mean return" + mark),
                               ("table2", table2, "Table 2: training minutes" + mark)):
        with atomic_path(out / f"{name}.csv") as tmp, tmp.open("w", newline="") as handle:
            csv.writer(handle).writerows(table)
        lines = [f"# {title}", "", "| " + " | ".join(table[0]) + " |",
                 "|" + " --- |" * len(table[0])]
        lines += ["| " + " | ".join(str(cell) for cell in row) + " |" for row in table[1:]]
        with atomic_path(out / f"{name}.md") as tmp:
            tmp.write_text("\n".join(lines) + "\n")
