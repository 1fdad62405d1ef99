"""Properties of oneshot.gan that the mutation pass (README, "Development") left unguarded."""
