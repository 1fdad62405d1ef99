"""Writing files so that an interrupted job never leaves half a file behind, and two never mix.

Every result, checkpoint and demonstration is first written to a temporary
file beside its destination, flushed to disk, and then renamed over it; a
rename within one directory is atomic, so a reader sees either the old file
or the new one.  A destination that exists and is not a regular file (a
symlink, a device, a folder) is never replaced.  A folder that a run writes
into is claimed first with :func:`claim_folder`, so a second run into it
stops at once instead of mixing its results in; its lock file is never a
link to another file.  A run that ``--overwrite`` replaces is first moved aside,
whole, with :func:`set_aside`, never deleted.
"""

import fcntl
import json
import math
import os
import stat
import tempfile
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from oneshot.errors import OneshotError

LOCK_NAME = ".oneshot.lock"
_UMASK_AT_IMPORT = os.umask(0o022)
os.umask(_UMASK_AT_IMPORT)  # restored at once: where /proc is missing, this is the umask


@contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary path; on success it replaces ``path`` in one rename.

    The file gets the usual mode for the umask (0644 under 0022), as a
    plain ``open`` would give it.  A write that fails (a full disk) leaves
    ``path`` as it was and raises an ``OSError`` that names ``path``.
    """
    path = Path(path)
    check_replaceable(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    except OSError as error:
        raise _naming(error, path, None) from None
    os.close(fd)
    try:
        yield Path(tmp)
        with open(tmp, "rb+") as written:
            os.fsync(written.fileno())
        os.chmod(tmp, 0o666 & ~_umask())
        check_replaceable(path)  # nothing may have taken its place while we wrote
        os.replace(tmp, path)
        _fsync_folder(path.parent)
    except OSError as error:
        raise _naming(error, path, tmp) from None
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def _naming(error: OSError, path: Path, tmp: str | None) -> OSError:
    """``error`` about writing ``path``: a failed write or fsync names no file, and the
    temporary file's name would mean nothing to the reader.  An error of a message alone
    (no errno) says what it means already."""
    if error.filename not in (None, tmp) or error.errno is None:
        return error
    return OSError(error.errno, error.strerror or str(error), str(path))


def _umask() -> int:
    """The process's umask, read without setting it (setting it races with other threads)."""
    try:
        with open("/proc/self/status") as status:
            for line in status:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except OSError:
        pass
    return _UMASK_AT_IMPORT


def check_replaceable(path: str | os.PathLike) -> None:
    """A clear error if ``path`` exists and is not a regular file, which no output replaces."""
    path = Path(path)
    if path.is_symlink() or (path.exists() and not path.is_file()):
        kind = "a symlink" if path.is_symlink() else "a folder" if path.is_dir() else "not a file"
        raise OneshotError(f"{path} is {kind}; refusing to replace it")


def check_in_place(path: str | os.PathLike) -> None:
    """A clear error unless ``path`` is a regular file with one name, which a command that
    replaces a file by its own new version (``execute``) may rename over: a symlink would be
    replaced by a file and its target left as it was, and a hard link parted from its other
    names."""
    path = Path(path)
    status = path.lstat()
    if stat.S_ISLNK(status.st_mode):
        raise OneshotError(f"{path} is a symlink; refusing to replace it (name the file itself)")
    if not stat.S_ISREG(status.st_mode):
        raise OneshotError(f"{path} is not a file; refusing to replace it")
    if status.st_nlink != 1:
        raise OneshotError(f"{path} is a hard link ({status.st_nlink} names share it); refusing "
                           "to replace it")


def _fsync_folder(folder: Path) -> None:
    descriptor = os.open(folder, os.O_RDONLY)
    try:
        os.fsync(descriptor)
    finally:
        os.close(descriptor)


def write_json(path: str | os.PathLike, data: Any) -> None:
    """Write ``data`` as indented JSON, atomically (see :func:`json_text`)."""
    text = json_text(data, indent=2) + "\n"
    with atomic_path(path) as tmp:
        tmp.write_text(text)


def json_text(data: Any, indent: int | None = None) -> str:
    """``data`` as strict JSON: a NaN or infinite number, which JSON cannot hold, becomes null."""
    return json.dumps(_finite(data), indent=indent, allow_nan=False)


def _finite(data: Any) -> Any:
    if isinstance(data, float):
        return data if math.isfinite(data) else None
    if isinstance(data, dict):
        return {key: _finite(value) for key, value in data.items()}
    if isinstance(data, list | tuple):
        return [_finite(value) for value in data]
    return data


def writable_folder(folder: str | os.PathLike) -> Path:
    """``folder``, created if need be, once a file has been written in it and removed.

    Called before any long work, so that a bad ``--out`` fails in a second,
    not after the training.  A symlink to a folder is followed.
    """
    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        raise OneshotError(f"{folder} exists and is not a folder")
    try:
        folder.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=folder, prefix=".oneshot-probe."):
            pass
    except OSError as error:
        raise OneshotError(f"cannot write into {folder}: {error.strerror or error}") from None
    return folder


@contextmanager
def claim_folder(folder: str | os.PathLike) -> Iterator[Path]:
    """Hold ``folder`` for this process: a second claim, by any process, is refused at once.

    The claim is an advisory ``flock`` on ``folder/.oneshot.lock``, which
    records the holder's pid and is removed when the claim ends.  The kernel
    drops the lock when the holder exits, however it exits, so a killed run
    leaves at most a stale file, which blocks nobody.
    """
    folder = writable_folder(folder)
    lock = folder / LOCK_NAME
    while True:
        try:  # never through a symlink: the pid would be written into whatever it names
            descriptor = os.open(lock, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW, 0o644)
        except OSError as error:
            raise OneshotError(f"{lock} cannot be a lock file ({error.strerror})") from None
        status = os.fstat(descriptor)
        if status.st_nlink == 0:  # the run before us removed it after our open: open anew
            os.close(descriptor)
            continue
        # nor into a hard link: the pid would replace the content of the file's other names
        if not stat.S_ISREG(status.st_mode) or status.st_nlink != 1:
            os.close(descriptor)
            what = ("not a regular file" if not stat.S_ISREG(status.st_mode)
                    else f"a hard link of another file ({status.st_nlink} names)")
            raise OneshotError(f"{lock} is {what}; remove it")
        try:
            fcntl.flock(descriptor, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(descriptor, 32, 0).decode(errors="replace").strip() or "unknown"
            os.close(descriptor)
            raise OneshotError(f"{folder} is in use by another oneshot run (pid {holder}); "
                               "wait for it to finish or use another folder") from None
        # the holder before us may have removed the file between our open and our lock
        if _same_file(descriptor, lock):
            break
        os.close(descriptor)
    try:
        try:
            os.ftruncate(descriptor, 0)
            os.pwrite(descriptor, f"{os.getpid()}\n".encode(), 0)
        except OSError as error:  # a full disk
            raise OSError(error.errno, error.strerror, str(lock)) from None
        yield folder
    finally:
        lock.unlink(missing_ok=True)  # while still locked, so no one else's file goes
        os.close(descriptor)  # closing the descriptor releases the flock


def _same_file(descriptor: int, path: Path) -> bool:
    try:
        return os.stat(path).st_ino == os.fstat(descriptor).st_ino
    except FileNotFoundError:
        return False


SETTING_ASIDE = ".replacing"
"""The hidden folder :func:`set_aside` fills, then renames ``.replaced-N`` once it holds all."""


def set_aside(folder: str | os.PathLike, names: Sequence[str]) -> Path | None:
    """Move these files and folders of ``folder`` (paths relative to it) into a new hidden
    folder ``folder/.replaced-N``, as a whole, and return it (None when none of them exists).

    Nothing is deleted: what ``--overwrite`` replaces stays there until its
    owner removes it.  The entries are moved, in the order given, into
    ``.replacing``, which becomes ``.replaced-N`` in one rename once it holds
    them all; a set-aside killed half-way leaves ``.replacing`` behind, and the
    next call moves the rest into it and finishes.
    """
    folder = Path(folder)
    pending = folder / SETTING_ASIDE
    present = [name for name in dict.fromkeys(names) if os.path.lexists(folder / name)]
    if not present and not os.path.lexists(pending):
        return None
    if pending.is_symlink() or (pending.exists() and not pending.is_dir()):
        raise OneshotError(f"{pending} is not a folder; move it away")
    pending.mkdir(exist_ok=True)
    touched = {folder, pending}
    for name in present:
        source, target = folder / name, pending / name
        if os.path.lexists(target):
            raise OneshotError(f"{source} and {target} both exist; move one of them away")
        target.parent.mkdir(parents=True, exist_ok=True)
        os.rename(source, target)
        touched |= {source.parent, target.parent}
    for parent in touched:  # every rename on disk before the new run writes anything
        _fsync_folder(parent)
    number = 1
    while os.path.lexists(folder / f".replaced-{number}"):
        number += 1
    done = folder / f".replaced-{number}"
    os.rename(pending, done)
    _fsync_folder(folder)
    return done
