"""Policy checkpoints that can never run code, and whose weights are checked before use.

A checkpoint is a plain dictionary of strings, numbers and tensors written by
``torch.save`` and read back with ``torch.load(weights_only=True)``, which
refuses anything but those types.  It records which method made it (its
``kind``), the environment, the method's settings, the network weights as a
``state_dict`` with their SHA-256, and a provenance record (the command, the
date, the cost).  :func:`read_checkpoint` checks all of that, and the size of
the file, before anything is unpickled; :func:`build_checked` checks every
weight against the network before the network is built.
"""

import hashlib
import pickle
import re
import zipfile
from collections.abc import Callable
from datetime import UTC, datetime
from itertools import pairwise
from pathlib import Path
from typing import Any, TypeVar

import torch

from oneshot.errors import OneshotError, first_line
from oneshot.storage.reading import check_plain, open_archive, open_regular
from oneshot.storage.writing import atomic_path

FORMAT = "oneshot-policy"
VERSION = 2
"""Version 2 added ``weights_sha256``; version 1 files were migrated (their provenance says so)."""
_KEYS = {"format", "version", "kind", "env_id", "config", "state_dict", "weights_sha256",
         "provenance"}
MAX_BYTES = 2**28
"""The largest checkpoint read, 256 MiB: room for a network of MAX_WEIGHTS float32 numbers;
the shipped experts are 25 KB."""
Module = TypeVar("Module", bound=torch.nn.Module)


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
            raise OSError(f"cannot write {path}: {first_line(error)}") from None


def read_checkpoint(
    path: str | Path, kind: str | None = None, env_id: str | None = None
) -> dict[str, Any]:
    """Load and check a checkpoint (of method ``kind`` and for ``env_id``, if given).

    Checked: the layout and the types of every field, that every weight is a
    finite real floating-point tensor under a string name, and that the
    weights' SHA-256 is the one recorded, so a corrupted byte is caught.
    """
    path = Path(path)
    with open_regular(path, "checkpoint", MAX_BYTES) as file:
        try:
            with open_archive(file, path, "checkpoint") as archive:
                unpacked = sum(info.file_size for info in archive.infolist())
            if unpacked > MAX_BYTES:  # torch would allocate each record's declared size
                raise OneshotError(f"{path}: the checkpoint unpacks to {unpacked} bytes, more "
                                   f"than the {MAX_BYTES} a checkpoint may hold")
            file.seek(0)
            record = torch.load(file, weights_only=True, map_location="cpu")
        except OneshotError:
            raise
        except pickle.UnpicklingError as error:
            raise OneshotError(f"{path}: {_refusal(error)}") from None
        except (RuntimeError, EOFError, OSError, ValueError, KeyError, TypeError,
                AttributeError, IndexError, zipfile.BadZipFile) as error:
            raise OneshotError(f"{path}: not a readable checkpoint ({first_line(error)})"
                               ) from None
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
        if not isinstance(record[name], dict):
            raise OneshotError(f"{path}: {name} must be a dictionary of plain values "
                               "(strings, numbers, lists, dictionaries under string keys)")
        try:
            check_plain(record[name], name)
        except OneshotError as error:
            raise OneshotError(f"{path}: {error}") from None
    _check_weights(record["state_dict"], path)
    if weights_digest(record["state_dict"]) != record["weights_sha256"]:
        raise OneshotError(f"{path}: the weights do not match their recorded SHA-256 "
                           "(the file is corrupted)")
    return record


def _refusal(error: pickle.UnpicklingError) -> str:
    """Why ``torch.load(weights_only=True)`` refused a file, without its advice to load it
    with ``weights_only=False``, which would run whatever the file asks for."""
    text = str(error)
    if wanted := re.search(r"GLOBAL ([\w.]+)", text):
        return (f"not a readable checkpoint: refused because it asks for the global "
                f"{wanted.group(1)}, which could run code (a checkpoint holds only tensors, "
                "numbers and strings)")
    reasons = [part.strip() for part in text.split("\n\n")[1:]
               if part.strip() and "weights_only" not in part and "documentation" not in part]
    return f"not a readable checkpoint ({reasons[0].splitlines()[0] if reasons else text})"


def _check_weights(state: Any, path: Path) -> None:
    if not isinstance(state, dict) or not state:
        raise OneshotError(f"{path}: state_dict is not a dictionary of tensors")
    for name, tensor in state.items():
        if not isinstance(name, str) or not isinstance(tensor, torch.Tensor):
            raise OneshotError(f"{path}: state_dict is not a dictionary of tensors under names")
    # counted before any is read: a tensor may be a view declaring far more numbers than its
    # file holds (stride 0), and checking or hashing it would allocate them all
    if (numbers := sum(tensor.numel() for tensor in state.values())) > MAX_WEIGHTS:
        raise OneshotError(f"{path}: the weights hold {numbers} numbers, more than the "
                           f"{MAX_WEIGHTS} a network may have")
    for name, tensor in state.items():
        if tensor.layout != torch.strided or tensor.device.type != "cpu":
            raise OneshotError(f"{path}: weight {name!r} is not a dense tensor in memory")
        if not tensor.is_floating_point() or tensor.is_complex():
            raise OneshotError(f"{path}: weight {name!r} is {tensor.dtype}, not real floats")
        if not torch.isfinite(tensor).all():
            raise OneshotError(f"{path}: weight {name!r} contains NaN or infinite values")


def build_checked(build: Callable[[], Module], state: dict[str, torch.Tensor],
                  path: str | Path) -> Module:
    """``build()`` with the weights ``state``, once their names, shapes and dtypes are its own.

    They are compared with the module as built on PyTorch's meta device,
    which holds shapes and allocates nothing: a checkpoint whose settings ask
    for a network far larger than its weights is refused before the network
    takes any memory.  Any mismatch is one line.
    """
    with torch.device("meta"):
        expected = build().state_dict()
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
    module = build()
    module.load_state_dict(state)
    return module


MAX_LAYER = 4096
"""Units in a hidden layer: far above the book's 32 and 64, far below a network that
would not fit in memory, which a crafted setting could otherwise ask for."""
MAX_LAYERS = 64
"""Hidden layers in a network: the book's have 2."""
MAX_WEIGHTS = 2**25
"""Numbers in a checkpoint's weights, 128 MiB of float32: three hidden layers of MAX_LAYER
units, thousands of times the book's networks."""


def positive_sizes(sizes: Any, path: str | Path, name: str = "hidden") -> tuple[int, ...]:
    """Layer sizes from a checkpoint's settings: a list of at most MAX_LAYERS integers from
    1 to MAX_LAYER, whose layers' weights between them are at most MAX_WEIGHTS."""
    if (not isinstance(sizes, list | tuple) or not sizes
            or not all(type(size) is int and 1 <= size <= MAX_LAYER for size in sizes)):
        raise OneshotError(f"{path}: {name} must be a list of integers from 1 to {MAX_LAYER}, "
                           f"got {sizes!r}")
    if len(sizes) > MAX_LAYERS:
        raise OneshotError(f"{path}: {name} has {len(sizes)} layers, more than {MAX_LAYERS}")
    # the weights between hidden layers; those from the inputs and to the outputs are few,
    # and the networks are compared with their weights before they are built (build_checked)
    if (weights := sum(a * b for a, b in pairwise(sizes))) > MAX_WEIGHTS:
        raise OneshotError(f"{path}: {name} {list(sizes)} asks for {weights} weights between "
                           f"its layers, more than the {MAX_WEIGHTS} a network may have")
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
