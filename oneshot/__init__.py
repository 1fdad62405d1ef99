"""oneshot: imitation learning from a single demonstration, the code of the book.

One module per idea, in the order the book meets them:

==============  ===========================================================
``envs``        environments and seeding (chapter 1)
``demos``       the single demonstration D, recorded, saved, validated (ch. 1)
``evaluate``    scoring a policy over 100 seeded episodes (ch. 1)
``render``      frames, filmstrips and animations (ch. 1)
``windows``     sub-demonstrations tau_k (ch. 3)
==============  ===========================================================
"""

__version__ = "0.1.0"
