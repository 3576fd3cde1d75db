"""The report of a gain-region certificate (``cbfcert region``, ``region.json``).

Question: *which CCC gains keep the CBF condition on the whole safe set?* Page 1 answers
it: the verdict (non-empty / empty / undecided), the certified polygon's size and
tightness, and whether the configuration's own gains lie in it (an exact point-in-polygon
test on the exact vertices). Then the figure in the chart's axes (beta on x, alpha on
y, as ``cbfcert chart``), the certified vertices, the exact cuts of the outer bound in
words and decimals, the falsified gains, the claim, and the appendix.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from fractions import Fraction
from pathlib import Path
from typing import Any

from .. import model as M
from ..model import bold
from . import _common as C
from ._plot import print_figure, save, style

__all__ = ["region_model", "region_axes", "point_in_polygon", "draw_region"]

_LABELS = {"non-empty": "NON-EMPTY REGION CERTIFIED", "empty": "NO GAIN WORKS (EMPTY)",
           "undecided": "UNDECIDED"}


def region_axes(axes: Sequence[str]) -> tuple[str, str]:
    """Plot axes ``(x, y)``: beta on x and alpha on y when both are axes (the chart's
    convention), otherwise the document's order."""
    a = list(axes)
    if set(a) == {"alpha", "beta"}:
        return "beta", "alpha"
    return a[0], a[1]


def point_in_polygon(p: tuple[Fraction, Fraction], poly: Sequence[tuple[Fraction, Fraction]]) -> bool:
    """Exact test: ``p`` in the closed convex polygon ``poly`` (any orientation)."""
    n = len(poly)
    if n == 0:
        return False
    if n == 1:
        return p == poly[0]
    sign = 0
    for i in range(n):
        (x0, y0), (x1, y1) = poly[i], poly[(i + 1) % n]
        cross = (x1 - x0) * (p[1] - y0) - (y1 - y0) * (p[0] - x0)
        if cross != 0:
            s = 1 if cross > 0 else -1
            if sign and s != sign:
                return False
            sign = s
    if n == 2 or sign == 0:  # a segment (or degenerate): p must lie between the ends
        xs = sorted(q[0] for q in poly)
        ys = sorted(q[1] for q in poly)
        return xs[0] <= p[0] <= xs[-1] and ys[0] <= p[1] <= ys[-1]
    return True


def _pts(items: Sequence[Mapping[str, Any]], x: str, y: str) -> list[tuple[Fraction, Fraction]]:
    return [(Fraction(d[x]), Fraction(d[y])) for d in items]


def configured_gains(doc: Mapping[str, Any]) -> dict[str, Fraction]:
    """The gains of the embedded configuration (``[ccc]`` and ``[cbf]``), exact from the text."""
    vals = C.config_values(doc)
    out: dict[str, Fraction] = {}
    for sec, keys in (("ccc", ("alpha", "beta", "alpha_cc")), ("cbf", ("gamma",))):
        tab = vals.get(sec) or {}
        for k in keys:
            if k in tab and isinstance(tab[k], (int, float, str)) and not isinstance(tab[k], bool):
                try:
                    out[k] = Fraction(str(tab[k]))
                except (ValueError, ZeroDivisionError):
                    pass
    return out


def draw_region(doc: Mapping[str, Any], stem: Path, *, point: tuple[float, float] | None = None,
                width: float = 0.78) -> tuple[Path, Path]:
    """The region in the chart's axes: certified polygon, outer bound, falsified gains,
    configured gains."""
    from matplotlib.patches import Polygon

    x, y = region_axes(doc["axes"])
    with style():
        fig, (ax,) = print_figure(width, 0.72)
        inner = [(float(a), float(b)) for a, b in _pts(doc["inner"]["vertices"], x, y)]
        outer = [(float(a), float(b)) for a, b in _pts(doc["outer"]["vertices"], x, y)]
        if len(outer) >= 3:
            ax.add_patch(Polygon(outer, closed=True, fill=False, edgecolor="#54278f", ls="--",
                                 lw=1.3, label="outer bound (exact cuts)", zorder=3))
        if len(inner) >= 3:
            ax.add_patch(Polygon(inner, closed=True, facecolor="#fd8d3c", alpha=0.5,
                                 edgecolor="#a63603", lw=1.3, label="certified safe gains", zorder=2))
        if inner:
            ax.plot([p[0] for p in inner], [p[1] for p in inner], "o", color="#a63603", ms=4,
                    label=f"certified vertices ({len(inner)})", zorder=4)
        fals = [(float(a), float(b)) for a, b in _pts(doc.get("falsified_gains") or [], x, y)]
        if fals:
            ax.plot([p[0] for p in fals], [p[1] for p in fals], "x", color="#b42318", ms=5,
                    label=f"falsified gains ({len(fals)})", zorder=4)
        if point is not None:
            ax.plot([point[0]], [point[1]], "*", color="black", ms=12, zorder=6,
                    label=f"configured gains ({C.symbol_text(x)} = {point[0]:g}, "
                          f"{C.symbol_text(y)} = {point[1]:g})")
        if len(inner) < 3:  # an empty axes needs words, not silence
            ax.text(0.5, 0.5, "no certified region\n(status: " + str(doc.get("status")) + ")",
                    transform=ax.transAxes, ha="center", va="center", color="0.35")
        (x0, x1), (y0, y1) = ([float(Fraction(t)) for t in doc["box"][a]] for a in (x, y))
        ax.set_xlim(x0, x1)
        ax.set_ylim(y0, y1)
        ax.set_xlabel(f"{C.with_unit(x)}  ({x})")
        ax.set_ylabel(f"{C.with_unit(y)}  ({y})")
        ax.grid(True, lw=0.4, alpha=0.5)
        if ax.get_legend_handles_labels()[0]:
            # the legend goes beside the axes, never over the polygon
            fig.legend(loc="outside lower center", ncols=2, frameon=False)
        return save(fig, stem)


def region_model(doc: Mapping[str, Any], ctx: C.Context) -> M.Report:
    """The :class:`~reports.model.Report` of a ``region.json`` document."""
    axes = list(doc["axes"])
    x, y = region_axes(axes)
    cfg = doc.get("config") or {}
    status = str(doc.get("status") or doc.get("verdict"))
    inner = doc["inner"]
    outer = doc["outer"]
    gains = configured_gains(doc)
    point = (gains[x], gains[y]) if x in gains and y in gains else None
    poly = _pts(inner["vertices"], x, y)
    inside = point_in_polygon(point, poly) if point is not None and status == "non-empty" else None
    in_outer = point_in_polygon(point, _pts(outer["vertices"], x, y)) if point is not None else None
    lines: list[M.Inline] = []
    if status == "non-empty":
        lines.append(
            f"{len(inner['vertices'])} gain pairs ({C.symbol_text(x)}, {C.symbol_text(y)}) certified "
            f"exactly; by convexity every gain pair in their polygon keeps the CBF condition on "
            f"C ∩ D. Certified area {C.dec(inner.get('area'))} (1/s)², outer bound "
            f"{C.dec(outer.get('area'))} (1/s)²: tightness {100 * float(doc['tightness']):.2f} %.")
    elif status == "empty":
        lines.append("No gain pair of the box keeps the CBF condition: "
                     + str(doc.get("empty_reason") or "the outer bound is empty."))
    else:
        lines.append("No gain pair was certified within the budget and none was proven "
                     "impossible: neither a safe region nor its absence is established.")
    if point is not None:
        where = (f"The configured gains {C.symbol_text(x)} = {C.dec_exact(point[0])}, "
                 f"{C.symbol_text(y)} = {C.dec_exact(point[1])} ")
        if inside:
            where += "lie inside the certified polygon (exact point-in-polygon test)."
        elif in_outer is False:
            where += "lie outside the outer bound: some state violates the CBF condition for them."
        else:
            where += ("are not in the certified polygon; between it and the outer bound their "
                      "safety is undecided here (certify them directly with cbfcert certify).")
        lines.append(where)
    fixed = doc.get("fixed") or {}
    if fixed:
        lines.append("Other gains held at " + ", ".join(
            f"{C.symbol_text(k)} = {C.dec_exact(v)}" for k, v in fixed.items()) + ".")
    verdict = M.VerdictBox(verdict=status, label=_LABELS.get(status, status.upper()),
                           lines=tuple(M.spans(ln) for ln in lines))
    head = C.title_block(
        doc, ctx, title=f"Certified gain region: {cfg.get('name', '')}",
        question=(f"Which gains ({C.symbol_text(x)}, {C.symbol_text(y)}) of the CCC keep the CBF "
                  "condition on the whole safe set C ∩ D? (cbfcert region)"))
    sections: list[M.Section | None] = []
    # figure and the region
    s = M.SectionBuilder("The certified region")
    fig = C.draw_figure(
        ctx, "region", lambda p: draw_region(doc, p, point=None if point is None else
                                             (float(point[0]), float(point[1]))),
        caption=(f"Gains in the chart's axes ({C.symbol_text(x)} on x, {C.symbol_text(y)} on y, "
                 "as cbfcert chart). Filled: the certified polygon (convex hull of the "
                 "exactly certified vertices). Dashed: the outer bound; every safe gain pair of "
                 "the box lies inside it. Crosses: gain pairs with an exact counterexample. "
                 "Star: the configuration's gains."), width=0.78)
    if fig is not None:
        s.add(fig)
    box = doc["box"]
    s.add(M.para(f"Search box: {C.symbol_text(x)} ∈ [{C.dec(box[x][0])}, {C.dec(box[x][1])}] "
                 f"{C.unit_of(x)}, {C.symbol_text(y)} ∈ [{C.dec(box[y][0])}, {C.dec(box[y][1])}] "
                 f"{C.unit_of(y)}."))
    if inner["vertices"]:
        rows = []
        by_gain = {tuple(str(v["gains"][a]) for a in (x, y)): v for v in doc.get("vertices") or []}
        for i, vx in enumerate(inner["vertices"], 1):
            meta = by_gain.get((str(vx[x]), str(vx[y])), {})
            rows.append([str(i), C.dec_exact(vx[x]), C.dec_exact(vx[y]),
                         str(meta.get("method") or "-"),
                         f"{float(meta['seconds']):.2f}" if meta.get("seconds") is not None else "-"])
        s.add(M.Heading(text="Certified vertices", level=2))
        s.add(M.para("Each vertex carries its own certificate inside region.json (re-checked by "
                     "cbfcert verify-certificate)."))
        s.add(M.table(["#", f"{C.with_unit(x)}", f"{C.with_unit(y)}", "method", "time [s]"], rows,
                      align="rllll", widths=(0.06, 0.32, 0.32, 0.15, 0.15), small=True))
    sections.append(s.build())
    # outer bound
    cuts = doc.get("cuts") or []
    if cuts:
        s = M.SectionBuilder("Outer bound: exact cuts")
        s.add(M.para(f"{len(cuts)} half-planes, each implied by one admissible state x = "
                     "(h, v, v1, a1): for the gains beyond the cut the CBF margin at x is negative."))
        rows = []
        for i, c in enumerate(cuts, 1):
            rows.append([str(i), _inequality(c, axes), _state_words(c.get("state") or {}),
                         _witness_words(c.get("witness"), axes),
                         str(c.get("kind") or "-").replace("-", " ")])
        s.add(M.table(["#", "cut (gains must satisfy)", "state x", "witness beyond the cut", "kind"],
                      rows, align="rllll", widths=(0.04, 0.30, 0.28, 0.26, 0.12), small=True))
        sections.append(s.build())
    fals = doc.get("falsified_gains") or []
    inc = doc.get("inconclusive_gains") or []
    if fals or inc:
        s = M.SectionBuilder("Gains tried and not certified")
        rows = [[C.dec_exact(g[x]), C.dec_exact(g[y]), "falsified (exact counterexample)"] for g in fals]
        rows += [[C.dec_exact(g[x]), C.dec_exact(g[y]), "inconclusive (budget)"] for g in inc]
        s.add(M.table([C.with_unit(x), C.with_unit(y), "outcome"], rows,
                      widths=(0.32, 0.32, 0.36), small=True))
        sections.append(s.build())
    # claim
    cl = doc.get("claim") or {}
    s = M.SectionBuilder("Claim")
    for k, v in cl.items():
        s.add(M.para(bold(k.replace("_", " ").capitalize() + ". ") if k != "words" else "",
                     str(v) if isinstance(v, str) else str(v)))
    st = doc.get("stats") or {}
    if st:
        s.add(M.Heading(text="How it was computed", level=2))
        s.add(M.bullets([
            f"{st.get('engine_calls', '?')} engine calls ({C.dec(st.get('engine_seconds', 0))} s): "
            f"{st.get('certified', 0)} certified, {st.get('falsified', 0)} falsified, "
            f"{st.get('inconclusive', 0)} inconclusive gain pairs;",
            f"{st.get('cuts_total', len(cuts))} cuts found ({st.get('cuts_sampled', 0)} from "
            f"{st.get('sampled_states', 0)} sampled states, {st.get('cuts_engine', 0)} from engine "
            f"counterexamples, {st.get('cuts_local', 0)} local), {st.get('lp_solves', 0)} LP solves;",
            f"total {C.dec(doc.get('seconds', 0))} s.",
        ]))
    for n in doc.get("notes") or []:
        s.add(M.para(bold("Note. "), str(n)))
    sections.append(s.build())
    sections.append(C.repro_section(doc, ctx, report_cmd="cbfcert report region.json",
                                    files=[("Re-check", "cbfcert verify-certificate region.json")]))
    sections.append(C.config_section(doc))
    return C.report("region", head, verdict, sections, ctx, str(doc.get("created_utc") or ""))


def _inequality(c: Mapping[str, Any], axes: Sequence[str]) -> str:
    normal = c.get("normal")
    bound = c.get("bound")
    if isinstance(normal, list) and len(normal) == len(axes) and bound is not None:
        terms = []
        for coef, name in zip(normal, axes):
            f = C.frac(coef)
            if f is None or f == 0:
                continue
            sign = "−" if f < 0 else "+"
            mag = abs(f)
            t = C.symbol_text(name) if mag == 1 else f"{C.dec(mag)}·{C.symbol_text(name)}"
            terms.append((sign, t))
        if terms:
            text = ("−" if terms[0][0] == "−" else "") + terms[0][1]
            text += "".join(f" {sg} {t}" for sg, t in terms[1:])
            return f"{text} ≤ {C.dec_exact(bound)}"
    return C.breakable(str(c.get("inequality") or "-"))


def _state_words(st: Mapping[str, Any]) -> str:
    units = {"h": "m", "v": "m/s", "v1": "m/s", "a1": "m/s²"}
    return ", ".join(f"{k} = {C.dec(v)} {units.get(k, '')}".strip() for k, v in st.items()) or "-"


def _witness_words(w: Any, axes: Sequence[str]) -> str:
    if not isinstance(w, Mapping):
        return "-"
    g = w.get("gains") or {}
    parts = [f"{C.symbol_text(a)} = {C.dec(g[a])}" for a in axes if a in g]
    if w.get("margin") is not None:
        parts.append(f"margin {C.dec(w['margin'])} m/s")
    return ", ".join(parts) or "-"
