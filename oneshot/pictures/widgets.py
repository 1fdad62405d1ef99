"""Explorers: a few controls redrawing one figure, live in Jupyter and saved for the site.

Every explorer of the book is made the same way: controls (sliders, toggle
buttons), a function that draws a matplotlib figure from their current
values, and an ``Image`` widget that shows the figure as a PNG.  The picture
is held by the widget rather than printed through an ``Output`` widget, so
the notebook's saved widget state carries the view the page was built with:
the static site shows it with no kernel behind it, the controls at the values
it was drawn for, and the cell has the same outputs in every frontend.

ipywidgets is imported only when an explorer is made, so the rest of the
package runs where it is not installed.
"""

import io
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING

import matplotlib.pyplot as plt
from matplotlib.figure import Figure

from oneshot.pictures.style import DPI, RETINA

if TYPE_CHECKING:
    import ipywidgets


def figure_png(fig: Figure, dpi: int = DPI * RETINA) -> bytes:
    """``fig`` as the bytes of a PNG file, ``dpi`` dots per inch.

    The default is the book's retina resolution (``oneshot.pictures.style``):
    twice the pixels of the CSS size the page shows the picture at.
    """
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=dpi)
    return buffer.getvalue()


def explorer(
    controls: Sequence["ipywidgets.DOMWidget"], draw: Callable[[], Figure | None],
    notes: Sequence["ipywidgets.DOMWidget"] = (),
) -> "ipywidgets.VBox":
    """The controls, then the notes, then the picture ``draw()`` returns, one under the other.

    The picture is drawn once now and again whenever the value of one of the
    controls changes.  ``draw`` reads the controls it needs and returns a new
    figure, which is turned into a PNG and closed, so that Jupyter does not
    also print it below the cell; it returns ``None`` to keep the picture it
    drew last (a choice with nothing to show, which a note can explain).
    """
    import ipywidgets

    image = ipywidgets.Image(format="png")

    def redraw(change: object = None) -> None:
        fig = draw()
        if fig is not None:
            image.value = figure_png(fig)
            # the CSS width the figure was drawn for; its PNG has RETINA times the pixels
            image.width = str(round(fig.get_figwidth() * DPI))
            plt.close(fig)

    redraw()
    for control in controls:
        control.observe(redraw, names="value")
    return ipywidgets.VBox([*controls, *notes, image])
