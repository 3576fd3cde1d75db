"""``cbfcert sweep CONFIG --over kappa=0.1:0.9:17 --over h_st=2:10:9``: a grid of certifications.

Each grid point is ``config_with(CONFIG, **point)``; the task is the engine verdict there or,
with ``--axes``, the certified region over two gains (its inner area). Results stream to
``DIR/sweep.jsonl`` (one JSON line per point, durable per line, ``--resume`` continues an
interrupted sweep), a progress bar goes to stderr, and ``DIR/sweep.png``/``.svg`` is the
heat map (verdicts, or inner areas). In ``(h_st, kappa)`` the certified set is not convex
(docs/regions.md#sweeps-over-non-convex-parameters), hence a sweep rather than a region.

Exit codes: 0 the sweep finished, 2 bad input, 1 a task failed.
"""

from __future__ import annotations

import functools
import time
from fractions import Fraction
from pathlib import Path

import click

from ._implementation import implementation_options, with_implementation
from ._options import TIGHTNESS, TIME_BUDGET, WORKERS, Real, Whole

__all__ = ["command", "sweep_task"]


def sweep_task(point: dict, *, config_text: str, axes: tuple[str, str] | None = None,
               box: tuple | None = None, time_budget: float = 60.0, tightness: float = 0.95) -> dict:
    """One sweep point (top-level, so process pools and Dask can pickle it).

    Parameters
    ----------
    point : dict
        Parameter overrides (``config_with`` names), exact values.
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

    from ..config import config_with, parse_config

    base = parse_config(config_text, source="sweep base configuration")
    cfg = config_with(base, **point)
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


def _heatmap(records: list[dict], axes_names: list[str], values_of, path: Path, *, title: str,
             value_label: str | None) -> None:
    from reports.charts import heatmap

    from ..sweep import value_text

    xs = sorted({Fraction(r["point"][axes_names[0]]) for r in records})
    if len(axes_names) > 1:
        ys = sorted({Fraction(r["point"][axes_names[1]]) for r in records})
    else:
        ys = [Fraction(0)]
    grid = [[None for _ in xs] for _ in ys]
    for r in records:
        if "result" not in r:
            continue
        ix = xs.index(Fraction(r["point"][axes_names[0]]))
        iy = ys.index(Fraction(r["point"][axes_names[1]])) if len(axes_names) > 1 else 0
        grid[iy][ix] = values_of(r["result"])
    heatmap(path, x_values=[value_text(x) for x in xs], y_values=[value_text(y) for y in ys], values=grid,
            x_name=axes_names[0], y_name=axes_names[1] if len(axes_names) > 1 else "",
            title=title, value_label=value_label, annotate=len(xs) * len(ys) <= 64)


@click.command("sweep")
@click.argument("config", metavar="CONFIG")
@implementation_options
@click.option("--over", "overs", multiple=True, required=True, metavar="NAME=START:STOP:COUNT",
              help="A sweep axis (repeatable): name=start:stop:count, name=v1,v2,... or name=value.")
@click.option("--axes", "axes_text", default=None,
              help="Per point, compute the certified region over these two gains (e.g. alpha,beta).")
@click.option("--range", "ranges", multiple=True, metavar="NAME=LO:HI", help="Region box (with --axes).")
@click.option("--executor", type=click.Choice(["local", "dask"]), default="local", show_default=True)
@click.option("--scheduler", default=None, metavar="ADDRESS", help="Dask scheduler address (--executor dask).")
@click.option("--workers", default=2, show_default=True, type=WORKERS, help="Worker processes.")
@click.option("--time-budget", default=60.0, show_default=True, type=TIME_BUDGET,
              help="Per point: engine budget, or region budget with --axes [s].")
@click.option("--tightness", default=0.95, show_default=True, type=TIGHTNESS,
              help="Region tightness per point (with --axes).")
@click.option("--out", "out_dir", default=None, metavar="DIR", help="Default: out/<config name>-sweep.")
@click.option("--resume", is_flag=True, help="Continue the sweep in DIR/sweep.jsonl.")
@click.option("--overwrite", is_flag=True, help="Start afresh even if DIR/sweep.jsonl holds results.")
def command(config: str, overs: tuple[str, ...], axes_text: str | None, ranges: tuple[str, ...],
            executor: str, scheduler: str | None, workers: int, time_budget: float, tightness: float,
            out_dir: str | None,
            resume: bool, overwrite: bool, implementation: dict | None = None) -> int:
    """Certify CONFIG at every point of a parameter grid; stream results; draw a heat map."""
    from controllers.errors import ConfigError

    import difflib

    from controllers.errors import CbfcertError
    from controllers.exact import fraction_str

    from ..config import config_with, load_config, override_names
    from ..exit_codes import Interrupted
    from ..regions import check_convexity, parse_axes, parse_range, region_box
    from ..sweep import SweepError, grid, parse_over, run_sweep, value_text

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
    axes_list = [parse_over(o) for o in overs]
    points = grid(axes_list)
    names = [a[0] for a in axes_list]
    sweepable = [n for n in override_names() if n not in ("name", "rho")]
    for name, values in axes_list:  # bad names and values are bad input, found before any work
        if name not in sweepable:
            close = difflib.get_close_matches(name, sweepable, n=3, cutoff=0.7)
            raise ConfigError(f"--over {name}=...: unknown parameter"
                              + (f"; did you mean {', '.join(map(repr, close))}?" if close else "")
                              + f" (parameters: {', '.join(sweepable)})")
        for value in values:
            try:
                config_with(cfg, **{name: value})
            except CbfcertError as err:
                shown = fraction_str(value)
                if len(shown) > 30:
                    try:
                        shown = f"{float(value):.6g}"
                    except OverflowError:
                        shown = "1e+308 or more"
                raise ConfigError(f"--over {name}={shown}: {err}") from None
    axes = box = None
    if axes_text is not None:
        axes = parse_axes(axes_text)
        box = region_box(axes, dict(parse_range(r) for r in ranges))
        clash = set(axes) & set(names)
        if clash:
            raise ConfigError(f"--over {sorted(clash)[0]}: also a region axis (--axes {axes_text}); sweep other parameters")
        from ..robust import with_common_lag_window

        check_convexity(with_common_lag_window(cfg), axes)  # each point's region fixes its window
    elif ranges:
        raise ConfigError("--range: only used with --axes (the region box)")
    from controllers.files import check_output_dir

    out = check_output_dir(Path(out_dir) if out_dir else Path("out") / f"{cfg.name}-sweep")
    path = out / "sweep.jsonl"
    if path.exists() and path.stat().st_size > 0 and not (resume or overwrite):
        raise ConfigError(f"--out {out}: {path} already holds sweep results; pass --resume to "
                          "continue that sweep or --overwrite to start again")
    # what identifies this sweep: a --resume of another one is refused, saying what differs
    header = {
        "config": {"name": cfg.name, "sha256": cfg.sha256},
        "grid": [[name, [value_text(x, name) for x in values]] for name, values in axes_list],
        "task": {"mode": "region" if axes is not None else "verdict",
                 "axes": None if axes is None else list(axes),
                 "box": None if box is None else [[fraction_str(x) for x in r] for r in box],
                 "time_budget": time_budget,
                 "tightness": tightness if axes is not None else None},
    }
    task = functools.partial(sweep_task, config_text=cfg.source_text, axes=axes, box=box,
                             time_budget=time_budget, tightness=tightness)
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    console = Console(stderr=True)
    t0 = time.perf_counter()
    with Progress(TextColumn("[bold]sweep"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                  TextColumn("{task.description}"), console=console, transient=False,
                  disable=not console.is_terminal) as prog:
        bar = prog.add_task("", total=len(points))

        def progress(done: int, total: int, rec: dict) -> None:
            res = rec.get("result") or {}
            prog.update(bar, completed=done, description=f"{rec['key']}: {res.get('verdict', res.get('status', 'error'))}")

        try:
            records = run_sweep(task, points, path, executor=executor, workers=workers, scheduler=scheduler,
                                resume=resume, overwrite=overwrite, progress=progress, header=header)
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
    if len(names) <= 2:
        _heatmap(records, names, values_of, out / "sweep", title=title, value_label=label)
    counts: dict[str, int] = {}
    for r in records:
        key = "error" if "result" not in r else str(values_of(r["result"])) if axes is None else r["result"]["status"]
        counts[key] = counts.get(key, 0) + 1
    click.echo(f"{config}: {len(records)} points in {time.perf_counter() - t0:.1f} s: "
               + ", ".join(f"{k} {n}" for k, n in sorted(counts.items())))
    click.echo(f"  results: {path}")
    if len(names) <= 2:
        click.echo(f"  heat map: {out / 'sweep.png'}")
    else:
        click.echo("  heat map: not drawn (more than two --over axes)")
    return 0
