"""Write the two images the site needs besides the chapters' own outputs.

- ``book/figures/pendulum_swingup.png``, the landing page's figure: copied
  byte for byte from the committed output of chapter 2 (the cell that draws
  the TRPO expert's swing-up filmstrip), so the introduction shows exactly
  what the chapter shows and what nbval re-executes.
- ``book/_static/favicon.png``, a small pendulum drawn with matplotlib.

Run from the repository root after chapter 2's filmstrip changes:
``python book/_ext/site_figures.py``. Both files are committed; the build and the
tests never run this.
"""

from __future__ import annotations

import base64
import json
from pathlib import Path

import matplotlib.pyplot as plt

ROOT = Path(__file__).resolve().parents[2]
CHAPTER = ROOT / "book" / "02_trpo.ipynb"
# The filmstrip cell is found by what it calls, not by its index, so adding a
# cell above it does not silently pick a different figure.
FILMSTRIP_CALL = "filmstrip(episode.frames"


def filmstrip_png(notebook: Path = CHAPTER) -> bytes:
    """The PNG that the chapter's filmstrip cell displayed when last executed."""
    cells = json.loads(notebook.read_text())["cells"]
    matches = [
        c for c in cells if c["cell_type"] == "code" and FILMSTRIP_CALL in "".join(c["source"])
    ]
    if len(matches) != 1:
        raise SystemExit(f"expected one cell calling {FILMSTRIP_CALL!r} in {notebook}, "
                         f"found {len(matches)}")
    for output in matches[0]["outputs"]:
        # the figure is glued (oneshot.pictures.page) and not displayed, so myst-nb's
        # prefix names its PNG
        for key in ("image/png", "application/papermill.record/image/png"):
            if key in output.get("data", {}):
                return base64.b64decode(output["data"][key])
    raise SystemExit(f"the filmstrip cell of {notebook} has no PNG output: execute the notebook")


def draw_favicon(path: Path, pixels: int = 64) -> None:
    """The pendulum as gymnasium renders it: a red rod on a black pivot, near upright."""
    fig = plt.figure(figsize=(1, 1), dpi=pixels)
    ax = fig.add_axes((0, 0, 1, 1))
    ax.set_xlim(-1, 1)
    ax.set_ylim(-1, 1)
    ax.set_axis_off()
    pivot, tip = (-0.25, -0.55), (0.35, 0.75)
    ax.plot(*zip(pivot, tip, strict=True), color="#cc4d4d", lw=11, solid_capstyle="round")
    ax.add_patch(plt.Circle(pivot, 0.1, color="black", zorder=3))
    fig.savefig(path, transparent=True)
    plt.close(fig)


def main() -> None:
    figure = ROOT / "book" / "figures" / "pendulum_swingup.png"
    figure.parent.mkdir(exist_ok=True)
    figure.write_bytes(filmstrip_png())
    draw_favicon(ROOT / "book" / "_static" / "favicon.png")
    print("wrote", figure.relative_to(ROOT), "and book/_static/favicon.png")


if __name__ == "__main__":
    main()
