"""Verdicts of :func:`verify.engine.certify` (first-confirmed counterexamples) against an
independent pointwise margin of eq:app_CBF.

* ``falsified`` carries a state of ``C ∩ D`` (``b >= 0``, ``h >= 0``, the domain, the a1 rules
  at the ``v1`` faces) whose margin, recomputed from ``ccc_command_exact``,
  ``effective_input_exact`` and the rho formula's own sympy value and derivatives, is ``< 0``;
* ``certified``: that margin is ``>= 0`` at random exact states of ``C ∩ D`` (and at the
  states where it touches zero, the standstill of touching_zero);
* ``certified-with-tolerance eps``: it is ``>= -eps`` at random states of the inflated set
  ``b >= -eps/gamma``;
* configurations whose margin touches zero (exactly 0, not representable in floats) are not
  falsified.
"""

from __future__ import annotations

import functools
import random
from fractions import Fraction as F

import pytest
import sympy
from hypothesis import HealthCheck, event, given, settings, strategies as st

from controllers.ccc_law import ccc_command_exact
from controllers.saturation import effective_input_exact
from controllers.symbols import v as V, v1 as V1
from tests.property.test_pieces_independent import configs
from verify.config import config_with, load_config
from verify.engine import Verdict, certify


@functools.lru_cache(maxsize=256)
def _branches(rho):
    return [(sympy.sympify(br.expr), sympy.diff(br.expr, V), sympy.diff(br.expr, V1), tuple(br.region))
            for br in rho.branches()]


def _at(expr, v, v1) -> F:
    x = sympy.sympify(expr).subs({V: sympy.Rational(v.numerator, v.denominator),
                                  V1: sympy.Rational(v1.numerator, v1.denominator)})
    assert x.is_Rational, x
    return F(int(x.p), int(x.q))


def margin(cfg, h, v, v1, a1, *, b_lo=F(0)):
    """The margin at an admissible state (the first rho branch containing ``(v, v1)``, as
    ``rho.exact`` chooses), or ``None`` if the state is not one of ``{b >= b_lo} ∩ D``."""
    dom = cfg.domain
    if not (dom.v[0] <= v <= dom.v[1] and dom.v1[0] <= v1 <= dom.v1[1] and dom.a1[0] <= a1 <= dom.a1[1]):
        return None
    if dom.closing_max is not None and abs(v - v1) > dom.closing_max:
        return None
    if (v1 == dom.v1[0] and a1 < 0) or (v1 == dom.v1[1] and a1 > 0):
        return None
    for e, ev, ev1, region in _branches(cfg.rho):
        if all(_at(g, v, v1) >= 0 for g in region):
            rho, rv, rv1 = _at(e, v, v1), _at(ev, v, v1), _at(ev1, v, v1)
            break
    else:
        raise AssertionError(("no branch", v, v1))
    b = h - rho
    if b < b_lo or h < 0:
        return None
    u_eff = effective_input_exact(ccc_command_exact(cfg.ccc, h, v, v1), v, cfg.limits)
    return (v1 - v) - rv * u_eff - rv1 * a1 + F(cfg.gamma) * b


def _check_result(cfg, res, eps, pick):
    """``pick()`` returns an integer in [0, 64] (a hypothesis draw or a seeded random)."""
    dom = cfg.domain
    if res.verdict is Verdict.FALSIFIED:
        cx = res.counterexample
        assert cx is not None and cx.exact
        m = margin(cfg, cx.h, cx.v, cx.v1, cx.a1)
        assert m is not None, ("counterexample not a state of C ∩ D", cx)
        assert m == cx.margin and m < 0, (m, cx.margin)
        return
    assert res.counterexample is None or res.verdict is not Verdict.CERTIFIED
    if res.verdict not in (Verdict.CERTIFIED, Verdict.CERTIFIED_WITH_TOLERANCE):
        return
    floor = F(0) if res.verdict is Verdict.CERTIFIED else -eps
    b_lo = F(0) if res.verdict is Verdict.CERTIFIED else -eps / F(cfg.gamma)
    (vlo, vhi), (v1lo, v1hi), (alo, ahi) = dom.v, dom.v1, dom.a1
    for _ in range(40):
        t = [F(pick(), 64) for _ in range(4)]
        v = vlo + (vhi - vlo) * t[0]
        v1 = v1lo + (v1hi - v1lo) * t[1]
        a1 = alo if t[3] < F(1, 2) else ahi
        rho = None
        for e, _, _, region in _branches(cfg.rho):
            if all(_at(g, v, v1) >= 0 for g in region):
                rho = _at(e, v, v1)
                break
        h = max(rho + b_lo + (res.piece_set.b_max - b_lo) * t[2] * 2, F(0))
        m = margin(cfg, h, v, v1, a1, b_lo=b_lo)
        if m is not None:
            assert m >= floor, (res.verdict, h, v, v1, a1, m)


@pytest.mark.slow
@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.filter_too_much, HealthCheck.too_slow])
@given(cfg=configs(), eps=st.sampled_from([None, None, F(1, 10), F(1)]), data=st.data())
def test_verdicts_agree_with_the_pointwise_margin(cfg, eps, data):
    if eps is not None and not cfg.gamma:
        eps = None
    res = certify(cfg, tolerance=eps, time_budget=3)
    event(res.verdict.value)
    _check_result(cfg, res, eps, lambda: data.draw(st.integers(0, 64)))


@settings(max_examples=6, deadline=None, suppress_health_check=[HealthCheck.filter_too_much, HealthCheck.too_slow])
@given(cfg=configs(), data=st.data())
def test_verdicts_agree_with_the_pointwise_margin_quick(cfg, data):
    res = certify(cfg, time_budget=1)
    event(res.verdict.value)
    _check_result(cfg, res, None, lambda: data.draw(st.integers(0, 64)))


@settings(max_examples=12, deadline=None)
@given(T=st.integers(1, 60), d0=st.integers(0, 40), gamma=st.integers(1, 30), den=st.sampled_from([3, 7, 10, 1000]),
       data=st.data())
def test_margins_touching_zero_are_not_falsified(T, d0, gamma, den, data):
    # touching_zero: the margin is exactly 0 at standstill for any time headway; with
    # non-dyadic T, d0, gamma the float margin there may be a hair below 0
    cfg = config_with(load_config("touching_zero"), rho=_time_headway(F(d0, den), F(T, den) + F(1, 2)),
                      gamma=F(gamma, den))
    res = certify(cfg, time_budget=2)
    _check_result(cfg, res, None, lambda: data.draw(st.integers(0, 64)))
    zero = margin(cfg, F(d0, den), F(0), F(0), F(0))
    if zero is not None and zero == 0:
        assert res.verdict is not Verdict.FALSIFIED or res.counterexample.margin < 0


def _time_headway(d0, T):
    import rho_models

    return rho_models.make_rho_model("time-headway", {"d0": d0, "T": T})


def test_touching_zero_is_certified_and_touches_zero():
    cfg = load_config("touching_zero")
    res = certify(cfg)
    assert res.verdict is Verdict.CERTIFIED
    rho = cfg.rho.exact(F(0), F(0))[0]
    assert margin(cfg, rho, F(0), F(0), F(0)) == 0  # the margin is exactly 0 at standstill


@pytest.mark.parametrize("eps", [F(1, 20), F(1, 10), F(1, 2), F(1)])
def test_tolerance_runs_of_molnar_tolerance(eps):
    # least exact margin -1/10 at b = 0; a falsified verdict under --tolerance carries an exact
    # negative margin of C ∩ D (the exact claim fails), certified-with-tolerance only when
    # m >= -eps is proven on the inflated set
    cfg = load_config("molnar_tolerance")
    res = certify(cfg, tolerance=eps, time_budget=20)
    rnd = random.Random(0)
    _check_result(cfg, res, eps, lambda: rnd.randint(0, 64))
    if res.verdict is Verdict.FALSIFIED:
        assert res.counterexample.margin < 0
    if eps >= 1:
        assert res.verdict is Verdict.CERTIFIED_WITH_TOLERANCE


@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(name=st.sampled_from(["touching_zero", "touching_zero_moving_lead", "touching_zero_truck"]),
       dt_c=st.sampled_from([F(1, 10), F(1, 4)]), e_h=st.sampled_from([F(0), F(1), F(3)]),
       alpha=st.integers(1, 40), eps=st.sampled_from([None, F(1, 2)]), data=st.data())
def test_robust_verdicts_agree_with_the_pointwise_margin(name, dt_c, e_h, alpha, eps, data):
    # an implementation's falsified verdict carries a counterexample of the IDEAL condition
    # (every error 0; (R) at e = 0 implies it), exactly negative at a state of C ∩ D
    cfg = config_with(load_config(name), dt_c=dt_c, e_h=e_h, alpha=F(alpha, 20))
    res = certify(cfg, tolerance=eps, time_budget=3)
    event(res.verdict.value)
    if res.verdict is Verdict.FALSIFIED:
        cx = res.counterexample
        m = margin(cfg, cx.h, cx.v, cx.v1, cx.a1)
        assert m is not None and m == cx.margin and m < 0, (cx, m)


@pytest.mark.parametrize("T,d0", [("1/2", 1), ("2", 3)])
def test_irrational_rho_counterexamples_are_negative_to_40_digits(T, d0):
    # rho = d0 + T sqrt(v^2 + v1^2 + 1) is irrational at the counterexample: the stored margin
    # is a rigorous upper bound; the algebraic margin evaluated by sympy to 40 digits is < 0
    # and b = h - rho >= 0 (the state is in C)
    import rho_models

    rho = rho_models.make_rho_model("expression", {"formula": "d0 + T*sqrt(v**2 + v1**2 + 1)",
                                                   "params": {"d0": d0, "T": F(T)}})
    cfg = config_with(load_config("touching_zero"), rho=rho)
    res = certify(cfg, time_budget=5)
    if res.verdict is not Verdict.FALSIFIED:
        assert res.verdict is Verdict.INCONCLUSIVE  # a sqrt piece is never proven
        return
    cx = res.counterexample
    q = lambda x: sympy.Rational(x.numerator, x.denominator)  # noqa: E731
    e = rho.branches()[0].expr
    s = {V: q(cx.v), V1: q(cx.v1)}
    u_eff = effective_input_exact(ccc_command_exact(cfg.ccc, cx.h, cx.v, cx.v1), cx.v, cfg.limits)
    b = q(cx.h) - e.subs(s)
    m = ((s[V1] - s[V]) - sympy.diff(e, V).subs(s) * q(u_eff) - sympy.diff(e, V1).subs(s) * q(cx.a1)
         + q(F(cfg.gamma)) * b)
    assert sympy.N(b, 40) >= 0 and sympy.N(m, 40) < 0
    assert sympy.N(m, 40) <= sympy.N(q(cx.margin), 40)  # the stored margin bounds it from above
