"""Where a number was made: the machine, the packages, the commit and the command.

Every unit of work of a sweep (``oneshot.sweeps``), every bench report and
every trained expert carries these records, so a reader can tell an Intel
figure from an ARM one and a committed result from one made with local edits.
"""

import os
import platform
import subprocess
import time
from importlib import metadata
from pathlib import Path

import torch


def machine() -> dict:
    """What the numbers were measured on."""
    return {
        "cpu": _cpu_model(), "cores": cores(),
        "torch_threads": torch.get_num_threads(), "python": platform.python_version(),
        "torch": str(torch.__version__), "date": time.strftime("%Y-%m-%d %H:%M:%S %Z"),
    }


def cores() -> int:
    """The cores this process may run on."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()


def _cpu_model() -> str:
    try:
        with open("/proc/cpuinfo") as cpuinfo:
            for line in cpuinfo:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def code_record(command: str) -> dict:
    """The code a number was made with: the git commit, whether the tree was dirty (and
    which tracked files were modified against the commit), the package versions, the command.

    Taken once by the process that starts a run, so a unit run on a Ray worker
    without a checkout records the commit its driver shipped.
    """
    root = Path(__file__).resolve().parent.parent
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
