"""``cbfcert sweep CONFIG --over kappa=0.1:0.9:17 --over rho.T=1:3:5``: a grid of certifications.

An axis is any entry of the parameter file, ``table.key`` (:mod:`verify.sweep_axes`: the rho
parameters, the CCC variant, limits, domain bounds as ``domain.v.lo``, gains ...). Each grid
point is CONFIG with those entries set (``verify.sweep_axes.config_at``); the task is the engine verdict there or,
with ``--axes``, the certified region over two gains (its inner area). Results stream to
``DIR/sweep.jsonl`` (one JSON line per point, durable per line, ``--resume`` continues an
interrupted sweep), progress goes to stderr, and ``DIR/sweep.png``/``.svg`` is the
heat map (verdicts, or inner areas). In ``(h_st, kappa)`` the certified set is not convex
(docs/regions.md#sweeps-over-non-convex-parameters), hence a sweep rather than a region.

Exit codes: 0 the sweep finished, 2 bad input, 1 a task failed.
"""

from __future__ import annotations

import functools
import time
from pathlib import Path

import click

from ._implementation import implementation_options, with_implementation
from ._options import (
    TIGHTNESS, TIME_BUDGET, WORKERS, default_out, detail, headline, output_options, progress,
    complete_config, complete_over,
)

__all__ = ["command", "sweep_task"]


def sweep_task(point: dict, *, config_text: str, axes: tuple[str, str] | None = None,
               box: tuple | None = None, time_budget: float = 60.0, tightness: float = 0.95) -> dict:
    """One sweep point (top-level, so process pools and Dask can pickle it).

    Parameters
    ----------
    point : dict
        ``{table.key: value}`` (:mod:`verify.sweep_axes`): exact Fractions, words (a CCC
        variant) or ``"inf"`` (no limit).
    config_text : str
        The base configuration's TOML text.
    axes, box : optional
        With axes: compute the region over them in ``box`` (exact ``((lo, hi), (lo, hi))``).
    time_budget : float
        Engine budget (verdict) or region budget [s].

    Returns
    -------
    dict
        Verdict mode: ``verdict``, ``seconds``, ``counterexample`` (exact strings or null).
        Region mode: ``status``, ``inner_area``, ``outer_area``, ``tightness``, ``vertices``,
        ``seconds``, ``empty_reason``.
    """
    from controllers.exact import fraction_str

    from ..config import parse_config
    from ..sweep_axes import config_at

    base = parse_config(config_text, source="sweep base configuration")
    cfg = config_at(base, point)
    t0 = time.perf_counter()
    if axes is None:
        from ..engine import certify

        res = certify(cfg, time_budget=time_budget)
        cx = res.counterexample
        return {"verdict": res.verdict.value, "seconds": round(time.perf_counter() - t0, 4),
                "counterexample": None if cx is None else
                {k: fraction_str(getattr(cx, k)) for k in ("h", "v", "v1", "a1", "margin")}}
    from ..regions import compute_region

    r = compute_region(cfg, axes, box, tightness=tightness, time_budget=time_budget, workers=1)
    return {"status": r.status.value, "inner_area": float(r.inner_area), "outer_area": float(r.outer_area),
            "tightness": float(r.tightness), "vertices": len(r.vertices),
            "inner": [[float(x), float(y)] for x, y in r.inner],
            "seconds": round(time.perf_counter() - t0, 4), "empty_reason": r.empty_reason}


def _heatmap(records: list[dict], axes_list: list, values_of, path: Path, *, title: str,
             value_label: str | None) -> None:
    from reports.charts import heatmap

    from ..sweep import value_text
    from ..sweep_axes import axis_value_text

    xs = [value_text(x) for x in axes_list[0].values]
    ys = [value_text(y) for y in axes_list[1].values] if len(axes_list) > 1 else [None]
    grid = [[None for _ in xs] for _ in ys]
    for r in records:
        if "result" not in r:
            continue
        ix = xs.index(r["point"][axes_list[0].key])
        iy = ys.index(r["point"][axes_list[1].key]) if len(axes_list) > 1 else 0
        grid[iy][ix] = values_of(r["result"])
    heatmap(path, x_values=[axis_value_text(x) for x in axes_list[0].values],
            y_values=[axis_value_text(y) for y in axes_list[1].values] if len(axes_list) > 1 else ["0"],
            values=grid, x_name=axes_list[0].key, y_name=axes_list[1].key if len(axes_list) > 1 else "",
            title=title, value_label=value_label, annotate=len(xs) * len(ys) <= 64)


@click.command("sweep")
@click.argument("config", metavar="CONFIG", shell_complete=complete_config)
@implementation_options
@click.option("--over", "overs", multiple=True, required=True, metavar="KEY=VALUES", shell_complete=complete_over,
              help="A sweep axis (repeatable): table.key of the parameter file (rho.T, ccc.variant, "
                   "limits.max_accel, domain.closing_max, domain.v.lo; a bare key such as T when one "
                   "table has it) = lo:hi:n, v1,v2,... or one value.")
@click.option("--axes", "axes_text", default=None,
              help="Per point, compute the certified region over these two gains (e.g. alpha,beta). "
                   "Default: the engine verdict per point.")
@click.option("--range", "ranges", multiple=True, metavar="NAME=LO:HI",
              help="Region box of a gain (with --axes) [1/s], e.g. alpha=0:2.")
@click.option("--executor", type=click.Choice(["local", "dask"]), default="local", show_default=True,
              help="Where the points run: local processes or a Dask cluster.")
@click.option("--scheduler", default=None, metavar="ADDRESS",
              help="Dask scheduler address (--executor dask). Default: a local cluster.")
@click.option("--workers", default=2, show_default=True, type=WORKERS, help="Worker processes.")
@click.option("--time-budget", default=60.0, show_default=True, type=TIME_BUDGET,
              help="Per point: engine budget, or region budget with --axes [s].")
@click.option("--tightness", default=0.95, show_default=True, type=TIGHTNESS,
              help="Region tightness per point (with --axes).")
@click.option("--out", "out_dir", default=None, metavar="DIR",
              help="Output directory. Default: out/<name>/sweep.")
@click.option("--resume", is_flag=True, help="Continue the sweep in DIR/sweep.jsonl.")
@click.option("--overwrite", is_flag=True, help="Start afresh even if DIR/sweep.jsonl holds results.")
@click.option("--pdf", is_flag=True, help="Also write report.md and report.pdf of DIR/sweep.jsonl.")
@output_options()
def command(config: str, overs: tuple[str, ...], axes_text: str | None, ranges: tuple[str, ...],
            executor: str, scheduler: str | None, workers: int, time_budget: float, tightness: float,
            out_dir: str | None, resume: bool, overwrite: bool, pdf: bool = False, as_json: bool = False,
            implementation: dict | None = None) -> int:
    """Certify CONFIG at every point of a grid over any parameters of the file; stream results; draw a map."""
    import json

    from controllers.errors import ConfigError
    from controllers.exact import fraction_str

    from ..config import load_config
    from ..exit_codes import Interrupted
    from ..regions import check_convexity, parse_axes, parse_range, region_box
    from ..sweep import SweepError, grid, run_sweep, value_text
    from ..sweep_axes import check_axes, parse_axis

    cfg = with_implementation(load_config(config), implementation or {})
    if resume and overwrite:
        raise ConfigError("--resume and --overwrite: choose one (continue the sweep, or start again)")
    if scheduler is not None and executor != "dask":
        raise ConfigError(f"--scheduler {scheduler}: only used with --executor dask")
    if executor == "dask":
        try:
            import distributed  # noqa: F401
        except ImportError:
            raise ConfigError("--executor dask: the 'distributed' package is not installed; "
                              "pip install 'cbfcert[dask]' or use --executor local") from None
    # bad keys and values are bad input, found before any work (exit code 2)
    axes_list = [parse_axis(cfg, o) for o in overs]
    seen: dict[str, str] = {}
    for o, a in zip(overs, axes_list):
        if a.key in seen:
            raise ConfigError(f"--over {o}: {a.key} is already an axis (--over {seen[a.key]}); "
                              "give each parameter once")
        seen[a.key] = o
    with progress("sweep: checking the grid", as_json=as_json):  # ~1 ms a point
        check_axes(cfg, axes_list)
    points = grid([(a.key, list(a.values)) for a in axes_list])
    names = [a.key for a in axes_list]
    axes = box = None
    if axes_text is not None:
        axes = parse_axes(axes_text)
        box = region_box(axes, dict(parse_range(r) for r in ranges))
        region_keys = {("cbf." if ax == "gamma" else "ccc.") + ax for ax in axes}
        clash = region_keys & set(names)
        if clash:
            raise ConfigError(f"--over {sorted(clash)[0]}: also a region axis (--axes {axes_text}); "
                              "sweep other parameters")
        from ..robust import with_common_lag_window

        check_convexity(with_common_lag_window(cfg), axes)  # each point's region fixes its window
    elif ranges:
        raise ConfigError("--range: only used with --axes (the region box)")
    from controllers.files import check_output_dir

    out = check_output_dir(Path(out_dir) if out_dir else default_out(cfg.name, "sweep"))
    path = out / "sweep.jsonl"
    if path.exists() and path.stat().st_size > 0 and not (resume or overwrite):
        raise ConfigError(f"--out {out}: {path} already holds sweep results; pass --resume to "
                          "continue that sweep or --overwrite to start again")
    # what identifies this sweep: a --resume of another one is refused, saying what differs
    header = {
        "config": {"name": cfg.name, "sha256": cfg.sha256},
        "grid": [[a.key, [value_text(x, a.key) for x in a.values]] for a in axes_list],
        "task": {"mode": "region" if axes is not None else "verdict",
                 "axes": None if axes is None else list(axes),
                 "box": None if box is None else [[fraction_str(x) for x in r] for r in box],
                 "time_budget": time_budget,
                 "tightness": tightness if axes is not None else None},
    }
    task = functools.partial(sweep_task, config_text=cfg.source_text, axes=axes, box=box,
                             time_budget=time_budget, tightness=tightness)
    t0 = time.perf_counter()
    with progress("sweep", total=len(points), as_json=as_json) as bar:

        def on_point(done: int, total: int, rec: dict) -> None:
            res = rec.get("result") or {}
            outcome = res.get("verdict", res.get("status", "error"))
            bar.update(done, description=f"{rec['key']}: {outcome}")
            if not as_json:
                detail(f"  {rec['key']}: {outcome}"
                       + (f" ({res['seconds']:.2f} s)" if isinstance(res.get("seconds"), (int, float)) else ""))

        try:
            records = run_sweep(task, points, path, executor=executor, workers=workers, scheduler=scheduler,
                                resume=resume, overwrite=overwrite, progress=on_point, header=header)
        except KeyboardInterrupt as exc:
            import shlex

            words = ["cbfcert", "sweep", config, *(f"--over={o}" for o in overs)]
            if axes_text is not None:
                words += [f"--axes={axes_text}", *(f"--range={r}" for r in ranges), f"--tightness={tightness!r}"]
            words += [f"--time-budget={time_budget!r}", f"--workers={workers}", f"--executor={executor}",
                      f"--out={out}", "--resume"]
            again = " ".join(shlex.quote(w) for w in words)
            reason = exc.reason if isinstance(exc, Interrupted) else "interrupted"
            raise Interrupted(reason, hint=f"the finished points are in {path}; continue with: "
                                           f"{again}") from None
        except SweepError as err:
            click.echo(f"error: {err}", err=True)
            return 1
    if axes is None:
        values_of, label, title = (lambda r: r["verdict"]), None, f"{cfg.name}: engine verdict"
    else:
        values_of = lambda r: r["inner_area"]  # noqa: E731
        label = f"certified area in ({axes[0]}, {axes[1]}) [1/s^2]"
        title = f"{cfg.name}: certified region area"
    files = [path]
    if len(names) <= 2:
        _heatmap(records, axes_list, values_of, out / "sweep", title=title, value_label=label)
        files += [out / "sweep.png", out / "sweep.svg"]
    if pdf:
        from reports import load_result, render_report

        written = render_report(load_result(path), out, formats=("md", "pdf"), base_dir=out,
                                config_path=cfg.path)
        files += [written[k] for k in ("md", "pdf") if k in written]
    counts: dict[str, int] = {}
    for r in records:
        key = "error" if "result" not in r else str(values_of(r["result"])) if axes is None else r["result"]["status"]
        counts[key] = counts.get(key, 0) + 1
    seconds = time.perf_counter() - t0
    if as_json:
        click.echo(json.dumps({
            "points": len(records), "counts": dict(sorted(counts.items())),
            "axes": [{"key": a.key, "values": [value_text(x, a.key) for x in a.values]} for a in axes_list],
            "mode": header["task"]["mode"], "seconds": round(seconds, 3),
            "results": str(path), "files": [str(f) for f in files]}))
        return 0
    headline(f"{config}: {len(records)} points in {seconds:.1f} s: "
             + ", ".join(f"{k} {n}" for k, n in sorted(counts.items())))
    click.echo(f"  results: {path}")
    if len(names) <= 2:
        click.echo(f"  heat map: {out / 'sweep.png'}")
    else:
        click.echo("  heat map: not drawn (more than two --over axes)")
    if pdf:
        click.echo("  report: " + ", ".join(str(f) for f in files if f.suffix in (".md", ".pdf")))
    return 0
