"""Properties of oneshot.bc that the mutation pass (README, "Development") left unguarded."""
