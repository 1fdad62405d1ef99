"""An error as one line: the first line of its message, or its type's name."""

import pytest

from oneshot.errors import first_line


def test_a_message_of_many_lines_gives_its_first():
    error = OSError("\n  unable to open file\nfile name = 'x.hdf5'\nerrno = 2\n")
    assert first_line(error) == "unable to open file"
    assert first_line(error, typed=True) == "OSError: unable to open file"


def test_a_one_line_message_is_kept_whole():
    assert first_line(RuntimeError("no C++ compiler")) == "no C++ compiler"


@pytest.mark.parametrize("error", [ValueError(), ValueError(""), ValueError(" \n\t\n ")])
def test_an_empty_message_gives_the_type(error):
    assert first_line(error) == "ValueError"
    assert first_line(error, typed=True) == "ValueError"


def test_an_exception_with_arguments_that_are_not_text():
    assert first_line(KeyError("env_id")) == "'env_id'"
    assert first_line(EOFError(3, "short read"), typed=True) == "EOFError: (3, 'short read')"
