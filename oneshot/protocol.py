"""The book's protocol in numbers: its tasks, its episodes, an imitator's default budget.

The modules that run the protocol (``evaluate``, ``imitation``, ``reproduce``)
read these numbers from here, and so does the command line's parser, which
answers ``--help`` and a bad argument before torch or gymnasium is imported
(that import takes seconds).  So this module imports nothing but the
paper's numbers.
"""

from oneshot import paper

ENVIRONMENTS = paper.ENVIRONMENTS
"""The paper's two tasks: what ``reproduce`` runs unless told otherwise."""
BEYOND_ENVIRONMENTS = ("Hopper-v5",)
"""Chapter 7's locomotion task: the same learners from one demonstration, without the
paper's Table 2 (its timings are the paper's claim about its own two tasks) and without
mirror rows (MuJoCo's Hopper has no built-in mirror image)."""
ALL_ENVIRONMENTS = ENVIRONMENTS + BEYOND_ENVIRONMENTS
"""Every task the book reproduces and studies."""

EPISODES = 100
"""The paper's number of evaluation episodes."""
TEST_SEED = 1_000_000
"""First reset seed of the test episodes, far from the seeds of any demonstration."""
VALIDATION_SEED = 2_000_000
"""First reset seed of the validation episodes, on which every choice is made."""
MAX_EPISODES = 1_000
"""Ten times the paper's count, more than any table needs.  The test episodes are
therefore the starts TEST_SEED .. TEST_SEED + 999, the validation episodes
VALIDATION_SEED .. VALIDATION_SEED + 999, and ``oneshot.evaluate.training_resets``
keeps every training run off both."""
MAX_ENVS = 1_000
"""Environments one training run steps side by side: each run owns a block of this many
reset seeds."""

SAMPLES = 10_000_000
"""An imitator's iterations per seed by default: state-action samples processed by updates."""
WINDOW = 50
"""An imitator's window length m by default (a study's choice may differ, ``oneshot.gan``)."""
