"""oneshot: imitation learning from a single demonstration, the code of the book.

One module per idea, in the order the book meets them:

==============  ===========================================================
``envs``        environments and seeding (chapter 1)
``demos``       the single demonstration D, recorded, saved, validated (ch. 1)
``evaluate``    scoring a policy over 100 seeded episodes (ch. 1)
``render``      frames, filmstrips and animations (ch. 1)
``trpo``        the TRPO expert (ch. 2), with ``nets``, ``checkpoints``, ``shipped``
``windows``     sub-demonstrations tau_k (ch. 3)
``gan``         the paper's GAN, G(s) -> a against D(s, a) (ch. 4), with ``batched``
``figures``     the chapters' figures and widgets (ch. 3 to 5)
``study``       the study behind the GAN's defaults (ch. 4)
``bc``          behavioural cloning with the same generator (ch. 5)
``reproduce``   Tables 1 and 2 end to end (ch. 5)
``symmetry``    mirror images of a demonstration (ch. 6, beyond the paper)
``gail``        GAIL: the demonstration as TRPO's only reward (ch. 6)
``bench``       speed and quality benchmarks
``cli``         ``python -m oneshot ...``
==============  ===========================================================
"""

__version__ = "0.1.0"
