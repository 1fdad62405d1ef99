"""``python -m oneshot``: see :mod:`oneshot.cli`."""

import sys

from oneshot.cli import main

sys.exit(main())
