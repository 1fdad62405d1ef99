"""The artefacts the package ships, and where the book's committed results are.

The package ships one TRPO expert and one demonstration per environment.
They were produced by the commands recorded in their own metadata (see
chapter 2), so anyone can regenerate them; every later chapter starts from
the same single demonstration.

The book's results (``book/results``: the reproduction, the study, the
benchmarks) are too large to ship with the package; :func:`results_dir`
finds them.
"""

import hashlib
import os
from pathlib import Path

from oneshot.errors import OneshotError

DATA = Path(__file__).resolve().parent.parent / "data"


def expert_dir(env_id: str) -> Path:
    """Folder of the shipped expert of ``env_id``: expert.pt, curve.json, summary.json."""
    folder = DATA / "experts" / env_id
    if not (folder / "expert.pt").is_file():
        raise OneshotError(f"no shipped expert for {env_id} (shipped: {', '.join(shipped_envs())})")
    return folder


def expert_digest(env_id: str) -> str:
    """SHA-256 of the shipped expert's file: what a unit of work's key knows of the expert,
    so that results made from another expert are refused rather than mixed in."""
    return hashlib.sha256((expert_dir(env_id) / "expert.pt").read_bytes()).hexdigest()


def demo_path(env_id: str) -> Path:
    """The shipped single demonstration of ``env_id``."""
    path = DATA / "demos" / f"{env_id}.npz"
    if not path.is_file():
        raise OneshotError(f"no shipped demonstration for {env_id}")
    return path


def shipped_envs() -> list[str]:
    """Environments with a shipped expert."""
    return sorted(p.name for p in (DATA / "experts").glob("*") if (p / "expert.pt").is_file())


RESULTS_VARIABLE = "ONESHOT_RESULTS"
"""Environment variable naming the results folder, for an installed package run elsewhere."""


def results_dir() -> Path:
    """The book's committed results folder, ``book/results`` of a checkout.

    Looked up in this order: the folder named by ``$ONESHOT_RESULTS``;
    ``results`` under the working directory (a chapter runs in ``book/``);
    ``book/results`` under it (the checkout's root); the checkout this
    package was imported from (an editable install).  A folder counts only
    if it holds ``reproduction/results.json``.
    """
    if named := os.environ.get(RESULTS_VARIABLE):
        folder = Path(named)
        if not _is_results(folder):
            raise OneshotError(f"${RESULTS_VARIABLE}={named} holds no reproduction/results.json")
        return folder
    candidates = [Path.cwd() / "results", Path.cwd() / "book" / "results",
                  Path(__file__).resolve().parents[2] / "book" / "results"]
    for folder in candidates:
        if _is_results(folder):
            return folder
    raise OneshotError("the book's results were not found (looked in ./results, ./book/results "
                       f"and beside the package); set ${RESULTS_VARIABLE} to the book/results "
                       "folder of a checkout")


def _is_results(folder: Path) -> bool:
    return (folder / "reproduction" / "results.json").is_file()
