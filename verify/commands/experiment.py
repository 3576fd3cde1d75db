"""``cbfcert experiment track|highway``: the paper's experiments in simulation.

Runs PCC alone, ACC/CCC behind the connected vehicle (CV) and the safety filter
``eq:safetyfilter`` behind the same CV on a bundled SYNTHETIC route with the full truck
model ``eq:vehiclemodel2`` (:mod:`verify.experiments`), ``--runs`` noisy repetitions each
plus one ideal run, and prints a table like ``tab:NPG_results`` / ``tab:Kentucky_results``
(final energy ``w``, saving vs CCC, finish time, minimum ``h`` and ``b = h - rho``, mean ±
std) with the paper's values beside it.

Writes ``DIR/experiment.json`` (``"kind": "experiment"``), ``DIR/traces.png`` + ``.svg``
(like ``fig:NPG_INT``: headway with ``rho``, speeds, controller outputs with the active one
shaded) and ``DIR/energy.png`` + ``.svg`` (``w(s)`` of the three runs); with ``--pdf`` also
``DIR/report.md`` and ``DIR/report.pdf`` (:func:`reports.render_report`).

Exit codes: 0 the paper's ordering holds (PCC and the filter use less energy than CCC on
average, and the ideal filter run keeps ``b >= 0``); 1 it does not; 2 bad input.
"""

from __future__ import annotations

import json
import shlex
from pathlib import Path

import click

from ._options import (
    Real, Verbosity, Whole, complete_config, complete_experiment, default_out, headline, output_options,
    progress, verbosity,
)

__all__ = ["command"]


def _print_table(result, doc: dict) -> None:
    from rich.console import Console
    from rich.markup import escape
    from rich.table import Table

    console = Console(width=170)
    spec = result.spec
    table = Table(title=f"{spec.title}\n({result.runs} noisy repetition(s) per controller, "
                        f"mean ± std; paper values beside)", title_justify="left")
    cols = list(doc["table"][0])
    for c in cols:
        table.add_column(escape(c), justify="left" if c == "controller" else "right",
                         style="dim" if c.startswith("paper") else None)
    for row in doc["table"]:
        table.add_row(*(escape(row[c]) for c in cols))
    console.print(table)
    names = spec.controller_names
    ideal = {r["controller"]: r["ideal"] for r in result.rows}
    parts = []
    for c in ("PCC", "CCC", "filter"):
        i = ideal[c]
        txt = f"{names[c]} w = {i['energy']:.0f} J/kg, t_f = {i['finish_time']:.1f} s"
        if i.get("saving") is not None:
            txt += f", saving {i['saving']:.1f} %"
        parts.append(txt)
    console.print("ideal run: " + "; ".join(parts))
    console.print(f"PCC budget t_max = {result.t_max:.1f} s ({result.t_max_rule}); "
                  f"optimal profile w* = {result.pcc_energy:.0f} J/kg")
    console.print(_verdict_line(result, markup=True))


def _verdict_line(result, *, markup: bool = False) -> str:
    """The experiment's verdict in one line (also all that ``--quiet`` prints)."""
    names = result.spec.controller_names
    verdict = "holds" if result.ordering_ok else "does NOT hold"
    if markup:
        verdict = f"[green]{verdict}[/green]" if result.ordering_ok else f"[red]{verdict}[/red]"
    return (f"ordering of the paper (PCC, filter < {names['CCC']}; ideal filter min b = "
            f"{result.min_b_filter:.3g} m >= 0): {verdict}")


@click.command("experiment")
@click.argument("name", metavar="track|highway", shell_complete=complete_experiment)
@click.option("--config", "config", shell_complete=complete_config, default=None, metavar="CONFIG",
              help="Parameter file (TOML) or preset name; needs a [pcc] section. "
                   "Default: the experiment's preset (track or highway).")
@click.option("--runs", type=Whole(0, 1000), default=8, show_default=True,
              help="Noisy repetitions per controller (the paper repeated each 8-10 times).")
@click.option("--seed", type=Whole(0, 2**32 - 1), default=0, show_default=True,
              help="Seed of the CV-profile variations and the sensor noise.")
@click.option("--dt", type=Real(0, 1, lo_open=True, unit="s"), default=None,
              help="Simulation step [s], a divisor of 0.1. Default: 0.05.")
@click.option("--out", "out_dir", default=None, metavar="DIR",
              help="Output directory. Default: out/<name>/experiment.")
@click.option("--pdf", "pdf", is_flag=True,
              help="Also render DIR/report.md and DIR/report.pdf (reports pipeline).")
@output_options('Print {"experiment", "rows", "ordering_ok", "min_b_filter", "seconds", "result", '
                '"files"}.')
def command(name: str, config: str | None, runs: int, seed: int, dt: float | None,
            out_dir: str | None, pdf: bool, as_json: bool = False) -> int:
    """Reproduce the paper's on-track (track) or highway (highway) experiment in simulation:
    PCC alone, ACC/CCC and the safety filter behind a CV, energy table and figures."""
    from ..experiments import experiment_document, get_experiment, plot_energy, plot_traces, run_experiment
    from ..config import load_config

    from controllers.files import atomic_write_text, check_output_dir

    spec = get_experiment(name)
    cfg = load_config(config if config is not None else spec.preset)
    out = check_output_dir(Path(out_dir) if out_dir is not None else default_out(cfg.name, "experiment"))
    with progress(f"experiment {spec.name}", as_json=as_json) as bar:
        result = run_experiment(spec, cfg, runs=runs, seed=seed, dt=dt,
                                progress=lambda phase: bar.update(description=phase))
        bar.update(description="figures")
        figs = [plot_traces(result, out / "traces.png"), plot_energy(result, out / "energy.png")]
    argv = ["cbfcert", "experiment", spec.name, "--runs", str(runs), "--seed", str(seed)]
    if config is not None:
        argv += ["--config", config]
    if dt is not None:
        argv += ["--dt", repr(dt)]
    doc = experiment_document(result, figures=[f.name for f in figs],
                              command=" ".join(shlex.quote(a) for a in argv))
    path = out / "experiment.json"
    atomic_write_text(path, json.dumps(doc, indent=2, allow_nan=False) + "\n")

    written = [path, *figs]
    if pdf:
        try:
            from reports import render_report
        except ImportError as err:  # the reports pipeline is optional here
            click.echo(f"warning: --pdf skipped: the reports pipeline is not importable ({err})",
                       err=True)
        else:
            files = render_report(doc, out, formats=("md", "pdf"), base_dir=out)
            written += [files[k] for k in ("md", "pdf") if k in files]

    if as_json:
        click.echo(json.dumps({"experiment": spec.name, "rows": doc["rows"],
                               "ordering_ok": result.ordering_ok,
                               "min_b_filter": doc["min_b_filter"], "seconds": result.seconds,
                               "result": str(path), "files": [str(p) for p in written]},
                              allow_nan=False))
    elif verbosity() is Verbosity.QUIET:
        headline(_verdict_line(result))
    else:
        _print_table(result, doc)
        click.echo("wrote " + ", ".join(str(p) for p in written))
    return 0 if result.ordering_ok else 1
