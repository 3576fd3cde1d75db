"""``cbfcert implementation-limit CONFIG --over lag``: the largest lag (period, delay, error) certified.

Bisects one implementation parameter (``--over lag | dt-c | v2x-delay | error-h | error-v |
error-v1``), the others fixed by CONFIG's ``[implementation]`` table and the implementation
options, for the largest value whose robust condition (docs/implementation.md) is certified.
The robust condition is monotone along each of them, so the result is a bracket: certified at
x (DIR/certificate.json, re-check it with ``cbfcert verify-certificate``), not certified at y.

Exit codes: 0 a certified value exists on the range, 3 not certified even at the low end, 2 bad input.
"""

from __future__ import annotations

import json
import shlex
import sys
from pathlib import Path

import click

from ._implementation import implementation_options, with_implementation
from ._options import TIME_BUDGET, complete_config, default_out, headline, output_options, progress_enabled

__all__ = ["command"]


@click.command("implementation-limit")
@click.argument("config", metavar="CONFIG", shell_complete=complete_config)
@implementation_options
@click.option("--over", "over", required=True,
              type=click.Choice(["lag", "dt-c", "v2x-delay", "error-h", "error-v", "error-v1"]),
              help="The implementation parameter to bisect (same names and units [s, m, m/s] as the options).")
@click.option("--range", "range_text", default=None, metavar="LO:HI",
              help="Search range (exact decimals or p/q). Default: 0 to 1 (s, m or m/s).")
@click.option("--rel-width", default="1/20", show_default=True, metavar="W",
              help="Stop when the bracket is narrower than W times its upper end (exact rational).")
@click.option("--tolerance", default=None, metavar="EPS",
              help="Certify m >= -EPS [m/s] on b >= -EPS/gamma at every point (exact rational). "
                   "Default: exact (no tolerance).")
@click.option("--time-budget", default=60.0, show_default=True, type=TIME_BUDGET,
              help="Engine budget per evaluated value [s]; undecided counts as not certified.")
@click.option("--out", "out_dir", default=None, metavar="DIR",
              help="Directory for limit.json and certificate.json. Default: out/<name>/implementation-limit/<key>.")
@output_options()
def command(config: str, over: str, range_text: str | None, rel_width: str, tolerance: str | None,
            time_budget: float, out_dir: str | None, as_json: bool, implementation: dict | None = None) -> int:
    """Bracket the largest value of one implementation parameter for which CONFIG is certified."""
    from controllers.errors import ConfigError
    from controllers.exact import fraction_str, parse_fraction
    from controllers.files import atomic_write_text, check_output_dir

    from ..certificate import canonical_digest, document_header, write_certificate
    from ..config import load_config
    from ..implementation_limit import LIMIT_KEYS, largest_certified

    cfg = with_implementation(load_config(config), implementation or {})
    key, unit = LIMIT_KEYS[over]
    lo, hi = _range_of(range_text, parse_fraction, ConfigError)
    eps = None
    if tolerance is not None:
        eps = parse_fraction(tolerance, "--tolerance")
        if eps <= 0:
            raise ConfigError(f"--tolerance = {tolerance}: must be > 0 (m/s)")
    width = parse_fraction(rel_width, "--rel-width")
    out = check_output_dir(Path(out_dir) if out_dir else default_out(cfg.name, "implementation-limit", key))
    progress = (lambda msg: click.echo(f"  {msg}", err=True)) if progress_enabled(as_json) else None
    res = largest_certified(cfg, key, lo, hi, rel_width=width, tolerance=eps, time_budget=time_budget,
                            progress=progress)
    command_line = "cbfcert " + " ".join(shlex.quote(a) for a in sys.argv[1:]) if sys.argv else ""
    cert_path = None
    if res.certificate is not None:
        cert_path = out / "certificate.json"
        write_certificate(res.certificate, cert_path)
    doc = {**document_header("cbfcert-implementation-limit", "1.0", "implementation-limit", cfg, command_line),
           **res.to_json(), "certificate": None if cert_path is None else str(cert_path),
           "tolerance": None if eps is None else fraction_str(eps)}
    doc["digest"] = canonical_digest(doc)
    atomic_write_text(out / "limit.json", json.dumps(doc, indent=1, ensure_ascii=False))
    if as_json:
        files = [str(out / "limit.json")] + ([str(cert_path)] if cert_path is not None else [])
        click.echo(json.dumps({**res.to_json(), "files": files}))
        return res.status.exit_code
    c = "none" if res.certified is None else f"{fraction_str(res.certified)} {unit}"
    n = "none found" if res.not_certified is None else f"{fraction_str(res.not_certified)} {unit}"
    headline(f"{config}: largest {over} ({key}) certified: {res.status.value}; certified at {c}, "
             f"not certified at {n} ({len(res.points)} values, {res.seconds:.1f} s)")
    for p in res.points:
        click.echo(f"  {key} = {fraction_str(p.value)} {unit}: {p.verdict} ({p.seconds:.1f} s)")
    if cert_path is not None:
        click.echo(f"  certificate: {cert_path}")
    click.echo(f"  document: {out / 'limit.json'}")
    return res.status.exit_code


def _range_of(text, parse_fraction, error):
    """``LO:HI`` as exact rationals (default 0:1)."""
    if text is None:
        from fractions import Fraction

        return Fraction(0), Fraction(1)
    parts = text.split(":")
    if len(parts) != 2:
        raise error(f"--range {text!r}: must be LO:HI, e.g. --range 0:0.5")
    return parse_fraction(parts[0], "--range lo"), parse_fraction(parts[1], "--range hi")
