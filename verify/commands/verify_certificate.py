"""``cbfcert verify-certificate FILE...``: re-check certificates from the files alone (no solver).

Exit codes: 0 every check of every file passed, 1 some check failed, 2 unreadable/malformed
file. With several files each is checked on its own (one verdict line each) and the exit code
is the worst of them (2 > 1 > 0), so a reviewer re-checks many certificates in one call and
one process (the checker's imports are paid once).
"""

from __future__ import annotations

import json

import click

from ._options import detail, headline, output_options

__all__ = ["command"]


def _check(file: str):
    """``(data, report)`` for one certificate file; raises CertificateError (exit code 2)."""
    from controllers.errors import CertificateError

    from ..certificate import load_certificate
    from ..checker import verify_certificate

    data = load_certificate(file)
    kind = data.get("kind") if isinstance(data, dict) else None
    if isinstance(kind, str) and kind not in ("certification", "region"):
        # another result file of the tool (stress.json, sweep summary, ...): not a certificate
        raise CertificateError(
            f"{file}: not a certificate (kind = {kind!r}: a {kind} result); verify-certificate "
            "re-checks certificate.json and region.json; render this file with "
            f"`cbfcert report {file}`")
    if kind not in ("certification", "region"):
        what = "a JSON document without a 'kind'" if kind is None else f"kind = {kind!r}"
        raise CertificateError(f"{file}: not a certificate ({what}); verify-certificate re-checks the "
                               "certificate.json of certify and the region.json of region")
    if kind == "region":
        from ..region_certificate import verify_region_certificate  # written with the gain regions

        return data, verify_region_certificate(data)
    return data, verify_certificate(data)


def _entry(file: str, data: dict, rep) -> dict:
    return {"file": file, "ok": rep.ok, "verdict": data.get("verdict"),
            "checks": [{"name": n, "ok": ok, "message": m} for n, ok, m in rep.checks]}


@click.command("verify-certificate")
@click.argument("files", metavar="FILE...", nargs=-1, required=True)
@output_options("Print one JSON object with every check (several files: a list of them, each with its "
                "file; an unreadable file has ok null and its error).")
def command(files: tuple[str, ...], as_json: bool = False) -> int:
    """Re-check each certificate FILE exactly: configuration, pieces, coverage, proofs,
    counterexample. Several files: one verdict line each, exit code the worst of them."""
    from controllers.errors import CbfcertError

    if len(files) == 1:  # one file: a bad file is the command's error (exit code 2), as ever
        data, rep = _check(files[0])
        if as_json:
            click.echo(json.dumps({k: v for k, v in _entry(files[0], data, rep).items() if k != "file"}))
        else:
            for name, ok, msg in rep.checks:
                click.echo(f"  [{'ok' if ok else 'FAIL'}] {name}: {msg}")
            headline(f"{files[0]}: {'VALID' if rep.ok else 'INVALID'} certificate (verdict {data.get('verdict')!r})")
        return 0 if rep.ok else 1
    from ..exit_codes import ExitCode

    worst = 0
    entries = []
    for file in files:
        try:
            data, rep = _check(file)
        except (CbfcertError, OSError) as err:  # this file is bad input; the others are still checked
            reason = str(err) if isinstance(err, CbfcertError) else f"{file}: {err.strerror or err}"
            worst = max(worst, int(ExitCode.BAD_INPUT))
            entries.append({"file": file, "ok": None, "verdict": None, "checks": [], "error": reason})
            if not as_json:
                click.echo(f"error: {reason}", err=True)
                headline(f"{file}: UNREADABLE (exit code {int(ExitCode.BAD_INPUT)}): {reason}")
            continue
        worst = max(worst, 0 if rep.ok else 1)
        entries.append(_entry(file, data, rep))
        if not as_json:
            for name, ok, msg in rep.checks:
                # the failed checks always; every check with --verbose
                (click.echo if not ok else detail)(f"  [{'ok' if ok else 'FAIL'}] {name}: {msg}")
            headline(f"{file}: {'VALID' if rep.ok else 'INVALID'} certificate (verdict {data.get('verdict')!r})")
    if as_json:
        click.echo(json.dumps(entries))
    else:
        n_ok = sum(1 for e in entries if e["ok"])
        headline(f"{n_ok} of {len(files)} certificates VALID")
    return worst
