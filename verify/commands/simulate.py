"""``cbfcert simulate SCENARIO --config CONFIG``: run one scenario file, summarise and plot it.

Exit codes: 0 no violation, 1 violation (b < -tol inside D after starting in C), 2 bad input.
"""

from __future__ import annotations

import json
from pathlib import Path

import click

from ._options import default_out, headline, output_options, complete_config

__all__ = ["command"]


@click.command("simulate")
@click.argument("scenario", metavar="SCENARIO")
@click.option("--config", "config_path", shell_complete=complete_config, default=None, metavar="CONFIG",
              help="Parameter file (TOML) or preset name. Required unless SCENARIO embeds one.")
@click.option("--out", "out_dir", default=None, metavar="DIR",
              help="Output directory for <name>.png, <name>.npz (trace) and <name>.summary.json "
                   "Default: out/<name>/simulate.")
@click.option("--pdf", is_flag=True, help="Also write report.md and report.pdf of DIR/<name>.summary.json.")
@output_options("Print the summary as one JSON object (with the 'files' written).")
def command(scenario: str, config_path: str | None, out_dir: str | None, pdf: bool = False,
            as_json: bool = False) -> int:
    """Simulate SCENARIO (docs/scenario-format.md) in closed loop with the safety filter and plot it."""
    import numpy as np  # here, not at import: `cbfcert --help` loads every command module

    from controllers.errors import ScenarioError

    from ..config import load_config
    from ..scenario import load_scenario
    from ..simulator import simulate
    from ..stress import describe_result, describe_scenario, plot_run

    sc = load_scenario(scenario)
    if config_path is not None:
        cfg = load_config(config_path)
    elif sc.config is not None:
        cfg = sc.config.load()
    else:
        raise ScenarioError(f"{scenario}: no embedded configuration; pass --config CONFIG")
    from controllers.files import atomic_output, atomic_write_text, check_output_dir

    out = check_output_dir(Path(out_dir) if out_dir else default_out(cfg.name, "simulate"))
    res = simulate(cfg, [sc], record=True)
    summary = res.summary(0)
    stem = Path(scenario).stem
    png = plot_run(cfg, sc, out / f"{stem}.png", result=res, title=f"{cfg.name}: {sc.name or stem}")
    tr = res.trace.row(0)
    with atomic_output(out / f"{stem}.npz") as tmp:
        np.savez_compressed(tmp, **tr)
    atomic_write_text(out / f"{stem}.summary.json",
                      json.dumps({**summary, "config": cfg.name, "scenario": str(scenario)}, indent=2) + "\n")
    files = [png, png.with_suffix(".svg"), out / f"{stem}.npz", out / f"{stem}.summary.json"]
    files = [f for f in files if f.exists()]
    if pdf:
        from reports import load_result, render_report

        written = render_report(load_result(out / f"{stem}.summary.json"), out, formats=("md", "pdf"),
                                base_dir=out, config_path=cfg.path)
        files += [written[k] for k in ("md", "pdf") if k in written]
    if as_json:
        click.echo(json.dumps({**summary, "config": cfg.name, "plot": str(png),
                               "files": [str(f) for f in files]}))
    else:
        click.echo(f"cbfcert simulate {scenario} (config {cfg.name})")
        for line in describe_scenario(sc):
            click.echo(f"  - {line}")
        headline("  " + describe_result(summary))
        share = ", ".join(f"{k} {100 * v:.0f} %" for k, v in summary["active_share"].items())
        click.echo(f"  energy w = {summary['energy']:.4g} J/kg (eq:energy); active: {share}")
        click.echo("wrote " + ", ".join(str(f) for f in files if f.suffix != ".svg"))
    return 1 if summary["violated"] else 0
