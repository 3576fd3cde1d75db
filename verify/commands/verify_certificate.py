"""``cbfcert verify-certificate FILE``: re-check a certificate from the file alone (no solver).

Exit codes: 0 every check passed, 1 some check failed, 2 unreadable/malformed file.
"""

from __future__ import annotations

import json

import click

from ._options import headline, output_options

__all__ = ["command"]


@click.command("verify-certificate")
@click.argument("file", metavar="FILE")
@output_options("Print one JSON object with every check.")
def command(file: str, as_json: bool = False) -> int:
    """Re-check certificate FILE exactly: configuration, pieces, coverage, proofs, counterexample."""
    from ..certificate import load_certificate
    from ..checker import verify_certificate

    from controllers.errors import CertificateError

    data = load_certificate(file)
    kind = data.get("kind") if isinstance(data, dict) else None
    if kind not in ("certification", "region"):
        # another result file of the tool (stress.json, sweep summary, ...): not a certificate
        what = f"a {kind!r} result" if isinstance(kind, str) else "a JSON document without a 'kind'"
        raise CertificateError(f"{file}: not a certificate ({what}); verify-certificate re-checks the "
                               "certificate.json of certify and the region.json of region")
    if kind == "region":
        from ..region_certificate import verify_region_certificate  # written with the gain regions

        rep = verify_region_certificate(data)
    else:
        rep = verify_certificate(data)
    if as_json:
        click.echo(json.dumps({"ok": rep.ok, "verdict": data.get("verdict"),
                               "checks": [{"name": n, "ok": ok, "message": m} for n, ok, m in rep.checks]}))
    else:
        for name, ok, msg in rep.checks:
            click.echo(f"  [{'ok' if ok else 'FAIL'}] {name}: {msg}")
        headline(f"{file}: {'VALID' if rep.ok else 'INVALID'} certificate (verdict {data.get('verdict')!r})")
    return 0 if rep.ok else 1
