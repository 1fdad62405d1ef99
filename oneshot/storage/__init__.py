"""Files in and out: what the book reads from a user and writes for one, safely.

Nothing a file holds decides what runs, nothing is read before its size is
checked, and nothing is replaced or half-written.

===============  ==========================================================
``reading``      regular files of bounded size, archives, plain JSON
``writing``      temporary file, fsync, rename; folders claimed by a lock
``checkpoints``  network checkpoints read with ``weights_only=True``, checked
===============  ==========================================================
"""
