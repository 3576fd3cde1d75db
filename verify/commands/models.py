"""``cbfcert models``: the registered critical-distance models, their parameters and sources."""

from __future__ import annotations

import json

import click

from ._options import output_options

__all__ = ["command"]


def _describe() -> list[dict[str, object]]:
    """One record per model: name, formula, source, parameters (name, unit, meaning, rule)."""
    import rho_models

    return [{k: m[k] for k in ("name", "formula", "source", "parameters")}
            for m in rho_models.describe_models()]


@click.command("models")
@output_options('Print {"models": [{"name", "formula", "source", "parameters"}, ...]}.')
def command(as_json: bool = False) -> int:
    """List the critical-distance models rho(v, v1) usable as [rho] model = "<name>"."""
    models = _describe()
    if as_json:
        click.echo(json.dumps({"models": models}))
        return 0
    from rich.console import Console
    from rich.markup import escape
    from rich.table import Table

    table = Table(title=escape('critical-distance models rho(v, v1) [m], for [rho] model = "<name>"'),
                  show_lines=True)
    table.add_column("model (source)")
    table.add_column("rho(v, v1) [m]")
    table.add_column(escape("parameters: name [unit] rule: meaning"))
    for m in models:
        params = "\n".join(
            escape(f"{p['name']} [{p['unit']}]" + (f" {p['rule']}" if p["rule"] else "")
                   + f": {p['meaning']}")
            for p in m["parameters"]  # type: ignore[union-attr]
        )
        head = f"[bold]{escape(str(m['name']))}[/bold]\n[dim]{escape(str(m['source']))}[/dim]"
        table.add_row(head, escape(str(m["formula"])), params or "-")
    Console().print(table)
    return 0
