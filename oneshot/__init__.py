"""oneshot: imitation learning from a single demonstration, the code of the book.

One module per idea, in the order the book meets them.  Imports run
downward only: foundations, then algorithms, then experiments, then the
figures and the command line.

==============  ===========================================================
*foundations*
``paper``       the paper's own numbers, Tables 1 and 2
``protocol``    the book's tasks, episodes and default budget, light for the parser
``envs``        environments and seeding (chapter 1)
``demos``       the single demonstration D, recorded, saved, validated (ch. 1)
``policies``    what a policy is; the random policy (ch. 1)
``evaluate``    scoring a policy over 100 seeded episodes (ch. 1)
``render``      frames, filmstrips and animations (ch. 1)
``windows``     sub-demonstrations tau_k (ch. 3)
``symmetry``    mirror images of a demonstration (ch. 6)
(helpers)       ``nets``, ``batched``, ``compiled``, ``checkpoints``, ``files``,
                ``shipped``, ``provenance``, ``errors``
``sweeps``      the one resumable runner of units of work, local or on Ray
*algorithms*
``trpo``        the TRPO expert (ch. 2), and GAIL's policy learner (ch. 6)
``imitation``   what every imitator shares: data, windows, G as a policy (ch. 3 to 6)
``gan``         the paper's GAN, G(s) -> a against D(s, a) (ch. 4)
``bc``          behavioural cloning with the same generator (ch. 5)
``gail``        GAIL: D's opinion as TRPO's only reward (ch. 6)
*experiments*
``methods``     every method by name: train and save, load any checkpoint
``study``       the study behind the GAN's defaults, and the ablations (ch. 4, 6)
``reproduce``   Tables 1 and 2 end to end (ch. 5, 6)
``bench``       speed and quality benchmarks
*on top*
``figures``     the chapters' figures and widgets (ch. 3 to 6)
``cli``         ``python -m oneshot ...``
==============  ===========================================================

:func:`results_dir` finds the book's committed results.
"""

__all__ = ["results_dir"]


def __getattr__(name: str):
    # results_dir is imported when first asked for, not with the package: ``python -m
    # oneshot`` imports this package before any of its code can catch a Ctrl-C, so
    # importing the package must take no time
    if name == "results_dir":
        from oneshot.shipped import results_dir

        return results_dir
    raise AttributeError(f"module 'oneshot' has no attribute {name!r}")
__version__ = "0.1.0"
