"""Markdown rendering of the document model, and of certificate documents.

:func:`markdown_from_model` writes any :class:`~reports.model.Report` as GitHub-flavoured
Markdown; :func:`certification_markdown` is the certificate's report without figures
(``cbfcert certify`` writes it next to ``certificate.json``). Rendering uses only the
document (no import of ``verify``), so a report can be made from a file on any machine.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from typing import Any

from . import model as M
from ._validate import validate_document
from .certification import certification_model, explain_counterexample

__all__ = ["certification_markdown", "explain_counterexample", "markdown_from_model"]


_TAG = re.compile(r"<(?=[A-Za-z/!?])")


def _esc(text: str, *, in_table: bool = False) -> str:
    out = text.replace("\\", "\\\\").replace("*", "\\*").replace("`", "\\`")
    out = _TAG.sub("&lt;", out)  # only what could open an HTML tag
    if in_table:
        out = out.replace("|", "\\|").replace("\n", "<br>")
    return out


def _code(text: str, *, in_table: bool = False) -> str:
    text = text.replace("\n", " ")
    if in_table:
        text = text.replace("|", "\\|")
    fence = "``" if "`" in text else "`"
    pad = " " if text.startswith("`") or text.endswith("`") else ""
    return f"{fence}{pad}{text}{pad}{fence}"


def _inline(content: tuple[M.Span, ...], *, in_table: bool = False) -> str:
    out = []
    for s in content:
        if s.style in ("code", "math"):
            out.append(_code(s.text, in_table=in_table))
        elif s.style in ("bold", "italic"):
            mark = "**" if s.style == "bold" else "*"
            core = s.text.strip()
            lead, trail = s.text[:len(s.text) - len(s.text.lstrip())], s.text[len(s.text.rstrip()):]
            out.append(f"{lead}{mark}{_esc(core, in_table=in_table)}{mark}{trail}" if core else s.text)
        else:
            out.append(_esc(s.text, in_table=in_table))
    return "".join(out)


def _fenced(text: str, lang: str = "") -> list[str]:
    fence = "~~~~" if "```" in text else "```"
    return [f"{fence}{lang}", *text.rstrip("\n").split("\n"), fence]


def markdown_from_model(report: M.Report) -> str:
    """The report as Markdown (figures linked by their relative file names)."""
    L: list[str] = [f"# {_esc(report.head.title)}", ""]
    if report.head.subtitle:
        L += [f"*{_esc(report.head.subtitle)}*", ""]
    for label, value in report.head.facts:
        L.append(f"- {_esc(label)}: {_inline(value)}")
    L.append("")
    if report.verdict is not None:
        L.append(f"> **Verdict: {_esc(report.verdict.label)}**")
        for ln in report.verdict.lines:
            L += [">", f"> {_inline(ln)}"]
        L.append("")
    n_fig = 0
    for sec in report.sections:
        L += [f"## {_esc(sec.title)}", ""]
        for b in sec.blocks:
            if isinstance(b, M.Heading):
                L += ["#" * (b.level + 1) + " " + _esc(b.text), ""]
            elif isinstance(b, M.Paragraph):
                L += [_inline(b.content), ""]
            elif isinstance(b, M.BulletList):
                L += [f"- {_inline(it)}" for it in b.items] + [""]
            elif isinstance(b, M.Table):
                L.append("| " + " | ".join(_esc(h, in_table=True) for h in b.header) + " |")
                L.append("|" + "|".join({"r": "---:", "c": ":---:"}.get(a, "---")
                                        for a in b.align) + "|")
                for row in b.rows:
                    L.append("| " + " | ".join(_inline(c, in_table=True) for c in row) + " |")
                L.append("")
                if b.caption:
                    L += [f"*{_esc(b.caption)}*", ""]
            elif isinstance(b, M.MathBlock):
                L += _fenced(b.text, "text") + [""]
            elif isinstance(b, M.CodeBlock):
                L += _fenced(b.text, b.lang) + [""]
            elif isinstance(b, M.Figure):
                n_fig += 1
                L += [f"![Figure {n_fig}]({b.png})", ""]
                L += [f"*Figure {n_fig}: {_esc(b.caption)}*"
                      + (f" ([SVG]({b.svg}))" if b.svg else ""), ""]
            elif isinstance(b, M.VerdictBox):
                L += [f"> **{_esc(b.label)}**", ""]
            elif isinstance(b, M.PageBreak):
                continue
    return "\n".join(L).rstrip("\n") + "\n"


def certification_markdown(doc: Mapping[str, Any]) -> str:
    """A Markdown safety report of a certificate document (no figures).

    Raises
    ------
    controllers.errors.CertificateError
        The document is malformed or its digest does not match.
    """
    validate_document(doc)
    if doc.get("kind") != "certification":
        from controllers.errors import CertificateError

        raise CertificateError(f"kind = {doc.get('kind')!r}: certification_markdown renders "
                               "certificates only; use reports.render_report")
    return markdown_from_model(certification_model(doc))
