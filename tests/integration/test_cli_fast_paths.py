"""Issue 14, user-visible wall time: ``certify --no-report``, ``certify --worst-counterexample``
and ``verify-certificate`` on several files in one call (docs/cli.md#conventions).

Runs the CLI in-process (``verify.cli.main``, as ``cbfcert`` does) and checks what is written,
what is printed, the exit codes (verify/exit_codes.py) and that every certificate re-checks.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from verify.cli import main

ROOT = Path(__file__).resolve().parents[2]
TOUCHING = ROOT / "examples" / "touching_zero.toml"
TRACK = ROOT / "controllers" / "presets" / "track.toml"


def run(capsys, *args) -> tuple[int, str, str]:
    with pytest.raises(SystemExit) as exc:
        main([str(a) for a in args])
    out, err = capsys.readouterr()
    assert "Traceback" not in err, err
    return int(exc.value.code), out, err


@pytest.fixture(scope="module")
def certs(tmp_path_factory) -> dict[str, Path]:
    """certify --no-report: certified (touching_zero), falsified first-confirmed and worst-found (track)."""
    d = tmp_path_factory.mktemp("fast")
    out = {}
    for key, config, extra in (("certified", TOUCHING, ()), ("first", TRACK, ()),
                               ("worst", TRACK, ("--worst-counterexample",))):
        with pytest.raises(SystemExit) as exc:
            main(["certify", str(config), "--out", str(d / key), "--no-report", "--json", *extra])
        assert exc.value.code == (0 if key == "certified" else 1)
        out[key] = d / key / "certificate.json"
    return out


def test_no_report_writes_the_certificate_only_and_says_so(capsys, tmp_path) -> None:
    code, out, _ = run(capsys, "certify", TOUCHING, "--out", tmp_path / "o", "--no-report")
    assert code == 0
    assert sorted(p.name for p in (tmp_path / "o").iterdir()) == ["certificate.json"]
    assert "report:      not written (--no-report)" in out and "cbfcert report" in out
    code, out, _ = run(capsys, "verify-certificate", tmp_path / "o" / "certificate.json")
    assert code == 0 and "VALID certificate" in out


def test_no_report_with_pdf_is_a_usage_error(capsys, tmp_path) -> None:
    code, out, err = run(capsys, "certify", TOUCHING, "--out", tmp_path / "o", "--no-report", "--pdf")
    assert code == 2 and "--no-report with --pdf" in err
    assert not (tmp_path / "o").exists() or not any((tmp_path / "o").iterdir())


def test_no_report_json_lists_only_the_certificate(capsys, tmp_path) -> None:
    code, out, _ = run(capsys, "certify", TOUCHING, "--out", tmp_path / "o", "--no-report", "--json")
    obj = json.loads(out)
    assert code == 0 and obj["files"] == [str(tmp_path / "o" / "certificate.json")]


def test_counterexample_search_is_recorded_and_both_recheck(capsys, certs) -> None:
    docs = {k: json.loads(certs[k].read_text()) for k in ("first", "worst")}
    assert docs["first"]["falsifier"]["counterexample_search"] == "first-confirmed"
    assert docs["worst"]["falsifier"]["counterexample_search"] == "worst-found"
    # the default stops after the quick stage; the exhaustive search samples the random and
    # refinement states too
    assert docs["first"]["falsifier"]["states"] < docs["worst"]["falsifier"]["states"]
    for k in ("first", "worst"):
        assert docs[k]["verdict"] == "falsified"
        code, out, _ = run(capsys, "verify-certificate", certs[k])
        assert code == 0 and "[ok] counterexample" in out
    # the certificate is evidence either way: editing the search mode is informational, but
    # an unknown mode is refused by the report's validator
    from controllers.errors import CertificateError
    from reports import canonical_digest, validate_document

    validate_document(docs["first"])
    bad = dict(docs["first"], falsifier={**docs["first"]["falsifier"], "counterexample_search": "best"})
    bad["digest"] = canonical_digest(bad)
    with pytest.raises(CertificateError, match="counterexample_search"):
        validate_document(bad)


def test_text_output_names_the_counterexample_kind(capsys, tmp_path) -> None:
    code, out, _ = run(capsys, "certify", TRACK, "--out", tmp_path / "a", "--no-report")
    assert code == 1 and "counterexample (the first confirmed):" in out
    code, out, _ = run(capsys, "certify", TRACK, "--out", tmp_path / "b", "--no-report",
                       "--worst-counterexample", "--json")
    assert code == 1 and json.loads(out)["counterexample"]["search"] == "worst-found"


def test_verify_certificate_many_files_one_line_each_worst_exit_code(capsys, certs, tmp_path) -> None:
    files = [certs["certified"], certs["first"], certs["worst"]]
    code, out, _ = run(capsys, "verify-certificate", *files)
    assert code == 0
    lines = out.strip().splitlines()
    assert len(lines) == 4 and all("VALID certificate" in ln for ln in lines[:3])
    assert lines[3] == "3 of 3 certificates VALID"
    # one edited certificate (digest no longer matches): INVALID, exit code 1, the rest still VALID
    doc = json.loads(certs["certified"].read_text())
    doc["pieces"][0]["status"] = "undecided"
    edited = tmp_path / "edited.json"
    edited.write_text(json.dumps(doc))
    code, out, _ = run(capsys, "verify-certificate", certs["first"], edited, certs["worst"])
    assert code == 1
    assert f"{edited}: INVALID certificate" in out and "[FAIL]" in out
    assert "2 of 3 certificates VALID" in out
    # an unreadable file is bad input (2), the worst code; the others are still checked
    code, out, err = run(capsys, "verify-certificate", edited, tmp_path / "missing.json", certs["first"])
    assert code == 2 and "missing.json" in err
    assert f"{certs['first']}: VALID certificate" in out and "1 of 3 certificates VALID" in out


def test_verify_certificate_many_files_json_is_a_list(capsys, certs, tmp_path) -> None:
    code, out, _ = run(capsys, "verify-certificate", certs["certified"], tmp_path / "missing.json", "--json")
    entries = json.loads(out)
    assert code == 2 and isinstance(entries, list) and len(entries) == 2
    assert entries[0]["file"] == str(certs["certified"]) and entries[0]["ok"] is True
    assert entries[0]["checks"] and all(c["ok"] for c in entries[0]["checks"])
    assert entries[1]["ok"] is None and "missing.json" in entries[1]["error"]
    # one file: one object, as before
    code, out, _ = run(capsys, "verify-certificate", certs["certified"], "--json")
    assert code == 0 and isinstance(json.loads(out), dict)


def test_verify_certificate_quiet_many_files(capsys, certs) -> None:
    code, out, _ = run(capsys, "verify-certificate", certs["certified"], certs["first"], "-q")
    assert code == 0 and len(out.strip().splitlines()) == 3
