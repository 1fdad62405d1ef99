"""Files a user hands in: regular files of bounded size, holding data nested to a bounded depth.

A demonstration or a checkpoint may come from anywhere.  :func:`open_regular`
opens one only once it is known to be a regular file no larger than its
kind may be, so a FIFO never blocks the reader, a device never streams
forever and a huge file is refused before it is read.  Settings and
provenance are nested dictionaries and lists; :func:`check_plain` and
:func:`parse_json` walk them without recursion, so a structure nested a
hundred thousand deep is one clear error instead of a crash.
"""

import json
import os
import re
import stat
import zipfile
from collections.abc import Iterable
from pathlib import Path
from typing import Any, BinaryIO

from oneshot.errors import OneshotError

MAX_DEPTH = 32
"""Levels of nesting in settings and provenance: the book's records go 3 deep."""

_KINDS = {stat.S_IFIFO: "a FIFO", stat.S_IFCHR: "a device", stat.S_IFBLK: "a device",
          stat.S_IFSOCK: "a socket"}


def open_regular(path: Path, what: str, max_bytes: int) -> BinaryIO:
    """``path`` opened for reading, once it is a regular file of at most ``max_bytes``.

    ``what`` names the file in the messages ("demonstration", "checkpoint").
    """
    try:
        mode = os.stat(path).st_mode  # stat, not open: opening a FIFO waits for a writer
    except FileNotFoundError:
        raise OneshotError(f"{what} {path} does not exist") from None
    except OSError as error:
        raise OneshotError(f"{what} {path} cannot be read ({error.strerror})") from None
    if stat.S_ISDIR(mode):
        raise OneshotError(f"{what} {path} is a folder, not a file")
    if not stat.S_ISREG(mode):
        kind = _KINDS.get(stat.S_IFMT(mode), "a special file")
        raise OneshotError(f"{what} {path} is {kind}, not a regular file")
    try:  # non-blocking, and checked again: a FIFO may have taken the file's place since
        descriptor = os.open(path, os.O_RDONLY | os.O_NONBLOCK | os.O_CLOEXEC)
    except OSError as error:
        raise OneshotError(f"{what} {path} cannot be read ({error.strerror})") from None
    info = os.fstat(descriptor)
    if not stat.S_ISREG(info.st_mode) or info.st_size > max_bytes:
        os.close(descriptor)
        if not stat.S_ISREG(info.st_mode):
            raise OneshotError(f"{what} {path} is not a regular file")
        raise OneshotError(f"{what} {path} is {info.st_size} bytes, more than the "
                           f"{max_bytes} a {what} may be")
    return os.fdopen(descriptor, "rb")


def check_plain(value: Any, name: str) -> None:
    """A clear error unless ``value`` is what JSON can hold, nested at most MAX_DEPTH deep.

    Plain values are None, bools, numbers, strings, and lists and
    dictionaries (under string keys) of plain values.
    """
    pending = [(value, 0)]
    while pending:
        item, depth = pending.pop()
        if item is None or isinstance(item, bool | int | float | str):
            continue
        if isinstance(item, dict) and all(isinstance(key, str) for key in item):
            children: Iterable[object] = item.values()
        elif isinstance(item, list | tuple):
            children = item
        else:
            raise OneshotError(f"{name} must be a dictionary of plain values (strings, numbers, "
                               "lists, dictionaries under string keys)")
        if depth == MAX_DEPTH:
            raise OneshotError(f"{name} is nested more than {MAX_DEPTH} deep")
        pending.extend((child, depth + 1) for child in children)


_JSON_TOKEN = re.compile(r'"(?:[^"\\]|\\.)*"|[][{}]')
"""A JSON string (skipped whole, so brackets inside it do not count) or a bracket."""


def parse_json(text: str, name: str) -> Any:
    """``text`` parsed as JSON, once it is known to nest at most MAX_DEPTH deep.

    Python's parser recurses, so the depth is counted first, by scanning the
    brackets outside strings.
    """
    depth = 0
    for token in _JSON_TOKEN.finditer(text):
        bracket = token.group()
        if bracket in ("[", "{"):
            depth += 1
            if depth > MAX_DEPTH:
                raise OneshotError(f"{name} is nested more than {MAX_DEPTH} deep")
        elif bracket in ("]", "}"):
            depth -= 1
    try:
        return json.loads(text)
    except json.JSONDecodeError:
        raise OneshotError(f"{name} is not valid JSON") from None


MAX_DIRECTORY = 2**20
"""The largest table of contents of a zip archive read, in bytes: the shipped files' are
about 1,000, and Python holds each entry in a few hundred bytes more."""


def open_archive(file: BinaryIO, path: Path, what: str) -> zipfile.ZipFile:
    """The zip archive in ``file``, once its table of contents is known to be small.

    A file that is not a zip archive raises ``zipfile.BadZipFile``, as
    ``zipfile.ZipFile`` does.
    """
    # the record zipfile itself finds the table of contents by, read before the table is
    # (private to zipfile, so typeshed does not declare it or its index)
    end = zipfile._EndRecData(file)  # type: ignore[attr-defined]
    if end is None:
        raise zipfile.BadZipFile("File is not a zip file")
    size = end[zipfile._ECD_SIZE]  # type: ignore[attr-defined]
    if size > MAX_DIRECTORY:
        raise OneshotError(f"{what} {path} declares a table of contents of "
                           f"{size} bytes, more than the {MAX_DIRECTORY} "
                           f"a {what} may have")
    file.seek(0)
    return zipfile.ZipFile(file)
