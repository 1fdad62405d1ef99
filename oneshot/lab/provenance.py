"""Where a number was made: the machine, the packages, the commit and the command.

Every unit of work of a sweep (``oneshot.lab.sweeps``), every bench report and
every trained expert carries these records, so a reader can tell an Intel
figure from an ARM one and a committed result from one made with local edits.
Two CPUs sold under one name can still take different floating-point paths
(torch picks its kernels by the vector extensions it finds), so the record
names the CPU's vendor, family, model and stepping and those extensions too.

A record made before a field existed says so: :data:`NOT_RECORDED`, never a guess.
"""

import os
import platform
import subprocess
import time
from importlib import metadata
from pathlib import Path

import torch

from oneshot.evaluate import episode_seeds, evaluation_starts

CPUINFO = Path("/proc/cpuinfo")
"""Where Linux describes the CPU; elsewhere the CPU fields say "unknown"."""
NOT_RECORDED = "not recorded"
"""What a record says of a fact nobody wrote down when it was made."""
VECTOR_EXTENSIONS = (
    "sse2", "ssse3", "sse4_1", "sse4_2", "avx", "avx2", "fma", "f16c", "avx_vnni",
    "avx512f", "avx512dq", "avx512cd", "avx512bw", "avx512vl", "avx512_vnni", "avx512_bf16",
    "avx512_fp16", "amx_tile", "amx_bf16", "amx_int8",  # x86
    "asimd", "asimdhp", "asimddp", "i8mm", "bf16", "sve", "sve2",  # ARM
)
"""The CPU flags that decide which kernels torch and numpy run, as /proc/cpuinfo names them."""
CPU_FIELDS = ("cpu_vendor", "cpu_family", "cpu_model", "cpu_stepping", "vector_extensions",
              "torch_cpu_capability")
"""What :func:`machine` records of the CPU beyond its model name (``cpu``)."""
_CPUINFO_KEYS = {"cpu_vendor": ("vendor_id", "CPU implementer"),
                 "cpu_family": ("cpu family", "CPU architecture"),
                 "cpu_model": ("model", "CPU part"),
                 "cpu_stepping": ("stepping", "CPU revision")}
"""Each field's name in /proc/cpuinfo on x86, then on ARM."""


def machine() -> dict:
    """What the numbers were measured on: the CPU (model name, vendor, family, model and
    stepping as /proc/cpuinfo gives them, the vector extensions present, the kernel set torch
    chose), the cores, torch's threads, Python and torch, and the date."""
    cpuinfo = _cpuinfo()
    fields = {name: next((cpuinfo[key] for key in keys if key in cpuinfo), "unknown")
              for name, keys in _CPUINFO_KEYS.items()}
    flags = set((cpuinfo.get("flags") or cpuinfo.get("Features") or "").split())
    return {
        "cpu": cpuinfo.get("model name") or platform.processor() or "unknown", **fields,
        "vector_extensions": [name for name in VECTOR_EXTENSIONS if name in flags],
        "torch_cpu_capability": torch.backends.cpu.get_cpu_capability(),
        "cores": cores(), "torch_threads": torch.get_num_threads(),
        "python": platform.python_version(), "torch": str(torch.__version__),
        "date": time.strftime("%Y-%m-%d %H:%M:%S %Z"),
    }


def cores() -> int:
    """The cores this process may run on."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1


def _cpuinfo() -> dict[str, str]:
    """The first processor's lines of :data:`CPUINFO` (every core of a machine is alike), or
    nothing where there is no such file."""
    fields: dict[str, str] = {}
    try:
        with open(CPUINFO) as cpuinfo:
            for line in cpuinfo:
                if not line.strip():
                    if fields:
                        break
                    continue
                key, _, value = line.partition(":")
                fields[key.strip()] = value.strip()
    except OSError:
        pass
    return fields


def code_record(command: str) -> dict:
    """The code a number was made with: the git commit, whether the tree was dirty (and
    which tracked files were modified against the commit), the package versions, the command.

    Taken once by the process that starts a run, so a unit run on a Ray worker
    without a checkout records the commit its driver shipped.
    """
    root = Path(__file__).resolve().parents[2]
    try:
        commit = subprocess.run(["git", "rev-parse", "HEAD"], cwd=root, capture_output=True,
                                text=True, check=True).stdout.strip()
        status = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"],
                                cwd=root, capture_output=True, text=True).stdout
        modified = [line[3:] for line in status.splitlines()]
    except (OSError, subprocess.CalledProcessError):
        commit, modified = "unknown", None
    packages = {name: metadata.version(name) for name in
                ("torch", "gymnasium", "mujoco", "numpy", "oneshot")}
    return {"git_commit": commit, "git_dirty": bool(modified) if modified is not None else None,
            "git_modified_files": modified, "packages": packages, "command": command}


def run_record(command: str) -> dict:
    """:func:`code_record` and :func:`machine` together: where a number made here came from."""
    return {**code_record(command), **machine()}


def demonstration_record(command: str) -> dict:
    """:func:`run_record` of a demonstration, with the evaluation episodes its start is kept
    out of (``oneshot.demos.record_demonstration`` refuses them) as ``evaluation_seeds``."""
    return {**run_record(command), "evaluation_seeds": evaluation_blocks()}


def evaluation_blocks() -> dict:
    """Every test and every validation episode the code can play, each block as
    ``oneshot.evaluate.episode_seeds`` names it."""
    return {name: episode_seeds(starts.start, len(starts))
            for name, starts in zip(("test", "validation"), evaluation_starts(), strict=True)}
