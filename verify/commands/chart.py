"""``cbfcert chart CONFIG [--delay SIGMA]``: stability, string stability and certified safety of the gains.

One figure in the ``(beta, alpha)`` plane (Orosz group convention): the plant-stability and
head-to-tail string-stability boundaries of the linearised CCC with feedback delay SIGMA
(:mod:`verify.stability`, floating point) and the CBF-certified safety region over
``(alpha, beta)`` with its outer bound (:func:`verify.regions.compute_region`, exact
certificates), the configured gains marked. Writes ``DIR/chart.png``/``.svg``,
``DIR/chart.json`` (boundaries, regions, the verdicts at the configured gains) and the
region certificate ``DIR/region.json``.

Exit codes: 0 chart written, 2 bad input.
"""

from __future__ import annotations

import json
import time
from fractions import Fraction
from pathlib import Path

import click

from ._options import (
    TIGHTNESS, TIME_BUDGET, WORKERS, Real, default_out, headline, output_options, progress,
    complete_config,
)

__all__ = ["command"]


def _nice_range(lo: float, hi: float) -> tuple[Fraction, Fraction]:
    lo_f = Fraction(max(lo, 0.0)).limit_denominator(100)
    hi_f = Fraction(hi).limit_denominator(100)
    lo_f = max(Fraction(0), Fraction(int(lo_f * 100), 100))
    hi_f = Fraction(-int(-hi_f * 100), 100)
    return lo_f, hi_f


@click.command("chart")
@click.argument("config", metavar="CONFIG", shell_complete=complete_config)
@click.option("--delay", "sigma", default=0.0, show_default=True, type=Real(0, 10, unit="s"),
              help="Feedback delay sigma [s] of the stability analysis.")
@click.option("--range", "ranges", multiple=True, metavar="NAME=LO:HI",
              help="Chart range of alpha or beta [1/s], e.g. alpha=0:1.5 (ccc.alpha=0:1.5 too). "
                   "Default: around the first stability lobe.")
@click.option("--time-budget", default=60.0, show_default=True, type=TIME_BUDGET, help="Region budget [s].")
@click.option("--tightness", default=0.98, show_default=True, type=TIGHTNESS,
              help="Refine the safety region until area(inner)/area(outer) reaches this.")
@click.option("--workers", default=2, show_default=True, type=WORKERS, help="Engine processes.")
@click.option("--out", "out_dir", default=None, metavar="DIR",
              help="Directory for chart.png, chart.json and region.json. Default: out/<name>/chart.")
@click.option("--pdf", is_flag=True, help="Also write report.md and report.pdf of DIR/chart.json.")
@output_options()
def command(config: str, sigma: float, ranges: tuple[str, ...], time_budget: float, tightness: float,
            workers: int, out_dir: str | None, pdf: bool = False, as_json: bool = False) -> int:
    """Draw the (beta, alpha) chart of CONFIG: stability, string stability, certified safety."""
    from controllers.errors import ConfigError
    from reports.charts import safety_stability_chart

    from ..certificate import write_certificate
    from ..config import load_config
    from ..region_certificate import region_certificate
    from ..regions import compute_region, parse_range, point_in_polygon, region_box
    from ..stability import chart_data, plant_stable, string_stable

    from controllers.files import atomic_write_text, check_output_dir

    cfg = load_config(config)
    if sigma < 0:
        raise ConfigError(f"--delay = {sigma}: must be >= 0 (s)")
    rng = dict(parse_range(r) for r in ranges)
    for k in rng:
        if k not in ("alpha", "beta"):
            raise ConfigError(f"--range {k}=...: the chart's axes are alpha and beta")
    region_box(("alpha", "beta"), rng)  # validates the ranges (plausible gains) before any work
    out = check_output_dir(Path(out_dir) if out_dir else default_out(cfg.name, "chart"))  # before the work
    kappa = float(cfg.ccc.kappa)
    a_rng = tuple(float(x) for x in rng["alpha"]) if "alpha" in rng else None
    b_rng = tuple(float(x) for x in rng["beta"]) if "beta" in rng else None
    t0 = time.perf_counter()
    data = chart_data(kappa, sigma, a_rng, b_rng)
    box_ranges = {"alpha": rng.get("alpha") or _nice_range(*data["alpha_range"]),
                  "beta": rng.get("beta") or _nice_range(*data["beta_range"])}
    box = region_box(("alpha", "beta"), box_ranges)
    with progress("chart: safety region", total=1.0, as_json=as_json) as bar:
        region = compute_region(cfg, ("alpha", "beta"), box, tightness=tightness, time_budget=time_budget,
                                workers=workers,
                                progress=lambda phase, tight, n: bar.update(
                                    min(tight / tightness, 1.0),
                                    description=f"{phase}: tightness {tight:.4f}, {n} vertices"))
    doc = region_certificate(region, command=f"cbfcert chart {config} --delay {sigma}")
    write_certificate(doc, out / "region.json")
    inner_ba = [[float(b), float(a)] for a, b in region.inner]
    outer_ba = [[float(b), float(a)] for a, b in region.outer]
    alpha, beta = cfg.ccc.alpha, cfg.ccc.beta
    p_stable = plant_stable(float(alpha), float(beta), kappa, sigma)
    s_stable = string_stable(float(alpha), float(beta), kappa, sigma)
    in_box = box[0][0] <= alpha <= box[0][1] and box[1][0] <= beta <= box[1][1]
    if region.empty:
        safety = "not safe: no gain of the box satisfies the CBF condition"
    elif len(region.inner) >= 3 and point_in_polygon(list(region.inner), (alpha, beta)):
        safety = "certified safe (inside the certified polygon)"
    elif in_box and (len(region.outer) < 3 or not point_in_polygon(list(region.outer), (alpha, beta))):
        safety = "not safe (outside the outer bound: some state violates the CBF condition)"
    else:
        safety = "undecided (between the certified polygon and the outer bound, or outside the chart)"
    title = f"{cfg.name}: kappa = {kappa:g} 1/s, delay sigma = {sigma:g} s"
    if region.empty:
        title += "\nno (alpha, beta) in the chart is CBF-safe (see chart.json)"
    safety_stability_chart(out / "chart", **data, safety_region=inner_ba if len(inner_ba) >= 3 else None,
                           outer_region=outer_ba if len(outer_ba) >= 3 else None,
                           point={"alpha": float(alpha), "beta": float(beta)}, title=title)
    summary = {
        "config": cfg.name, "kappa": kappa, "sigma": sigma,
        "point": {"alpha": float(alpha), "beta": float(beta), "plant_stable": p_stable,
                  "string_stable": s_stable, "safety": safety},
        "safety_region": {"status": region.status.value, "inner": inner_ba, "outer": outer_ba,
                          "tightness": float(region.tightness), "inner_area": float(region.inner_area),
                          "outer_area": float(region.outer_area), "empty_reason": region.empty_reason,
                          "certificate": str(out / "region.json")},
        **{k: data[k] for k in ("alpha_range", "beta_range", "plant_boundary", "plant_region",
                                "string_boundary", "string_region", "string_band")},
        "convention": "points are [beta, alpha] (1/s)",
        "seconds": round(time.perf_counter() - t0, 3),
    }
    atomic_write_text(out / "chart.json", json.dumps(summary, indent=1, allow_nan=False))
    files = [out / "chart.png", out / "chart.svg", out / "chart.json", out / "region.json"]
    if pdf:
        from reports import load_result, render_report

        written = render_report(load_result(out / "chart.json"), out, formats=("md", "pdf"), base_dir=out)
        files += [written[k] for k in ("md", "pdf") if k in written]
    if as_json:
        click.echo(json.dumps({"config": cfg.name, "sigma": sigma, "point": summary["point"],
                               "safety_region": {k: summary["safety_region"][k] for k in (
                                   "status", "tightness", "inner_area", "outer_area", "empty_reason")},
                               "seconds": summary["seconds"], "files": [str(f) for f in files]},
                              allow_nan=False))
        return 0
    headline(f"{config}: chart with delay {sigma:g} s in {summary['seconds']:.1f} s: configured gains "
             f"{'certified safe' if safety.startswith('certified') else safety.split(' (')[0]}")
    click.echo(f"  configured gains alpha = {float(alpha):g}, beta = {float(beta):g}: plant "
               f"{'stable' if p_stable else 'UNSTABLE'}, string {'stable' if s_stable else 'UNSTABLE'}, {safety}")
    click.echo(f"  certified safety region: {region.status.value}, {len(region.inner)} vertices, tightness "
               f"{float(region.tightness):.4f}" + (f" ({region.empty_reason})" if region.empty else ""))
    click.echo(f"  figure: {out / 'chart.png'}; data: {out / 'chart.json'}; region certificate: {out / 'region.json'}")
    if pdf:
        click.echo("  report: " + ", ".join(str(f) for f in files if f.suffix in (".md", ".pdf")))
    return 0
