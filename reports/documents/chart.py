"""The report of a safety + stability chart (``cbfcert chart``, ``chart.json``).

Question: *are the configured gains (beta, alpha) plant stable, string stable and
certified safe?* Page 1: the three answers in the verdict box (green when all three hold,
red when one fails, amber when safety is undecided), then the chart in the
``(beta, alpha)`` plane. The safety region comes from the region certificate the chart
names (``region.json`` beside it): its digest is checked and its configuration's SHA-256
is the chart's.

Stability and string stability are floating-point analyses (:mod:`verify.stability`),
not certificates; the report says so.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from controllers.errors import CertificateError

from .. import model as M
from ..model import bold
from . import _common as C
from ._plot import print_figure, save, style

__all__ = ["chart_model", "draw_chart"]


def draw_chart(doc: Mapping[str, Any], stem: Path) -> tuple[Path, Path]:
    """The chart, at print size: stability, string stability, certified safety, the gains."""
    from ..charts import safety_stability_chart

    reg = doc.get("safety_region") or {}
    pt = doc["point"]
    with style():
        fig, (ax,) = print_figure(0.85, 0.72)
        safety_stability_chart(
            ax, plant_boundary=doc.get("plant_boundary"), string_boundary=doc.get("string_boundary"),
            plant_region=doc.get("plant_region"), string_region=doc.get("string_region"),
            safety_region=reg.get("inner") if len(reg.get("inner") or []) >= 3 else None,
            outer_region=reg.get("outer") if len(reg.get("outer") or []) >= 3 else None,
            point={"beta": pt["beta"], "alpha": pt["alpha"]},
            alpha_range=doc.get("alpha_range"), beta_range=doc.get("beta_range"),
            title="")
        leg = ax.get_legend()
        if leg is not None:  # beside the axes, never over the regions
            handles, labels = ax.get_legend_handles_labels()
            h2 = leg.legend_handles
            l2 = [t.get_text() for t in leg.get_texts()]
            leg.remove()
            fig.legend(h2 or handles, l2 or labels, loc="outside lower center", ncols=2,
                       frameon=False)
        return save(fig, stem)


def _region_doc(doc: Mapping[str, Any], ctx: C.Context) -> dict[str, Any] | None:
    """The region certificate the chart names, validated (digest checked), or ``None``."""
    from .._validate import load_result

    reg = doc.get("safety_region") or {}
    cands = []
    p = C.resolve(ctx, reg.get("certificate"))
    if p is not None:
        cands.append(p)
        if ctx.base_dir is not None:
            cands.append(ctx.base_dir / p.name)
    for c in cands:
        if c.is_file():
            try:
                return load_result(c)
            except CertificateError:
                raise
    return None


def chart_model(doc: Mapping[str, Any], ctx: C.Context) -> M.Report:
    """The :class:`~reports.model.Report` of a ``chart.json``."""
    pt = doc["point"]
    reg = doc.get("safety_region") or {}
    region = _region_doc(doc, ctx)
    cfg = (region or {}).get("config") or {"name": doc.get("config")}
    safety = str(pt.get("safety") or "not computed")
    safe_word = ("certified safe" if safety.startswith("certified") else
                 "not safe" if safety.startswith("not safe") else "undecided")
    plant, string = pt.get("plant_stable"), pt.get("string_stable")
    if plant and string and safe_word == "certified safe":
        verdict, label = "ok", "STABLE, STRING STABLE AND CERTIFIED SAFE"
    elif plant is False or string is False or safe_word == "not safe":
        bad = [w for w, ok in (("plant unstable", plant is not False), ("string unstable",
                                                                     string is not False),
                               ("not safe", safe_word != "not safe")) if not ok]
        verdict, label = "fails", "GAINS FAIL: " + ", ".join(bad).upper()
    else:
        verdict, label = "undecided", "SAFETY UNDECIDED"
    g = f"β = {C.dec(pt['beta'])} 1/s, α = {C.dec(pt['alpha'])} 1/s"
    lines = [
        M.spans([bold("Plant stability: "), "stable" if plant else "UNSTABLE",
                 "; ", bold("string stability: "), "stable" if string else "UNSTABLE",
                 f" (feedback delay σ = {C.dec(doc.get('sigma', 0))} s, κ = "
                 f"{C.dec(doc.get('kappa'))} 1/s; floating-point analysis)."]),
        M.spans([bold("Safety: "), safety + "."]),
        M.spans(f"Configured gains {g}."),
    ]
    if reg.get("status") == "non-empty":
        lines.append(M.spans(
            f"Certified safe region: {len(reg.get('inner') or [])} vertices, area "
            f"{C.dec(reg.get('inner_area'))} (1/s)², tightness "
            f"{100 * float(reg.get('tightness') or 0):.2f} % of the outer bound."))
    box = M.VerdictBox(verdict=verdict, label=label, lines=tuple(lines),
                       tone={"ok": "good", "fails": "bad"}.get(verdict, "undecided"))
    head = C.title_block(
        region or {}, ctx, cfg=cfg, title=f"Safety and stability chart: {cfg.get('name', '')}",
        question=("Are the configured CCC gains (β, α) plant stable, string stable and certified "
                  "safe? (cbfcert chart)"),
        extra=[("Result file", str(doc.get("source_file") or "chart.json"))],
        digest_label="Region certificate digest")
    sections: list[M.Section | None] = []
    s = M.SectionBuilder("The chart")
    fig = C.draw_figure(ctx, "chart", lambda p: draw_chart(doc, p), width=0.85, caption=(
        "The (β, α) plane of the CCC gains (β on x, α on y). Blue: plant stable; green: string "
        "stable; orange hatched: gains certified safe (exact region certificate); dashed: the "
        "outer bound of the safe gains. Star: the configured gains."))
    if fig is not None:
        s.add(fig)
    sections.append(s.build())
    s = M.SectionBuilder("What each region means")
    s.add(M.bullets([
        ["Plant stability and string stability: ", "the linearised closed loop about the "
         "equilibrium, with the feedback delay σ; computed in floating point from the "
         "characteristic equation. They are design aids, not certificates."],
        ["Certified safe: ", "every gain pair in the polygon keeps the CBF condition on C ∩ D "
         "(an exact region certificate: each vertex certified, convexity between them)."
         + (" The region certificate's digest was checked." if region else
            " The region certificate file was not found next to the chart, so its digest "
            "could not be checked here.")],
        ["Outer bound: ", "every safe gain pair of the chart lies inside it; between it and the "
         "certified polygon, safety is undecided."],
    ]))
    sections.append(s.build())
    files = []
    if reg.get("certificate"):
        files.append(("Region certificate", str(reg["certificate"])))
    sections.append(C.repro_section(region or {}, ctx, report_cmd="cbfcert report chart.json",
                                    files=files))
    if region:
        sections.append(C.config_section(region))
    return C.report("chart", head, box, sections, ctx, str((region or {}).get("created_utc") or ""))
