"""Property tests of the critical-distance models (docs/rho-models.md).

* The He-Orosz ``b_hat`` has its defining property: it is the least initial headway
  ``h0`` with ``h(t) >= tau v(t)`` for all ``t >= 0`` when the truck brakes at ``a_e``
  and the lead at ``a_l`` until standstill -- checked against the braking manoeuvre
  simulated on a fine time grid, and exactly (rational arithmetic) at the candidate
  times of the piecewise-quadratic ``h(t) - tau v(t)``; for ``a_e <= a_l`` and
  ``a_e > a_l`` and ``tau = 0``.
* Random valid parameters of every registered model: exact == numpy, the branches cover
  the point, and the monotonicity each built-in model is documented to have.
"""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
import pytest
import sympy
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from controllers.errors import FormulaError
from controllers.symbols import v as V, v1 as V1
from rho_models import Braking, make_rho_model
from tests.property.strategies import (
    allowed_formula_trees,
    rationals,
    rho_model_instances,
    speed_pairs,
)

F = Fraction


# ---- braking: the defining property ------------------------------------------------------
def _required_headway_grid(v, v1, tau, a_e, a_l, n=100_001):
    """max over a fine t-grid of ``x_e(t) - x_l(t) + tau v(t)`` (both brake to standstill)."""
    t_e, t_l = v / a_e, v1 / a_l
    t = np.linspace(0.0, max(t_e, t_l) * 1.001 + 1e-9, n)
    t = np.union1d(t, [t_e, t_l])
    x_e = np.where(t < t_e, v * t - a_e * t**2 / 2, v**2 / (2 * a_e))
    x_l = np.where(t < t_l, v1 * t - a_l * t**2 / 2, v1**2 / (2 * a_l))
    v_t = np.maximum(v - a_e * t, 0.0)
    return float(np.max(x_e - x_l + tau * v_t))


def _required_headway_exact(v, v1, tau, a_e, a_l):
    """The same maximum, exactly: ``x_e - x_l + tau v(t)`` is piecewise quadratic in t, so
    its maximum is at a breakpoint (t_e, t_l) or a stationary point of a piece."""
    t_e, t_l = v / a_e, v1 / a_l

    def g(t):
        x_e = v * t - a_e * t * t / 2 if t < t_e else v * v / (2 * a_e)
        x_l = v1 * t - a_l * t * t / 2 if t < t_l else v1 * v1 / (2 * a_l)
        return x_e - x_l + tau * max(v - a_e * t, F(0))

    w = v - a_e * tau
    cands = {F(0), t_e, t_l}
    if w > 0:
        cands.add(w / a_e)
    if a_e != a_l:
        cands.add((w - v1) / (a_e - a_l))
    return max(g(t) for t in cands if 0 <= t <= max(t_e, t_l))


def _braking_case(draw, relation):
    """Random (v, v1, tau, a_e, a_l) with every branch of b_hat drawn often."""
    a_e = draw(rationals(F(1, 2), 10, 20))
    if relation == "ae<=al":
        a_l = a_e + draw(st.one_of(st.just(F(0)), rationals(0, 8, 20)))
    else:
        a_l = a_e - draw(rationals(F(1, 20), a_e - F(1, 10), 20))  # 1/10 <= a_l < a_e (plausible range)
    tau = draw(st.one_of(st.just(F(0)), rationals(0, 1, 20)))
    v = draw(st.one_of(st.just(F(0)), rationals(0, 40, 16)))
    w = max(v - a_e * tau, F(0))
    # v1 = lam * w with lam inside one branch's interval (or v1 anywhere):
    # a_e <= a_l: [0, sqrt(a_l/a_e)] slow lead, above: fast lead;
    # a_e > a_l: [0, a_l/a_e] lead stops first, [a_l/a_e, 1] in between, [1, 3/2] fast
    if relation == "ae<=al":
        r = F(math.sqrt(a_l / a_e)).limit_denominator(10_000)
        marks = [F(0), r, 2 * r]
    else:
        marks = [F(0), a_l / a_e, F(1), F(3, 2)]
    i = draw(st.integers(0, len(marks) - 2))
    lam = marks[i] + (marks[i + 1] - marks[i]) * F(draw(st.integers(0, 1000)), 1000)
    v1 = draw(st.one_of(st.just(lam * w), rationals(0, 40, 16)))
    return v, v1, tau, a_e, a_l


@pytest.mark.parametrize("relation", ["ae<=al", "ae>al"])
@given(data=st.data())
def test_braking_is_the_least_safe_headway_simulated(data, relation):
    v, v1, tau, a_e, a_l = _braking_case(data.draw, relation)
    model = Braking(d0=0, tau=tau, a_e=a_e, a_l=a_l)
    b_hat = float(model(float(v), float(v1)))
    need = _required_headway_grid(float(v), float(v1), float(tau), float(a_e), float(a_l))
    # h0 = b_hat is safe along the whole manoeuvre (the grid maximum never exceeds it) ...
    assert need <= b_hat + 1e-9 * (1 + b_hat)
    # ... and it is the least such h0: the grid maximum comes within O(dt^2) of it
    assert b_hat - need <= 1e-5 * (1 + b_hat), (v, v1, tau, a_e, a_l, b_hat, need)


@pytest.mark.parametrize("relation", ["ae<=al", "ae>al"])
@given(data=st.data())
def test_braking_is_the_least_safe_headway_exactly(data, relation):
    v, v1, tau, a_e, a_l = _braking_case(data.draw, relation)
    model = Braking(d0=F(3), tau=tau, a_e=a_e, a_l=a_l)
    rho, rho_v, rho_v1 = model.exact(v, v1)
    assert rho - 3 == _required_headway_exact(v, v1, tau, a_e, a_l)
    assert rho_v >= tau and rho_v1 <= 0


# ---- every registered model at random valid parameters -------------------------------------
@given(rho_model_instances(), st.lists(speed_pairs(), min_size=1, max_size=4))
def test_exact_numpy_and_branch_cover_agree(model, points):
    poly = all(br.is_polynomial for br in model.branches())
    for v, v1 in points:
        assert any(br.contains(v, v1) for br in model.branches()), (model, v, v1)
        val = float(model(float(v), float(v1)))
        assert math.isfinite(val)
        if poly:
            rho, _, _ = model.exact(v, v1)
            assert math.isclose(float(rho), val, rel_tol=1e-12, abs_tol=1e-9)


_BUILTIN = ["time-headway", "braking", "quadratic-braking", "rss", "sampled-braking", "ttc"]


@given(rho_model_instances(_BUILTIN))
def test_builtin_models_monotone_as_documented(model):
    v, v1 = np.meshgrid(np.linspace(0, 40, 41), np.linspace(0, 40, 41))
    rho, rv, rv1 = model(v, v1), model.rho_v(v, v1), model.rho_v1(v, v1)
    assert np.all(rv >= 0) and np.all(rv1 <= 0)
    d0 = float(model.d0)
    if model.name in ("time-headway", "braking", "rss", "ttc"):
        assert np.all(rho >= d0 - 1e-12)
    # where Assumption 1 (rho_v > 0) must hold
    expect = {
        "time-headway": np.ones_like(v, dtype=bool),
        "braking": np.full(v.shape, model.name == "braking" and getattr(model, "tau", 0) > 0),
        "ttc": v > v1,
        "quadratic-braking": (v > 0) | (getattr(model, "tau", 0) > 0),
        "sampled-braking": (v > 0) | (getattr(model, "eps", 0) > 0),
        "rss": np.zeros_like(v, dtype=bool),
    }[model.name]
    assert np.all(rv[expect] > 0)


@given(rho_model_instances(["braking"]), speed_pairs())
def test_braking_tau_zero_breaks_assumption_1_only_where_lead_is_fast(model, pt):
    v, v1 = pt
    rho, rho_v, _ = model.exact(v, v1)
    if model.tau == 0 and v > 0:
        slow_lead = model.a_e * v1 * v1 < model.a_l * v * v if model.a_e <= model.a_l else v1 < v
        assert (rho_v > 0) == slow_lead
    assert rho >= model.d0 + model.tau * v


@given(rationals(0, 10, 10), rationals(F(1, 10), 3, 10), speed_pairs())
def test_expression_reproduces_builtin_time_headway(d0, T, pt):
    v, v1 = pt
    a = make_rho_model("time-headway", {"d0": d0, "T": T})
    b = make_rho_model("expression", {"formula": "d0 + T*v", "params": {"d0": d0, "T": T}})
    assert a.exact(v, v1) == b.exact(v, v1)


@settings(max_examples=60, suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(allowed_formula_trees(max_leaves=10), st.lists(speed_pairs(), min_size=1, max_size=3))
def test_random_expression_models_are_consistent_or_rejected(pair, points):
    """Random formulas: accepted on the domain (and then the formula read literally, numpy and
    the exact evaluation by branches agree at every point of D) or refused with a FormulaError
    (e.g. discontinuous, decided exactly), never anything else."""
    from verify.domain import Domain
    from verify.rho_domain import analyse_rho_on_domain

    text, _ = pair
    try:
        model = make_rho_model("expression", {"formula": text, "params": {"d0": 2, "T": F(6, 5)}})
        analyse_rho_on_domain(model, Domain(v=(0, 40), v1=(0, 40), a1=(-1, 1)))
    except FormulaError:
        return
    expr = model.expression()
    for v, v1 in points:
        if not (0 <= v <= 40 and 0 <= v1 <= 40):
            continue
        want = expr.subs({V: sympy.Rational(v), V1: sympy.Rational(v1)})
        got = float(model(float(v), float(v1)))
        if want.is_Rational:
            assert math.isclose(got, float(want), rel_tol=1e-9, abs_tol=1e-9), (text, v, v1)
            assert any(br.contains(v, v1) for br in model.branches())
            # every branch whose closed region contains the point gives the literal value
            for br in model.branches():
                if br.contains(v, v1):
                    val = br.expr.subs({V: sympy.Rational(v), V1: sympy.Rational(v1)})
                    assert val == want, (text, v, v1, br.meaning)
            assert model.exact(v, v1)[0] == F(int(want.p), int(want.q)), (text, v, v1)
        else:  # no sqrt in these formulas: only a division by zero at this very point
            assert want.has(sympy.zoo, sympy.nan, sympy.oo), (text, v, v1, want)
