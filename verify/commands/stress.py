"""``cbfcert stress CONFIG``: search for closed-loop scenarios that violate ``b >= 0`` (falsifier).

Exit codes: 0 no violation found, 1 a violation found (scenario written), 2 bad input.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import click

from ._implementation import implementation_options, with_implementation
from ._options import (
    Real, Whole, default_out, headline, output_options, progress_enabled, complete_config,
)

__all__ = ["command"]


@click.command("stress")
@click.argument("config", metavar="CONFIG", shell_complete=complete_config)
@click.option("--trials", default=200, show_default=True, type=Whole(1, 1_000_000),
              help="Hypothesis examples to try (each a batch of up to 8 scenarios).")
@click.option("--seed", default=0, show_default=True, type=Whole(0, 2**32 - 1), help="Seed of the search.")
@implementation_options
@click.option("--error-mode", type=click.Choice(["uniform", "worst"]), default="uniform", show_default=True,
              help="Measurement errors within the --error-* bounds: uniform in the box per sample, or "
                   "worst (the corner maximising the command per sample, or searched corner sequences).")
@click.option("--lag-start", type=click.Choice(["command", "zero"]), default="command", show_default=True,
              help="Actuator state at t = 0 under --lag: the first applied command (what the robust "
                   "certificate assumes) or 0.")
@click.option("--v2x-loss", default=0.0, show_default=True, type=Real(0, 1, hi_open=True), metavar="P",
              help="V2X packet-loss probability.")
@click.option("--v2x-period", default=0.0, show_default=True, type=Real(0, 10, unit="s"), metavar="T",
              help="V2X packet period [s] (0.1 = the paper's 10 Hz); 0 = every step.")
@click.option("--radar-range", default=None, type=Real(0, 10000, lo_open=True, unit="m"), metavar="R",
              help="Radar range [m]. Default: unlimited.")
@click.option("--model", type=click.Choice(["reduced", "full"]), default="reduced", show_default=True,
              help="Truck model: vdot = u, or eq:vehiclemodel2 with a compensating low-level controller.")
@click.option("--dt", default=0.05, show_default=True, type=Real(0, 1, lo_open=True, unit="s"),
              help="Simulation step [s].")
@click.option("--duration", default=20.0, show_default=True, type=Real(0, 3600, lo_open=True, unit="s"),
              help="Scenario length [s].")
@click.option("--tol", default=None, type=Real(0, 100, unit="m"),
              help="Violation tolerance on b [m]. Default: 0.02 + 2 dt (first-order integration).")
@click.option("--no-cut-ins", is_flag=True, help="Do not draw nCV cut-ins.")
@click.option("--out", "out_dir", default=None, metavar="DIR",
              help="Output directory: stress.json, scenario.json, scenario.png, .hypothesis/. "
                   "Default: out/<name>/stress.")
@click.option("--pdf", is_flag=True, help="Also write report.md and report.pdf of DIR/stress.json.")
@output_options()
def command(config: str, trials: int, seed: int, error_mode: str, lag_start: str, v2x_loss: float,
            v2x_period: float, radar_range: float | None, model: str, dt: float,
            duration: float, tol: float | None, no_cut_ins: bool, out_dir: str | None,
            as_json: bool, pdf: bool = False, implementation: dict | None = None) -> int:
    """Falsify the safety filter of CONFIG in closed-loop simulation (Hypothesis as a search engine).

    Scenarios start in the safe set C inside the domain D and the lead respects D; a
    violation is b = h - rho(v, v1) < -tol while the state stays in D. The minimal
    violating scenario is written to DIR/scenario.json (replay it with `cbfcert replay`)
    and plotted in DIR/scenario.png; a rerun replays it first from DIR/.hypothesis.

    The implementation (--dt-c, --lag, --v2x-delay, --error-h, --error-v, --error-v1) is
    the parameter file's [implementation] table, each given option overriding its key:
    the settings a robust certificate covers, simulated as docs/implementation.md assumes.
    """
    from controllers.errors import ConfigError

    from ..config import load_config
    from ..scenario import ErrorMode, LagStart, TruckModel
    from ..stress import StressOptions, describe_result, describe_scenario, plot_run, run_stress

    cfg = with_implementation(load_config(config), implementation or {})
    if trials < 1:
        raise ConfigError(f"--trials = {trials}: must be >= 1")
    if seed < 0:
        raise ConfigError(f"--seed = {seed}: must be >= 0")
    options = StressOptions.from_implementation(
        cfg.implementation,
        trials=trials, seed=seed, dt=dt, duration=duration,
        v2x_loss=v2x_loss, v2x_period=v2x_period,
        radar_range=math.inf if radar_range is None else radar_range,
        model=TruckModel(model), tol=tol, cut_ins=not no_cut_ins,
        error_mode=ErrorMode(error_mode), lag_start=LagStart(lag_start),
    )
    from controllers.files import check_output_dir

    out = check_output_dir(Path(out_dir) if out_dir else default_out(cfg.name, "stress"))

    progress = None
    bar = None
    if progress_enabled(as_json):
        from rich.console import Console
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

        bar = Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                       TimeElapsedColumn(), console=Console(stderr=True), transient=True)
        task = bar.add_task(f"stress {cfg.name}: searching", total=trials)

        def progress(phase: str, done: int) -> None:
            if phase == "shrinking":
                bar.update(task, description=f"stress {cfg.name}: violation found, shrinking",
                           completed=done, total=max(done, trials))
            else:
                bar.update(task, completed=done, total=max(done, trials))

        bar.start()
    try:
        result = run_stress(cfg, options, database_dir=out / ".hypothesis", progress=progress)
    finally:
        if bar is not None:
            bar.stop()

    scenario_path = None
    if result.violated:
        from ..scenario import save_scenario

        sc = result.scenario.with_(name=f"{cfg.name}-stress-violation",
                                   description=f"found by cbfcert stress --seed {seed} --trials {trials}")
        scenario_path = save_scenario(sc, out / "scenario.json")
        plot_run(cfg, sc, out / "scenario.png",
                 title=f"{cfg.name}: violation found by cbfcert stress (b = {result.min_b:.3g} m)")
    elif (out / "scenario.json").exists():
        (out / "scenario.json").unlink()  # a stale file from an earlier search would mislead
        if (out / "scenario.png").exists():
            (out / "scenario.png").unlink()

    files = _write_stress_document(cfg, options, result, out, scenario_path, pdf=pdf)
    if scenario_path is not None:
        files += [scenario_path, out / "scenario.png"]
    if as_json:
        doc = {
            "violated": result.violated,
            "min_b": result.min_b if math.isfinite(result.min_b) else None,
            "trials": result.trials,
            "scenario": str(scenario_path) if scenario_path is not None else None,
            "seconds": round(result.seconds, 3),
            "files": [str(f) for f in files],
        }
        click.echo(json.dumps(doc))
    else:
        head = (f"cbfcert stress {cfg.name}: {result.trials} trials ({result.scenarios} scenarios) "
                f"in {result.seconds:.1f} s, seed {seed}")
        click.echo(head)
        if result.violated:
            headline("VIOLATION: b < -tol inside D after starting in C. Shrunk scenario:")
            click.echo("  " + describe_result(result.summary))
            for line in describe_scenario(result.scenario):
                click.echo(f"  - {line}")
            click.echo(f"wrote {scenario_path} and {out / 'scenario.png'}")
            click.echo(f"replay: cbfcert replay {scenario_path}")
        else:
            best = f"{result.min_b:.4g} m" if math.isfinite(result.min_b) else "none (nothing checked)"
            headline(f"no violation found; smallest checked b = {best}; "
                     f"{result.left_domain} of {result.scenarios} scenarios left D "
                     "(samples after leaving D are not checked)")
        click.echo(f"result: {out / 'stress.json'}"
                   + "".join(f", {f}" for f in files[1:] if f.suffix in (".md", ".pdf")))
    sys.stdout.flush()
    return 1 if result.violated else 0


def _write_stress_document(cfg, options, result, out: Path, scenario_path, *, pdf: bool) -> list[Path]:
    """DIR/stress.json: the search's result as data (rendered by `cbfcert report`); returns
    the files written (stress.json, with ``pdf`` the reports)."""
    import dataclasses
    import datetime as _dt

    from ..certificate import canonical_digest, tool_versions, write_certificate
    from ..stress import describe_result, describe_scenario

    opts = {k: (v.value if hasattr(v, "value") else (None if isinstance(v, float) and not math.isfinite(v) else v))
            for k, v in dataclasses.asdict(options).items()}
    doc = {
        "kind": "stress",
        "schema_version": "1.0",
        "title": f"Closed-loop stress test: {cfg.name}",
        "created_utc": _dt.datetime.now(_dt.timezone.utc).replace(microsecond=0).isoformat(),
        "command": "cbfcert " + " ".join(sys.argv[1:]),
        "tool": tool_versions(),
        "config": {"name": cfg.name, "path": None if cfg.path is None else str(cfg.path), "sha256": cfg.sha256,
                   "text": cfg.source_text},
        "verdict": "violated" if result.violated else "no violation found",
        "options": opts,
        "violated": result.violated,
        "min_b": result.min_b if math.isfinite(result.min_b) else None,
        "trials": result.trials,
        "scenarios": result.scenarios,
        "left_domain": result.left_domain,
        "seconds": round(result.seconds, 3),
        "scenario": None if scenario_path is None else str(scenario_path),
        "scenario_in_words": ([describe_result(result.summary)] + list(describe_scenario(result.scenario))
                              if result.violated else []),
        "claim": ("This search simulates the implementation (sampling, actuator lag, bounded measurement "
                  "errors, V2X delay; also V2X loss, radar range and cut-ins when asked) and looks for "
                  "b = h - rho < -tol while the state stays in D. A certificate of the ideal loop does not "
                  "cover these effects; a robust certificate (docs/implementation.md) covers the "
                  "[implementation] settings it names."),
        "figures": ["scenario.png"] if result.violated else [],
    }
    doc["digest"] = canonical_digest(doc)  # `cbfcert report` refuses an edited file
    write_certificate(doc, out / "stress.json")
    files = [out / "stress.json"]
    if pdf:
        from reports import render_report

        written = render_report(doc, out, formats=("md", "pdf"), base_dir=out)
        files += [written[k] for k in ("md", "pdf") if k in written]
    return files
