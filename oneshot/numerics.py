"""Floating-point settings under which the notebooks are executed and tested.

The same seed gives the same numbers on the same machine, but not on a
machine with another CPU: PyTorch, MKL and NumPy each pick vectorised code
for the CPU they find (AVX2, AVX-512, Intel or AMD), and the kernels round
differently in the last bit.  A training run, being a long chaotic
computation, turns that last bit into a different policy.  The committed
notebooks are compared with a fresh execution by nbval, possibly on another
CPU, so they are executed with every library held to the same AVX2 code
paths, which any x86-64 CPU of the last decade has: MKL's conditional
numerical reproducibility mode, PyTorch's AVX2 kernels, and NumPy without
its AVX-512 targets.  These variables are read when each library starts, so
they are set in the environment of the process (``tests/conftest.py`` does it
for nbval's kernels; ``python -m oneshot execute`` for a chapter).  The
command line keeps the machine's native code paths.
"""

import os

PORTABLE_NUMERICS = {
    "MKL_CBWR": "AVX2",
    "ATEN_CPU_CAPABILITY": "avx2",
    "NPY_DISABLE_CPU_FEATURES": "X86_V4,AVX512_ICL,AVX512_SPR",
}


def portable_environment() -> dict[str, str]:
    """This process's environment with :data:`PORTABLE_NUMERICS` set."""
    return {**os.environ, **PORTABLE_NUMERICS}
