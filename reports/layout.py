"""Layout check of a typeset report: every glyph inside the text area, no two runs overlapping.

Typst never warns when a table column is too narrow for an unbreakable word, or when a
long formula runs past the margin: the text simply overflows into the next column or off
the page. :func:`layout_problems` finds both from the PDF itself. It interprets the page
content streams (``q``/``Q``/``cm`` graphics state, ``BT``/``Tf``/``Tm``/``Td``/``TJ``/``Tj``
text operators) with the glyph advance widths of the embedded fonts (``/W`` of the
CID fonts Typst writes, ``/Widths`` of simple fonts), so each text run gets its real box:

* **outside** -- a run's box leaves the page's text area (the page box minus ``margin``
  points on each side: the template's 2 cm side margins with a little slack), e.g. a
  table wider than the page;
* **overlap** -- two runs on the same baseline overlap horizontally by more than
  ``overlap`` points, e.g. a cell whose text runs into the next column.

Images (figures) are checked against the same area. The check needs :mod:`pypdf`.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

__all__ = ["LayoutProblem", "TextRun", "text_runs", "layout_problems"]

#: Default slack of the text area: the template's side margin is 2 cm = 56.7 pt.
MARGIN_PT = 50.0


@dataclass(frozen=True, kw_only=True)
class TextRun:
    """One shown string: page (1-based), box ``x0 <= x1`` and baseline ``y`` [pt], text."""

    page: int
    x0: float
    x1: float
    y: float
    size: float
    text: str


@dataclass(frozen=True, kw_only=True)
class LayoutProblem:
    """A layout fault: ``kind`` is ``outside`` or ``overlap``; ``words`` explains it."""

    kind: str
    page: int
    words: str


def _mul(a: list[float], b: list[float]) -> list[float]:
    """Product of two PDF matrices ``[a b c d e f]`` (row-vector convention: a then b)."""
    return [a[0] * b[0] + a[1] * b[2], a[0] * b[1] + a[1] * b[3],
            a[2] * b[0] + a[3] * b[2], a[2] * b[1] + a[3] * b[3],
            a[4] * b[0] + a[5] * b[2] + b[4], a[4] * b[1] + a[5] * b[3] + b[5]]


class _Font:
    def __init__(self, font: Any) -> None:
        font = font.get_object()
        self.two_byte = font.get("/Subtype") == "/Type0"
        self.widths: dict[int, float] = {}
        self.default = 0.0
        if self.two_byte:
            desc = font["/DescendantFonts"][0].get_object()
            self.default = float(desc.get("/DW", 1000))
            w = desc.get("/W")
            items = list(w.get_object()) if w is not None else []
            i = 0
            while i < len(items):
                first = int(items[i])
                nxt = items[i + 1].get_object() if hasattr(items[i + 1], "get_object") else items[i + 1]
                if isinstance(nxt, list):
                    for k, wid in enumerate(nxt):
                        self.widths[first + k] = float(wid)
                    i += 2
                else:
                    last, wid = int(nxt), float(items[i + 2])
                    for c in range(first, last + 1):
                        self.widths[c] = wid
                    i += 3
        else:
            first = int(font.get("/FirstChar", 0))
            for k, wid in enumerate(font.get("/Widths") or []):
                self.widths[first + k] = float(wid)
            self.default = 500.0

    def advance(self, data: bytes) -> tuple[float, int]:
        """Total advance (1/1000 of the font size) and glyph count of ``data``."""
        if self.two_byte:
            codes = [data[i] << 8 | data[i + 1] for i in range(0, len(data) - 1, 2)]
        else:
            codes = list(data)
        return sum(self.widths.get(c, self.default) for c in codes), len(codes)


def _page_runs(page: Any, number: int) -> tuple[list[TextRun], list[tuple[float, float, float, float]]]:
    from pypdf.generic import ContentStream

    res = page.get("/Resources") or {}
    fonts_dict = res.get("/Font") or {}
    fonts = {name: _Font(f) for name, f in fonts_dict.items()}
    contents = page.get_contents()
    runs: list[TextRun] = []
    images: list[tuple[float, float, float, float]] = []
    if contents is None:
        return runs, images
    ops = ContentStream(contents, page.pdf).operations
    ctm = [1.0, 0, 0, 1.0, 0, 0]
    stack: list[list[float]] = []
    tm = [1.0, 0, 0, 1.0, 0, 0]
    tlm = list(tm)
    font: _Font | None = None
    size = 0.0
    char_sp = 0.0  # Tw (word spacing) does not apply to the two-byte fonts Typst writes
    scale = 1.0

    def show(items: list[Any]) -> None:
        nonlocal tm
        if font is None:
            return
        start = _mul(tm, ctm)
        adv = 0.0
        text = []
        for it in items:
            if isinstance(it, (bytes, bytearray)) or hasattr(it, "original_bytes"):
                data = bytes(it.original_bytes if hasattr(it, "original_bytes") else it)
                w, n = font.advance(data)
                adv += (w / 1000.0 * size + n * char_sp) * scale
                text.append(str(it) if not isinstance(it, (bytes, bytearray)) else "")
            else:
                adv -= float(it) / 1000.0 * size * scale
        tm = _mul([1, 0, 0, 1, adv, 0], tm)
        end = _mul(tm, ctm)
        x0, x1 = sorted((start[4], end[4]))
        # the glyphs' vertical extent does not matter here; the run's size in user space does
        eff = size * (abs(start[3]) if start[3] else 1.0)
        if x1 - x0 > 0.01:
            runs.append(TextRun(page=number, x0=x0, x1=x1, y=start[5], size=eff, text="".join(text)))

    for operands, op in ops:
        if op == b"q":
            stack.append(list(ctm))
        elif op == b"Q":
            ctm = stack.pop() if stack else [1.0, 0, 0, 1.0, 0, 0]
        elif op == b"cm":
            ctm = _mul([float(x) for x in operands], ctm)
        elif op == b"BT":
            tm, tlm = [1.0, 0, 0, 1.0, 0, 0], [1.0, 0, 0, 1.0, 0, 0]
        elif op == b"Tf":
            font = fonts.get(operands[0])
            size = float(operands[1])
        elif op == b"Tc":
            char_sp = float(operands[0])
        elif op == b"Tz":
            scale = float(operands[0]) / 100.0
        elif op == b"Tm":
            tm = [float(x) for x in operands]
            tlm = list(tm)
        elif op in (b"Td", b"TD"):
            tlm = _mul([1, 0, 0, 1, float(operands[0]), float(operands[1])], tlm)
            tm = list(tlm)
        elif op == b"TJ":
            show(list(operands[0]))
        elif op == b"Tj":
            show([operands[0]])
        elif op == b"Do":
            # an image XObject fills the unit square of the current CTM
            corners = [_mul([1, 0, 0, 1, x, y], ctm)[4:6] for x, y in ((0, 0), (1, 0), (0, 1), (1, 1))]
            xs, ys = [c[0] for c in corners], [c[1] for c in corners]
            images.append((min(xs), min(ys), max(xs), max(ys)))
    return runs, images


def text_runs(pdf: str | Path) -> list[TextRun]:
    """All text runs of ``pdf`` with their boxes (see the module doc)."""
    from pypdf import PdfReader

    out: list[TextRun] = []
    for i, page in enumerate(PdfReader(str(pdf)).pages, 1):
        out.extend(_page_runs(page, i)[0])
    return out


def layout_problems(pdf: str | Path, *, margin: float = MARGIN_PT,
                    overlap: float = 0.8) -> list[LayoutProblem]:
    """Text or images outside the text area, and overlapping text runs (see the module doc).

    Parameters
    ----------
    pdf : path
        A PDF written by :func:`reports.pdf_from_model`.
    margin : float
        Width [pt] of the strip along the left and right page edges that no text or image
        may enter (the template's margin is 56.7 pt).
    overlap : float
        Largest tolerated horizontal overlap [pt] of two runs on one baseline (kerning and
        rounding stay far below it).
    """
    from pypdf import PdfReader

    problems: list[LayoutProblem] = []
    for number, page in enumerate(PdfReader(str(pdf)).pages, 1):
        box = page.mediabox
        left, right = float(box.left) + margin, float(box.right) - margin
        bottom, top = float(box.bottom), float(box.top)
        runs, images = _page_runs(page, number)
        for r in runs:
            if r.x0 < left - 0.5 or r.x1 > right + 0.5 or not bottom <= r.y <= top:
                problems.append(LayoutProblem(
                    kind="outside", page=number,
                    words=f"text run at x = {r.x0:.1f}..{r.x1:.1f} pt, y = {r.y:.1f} pt leaves the "
                          f"text area x = {left:.1f}..{right:.1f} pt"))
        for x0, y0, x1, y1 in images:
            if x0 < left - 0.5 or x1 > right + 0.5 or y0 < bottom - 0.5 or y1 > top + 0.5:
                problems.append(LayoutProblem(
                    kind="outside", page=number,
                    words=f"image at x = {x0:.1f}..{x1:.1f} pt leaves the text area"))
        # overlap: the cores of two glyph runs ([y - 0.15 size, y + 0.55 size], x0..x1)
        # intersect; runs are swept in order of x0 so only neighbours in x are compared
        runs_x = sorted(runs, key=lambda r: r.x0)
        for i, a in enumerate(runs_x):
            a_lo, a_hi = a.y - 0.15 * a.size, a.y + 0.55 * a.size
            for b in runs_x[i + 1:]:
                if b.x0 >= a.x1 - overlap:
                    break
                b_lo, b_hi = b.y - 0.15 * b.size, b.y + 0.55 * b.size
                dy = min(a_hi, b_hi) - max(a_lo, b_lo)
                if dy > 0.3 * min(a_hi - a_lo, b_hi - b_lo):
                    problems.append(LayoutProblem(
                        kind="overlap", page=number,
                        words=f"two text runs overlap by {min(a.x1, b.x1) - b.x0:.1f} pt at "
                              f"y = {a.y:.1f} pt (x = {a.x0:.1f}..{a.x1:.1f} and "
                              f"{b.x0:.1f}..{b.x1:.1f})"))
    return problems
