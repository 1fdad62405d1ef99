"""The fast paths: the book's trainers near the machine's limit.

Each module here runs an algorithm whose plain version, the one a chapter
shows, lives one level up; the tests hold every fast path to its plain
version within tolerances.

==============  ===========================================================
``batched``     K small networks as rows of one tensor; forward, backward
                and Adam written out
``compiled``    one update compiled ahead of time and kept on disk, or eager
``native``      the GAN's update in C, built for the networks' shape
``gan``         the paper's GAN for K seeds (plain: ``oneshot.gan``)
``bc``          behavioural cloning for K seeds (plain: ``oneshot.bc``)
``trpo``        TRPO with F v, the gradient and the value fit written out
                and the policy sampled in numpy (plain: ``oneshot.trpo``)
==============  ===========================================================
"""
