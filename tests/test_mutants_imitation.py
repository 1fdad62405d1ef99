"""Properties of oneshot.imitation that the mutation pass (README, "Development") left unguarded."""
