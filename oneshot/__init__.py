"""oneshot: imitation learning from a single demonstration, the code of the book.

One module per idea, in the order the book meets them:

==============  ===========================================================
``envs``        environments and seeding (chapter 1)
``demos``       the single demonstration D, recorded, saved, validated (ch. 1)
``evaluate``    scoring a policy over 100 seeded episodes (ch. 1)
``render``      frames, filmstrips and animations (ch. 1)
``trpo``        the TRPO expert (ch. 2), with ``nets``, ``checkpoints``, ``shipped``
``windows``     sub-demonstrations tau_k (ch. 3)
``gan``         the paper's GAN, G(s) -> a against D(s, a) (ch. 4), with ``stacked``
``bc``          behavioural cloning with the same generator (ch. 5)
``bench``       speed and quality benchmarks
==============  ===========================================================
"""

__version__ = "0.1.0"
