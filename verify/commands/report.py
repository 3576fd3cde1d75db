"""``cbfcert report RESULT``: render any result file a cbfcert command wrote as Markdown and PDF.

Accepted: certificate.json (certify), region.json (region), sweep.jsonl (sweep), chart.json
(chart), stress.json (stress), <name>.summary.json (simulate), pcc.json (pcc),
experiment.json (experiment) and case.json (case).

Exit codes: 0 written, 2 malformed/tampered result or bad option (nothing is written).
"""

from __future__ import annotations

from pathlib import Path

import click

from ._options import headline, output_options

__all__ = ["command"]


@click.command("report")
@click.argument("result", metavar="RESULT")
@click.option("--format", "formats", default="md,pdf", show_default=True, metavar="md,pdf",
              help="Comma-separated output formats: md, pdf.")
@click.option("--out", "out_dir", default=None, metavar="DIR",
              help="Output directory. Default: the directory of RESULT.")
@click.option("--config", "config_path", default=None, metavar="CONFIG",
              help="The configuration of a result file that does not record its hash "
                   "(sweep.jsonl, pcc.json, *.summary.json): the report states its SHA-256. "
                   "Default: none (the report says the hash is not recorded).")
@output_options('Print {"kind", "files"} (the report files and figures written) as one JSON object.')
def command(result: str, formats: str, out_dir: str | None, config_path: str | None,
            as_json: bool = False) -> int:
    """Render RESULT (certificate.json, region.json, sweep.jsonl, chart.json, stress.json,
    *.summary.json, pcc.json, experiment.json or case.json) as a report.

    Writes report.md and/or report.pdf and the figures (PNG + SVG) into DIR, atomically.
    """
    from controllers.errors import ConfigError
    from reports import load_result, parse_formats, render_report

    fmts = parse_formats(formats)
    path = Path(result)
    from controllers.files import check_output_dir

    cfg = None
    if config_path is not None:
        cfg = Path(config_path)
        if not cfg.is_file():
            raise ConfigError(f"--config {config_path}: no such file; give the TOML the result "
                              "was computed from")
    doc = load_result(path)
    if doc.get("kind") in ("certification", "region"):
        # a digest anyone can recompute is not evidence: a certificate is rendered only after
        # the same exact re-check verify-certificate runs
        if doc["kind"] == "certification":
            from ..checker import verify_certificate as recheck
        else:
            from ..region_certificate import verify_region_certificate as recheck
        rep = recheck(doc)
        if not rep.ok:
            from controllers.errors import CertificateError

            failed = "; ".join(f"{n}: {m}" for n, m in rep.failures()[:2])
            raise CertificateError(f"{path}: the certificate fails verify-certificate ({failed}); a report is "
                                   "rendered only for a certificate that re-checks")
    # nothing is written for a bad result file: probe the location without creating it
    out = check_output_dir(Path(out_dir) if out_dir else path.parent, create=False)
    written = render_report(doc, out, formats=fmts, base_dir=path.parent, config_path=cfg)
    if as_json:
        import json

        click.echo(json.dumps({"kind": doc.get("kind"), "files": [str(p) for p in written.values()]}))
        return 0
    headline(f"{result}: {doc.get('kind')} report written ("
             + ", ".join(k for k in ("md", "pdf") if k in written) + ")")
    for key in ("md", "pdf"):
        if key in written:
            click.echo(f"{key}: {written[key]}")
    n_fig = sum(1 for k in written if k.startswith("figure:"))
    if n_fig:
        click.echo(f"figures: {n_fig} files in {out}")
    return 0
