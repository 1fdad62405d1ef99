"""Properties of oneshot.windows that the mutation pass (README, "Development") left unguarded."""
