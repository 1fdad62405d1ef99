# Jupyter Book 1.x (Sphinx) configuration for the oneshot book.
title: "One demonstration: GAN imitation learning, reproduced"
author: The oneshot authors
copyright: "2026"
only_build_toc_files: true
exclude_patterns:
  - _build
  - .venv
  - venv
  - oneshot
  - tests
  - .ci
  - README.md
  - .pytest_cache
  - .hypothesis
  - .ruff_cache
  - "**.ipynb_checkpoints"

execute:
  # Notebooks are committed executed; the build re-executes them into its own
  # cache and stops on the first error, so a broken chapter fails the build.
  execute_notebooks: cache
  timeout: 900
  allow_errors: false
  raise_on_error: true
  # Any stray stderr line (a library warning, a progress bar) is a build error.
  stderr_output: error

parse:
  myst_enable_extensions:
    - amsmath
    - colon_fence
    - dollarmath
    - substitution

bibtex_bibfiles:
  - book/references.bib

html:
  use_multitoc_numbering: true
  home_page_in_navbar: true

sphinx:
  config:
    bibtex_reference_style: author_year
    html_show_copyright: true
