"""Properties of oneshot.evaluate that the mutation pass (README, "Development") left unguarded."""
