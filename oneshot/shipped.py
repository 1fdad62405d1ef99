"""The artefacts the package ships: one TRPO expert and one demonstration per environment.

They were produced by the commands recorded in their own metadata (see
chapter 2), so anyone can regenerate them; every later chapter starts from
the same single demonstration.
"""

from pathlib import Path

from oneshot.errors import OneshotError

DATA = Path(__file__).parent / "data"


def expert_dir(env_id: str) -> Path:
    """Folder of the shipped expert of ``env_id``: expert.pt, curve.json, summary.json."""
    folder = DATA / "experts" / env_id
    if not (folder / "expert.pt").is_file():
        raise OneshotError(f"no shipped expert for {env_id} (shipped: {', '.join(shipped_envs())})")
    return folder


def demo_path(env_id: str) -> Path:
    """The shipped single demonstration of ``env_id``."""
    path = DATA / "demos" / f"{env_id}.npz"
    if not path.is_file():
        raise OneshotError(f"no shipped demonstration for {env_id}")
    return path


def shipped_envs() -> list[str]:
    """Environments with a shipped expert."""
    return sorted(p.name for p in (DATA / "experts").glob("*") if (p / "expert.pt").is_file())
