"""Policy checkpoints that can never run code.

A checkpoint is a plain dictionary of strings, numbers and tensors written by
``torch.save`` and read back with ``torch.load(weights_only=True)``, which
refuses anything but those types.  It records which method made it (its
``kind``), the environment, the method's settings, the network weights as a
``state_dict``, and a provenance record (the command, the date, the cost).
:func:`read_checkpoint` checks all of that before a network is rebuilt.
"""

import pickle
import zipfile
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import torch

from oneshot.errors import OneshotError
from oneshot.files import atomic_path

FORMAT = "oneshot-policy"
VERSION = 1
_KEYS = {"format", "version", "kind", "env_id", "config", "state_dict", "provenance"}


def save_checkpoint(
    path: str | Path, kind: str, env_id: str, config: dict[str, Any],
    state_dict: dict[str, torch.Tensor], provenance: dict[str, Any],
) -> None:
    """Write a checkpoint atomically."""
    record = {
        "format": FORMAT, "version": VERSION, "kind": kind, "env_id": env_id,
        "config": config, "state_dict": {k: v.detach().clone() for k, v in state_dict.items()},
        "provenance": {"created": datetime.now(UTC).isoformat(timespec="seconds"), **provenance},
    }
    with atomic_path(path) as tmp:
        torch.save(record, tmp)


def read_checkpoint(
    path: str | Path, kind: str | None = None, env_id: str | None = None
) -> dict[str, Any]:
    """Load and check a checkpoint (of method ``kind`` and for ``env_id``, if given)."""
    path = Path(path)
    if not path.is_file():
        raise OneshotError(f"checkpoint {path} does not exist")
    try:
        record = torch.load(path, weights_only=True, map_location="cpu")
    except (pickle.UnpicklingError, RuntimeError, EOFError, OSError, ValueError,
            zipfile.BadZipFile) as error:
        first_line = str(error).strip().splitlines()[0] if str(error).strip() else type(error)
        raise OneshotError(f"{path}: not a readable checkpoint ({first_line})") from None
    if not isinstance(record, dict) or record.get("format") != FORMAT:
        raise OneshotError(f"{path}: not a oneshot policy checkpoint")
    if missing := sorted(_KEYS - set(record)):
        raise OneshotError(f"{path}: checkpoint is missing {missing[0]!r}")
    if record["version"] != VERSION:
        raise OneshotError(f"{path}: checkpoint version {record['version']!r} is unknown")
    if kind is not None and record["kind"] != kind:
        raise OneshotError(f"{path}: a {record['kind']!r} checkpoint, expected {kind!r}")
    if env_id is not None and record["env_id"] != env_id:
        raise OneshotError(f"{path}: checkpoint is for {record['env_id']}, not {env_id}")
    state = record["state_dict"]
    if not isinstance(state, dict) or not all(isinstance(v, torch.Tensor) for v in state.values()):
        raise OneshotError(f"{path}: state_dict is not a dictionary of tensors")
    for name, tensor in state.items():
        if tensor.is_floating_point() and not torch.isfinite(tensor).all():
            raise OneshotError(f"{path}: weight {name!r} contains NaN or infinite values")
    if not isinstance(record["config"], dict) or not isinstance(record["provenance"], dict):
        raise OneshotError(f"{path}: config and provenance must be dictionaries")
    return record


def load_weights(module: torch.nn.Module, state: dict[str, torch.Tensor], path: str | Path) -> None:
    """``module.load_state_dict(state)``, with a mismatch reported as one clear line."""
    expected = {k: tuple(v.shape) for k, v in module.state_dict().items()}
    found = {k: tuple(v.shape) for k, v in state.items()}
    if missing := sorted(set(expected) - set(found)):
        raise OneshotError(f"{path}: weight {missing[0]!r} is missing")
    if extra := sorted(set(found) - set(expected)):
        raise OneshotError(f"{path}: unexpected weight {extra[0]!r}")
    for name, shape in expected.items():
        if found[name] != shape:
            raise OneshotError(f"{path}: weight {name!r} has shape {found[name]}, expected {shape}")
    module.load_state_dict(state)


def without_retired(settings: dict[str, Any], retired: dict[str, Any], path: str | Path
                    ) -> dict[str, Any]:
    """``settings`` less those the code no longer has, if each is at its only supported value.

    A checkpoint written before a setting was removed still loads when the
    setting held the value that behaves exactly as the code does now.
    """
    for name, value in retired.items():
        if name in settings:
            if settings[name] != value:
                raise OneshotError(f"{path}: setting {name}={settings[name]!r} is no longer "
                                   f"supported (only {value!r})")
            del settings[name]
    return settings
