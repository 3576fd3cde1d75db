"""Reports of ``cbfcert envelope`` and ``cbfcert repair`` result documents.

The documents are the JSON those commands write (``envelope.json``, ``repair.json``):
the header every result document shares (``schema``, ``kind``, ``created_utc``,
``command``, ``tool``, ``config``) and the result fields of ``--json``. This module builds
the :class:`~reports.model.Report` from the document alone (no import of ``verify``) and
draws the figure: along one axis, the evaluated values coloured by verdict with the
bracket marked; over two axes, the evaluated points and the certified staircase (for the
``(h_st, kappa)`` set of the paper's remark after ``eq:safecontroller``: the least
certified ``h_st`` for each ``kappa``).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from fractions import Fraction
from pathlib import Path
from typing import Any

from . import model as M
from ._symbols import num
from .model import bold, code

__all__ = ["envelope_model", "repair_model", "envelope_figure", "render_envelope_report"]

_COLOURS = {"certified": "#1a7f37", "certified-with-tolerance": "#5a8f00", "falsified": "#b42318",
            "inconclusive": "#c9a227"}


def _f(x: Any) -> float:
    return float(Fraction(str(x)))


def _verdict_of(exit_code: int) -> tuple[str, str]:
    return {0: ("certified", "CERTIFIED VALUE FOUND"), 1: ("falsified", "NONE ON THE RANGE (PROVEN)")}.get(
        int(exit_code), ("inconclusive", "UNDECIDED"))


def _head(doc: Mapping[str, Any], title: str, kind: str) -> M.TitleBlock:
    cfg = doc.get("config") or {}
    facts: list[tuple[str, tuple[M.Span, ...]]] = [("Kind", M.spans(code(kind)))]
    if cfg.get("name"):
        facts.append(("Configuration", M.spans([code(str(cfg["name"]))]
                                               + ([f" ({cfg['path']})"] if cfg.get("path") else []))))
    created = str(doc.get("created_utc") or "")
    facts.append(("Date", M.spans(created.replace("T", " ").replace("+00:00", " UTC") or "unknown")))
    if cfg.get("sha256"):
        facts.append(("Configuration SHA-256", M.spans(code(cfg["sha256"]))))
    if doc.get("seconds") is not None:
        facts.append(("Time", M.spans(f"{float(doc['seconds']):.1f} s")))
    return M.TitleBlock(title=title, subtitle=f"cbfcert {kind} result", facts=tuple(facts))


def _end_text(end: Mapping[str, Any] | None, keys: Sequence[str], *, certified: bool) -> list:
    if end is None:
        return ["none"]
    vals = ", ".join(f"{k} = {num(end[k])}" for k in keys if k in end)
    if certified:
        return [vals, " (certificate ", code(str(end.get("certificate"))), ")"]
    cx = end.get("counterexample") or {}
    return [vals, " (counterexample h = ", num(cx.get("h")), " m, v = ", num(cx.get("v")), " m/s, v1 = ",
            num(cx.get("v1")), " m/s, a1 = ", num(cx.get("a1")), " m/s², exact margin ", num(cx.get("margin")),
            " < 0)"]


def _tail(doc: Mapping[str, Any]) -> list[M.Section]:
    out = []
    cfg = doc.get("config") or {}
    if cfg.get("text"):
        out.append(M.Section(title="Configuration", blocks=(M.CodeBlock(text=str(cfg["text"]), lang="toml",
                                                                          small=True),)))
    repro: list[M.Block] = []
    if doc.get("command"):
        repro.append(M.para("Command: ", code(str(doc["command"]))))
    tool = doc.get("tool") or {}
    if tool:
        repro.append(M.table(["component", "version"], [[k, code(str(v))] for k, v in tool.items()],
                             widths=(0.4, 0.6), small=True))
    if doc.get("log"):
        repro.append(M.para("Evaluated points (resumable log): ", code(str(doc["log"]))))
    if repro:
        out.append(M.Section(title="Reproducibility", blocks=tuple(repro)))
    return out


def envelope_figure(doc: Mapping[str, Any], stem: Path) -> tuple[Path, Path] | None:
    """Draw the envelope figure to ``stem.png`` and ``stem.svg``; ``None`` if nothing to draw."""
    from matplotlib.figure import Figure

    from .figures import save_png_svg

    keys = list(doc["axes"])
    if len(keys) == 1:
        pts = doc.get("points") or []
        if not pts:
            return None
        fig = Figure(figsize=(6.4, 2.2))
        ax = fig.add_subplot(1, 1, 1)
        for verdict, colour in _COLOURS.items():
            xs = [_f(p[keys[0]]) for p in pts if p["verdict"] == verdict]
            if xs:
                ax.scatter(xs, [0] * len(xs), c=colour, s=28, label=verdict, zorder=3)
        for it in doc.get("certified_intervals") or []:
            ax.plot([_f(it["lo"]), _f(it["hi"])], [0, 0], color=_COLOURS["certified"],
                    lw=4 if it.get("proven_between") else 1, alpha=0.5, zorder=2)
        for name in ("certified", "falsified"):
            end = doc.get(name)
            if end:
                ax.axvline(_f(end[keys[0]]), color=_COLOURS[name], lw=1, ls="--")
        ax.set_yticks([])
        ax.set_xlabel(keys[0])
        ax.set_title(f"{(doc.get('config') or {}).get('name', '')}: verdict along {keys[0]}", fontsize=9)
        ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.45), ncol=4, frameon=False)
        fig.subplots_adjust(bottom=0.45)
    else:
        rows = doc.get("rows") or []
        if not rows:
            return None
        fig = Figure(figsize=(6.0, 4.2))
        ax = fig.add_subplot(1, 1, 1)
        for row in rows:
            y = _f(row[keys[1]])
            for p in row.get("points") or []:
                ax.scatter([_f(p[keys[0]])], [y], c=_COLOURS.get(p["verdict"], "#888888"), s=10, zorder=2)
        stair = [(_f(r["certified"][keys[0]]), _f(r[keys[1]])) for r in rows if r.get("certified")]
        if stair:
            proven = bool(doc.get("staircase_certified"))  # a line only where the polygon is proven
            # markers only: the certified set is the union of the vertices' quadrants (proven) or
            # the evaluated points alone, never the polygon a connecting line would suggest
            ax.plot([p[0] for p in stair], [p[1] for p in stair], color=_COLOURS["certified"],
                    lw=0, marker="o", zorder=3,
                    label="certified staircase vertices" if proven else "certified end of each row")
        fals = [(_f(r["falsified"][keys[0]]), _f(r[keys[1]])) for r in rows if r.get("falsified")]
        if fals:
            ax.scatter([p[0] for p in fals], [p[1] for p in fals], c=_COLOURS["falsified"], marker="x", s=30,
                       zorder=3, label="falsified end of each row")
        ax.set_xlabel(keys[0])
        ax.set_ylabel(keys[1])
        ax.legend(fontsize=7)
        ax.set_title(f"{(doc.get('config') or {}).get('name', '')}: certified boundary in ({keys[0]}, {keys[1]})",
                     fontsize=9)
    return save_png_svg(fig, Path(stem))


def envelope_model(doc: Mapping[str, Any], *, figure: tuple[str, str | None] | None = None) -> M.Report:
    """The :class:`~reports.model.Report` of an ``envelope`` document."""
    keys = list(doc["axes"])
    cfg = doc.get("config") or {}
    head = _head(doc, f"Certified envelope of {cfg.get('name', '')} along {', '.join(keys)}", "envelope")
    verdict, label = _verdict_of(doc.get("exit_code", 3))
    lines = [M.spans(["certified: "] + _end_text(doc.get("certified"), keys, certified=True)),
             M.spans(["falsified: "] + _end_text(doc.get("falsified"), keys, certified=False))]
    if doc.get("relative_width") is not None:
        lines.append(M.spans(f"relative width of the bracket: {num(doc['relative_width'])} "
                             f"(requested {num(doc.get('requested_relative_width'))})"))
    box = M.VerdictBox(verdict=verdict, label=label, lines=tuple(lines))
    secs: list[M.Section] = []
    structure = doc.get("structure")
    words = {
        "monotone": "The verdict is proven monotone along this axis, so the bracket is the envelope: "
                    "every value on the certified side of the certified end is certified, every value on "
                    "the falsified side of the falsified end is falsified.",
        "interval": "The certified values along this axis are proven to form an interval, so between two "
                    "certified values every value is certified, and no value beyond a falsified neighbour "
                    "of a certified value is certified.",
        "unknown": "The verdict is not known to be monotone along this axis: only the evaluated values are "
                   "claimed (each certified one with its certificate, each falsified one with its exact "
                   "counterexample); the certified intervals below are runs of certified samples.",
    }
    blocks: list[M.Block] = [M.para(bold(f"{keys[0]}: {structure}. "), str(doc.get("why", ""))),
                             M.para(words.get(str(structure), ""))]
    blocks.append(M.para(f"Search direction: {doc.get('direction')} ("
                         + ("the least certified value" if doc.get("direction") == "down" else
                            "the largest certified value") + "); range "
                         + "; ".join(f"{k} in [{num(a)}, {num(b)}]" for k, (a, b) in (doc.get("range") or {}).items())
                         + ". Inconclusive engine answers are undecided: never counted as certified or falsified."))
    secs.append(M.Section(title="What is proven along the axis", blocks=tuple(blocks)))
    if len(keys) == 2:
        rows = doc.get("rows") or []
        tab = M.table([keys[1], f"certified {keys[0]}", f"falsified {keys[0]}", "relative width", "status"],
                      [[num(r[keys[1]]), num(r["certified"][keys[0]]) if r.get("certified") else "none",
                        num(r["falsified"][keys[0]]) if r.get("falsified") else "none",
                        num(r["relative_width"]) if r.get("relative_width") is not None else "-", r["status"]]
                       for r in rows], align="rrrrl", small=True,
                      caption=f"For each {keys[1]}: the extreme certified {keys[0]} in the search direction and "
                              "the falsified value next to it.")
        b2 = [tab]
        if doc.get("staircase_certified"):
            b2.append(M.para("Both axes are proven monotone: the staircase through the certified row ends is a "
                             "certified polygon (each certified vertex certifies its whole quadrant toward the "
                             "smaller domain)."))
        b2.append(M.table(["row", "certificate of the certified end"],
                          [[num(r[keys[1]]), code(str(r["certified"]["certificate"]))]
                           for r in rows if r.get("certified")], small=True))
        secs.append(M.Section(title=f"Boundary for each {keys[1]}", blocks=tuple(b2)))
    else:
        ints = doc.get("certified_intervals") or []
        b1: list[M.Block] = []
        if ints:
            b1.append(M.bullets([f"[{num(i['lo'])}, {num(i['hi'])}]: "
                                 + ("every value in between certified (proven)" if i.get("proven_between") else
                                    "certified at the evaluated values only")
                                 for i in ints]))
        else:
            b1.append(M.para("No certified value was found."))
        pts = doc.get("points") or []
        if pts:
            b1.append(M.table([keys[0], "verdict"], [[num(p[keys[0]]), p["verdict"]] for p in pts],
                              align="rl", small=True, caption="Every evaluated value."))
        secs.append(M.Section(title="Certified intervals found", blocks=tuple(b1)))
    rc = doc.get("recheck") or {}
    notes = list(doc.get("notes") or [])
    chk = [f"{k} end: {'passed' if v.get('ok') else 'FAILED'}: {v.get('message')}" for k, v in rc.items()]
    if chk or notes:
        secs.append(M.Section(title="Re-checks and notes", blocks=tuple(
            [M.bullets(chk)] if chk else []) + tuple([M.bullets(notes)] if notes else [])))
    figs: tuple[str, ...] = ()
    if figure is not None:
        png, svg = figure
        secs.append(M.Section(title="Figure", blocks=(M.Figure(png=png, svg=svg, caption=(
            f"Evaluated values along {keys[0]} (green certified, red falsified, yellow inconclusive)"
            if len(keys) == 1 else f"Certified boundary in ({keys[0]}, {keys[1]})")),)))
        figs = tuple(x for x in (png, svg) if x)
    secs.extend(_tail(doc))
    return M.Report(kind="envelope", head=head, verdict=box, sections=tuple(secs), figures=figs,
                    created=str(doc.get("created_utc") or ""))


def repair_model(doc: Mapping[str, Any]) -> M.Report:
    """The :class:`~reports.model.Report` of a ``repair`` document."""
    cfg = doc.get("config") or {}
    head = _head(doc, f"Minimal repair of {cfg.get('name', '')}", "repair")
    code_ = int(doc.get("exit_code", 3))
    verdict, _ = _verdict_of(code_)
    label = {0: "CERTIFIED REPAIR FOUND", 1: "NONE EXISTS ALONG THESE PARAMETERS (PROVEN)"}.get(
        code_, "UNDECIDED: NONE FOUND")
    params = doc.get("parameters") or {}
    orig = doc.get("original") or {}
    lines = []
    if doc.get("found"):
        lines.append(M.spans(["nearest certified parameters found: "
                              + ", ".join(f"{k} = {num(v)}" for k, v in params.items())]))
        lines.append(M.spans([f"distance {num(doc.get('distance'))} in the norm below; certificate ",
                              code(str(doc.get("certificate")))]))
    if doc.get("reason"):
        lines.append(M.spans(str(doc["reason"])))
    box = M.VerdictBox(verdict=verdict, label=label, lines=tuple(lines))
    secs = [M.Section(title="The norm", blocks=(M.para(str(doc.get("norm", ""))),))]
    rows = [[code(k), num(orig.get(k)), num(params.get(k)) if k in params else "-"] for k in doc.get("vary", [])]
    secs.append(M.Section(title="Parameters", blocks=(
        M.table(["parameter", "given", "repaired"], rows, align="lrr", small=True),
        M.para("Nearest: " + {"proven": "proven (within the distance bracket stated above)",
                              "found by search": "found by search, not proven nearest"}.get(
                                  str(doc.get("nearest")), "none found")))))
    cands = doc.get("candidates") or []
    if cands:
        secs.append(M.Section(title=f"Candidates evaluated ({len(cands)})", blocks=(
            M.table(["distance", "parameters", "verdict"],
                    [[num(c["distance"]), ", ".join(f"{k} = {v}" for k, v in c["parameters"].items()), c["verdict"]]
                     for c in cands[:200]], align="rll", small=True),)))
    notes = list(doc.get("notes") or [])
    if notes:
        secs.append(M.Section(title="Notes", blocks=(M.bullets(notes),)))
    secs.extend(_tail(doc))
    return M.Report(kind="repair", head=head, verdict=box, sections=tuple(secs),
                    created=str(doc.get("created_utc") or ""))


def render_envelope_report(doc: Mapping[str, Any], out_dir: Path, *, pdf: bool = False) -> dict[str, Path]:
    """Write ``report.md`` (and ``report.pdf``) of an envelope or repair document into ``out_dir``.

    Returns
    -------
    dict of str to Path
        ``{"md": ..., "pdf": ..., "figure": ...}`` of the files written.
    """
    from .markdown import markdown_from_model

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    written: dict[str, Path] = {}
    if doc["kind"] == "envelope":
        figs = envelope_figure(doc, out_dir / "envelope")
        fig = None if figs is None else (figs[0].name, figs[1].name)
        report = envelope_model(doc, figure=fig)
        if figs is not None:
            written["figure"] = figs[0]
    elif doc["kind"] == "repair":
        report = repair_model(doc)
    else:
        raise ValueError(f"kind = {doc['kind']!r}: not an envelope or repair document")
    (out_dir / "report.md").write_text(markdown_from_model(report), encoding="utf-8")
    written["md"] = out_dir / "report.md"
    if pdf:
        from .pdf import pdf_from_model

        written["pdf"] = pdf_from_model(report, out_dir, name="report.pdf")
    return written
