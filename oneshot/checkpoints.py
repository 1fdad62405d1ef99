"""Policy checkpoints that can never run code, and whose weights are checked before use.

A checkpoint is a plain dictionary of strings, numbers and tensors written by
``torch.save`` and read back with ``torch.load(weights_only=True)``, which
refuses anything but those types.  It records which method made it (its
``kind``), the environment, the method's settings, the network weights as a
``state_dict`` with their SHA-256, and a provenance record (the command, the
date, the cost).  :func:`read_checkpoint` checks all of that before a network
is rebuilt, and :func:`load_weights` checks every weight against the network.
"""

import hashlib
import pickle
import zipfile
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import torch

from oneshot.errors import OneshotError
from oneshot.files import atomic_path

FORMAT = "oneshot-policy"
VERSION = 2
"""Version 2 added ``weights_sha256``; version 1 files were migrated (their provenance says so)."""
_KEYS = {"format", "version", "kind", "env_id", "config", "state_dict", "weights_sha256",
         "provenance"}


def weights_digest(state_dict: dict[str, torch.Tensor]) -> str:
    """SHA-256 over every weight's name, dtype, shape and bytes, in name order."""
    digest = hashlib.sha256()
    for name in sorted(state_dict):
        tensor = state_dict[name].detach().cpu().contiguous()
        digest.update(f"{name}|{tensor.dtype}|{tuple(tensor.shape)}|".encode())
        digest.update(tensor.reshape(-1).view(torch.uint8).numpy().tobytes())
    return digest.hexdigest()


def save_checkpoint(
    path: str | Path, kind: str, env_id: str, config: dict[str, Any],
    state_dict: dict[str, torch.Tensor], provenance: dict[str, Any],
) -> None:
    """Write a checkpoint atomically."""
    weights = {k: v.detach().clone() for k, v in state_dict.items()}
    record = {
        "format": FORMAT, "version": VERSION, "kind": kind, "env_id": env_id,
        "config": config, "state_dict": weights, "weights_sha256": weights_digest(weights),
        "provenance": {"created": datetime.now(UTC).isoformat(timespec="seconds"), **provenance},
    }
    with atomic_path(path) as tmp:
        try:
            torch.save(record, tmp)
        except RuntimeError as error:  # torch reports a failed write (a full disk) this way
            raise OSError(f"cannot write {path}: {_first_line(error)}") from None


def read_checkpoint(
    path: str | Path, kind: str | None = None, env_id: str | None = None
) -> dict[str, Any]:
    """Load and check a checkpoint (of method ``kind`` and for ``env_id``, if given).

    Checked: the layout and the types of every field, that every weight is a
    finite real floating-point tensor under a string name, and that the
    weights' SHA-256 is the one recorded, so a corrupted byte is caught.
    """
    path = Path(path)
    if path.is_dir():
        raise OneshotError(f"checkpoint {path} is a folder, not a file")
    if not path.is_file():
        raise OneshotError(f"checkpoint {path} does not exist")
    try:
        record = torch.load(path, weights_only=True, map_location="cpu")
    except (pickle.UnpicklingError, RuntimeError, EOFError, OSError, ValueError, KeyError,
            TypeError, AttributeError, IndexError, zipfile.BadZipFile) as error:
        raise OneshotError(f"{path}: not a readable checkpoint ({_first_line(error)})") from None
    if not isinstance(record, dict) or record.get("format") != FORMAT:
        raise OneshotError(f"{path}: not a oneshot policy checkpoint")
    if missing := sorted(_KEYS - set(record)):
        raise OneshotError(f"{path}: checkpoint is missing {missing[0]!r}")
    version = record["version"]
    if type(version) is not int or version != VERSION:
        raise OneshotError(f"{path}: checkpoint version {version!r} is not {VERSION}, the one "
                           "this oneshot reads")
    for name in ("kind", "env_id", "weights_sha256"):
        if not isinstance(record[name], str):
            raise OneshotError(f"{path}: {name} must be a string")
    if kind is not None and record["kind"] != kind:
        raise OneshotError(f"{path}: a {record['kind']!r} checkpoint, expected {kind!r}")
    if env_id is not None and record["env_id"] != env_id:
        raise OneshotError(f"{path}: checkpoint is for {record['env_id']}, not {env_id}")
    for name in ("config", "provenance"):
        if not isinstance(record[name], dict) or not _plain(record[name]):
            raise OneshotError(f"{path}: {name} must be a dictionary of plain values "
                               "(strings, numbers, lists, dictionaries under string keys)")
    _check_weights(record["state_dict"], path)
    if weights_digest(record["state_dict"]) != record["weights_sha256"]:
        raise OneshotError(f"{path}: the weights do not match their recorded SHA-256 "
                           "(the file is corrupted)")
    return record


def _plain(value: Any) -> bool:
    """Whether ``value`` is what JSON can hold: settings and provenance are printed and saved."""
    if value is None or isinstance(value, bool | int | float | str):
        return True
    if isinstance(value, list | tuple):
        return all(_plain(item) for item in value)
    if isinstance(value, dict):
        return all(isinstance(key, str) and _plain(item) for key, item in value.items())
    return False


def _check_weights(state: Any, path: Path) -> None:
    if not isinstance(state, dict) or not state:
        raise OneshotError(f"{path}: state_dict is not a dictionary of tensors")
    for name, tensor in state.items():
        if not isinstance(name, str) or not isinstance(tensor, torch.Tensor):
            raise OneshotError(f"{path}: state_dict is not a dictionary of tensors under names")
        if tensor.layout != torch.strided or tensor.device.type != "cpu":
            raise OneshotError(f"{path}: weight {name!r} is not a dense tensor in memory")
        if not tensor.is_floating_point() or tensor.is_complex():
            raise OneshotError(f"{path}: weight {name!r} is {tensor.dtype}, not real floats")
        if not torch.isfinite(tensor).all():
            raise OneshotError(f"{path}: weight {name!r} contains NaN or infinite values")


def load_weights(module: torch.nn.Module, state: dict[str, torch.Tensor], path: str | Path) -> None:
    """``module.load_state_dict(state)``, with any mismatch of name, shape or dtype one line."""
    expected = module.state_dict()
    if missing := sorted(set(expected) - set(state)):
        raise OneshotError(f"{path}: weight {missing[0]!r} is missing")
    if extra := sorted(set(state) - set(expected)):
        raise OneshotError(f"{path}: unexpected weight {extra[0]!r}")
    for name, tensor in expected.items():
        if tuple(state[name].shape) != tuple(tensor.shape):
            raise OneshotError(f"{path}: weight {name!r} has shape {tuple(state[name].shape)}, "
                               f"expected {tuple(tensor.shape)}")
        if state[name].dtype != tensor.dtype:
            raise OneshotError(f"{path}: weight {name!r} is {state[name].dtype}, "
                               f"expected {tensor.dtype}")
    module.load_state_dict(state)


MAX_LAYER = 4096
"""Units in a hidden layer: far above the book's 32 and 64, far below a network that
would not fit in memory, which a crafted setting could otherwise ask for."""


def positive_sizes(sizes: Any, path: str | Path, name: str = "hidden") -> tuple[int, ...]:
    """Layer sizes from a checkpoint's settings: a list of integers from 1 to MAX_LAYER."""
    if (not isinstance(sizes, list | tuple) or not sizes
            or not all(type(size) is int and 1 <= size <= MAX_LAYER for size in sizes)):
        raise OneshotError(f"{path}: {name} must be a list of integers from 1 to {MAX_LAYER}, "
                           f"got {sizes!r}")
    return tuple(sizes)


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


def _first_line(error: BaseException) -> str:
    text = str(error).strip()
    return text.splitlines()[0] if text else type(error).__name__
