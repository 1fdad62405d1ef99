"""One update as one compiled function, kept on disk, or the same function run eagerly (appendix).

Inductor, torch's compiler, turns a function of tensors into generated C++
built with the machine's gcc: the element-wise work between two products
becomes one loop, and the Python dispatch of each operation disappears.
Compiling costs tens of seconds, so it is done once per machine: the first
run exports the update (``torch.export``), compiles it ahead of time into a
package (``torch._inductor.aoti_compile_and_package``) and keeps it in
:func:`cache_folder`; every later run of the same update, in any process,
loads that package in milliseconds and calls it from C++.

:class:`Update` holds both forms: the compiled one for every full batch, and
the plain Python one for a run too short to need it, for the last batch of a
budget (another shape would be another package), and where compiling fails
(no C++ compiler, an unsupported platform), which it reports in one line.
"""

import hashlib
import os
import platform
import stat
import sys
import tempfile
import time
import warnings
from collections.abc import Callable
from pathlib import Path

import torch

from oneshot.errors import OneshotError, first_line

COMPILE_FROM = 1_000_000
"""Samples per seed (for TRPO, environment steps) from which a run compiles its update
by default.  From here
a run's compiled speed repays a machine's first build of its package within a
few runs, and every later run loads it for nothing.  A run's numbers depend on
the path it takes (the compiled code rounds differently), so the choice depends
on the budget alone, never on what the cache holds."""


def by_budget(samples: int, compile: bool | None) -> bool:
    """Whether a run of ``samples`` per seed compiles: as ``compile`` says, or by default
    from :data:`COMPILE_FROM` on."""
    return samples >= COMPILE_FROM if compile is None else compile


CACHE_ENV = "ONESHOT_CACHE"
"""The environment variable that names the folder of compiled updates."""

SOURCES = ("batched.py", "gan.py", "bc.py", "trpo.py", "compiled.py")
"""The files of this room whose text is part of a package's key; with the book's
modules one level up, they are all the code an update is made of."""

_warned = False


class Update:
    """``function``, compiled when ``compile`` is true; ``compile_seconds`` records the wait.

    ``function`` must be pure (no input modified) and ``key`` must name every
    value it closes over that is not an argument (settings, sizes): with the
    arguments' shapes and dtypes, the code and the machine, it names the
    package.  Only calls with the first call's shapes run compiled; any other
    (the budget's short last batch) runs eagerly, so that a run needs one
    package.  ``compile_seconds`` is the time from the first call to the
    package being ready: tens of seconds on a machine's first run of an
    update, milliseconds afterwards.
    """

    def __init__(self, function: Callable, compile: bool, key: str = ""):
        self.eager = function
        self.key = key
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
        start = time.perf_counter()
        self._shapes = shapes
        try:
            self.compiled = _runner(self.eager, self.key, args)
            outputs = self.compiled(*args)
        # any failure: the compiler stack's (its types vary by version), or a cache folder
        # refused by check_private; the function is pure, so it is run again eagerly
        except Exception as error:
            self._compile, self.compiled = False, None
            _warn_once(error)
            return self.eager(*args)
        self.compile_seconds = time.perf_counter() - start
        return outputs


def cache_folder() -> Path:
    """Where compiled updates are kept: ``$ONESHOT_CACHE``, else ``oneshot/compiled`` in
    ``$XDG_CACHE_HOME`` (or ``~/.cache``).

    A package is a shared library that the loader runs, so the folder must be
    this user's alone: a directory, not a symbolic link, owned by this user and
    writable by nobody else (:func:`check_private`).  It is made with mode 0700.
    """
    named = os.environ.get(CACHE_ENV)
    if named:
        return Path(named)
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "oneshot" / "compiled"


def check_private(path: Path, folder: bool) -> None:
    """Refuse ``path`` unless it is this user's own folder (or regular file, with one link),
    not a symbolic link, and writable by nobody else."""
    info = path.lstat()
    kind_ok = stat.S_ISDIR(info.st_mode) if folder else (stat.S_ISREG(info.st_mode)
                                                         and info.st_nlink == 1)
    if not kind_ok or info.st_uid != os.geteuid() or info.st_mode & 0o022:
        what = "folder" if folder else "file"
        raise OneshotError(f"{path}: refusing a compiled-update {what} that is not this user's "
                           "own (a symbolic or hard link, another owner, or writable by others)")


def package_key(function: Callable, key: str, args: tuple[torch.Tensor, ...]) -> str:
    """The name of ``function``'s package: a digest of everything its compiled code depends
    on: the code (this room's files and the book's modules), ``key``, the arguments'
    shapes and dtypes, torch's version and build, the CPU and its kernel set."""
    digest = hashlib.sha256()
    here = Path(__file__).parent
    for source in [*(here / name for name in SOURCES), *sorted(here.parent.glob("*.py"))]:
        digest.update(source.read_bytes())
    inner = getattr(function, "func", function)  # a functools.partial names its function
    name = f"{getattr(inner, '__module__', '')}.{getattr(inner, '__qualname__', inner)}"
    digest.update(repr((name, key, [(tuple(a.shape), str(a.dtype)) for a in args],
                        torch.__version__, torch.__config__.show(), platform.machine(),
                        torch.backends.cpu.get_cpu_capability(), cpu_identity())).encode())
    return digest.hexdigest()[:32]


def _runner(function: Callable, key: str, args: tuple[torch.Tensor, ...]) -> Callable:
    """The package of ``function`` for these arguments, loaded; built first if not kept."""
    folder = cache_folder()
    folder.mkdir(mode=0o700, parents=True, exist_ok=True)
    check_private(folder, folder=True)
    path = folder / f"{package_key(function, key, args)}.pt2"
    if not os.path.lexists(path):
        _build(function, args, path)
    check_private(path, folder=False)
    try:
        loader = _load(path)
    except RuntimeError:  # not a package the loader can read: built again, in its place
        _build(function, args, path)
        loader = _load(path)

    def run(*inputs: torch.Tensor) -> tuple[torch.Tensor, ...]:
        return tuple(loader.run(list(inputs)))

    return run


def _load(path: Path):  # the loader's type is torch's C++ class, undeclared to a checker
    # the package's own loader: aoti_load_package would import all of inductor (1.5 s)
    return torch._C._aoti.AOTIModelPackageLoader(str(path), "model", False, 1, -1)


class _Module(torch.nn.Module):
    """``function`` as the module ``torch.export`` wants."""

    def __init__(self, function: Callable):
        super().__init__()
        self.function = function

    def forward(self, *args: torch.Tensor) -> tuple[torch.Tensor, ...]:
        return tuple(self.function(*args))


def _build(function: Callable, args: tuple[torch.Tensor, ...], path: Path) -> None:
    """Export ``function`` and compile it into a package at ``path``: written whole under a
    temporary name (the compiler wants it to end in .pt2), then renamed into place, so
    that a crashed build leaves no half package."""
    import torch._inductor  # only a build needs the compiler stack

    descriptor, temporary = tempfile.mkstemp(dir=path.parent, prefix=".", suffix=".pt2")
    os.close(descriptor)
    try:
        with warnings.catch_warnings():  # torch's deprecation notices to itself
            warnings.simplefilter("ignore", FutureWarning)
            exported = torch.export.export(_Module(function), args, strict=False)
            torch._inductor.aoti_compile_and_package(exported, package_path=temporary)
        with open(temporary, "rb") as written:
            os.fsync(written.fileno())
        os.replace(temporary, path)  # another process may have built the same package: alike
    finally:
        if os.path.exists(temporary):
            os.unlink(temporary)


def cpu_identity() -> str:
    """The CPU's model name and flags, as the first processor of /proc/cpuinfo gives them."""
    try:
        text = Path("/proc/cpuinfo").read_text()
    except OSError:
        return platform.processor()
    first = text.split("\n\n", 1)[0]
    return "\n".join(line for line in first.splitlines()
                     if line.startswith(("model name", "flags", "Features", "CPU part")))


def _warn_once(error: Exception) -> None:
    global _warned
    if not _warned:
        reason = first_line(error, typed=True)[:200]  # a compiler's line can be a page long
        print(f"oneshot: compiling the update failed here ({reason}); "
              "training eagerly, about 3 times slower", file=sys.stderr)
        _warned = True
