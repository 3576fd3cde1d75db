"""The report of an optimal-in-energy speed profile (``cbfcert pcc``, ``pcc.json``).

Question: *what is the least-energy speed profile on this route within the travel-time
budget, and is it feasible?* Page 1: OPTIMAL (green) / INFEASIBLE (red) / other (amber) with
the energy, the travel time against ``t_max`` and the convexification's overlap check,
then the profile redrawn from ``profile.csv`` and the route: elevation, speed with its
limits, and the input ``u_PCC = u_dr + u_br`` at its real values (the axis is scaled to
the data, so nothing is clipped), legends beside the axes (no annotation over data).
"""

from __future__ import annotations

import csv
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from controllers.errors import CbfcertError

from .. import model as M
from . import _common as C
from ._plot import print_figure, save, style

__all__ = ["pcc_model", "read_profile", "draw_pcc"]


def read_profile(path: Path) -> dict[str, list[float]]:
    """``profile.csv`` (``s, v, u_dr, u_br``; ``#`` comment lines) as columns."""
    cols: dict[str, list[float]] = {}
    with open(path, encoding="utf-8") as fh:
        rows = [ln for ln in fh if ln.strip() and not ln.startswith("#")]
    reader = csv.reader(rows)
    header = next(reader)
    for h in header:
        cols[h.strip()] = []
    for row in reader:
        for h, x in zip(header, row):
            cols[h.strip()].append(float(x))
    return cols


def _route(doc: Mapping[str, Any], ctx: C.Context):
    """The route named in ``pcc.json`` (bundled or a CSV next to it), or ``None`` -- also
    when it is no longer the route of the result (another length or number of points, e.g.
    a bundled route changed since the run): its elevation would not match the profile."""
    info = doc.get("route") or {}
    src = str(info.get("source") or "")
    rt = None
    try:
        if src.startswith("bundled:"):
            from controllers.routes import load_bundled_route

            rt = load_bundled_route(src.split(":", 1)[1])
        else:
            p = C.resolve(ctx, src)
            if p is not None and p.is_file():
                from controllers.route import load_route

                rt = load_route(p)
    except (CbfcertError, OSError, ValueError):
        return None
    if rt is None:
        return None
    length, points = info.get("length"), info.get("points")
    if (isinstance(length, (int, float)) and abs(float(length) - float(rt.length)) > 1e-6) or \
            (isinstance(points, int) and points != rt.n_points):
        return None
    return rt


def draw_pcc(prof: Mapping[str, list[float]], route: Any, v_min: float | None,
             stem: Path) -> tuple[Path, Path]:
    """Elevation, speed with limits, and the input u_PCC = u_dr + u_br over the distance s."""
    import numpy as np

    s = np.asarray(prof["s"])
    with style():
        n = 3 if route is not None else 2
        fig, axs = print_figure(1.0, 0.19 * n + 0.08, rows=n, sharex=True)
        i = 0
        if route is not None:
            ax = axs[0]
            ax.plot(route.s, route.elevation, color="#8c510a", lw=1.3)
            ax.set_ylabel("elevation [m]")
            ax.grid(True, lw=0.4, alpha=0.5)
            i = 1
        ax = axs[i]
        if route is not None:
            ax.plot(route.s, route.v_max, "k--", lw=1.0, label="speed limit v_max(s)")
            # the problem's lower bound: the route's v_min and the configuration's, the larger
            lo = route.v_min
            if v_min is not None:
                lo = np.full(len(route.s), float(v_min)) if lo is None else np.maximum(lo, float(v_min))
            if lo is not None:
                ax.plot(route.s, lo, "k:", lw=1.0, label="lowest speed v_min")
        ax.plot(s, prof["v"], color="#1f77b4", lw=1.5, label="v_PCC (optimal)")
        ax.set_ylabel("speed [m/s]")
        ax.grid(True, lw=0.4, alpha=0.5)
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)
        ax = axs[i + 1]
        u_dr = np.asarray(prof.get("u_dr") or np.zeros(len(s)))
        u_br = np.asarray(prof.get("u_br") or np.zeros(len(s)))
        u = u_dr + u_br
        ax.step(s, u, where="post", color="#333333", lw=1.3, label="u_PCC = u_dr + u_br")
        ax.step(s, u_dr, where="post", color="#1a9850", lw=0.8, alpha=0.8, label="u_dr (drive)")
        ax.step(s, u_br, where="post", color="#d73027", lw=0.8, alpha=0.8, label="u_br (brake)")
        lo, hi = float(np.min(u)), float(np.max(u))
        pad = 0.08 * max(hi - lo, 1e-3)
        ax.set_ylim(lo - pad, hi + pad)  # the real values, never the axis clip
        ax.set_ylabel("input [m/s²]")
        ax.set_xlabel("distance along the route s [m]")
        ax.grid(True, lw=0.4, alpha=0.5)
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)
        return save(fig, stem)


def pcc_model(doc: Mapping[str, Any], ctx: C.Context) -> M.Report:
    """The :class:`~reports.model.Report` of a ``pcc.json``."""
    status = str(doc["status"])
    feasible = bool(doc["feasible"])
    route = doc.get("route") or {}
    par = doc.get("parameters") or {}
    lines: list[str] = []
    if feasible and doc.get("energy") is not None:
        lines.append(f"Energy w = {C.dec(doc['energy'], 5)} J/kg; travel time "
                     f"{C.dec(doc.get('travel_time'), 5)} s ≤ t_max = {C.dec(doc.get('t_max'), 5)} s "
                     f"({doc.get('t_max_rule') or 'given'}).")
        if doc.get("overlap_max") is not None:
            lines.append(f"Driving and braking never overlap: the largest u_dr·|u_br| is "
                         f"{float(doc['overlap_max']):.2g} m²/s⁴ (the convexification is tight); "
                         f"{doc.get('iterations', '?')} solver iterations.")
    else:
        lines.append(str(doc.get("message") or "no feasible profile within the budget"))
    lines.append(f"Route {route.get('name', '?')}: {C.dec(route.get('length'), 5)} m, "
                 f"{route.get('points', '?')} points; start speed {C.dec(par.get('v0'))} m/s, end "
                 f"speed {C.dec(par.get('vf'))} m/s.")
    label = {"optimal": "OPTIMAL PROFILE", "infeasible": "INFEASIBLE"}.get(status, status.upper())
    box = M.VerdictBox(verdict=status if feasible or status != "optimal" else "infeasible",
                       label=label, lines=tuple(M.spans(x) for x in lines))
    head = C.title_block(doc, ctx, title=f"Optimal-in-energy speed profile: {route.get('name', '')}",
                         question=("What is the least-energy speed profile on this route within the "
                                   "travel-time budget? (cbfcert pcc, eq:PCCoptimization)"),
                         extra=[("Route", C.breakable(str(route.get("source") or "-"), 30)),
                                ("Result file", str(doc.get("source_file") or "pcc.json"))])
    sections: list[M.Section | None] = []
    s = M.SectionBuilder("The profile")
    prof_path = C.resolve(ctx, doc.get("profile"))
    if prof_path is not None and prof_path.is_file():
        prof = read_profile(prof_path)
        rt = _route(doc, ctx)
        fig = C.draw_figure(
            ctx, "pcc", lambda p: draw_pcc(prof, rt, par.get("v_min"), p), width=1.0,
            caption=("The optimal profile over the distance s: "
                     + ("elevation, " if rt is not None else "")
                     + "speed v_PCC with the route's limits, and the input u_PCC = u_dr + u_br "
                     "(scaled drive and brake torques) at its real values."))
        if fig is not None:
            s.add(fig)
        v = prof.get("v") or [0.0]
        s.add(M.para(f"Speed between {min(v):.3g} and {max(v):.3g} m/s over {len(v)} grid points."))
    else:
        s.add(M.para("No profile file next to the result (infeasible problems write none)."))
    s.add(M.table(["parameter", "value"], [
        ["greatest drive input u_dr,max", f"{C.dec(par.get('u_dr_max'))} m/s²"],
        ["greatest brake input u_br,max", f"{C.dec(par.get('u_br_max'))} m/s²"],
        ["power limit P", f"{C.dec(par.get('p_max'))} W"],
        ["lowest speed v_min", f"{C.dec(par.get('v_min'))} m/s"],
        ["least travel time found", f"{C.dec(doc.get('t_min'), 6)} s"],
    ], widths=(0.45, 0.55), small=True))
    sections.append(s.build())
    sections.append(M.Section(title="What this result is", blocks=(M.para(
        "The profile is the solution of a convex optimisation (eq:PCCoptimization) in floating "
        "point; it is a nominal input, not a safety claim. Safety comes from the min safety filter "
        "in front of it, certified separately (cbfcert certify)."),)))
    sections.append(C.repro_section(doc, ctx, report_cmd="cbfcert report pcc.json"
                                    + (f" --config {ctx.config_path}" if ctx.config_path else "")))
    return C.report("pcc", head, box, sections, ctx, "")
