"""One update as one compiled function, or the same function run eagerly (appendix).

``torch.compile`` traces a function of tensors once per input shape and
replaces it with generated C++ kernels (inductor, built with the machine's
gcc): the element-wise work between two products becomes one loop, and the
Python dispatch of each operation disappears.  Compiling costs seconds, the
first time tens of them; inductor keeps what it built in an on-disk cache, so
a second run of the same shapes compiles in a few.  :class:`Update` holds
both forms: the compiled one for every full batch, and the plain Python one
for a run too short to repay the compilation, for the last batch of a budget
(a new shape would mean a second compilation), and where compiling fails (no
C++ compiler, an unsupported platform), which it reports in one line.
"""

import sys
import time
from collections.abc import Callable

import torch

from oneshot.errors import first_line

COMPILE_FROM = 5_000_000
"""Samples per seed from which a run compiles its update by default: below, a
compilation from scratch would take longer than it saves (its seconds, and the
fast path's speed, are in the report of ``python -m oneshot bench gan``)."""

_warned = False


class Update:
    """``function``, compiled when ``compile`` is true; ``compile_seconds`` records the cost.

    Only calls with the first call's shapes run compiled; any other (the
    budget's short last batch) runs eagerly, so that a run compiles once.
    """

    def __init__(self, function: Callable, compile: bool):
        self.eager = function
        self._compile = compile  # false from the start, or once compiling has failed
        self.compiled: Callable | None = None
        self.compile_seconds = 0.0
        self._shapes: list[torch.Size] | None = None

    def __call__(self, *args: torch.Tensor) -> tuple[torch.Tensor, ...]:
        if not self._compile:
            return self.eager(*args)
        shapes = [arg.shape for arg in args]
        if self.compiled is not None:
            return (self.compiled if shapes == self._shapes else self.eager)(*args)
        # the first call compiles; the function is pure, so on failure run it again eagerly
        start = time.perf_counter()
        self._shapes = shapes
        try:
            # torch.compile itself is inside the fallback: it imports the compiler stack,
            # which fails on a broken cache (TORCHINDUCTOR_CACHE_DIR naming a file).
            # cpp_wrapper: the generated code calls its kernels from C++, not Python, which
            # halves the overhead left per call (one update of 400 samples is a millisecond)
            self.compiled = torch.compile(self.eager, fullgraph=True, dynamic=False,
                                          options={"cpp_wrapper": True})
            outputs = self.compiled(*args)
        except Exception as error:  # any failure of the compiler stack: its types vary by version
            self._compile, self.compiled = False, None
            _warn_once(error)
            return self.eager(*args)
        self.compile_seconds = time.perf_counter() - start
        return outputs


def _warn_once(error: Exception) -> None:
    global _warned
    if not _warned:
        reason = first_line(error, typed=True)[:200]  # a compiler's line can be a page long
        print(f"oneshot: torch.compile is unavailable here ({reason}); "
              "training eagerly, about 3 times slower", file=sys.stderr)
        _warned = True
