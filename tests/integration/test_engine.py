"""The certification engine end to end: known exact results, verdict soundness, certificates."""

from __future__ import annotations

import copy
from fractions import Fraction
import json
import random
from fractions import Fraction as F
from pathlib import Path

import numpy as np
import pytest

from verify.certificate import canonical_digest, certificate_from_result
from verify.checker import verify_certificate
from verify.config import load_config, parse_config
from verify.engine import Verdict, certify
from verify.falsifier import exact_margin, margin_numpy

ROOT = Path(__file__).resolve().parents[2]
TOUCHING_ZERO = ROOT / "examples" / "touching_zero.toml"


def _q(x: F) -> str:
    return str(x.numerator) if x.denominator == 1 else f'"{x}"'


def molnar_config(*, kappa, T, dsf, hst, vmax, alpha, beta, gamma) -> str:
    return f"""
[limits]
max_decel = inf
max_accel = inf
max_power = inf
[ccc]
variant = "molnar"
h_st = {_q(hst)}
kappa = {_q(kappa)}
v_max = {_q(vmax)}
alpha = {_q(alpha)}
beta = {_q(beta)}
[rho]
model = "time-headway"
d0 = {_q(dsf)}
T = {_q(T)}
[domain]
v = [0, {_q(vmax)}]
v1 = [0, {_q(vmax)}]
a1 = [-3, 2]
[cbf]
gamma = {_q(gamma)}
"""


def molnar_boundary(kappa, T, hst, dsf, vmax, beta) -> F:
    """docs/regions.md#the-closed-form-chart: the least alpha for which some gamma certifies."""
    if beta <= 1 / T:
        return (1 / T - beta) * vmax / (kappa * (hst - dsf) + (1 - kappa * T) * vmax)
    return (beta - 1 / T) * vmax / (kappa * (hst - dsf))


def _molnar_cases(n: int, seed: int = 2026):
    rng = random.Random(seed)
    out = []
    while len(out) < n:
        kappa = F(rng.randint(3, 9), 10)
        T = F(1) / kappa * F(rng.randint(60, 100), 100)  # kappa T <= 1
        dsf = F(rng.randint(0, 30), 10)
        hst = dsf + F(rng.randint(5, 80), 10)  # h_st > d_sf
        vmax = F(rng.randint(10, 35))
        beta = F(rng.randint(0, 150), 100)
        a_b = molnar_boundary(kappa, T, hst, dsf, vmax, beta)
        if a_b <= 0:
            continue
        out.append(dict(kappa=kappa, T=T, dsf=dsf, hst=hst, vmax=vmax, beta=beta, a_b=a_b))
    return out


@pytest.mark.parametrize("case", _molnar_cases(20), ids=lambda c: f"k{c['kappa']}-b{c['beta']}")
def test_molnar_closed_form_region(case):
    """2 % above the closed-form boundary: certified; 2 % below: falsified (every time)."""
    for factor, expected in ((F(102, 100), Verdict.CERTIFIED), (F(98, 100), Verdict.FALSIFIED)):
        alpha = case["a_b"] * factor
        gamma = 2 * alpha * case["kappa"] * case["T"]
        cfg = parse_config(molnar_config(kappa=case["kappa"], T=case["T"], dsf=case["dsf"], hst=case["hst"],
                                         vmax=case["vmax"], alpha=alpha, beta=case["beta"], gamma=gamma))
        res = certify(cfg, time_budget=60)
        assert res.verdict is expected, (factor, case, [o.proof.reason for o in res.outcomes])
        if expected is Verdict.FALSIFIED:
            cx = res.counterexample
            again = exact_margin(cfg, cx.h, cx.v, cx.v1, cx.a1)
            assert again is not None and again.margin < 0 and again.margin == cx.margin


@pytest.fixture(scope="module")
def touching_zero_doc():
    cfg = load_config(TOUCHING_ZERO)
    res = certify(cfg, time_budget=60)
    assert res.verdict is Verdict.CERTIFIED
    # the margin is exactly 0 at standstill h = d0 = 2, v = v1 = 0
    m0 = exact_margin(cfg, F(2), F(0), F(0), F(0))
    assert m0 is not None and m0.margin == 0
    return certificate_from_result(res, command="test")


def test_touching_zero_certificate_rechecks(touching_zero_doc):
    rep = verify_certificate(touching_zero_doc)
    assert rep.ok, rep.failures()


def _retamper(doc: dict) -> dict:
    doc = copy.deepcopy(doc)
    return doc


def _redigest(doc: dict) -> dict:
    doc["digest"] = canonical_digest(doc)
    return doc


def _failing(rep) -> set[str]:
    return {n for n, _ in rep.failures()}


def test_tamper_digest_detects_any_edit(touching_zero_doc):
    doc = copy.deepcopy(touching_zero_doc)
    doc["pieces"][0]["meaning"] += " (edited)"
    assert "digest" in _failing(verify_certificate(doc))


def test_tamper_multiplier_is_caught_by_the_exact_check(touching_zero_doc):
    doc = copy.deepcopy(touching_zero_doc)
    # find a Bernstein leaf with a multiplier and make it absurd; fix the digest so only maths can catch it
    hit = False
    for piece in doc["pieces"]:
        for node in piece["certificate"]["tree"]:
            if isinstance(node, list) and node[0] == "L":
                node[1][0][1] = "1000000"
                hit = True
                break
        if hit:
            break
    if not hit:  # no multiplier leaf: turn a proven leaf into a wrong exclusion
        piece = doc["pieces"][0]
        piece["certificate"]["tree"][-1] = ["X", 0] if piece["constraints"] else "P"
    _redigest(doc)
    fails = _failing(verify_certificate(doc))
    assert "piece-certificates" in fails


def test_tamper_parameter_is_caught(touching_zero_doc):
    doc = copy.deepcopy(touching_zero_doc)
    doc["config"]["text"] = doc["config"]["text"].replace("alpha = 0.4", "alpha = 0.9")
    _redigest(doc)
    fails = _failing(verify_certificate(doc))
    assert "config-sha256" in fails
    # even with the hash recomputed the pieces no longer match their certificates
    import hashlib

    doc["config"]["sha256"] = hashlib.sha256(doc["config"]["text"].encode()).hexdigest()
    _redigest(doc)
    fails = _failing(verify_certificate(doc))
    assert fails & {"claim-fields", "piece-certificates"}


def test_tamper_removed_piece_is_caught(touching_zero_doc):
    doc = copy.deepcopy(touching_zero_doc)
    doc["pieces"].pop(3)
    _redigest(doc)
    assert "pieces-rebuilt" in _failing(verify_certificate(doc))


def test_tamper_polynomial_is_caught(touching_zero_doc):
    doc = copy.deepcopy(touching_zero_doc)
    doc["pieces"][2]["polynomial"] = doc["pieces"][2]["polynomial"] + " + 1"
    _redigest(doc)
    # the stored description differs from the rebuilt piece's: a claim field, re-derived
    assert "claim-fields" in _failing(verify_certificate(doc))


@pytest.mark.parametrize("preset", ["highway", "track"])
def test_presets_falsified_with_exact_counterexample(preset):
    cfg = load_config(ROOT / "controllers" / "presets" / f"{preset}.toml")
    res = certify(cfg, time_budget=60)
    assert res.verdict is Verdict.FALSIFIED
    cx = res.counterexample
    again = exact_margin(cfg, cx.h, cx.v, cx.v1, cx.a1)
    assert again.margin < 0
    doc = certificate_from_result(res)
    assert verify_certificate(doc).ok
    bad = copy.deepcopy(doc)
    bad["counterexample"]["margin"] = "1"
    _redigest(bad)
    # the margin is re-derived from the stored state: the edited one differs
    assert "claim-fields" in _failing(verify_certificate(bad))
    moved = copy.deepcopy(doc)
    moved["counterexample"]["h"] = str(Fraction(doc["counterexample"]["h"]) + 10**6)
    _redigest(moved)
    assert _failing(verify_certificate(moved)) & {"counterexample", "claim-fields"}


def test_certified_is_never_falsified_by_denser_sampling(touching_zero_doc):
    """An independent 10x denser float sampling finds no negative margin beyond rounding."""
    cfg = load_config(TOUCHING_ZERO)
    rng = np.random.default_rng(7)
    n = 2_000_000
    v = rng.uniform(0, 32, n)
    v1 = np.clip(v + rng.uniform(-2, 2, n), 0, 32)
    b = rng.exponential(5.0, n) * (rng.uniform(0, 1, n) > 0.3)
    for a1 in (-3.0, 2.0):
        a1v = np.where((v1 <= 0) & (a1 < 0), 0.0, np.where((v1 >= 32) & (a1 > 0), 0.0, a1))
        m = margin_numpy(cfg, b, v, v1, a1v)
        assert m.min() >= -1e-9


def test_sos_second_method_on_engine_pieces():
    """The SOS prover certifies some real pieces; its certificates re-check exactly, and tampering fails."""
    from controllers.errors import CertificateError
    from verify.pieces import build_pieces
    from verify.prover import _try_sos, recheck_piece_certificate

    cfg = load_config(TOUCHING_ZERO)
    done = 0
    for pc in build_pieces(cfg).pieces:
        if len(pc.constraints) > 3:
            continue
        cert = _try_sos(pc, None)
        if cert is None:
            continue
        recheck_piece_certificate(pc, cert)
        bad = copy.deepcopy(cert)
        term = bad["sos"]["multipliers"][0]
        term["gram"][0][0] = str(F(term["gram"][0][0]) + 1)
        with pytest.raises(CertificateError):
            recheck_piece_certificate(pc, bad)
        done += 1
        if done >= 2:
            break
    assert done >= 1


def test_tolerance_gives_certified_with_tolerance_and_its_invariant_set():
    case = _molnar_cases(1, seed=5)[0]
    alpha = case["a_b"] * F(98, 100)  # exact condition falsified
    gamma = 2 * alpha * case["kappa"] * case["T"]
    cfg = parse_config(molnar_config(kappa=case["kappa"], T=case["T"], dsf=case["dsf"], hst=case["hst"],
                                     vmax=case["vmax"], alpha=alpha, beta=case["beta"], gamma=gamma))
    exact = certify(cfg, time_budget=60)
    assert exact.verdict is Verdict.FALSIFIED
    worst = -exact.counterexample.margin
    big = certify(cfg, tolerance=F(10) * (1 + worst), time_budget=60)
    assert big.verdict is Verdict.CERTIFIED_WITH_TOLERANCE
    doc = certificate_from_result(big)
    assert doc["tolerance"] is not None and "b >= -" in doc["invariant_set"]
    assert verify_certificate(doc).ok
    # a tolerance smaller than a confirmed violation is still falsified, with margin below -eps
    small = certify(cfg, tolerance=worst / 4, time_budget=60)
    assert small.verdict is Verdict.FALSIFIED and small.counterexample.margin < -worst / 4


def test_expression_rho_certifies_and_rechecks():
    """A user formula goes through the whole pipeline: pieces, proofs, certificate, re-check."""
    text = TOUCHING_ZERO.read_text().replace(
        'model = "time-headway"', 'model = "expression"\nformula = "d0 + T*v"\n[rho.params]'
    )
    cfg = parse_config(text)
    res = certify(cfg, time_budget=60)
    assert res.verdict is Verdict.CERTIFIED
    doc = certificate_from_result(res)
    assert verify_certificate(doc).ok


def test_formula_dividing_by_the_state_is_refused():
    from controllers.errors import FormulaError

    text = TOUCHING_ZERO.read_text().replace(
        'model = "time-headway"', 'model = "expression"\nformula = "d0 + T*v + 1/(v + 1)"\n[rho.params]'
    )
    with pytest.raises(FormulaError, match="divides by"):
        parse_config(text)
