"""The GAN's update written in C for one network shape (appendix, "The update in C").

``gan_update.c`` is :func:`oneshot.fast.gan.update` by hand: the same products,
the tanh, the losses' gradients and Adam, for K seeds, every loop in one pass
over a layer's rows.  The paper's networks are so small (400 rows through 32
units) that a library's matrix product spends most of its time on fixed costs
and on memory between operations; one C function that sizes every loop at
build time does neither.

The file is built with the machine's C compiler once per shape (states,
actions, hidden widths) and per variant (discrete input, G's loss), in a few
seconds, and kept as a shared library in the folder of compiled updates
(``oneshot.fast.compiled.cache_folder``), which must be this user's own: the
library is code that the loader runs.
"""

import ctypes
import hashlib
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import torch

from oneshot.envs import EnvSpaces
from oneshot.errors import OneshotError, first_line
from oneshot.fast.batched import ADAM_BETAS, ADAM_EPS
from oneshot.fast.compiled import cache_folder, check_private, cpu_identity
from oneshot.gan import GANConfig
from oneshot.imitation import DemoTensors

SOURCE = Path(__file__).with_name("gan_update.c")
FLAGS = ("-O3", "-march=native", "-fno-math-errno", "-fno-trapping-math", "-ffp-contract=fast",
         "-std=c11", "-shared", "-fPIC")
"""-O3 and the machine's vector instructions; a floor and a comparison that set no
``errno`` and raise no trap, so that loops of them become vector instructions; a
multiply and an add fused into one instruction, which ISO C's default forbids."""
INPUTS = {"softmax": 0, "straight-through": 1, "gumbel": 2}


def defines(spaces: EnvSpaces, action_features: int, hidden: tuple[int, ...],
            discrete_input: str, generator_loss: str) -> dict[str, str]:
    """The constants ``gan_update.c`` is built with, for one shape and variant."""
    widths = (spaces.obs_dim + action_features, spaces.act_dim, *hidden)
    return {"OBS": str(spaces.obs_dim), "ACT": str(spaces.act_dim),
            "AIN": str(action_features), "HIDDEN": ",".join(map(str, hidden)),
            "NH": str(len(hidden)), "DISCRETE": str(int(spaces.discrete)),
            "INPUT": str(INPUTS[discrete_input]),
            "SATURATING": str(int(generator_loss == "saturating")), "MAXW": str(max(widths)),
            "BETA1": repr(ADAM_BETAS[0]), "BETA2": repr(ADAM_BETAS[1]), "EPS": repr(ADAM_EPS)}


def compiler() -> str:
    """The C compiler: ``$CC``, else gcc or cc on the path."""
    found = os.environ.get("CC") or shutil.which("gcc") or shutil.which("cc")
    if not found:
        raise OneshotError("no C compiler (gcc or cc) for the native update")
    return found


def library(constants: dict[str, str]) -> ctypes.CDLL:
    """``gan_update.c`` built with ``constants``, loaded; built first if not kept.

    The library's name is a digest of everything it depends on (:func:`library_path`;
    the CPU because of ``-march=native``).  It is written under a temporary name and
    renamed into place, so a crashed build leaves no half library; one the loader
    cannot read is built again.
    """
    cc = compiler()
    path = library_path(cc, constants)
    path.parent.mkdir(mode=0o700, parents=True, exist_ok=True)
    check_private(path.parent, folder=True)
    if not os.path.lexists(path):
        _build(cc, constants, path)
    check_private(path, folder=False)
    try:
        lib = ctypes.CDLL(str(path))
    except OSError:  # not a library the loader can read: built again, in its place
        _build(cc, constants, path)
        lib = ctypes.CDLL(str(path))
    lib.gan_update.restype = None
    lib.gan_update.argtypes = [ctypes.c_int64, ctypes.c_int64, *[ctypes.c_void_p] * 11]
    lib.gan_update_room.restype = ctypes.c_int64
    lib.gan_update_room.argtypes = [ctypes.c_int64]
    lib.gan_parameters.restype = ctypes.c_int64
    lib.gan_parameters.argtypes = [ctypes.c_int64]
    lib.gan_tanh.restype = None
    lib.gan_tanh.argtypes = [ctypes.c_int64, ctypes.c_void_p, ctypes.c_void_p]
    return lib


def library_path(cc: str, constants: dict[str, str]) -> Path:
    """Where the library of ``constants`` built by ``cc`` is kept: its name is a digest of
    the source, the constants, the flags, the compiler's version and the CPU."""
    version = subprocess.run([cc, "--version"], capture_output=True, text=True,
                             check=True).stdout
    digest = hashlib.sha256(SOURCE.read_bytes())
    digest.update(repr((sorted(constants.items()), FLAGS, version, cpu_identity())).encode())
    return cache_folder() / f"gan-{digest.hexdigest()[:32]}.so"


def _build(cc: str, constants: dict[str, str], path: Path) -> None:
    """Compile ``gan_update.c`` with ``constants`` into a temporary file beside ``path``,
    fsync it and rename it into place."""
    descriptor, temporary = tempfile.mkstemp(dir=path.parent, prefix=".", suffix=".so")
    os.close(descriptor)
    try:
        command = [cc, *FLAGS, *(f"-D{k}={v}" for k, v in constants.items()), str(SOURCE),
                   "-o", temporary, "-lm"]
        built = subprocess.run(command, capture_output=True, text=True)
        if built.returncode:
            errors = [line for line in built.stderr.splitlines() if "error" in line]
            raise OneshotError("building the native update failed: "
                               + (errors or [built.stderr.strip() or "no message"])[0][:200])
        with open(temporary, "rb") as written:
            os.fsync(written.fileno())
        os.replace(temporary, path)
    finally:
        if os.path.exists(temporary):
            os.unlink(temporary)


class NativeUpdate:
    """:func:`oneshot.fast.gan.update`'s signature, run by ``gan_update.c``, in place.

    Unlike the Python update it writes the new weights, moments and totals into
    the tensors it is given and returns those same tensors.  The timesteps ``t``
    must index ``states``, as the trainer's windows do: C does not check them.
    ``compile_seconds`` is the wait for the library: its build, or its loading
    when it was kept.
    """

    def __init__(self, spaces: EnvSpaces, action_features: int, hidden: tuple[int, ...],
                 discrete_input: str, generator_loss: str, batch_size: int):
        start = time.perf_counter()
        self.lib = library(defines(spaces, action_features, hidden, discrete_input,
                                   generator_loss))
        self.compile_seconds = time.perf_counter() - start
        self.room = torch.empty(self.lib.gan_update_room(batch_size))
        self.batch_size = batch_size
        self.counts = (self.lib.gan_parameters(0), self.lib.gan_parameters(1))
        self.widths = (spaces.obs_dim, action_features)
        self.noise = spaces.act_dim if spaces.discrete and discrete_input == "gumbel" else 0

    def tanh(self, x: torch.Tensor) -> torch.Tensor:
        """The update's own tanh, element by element (for the tests)."""
        x = x.contiguous().float()
        y = torch.empty_like(x)
        self.lib.gan_tanh(x.numel(), x.data_ptr(), y.data_ptr())
        return y

    def __call__(self, states: torch.Tensor, expert_actions: torch.Tensor, g: torch.Tensor,
                 d: torch.Tensor, g_moments: torch.Tensor, d_moments: torch.Tensor,
                 correction: torch.Tensor, totals: torch.Tensor, t: torch.Tensor,
                 uniform: torch.Tensor) -> tuple[torch.Tensor, ...]:
        k, size = t.shape
        if (size > self.batch_size or (g.shape[1], d.shape[1]) != self.counts
                or (states.shape[1], expert_actions.shape[1]) != self.widths
                or (self.noise and uniform.shape != (k, size, self.noise))):
            raise ValueError("a batch or network the native update was not built for")
        tensors = (states, expert_actions, g, d, g_moments, d_moments, correction, totals)
        if not all(x.dtype == torch.float32 and x.is_contiguous() for x in tensors):
            raise ValueError("the native update takes contiguous float32 tensors")
        t = t.contiguous().to(torch.int64)
        self.lib.gan_update(k, size, *(x.data_ptr() for x in tensors), t.data_ptr(),
                            uniform.contiguous().data_ptr(), self.room.data_ptr())
        return g, d, g_moments, d_moments, totals


_warned = False


def native_update(config: GANConfig, spaces: EnvSpaces, data: DemoTensors
                  ) -> NativeUpdate | None:
    """The native update of ``config``'s networks on ``data``, or None, said once in a
    line, where it cannot be built here (no C compiler, a failed build or load)."""
    global _warned
    try:
        return NativeUpdate(spaces, data.expert_actions.shape[1], config.hidden,
                            config.discrete_input, config.generator_loss, config.batch_size)
    # a missing or failing compiler (OneshotError), a folder refused by check_private,
    # or a library the loader cannot read (OSError)
    except (OneshotError, OSError, subprocess.CalledProcessError) as error:
        if not _warned:
            print(f"oneshot: the native update cannot be built here ({first_line(error)}); "
                  "training in torch", file=sys.stderr)
            _warned = True
        return None
