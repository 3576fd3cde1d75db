"""``cbfcert envelope CONFIG --over KEY``: where along a parameter the controller stops being certified.

Along ``--over KEY`` (everything else fixed) the boundary between certified and falsified,
bracketed to ``--rel-width`` by a certified value (its certificate is written and passes
``verify-certificate``) and a falsified value (its exact counterexample). With a second
``--over KEY2`` or ``--grid KEY2=...`` the search runs once per value of KEY2 (a
staircase; in ``(h_st, kappa)`` this is the paper's remark after ``eq:safecontroller``,
quantified). ``--set KEY=VALUE`` fixes parameters first (``--set rho.model=time-headway
--set rho.T=2`` switches the critical-distance family: with ``--over rho.T --direction
down`` the result is the tightest time headway the controller certifies).

Writes ``DIR/envelope.jsonl`` (every evaluated point; ``--resume`` reuses it),
``DIR/certificates/``, ``DIR/envelope.json`` (the result document), ``DIR/report.md``
(``--pdf``: ``report.pdf``) and ``DIR/envelope.png``/``.svg``.

Exit codes: 0 a certified value exists, 1 the search proves none does on the range,
2 bad input, 3 undecided.
"""

from __future__ import annotations

import json
import shlex
import sys
from pathlib import Path

import click

from controllers.errors import ConfigError
from controllers.exact import parse_fraction

from ._implementation import implementation_options, with_implementation
from ._options import (
    TIME_BUDGET, Real, Whole, complete_config, default_out, headline, output_options, progress_enabled,
)

__all__ = ["command", "parse_grid"]


def parse_grid(text: str) -> tuple[str, list]:
    """``KEY=lo:hi:count`` or ``KEY=v1,v2,...`` (exact values)."""
    if "=" not in text:
        raise ConfigError(f"--grid {text!r}: must be KEY=lo:hi:count or KEY=v1,v2,..., e.g. ccc.kappa=0.4:0.8:5")
    key, _, spec = text.partition("=")
    key, spec = key.strip(), spec.strip()
    if ":" in spec:
        parts = spec.split(":")
        if len(parts) != 3:
            raise ConfigError(f"--grid {text!r}: a range needs lo:hi:count, e.g. ccc.kappa=0.4:0.8:5")
        lo, hi = parse_fraction(parts[0], "--grid lo"), parse_fraction(parts[1], "--grid hi")
        try:
            n = int(parts[2])
        except ValueError:
            raise ConfigError(f"--grid {text!r}: count {parts[2]!r} must be a whole number >= 2") from None
        if n < 2 or not lo < hi:
            raise ConfigError(f"--grid {text!r}: need lo < hi and count >= 2")
        return key, [lo + (hi - lo) * i / (n - 1) for i in range(n)]
    vals = [parse_fraction(p, f"--grid {key}") for p in spec.split(",") if p.strip()]
    if not vals:
        raise ConfigError(f"--grid {text!r}: no values")
    return key, vals


@click.command("envelope")
@click.argument("config", metavar="CONFIG", shell_complete=complete_config)
@implementation_options
@click.option("--over", "overs", multiple=True, required=True, metavar="KEY",
              help="Axis section.key (domain.closing_max, domain.v.lo, rho.T, ccc.h_st, ...); twice for a staircase.")
@click.option("--direction", type=click.Choice(["up", "down"]), default=None,
              help="down: least certified value (tightest rho.T); up: largest (widest domain.closing_max). "
                   "Default: the meaningful one for monotone axes, else down.")
@click.option("--range", "ranges", multiple=True, metavar="[KEY=]LO:HI",
              help="Search range (per axis, in order), in the axis's unit. Default: from the current value "
                   "to the plausible end of the axis.")
@click.option("--rel-width", default="1e-3", show_default=True,
              help="Relative width of the bracket (exact decimal or p/q).")
@click.option("--samples", default=9, show_default=True, type=Whole(1, 10000),
              help="Values sampled on axes not known to be monotone (and rows of a second --over).")
@click.option("--grid", "grid_text", default=None, metavar="KEY=LO:HI:N|V1,V2,...",
              help="Values of the second axis (rows), e.g. ccc.kappa=0.4:0.8:5. Default: --samples values.")
@click.option("--set", "sets", multiple=True, metavar="KEY=VALUE",
              help="Fix a parameter first (repeatable): domain.closing_max=1, rho.model=time-headway, rho.T=2. "
                   "Default: CONFIG as it is.")
@click.option("--time-budget", default=30.0, show_default=True, type=TIME_BUDGET, help="Engine budget per point [s].")
@click.option("--max-seconds", default=None, type=Real(0, 86400 * 30, lo_open=True, unit="s"),
              help="Stop evaluating new points after this long [s]. Default: no limit.")
@click.option("--out", "out_dir", default=None, metavar="DIR",
              help="Output directory. Default: out/<name>/envelope/<axes>.")
@click.option("--resume", is_flag=True, help="Reuse the evaluated points in DIR/envelope.jsonl.")
@click.option("--overwrite", is_flag=True, help="Start afresh even if DIR/envelope.jsonl holds points.")
@click.option("--pdf", is_flag=True, help="Also write report.pdf (report.md is always written).")
@output_options()
def command(config: str, overs: tuple[str, ...], direction: str | None, ranges: tuple[str, ...], rel_width: str,
            samples: int, grid_text: str | None, sets: tuple[str, ...], time_budget: float,
            max_seconds: float | None, out_dir: str | None, resume: bool, overwrite: bool, as_json: bool,
            pdf: bool, implementation: dict | None = None) -> int:
    """Bracket the certified/falsified boundary of CONFIG along one parameter (or a staircase over two)."""
    from reports.envelope import render_envelope_report

    from ..certificate import canonical_digest, document_header
    from ..config import load_config
    from ..envelope import certified_envelope, envelope_json, parse_range_text, parse_setting, with_settings

    cfg = with_implementation(load_config(config), implementation or {})
    cfg = with_settings(cfg, [parse_setting(s) for s in sets])
    keys = [o.strip() for o in overs]
    grid = None
    if grid_text is not None:
        gkey, grid = parse_grid(grid_text)
        if gkey == keys[0]:
            raise ConfigError(f"--grid {gkey}: is the searched axis; the grid is the second axis (rows)")
        if len(keys) == 1:
            keys.append(gkey)
        elif keys[1] != gkey:
            raise ConfigError(f"--grid {gkey}: the second --over is {keys[1]}; give one row axis")
    rng: dict = {}
    for i, text in enumerate(ranges):
        key, lo, hi = parse_range_text(text)
        if key is None:
            if i >= len(keys):
                raise ConfigError(f"--range {text}: more ranges than --over axes; write KEY=LO:HI")
            key = keys[i]
        rng[key] = (lo, hi)
    out = Path(out_dir) if out_dir else default_out(cfg.name, "envelope", "-".join(keys))
    command_line = "cbfcert " + " ".join(shlex.quote(a) for a in sys.argv[1:]) if sys.argv else ""
    # progress lines on a terminal (or with --verbose); a pipe or a log gets the result alone
    progress = None if not progress_enabled(as_json) else (lambda msg: click.echo(f"  {msg}", err=True))
    res = certified_envelope(cfg, keys, direction=direction, ranges=rng, rel_width=parse_fraction(rel_width, "--rel-width"),
                   samples=samples, grid=grid, time_budget=time_budget, out_dir=out, resume=resume,
                   overwrite=overwrite, command=command_line, max_seconds=max_seconds, progress=progress)
    body = envelope_json(res)
    doc = {**document_header("cbfcert-envelope", "1.0", "envelope", cfg, command_line), **body}
    doc["digest"] = canonical_digest(doc)
    from controllers.files import atomic_write_text

    atomic_write_text(out / "envelope.json", json.dumps(doc, indent=1, ensure_ascii=False))
    written = render_envelope_report(doc, out, pdf=pdf)
    files = [out / "envelope.json", *(p for p in written.values())]
    if as_json:
        click.echo(json.dumps({**body, "files": [str(f) for f in files]}))
        return res.exit_code
    k = keys[0]
    head = {0: "CERTIFIED VALUE FOUND", 1: "NONE CERTIFIED ON THE RANGE (proven)", 3: "UNDECIDED"}[res.exit_code]
    headline(f"{config}: envelope along {', '.join(keys)} ({res.direction}): {head} "
             f"({res.evaluated} evaluated, {res.reused} reused, {res.seconds:.1f} s)")
    click.echo(f"  {k}: {body['structure']}: {body['why']}")
    rows = body.get("rows") or [body]
    for row in rows:
        pre = f"  {keys[1]} = {row[keys[1]]}: " if len(keys) == 2 else "  "
        c, f = row.get("certified"), row.get("falsified")
        parts = [f"certified {k} = {c[k]}" if c else "no certified value",
                 f"falsified {k} = {f[k]} (margin {f['counterexample']['margin']})" if f else "no falsified neighbour"]
        if row.get("relative_width") is not None:
            parts.append(f"relative width {row['relative_width']}")
        click.echo(pre + "; ".join(parts) + f" [{row['status']}]")
        if c:
            click.echo(f"{' ' * len(pre)}certificate: {c['certificate']}")
    for note in body.get("notes") or []:
        click.echo(f"  note: {note}")
    click.echo(f"  document: {out / 'envelope.json'}; report: {written['md']}"
               + (f", {written['pdf']}" if "pdf" in written else ""))
    return res.exit_code
