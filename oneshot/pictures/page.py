"""What a chapter puts on its page: figures, numbers and tables, glued under a name.

A chapter's text places each by name (myst-nb's ``{glue:figure}``,
``{glue:text}``, ``{glue:md}``), so a number in a sentence is the number the
chapter computed, and a figure has its caption and number in the text.  These
three functions are the only place the book calls myst-nb's ``glue``; a
visible cell says what it shows, not how it is stored.  myst-nb is imported
when a function is called, so the package runs where it is not installed.
"""

from collections.abc import Mapping
from typing import TYPE_CHECKING

from matplotlib import pyplot as plt
from matplotlib.figure import Figure

if TYPE_CHECKING:
    from IPython.display import Image


def figure(name: str, fig: "Figure | Image") -> None:
    """Glue ``fig`` under ``name`` for the text's ``{glue:figure}``.

    A matplotlib figure is closed, so that Jupyter does not also print it
    under the cell; a picture made otherwise (an IPython ``Image``) is glued
    as it is.
    """
    from myst_nb import glue

    glue(name, fig, display=False)
    if isinstance(fig, Figure):
        plt.close(fig)


def number(name: str, value: object) -> None:
    """Glue ``value`` (a number, or a word) under ``name`` for ``{glue:text}``."""
    from myst_nb import glue

    glue(name, value, display=False)


def numbers(named: Mapping[str, object]) -> None:
    """Glue every value of ``named`` under its name (:func:`number`)."""
    for name, value in named.items():
        number(name, value)


def html(name: str, markup: str) -> None:
    """Glue HTML (an animation's, say) under ``name`` for the text's ``{glue:figure}``."""
    from IPython.display import HTML
    from myst_nb import glue

    glue(name, HTML(markup), display=False)


def table(name: str, markdown: str) -> None:
    """Glue a Markdown table under ``name`` for the text's ``{glue:md}``."""
    from IPython.display import Markdown
    from myst_nb import glue

    glue(name, Markdown(markdown), display=False)


def tables(named: Mapping[str, str]) -> None:
    """Glue every Markdown table of ``named`` under its name (:func:`table`)."""
    for name, markdown in named.items():
        table(name, markdown)
