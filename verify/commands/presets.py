"""``cbfcert presets``: the shipped parameter files usable by name (``cbfcert certify track``)."""

from __future__ import annotations

import json

import click

from ._options import output_options

__all__ = ["command"]


@click.command("presets")
@output_options('Print {"presets": [{"name", "kind", "path", "summary"}, ...]}.')
def command(as_json: bool = False) -> int:
    """List the shipped presets and examples: a NAME here works wherever a CONFIG file is taken
    (certify, check-rho, region, sweep, chart, stress, simulate, replay, pcc, experiment),
    unless a file of that name exists in the working directory."""
    from ..shipped import shipped_files

    files = shipped_files()
    if as_json:
        click.echo(json.dumps({"presets": [
            {"name": f.name, "kind": f.kind.value, "path": str(f.path), "summary": f.summary}
            for f in files]}))
        return 0
    width = max(len(f.name) for f in files)
    for f in files:
        click.echo(f"{f.name:<{width}}  {f.kind.value:<7}  {f.summary}")
        click.echo(f"{'':<{width}}           {f.path}")
    return 0
