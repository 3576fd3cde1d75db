"""The document model: what a report says, independent of Markdown or PDF.

A report is a :class:`Report` (title block, verdict, sections of blocks). Every renderer
walks the same model, so the Markdown and the PDF carry the same facts by construction:
:func:`reports.markdown.markdown_from_model` writes Markdown, :mod:`reports.pdf` hands
the model as JSON to the Typst template ``reports/templates/report.typ``.

Inline text is a sequence of :class:`Span` objects. Plain strings from a result file
always travel as *text* (never as markup), so nothing in a result file can inject
Typst or Markdown syntax. Only :class:`Span` ``style="math"`` and :class:`MathBlock`
carry Typst math source, and those are built by this package from validated numbers
and fixed symbol names (see :mod:`reports._symbols`).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any, Union

__all__ = [
    "Span", "Inline", "spans", "plain_text",
    "Heading", "Paragraph", "BulletList", "Table", "MathBlock", "CodeBlock", "Figure",
    "VerdictBox", "PageBreak", "Block", "Section", "TitleBlock", "Report", "TONES",
    "VERDICT_TONES", "tone_of",
]

_STYLES = ("", "bold", "italic", "code", "math")


@dataclass(frozen=True, kw_only=True)
class Span:
    """A run of inline text.

    Attributes
    ----------
    text : str
        The text (Markdown, and the PDF for every style but ``math``).
    style : str
        ``""`` plain, ``"bold"``, ``"italic"``, ``"code"`` (monospace) or ``"math"``.
    math : str or None
        Typst math source for ``style="math"`` (the PDF typesets it; Markdown shows
        ``text`` as code).
    """

    text: str
    style: str = ""
    math: str | None = None

    def __post_init__(self) -> None:
        if self.style not in _STYLES:
            raise ValueError(f"Span style = {self.style!r}: must be one of {_STYLES}")
        if not isinstance(self.text, str):
            object.__setattr__(self, "text", str(self.text))

    def to_json(self) -> dict[str, Any]:
        out: dict[str, Any] = {"t": self.text, "s": self.style}
        if self.math is not None:
            out["m"] = self.math
        return out


Inline = Union[str, Span, Sequence[Union[str, Span]]]


def spans(x: Inline) -> tuple[Span, ...]:
    """Normalise inline content (a string, a span, or a sequence of both) to spans."""
    if isinstance(x, str):
        return (Span(text=x),) if x else ()
    if isinstance(x, Span):
        return (x,)
    out: list[Span] = []
    for item in x:
        out.extend(spans(item))
    return tuple(out)


def plain_text(x: Inline) -> str:
    """The text of inline content without styling."""
    return "".join(s.text for s in spans(x))


def bold(text: str) -> Span:
    return Span(text=text, style="bold")


def code(text: str) -> Span:
    return Span(text=text, style="code")


def italic(text: str) -> Span:
    return Span(text=text, style="italic")


def math(text: str, typst: str) -> Span:
    """A formula: ``text`` for Markdown, ``typst`` (Typst math source) for the PDF."""
    return Span(text=text, style="math", math=typst)


@dataclass(frozen=True, kw_only=True)
class Heading:
    """A heading inside a section (level 2 or 3; sections are level 1)."""

    text: str
    level: int = 2

    def to_json(self) -> dict[str, Any]:
        return {"type": "heading", "text": self.text, "level": self.level}


@dataclass(frozen=True, kw_only=True)
class Paragraph:
    content: tuple[Span, ...]

    def to_json(self) -> dict[str, Any]:
        return {"type": "para", "spans": [s.to_json() for s in self.content]}


@dataclass(frozen=True, kw_only=True)
class BulletList:
    items: tuple[tuple[Span, ...], ...]

    def to_json(self) -> dict[str, Any]:
        return {"type": "list", "items": [[s.to_json() for s in it] for it in self.items]}


@dataclass(frozen=True, kw_only=True)
class Table:
    """A table of inline cells.

    Attributes
    ----------
    header : tuple of str
        Column titles.
    rows : tuple of tuple of spans
        One tuple of cells per row (each cell a tuple of spans), ``len(header)`` cells.
    align : str
        One letter per column: ``l`` left, ``r`` right, ``c`` centre.
    widths : tuple of float or None
        Relative column widths for the PDF (``None``: automatic).
    caption : str
        Caption (may be empty).
    small : bool
        Typeset smaller in the PDF (long tables).
    """

    header: tuple[str, ...]
    rows: tuple[tuple[tuple[Span, ...], ...], ...]
    align: str = ""
    widths: tuple[float, ...] | None = None
    caption: str = ""
    small: bool = False

    def __post_init__(self) -> None:
        n = len(self.header)
        for i, r in enumerate(self.rows):
            if len(r) != n:
                raise ValueError(f"Table row {i} has {len(r)} cells; header has {n}")
        if not self.align:
            object.__setattr__(self, "align", "l" * n)
        if len(self.align) != n:
            raise ValueError(f"Table align = {self.align!r}: need one letter per column ({n})")

    def to_json(self) -> dict[str, Any]:
        return {
            "type": "table", "header": list(self.header),
            "rows": [[[s.to_json() for s in cell] for cell in row] for row in self.rows],
            "align": self.align, "widths": None if self.widths is None else list(self.widths),
            "caption": self.caption, "small": self.small,
        }


@dataclass(frozen=True, kw_only=True)
class MathBlock:
    """A displayed formula: ``text`` (plain, for Markdown) and ``typst`` (for the PDF)."""

    text: str
    typst: str

    def to_json(self) -> dict[str, Any]:
        return {"type": "math", "text": self.text, "typst": self.typst}


@dataclass(frozen=True, kw_only=True)
class CodeBlock:
    text: str
    lang: str = ""
    small: bool = False

    def to_json(self) -> dict[str, Any]:
        return {"type": "code", "text": self.text, "lang": self.lang, "small": self.small}


@dataclass(frozen=True, kw_only=True)
class Figure:
    """A figure: ``png`` (embedded in the PDF and linked from Markdown), ``svg`` beside it.

    Paths are file names relative to the report's directory.
    """

    png: str
    svg: str | None
    caption: str
    width: float = 1.0  #: fraction of the text width in the PDF

    def to_json(self) -> dict[str, Any]:
        return {"type": "figure", "png": self.png, "svg": self.svg, "caption": self.caption,
                "width": self.width}


#: Colour of a verdict box: green (established), red (refuted / violated), amber (undecided,
#: with tolerance, or mixed).
TONES = ("good", "bad", "undecided")

#: The tone of each verdict word the tools write (unknown words are amber).
VERDICT_TONES = {
    "certified": "good", "ok": "good", "proven": "good", "non-empty": "good",
    "no violation found": "good", "optimal": "good", "holds": "good",
    "falsified": "bad", "violated": "bad", "refuted": "bad", "empty": "bad",
    "infeasible": "bad", "fails": "bad",
    "certified-with-tolerance": "undecided", "inconclusive": "undecided",
    "undecided": "undecided", "unknown": "undecided", "mixed": "undecided",
}


def tone_of(verdict: str) -> str:
    """The box colour of a verdict word (amber when the word is not known)."""
    return VERDICT_TONES.get(str(verdict).strip().lower(), "undecided")


@dataclass(frozen=True, kw_only=True)
class VerdictBox:
    """The verdict, in a coloured box.

    Attributes
    ----------
    verdict : str
        The verdict word of the result (``certified``, ``violated``, ...).
    label : str
        What the box says in large type (``CERTIFIED``).
    lines : tuple of spans
        The answer in words under the label.
    tone : str
        ``good`` (green), ``bad`` (red) or ``undecided`` (amber); default from ``verdict``.
    """

    verdict: str
    label: str
    lines: tuple[tuple[Span, ...], ...] = ()
    tone: str = ""

    def __post_init__(self) -> None:
        if not self.tone:
            object.__setattr__(self, "tone", tone_of(self.verdict))
        if self.tone not in TONES:
            raise ValueError(f"VerdictBox tone = {self.tone!r}: must be one of {TONES}")

    def to_json(self) -> dict[str, Any]:
        return {"type": "verdict", "verdict": self.verdict, "label": self.label,
                "tone": self.tone, "lines": [[s.to_json() for s in ln] for ln in self.lines]}


@dataclass(frozen=True, kw_only=True)
class PageBreak:
    def to_json(self) -> dict[str, Any]:
        return {"type": "pagebreak"}


Block = Union[Heading, Paragraph, BulletList, Table, MathBlock, CodeBlock, Figure, VerdictBox,
              PageBreak]


@dataclass(frozen=True, kw_only=True)
class Section:
    title: str
    blocks: tuple[Block, ...] = ()

    def to_json(self) -> dict[str, Any]:
        return {"title": self.title, "blocks": [b.to_json() for b in self.blocks]}


@dataclass(frozen=True, kw_only=True)
class TitleBlock:
    """The head of the report: title, subtitle and ``(label, value)`` facts."""

    title: str
    subtitle: str = ""
    facts: tuple[tuple[str, tuple[Span, ...]], ...] = ()

    def to_json(self) -> dict[str, Any]:
        return {"title": self.title, "subtitle": self.subtitle,
                "facts": [[k, [s.to_json() for s in v]] for k, v in self.facts]}


@dataclass(frozen=True, kw_only=True)
class Report:
    """A whole report.

    Attributes
    ----------
    kind : str
        Document kind (``certification``, ``region``, ...).
    head : TitleBlock
        Title block.
    verdict : VerdictBox or None
        Verdict box under the title block.
    sections : tuple of Section
        Body.
    figures : tuple of str
        File names (relative to the report directory) the report embeds, PNG and SVG.
    created : str
        Date of the result (ISO 8601), also the PDF's timestamp.
    """

    kind: str
    head: TitleBlock
    verdict: VerdictBox | None = None
    sections: tuple[Section, ...] = ()
    figures: tuple[str, ...] = ()
    created: str = ""

    def to_json(self) -> dict[str, Any]:
        return {"kind": self.kind, "head": self.head.to_json(),
                "verdict": None if self.verdict is None else self.verdict.to_json(),
                "sections": [s.to_json() for s in self.sections], "created": self.created,
                "created_text": self.created.replace("T", " ").replace("+00:00", " UTC")}

    def iter_blocks(self) -> Iterable[Block]:
        for s in self.sections:
            yield from s.blocks


# Small constructors used by the builders (keep them out of __all__: they are helpers).
def para(*content: Inline) -> Paragraph:
    return Paragraph(content=spans(list(content)))


def bullets(items: Iterable[Inline]) -> BulletList:
    return BulletList(items=tuple(spans(it) for it in items))


def table(header: Sequence[str], rows: Iterable[Sequence[Inline]], **kw: Any) -> Table:
    return Table(header=tuple(header), rows=tuple(tuple(spans(c) for c in r) for r in rows), **kw)


@dataclass
class SectionBuilder:
    """Mutable helper to collect blocks of one section."""

    title: str
    blocks: list[Block] = field(default_factory=list)

    def add(self, *blocks: Block) -> "SectionBuilder":
        self.blocks.extend(blocks)
        return self

    def build(self) -> Section:
        return Section(title=self.title, blocks=tuple(self.blocks))
