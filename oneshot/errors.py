"""The one exception type for input a user can fix.

Every loader and validator in ``oneshot`` raises :class:`OneshotError` with a
single sentence that names what is wrong (the file, the key, the value).  The
command line catches exactly this type, prints the sentence and exits with
status 2; anything else is a bug and keeps its traceback.
"""


class OneshotError(ValueError):
    """A bad input: an unknown environment, a corrupt file, an out-of-range number."""
