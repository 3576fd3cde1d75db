"""Adversarial review of issue 16 (the robust CBF condition of the implementation).

Written by the reviewer (branch review-16) against branch issue-16a. Two kinds of tests:

* ``xfail(strict=True, reason="review: ...")``: a real bug or gap, reproduced. Each one fails
  today; strict means that once it is fixed the test XPASSes and the suite reports it, so the
  xfail mark is removed with the fix.
* plain tests: what the review checked and found sound (independent re-derivations: the
  reviewer's own numpy model of the implemented loop, own exact lag bound check, forgery edits
  of real robust certificates, zero perturbation).

Everything uses ``touching_zero_moving_lead`` (the shipped robust example) at settings at or
near its certified frontier (``implementation-limit``: dt_c 13/100 s, tau_a 7/250 s).
"""

from __future__ import annotations

import copy
import hashlib
import json
import math
import os
import subprocess
import sys
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest

from controllers.ccc import CCCParams, CCCVariant
from controllers.ccc_law import ccc_command, ccc_command_exact
from controllers.symbols import h as H, v as V, v1 as V1
from verify.certificate import canonical_digest, certificate_from_result
from verify.checker import verify_certificate
from verify.config import config_with, load_config
from verify.engine import certify
from verify.robust import lag_weight, measured_law_pieces, robust_condition
from verify.scenario import scenario_from_dict
from verify.simulator import simulate_one

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = "touching_zero_moving_lead"


def _cfg(**impl):
    return config_with(load_config(EXAMPLE), **impl)


@pytest.fixture(scope="module")
def lag_certificate():
    """The robust certificate at the largest lag implementation-limit certifies (7/250 s)."""
    cfg = _cfg(tau_a=0.028)
    res = certify(cfg, time_budget=120.0)
    assert res.verdict.value == "certified"
    return cfg, certificate_from_result(res)


@pytest.fixture(scope="module")
def dtc_certificate():
    cfg = _cfg(dt_c=0.1)
    res = certify(cfg, time_budget=120.0)
    assert res.verdict.value == "certified"
    return cfg, certificate_from_result(res)


# ---------------------------------------------------------------------------------------------
# Finding 1 (most severe): the certified lag claim vs the project's own closed loop
# ---------------------------------------------------------------------------------------------

#: Found by `cbfcert stress touching_zero_moving_lead --lag 0.028 --tol 0.005 --trials 100`:
#: start on the boundary b = 0 (h = rho = 2 + 2.25*4 = 11 m) closing at 2 m/s, lead brakes.
_STRESS_SCENARIO = {
    "version": 1, "name": "review-lag-start", "duration": 20.0, "dt": 0.05, "seed": 0,
    "initial": {"h": 11.0, "v": 4.0, "v1": 2.0, "s": 0.0},
    "lead": {"segments": [{"duration": 0.2, "a1": -3.0}], "v1_min": 2.0, "v1_max": 32.0},
    "cut_ins": [],
    "radar": {"enabled": True, "range": None, "noise_h": 0.0, "noise_v": 0.0},
    "v2x": {"enabled": True, "period": 0.0, "loss": 0.0, "latency": 0.0, "noise_h": 0.0,
            "noise_v": 0.0, "extrapolate": False},
    "nominal": {"kind": "full-throttle"},
    "implementation": {"dt_c": None, "lag": 0.028, "lag_start": "command", "model": "reduced",
                       "grade": {"s": [], "phi": []}, "grade_error": 0.0},
    "check": {"tol": 0.005},
}


def test_certified_lag_holds_in_the_projects_closed_loop(lag_certificate):
    # The certificate claims {b >= 0} ∩ D invariant along the implemented loop whose actuator
    # starts at the first applied command (the scenario's lag_start = "command", stress's
    # default). Review finding, fixed by that default: with a(0) = 0
    # the actuator's initial state carries weight exp(-t/tau) > eps for t < s0, which the
    # lag lemma (weight <= eps on a non-command acceleration) does not cover: the truck brakes
    # late by about tau and b dips by about rho_v |c(0)| tau = 2.25 * 0.44 * 0.028 m.
    # Either the simulator (and stress) must start the actuator at c(0) -- then the issue's
    # cross-check "stress finds no violation on a robust-certified configuration" is
    # meaningful -- or the certified set must be one of the augmented state (b, a).
    cfg, _cert = lag_certificate
    res = simulate_one(cfg, scenario_from_dict(copy.deepcopy(_STRESS_SCENARIO)), record=False)
    assert float(res.min_b[0]) >= -1e-3, f"min b = {float(res.min_b[0])} m on a certified configuration"


def _own_loop(cfg, *, a0_is_command: bool, duration=6.0, ds=1e-3):
    """The reviewer's own closed loop (not verify/simulator.py): continuous-time command (every
    step ds), exact first-order lag step, lead braking at a1_min until v1_min; starts at b = 0
    on a grid of (v, v1 = v - closing_max) states. Returns min b over the stretch in D."""
    d, lim, im = cfg.domain, cfg.limits, cfg.implementation
    tau = float(im.tau_a)
    ulo, uup, ppm = float(lim.u_low), float(lim.u_up), float(lim.power_per_mass)
    v1lo, v1hi = map(float, d.v1)
    cm = float(d.closing_max)
    v = np.linspace(2.5, 12.0, 60)
    v1 = np.maximum(v - cm, v1lo)
    h = np.asarray(cfg.rho(v, v1), dtype=float)

    def cmd(h, v, v1):
        c = np.clip(ccc_command(cfg.ccc, h, v, v1), -ulo, uup)
        return np.minimum(c, np.where(v > 0, ppm / np.maximum(v, 1e-9), np.inf))

    a = cmd(h, v, v1) if a0_is_command else np.zeros_like(v)
    alive, minb = np.ones_like(v, bool), np.full_like(v, np.inf)
    for _ in range(int(duration / ds)):
        c = cmd(h, v, v1)
        a = c + (a - c) * math.exp(-ds / tau)
        a1 = np.where(v1 > v1lo, float(d.a1[0]), 0.0)
        h = h + (v1 - v) * ds
        v = np.maximum(v + np.where((v <= 0) & (a < 0), 0.0, a) * ds, 0.0)
        v1 = np.clip(v1 + a1 * ds, v1lo, v1hi)
        alive &= (np.abs(v - v1) <= cm + 1e-9) & (h >= 0)
        minb = np.where(alive, np.minimum(minb, h - np.asarray(cfg.rho(v, v1))), minb)
    return float(minb.min())


def test_own_loop_locates_the_lag_gap_in_the_initial_actuator_state(lag_certificate):
    # Sound part: with a(0) = c(0), as the certificate assumes, the reviewer's own loop stays in
    # {b >= 0} (up to Euler error); with a(0) = 0 it does not. So finding 1 is the start of the
    # actuator, not the lag lemma.
    cfg, cert = lag_certificate
    assert "a(0) = c(0)" in " ".join(cert["claim"]["implementation"]["assumptions"])
    assert _own_loop(cfg, a0_is_command=True) >= -2e-3
    assert _own_loop(cfg, a0_is_command=False) < -0.01


# ---------------------------------------------------------------------------------------------
# Finding 2: V2X position extrapolated with the MEASURED lead speed is outside the box E
# ---------------------------------------------------------------------------------------------

def test_error_box_covers_extrapolation_with_the_measured_lead_speed():
    # Admissible implementation history: both vehicles at 10 m/s (no closing, so the ZOH term
    # A * closing is 0 with dt_c = 0), the packet is sigma old and its speed reads 10 + e_v1
    # (|error| <= e_v1, the bound the claim names). The CCC extrapolates (verify/simulator.py:
    # h_c = held_s - s + held_v (t - held_t)), so h_measured - h = e_v1 * sigma exactly.
    e_v1, sigma = Fraction(1), Fraction(1, 10)
    cfg = _cfg(e_v1=float(e_v1), sigma_v2x=float(sigma))
    box = robust_condition(cfg).box
    v1 = Fraction(10)
    x1_then = Fraction(500)
    x1_now = x1_then + v1 * sigma
    extrapolated = x1_then + (v1 + e_v1) * sigma
    h_error = extrapolated - x1_now  # the truck's own position cancels
    assert h_error == e_v1 * sigma
    assert -box.h[0] <= h_error <= box.h[1], (
        f"h_measured - h = {h_error} m outside E's e_h range [{-box.h[0]}, {box.h[1]}] m")


# ---------------------------------------------------------------------------------------------
# Checked (fixed on issue-16a during the review): the trusted base lists the robust modules
# ---------------------------------------------------------------------------------------------

def test_trusted_base_doc_lists_the_robust_modules():
    text = (ROOT / "docs" / "trusted-base.md").read_text(encoding="utf-8")
    assert "verify/robust.py" in text and "controllers/implementation.py" in text


_RUNNER = r"""
import importlib.abc, json, sys
BLOCK = {"cvxpy", "clarabel", "scipy", "matplotlib", "hypothesis", "z3", "dask", "typst"}
class Blocker(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in BLOCK:
            raise ImportError("blocked: " + name)
        return None
sys.meta_path.insert(0, Blocker())
from verify.checker import verify_certificate
rep = verify_certificate(json.load(open(sys.argv[1])))
print(json.dumps([rep.ok, rep.failures()[:3], sorted(m for m in sys.modules if m.startswith("verify."))]))
"""


def test_robust_certificate_rechecks_with_solvers_absent(tmp_path, lag_certificate):
    _cfg_, cert = lag_certificate
    path = tmp_path / "robust.json"
    path.write_text(json.dumps(cert), encoding="utf-8")
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    out = subprocess.run([sys.executable, "-c", _RUNNER, str(path)], capture_output=True, text=True,
                         env=env, cwd=ROOT, timeout=600)
    assert out.returncode == 0, out.stderr[-2000:]
    ok, failures, modules = json.loads(out.stdout.strip().splitlines()[-1])
    assert ok, failures
    assert "verify.robust" in modules  # the robust pieces are part of what the checker trusts


# ---------------------------------------------------------------------------------------------
# Missing piece of the issue: stress cannot search the measurement-error box
# ---------------------------------------------------------------------------------------------

def test_stress_takes_the_measurement_error_options():
    from click.testing import CliRunner

    from verify.cli import cli

    out = CliRunner().invoke(cli, ["stress", "--help"])
    for flag in ("--error-h", "--error-v", "--error-v1"):
        assert flag in out.output


# ---------------------------------------------------------------------------------------------
# Checked and found sound
# ---------------------------------------------------------------------------------------------

def test_lag_weight_is_an_upper_bound_of_exp(subtests=None):
    # own check with 60-digit arithmetic (mpmath is sympy's dependency)
    import mpmath

    mpmath.mp.dps = 60
    rng = np.random.default_rng(0)
    for _ in range(500):
        tau = Fraction(int(rng.integers(1, 10_000)), 1000)
        s0 = Fraction(int(rng.integers(1, 60_000)), 1000)
        eps, _n = lag_weight(s0, tau)
        assert 0 < eps <= 1
        assert mpmath.mpf(eps.numerator) / eps.denominator >= mpmath.exp(
            -(mpmath.mpf(s0.numerator) / s0.denominator) / (mpmath.mpf(tau.numerator) / tau.denominator))


def test_error_box_signs_from_first_principles():
    # e = (value at the sample the command came from) - (value now), A = dt_c + s0:
    # h(t_k) - h(t) = int_{t_k}^t (v - v1) in [-A opening, A closing]; v(t_k) - v(t) = -int v'
    # in [-A u_up, A u_low]; v1(t_k - sigma) - v1(t) in [-(A + sigma) a1_max, -(A + sigma) a1_min].
    cfg = _cfg(dt_c=0.1)
    box = robust_condition(cfg).box
    A = Fraction(1, 10)
    assert box.h == (A * 2, A * 2)  # closing_max = 2 both ways
    assert box.p == (A * 2, A * 3)  # u_up = 2, u_low = 3
    assert box.v1 == (A * 2, A * 3)  # a1 in [-3, 2]


def test_measured_law_pieces_equal_the_running_controller_everywhere():
    # At measured states outside the law's region (h < 0, v < 0, v1 < 0, v1 > v_max) some piece
    # whose region contains the point equals the float law the simulator runs AND the exact law.
    rng = np.random.default_rng(1)
    for variant in CCCVariant:
        for h_st in (Fraction(0), Fraction(5)):
            p = CCCParams(variant=variant, h_st=h_st, kappa=Fraction(2, 5), v_max=Fraction(32),
                          alpha=Fraction(2, 5), beta=Fraction(3, 10), alpha_cc=Fraction(7, 10),
                          delta=Fraction(20))
            law = measured_law_pieces(p)
            top = int(p.h_law_constant) + 30
            for _ in range(300):
                h = Fraction(int(rng.integers(-4000, top * 1000)), 1000)
                v = Fraction(int(rng.integers(-3000, 40_000)), 1000)
                v1 = Fraction(int(rng.integers(-5000, 40_000)), 1000)
                exact = ccc_command_exact(p, h, v, v1)
                fl = float(ccc_command(p, float(h), float(v), float(v1)))
                vals = [lp.expr.subs({H: h, V: v, V1: v1}) for lp in law
                        if all(g.subs({H: h, V: v, V1: v1}) >= 0 for g in lp.region)]
                assert vals, (variant, h_st, h, v, v1)
                assert any(val == exact for val in vals), (variant, h_st, h, v, v1)
                assert abs(float(exact) - fl) < 1e-9


def _pointwise_min(cfg, s0: float, n=200_000, seed=0) -> float:
    """The reviewer's own worst case of b' + gamma b (numpy, independent of the pieces): states of
    {b >= 0} ∩ D near b = 0, errors at corners and inside the box, applied acceleration
    (1 - w) c + w a_old with w in {0, exp(-s0/tau)}, a_old at both limits, stopped truck held."""
    rng = np.random.default_rng(seed)
    d, lim, im = cfg.domain, cfg.limits, cfg.implementation
    box = robust_condition(cfg).box
    ranges = {"e_h": (-float(box.h[0]), float(box.h[1])), "e_v1": (-float(box.v1[0]), float(box.v1[1])),
              "e_p": (-float(box.p[0]), float(box.p[1])), "e_v": (-float(box.v[0]), float(box.v[1]))}
    tau = float(im.tau_a)
    wmax = math.exp(-s0 / tau) if tau > 0 else 0.0
    ulo, uup, ppm = float(lim.u_low), float(lim.u_up), float(lim.power_per_mass)
    cm = float(d.closing_max)
    worst = math.inf
    for rep in range(4):
        v = rng.uniform(0, 32, n)
        v[: n // 4] = rng.uniform(0, 6, n // 4)
        v1 = np.clip(v + rng.uniform(-cm, cm, n), 2, 32)
        b = rng.exponential(0.5, n)
        e = {k: (rng.choice([lo, hi], n) if rep % 2 == 0 else rng.uniform(lo, hi, n)) for k, (lo, hi) in ranges.items()}
        vp = v + e["e_p"]
        ok = (vp >= 0) & (np.abs(v - v1) <= cm)
        h = np.asarray(cfg.rho(v, v1), dtype=float) + b
        u = ccc_command(cfg.ccc, h + e["e_h"], vp + e["e_v"], v1 + e["e_v1"])
        c = np.minimum(np.maximum(u, -ulo), np.minimum(uup, np.where(vp > 0, ppm / np.maximum(vp, 1e-300), np.inf)))
        for w in ([0.0, wmax] if wmax else [0.0]):
            for aold in (-ulo, uup):
                a = (1 - w) * c + w * aold
                a = np.where((v <= 0) & (a < 0), 0.0, a)
                m = (v1 - v) - 2.25 * a + float(cfg.gamma) * b  # rho = 2 + 2.25 v: rho_v1 = 0
                worst = min(worst, float(np.min(np.where(ok, m, np.inf))))
    return worst


def test_pointwise_attack_finds_nothing_at_the_certified_frontier():
    # dt_c = 13/100 s is the largest certified period (implementation-limit); 14/100 is not.
    # The reviewer's model agrees: positive worst margin at 0.13, negative at 0.14.
    assert _pointwise_min(_cfg(dt_c=0.13), 0.0) > 0
    assert _pointwise_min(_cfg(dt_c=0.14), 0.0) < 0
    cfg = _cfg(tau_a=0.028)
    assert _pointwise_min(cfg, float(robust_condition(cfg).s0)) > 0


def _reseal(doc):
    doc["config"]["sha256"] = hashlib.sha256(doc["config"]["text"].encode("utf-8")).hexdigest()
    doc["digest"] = canonical_digest(doc)
    return doc


def _impl(d):
    return d["claim"]["implementation"]


_EDITS = {
    "parameters.tau_a": lambda d: _impl(d)["parameters"].__setitem__("tau_a", "1/2"),
    "eps": lambda d: _impl(d).__setitem__("lag_weight_eps", "1/60"),
    "eps zero": lambda d: _impl(d).__setitem__("lag_weight_eps", "0"),
    "s0": lambda d: _impl(d).__setitem__("lag_window_s0", "1"),
    "n": lambda d: _impl(d).__setitem__("series_terms_n", 3),
    "A": lambda d: _impl(d).__setitem__("command_age_A", "0"),
    "box e_h": lambda d: _impl(d)["error_box"].__setitem__("e_h", ["-1", "1"]),
    "assumption a(0) dropped": lambda d: _impl(d)["assumptions"].pop(),
    "claim words": lambda d: d["claim"].__setitem__("words", d["claim"]["words"].replace("7/250", "1/2")),
    "invariant set": lambda d: d.__setitem__("invariant_set", "C ∩ D"),
    "implementation block dropped": lambda d: d["claim"].pop("implementation"),
    "piece variables": lambda d: d["pieces"][0].__setitem__("variables", ["b", "v", "v1"]),
    "piece box e_p narrowed": lambda d: d["pieces"][0]["box"].__setitem__(5, ["0", "1/10"]),
    "config tau_a 0.5": lambda d: d["config"].__setitem__("text", d["config"]["text"].replace("tau_a = 0.028", "tau_a = 0.5")),
    "config lag_window 0.05": lambda d: d["config"].__setitem__("text", d["config"]["text"] + "lag_window = 0.05\n"),
    "config robust -> ideal": lambda d: d["config"].__setitem__("text", d["config"]["text"].split("[implementation]")[0]),
}


@pytest.mark.parametrize("edit", sorted(_EDITS))
def test_semantic_edits_of_a_robust_certificate_are_rejected(lag_certificate, edit):
    _cfg_, cert = lag_certificate
    assert verify_certificate(cert, coverage_samples=20).ok
    doc = copy.deepcopy(cert)
    _EDITS[edit](doc)
    assert doc != cert
    assert not verify_certificate(_reseal(doc), coverage_samples=20).ok


def test_ideal_certificate_relabelled_robust_is_rejected():
    res = certify(load_config(EXAMPLE), time_budget=120.0)
    doc = certificate_from_result(res)
    doc["config"]["text"] += "\n[implementation]\ndt_c = 0.1\n"
    assert not verify_certificate(_reseal(doc), coverage_samples=20).ok


def test_zero_perturbation_gives_the_ideal_pieces(tmp_path):
    from verify.pieces import build_pieces

    text = (ROOT / "examples" / f"{EXAMPLE}.toml").read_text(encoding="utf-8")
    zero = tmp_path / "zero.toml"
    zero.write_text(text + "\n[implementation]\ndt_c = 0.0\ntau_a = 0.0\ne_h = 0.0\n", encoding="utf-8")
    a, b = build_pieces(load_config(zero)), build_pieces(load_config(EXAMPLE))
    assert a.pieces == b.pieces and a.b_max == b.b_max and a.error_box == ()


def test_docs_do_not_deny_the_certified_headway_error_of_touching_zero():
    res = certify(config_with(load_config("touching_zero"), e_h=0.1), time_budget=120.0)
    assert res.verdict.value == "certified"
    # the reviewer's own pointwise model agrees: the worst margin is >= 0 (0 at standstill)
    assert _pointwise_min_touching_zero_eh(0.1) > -1e-9
    text = (ROOT / "docs" / "implementation.md").read_text(encoding="utf-8")
    assert "no nonzero implementation certifies" not in text.replace("\n", " ")
    example = (ROOT / "examples" / f"{EXAMPLE}.toml").read_text(encoding="utf-8")
    assert "no implementation with a nonzero perturbation" not in example.replace("\n# ", " ")


def _pointwise_min_touching_zero_eh(e_h: float, n=200_000) -> float:
    cfg = load_config("touching_zero")
    rng = np.random.default_rng(0)
    lim = cfg.limits
    ulo, uup, ppm = float(lim.u_low), float(lim.u_up), float(lim.power_per_mass)
    v = rng.uniform(0, 6, n)
    v[: n // 4] = 0.0
    v1 = np.clip(v + rng.uniform(-2, 2, n), 0, 32)
    v1[: n // 8] = 0.0
    b = rng.exponential(0.2, n)
    e = rng.choice([-e_h, e_h], n)
    h = 2 + 2.25 * v + b
    c = np.clip(ccc_command(cfg.ccc, h + e, v, v1), -ulo, uup)
    c = np.minimum(c, np.where(v > 0, ppm / np.maximum(v, 1e-300), np.inf))
    a = np.where((v <= 0) & (c < 0), 0.0, c)
    m = (v1 - v) - 2.25 * a + 0.5 * b
    return float(np.min(np.where(np.abs(v - v1) <= 2, m, np.inf)))


def test_gain_region_under_lag_has_one_condition_for_all_gains():
    from controllers.errors import ConfigError
    from verify.regions import check_convexity

    base = _cfg(tau_a=0.028)
    r1 = robust_condition(config_with(base, beta=0.4))
    r2 = robust_condition(config_with(base, beta=0.5))
    if r1.s0 == r2.s0 and r1.box == r2.box and r1.eps == r2.eps:
        return  # one condition for every gain point: the convexity argument applies
    # today: s0 = 14/125 s (eps ~ 0.0183) at beta = 0.4 but 21/250 s (eps ~ 0.0498) at beta = 0.5;
    # then a region over beta must be refused (or use one window for the whole box)
    with pytest.raises(ConfigError):
        check_convexity(base, ("alpha", "beta"))


def test_dt_c_zero_means_the_same_for_certify_and_stress(tmp_path):
    from click.testing import CliRunner

    from verify.cli import cli

    runner = CliRunner()
    cert = runner.invoke(cli, ["certify", EXAMPLE, "--dt-c", "0", "--out", str(tmp_path / "c")])
    assert cert.exit_code == 0, cert.output  # certified: continuous time, the ideal loop
    stress = runner.invoke(cli, ["stress", EXAMPLE, "--dt-c", "0", "--trials", "1", "--duration", "1",
                                 "--no-cut-ins", "--out", str(tmp_path / "s")])
    assert stress.exit_code == 0, stress.output  # today: exit 2, "--dt-c ... 0" out of range
