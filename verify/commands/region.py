"""``cbfcert region CONFIG --axes alpha,beta``: a certified convex region of CCC gains.

Writes ``DIR/region.json`` (re-check with ``cbfcert verify-certificate DIR/region.json``) and
``DIR/region.png`` / ``.svg`` (inner and outer polygons).

Exit codes: 0 non-empty region, 1 empty (proven: no gain of the box works), 2 bad input,
3 undecided (no gain certified within the budget, none proven impossible).
"""

from __future__ import annotations

import json
import shlex
import sys
import time
from pathlib import Path

import click

from ._implementation import implementation_options, with_implementation
from ._options import (
    TIGHTNESS, TIME_BUDGET, WORKERS, Real, Whole, complete_config, default_out, detail, headline,
    output_options, progress_enabled,
)

__all__ = ["command", "region_figure"]


def region_figure(doc: dict, path: Path) -> tuple[Path, Path]:
    """Draw a region certificate document in the chart's axes (beta on x, alpha on y, as
    ``cbfcert chart``): the report's figure :func:`reports.draw_region` at print size, with
    the certified polygon, the outer bound, the falsified gains and the configuration's own
    gains. Writes ``<path>.png`` and ``<path>.svg``."""
    from reports import configured_gains, draw_region, region_axes

    x, y = region_axes(doc["axes"])
    gains = configured_gains(doc)
    point = (float(gains[x]), float(gains[y])) if x in gains and y in gains else None
    return draw_region(doc, Path(path), point=point)


def _frac(text: str):
    from fractions import Fraction

    return Fraction(text)


@click.command("region")
@click.argument("config", metavar="CONFIG", shell_complete=complete_config)
@implementation_options
@click.option("--axes", "axes_text", default="alpha,beta", show_default=True,
              help="Two of alpha, beta, alpha_cc, gamma; the other gains stay as in CONFIG.")
@click.option("--range", "ranges", multiple=True, metavar="NAME=LO:HI",
              help="Box of an axis [1/s], e.g. --range alpha=0:2 (ccc.alpha=0:2 too). "
                   "Default: alpha, beta, alpha_cc 0:2; gamma 0.05:2.")
@click.option("--tightness", default=0.98, show_default=True, type=TIGHTNESS,
              help="Refine until area(inner)/area(outer) reaches this.")
@click.option("--time-budget", default=60.0, show_default=True, type=TIME_BUDGET, help="Wall-clock budget [s].")
@click.option("--min-vertices", default=0, show_default=True, type=Whole(0, 10000),
              help="Keep refining until the inner polygon has this many certified vertices.")
@click.option("--workers", default=2, show_default=True, type=WORKERS, help="Engine processes (1 = in-process).")
@click.option("--call-budget", default=10.0, show_default=True, type=Real(0, 86400, lo_open=True, unit="s"),
              help="Prover budget per engine call [s].")
@click.option("--out", "out_dir", default=None, metavar="DIR",
              help="Directory for region.json and region.png. Default: out/<name>/region.")
@click.option("--pdf", is_flag=True, help="Also write report.md and report.pdf (typst, offline).")
@output_options()
def command(config: str, axes_text: str, ranges: tuple[str, ...], tightness: float, time_budget: float,
            min_vertices: int, workers: int, call_budget: float, out_dir: str | None, as_json: bool, pdf: bool = False, implementation: dict | None = None) -> int:
    """Certify a convex region of gains of CONFIG's CCC (inner polygon) and bound it (outer polygon)."""
    from controllers.errors import ConfigError

    from ..certificate import write_certificate
    from ..config import load_config
    from ..region_certificate import region_certificate
    from ..regions import check_convexity, compute_region, parse_axes, parse_range, region_box

    from ..robust import with_common_lag_window

    # under lag: one window for the whole box, stated in every vertex certificate
    cfg = with_common_lag_window(with_implementation(load_config(config), implementation or {}))
    axes = parse_axes(axes_text)
    rng = dict(parse_range(r) for r in ranges)
    box = region_box(axes, rng)
    if not 0 < tightness <= 1:
        raise ConfigError(f"--tightness = {tightness}: must be in (0, 1]")
    if workers < 1:
        raise ConfigError(f"--workers = {workers}: must be >= 1")
    check_convexity(cfg, axes)  # bad input is reported before the output directory is made
    from controllers.files import check_output_dir

    out = check_output_dir(Path(out_dir) if out_dir else default_out(cfg.name, "region"))
    progress = None
    prog = None
    if progress_enabled(as_json):
        from rich.console import Console
        from rich.progress import Progress

        prog = Progress(console=Console(stderr=True), transient=True)
        task = prog.add_task("region", total=1.0)

        def progress(phase: str, tight: float, n: int) -> None:
            prog.update(task, completed=min(tight / tightness, 1.0),
                        description=f"{phase}: tightness {tight:.4f}, {n} vertices")

        prog.start()
    t0 = time.perf_counter()
    try:
        result = compute_region(cfg, axes, box, tightness=tightness, time_budget=time_budget,
                                workers=workers, call_budget=call_budget, min_vertices=min_vertices,
                                progress=progress)
    finally:
        if prog is not None:
            prog.stop()
    cmd = "cbfcert " + " ".join(shlex.quote(a) for a in sys.argv[1:]) if sys.argv else ""
    doc = region_certificate(result, command=cmd)
    path = out / "region.json"
    write_certificate(doc, path)
    files = [path, *region_figure(doc, out / "region")]
    if pdf:
        from reports import render_report

        written = render_report(doc, out, formats=("md", "pdf"), base_dir=out)
        files += [written[k] for k in ("md", "pdf") if k in written]
    seconds = time.perf_counter() - t0
    if as_json:
        click.echo(json.dumps({
            "empty": result.empty,
            "inner": [[float(x), float(y)] for x, y in result.inner],
            "outer": [[float(x), float(y)] for x, y in result.outer],
            "tightness": float(result.tightness),
            "seconds": round(seconds, 3),
            "certificate": str(path),
            "files": [str(f) for f in files],
        }))
    else:
        st = result.stats
        headline(f"{config}: region over ({axes[0]}, {axes[1]}) is {result.status.value.upper()} "
                 f"({seconds:.1f} s, {st['engine_calls']} engine calls)")
        for key, value in sorted(st.items()):  # --verbose: the search's counters and timings
            detail(f"  {key}: {value:.3f}" if isinstance(value, float) else f"  {key}: {value}")
        if result.empty:
            click.echo(f"  {result.empty_reason}")
        else:
            click.echo(f"  inner polygon: {len(result.vertices)} engine-certified vertices, area "
                       f"{float(result.inner_area):.6g}")
            click.echo(f"  outer polygon: {len(result.outer)} vertices from {len(result.cuts)} exact cuts, area "
                       f"{float(result.outer_area):.6g}")
            click.echo(f"  tightness area(inner)/area(outer) = {float(result.tightness):.4f}")
            for x, y in result.inner:
                click.echo(f"    {axes[0]} = {float(x):.6g}, {axes[1]} = {float(y):.6g}")
        for note in result.notes:
            click.echo(f"  note: {note}")
        click.echo(f"  certificate: {path}")
        click.echo(f"  figure:      {out / 'region.png'}")
        if pdf:
            click.echo("  report:      " + ", ".join(str(f) for f in files if f.suffix in (".md", ".pdf")))
    return result.status.exit_code
