"""The book's methods by name: which trainer trains them, which loader reads them back.

This is the one module that knows every method, so it sits above all of
them: below it, no module needs to know which loader reads which kind of
checkpoint, and the experiments (``study``, ``reproduce``) and the command
line ask here.

- :func:`imitate` trains the GAN or BC from several seeds and, if asked,
  saves every seed's policy; :func:`train_expert` and :func:`train_gail` train,
  evaluate and save a TRPO expert and a GAIL policy.  These are the package's
  only "train and save", for the command line and the sweeps alike;
- :func:`imitation_task`, :func:`expert_task` and :func:`gail_task` are the same
  as units of work for ``oneshot.lab.sweeps``, which runs them in a worker's folder;
- :func:`train_dagger` trains DAgger with the shipped expert as its labeller and saves
  every iteration's policy, and :func:`dagger_task` is it as a unit (chapter 6);
- :func:`load_policy` turns a name (``random``, ``expert``) or a checkpoint
  file of any kind into a policy.
"""

import json
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict
from pathlib import Path

from oneshot import bc, dagger, gail, gan, generator, trpo
from oneshot.demos import Demonstration, record_demonstration
from oneshot.errors import OneshotError
from oneshot.evaluate import (
    EPISODES,
    MAX_ENVS,
    TEST_SEED,
    Evaluation,
    evaluate,
    evaluate_on,
    training_resets,
)
from oneshot.fast import bc as fast_bc
from oneshot.fast import gan as fast_gan
from oneshot.fast import trpo as fast_trpo
from oneshot.lab import shipped
from oneshot.lab.sweeps import Unit, Worker
from oneshot.policies import Policy, RandomPolicy
from oneshot.storage.checkpoints import read_checkpoint, save_checkpoint
from oneshot.symmetry import augment, mirror

IMITATORS = {"gan": (gan, fast_gan), "bc": (bc, fast_bc)}
"""The methods that learn G from the demonstration's windows: each one's module, with its
``default_config``, and its fast trainer (``oneshot.fast``), whose ``train`` runs K seeds.

:meta hide-value:
"""

CHECKPOINT_LOADERS: dict[str, Callable[[Path, str], Policy]] = {
    "trpo": trpo.load_expert, "generator": generator.load_policy, "gail": gail.load_policy}
"""Which loader reads a checkpoint of each kind (``oneshot.storage.checkpoints``)."""


ENGINE = "fast"
"""The TRPO engine of every expert, GAIL run and timed TRPO run the lab trains
(:func:`trpo_engine`): ``oneshot.fast.trpo``'s, chapter 2's algorithm with its
costs paid as the appendix's "The fast TRPO" says.  :func:`learner_config` puts
it in a unit's key, so that a record the plain engine made is never taken for
its run.  The shipped experts were trained by the plain engine."""


def trpo_engine(config: trpo.TRPOConfig) -> trpo.Engine:
    """A fresh :data:`ENGINE` for one run of ``config``: the one place the lab makes it."""
    return fast_trpo.engine(config)


def _imitator(method: str):
    trainer, _, ingredient = method.partition("+")
    if trainer not in IMITATORS or ingredient not in ("", "mirror"):
        raise OneshotError(f"unknown imitation method {method!r} (gan or bc, with +mirror)")
    return IMITATORS[trainer], bool(ingredient)


def imitation_config(method: str, env_id: str, settings: dict | None = None) -> dict:
    """Every setting of ``method`` on ``env_id`` with ``settings`` applied, as JSON: what a
    unit of work's key holds, so that a changed default is never mixed in."""
    (module, _), _ = _imitator(method)
    return json.loads(json.dumps(asdict(module.default_config(env_id, **(settings or {})))))


def learner_config(learner: str, env_id: str, seed: int, steps: int | None) -> dict:
    """Every setting of a TRPO expert or a GAIL run (``learner``: 'trpo' or 'gail') for
    ``steps`` (None: the expert's tuned budget), as JSON, for a unit's key like
    :func:`imitation_config`."""
    module = {"trpo": trpo, "gail": gail}[learner]
    budget = {} if steps is None else {"total_steps": steps}
    config = json.loads(json.dumps(asdict(module.default_config(env_id, seed=seed, **budget))))
    policy = config if learner == "trpo" else config["policy"]
    for name, value in trpo.ADDED_SETTINGS.items():
        if policy[name] == value:
            del policy[name]
    config["engine"] = ENGINE
    first_reset = training_resets(seed, policy["num_envs"])[0]
    if first_reset != seed * MAX_ENVS:
        # the seeds whose block of resets moved off the evaluation episodes: their older
        # records trained from test or validation starts and must not match
        config["first_reset_seed"] = first_reset
    return config


def imitate(method: str, env_id: str, demos: Sequence[Demonstration], seeds: Sequence[int],
            settings: dict | None = None, policy_files: Sequence[Path] | None = None,
            provenance: dict | None = None, progress: bool = False, threads: int = 1
            ) -> gan.GANResult | bc.BCResult:
    """Train ``method`` on ``demos`` from every seed, as one batched run.

    ``method`` is 'gan' or 'bc', and with '+mirror' the demonstrations' mirror
    images are added (``oneshot.symmetry``, chapter 6).  ``settings``
    override the method's defaults.  With ``policy_files``, seed k's policy
    is saved to ``policy_files[k]``, recording ``method`` and ``provenance``.
    ``threads``: torch's thread count for the run.
    """
    (module, fast), mirrored = _imitator(method)
    config = module.default_config(env_id, **(settings or {}))
    data = augment(list(demos), mirror(env_id)) if mirrored else list(demos)
    result = fast.train(config, data, list(seeds), progress=progress, threads=threads)
    if policy_files is not None:
        generator.save_policies(result, method, policy_files, provenance or {})
    return result


def train_expert(env_id: str, seed: int, steps: int | None, expert_file: Path,
                 provenance: dict, episodes: int = EPISODES, evaluation_seed: int = TEST_SEED,
                 progress: bool = False) -> tuple[trpo.TRPOResult, Evaluation]:
    """Train a TRPO expert (chapter 2) for ``steps`` (None: the tuned budget), evaluate its
    deterministic policy over ``episodes`` episodes from ``reset(seed=evaluation_seed)``, and
    save it to ``expert_file``.  It trains on :data:`ENGINE`."""
    budget = {} if steps is None else {"total_steps": steps}
    config = trpo.default_config(env_id, seed=seed, **budget)
    result = trpo.train(config, progress=progress, engine=trpo_engine(config))
    evaluation = evaluate(env_id, result.policy(), episodes=episodes, seed=evaluation_seed,
                          progress=progress)
    trpo.save_expert(result, expert_file, provenance)
    return result, evaluation


def train_gail(env_id: str, demos: Sequence[Demonstration], seed: int, steps: int | None,
               policy_file: Path, provenance: dict, episodes: int = EPISODES,
               evaluation_seed: int = TEST_SEED, progress: bool = False
               ) -> tuple[gail.GAILResult, Evaluation]:
    """Imitate ``demos`` by GAIL (chapter 6) for ``steps`` environment steps (None: the
    expert's budget), evaluate the policy over ``episodes`` episodes from
    ``reset(seed=evaluation_seed)``, and save it.  Its TRPO runs on :data:`ENGINE`."""
    budget = {} if steps is None else {"total_steps": steps}
    config = gail.default_config(env_id, seed=seed, **budget)
    assert config.policy is not None  # GAILConfig.__post_init__ always fills it in
    result = gail.train(config, list(demos), progress=progress,
                        engine=trpo_engine(config.policy))
    evaluation = evaluate(env_id, result.policy(), episodes=episodes, seed=evaluation_seed,
                          progress=progress)
    gail.save_policy(result, policy_file, provenance)
    return result, evaluation


def train_dagger(env_id: str, demo: Demonstration, seed: int, settings: dict,
                 policy_files: Sequence[Path], provenance: dict) -> dagger.DAggerResult:
    """DAgger (chapter 6) from ``demo``, the shipped expert labelling every visited state,
    with ``settings`` over its defaults; iteration k's policy is saved to ``policy_files[k]``
    (a generator checkpoint, which :func:`load_policy` reads), recording its labels."""
    config = dagger.default_config(env_id, **settings)
    if len(policy_files) != config.iterations + 1:
        raise OneshotError(f"{config.iterations + 1} policies to save, "
                           f"{len(policy_files)} files named")
    result = dagger.train_plain(config, demo, load_policy("expert", env_id), seed)
    for k, path in enumerate(policy_files):
        iteration = result.iterations[k]
        save_checkpoint(path, "generator", env_id,
                        {**asdict(config), "method": "dagger", "iteration": k},
                        result.policy(k).generator.state_dict(),
                        {**provenance, "seed": seed, "labels": iteration.labels})
    return result


# --- the same, as units of work (oneshot.lab.sweeps) ---------------------------------------


def imitation_unit(name: str, method: str, env_id: str, demo: Demonstration,
                   seeds: Sequence[int], settings: dict, policies: Sequence[str],
                   evaluation_seeds: dict | None, provenance: dict) -> Unit:
    """The unit of work that :func:`imitation_task` runs: its key holds every setting of
    ``method`` (:func:`imitation_config`), the demonstration's digest and the episodes
    every policy is scored on, as ``oneshot.evaluate.episode_seeds`` names them (None: none)."""
    unit_settings = {"env": env_id, "method": method, "seeds": list(seeds), "settings": settings,
                     "config": imitation_config(method, env_id, settings),
                     "evaluation_seeds": evaluation_seeds, "policies": list(policies),
                     "demo": demo.digest()}
    inputs = {"demos": [demo], "provenance": provenance}
    return Unit(name, imitation_task, unit_settings, lambda: inputs)


def imitation_task(settings: dict, inputs: dict, worker: Worker) -> dict:
    """A unit: :func:`imitate` ``settings['method']`` from ``settings['seeds']`` on
    ``inputs['demos']``, each seed's policy saved to its path in ``settings['policies']``,
    then evaluated on the episodes ``settings['evaluation_seeds']`` names (if any)."""
    env_id, seeds = settings["env"], settings["seeds"]
    files = [worker.folder / path for path in settings["policies"]]
    result = imitate(settings["method"], env_id, inputs["demos"], seeds, settings["settings"],
                     files, inputs.get("provenance", {}), progress=worker.progress,
                     threads=min(worker.threads, len(seeds)))
    episodes = settings["evaluation_seeds"]
    returns = [evaluate_on(env_id, result.policy(k), episodes).returns.tolist()
               for k in range(len(seeds))] if episodes else []
    return {"method": settings["method"], "seeds": seeds, "samples": result.samples,
            "evaluation_seeds": episodes,
            "seconds": result.seconds, "compile_seconds": result.compile_seconds,
            "config": asdict(result.config), "curves": result.curves, "returns": returns}


def expert_task(settings: dict, inputs: dict, worker: Worker) -> dict:
    """A unit: :func:`train_expert` into ``experts/ENV/expert.pt``, then its demonstration
    from ``reset(seed=settings['demo_seed'])`` into ``demos/ENV.npz``."""
    env_id = settings["env"]
    expert_file = worker.folder / "experts" / env_id / "expert.pt"
    episodes = settings["evaluation_seeds"]
    result, evaluation = train_expert(env_id, settings["seed"], settings["steps"], expert_file,
                                      inputs.get("provenance", {}), episodes["count"],
                                      episodes["first"], worker.progress)
    demo = record_demonstration(env_id, result.policy(), settings["demo_seed"],
                                {"policy": f"TRPO expert {expert_file.name} of this unit"})
    demo.save(worker.folder / "demos" / f"{env_id}.npz")
    return {"steps": result.steps, "seconds": result.seconds, "curve": result.curve,
            "demo_seed": demo.seed, "demo_return": demo.total_return, **evaluation.summary()}


def gail_task(settings: dict, inputs: dict, worker: Worker) -> dict:
    """A unit: :func:`train_gail` from ``settings['seed']`` into ``settings['policy']``."""
    episodes = settings["evaluation_seeds"]
    result, evaluation = train_gail(settings["env"], inputs["demos"], settings["seed"],
                                    settings["steps"], worker.folder / settings["policy"],
                                    inputs.get("provenance", {}), episodes["count"],
                                    episodes["first"], worker.progress)
    return {"method": "gail", "seed": settings["seed"], "steps": result.agent.steps,
            "seconds": result.agent.seconds, "config": asdict(result.config),
            "curve": result.agent.curve, **evaluation.summary()}


def dagger_task(settings: dict, inputs: dict, worker: Worker) -> dict:
    """A unit: :func:`train_dagger` from ``settings['seed']``, every iteration's policy
    saved to its path in ``settings['policies']`` and evaluated on the episodes
    ``settings['evaluation_seeds']`` names.  The record's CPU seconds are the process's,
    training and evaluation apart."""
    env_id, episodes = settings["env"], settings["evaluation_seeds"]
    cpu = time.process_time()
    result = train_dagger(env_id, inputs["demo"], settings["seed"], settings["settings"],
                          [worker.folder / path for path in settings["policies"]],
                          inputs.get("provenance", {}))
    trained = time.process_time()
    returns = [evaluate_on(env_id, result.policy(k), episodes).returns.tolist()
               for k in range(len(result.iterations))]
    return {"method": "dagger", "seed": settings["seed"], "evaluation_seeds": episodes,
            "labels": [iteration.labels for iteration in result.iterations],
            "episodes": [iteration.episodes for iteration in result.iterations],
            "config": asdict(result.config), "returns": returns,
            "train_cpu_seconds": trained - cpu,
            "evaluation_cpu_seconds": time.process_time() - trained}


def load_policy(name: str, env_id: str, seed: int = 0) -> Policy:
    """The policy called ``name`` for ``env_id``.

    ``random`` is :class:`~oneshot.policies.RandomPolicy`; ``expert`` is the
    shipped TRPO expert of ``env_id``; anything else is a checkpoint file
    written by one of the book's methods, checked before use.
    """
    if name == "random":
        return RandomPolicy(env_id, seed)
    if name == "expert":
        return trpo.load_expert(shipped.expert_dir(env_id) / "expert.pt", env_id)
    path = Path(name)
    if not path.exists():  # a folder, a FIFO or a device exists: read_checkpoint says what it is
        raise OneshotError(f"policy {name!r} is neither 'random', 'expert' nor an existing file")
    kind = read_checkpoint(path, env_id=env_id)["kind"]
    if kind not in CHECKPOINT_LOADERS:
        raise OneshotError(f"{path}: unknown kind of policy {kind!r}")
    return CHECKPOINT_LOADERS[kind](path, env_id)
