"""``cbfcert repair CONFIG --vary KEY,KEY,...``: the certified parameters nearest to the given ones.

The norm is the largest relative change of any varied parameter (see
:data:`verify.repair.NORM_WORDS`); every candidate is certified by the engine and the
reported one's certificate is re-checked by ``verify-certificate``. Writes
``DIR/repair.jsonl`` (every evaluated candidate; ``--resume`` reuses it),
``DIR/certificates/``, ``DIR/repair.json`` and ``DIR/report.md`` (``--pdf``: ``report.pdf``).

Exit codes: 0 found, 1 proven that none exists in the allowed box (only when every varied
parameter is monotone), 2 bad input, 3 undecided (none found, not proven).
"""

from __future__ import annotations

import json
import shlex
import sys
from pathlib import Path

import click

from controllers.exact import parse_fraction

from ._options import (
    TIME_BUDGET, Real, Whole, default_out, headline, output_options, progress_enabled,
    complete_config,
)

__all__ = ["command"]


@click.command("repair")
@click.argument("config", metavar="CONFIG", shell_complete=complete_config)
@click.option("--vary", required=True, metavar="KEY,KEY,...",
              help="Parameters to change (section.key: ccc.alpha, cbf.gamma, domain.closing_max, rho.tau, ...).")
@click.option("--domain", "domains", multiple=True, metavar="KEY=LO:HI",
              help="Allowed values of a varied parameter, in its unit. Default: ± --max-change relative.")
@click.option("--max-change", default="1", show_default=True,
              help="Largest relative change searched (exact decimal or p/q).")
@click.option("--steps", default=8, show_default=True, type=Whole(1, 1000), help="Distance levels scanned on each ray.")
@click.option("--rel-width", default="1e-2", show_default=True,
              help="Relative width of the distance bracket (exact decimal or p/q).")
@click.option("--set", "sets", multiple=True, metavar="KEY=VALUE",
              help="Fix a parameter first (repeatable). Default: CONFIG as it is.")
@click.option("--time-budget", default=30.0, show_default=True, type=TIME_BUDGET,
              help="Engine budget per candidate [s].")
@click.option("--max-seconds", default=None, type=Real(0, 86400 * 30, lo_open=True, unit="s"),
              help="Stop evaluating new candidates after this long [s]. Default: no limit.")
@click.option("--out", "out_dir", default=None, metavar="DIR",
              help="Output directory. Default: out/<name>/repair/<keys>.")
@click.option("--resume", is_flag=True, help="Reuse the candidates in DIR/repair.jsonl.")
@click.option("--overwrite", is_flag=True, help="Start afresh even if DIR/repair.jsonl holds candidates.")
@click.option("--pdf", is_flag=True, help="Also write report.pdf (report.md is always written).")
@output_options()
def command(config: str, vary: str, domains: tuple[str, ...], max_change: str, steps: int, rel_width: str,
            sets: tuple[str, ...], time_budget: float, max_seconds: float | None, out_dir: str | None,
            resume: bool, overwrite: bool, as_json: bool, pdf: bool) -> int:
    """Find the certified parameter set nearest to CONFIG's, changing only --vary."""
    from controllers.errors import ConfigError
    from reports.envelope import render_envelope_report

    from ..certificate import canonical_digest, document_header
    from ..config import load_config
    from ..envelope import parse_range_text, parse_setting, with_settings
    from ..repair import nearest_repair, repair_json

    cfg = load_config(config)
    cfg = with_settings(cfg, [parse_setting(s) for s in sets])
    keys = [k.strip() for k in vary.split(",") if k.strip()]
    box = {}
    for text in domains:
        key, lo, hi = parse_range_text(text)
        if key is None:
            raise ConfigError(f"--domain {text}: must be KEY=LO:HI, e.g. --domain cbf.gamma=0.1:5")
        box[key] = (lo, hi)
    out = Path(out_dir) if out_dir else default_out(cfg.name, "repair", "-".join(keys))
    command_line = "cbfcert " + " ".join(shlex.quote(a) for a in sys.argv[1:]) if sys.argv else ""
    # progress lines on a terminal (or with --verbose); a pipe or a log gets the result alone
    progress = None if not progress_enabled(as_json) else (lambda msg: click.echo(f"  {msg}", err=True))
    res = nearest_repair(cfg, keys, box=box, max_change=parse_fraction(max_change, "--max-change"), steps=steps,
                 rel_width=parse_fraction(rel_width, "--rel-width"), time_budget=time_budget, out_dir=out,
                 resume=resume, overwrite=overwrite, command=command_line, max_seconds=max_seconds,
                 progress=progress)
    body = repair_json(res)
    doc = {**document_header("cbfcert-repair", "1.0", "repair", cfg, command_line), **body}
    doc["digest"] = canonical_digest(doc)
    out.mkdir(parents=True, exist_ok=True)
    from controllers.files import atomic_write_text

    atomic_write_text(out / "repair.json", json.dumps(doc, indent=1, ensure_ascii=False))
    written = render_envelope_report(doc, out, pdf=pdf)
    files = [out / "repair.json", *(p for p in written.values())]
    if as_json:
        click.echo(json.dumps({**{k: body[k] for k in body if k != "candidates"}, "files": [str(f) for f in files]}))
        return res.exit_code
    head = {0: "FOUND", 1: "NONE EXISTS (proven)", 3: "UNDECIDED"}[res.exit_code]
    headline(f"{config}: repair varying {', '.join(keys)}: {head} ({res.evaluated} evaluated, "
             f"{res.reused} reused, {res.seconds:.1f} s)")
    if body["found"]:
        click.echo("  parameters: " + ", ".join(f"{k} = {v} (was {body['original'][k]})"
                                                for k, v in body["parameters"].items()))
        click.echo(f"  distance: {body['distance']} ({body['nearest']}); certificate: {body['certificate']}")
    if body["reason"]:
        click.echo(f"  {body['reason']}")
    click.echo(f"  document: {out / 'repair.json'}; report: {written['md']}"
               + (f", {written['pdf']}" if "pdf" in written else ""))
    return res.exit_code
