"""``cbfcert check-rho CONFIG``: is Assumption 1 (``ass:rho``, ``d rho/dv > 0``) true on the domain?

Exit codes: 0 proven, 1 refuted, 3 unknown, 2 bad input (see :mod:`verify.cli`).
"""

from __future__ import annotations

import json

import click

from controllers.exact import fraction_str

from ._options import headline, output_options, complete_config

__all__ = ["command"]

# the exit codes of verify.cli (not imported: verify.cli imports this module); by verdict value
# so that `cbfcert --help` does not import the exact machinery (sympy)
_EXIT = {"proven": 0, "refuted": 1, "unknown": 3}


def _range(r: tuple) -> str:
    return f"[{fraction_str(r[0])}, {fraction_str(r[1])}]"


@click.command("check-rho")
@click.argument("config", metavar="CONFIG", shell_complete=complete_config)
@output_options('Print one JSON object {"assumption1": {...}} instead of text.')
def command(config: str, as_json: bool = False) -> int:
    """Check Assumption 1: d rho/dv > 0 on the domain of CONFIG (a TOML parameter file, or a
    shipped name: cbfcert presets).

    Exit code 0 proven, 1 refuted (with an exact counterexample), 3 unknown, 2 bad input.
    """
    from ..assumption1 import check_assumption1
    from ..config import load_config

    cfg = load_config(config)
    result = check_assumption1(cfg.rho, cfg.domain)
    if as_json:
        click.echo(json.dumps({"assumption1": result.to_dict()}))
        return _EXIT[result.verdict.value]
    dom = cfg.domain
    where = f"v in {_range(dom.v)}, v1 in {_range(dom.v1)}"
    if dom.closing_max is not None:
        where += f", |v - v1| <= {fraction_str(dom.closing_max)}"
    headline(f"{config}: Assumption 1 (d rho/dv > 0 on {where} m/s): "
             f"{result.verdict.value.upper()}")
    click.echo(f"  rho       = {cfg.rho.expression()}   (model {cfg.rho.name!r})")
    click.echo(f"  d rho/dv  = {result.derivative}")
    if result.counterexample is not None:
        cv, cv1, val = result.counterexample
        click.echo(f"  counterexample: v = {fraction_str(cv)} m/s, v1 = {fraction_str(cv1)} m/s: "
                   f"d rho/dv = {fraction_str(val)} <= 0 (exact)")
        click.echo(f"  region: {result.failing_region}")
    click.echo(f"  method: {result.method}")
    return _EXIT[result.verdict.value]
