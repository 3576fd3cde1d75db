"""A generic report for result documents of kinds ``region``, ``sweep``, ``stress``,
``experiment`` (and any later kind): whatever fields they have, shown faithfully.

Title block (title or name, kind, date, tool version, configuration SHA-256, digest),
a verdict box when the document has a ``verdict`` (with its ``summary``), a table of the
top-level scalar fields, one table per object of scalars, one table per list of records,
the figures the document lists under ``figures`` (PNG paths, copied next to the report and
embedded in the PDF), the embedded configuration, and how it was made. Feature-specific
renderers can replace this one later, keyed by ``kind``.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from typing import Any

from . import model as M
from ._symbols import num
from .model import code

__all__ = ["generic_model", "MAX_ROWS"]

#: Rows shown per list table (the rest is counted, not shown).
MAX_ROWS = 200
_MAX_COLS = 9
_HEAD_KEYS = {"title", "name", "kind", "verdict", "summary", "digest", "created_utc", "tool",
              "config", "command", "figures", "schema", "schema_version"}


def _scalar(x: Any) -> bool:
    return x is None or isinstance(x, (str, int, float, bool))


def _fmt(x: Any) -> str:
    if x is None:
        return "null"
    if isinstance(x, bool):
        return "true" if x else "false"
    if isinstance(x, float):
        return f"{x:.6g}"
    if isinstance(x, str):
        return num(x) if x else '""'
    return num(x)


def _cell(x: Any) -> M.Inline:
    if _scalar(x):
        return _fmt(x)
    if isinstance(x, Sequence) and all(_scalar(e) for e in x) and len(x) <= 12:
        return "[" + ", ".join(_fmt(e) for e in x) + "]"
    text = json.dumps(x, ensure_ascii=False)
    return code(text if len(text) <= 160 else text[:157] + "...")


def _flatten(d: Mapping[str, Any], prefix: str = "", depth: int = 0) -> list[tuple[str, Any]]:
    out: list[tuple[str, Any]] = []
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, Mapping) and depth < 2:
            out.extend(_flatten(v, key + ".", depth + 1))
        else:
            out.append((key, v))
    return out


def _flat_record(it: Mapping[str, Any]) -> dict[str, Any]:
    """One level of nested objects of scalars becomes dotted columns (``gains.alpha``)."""
    out: dict[str, Any] = {}
    for k, v in it.items():
        if isinstance(v, Mapping) and v and all(_scalar(x) for x in v.values()):
            out.update({f"{k}.{k2}": x for k2, x in v.items()})
        else:
            out[k] = v
    return out


def _records_table(name: str, items: Sequence[Mapping[str, Any]]) -> list[M.Block]:
    items = [_flat_record(it) for it in items]
    cols: list[str] = []
    for it in items:
        for k, v in it.items():
            if k not in cols and (_scalar(v) or (isinstance(v, Sequence) and not isinstance(v, str)
                                                 and all(_scalar(e) for e in v) and len(v) <= 4)):
                cols.append(k)
    cols = cols[:_MAX_COLS]
    if not cols:
        return [M.para(f"{len(items)} records (no scalar fields to tabulate).")]
    rows = [[_cell(it.get(c)) for c in cols] for it in items[:MAX_ROWS]]
    blocks: list[M.Block] = [M.table(cols, rows, small=True,
                                     widths=tuple(1.0 / len(cols) for _ in cols))]
    if len(items) > MAX_ROWS:
        blocks.append(M.para(f"({len(items) - MAX_ROWS} further rows of {name} not shown; "
                             "see the result file.)"))
    return blocks


def generic_model(doc: Mapping[str, Any], *,
                  figures: Sequence[tuple[str, str | None, str]] = (),
                  render_versions: Mapping[str, str] | None = None) -> M.Report:
    """The :class:`~reports.model.Report` of a non-certification result document.

    Parameters
    ----------
    doc : mapping
        A validated result document (``kind`` other than ``certification``).
    figures : sequence of (png, svg or None, caption)
        The document's figures, already copied next to the report (file names).
    render_versions : mapping, optional
        Versions of the rendering tools.
    """
    kind = str(doc["kind"])
    cfg = doc.get("config") if isinstance(doc.get("config"), Mapping) else {}
    name = doc.get("name") or cfg.get("name") or ""
    title = doc.get("title") or (f"{kind.capitalize()} report" + (f": {name}" if name else ""))
    facts: list[tuple[str, tuple[M.Span, ...]]] = [("Kind", M.spans(code(kind)))]
    if name:
        facts.append(("Configuration", M.spans([code(str(name))]
                                               + ([f" ({cfg['path']})"] if cfg.get("path") else []))))
    created = str(doc.get("created_utc") or "")
    facts.append(("Date", M.spans(created.replace("T", " ").replace("+00:00", " UTC") or "unknown")))
    tool = doc.get("tool") if isinstance(doc.get("tool"), Mapping) else {}
    if tool:
        facts.append(("Tool", M.spans(f"cbfcert {tool.get('cbfcert', '?')}"
                                      + (f" (Python {tool['python']})" if tool.get("python") else ""))))
    if cfg.get("sha256"):
        facts.append(("Configuration SHA-256", M.spans(code(cfg["sha256"]))))
    if doc.get("digest"):
        facts.append(("Digest", M.spans(code(str(doc["digest"])))))
    head = M.TitleBlock(title=str(title), subtitle=f"cbfcert {kind} result", facts=tuple(facts))
    verdict = None
    summary = doc.get("summary")
    if isinstance(doc.get("verdict"), str):
        lines = (M.spans(summary),) if isinstance(summary, str) and summary else ()
        verdict = M.VerdictBox(verdict=doc["verdict"], label=doc["verdict"].upper(), lines=lines)
    sections: list[M.Section] = []
    if isinstance(summary, str) and summary and verdict is None:
        sections.append(M.Section(title="Summary", blocks=(M.para(summary),)))
    scal = [(k, v) for k, v in doc.items() if k not in _HEAD_KEYS and _scalar(v)]
    long_text = [(k, v) for k, v in scal if isinstance(v, str) and ("\n" in v or len(v) > 200)]
    scal = [(k, v) for k, v in scal if (k, v) not in long_text]
    if scal:
        sections.append(M.Section(title="Results", blocks=(
            M.table(["field", "value"], [[code(k), _cell(v)] for k, v in scal],
                    widths=(0.35, 0.65), small=True),)))
    for k, v in doc.items():
        if k in _HEAD_KEYS:
            continue
        if isinstance(v, Mapping):
            flat = _flatten(v)
            if not flat:
                continue
            blocks: list[M.Block] = [M.table(["field", "value"], [[code(a), _cell(b)] for a, b in
                                                                 flat[:MAX_ROWS]],
                                             widths=(0.35, 0.65), small=True)]
            if len(flat) > MAX_ROWS:
                blocks.append(M.para(f"({len(flat) - MAX_ROWS} further fields not shown.)"))
            sections.append(M.Section(title=k, blocks=tuple(blocks)))
        elif isinstance(v, list) and v:
            if all(isinstance(e, Mapping) for e in v):
                sections.append(M.Section(title=f"{k} ({len(v)})", blocks=tuple(_records_table(k, v))))
            elif all(_scalar(e) for e in v):
                shown = ", ".join(_fmt(e) for e in v[:MAX_ROWS])
                more = f" … ({len(v) - MAX_ROWS} more)" if len(v) > MAX_ROWS else ""
                sections.append(M.Section(title=k, blocks=(M.para(shown + more),)))
            else:
                sections.append(M.Section(title=k, blocks=(M.CodeBlock(
                    text=json.dumps(v, indent=1, ensure_ascii=False)[:20000], lang="json",
                    small=True),)))
    for k, v in long_text:
        sections.append(M.Section(title=k, blocks=(M.CodeBlock(text=v, small=True),)))
    if figures:
        sections.append(M.Section(title="Figures", blocks=tuple(
            M.Figure(png=png, svg=svg, caption=cap) for png, svg, cap in figures)))
    if cfg.get("text"):
        sections.append(M.Section(title="Configuration", blocks=(
            M.CodeBlock(text=str(cfg["text"]), lang="toml", small=True),)))
    repro: list[M.Block] = []
    if doc.get("command"):
        repro.append(M.para("Command: ", code(str(doc["command"]))))
    vers = [[k, code(str(v))] for k, v in tool.items()]
    vers += [[f"{k} (report)", code(v)] for k, v in (render_versions or {}).items()]
    if vers:
        repro.append(M.table(["component", "version"], vers, widths=(0.4, 0.6), small=True))
    if repro:
        sections.append(M.Section(title="Reproducibility", blocks=tuple(repro)))
    figs = tuple(n for png, svg, _ in figures for n in (png, svg) if n)
    return M.Report(kind=kind, head=head, verdict=verdict, sections=tuple(sections), figures=figs,
                    created=created)
