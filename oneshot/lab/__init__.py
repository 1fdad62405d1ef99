"""The experiment machinery: runs, studies, tables, benchmarks and the command line.

What turns the book's algorithms into its committed results.  Nothing here
defines an algorithm; it names methods, schedules units of work, records where
every number came from and writes the tables.

========================  ==================================================================
``provenance``            the machine, packages, commit and command behind a number
``shipped``               the shipped experts and demonstrations; the committed results
``datasets``              demonstrations as Minari datasets, read as data only (ch. 7)
``sweeps``                the one resumable runner of units of work, local or on Ray
``staleness``             the committed results whose code has changed since they were made
``schedules``             the committed units' table, and their wall time on a cluster
``methods``               every method by name: train and save, load any checkpoint
``study``                 the study behind the GAN's defaults, and the ablations
``study_numbers``         chapter 4's tables and quoted numbers of the committed study
``configurations``        chapter 4's named configurations of the GAN and BC, from the code
``reproduce``             Tables 1 and 2 end to end, and chapters 6 and 7's tables
``reproduction_numbers``  chapter 5's tables and quoted numbers of the reproduction
``reporting``             Markdown tables and quoted numbers from results
``comparisons``           chapter 6's tables and quoted numbers setting methods side by side
``dagger_runs``           chapter 6's DAgger run, its results, table and quoted numbers
``anchors``               chapter 7's table of published Hopper anchors, with its notes
``hopper_numbers``        chapter 7's numbers, tables and checks from the Hopper results
``closing_numbers``       the closing chapter's tables: every method on every task
``bench``                 TRPO's speed and quality benchmarks
``bench_gan``             the GAN's speed against the machine's limit, and quality
``runs``                  what each command does, called without the command line
``cli``                   ``python -m oneshot ...``: the arguments, one line per failure
========================  ==================================================================
"""
