"""Review (round 5, issue 14): near-threshold instances decided alike by both falsifier schedules.

The default schedule (first-confirmed: coarse stage, provers, dense stages at the first piece
not proven) may pick another counterexample than the exhaustive one (worst-found), never another
decided verdict. The random configurations of tests/property/test_engine_properties.py are rarely
near a threshold; these are: parameters bisected next to the least certified value of the
benchmark instances (tests/benchmarks/bench_engine.py), where a counterexample exists only in a
thin region (or not at all), with and without a tolerance. Both certificates must pass
verify-certificate. (The verdicts also agreed with the engine before issue 14, commit 7accc3d, and
with decide_config_z3 where it answered in 4 s: the review's differential run.)
"""

from __future__ import annotations

import sys
from fractions import Fraction as F
from pathlib import Path

import numpy as np
import pytest

from verify.certificate import certificate_from_result
from verify.checker import verify_certificate
from verify.config import parse_config
from verify.engine import Verdict, certify
from verify.falsifier import Search
from verify.pieces import build_pieces

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
import bench_engine as be  # noqa: E402

C = be._CONTROLLER
BRAKING = be.VARIANTS["touching_zero/braking"]

CASES = {
    # the cubic rho's k next to its threshold (about 2998)
    "cubic k=2998": (be._CUBIC.replace('k = "12775/4"', "k = 2998") + C, None),
    "cubic k=3000": (be._CUBIC.replace('k = "12775/4"', "k = 3000") + C, None),
    # gamma within 1e-4 of its least certified value (about 0.37488)
    "cubic gamma=7677/20480": (be._CUBIC + C.replace("gamma = 0.5", 'gamma = "7677/20480"'), None),
    "cubic gamma=3839/10240": (be._CUBIC + C.replace("gamma = 0.5", 'gamma = "3839/10240"'), None),
    # braking rho's tau next to its threshold (between 1.42 and 1.44), narrow closing bound too
    "braking tau=1.42": (BRAKING.replace("tau = 2.25", "tau = 1.42") + C, None),
    "braking tau=1.44": (BRAKING.replace("tau = 2.25", "tau = 1.44") + C, None),
    "narrow braking tau=1.42": (BRAKING.replace("tau = 2.25", "tau = 1.42") + be.NARROW, None),
    # IDM's T next to its threshold
    "idm T=3/2": (be._IDM.replace("T = 2.25", 'T = "3/2"') + C, None),
    "idm T=1509/1000": (be._IDM.replace("T = 2.25", 'T = "1509/1000"') + C, None),
    # under a tolerance: counterexamples above -eps must not decide, those below must
    "quadratic-braking eps=1/100": (be.VARIANTS["touching_zero/quadratic-braking"] + C, F(1, 100)),
    "quadratic-braking eps=3": (be.VARIANTS["touching_zero/quadratic-braking"] + C, F(3)),
    "cubic k=2900 eps=1/10": (be._CUBIC.replace('k = "12775/4"', "k = 2900") + C, F(1, 10)),
    "cubic k=2900 eps=1": (be._CUBIC.replace('k = "12775/4"', "k = 2900") + C, F(1)),
}

DECIDED = {Verdict.CERTIFIED, Verdict.CERTIFIED_WITH_TOLERANCE, Verdict.FALSIFIED}


@pytest.mark.parametrize("name", sorted(CASES))
def test_both_schedules_give_the_same_decided_verdict_near_a_threshold(name):
    text, tol = CASES[name]
    cfg = parse_config(text, source=f"<review {name}>")
    fast = certify(cfg, tolerance=tol, time_budget=60)
    slow = certify(cfg, tolerance=tol, time_budget=60, worst_counterexample=True)
    assert fast.verdict in DECIDED and slow.verdict in DECIDED, (fast.verdict, slow.verdict)
    assert fast.verdict is slow.verdict
    for res in (fast, slow):
        doc = certificate_from_result(res)
        rep = verify_certificate(doc)
        assert rep.ok, rep.failures()
        if res.verdict is Verdict.FALSIFIED:
            # a counterexample of the exact claim (under a tolerance the notes name the state of
            # the inflated set below -eps that refutes the tolerance claim: docs/verdicts.md)
            assert res.counterexample.margin < 0


def test_states_on_h_equal_0_stay_candidates_whatever_the_float_rounding():
    """Review of "states with h < 0 are not candidates": a state with exact ``h = 0`` where
    ``rho < 0`` (``b = -rho``) is a state of C ∩ D; the float ``h = rho + b`` of it rounds to a
    few ulps either side of 0, and it must stay among the candidates (only ``h < -1e-6 m`` is
    dropped). Where rho is about -434 m the rounding is ~1e-13 m, far inside the slack."""
    from verify.falsifier import _H_SLACK

    text = """name = "sampled"
[rho]
model = "sampled-braking"
d0 = "51/10"
b = "29/10"
B = "4/5"
A = "3/10"
eps = "7/10"
""" + be.NARROW
    cfg = parse_config(text)
    s = Search(cfg, b_max=float(build_pieces(cfg).b_max))
    v = np.linspace(20.0, 32.0, 400)
    w = v - 0.25
    rho = cfg.rho(v, w)
    assert rho.max() < -100  # rho < 0 on all these speeds
    # b = -rho, plus one ulp either way: exact h within an ulp of 0
    for b in (-rho, np.nextafter(-rho, -np.inf), np.nextafter(-rho, np.inf)):
        h = cfg.rho(v, w) + b
        assert np.abs(h).max() < _H_SLACK / 1e3
        for i in range(0, v.size, 7):  # one state at a time: each must be kept
            s.worst.clear()
            s._evaluate(b[i:i + 1], v[i:i + 1], w[i:i + 1])
            assert s.worst, f"the state with h = 0 (up to rounding) at v = {v[i]} was dropped"
    # states 1 mm below h = 0 are outside C ∩ D and are dropped
    s.worst.clear()
    s._evaluate(-rho - 1e-3, v, w)
    assert not s.worst
