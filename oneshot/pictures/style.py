"""The book's one figure style: a figure is drawn at the width the page shows it.

The site's text column shows a figure 672 CSS pixels wide on a 1280-pixel
screen, its pad included.  A figure is drawn at 100 dots per inch, so an inch of figure is 100
CSS pixels of page, and at most :data:`COLUMN` inches wide, so the page never
scales it down: a point of type is then 100/72 CSS pixels, and the smallest type the
style sets, :data:`SMALLEST_PT`, is 11 pixels tall.  The PNG is saved at
twice that resolution, with its CSS size in the output's metadata (the
inline backend's "retina" format), so it stays sharp on a high-density
screen.  On a phone the figure keeps its size and scrolls inside its own box
(``book/_static/site.css``), rather than shrinking its text to 5 pixels.
"""

from typing import Any

from matplotlib import pyplot as plt
from matplotlib.figure import Figure, SubFigure
from matplotlib.text import Text

COLUMN_PX = 664
"""The widest figure in CSS pixels: a glued figure's box in the text column at 1280 px is
672 px (the column is 684, sphinx-book-theme's default layout), less the pad of
``savefig.pad_inches`` on each side."""
DPI = 100
"""Dots per inch a figure is drawn at: one inch is this many CSS pixels on the page."""
COLUMN = COLUMN_PX / DPI
"""The widest figure, in inches: the full text column."""
RETINA = 2
"""A saved PNG has this many pixels per CSS pixel."""
SMALLEST_PT = 8.0
"""The smallest type of any figure, in points: 11 CSS px at :data:`DPI`."""

RC: dict[str, Any] = {
    "figure.dpi": DPI,
    "savefig.dpi": DPI * RETINA,
    # The inline backend crops a figure to what it draws ("tight") and pads it by this on
    # each side: the default 0.1 in made a column-wide figure 20 px wider than its box,
    # and none would let a MuJoCo frame's dark edge touch the figure's (dark mode).
    "savefig.pad_inches": 0.04,
    "figure.figsize": (COLUMN, 3.2),
    "font.size": 9.0,
    "axes.titlesize": 10.0,
    "axes.labelsize": 9.0,
    "xtick.labelsize": SMALLEST_PT,
    "ytick.labelsize": SMALLEST_PT,
    "legend.fontsize": SMALLEST_PT,
    "legend.title_fontsize": 9.0,
    "figure.titlesize": 10.0,
    "figure.labelsize": 9.0,
}
"""matplotlib settings of the style; :func:`use` applies them."""


def use() -> None:
    """Apply the style, and in a notebook show figures as retina PNGs of their CSS size."""
    plt.style.use(RC)
    try:
        from IPython import get_ipython
        from matplotlib_inline.backend_inline import set_matplotlib_formats
    except ImportError:  # plain Python: figures are only saved, at savefig.dpi
        return
    if get_ipython() is not None:
        set_matplotlib_formats("retina")


def width(fraction: float = 1.0) -> float:
    """A figure's width in inches: ``fraction`` of the text column."""
    if not 0 < fraction <= 1:
        raise ValueError(f"a figure is at most the column wide, not {fraction} of it")
    return COLUMN * fraction


def px(points: float) -> float:
    """The height in CSS pixels of type ``points`` tall in a figure shown at its size."""
    return points * DPI / 72


def smallest_text(fig: Figure | SubFigure) -> float:
    """The size in points of the smallest visible, non-empty text ``fig`` draws.

    The figure is drawn first, so that tick labels exist.  ``inf`` if it has no text.
    """
    fig.canvas.draw()
    sizes = [float(text.get_fontsize()) for text in fig.findobj(Text)
             if text.get_visible() and text.get_text().strip()]
    return min(sizes, default=float("inf"))
