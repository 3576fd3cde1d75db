"""The report of a closed-loop stress campaign (``cbfcert stress``, ``stress.json``).

Question: *does the safety filter keep ``b = h - rho >= -tol`` in closed-loop simulation
once sampling, actuator lag, sensor noise and bounded measurement errors, V2X loss and delay
and cut-ins are added?*
Page 1: VIOLATED (red, with the minimal scenario in words) or NO VIOLATION FOUND (green,
with the reminder that a search is not a proof), the tolerance with its origin, and the
number of scenarios that left the domain D (after which samples are not checked).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from .. import model as M
from ..model import bold
from . import _common as C

__all__ = ["stress_model", "implementation_rows", "tolerance_words"]


def tolerance_words(options: Mapping[str, Any]) -> tuple[float | None, str]:
    """The violation tolerance [m] and where it comes from."""
    tol = options.get("tol")
    dt = options.get("dt")
    if tol is not None:
        return float(tol), f"{float(tol):.3g} m (given with --tol)"
    if isinstance(dt, (int, float)):
        val = 0.02 + 2 * float(dt)
        return val, (f"{val:.3g} m (the default 0.02 m + 2 dt for the first-order integration, "
                     f"dt = {float(dt):g} s)")
    return None, "the default 0.02 m + 2 dt"


def implementation_rows(options: Mapping[str, Any]) -> list[list[str]]:
    """The implementation effects of the campaign, in words."""
    dt = options.get("dt")

    def secs(x: Any, none: str) -> str:
        return none if not x else f"{float(x):g} s"

    rr = options.get("radar_range")
    return [
        ["controller sampling", "every simulation step" + (f" (dt = {float(dt):g} s)" if dt else "")
         if not options.get("dt_c") else f"zero-order hold, period {float(options['dt_c']):g} s"],
        ["actuator lag", secs(options.get("lag"), "none (instantaneous)")
         if not options.get("lag") else f"first order, τ_a = {float(options['lag']):g} s, starting at "
         + ("a(0) = 0" if options.get("lag_start") == "zero" else "the first command, a(0) = c(0)")],
        ["measurement errors", _error_words(options)],
        ["V2X packet loss", f"{100 * float(options.get('v2x_loss') or 0):g} %"],
        ["V2X latency", secs(options.get("v2x_delay"), "none")],
        ["V2X packet period", secs(options.get("v2x_period"), "every step")],
        ["radar range", "unlimited" if rr is None else f"{float(rr):g} m"],
        ["truck model", {"reduced": "reduced: v̇ = u", "full": "full: eq:vehiclemodel2 with a "
                         "compensating low-level controller"}.get(str(options.get("model")),
                                                                  str(options.get("model")))],
        ["cut-ins", "drawn (nCV cut-ins)" if options.get("cut_ins") else "none"],
        ["scenario length", f"{float(options.get('duration') or 0):g} s, step "
         f"{float(dt or 0):g} s"],
        ["search", f"{options.get('trials', '?')} Hypothesis examples, batches of "
         f"{options.get('batch', '?')}, seed {options.get('seed', '?')}"],
    ]


def _error_words(options: Mapping[str, Any]) -> str:
    """The bounded measurement errors (``--error-h/-v/-v1``, ``--error-mode``) in words."""
    eh, ev, ev1 = (float(options.get(k) or 0) for k in ("e_h", "e_v", "e_v1"))
    if not (eh or ev or ev1):
        return "none (exact h, v, v1)"
    how = {"worst": "the worst corner per sample or searched corner sequences"}.get(
        str(options.get("error_mode")), "uniform in the box per sample")
    return f"|n_h| ≤ {eh:g} m, |n_v| ≤ {ev:g} m/s, |n_v1| ≤ {ev1:g} m/s; {how}"


def stress_model(doc: Mapping[str, Any], ctx: C.Context) -> M.Report:
    """The :class:`~reports.model.Report` of a ``stress.json``."""
    opts = doc.get("options") or {}
    violated = bool(doc["violated"])
    tol, tol_words = tolerance_words(opts)
    n_sc = doc.get("scenarios")
    left = doc.get("left_domain")
    words = list(doc.get("scenario_in_words") or [])
    mb = doc.get("min_b")
    lines: list[M.Inline] = []
    if violated:
        lines.append([bold("The safety filter let b = h − ρ fall below −tol inside D. "),
                      words[0] if words else f"smallest checked b = {C.dec(mb)} m."])
        lines.append(f"Tolerance: {tol_words}. Minimal scenario written to "
                     f"{C.breakable(str(doc.get('scenario') or 'scenario.json'), 30)}; replay it "
                     "with cbfcert replay.")
    else:
        lines.append(f"No scenario violated b ≥ −tol: the smallest checked b is "
                     f"{C.dec(mb)} m (tolerance {tol_words}). A search, not a proof: the "
                     "certificate's exact argument covers only the ideal continuous-time loop.")
    if n_sc is not None:
        lines.append(f"{doc.get('trials', '?')} trials, {n_sc} scenarios in "
                     f"{C.dec(doc.get('seconds', 0))} s"
                     + (f"; {left} of {n_sc} scenarios left the domain D (truck or lead speed "
                        "outside the certified ranges), and their samples after leaving D are not "
                        "checked (the certificate says nothing outside D)." if left else "."))
    box = M.VerdictBox(verdict="violated" if violated else "no violation found",
                       label="VIOLATED" if violated else "NO VIOLATION FOUND",
                       lines=tuple(M.spans(ln) for ln in lines))
    cfg = doc.get("config") or {}
    head = C.title_block(doc, ctx, title=f"Closed-loop stress test: {cfg.get('name', '')}",
                         question=("Does the safety filter keep b = h − ρ ≥ −tol in closed loop once "
                                   "sampling, lag, noise, V2X effects and cut-ins are added? "
                                   "(cbfcert stress)"))
    sections: list[M.Section | None] = []
    s = M.SectionBuilder("What was searched")
    if doc.get("claim"):
        s.add(M.para(str(doc["claim"])))
    s.add(M.table(["effect", "setting"], implementation_rows(opts), widths=(0.3, 0.7), small=True))
    sections.append(s.build())
    if words:
        s = M.SectionBuilder("The minimal violating scenario" if violated else "Closest scenario")
        s.add(M.bullets(words))
        for i, f in enumerate(doc.get("figures") or []):
            path = f.get("path") if isinstance(f, Mapping) else f
            cap = (f.get("caption") if isinstance(f, Mapping) else None) or (
                "The scenario in closed loop: headway with ρ, b = h − ρ with −tol, speeds, "
                "controller outputs (active controller shaded).")
            src = C.resolve(ctx, path)
            fig = C.copy_figure(ctx, src, f"scenario_{i + 1}", cap) if src else None
            if fig is not None:
                s.add(fig)
        sections.append(s.build())
    sections.append(C.repro_section(
        doc, ctx, report_cmd="cbfcert report stress.json",
        files=[("Replay", f"cbfcert replay {doc['scenario']}")] if doc.get("scenario") else []))
    return C.report("stress", head, box, sections, ctx, str(doc.get("created_utc") or ""))
