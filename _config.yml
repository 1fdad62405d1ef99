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
  # The site shows the notebooks exactly as committed: executed, with their
  # outputs, which nbval (pytest) re-executes and compares, so what a reader
  # sees is what the tests verified. Re-execute a chapter after changing the
  # code it runs: python -m oneshot execute book/NAME.ipynb
  execute_notebooks: "off"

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
  favicon: book/_static/favicon.png
  # The theme's download button (on by default) offers each chapter's .ipynb;
  # tests/test_site.py checks that it does.

sphinx:
  # autodoc: the API reference (book/api.md) is generated from the docstrings.
  extra_extensions:
    - sphinx.ext.autodoc
    # pseudocode boxes (prf:algorithm), numbered and cross-referenced
    - sphinx_proof
    # exercises and their folded solutions; tests/test_exercises.py runs the solutions' code
    - sphinx_exercise
  # site_fixes: see its docstring (a duplicated inline script of Sphinx 7 that
  # raised a page error, and a Font Awesome CDN link in matplotlib animations).
  # site_speed: each page a numbered reference points into is unpickled once.
  local_extensions:
    site_fixes: book/_ext
    site_speed: book/_ext
  config:
    bibtex_reference_style: author_year
    html_show_copyright: true
    # The site is self-contained: everything a page loads is served from
    # _static, never from a CDN (book/_static/thirdparty/README.txt says where
    # each file comes from). Only this folder's site.css is a stylesheet of
    # every page; the rest is loaded by the settings below.
    html_static_path: [book/_static]
    html_css_files: [site.css]
    mathjax_path: thirdparty/mathjax/tex-mml-chtml.js
    nb_ipywidgets_js:
      thirdparty/requirejs/require.js: {}
      widgets-setup.js: {}
      thirdparty/html-manager/embed-amd.js: {}
    # Cells that display(Markdown(...)) a table: CommonMark, myst-nb's default
    # for such outputs, has no tables and showed the pipes as text. MyST has
    # GFM tables and the book's dollar math.
    nb_render_markdown_format: myst
    # pydata-sphinx-theme reads the initial light/dark mode from here; left
    # unset, its script logs "Got invalid theme mode" on a first visit.
    html_context:
      default_mode: auto
    # The API page lists members in the order the modules define them, the order
    # they are read in, and signatures without the type hints, which the page shows
    # in the description instead.
    autodoc_member_order: bysource
    autodoc_typehints: description
    # a method without its own docstring (a forward) says nothing, not torch's text
    autodoc_inherit_docstrings: false
