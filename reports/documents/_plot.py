"""Figure style for the result documents: drawn at print size so that type sizes are real.

A figure is made exactly as wide as it is printed (``width`` x the 6.69 in text width of
the A4 template), so the 8.5 pt tick labels and 9 pt axis labels set here are 8.5 pt and
9 pt on paper (the issue's rule: tick labels >= 8 pt at print size).
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from matplotlib.figure import Figure

__all__ = ["TEXT_WIDTH_IN", "TICK_PT", "LABEL_PT", "print_figure", "save", "style"]

#: Text width of the template (A4, 2 cm side margins) [in].
TEXT_WIDTH_IN = (595.2756 - 2 * 56.6929) / 72.0
#: Tick-label and axis-label sizes at print size [pt].
TICK_PT = 8.5
LABEL_PT = 9.0
_RC = {"font.size": LABEL_PT, "axes.labelsize": LABEL_PT, "axes.titlesize": LABEL_PT + 0.5,
       "xtick.labelsize": TICK_PT, "ytick.labelsize": TICK_PT, "legend.fontsize": TICK_PT,
       "svg.hashsalt": "cbfcert", "svg.fonttype": "path"}


@contextmanager
def style() -> Iterator[None]:
    import matplotlib

    with matplotlib.rc_context(_RC):
        yield


def print_figure(width: float = 1.0, aspect: float = 0.6, *, rows: int = 1,
                 cols: int = 1, **kw) -> tuple[Figure, list]:
    """A constrained-layout figure ``width`` x the text width wide, ``aspect`` high."""
    w = width * TEXT_WIDTH_IN
    fig = Figure(figsize=(w, w * aspect), layout="constrained")
    axs = fig.subplots(rows, cols, squeeze=False, **kw)
    return fig, [a for row in axs for a in row]


def save(fig: Figure, stem: Path) -> tuple[Path, Path]:
    """Write ``<stem>.png`` (200 dpi) and ``<stem>.svg`` (reproducible)."""
    import matplotlib

    png, svg = stem.with_name(stem.name + ".png"), stem.with_name(stem.name + ".svg")
    with matplotlib.rc_context(_RC):
        fig.savefig(png, dpi=200, metadata={"Software": None})
        fig.savefig(svg, metadata={"Date": None, "Creator": None})
    return png, svg
