"""The report of a parameter sweep (``cbfcert sweep``, ``sweep.jsonl``).

Question: *at which points of the parameter grid does the certificate hold?* Page 1: the
count of certified / falsified / inconclusive points in a verdict box (green when every
point is certified, red when none is, amber when the grid is mixed), and the map: a line
plot for a 1-D sweep, a heat map with units and readable cell labels for a 2-D one.
Then one row per point: the parameter values (decimal, exact), the verdict, and the
counterexample in words.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from fractions import Fraction
from pathlib import Path
from typing import Any

from .. import model as M
from . import _common as C
from ._plot import print_figure, save, style

__all__ = ["sweep_model", "draw_sweep", "MAX_TABLE_ROWS"]

#: Points listed in the table (the rest are counted).
MAX_TABLE_ROWS = 80

_ORDER = ("certified", "certified-with-tolerance", "inconclusive", "falsified")
_WORDS = {"certified": "certified", "certified-with-tolerance": "certified with tolerance",
          "inconclusive": "inconclusive", "falsified": "falsified", "error": "error",
          "non-empty": "non-empty region", "empty": "empty region", "undecided": "undecided"}
_COLORS = {"certified": "#1a9850", "certified-with-tolerance": "#a6d96a", "inconclusive": "#f0b400",
           "falsified": "#d73027", "error": "#777777", "non-empty": "#1a9850", "empty": "#d73027",
           "undecided": "#f0b400"}


def _axes(records: Sequence[Mapping[str, Any]]) -> list[str]:
    names: list[str] = []
    for r in records:
        for k in r["point"]:
            if k not in names:
                names.append(k)
    # axes that take one value only are fixed settings, not axes of the map
    return names


def _outcome(r: Mapping[str, Any]) -> str:
    res = r.get("result")
    if not isinstance(res, Mapping):
        return "error"
    return str(res.get("verdict") or res.get("status") or "error")


def _is_region(records: Sequence[Mapping[str, Any]]) -> bool:
    return any(isinstance(r.get("result"), Mapping) and "inner_area" in r["result"] for r in records)


def _val(x: Any) -> tuple:
    """Sort key of a grid value: numbers in order, then words (a CCC variant, ``inf``)."""
    try:
        return (0, Fraction(str(x)), "")
    except (ValueError, ZeroDivisionError):
        return (1, Fraction(0), str(x))


def _shown(x: Any) -> str:
    """A grid value in a table cell: the decimal (exact beside it), or the word itself."""
    return C.dec_exact(x) if _val(x)[0] == 0 else str(x)


def _axis_label(a: str) -> str:
    """``T [s]  (rho.T)``; a key without a symbol (``ccc.variant``) once."""
    shown = C.with_unit(a)
    return shown if shown == a else f"{shown}  ({a})"


def _label(k: tuple) -> str:
    return str(k[1]) if k[0] == 0 else k[2]


def draw_sweep(records: Sequence[Mapping[str, Any]], axes: Sequence[str], stem: Path) -> tuple[Path, Path]:
    """1-D: verdict (or certified area) against the parameter, as a line plot; 2-D: heat map."""
    import numpy as np

    region = _is_region(records)
    with style():
        if len(axes) == 1:
            a = axes[0]
            keys = sorted({_val(r["point"][a]) for r in records})
            numeric = all(k[0] == 0 for k in keys)
            pts = sorted(((float(_val(r["point"][a])[1]) if numeric else keys.index(_val(r["point"][a])), r)
                          for r in records), key=lambda t: t[0])
            fig, (ax,) = print_figure(0.9, 0.42)
            xs = [x for x, _ in pts]
            if region:
                ys = [float(r["result"].get("inner_area") or 0) if isinstance(r.get("result"), Mapping)
                      else np.nan for _, r in pts]
                ax.plot(xs, ys, "-o", color="#a63603", ms=4, lw=1.4)
                ax.set_ylabel("certified area [(1/s)²]")
            else:
                levels = [o for o in _ORDER if any(_outcome(r) == o for _, r in pts)] or list(_ORDER)
                for o in {_outcome(r) for _, r in pts}:
                    if o not in levels:
                        levels.append(o)
                ys = [levels.index(_outcome(r)) for _, r in pts]
                ax.plot(xs, ys, "-", color="0.6", lw=1.0, zorder=1, drawstyle="steps-mid")
                for x, (o, yv) in zip(xs, [(_outcome(r), levels.index(_outcome(r))) for _, r in pts]):
                    ax.plot([x], [yv], "o", ms=6, color=_COLORS.get(o, "#555555"), zorder=2)
                ax.set_yticks(range(len(levels)), [_WORDS.get(o, o) for o in levels])
                ax.set_ylim(-0.6, len(levels) - 0.4)
                ax.set_ylabel("engine verdict")
            if not numeric:
                ax.set_xticks(range(len(keys)), [_label(k) for k in keys])
            ax.set_xlabel(_axis_label(a))
            ax.grid(True, lw=0.4, alpha=0.5)
            return save(fig, stem)
        xa, ya = axes[0], axes[1]
        xs = sorted({_val(r["point"][xa]) for r in records})
        ys = sorted({_val(r["point"][ya]) for r in records})
        grid: list[list[Any]] = [[None] * len(xs) for _ in ys]
        for r in records:
            ix, iy = xs.index(_val(r["point"][xa])), ys.index(_val(r["point"][ya]))
            if region:
                res = r.get("result")
                grid[iy][ix] = float(res["inner_area"]) if isinstance(res, Mapping) else None
            else:
                grid[iy][ix] = _outcome(r)
        fig, (ax,) = print_figure(0.9, 0.62)
        from ..charts import heatmap

        heatmap(ax, x_values=[_label(x) for x in xs], y_values=[_label(y) for y in ys], values=grid,
                x_name=_axis_label(xa), y_name=_axis_label(ya),
                colors=_COLORS, value_label="certified area [(1/s)²]" if region else None,
                annotate=len(xs) * len(ys) <= 64, labels=_WORDS)
        return save(fig, stem)


def _cx_words(res: Mapping[str, Any]) -> str:
    cx = res.get("counterexample")
    if not isinstance(cx, Mapping):
        return "-"
    units = {"h": "m", "v": "m/s", "v1": "m/s", "a1": "m/s²"}
    parts = [f"{k} = {C.dec(cx[k])} {units[k]}" for k in ("h", "v", "v1", "a1") if k in cx]
    if "margin" in cx:
        parts.append(f"margin {C.dec(cx['margin'])} m/s (= {C.breakable(str(cx['margin']))})")
    return ", ".join(parts)


def _axis_words(a: str, records: Sequence[Mapping[str, Any]]) -> str:
    keys = sorted({_val(r["point"][a]) for r in records if a in r["point"]})
    if all(k[0] == 0 for k in keys):
        return (f"{C.symbol_text(a)} ({a}) in [{C.dec(keys[0][1])}, {C.dec(keys[-1][1])}] "
                f"{C.unit_of(a)}").rstrip()
    name = a if C.symbol_text(a) == a else f"{C.symbol_text(a)} ({a})"
    return f"{name} in {{{', '.join(_label(k) for k in keys)}}}"


def sweep_model(doc: Mapping[str, Any], ctx: C.Context) -> M.Report:
    """The :class:`~reports.model.Report` of a sweep (``sweep.jsonl`` as one document)."""
    records = list(doc["records"])
    names = _axes(records)
    varying = [n for n in names if len({str(_val(r["point"][n])) for r in records if n in r["point"]}) > 1]
    fixed = [n for n in names if n not in varying]
    map_axes = varying[:2] if varying else names[:1]
    region = _is_region(records)
    counts: dict[str, int] = {}
    for r in records:
        counts[_outcome(r)] = counts.get(_outcome(r), 0) + 1
    n = len(records)
    good = counts.get("non-empty" if region else "certified", 0)
    what = "a non-empty certified gain region" if region else "certified"
    if good == n:
        verdict, label = "certified", f"{'NON-EMPTY' if region else 'CERTIFIED'} AT ALL {n} POINTS"
    elif good == 0 and all(k in ("falsified", "empty") for k in counts):
        verdict, label = "falsified", f"{'EMPTY' if region else 'FALSIFIED'} AT ALL {n} POINTS"
    elif good == 0:
        verdict, label = "inconclusive", f"{'NON-EMPTY' if region else 'CERTIFIED'} AT NO POINT"
    else:
        verdict, label = "mixed", f"{'NON-EMPTY' if region else 'CERTIFIED'} AT {good} OF {n} POINTS"
    lines = [M.spans(f"{n} grid points over " + ", ".join(
        _axis_words(a, records) for a in varying) + ": " + ", ".join(
        f"{counts[k]} {_WORDS.get(k, k)}" for k in sorted(counts, key=lambda k: (
            _ORDER.index(k) if k in _ORDER else 9, k))) + ".")]
    if not region and counts.get("falsified"):
        lines.append(M.spans("Every falsified point carries an exact counterexample (listed below); "
                             f"{what} points were proven piece by piece."))
    if fixed:
        lines.append(M.spans("Held fixed: " + ", ".join(
            f"{C.symbol_text(a)} = {_shown(records[0]['point'][a])}" for a in fixed) + "."))
    box = M.VerdictBox(verdict=verdict, label=label, lines=tuple(lines),
                       tone={"certified": "good", "falsified": "bad"}.get(verdict, "undecided"))
    head = C.title_block(doc, ctx, title="Parameter sweep" + (f": {ctx.config_path.stem}"
                                                             if ctx.config_path else ""),
                         question=("At which points of the parameter grid does the CBF certificate "
                                   "hold? (cbfcert sweep)" if not region else
                                   "How large is the certified gain region at each grid point? "
                                   "(cbfcert sweep --axes)"),
                         extra=[("Result file", C.breakable(str(doc.get("source_file") or "sweep.jsonl")))])
    sections: list[M.Section | None] = []
    s = M.SectionBuilder("The map")
    if len(map_axes) <= 2:
        fig = C.draw_figure(ctx, "sweep", lambda p: draw_sweep(records, map_axes, p),
                            caption=("Engine verdict at each grid point." if not region else
                                     "Certified region area at each grid point.")
                            + (" Line plot over the one varied parameter." if len(map_axes) == 1
                               else " Each cell is one grid point."), width=0.9)
        if fig is not None:
            s.add(fig)
    else:
        s.add(M.para(f"{len(varying)} parameters vary: no map is drawn; see the table."))
    sections.append(s.build())
    s = M.SectionBuilder("Points")
    rows = []
    for r in sorted(records, key=lambda r: tuple(_val(r["point"][a]) for a in map_axes))[:MAX_TABLE_ROWS]:
        res = r.get("result") if isinstance(r.get("result"), Mapping) else {}
        cells = [_shown(r["point"][a]) for a in varying or names]
        cells.append(_WORDS.get(_outcome(r), _outcome(r)))
        if region:
            cells.append(f"{C.dec(res.get('inner_area'))} (tightness "
                         f"{100 * float(res.get('tightness') or 0):.1f} %)" if res else str(r.get("error")))
        else:
            cells.append(_cx_words(res) if res else C.breakable(str(r.get("error", "-"))))
        cells.append(f"{float(res['seconds']):.2f}" if res.get("seconds") is not None else "-")
        rows.append(cells)
    heads = [C.with_unit(a) for a in (varying or names)] + [
        "outcome", "certified area [(1/s)²]" if region else "counterexample (exact state)", "time [s]"]
    k = len(varying or names)
    widths = tuple([0.16] * k + [0.14, 1.0 - 0.16 * k - 0.22, 0.08])
    s.add(M.table(heads, rows, widths=widths, small=True))
    if n > MAX_TABLE_ROWS:
        s.add(M.para(f"({n - MAX_TABLE_ROWS} further points not listed; see the result file.)"))
    sections.append(s.build())
    sections.append(C.repro_section(doc, ctx, report_cmd=f"cbfcert report {doc.get('source_file', 'sweep.jsonl')}"
                                    + (f" --config {ctx.config_path}" if ctx.config_path else "")))
    return C.report("sweep", head, box, sections, ctx, "")
