"""The one exception type for input a user can fix, and the check of settings' types.

Every loader and validator in ``oneshot`` raises :class:`OneshotError` with a
single sentence that names what is wrong (the file, the key, the value).  The
command line catches exactly this type, prints the sentence and exits with
status 2; anything else is a bug and keeps its traceback.
"""

import dataclasses
import types
import typing

if typing.TYPE_CHECKING:
    # the protocol every dataclass meets, declared by typeshed only
    from _typeshed import DataclassInstance


class OneshotError(ValueError):
    """A bad input: an unknown environment, a corrupt file, an out-of-range number."""


def first_line(error: BaseException, typed: bool = False) -> str:
    """``error`` as one line, to end a sentence about what went wrong.

    The first non-blank line of its message (HDF5, torch and the compilers
    write messages that span many lines), or the name of its type when the
    message is empty.  With ``typed``, the type's name leads
    (``"KeyError: 'x'"``), for a reader who needs to tell a timeout from a
    crash.
    """
    text = str(error).strip()
    if not text:
        return type(error).__name__
    line = text.splitlines()[0]
    return f"{type(error).__name__}: {line}" if typed else line


def check_setting_types(settings: "DataclassInstance") -> None:
    """A clear error unless every field of the dataclass ``settings`` has its declared type.

    Settings come from the command line, from code and from checkpoints; a
    string where a number belongs, or a bool where an int does, would
    otherwise be accepted and misread (``"no"`` is truthy).  Understood
    types: bool, int, float (an int is a float), str, ``tuple[int, ...]``,
    ``X | None``, and dataclasses.
    """
    hints = typing.get_type_hints(type(settings))
    for field in dataclasses.fields(settings):
        value = getattr(settings, field.name)
        if not _has_type(value, hints[field.name]):
            raise OneshotError(f"setting {field.name}={value!r} has the wrong type "
                               f"(expected {_describe(hints[field.name])})")


def _has_type(value: object, hint: object) -> bool:
    if hint is bool:
        return type(value) is bool
    if hint is int:
        return type(value) is int
    if hint is float:
        return type(value) in (int, float)
    if typing.get_origin(hint) is tuple:
        item = typing.get_args(hint)[0]
        return isinstance(value, tuple) and all(_has_type(v, item) for v in value)
    if typing.get_origin(hint) in (types.UnionType, typing.Union):
        return any(_has_type(value, option) for option in typing.get_args(hint))
    if hint is type(None):
        return value is None
    # what is left is a class (str, a nested dataclass); any other hint is a bug in a settings class
    assert isinstance(hint, type), f"unsupported setting type {hint}"
    return isinstance(value, hint)


def _describe(hint: object) -> str:
    return hint.__name__ if isinstance(hint, type) else str(hint)
