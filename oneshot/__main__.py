"""``python -m oneshot``: see :mod:`oneshot.lab.cli`."""

import io
import sys

try:  # Ctrl-C while the command line itself loads, before any work: one line, status 130
    # A path's undecodable bytes (Python holds them as lone surrogates) print as escapes,
    # never as a UnicodeEncodeError, even under PYTHONIOENCODING=utf-8:strict.
    for _stream in (sys.stdout, sys.stderr):
        if isinstance(_stream, io.TextIOWrapper):
            _stream.reconfigure(errors="backslashreplace")
    from oneshot.lab.cli import main
except KeyboardInterrupt:
    print("oneshot: interrupted", file=sys.stderr)
    sys.exit(130)

sys.exit(main())
