"""nbval runs each chapter in a fresh kernel, which inherits this process's environment.

Set the portable floating-point settings of ``oneshot.numerics`` before any
kernel starts, so a chapter is compared under the settings it was executed
with (``python -m oneshot execute``), on whatever CPU the tests run.
"""

import os

from oneshot.numerics import PORTABLE_NUMERICS

os.environ.update(PORTABLE_NUMERICS)
