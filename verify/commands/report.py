"""``cbfcert report RESULT.json``: render a result file as Markdown and PDF with figures.

Exit codes: 0 written, 2 malformed/tampered result or bad option (nothing is written).
"""

from __future__ import annotations

from pathlib import Path

import click

__all__ = ["command"]


@click.command("report")
@click.argument("result", metavar="RESULT.json")
@click.option("--format", "formats", default="md,pdf", show_default=True, metavar="md,pdf",
              help="Comma-separated output formats: md, pdf.")
@click.option("--out", "out_dir", default=None, metavar="DIR",
              help="Output directory (default: the directory of RESULT.json).")
def command(result: str, formats: str, out_dir: str | None) -> int:
    """Render RESULT.json (certificate, region, sweep, stress or experiment result) as a report.

    Writes report.md and/or report.pdf and the figures (PNG + SVG) into DIR, atomically.
    """
    from reports import load_result, parse_formats, render_report

    fmts = parse_formats(formats)
    path = Path(result)
    from controllers.files import check_output_dir

    doc = load_result(path)
    # nothing is written for a bad result file: probe the location without creating it
    out = check_output_dir(Path(out_dir) if out_dir else path.parent, create=False)
    written = render_report(doc, out, formats=fmts, base_dir=path.parent)
    for key in ("md", "pdf"):
        if key in written:
            click.echo(f"{key}: {written[key]}")
    n_fig = sum(1 for k in written if k.startswith("figure:"))
    if n_fig:
        click.echo(f"figures: {n_fig} files in {out}")
    return 0
