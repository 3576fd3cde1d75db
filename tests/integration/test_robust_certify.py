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


def test_truck_variant_is_certified_at_10_hz_with_half_second_lag(tmp_path):
    """Issue 16's demonstration: examples/touching_zero_truck.toml at dt_c = 0.1 s, tau_a = 0.5 s
    (lag window 0.5 s) is certified exactly, the claim names the implementation and the invariant
    set {b >= 0} ∩ D (no tolerance, so it is C ∩ D, collision-free), and the certificate re-checks."""
    res = _run("certify", "touching_zero_truck", "--dt-c", "0.1", "--lag", "0.5", "--lag-window", "0.5",
               "--out", "o", cwd=tmp_path)
    assert res.returncode == 0, res.stdout + res.stderr
    assert res.stdout.startswith("touching_zero_truck: CERTIFIED")
    doc = json.loads((tmp_path / "o" / "certificate.json").read_text())
    assert doc["verdict"] == "certified"
    imp = doc["claim"]["implementation"]
    assert imp["parameters"]["dt_c"] == "1/10" and imp["parameters"]["tau_a"] == "1/2"
    assert imp["lag_window_s0"] == "1/2" and imp["command_age_A"] == "3/5"
    assert imp["invariant_set"].startswith("{b >= 0} ∩ D, for trajectories whose actuator starts")
    # rho = d0 + T v >= 2 m on D and eta = 0: the set says it excludes collision
    assert "collision-free: rho >= 2 m >= eta = 0 m on D" in imp["invariant_set"]
    assert "collision-free" in doc["invariant_set"] and doc["claim"]["set"] == imp["invariant_set"]
    ver = _run("verify-certificate", "o/certificate.json", cwd=tmp_path)
    assert ver.returncode == 0 and "VALID certificate (verdict 'certified')" in ver.stdout, ver.stdout


def test_implementation_limit_over_lag_with_a_fixed_window_starts_at_zero(tmp_path):
    """A fixed --lag-window with --over lag: the range's end tau_a = 0 is the lag-free condition (it
    used to be refused because a window needs tau_a > 0), and the search is proven monotone."""
    res = _run("implementation-limit", "touching_zero_truck", "--dt-c", "0.1", "--lag", "0.5", "--lag-window", "0.5",
               "--over", "lag", "--range", "0:2", "--rel-width", "1/2", "--out", "o", "--json", cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    out = json.loads(res.stdout)
    assert out["status"] == "bracketed" and out["monotone"].startswith("proven")
    from fractions import Fraction

    assert Fraction(out["certified"]) >= Fraction(1, 2)  # the demonstration's lag is inside
    cert = json.loads((tmp_path / "o" / "certificate.json").read_text())
    assert cert["claim"]["implementation"]["parameters"]["tau_a"] == out["certified"]
    assert _run("verify-certificate", "o/certificate.json", cwd=tmp_path).returncode == 0


def test_higher_order_barrier_is_not_invariant_at_the_documented_state():
    """docs/implementation.md, "Why not the higher-order barrier": on touching_zero_moving_lead with
    tau_a = 1/2, the state b = 0, v = 1/10, v1 = 2, a = 38/45 (in D, a admissible) lies on b = 0 and
    psi = 0 (psi = m(x, a, a1) = v1 - v - T a + gamma b), and with the lead braking (a1 = -3)
    psi' < 0 exactly: {b >= 0} ∩ {psi >= 0} is left, whatever the class-K gain on psi."""
    from fractions import Fraction as F

    from controllers.ccc_law import ccc_command_exact
    from controllers.saturation import saturate_exact
    from verify.config import load_config

    cfg = load_config(ROOT / "examples" / "touching_zero_moving_lead.toml")
    T, d0, g, tau = cfg.rho.T, cfg.rho.d0, cfg.gamma, F(1, 2)
    b, v, v1, a = F(0), F(1, 10), F(2), F(38, 45)
    assert cfg.domain.v1[0] <= v1 and abs(v - v1) <= cfg.domain.closing_max
    assert -cfg.limits.u_low <= a <= cfg.limits.u_up
    psi = v1 - v - T * a + g * b
    assert psi == 0
    c = saturate_exact(ccc_command_exact(cfg.ccc, d0 + T * v + b, v, v1), v, cfg.limits)
    assert c == F(53, 100)
    a1 = cfg.domain.a1[0]
    dpsi = a1 - a - T * (c - a) / tau + g * (v1 - v - T * a)  # a' = (c - a)/tau, v1' = a1, b' = psi - g b
    assert dpsi == F(-4373, 1800)
