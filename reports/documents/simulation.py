"""The report of one simulated scenario (``cbfcert simulate``, ``<name>.summary.json``).

Question: *in this scenario, does the safety filter keep ``b = h - rho >= -tol``?* Page 1:
VIOLATED / NO VIOLATION in the verdict box with the smallest checked ``b``, where and when,
then the share of time each controller was active, the energy, and the plot the command
drew (``<name>.png`` beside the summary).
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from .. import model as M
from . import _common as C

__all__ = ["simulation_model"]


def simulation_model(doc: Mapping[str, Any], ctx: C.Context) -> M.Report:
    """The :class:`~reports.model.Report` of a ``<name>.summary.json``."""
    violated = bool(doc["violated"])
    mb = doc.get("min_b")
    st = doc.get("state_at_min_b") or {}
    tol = doc.get("tol")
    where = ""
    if st:
        where = (f" at t = {C.dec(doc.get('t_min_b'))} s (h = {C.dec(st.get('h'))} m, v = "
                 f"{C.dec(st.get('v'))} m/s, v1 = {C.dec(st.get('v1'))} m/s, "
                 f"{st.get('active', '?')} active)")
    lines = [f"Smallest checked b = h − ρ: {C.dec(mb)} m{where}; tolerance {C.dec(tol)} m.",
             f"{100 * float(doc.get('fraction_checked') or 0):.0f} % of the samples checked; the run "
             + ("left the domain D (samples outside D are not checked)." if doc.get("left_domain")
                else "stayed in the domain D.")]
    box = M.VerdictBox(verdict="violated" if violated else "no violation found",
                       label="VIOLATED" if violated else "NO VIOLATION",
                       lines=tuple(M.spans(x) for x in lines))
    cfg = doc.get("config") or {}
    scen = str(doc.get("scenario") or "")
    head = C.title_block(doc, ctx, title=f"Simulated scenario: {Path(scen).stem or '?'}",
                         question=("In this scenario, does the safety filter keep b = h − ρ ≥ −tol? "
                                   "(cbfcert simulate)"),
                         extra=[("Scenario", C.breakable(scen, 30) or "-"),
                                ("Result file", str(doc.get("source_file") or "-"))], cfg=cfg)
    s = M.SectionBuilder("The run")
    share = doc.get("active_share") or {}
    rows = [["energy w (eq:energy)", f"{C.dec(doc.get('energy'))} J/kg"],
            ["steps", f"{doc.get('steps', '?')} of dt = {C.dec(doc.get('dt'))} s"],
            ["least b over all samples", f"{C.dec(doc.get('min_b_all'))} m"]]
    rows += [[f"{k} active", f"{100 * float(v):.0f} % of the time"] for k, v in share.items()]
    s.add(M.table(["quantity", "value"], rows, widths=(0.4, 0.6), small=True))
    src = Path(str(doc.get("source_file") or ""))
    png = C.resolve(ctx, src.name.replace(".summary.json", ".png")) if src.name else None
    if png is not None and png.is_file():
        fig = C.copy_figure(ctx, png, "run", "The run: headway with ρ, b = h − ρ with −tol, "
                            "speeds and controller outputs (active controller shaded).")
        if fig is not None:
            s.add(fig)
    sections = [s.build(), C.repro_section(
        doc, ctx, report_cmd=f"cbfcert report {src.name or 'run.summary.json'}"
        + (f" --config {ctx.config_path}" if ctx.config_path else ""),
        files=[("Re-run", f"cbfcert simulate {scen}")] if scen else [])]
    return C.report("simulation", head, box, sections, ctx, "")
