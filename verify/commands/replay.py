"""``cbfcert replay SCENARIO``: re-simulate a scenario written by ``cbfcert stress`` exactly.

Exit codes: 0 no violation, 1 violation (b < -tol inside D) or the scenario did not
reproduce its recorded ``expected.min_b``, 2 bad input.
"""

from __future__ import annotations

import json
from pathlib import Path

import click

from ._options import headline, output_options, complete_config

__all__ = ["command"]


@click.command("replay")
@click.argument("scenario", metavar="SCENARIO")
@click.option("--config", "config_path", shell_complete=complete_config, default=None, metavar="CONFIG",
              help="Use this parameter file (or preset name) instead of the one embedded in SCENARIO. "
                   "Default: the embedded one.")
@click.option("--out", "out_dir", default=None, metavar="DIR",
              help="Also plot the run to DIR/<name>.png. Default: no plot (nothing is written).")
@output_options("Print the run's summary as one JSON object (with the 'files' written).")
def command(scenario: str, config_path: str | None, out_dir: str | None, as_json: bool) -> int:
    """Re-simulate a scenario file exactly and compare with its recorded min_b.

    SCENARIO is e.g. DIR/scenario.json written by `cbfcert stress` (configuration embedded).
    """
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
        raise ScenarioError(
            f"{scenario}: no embedded configuration (key config); pass --config CONFIG"
        )
    if out_dir is not None:
        from controllers.files import check_output_dir

        check_output_dir(out_dir)  # before the simulation
    res = simulate(cfg, [sc], record=out_dir is not None)
    summary = res.summary(0)
    reproduced = None
    if sc.expected is not None:
        exp = sc.expected.min_b
        got = summary["min_b"]
        reproduced = (exp is None and got is None) or (exp is not None and got is not None and exp == got)
    files: list[Path] = []
    if out_dir is not None:
        stem = Path(scenario).stem
        png = plot_run(cfg, sc, Path(out_dir) / f"{stem}.png", result=res,
                       title=f"{cfg.name}: replay of {Path(scenario).name}")
        files = [f for f in (Path(png), Path(png).with_suffix(".svg")) if f.exists()]
    if as_json:
        click.echo(json.dumps({**summary, "config": cfg.name, "reproduced": reproduced,
                               "files": [str(f) for f in files]}))
    else:
        click.echo(f"cbfcert replay {scenario} (config {cfg.name})")
        for line in describe_scenario(sc):
            click.echo(f"  - {line}")
        headline("  " + describe_result(summary))
        if files:
            click.echo(f"wrote {files[0]}")
        if reproduced is True:
            click.echo(f"reproduced: min_b = {summary['min_b']!r} m, identical to the recorded value")
        elif reproduced is False:
            click.echo(f"NOT reproduced: min_b = {summary['min_b']!r} m, recorded {sc.expected.min_b!r} m",
                       err=True)
    if reproduced is False and config_path is None:
        return 1  # the scenario's claim (its recorded min_b) fails: FAILED, not bad input
    return 1 if summary["violated"] else 0
