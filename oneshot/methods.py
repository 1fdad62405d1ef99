"""The book's methods by name: which trainer trains them, which loader reads them back.

This is the one module that knows every method, so it sits above all of
them: below it, no module needs to know which loader reads which kind of
checkpoint, and the experiments (``study``, ``reproduce``) and the command
line ask here.

- :func:`imitate` trains the GAN or BC from several seeds and, if asked,
  saves every seed's policy: the one "train and save" of the package.
- :func:`load_policy` turns a name (``random``, ``expert``) or a checkpoint
  file of any kind into a policy.
"""

from collections.abc import Sequence
from pathlib import Path

from oneshot import bc, gail, gan, imitation, shipped, trpo
from oneshot.checkpoints import read_checkpoint
from oneshot.demos import Demonstration
from oneshot.errors import OneshotError
from oneshot.policies import Policy, RandomPolicy
from oneshot.symmetry import augment, mirror

IMITATORS = {"gan": gan, "bc": bc}
"""The methods that learn G from the demonstration's windows, each module with its
``default_config`` and its batched ``train``."""

CHECKPOINT_LOADERS = {"trpo": trpo.load_expert, "generator": imitation.load_policy,
                      "gail": gail.load_policy}
"""Which loader reads a checkpoint of each kind (``oneshot.checkpoints``)."""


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
    trainer, _, ingredient = method.partition("+")
    if trainer not in IMITATORS or ingredient not in ("", "mirror"):
        raise OneshotError(f"unknown imitation method {method!r} (gan or bc, with +mirror)")
    module = IMITATORS[trainer]
    config = module.default_config(env_id, **(settings or {}))
    data = augment(list(demos), mirror(env_id)) if ingredient else list(demos)
    result = module.train(config, data, list(seeds), progress=progress, threads=threads)
    if policy_files is not None:
        imitation.save_policies(result, method, policy_files, provenance or {})
    return result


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
    if not path.is_file():
        raise OneshotError(f"policy {name!r} is neither 'random', 'expert' nor an existing file")
    kind = read_checkpoint(path, env_id=env_id)["kind"]
    if kind not in CHECKPOINT_LOADERS:
        raise OneshotError(f"{path}: unknown kind of policy {kind!r}")
    return CHECKPOINT_LOADERS[kind](path, env_id)
