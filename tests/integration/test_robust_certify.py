"""The robust condition of an implementation end to end: certify, verify-certificate, the limit search."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def _run(*args, cwd):
    return subprocess.run([sys.executable, "-m", "verify.cli", *args], capture_output=True, text=True, cwd=cwd,
                          env={"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin", "COLUMNS": "100"}, timeout=600)


def test_robust_certificate_verifies_and_names_the_implementation(tmp_path):
    res = _run("certify", "touching_zero_moving_lead", "--dt-c", "0.1", "--error-h", "0.1", "--out", "o", cwd=tmp_path)
    assert res.returncode == 0, res.stdout + res.stderr
    assert "implementation: dt_c = 1/10 s, e_h = 1/10 m: robust condition (R)" in res.stdout
    doc = json.loads((tmp_path / "o" / "certificate.json").read_text())
    imp = doc["claim"]["implementation"]
    assert imp["parameters"]["dt_c"] == "1/10" and imp["error_box"]["e_h"] == ["-3/10", "3/10"]
    assert any("e_h" in p["variables"] for p in doc["pieces"])
    ver = _run("verify-certificate", "o/certificate.json", cwd=tmp_path)
    assert ver.returncode == 0, ver.stdout


def test_standstill_of_touching_zero_is_not_certified_under_any_error(tmp_path):
    res = _run("certify", "touching_zero", "--error-v1", "0.01", "--out", "o", cwd=tmp_path)
    assert res.returncode == 3, res.stdout + res.stderr
    assert "the robust condition (R) fails exactly at" in res.stdout
    doc = json.loads((tmp_path / "o" / "certificate.json").read_text())
    assert doc["verdict"] == "inconclusive" and doc["counterexample"] is None
    assert _run("verify-certificate", "o/certificate.json", cwd=tmp_path).returncode == 0


def test_falsified_ideal_condition_falsifies_the_robust_one(tmp_path):
    res = _run("certify", "track", "--dt-c", "0.1", "--out", "o", cwd=tmp_path)
    assert res.returncode == 1
    doc = json.loads((tmp_path / "o" / "certificate.json").read_text())
    assert any("(R) at e = 0 implies the ideal condition" in n for n in doc["notes"])
    assert _run("verify-certificate", "o/certificate.json", cwd=tmp_path).returncode == 0


def test_implementation_limit_brackets_the_error_bound(tmp_path):
    res = _run("implementation-limit", "touching_zero_moving_lead", "--dt-c", "0.05", "--over", "error-h",
               "--range", "0:2", "--rel-width", "1/4", "--out", "o", "--json", cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    out = json.loads(res.stdout)
    assert out["status"] in ("bracketed", "certified on the whole range")
    assert out["monotone"].startswith("proven")
    # the certified end's certificate re-checks, and is about that value
    cert = json.loads((tmp_path / "o" / "certificate.json").read_text())
    assert cert["claim"]["implementation"]["parameters"]["e_h"] == out["certified"]
    assert _run("verify-certificate", "o/certificate.json", cwd=tmp_path).returncode == 0
