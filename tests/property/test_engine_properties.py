"""Defining properties of the verdicts, on random configurations (Hypothesis).

* ``certified`` is never contradicted by an independent, 10x denser float sampling;
* every ``falsified`` counterexample has a negative exact margin, re-evaluated here;
* the default search (first-confirmed: coarse stage, provers, dense stages where a piece is
  not proven) and the exhaustive one give the same verdict, whatever the coarse stage's size.

Each example runs the whole engine (about a second), so these properties use their own
small example budget instead of the profile's.
"""

from __future__ import annotations

from fractions import Fraction as F

import numpy as np
from unittest import mock

from hypothesis import HealthCheck, event, given, settings, strategies as st

import verify.falsifier as falsifier

from verify.config import parse_config
from verify.engine import Verdict, certify
from verify.falsifier import exact_margin, margin_numpy


def _q(x: F) -> str:
    return str(x.numerator) if x.denominator == 1 else f'"{x}"'


def _dec(lo: int, hi: int, den: int):
    return st.integers(lo, hi).map(lambda k: F(k, den))


@st.composite
def configurations(draw):
    variant = draw(st.sampled_from(["tapered", "plain", "molnar"]))
    h_st = draw(_dec(20, 100, 10))
    kappa = draw(_dec(2, 9, 10))
    v_max = draw(_dec(10, 32, 1))
    alpha = draw(_dec(1, 12, 10))
    beta = draw(_dec(0, 12, 10))
    alpha_cc = draw(_dec(1, 10, 10))
    d0 = draw(_dec(0, 30, 10))
    T = draw(_dec(5, 30, 10))
    saturated = draw(st.booleans())
    closing = draw(st.sampled_from(["inf", "2", "5"]))
    gamma = draw(_dec(1, 10, 10))
    limits = ("max_decel = 3.0\nmax_accel = 2.0\nmax_power = 93000.0" if saturated
              else "max_decel = inf\nmax_accel = inf\nmax_power = inf")
    text = f"""
[limits]
{limits}
[ccc]
variant = "{variant}"
h_st = {_q(h_st)}
kappa = {_q(kappa)}
v_max = {_q(v_max)}
alpha = {_q(alpha)}
beta = {_q(beta)}
""" + (f"alpha_cc = {_q(alpha_cc)}\ndelta = 20\n" if variant == "tapered" else "") + f"""
[rho]
model = "time-headway"
d0 = {_q(d0)}
T = {_q(T)}
[domain]
v = [0, {_q(v_max)}]
v1 = [0, {_q(v_max)}]
a1 = [-3, 2]
closing_max = {closing}
[cbf]
gamma = {_q(gamma)}
"""
    return parse_config(text)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(cfg=configurations())
def test_verdicts_are_sound(cfg):
    res = certify(cfg, time_budget=30)
    event(res.verdict.value)
    if res.verdict is Verdict.FALSIFIED:
        cx = res.counterexample
        again = exact_margin(cfg, cx.h, cx.v, cx.v1, cx.a1)
        assert again is not None and again.margin < 0
    elif res.verdict is Verdict.CERTIFIED:
        rng = np.random.default_rng(1)
        n = 500_000
        dom = cfg.domain
        vlo, vhi, wlo, whi = (float(x) for x in (*dom.v, *dom.v1))
        v = rng.uniform(vlo, vhi, n)
        v1 = rng.uniform(wlo, whi, n)
        if dom.closing_max is not None:
            c = float(dom.closing_max)
            v1 = np.clip(v + rng.uniform(-c, c, n), wlo, whi)
        b = np.where(rng.uniform(0, 1, n) < 0.3, 0.0, rng.exponential(20.0, n))
        for a1 in (float(dom.a1[0]), float(dom.a1[1])):
            a1v = np.where((v1 <= wlo) & (a1 < 0), 0.0, np.where((v1 >= whi) & (a1 > 0), 0.0, a1))
            m = margin_numpy(cfg, b, v, v1, a1v)
            assert m.min() >= -1e-7, "a certified configuration has a sampled negative margin"


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(cfg=configurations())
def test_first_confirmed_and_worst_found_agree(cfg):
    """The default search stops at the first exactly confirmed counterexample; the exhaustive one
    (worst_counterexample=True) searches on. Same verdict, and both counterexamples violate the
    condition in exact arithmetic (re-evaluated here, not trusted); the first costs at most as
    many states."""
    fast = certify(cfg, time_budget=30)
    slow = certify(cfg, time_budget=30, worst_counterexample=True)
    event(fast.verdict.value)
    assert fast.verdict is slow.verdict
    assert fast.falsifier.search.value == "first-confirmed" and slow.falsifier.search.value == "worst-found"
    if fast.verdict is Verdict.FALSIFIED:
        for res in (fast, slow):
            cx = res.counterexample
            again = exact_margin(cfg, cx.h, cx.v, cx.v1, cx.a1)
            assert again is not None and again.margin == cx.margin < 0
        assert fast.falsifier.states <= slow.falsifier.states


@settings(max_examples=10, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(cfg=configurations(), n_coarse=st.sampled_from([2, 3]))
def test_a_coarse_stage_miss_never_changes_the_verdict(cfg, n_coarse):
    """With the coarse stage cut to 2 or 3 points per axis it misses more: the provers and the
    dense stages then answer, with the verdict of the exhaustive search, and no more states."""
    with mock.patch.object(falsifier, "N_COARSE", n_coarse):
        fast = certify(cfg, time_budget=30)
    slow = certify(cfg, time_budget=30, worst_counterexample=True)
    event(f"{fast.verdict.value}, provers {'provers' in fast.timings}")
    assert fast.verdict is slow.verdict
    assert fast.falsifier.states <= slow.falsifier.states
    if fast.verdict is Verdict.FALSIFIED:
        cx = fast.counterexample
        again = exact_margin(cfg, cx.h, cx.v, cx.v1, cx.a1)
        assert again is not None and again.margin == cx.margin < 0
