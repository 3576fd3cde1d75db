"""The report of the paper's experiments in simulation (``cbfcert experiment``, ``experiment.json``).

Question: *does the simulation reproduce the paper's experiment: do PCC and the safety
filter save energy against CCC while the filter keeps ``b >= 0``?* Page 1: the verdict on
the paper's ordering (green reproduced / red not), the tool's savings beside the paper's,
then the results table (mean ± std over the noisy repetitions, the ideal run beside), the
comparison with the paper's tables (``tab:NPG_results`` "Recorded" and "Live",
``tab:Kentucky_results``) with the difference, the known differences of the set-up, the
figures and every run.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from .. import model as M
from ..model import bold
from . import _common as C
from ._plot import print_figure, save, style

__all__ = ["experiment_model", "paper_comparison", "draw_savings"]

_QUANT = {"energy": ("energy w", "J/kg", 0), "saving": ("saving vs CCC", "%", 1),
          "finish_time": ("finish time", "s", 1), "min_h": ("least headway h", "m", 2),
          "min_b": ("least b = h − ρ", "m", 2)}
_PAPER_COLS = {"saving": "saving", "saving_live": "saving", "energy": "energy",
               "finish_time": "finish_time"}


def _pm(stat: Any, digits: int) -> str:
    if not isinstance(stat, Mapping) or stat.get("mean") is None:
        return "-"
    m, sd = float(stat["mean"]), stat.get("std")
    return f"{m:.{digits}f} ± {float(sd):.{digits}f}" if sd is not None else f"{m:.{digits}f}"


def _paper_val(x: Any) -> tuple[float, float | None] | None:
    if x is None:
        return None
    if isinstance(x, (list, tuple)) and x:
        return float(x[0]), (float(x[1]) if len(x) > 1 and x[1] is not None else None)
    if isinstance(x, (int, float)):
        return float(x), None
    return None


def paper_comparison(rows: list[Mapping[str, Any]], *, columns: bool = True) -> list[list[str]]:
    """One row per (controller, quantity the paper states): tool, paper, difference.

    ``columns``: the paper's table has "Recorded" and "Live" columns (tab:NPG_results);
    otherwise it has one value per quantity (tab:Kentucky_results)."""
    out: list[list[str]] = []
    for r in rows:
        paper = r.get("paper") or {}
        for key, val in paper.items():
            pv = _paper_val(val)
            q = _PAPER_COLS.get(key)
            if pv is None or q is None:
                continue
            name, unit, dg = _QUANT[q]
            tool = r.get(q)
            src = ("live" if key.endswith("_live") else "recorded") if columns else ""
            p_txt = f"{pv[0]:.{dg}f}" + (f" ± {pv[1]:.{dg}f}" if pv[1] is not None else "")
            if isinstance(tool, Mapping) and tool.get("mean") is not None:
                diff = float(tool["mean"]) - pv[0]
                d_txt = f"{diff:+.{dg}f}"
                if pv[0]:
                    d_txt += f" ({100 * diff / abs(pv[0]):+.0f} %)"
            else:
                d_txt = "-"
            out.append([str(r.get("label") or r["controller"]), f"{name} [{unit}]",
                        _pm(tool, dg), p_txt + (f" ({src})" if src else ""), d_txt])
    return out


def draw_savings(doc: Mapping[str, Any], stem: Path) -> tuple[Path, Path]:
    """Left: energy w of every run per controller. Right: saving against CCC, this tool's
    mean ± std beside the paper's values (Recorded / Live or the single value)."""
    import numpy as np

    rows = list(doc["rows"])
    runs = doc.get("runs") or []
    with style():
        fig, (a0, a1) = print_figure(1.0, 0.42, cols=2)
        labels = [str(r.get("label") or r["controller"]) for r in rows]
        for i, r in enumerate(rows):
            ws = [float(x["energy"]) for x in runs if x.get("controller") == r["controller"]
                  and x.get("energy") is not None]
            if ws:
                a0.plot([i] * len(ws), ws, "o", ms=4, alpha=0.7, color=f"C{i}")
            e = r.get("energy")
            if isinstance(e, Mapping) and e.get("mean") is not None:
                a0.errorbar([i + 0.18], [float(e["mean"])], yerr=[float(e.get("std") or 0)],
                            fmt="s", color="black", ms=4, capsize=3)
        a0.set_xticks(range(len(rows)), labels)
        a0.set_ylabel("energy w [J/kg]")
        a0.set_xlim(-0.5, len(rows) - 0.5)
        a0.grid(True, axis="y", lw=0.4, alpha=0.5)
        a0.set_title("every run (dots), mean ± std (square)")
        sav = [r for r in rows if isinstance(r.get("saving"), Mapping)
               and r["saving"].get("mean") is not None]
        keys = []
        for r in sav:
            for k in (r.get("paper") or {}):
                if k.startswith("saving") and k not in keys:
                    keys.append(k)
        width = 0.8 / (1 + len(keys))
        x = np.arange(len(sav))
        series = [("this tool", [(float(r["saving"]["mean"]), float(r["saving"].get("std") or 0))
                                 for r in sav])]
        for k in keys:
            name = "paper, live" if k.endswith("_live") else ("paper, recorded" if any(
                kk.endswith("_live") for kk in keys) else "paper")
            vals = []
            for r in sav:
                pv = _paper_val((r.get("paper") or {}).get(k))
                vals.append((pv[0], pv[1] or 0.0) if pv else (np.nan, 0.0))
            series.append((name, vals))
        for j, (name, vals) in enumerate(series):
            a1.bar(x + (j - (len(series) - 1) / 2) * width, [v for v, _ in vals], width,
                   yerr=[sd for _, sd in vals], capsize=2, label=name,
                   color=["#1f77b4", "#ff7f0e", "#ffbb78"][j % 3])
        a1.set_xticks(x, [str(r.get("label") or r["controller"]) for r in sav])
        a1.set_ylabel("saving against CCC [%]")
        a1.grid(True, axis="y", lw=0.4, alpha=0.5)
        a1.set_title("saving: this tool beside the paper")
        fig.legend(*a1.get_legend_handles_labels(), loc="outside lower center", ncols=3,
                   frameon=False)
        return save(fig, stem)


def experiment_model(doc: Mapping[str, Any], ctx: C.Context) -> M.Report:
    """The :class:`~reports.model.Report` of an ``experiment.json``."""
    rows = list(doc["rows"])
    ok = doc.get("ordering_ok")
    name = str(doc.get("name") or "")
    st = doc.get("settings") or {}
    route = doc.get("route") or {}
    lines: list[M.Inline] = []
    for r in rows:
        if r["controller"] == "CCC":
            continue
        p = _paper_val((r.get("paper") or {}).get("saving"))
        t = r.get("saving")
        if isinstance(t, Mapping) and t.get("mean") is not None:
            lines.append(f"{r.get('label') or r['controller']}: saves {_pm(t, 1)} % energy against CCC"
                         + (f" (paper: {p[0]:g}" + (f" ± {p[1]:g}" if p[1] is not None else "")
                            + " %)" if p else "") + ".")
    if doc.get("min_b_filter") is not None:
        lines.append(f"Ideal safety-filter run: least b = h − ρ is {C.dec(doc['min_b_filter'])} m "
                     f"({'≥ 0: the filter kept the safe set' if float(doc['min_b_filter']) >= 0 else '< 0: the safe set was left'}).")
    lines.append(f"{st.get('runs', '?')} noisy repetitions per controller, seed {st.get('seed', '?')}, "
                 f"step {C.dec(st.get('dt'))} s, on the "
                 + ("synthetic " if route.get("synthetic") else "")
                 + f"{route.get('name', '?')} route ({C.dec(float(route.get('length') or 0) / 1000)} km).")
    box = M.VerdictBox(
        verdict="ok" if ok else ("fails" if ok is False else "undecided"),
        label=("PAPER'S ORDERING REPRODUCED" if ok else "ORDERING NOT REPRODUCED" if ok is False
               else "ORDERING NOT CHECKED"),
        lines=tuple(M.spans(x) for x in [[bold("PCC and the safety filter below CCC in energy, "
                                               "filter run with b ≥ 0: "),
                                          "yes." if ok else "no." if ok is False else "not checked."]]
                    + lines))
    head = C.title_block(doc, ctx, title=str(doc.get("title") or f"Experiment: {name}"),
                         question=("Does the simulation reproduce the paper's experiment: PCC and the "
                                   "safety filter save energy against CCC while the filter keeps "
                                   "b ≥ 0? (cbfcert experiment " + name + ")"))
    sections: list[M.Section | None] = []
    s = M.SectionBuilder("Results")
    s.add(M.para("Mean ± standard deviation over the noisy repetitions; the ideal run (no noise, "
                 "nominal CV) beside it."))
    trs = []
    for r in rows:
        ideal = r.get("ideal") or {}
        trs.append([str(r.get("label") or r["controller"]), _pm(r.get("energy"), 0),
                    _pm(r.get("saving"), 1), _pm(r.get("finish_time"), 1), _pm(r.get("min_b"), 2),
                    " / ".join(f"{C.dec(ideal.get(k), 4)}" for k in ("energy", "saving", "finish_time"))])
    s.add(M.table(["controller", "energy w [J/kg]", "saving vs CCC [%]", "finish time [s]",
                   "least b [m]", "ideal run: w / saving / finish"], trs, align="lrrrrr",
                  widths=(0.15, 0.15, 0.15, 0.15, 0.14, 0.26), small=True))
    sections.append(s.build())
    has_live = any(k.endswith("_live") for r in rows for k in (r.get("paper") or {}))
    comp = paper_comparison(rows, columns=has_live)
    if comp:
        s = M.SectionBuilder("Beside the paper")
        s.add(M.para(("The paper's values (tab:NPG_results: its \"Recorded\" and \"Live\" columns)"
                      if has_live else "The paper's values (tab:Kentucky_results)")
                     + " against this run's mean; difference = tool − paper (relative difference "
                     "in parentheses)."))
        s.add(M.table(["controller", "quantity", "this tool", "paper", "difference"], comp,
                      align="llrrr", widths=(0.17, 0.22, 0.2, 0.2, 0.21), small=True))
        s.add(M.Heading(text="Why the numbers differ", level=2))
        why: list[M.Inline] = []
        measured = [str(x) for x in (doc.get("differences") or [])]
        if measured:
            s.add(M.para("Measured by re-running the experiment with one thing changed at a time "
                         "(tests/benchmarks/experiment_variations.py; docs/experiments.md has the table):"))
            s.add(M.bullets(measured))
            s.add(M.para("Besides:"))
        if route.get("synthetic"):
            why.append(f"The route is the bundled synthetic route ({route.get('name')}, "
                       f"{C.dec(route.get('length'), 6)} m), not the measured profile of the paper's "
                       "road: its grades and speed limits, and so the energy, differ.")
        why += [
            "The truck is the simulation model (eq:vehiclemodel2 with the parameters of the "
            "configuration), not the instrumented truck of the experiment.",
            "The CV drives a designed speed profile with random variations, not the traffic of the "
            "experiment; the saving against CCC depends on how much the CV brakes and accelerates.",
            f"Every tool number is the mean of {st.get('runs', '?')} repetitions; the paper reports "
            "its own number of repetitions, so the standard deviations are not comparable one to one.",
        ]
        for r in rows:
            pf = _paper_val((r.get("paper") or {}).get("finish_time"))
            ft = r.get("finish_time")
            if pf and isinstance(ft, Mapping) and ft.get("mean") is not None and \
                    abs(float(ft["mean"]) - pf[0]) > 0.05 * pf[0]:
                why.append(f"{r.get('label') or r['controller']}: finish time {float(ft['mean']):.0f} s "
                           f"against the paper's {pf[0]:.0f} s: the bundled route's length and speed "
                           "limits do not match the paper's, so the energies are for a different "
                           "drive.")
        s.add(M.bullets(why))
        sections.append(s.build())
    s = M.SectionBuilder("Figures")
    fig = C.draw_figure(ctx, "savings", lambda p: draw_savings(doc, p), width=1.0, caption=(
        "Left: the energy w of every run and the mean ± std per controller. Right: the saving "
        "against CCC of this tool beside the paper's values (error bars: std)."))
    if fig is not None:
        s.add(fig)
    caps = {"traces": "Speeds, headway and inputs of the ideal runs over time (fig:NPG_INT / "
                      "fig:Kentucky_INT in the paper).",
            "energy": "Energy of every run per controller (mean ± std bars)."}
    for i, f in enumerate(doc.get("figures") or []):
        path = f.get("path") if isinstance(f, Mapping) else f
        src = C.resolve(ctx, path)
        stem = src.stem if src else f"figure{i}"
        if stem == "energy":  # redrawn above at print size, beside the paper's values
            continue
        cap = (f.get("caption") if isinstance(f, Mapping) else None) or caps.get(stem, stem)
        fig = C.copy_figure(ctx, src, f"{i + 1}_{stem}", cap) if src else None
        if fig is not None:
            s.add(fig)
    sections.append(s.build())
    runs = doc.get("runs") or []
    if runs:
        s = M.SectionBuilder("Every run")
        rr = [[str(r.get("controller")), str(r.get("repetition")),
               "yes" if r.get("finished") else "no", C.dec(r.get("energy"), 5),
               C.dec(r.get("finish_time"), 5), C.dec(r.get("min_b"), 4)] for r in runs[:120]]
        s.add(M.table(["controller", "repetition", "finished", "energy w [J/kg]", "finish time [s]",
                       "least b [m]"], rr, align="lrlrrr", small=True,
                      widths=(0.2, 0.14, 0.12, 0.18, 0.18, 0.18)))
        sections.append(s.build())
    s = M.SectionBuilder("Settings")
    s.add(M.table(["setting", "value"], [[C.plain_key(k), C.plain(v)] for k, v in st.items()],
                  widths=(0.4, 0.6), small=True))
    sections.append(s.build())
    sections.append(C.repro_section(doc, ctx, report_cmd="cbfcert report experiment.json"))
    sections.append(C.config_section(doc))
    return C.report("experiment", head, box, sections, ctx, str(doc.get("created_utc") or ""))
