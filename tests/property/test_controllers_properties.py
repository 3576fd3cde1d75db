"""Property tests of ``controllers``: numpy == exact == sympy pieces, filter algebra.

Random parameters and states come from the shared strategies (tests/property/strategies.py);
states include the law's breakpoints h_st, h_go, h_CC exactly and v1 = v_max exactly.
"""

from __future__ import annotations

from fractions import Fraction

import numpy as np
import pytest
import sympy
from hypothesis import given, settings
from hypothesis import strategies as st

from controllers import (
    ActiveController,
    CCCVariant,
    ccc_command,
    ccc_command_exact,
    ccc_law_pieces,
    effective_input,
    effective_input_exact,
    gain_A,
    gain_A_exact,
    gain_B,
    gain_B_exact,
    range_policy,
    range_policy_exact,
    safety_filter,
    safety_filter_exact,
    saturate,
    saturate_exact,
    upper_limit,
    upper_limit_exact,
)
from controllers.symbols import h as H, v as V, v1 as V1
from tests.property.strategies import ccc_params, ccc_states, input_limits, rationals, speeds

VARIANTS = list(CCCVariant)
FAST = settings(max_examples=150, deadline=None)


def close(x: float, exact: Fraction, scale: float = 1.0) -> bool:
    return abs(float(x) - float(exact)) <= 1e-9 * (1.0 + abs(float(exact)) + scale)


# ---------------------------------------------------------------------------------------
# CCC law: numpy vs exact
# ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("variant", VARIANTS, ids=lambda x: x.value)
@FAST
@given(data=st.data())
def test_ccc_numpy_equals_exact(variant, data):
    params = data.draw(ccc_params(variant))
    h, v, v1 = data.draw(ccc_states(params))
    exact = ccc_command_exact(params, h, v, v1)
    num = ccc_command(params, float(h), float(v), float(v1))
    assert isinstance(num, np.ndarray) and num.dtype == np.float64
    assert close(num, exact, scale=float(params.h_cc))
    # the parts, too
    assert close(range_policy(float(h), params), range_policy_exact(h, params))
    assert gain_A(float(h), params) == float(gain_A_exact(h, params))
    assert close(gain_B(float(h), params), gain_B_exact(h, params))


@pytest.mark.parametrize("variant", VARIANTS, ids=lambda x: x.value)
@settings(max_examples=40, deadline=None)
@given(data=st.data())
def test_ccc_vectorised_equals_pointwise(variant, data):
    params = data.draw(ccc_params(variant))
    states = data.draw(st.lists(ccc_states(params), min_size=1, max_size=20))
    hs, vs, v1s = (np.array([float(s[i]) for s in states]) for i in range(3))
    out = ccc_command(params, hs, vs, v1s)
    assert out.shape == hs.shape
    for k, (h, v, v1) in enumerate(states):
        assert close(out[k], ccc_command_exact(params, h, v, v1), scale=float(params.h_cc))


@FAST
@given(params=ccc_params(CCCVariant.TAPERED), v=speeds(40), v1=speeds(40))
def test_jump_convention_at_h_cc(params, v, v1):
    """At h = h_CC exactly A = alpha (both forms); just above, alpha_cc."""
    assert gain_A_exact(params.h_cc, params) == params.alpha
    assert gain_A(float(params.h_cc), params) == float(params.alpha)
    above = params.h_cc + Fraction(1, 100)
    assert gain_A_exact(above, params) == params.alpha_cc
    assert ccc_command_exact(params, params.h_cc, v, v1) == params.alpha * (params.v_max - v)


# ---------------------------------------------------------------------------------------
# CCC law: sympy pieces vs the law
# ---------------------------------------------------------------------------------------
def _check_pieces_at(params, pieces, h, v, v1):
    containing = [p for p in pieces if p.contains(h, v1)]
    assert containing, f"no piece contains h={h}, v1={v1}"
    law = ccc_command_exact(params, h, v, v1)
    num = ccc_command(params, float(h), float(v), float(v1))
    at_jump = params.variant is CCCVariant.TAPERED and h == params.h_cc
    if at_jump:
        left = params.alpha * (params.v_max - v)
        right = params.alpha_cc * (params.v_max - v)
        values = {p.evaluate_exact(h, v, v1) for p in containing}
        assert values <= {left, right}
        # the pieces of both sides include the boundary h = h_CC
        assert any(p.contains(params.h_cc - params.delta / 2, v1) for p in containing)
        assert any(p.contains(params.h_cc + 1, v1) for p in containing)
        assert law == left
    else:
        for p in containing:
            assert p.evaluate_exact(h, v, v1) == law, p.label
            assert close(num, p.evaluate_exact(h, v, v1), scale=float(params.h_cc))


@pytest.mark.parametrize("variant", VARIANTS, ids=lambda x: x.value)
@settings(max_examples=60, deadline=None)
@given(data=st.data())
def test_pieces_cover_and_agree(variant, data):
    params = data.draw(ccc_params(variant))
    pieces = ccc_law_pieces(params)
    for g in (g for p in pieces for g in p.region):
        assert sympy.Poly(g, H, V1).total_degree() <= 1
    for h, v, v1 in data.draw(st.lists(ccc_states(params), min_size=1, max_size=15)):
        _check_pieces_at(params, pieces, h, v, v1)


@settings(max_examples=30, deadline=None)
@given(params=ccc_params(), data=st.data())
def test_piece_evaluation_equals_sympy_subs(params, data):
    """The fast exact evaluator of LawPiece is sympy substitution."""
    h, v, v1 = data.draw(ccc_states(params))
    for p in ccc_law_pieces(params):
        sub = p.expr.subs({H: sympy.Rational(h.numerator, h.denominator),
                           V: sympy.Rational(v.numerator, v.denominator),
                           V1: sympy.Rational(v1.numerator, v1.denominator)})
        assert sympy.Rational(sub) == sympy.Rational(*p.evaluate_exact(h, v, v1).as_integer_ratio())
        inside = all(bool(g.subs({H: sympy.Rational(h.numerator, h.denominator),
                                  V1: sympy.Rational(v1.numerator, v1.denominator)}) >= 0)
                     for g in p.region)
        assert inside == p.contains(h, v1)


# ---------------------------------------------------------------------------------------
# saturation
# ---------------------------------------------------------------------------------------
u_values = rationals(-20, 20, 100)


@FAST
@given(limits=input_limits(), u=u_values, v=st.one_of(st.just(Fraction(0)), rationals(-1, 60, 100)))
def test_saturation_numpy_equals_exact(limits, u, v):
    up = upper_limit_exact(v, limits)
    up_num = upper_limit(float(v), limits)
    assert (up is None and up_num == np.inf) or close(up_num, up)
    s = saturate_exact(u, v, limits)
    assert close(saturate(float(u), float(v), limits), s)
    e = effective_input_exact(u, v, limits)
    assert close(effective_input(float(u), float(v), limits), e)
    # within the limits
    if limits.u_low is not None:
        assert s >= -limits.u_low
    if up is not None:
        assert s <= up
    if v <= 0 and limits.u_up is not None:
        assert up == limits.u_up  # no power term at v <= 0
    # a stopped truck does not reverse; elsewhere effective = sat
    assert e == (max(s, 0) if v == 0 else s)


@FAST
@given(limits=input_limits(), u=u_values, w=u_values, v=rationals(0, 40, 100))
def test_saturation_monotone(limits, u, w, v):
    lo, hi = min(u, w), max(u, w)
    assert saturate_exact(lo, v, limits) <= saturate_exact(hi, v, limits)


# ---------------------------------------------------------------------------------------
# safety filter
# ---------------------------------------------------------------------------------------
maybe_u = st.one_of(st.none(), u_values)


@FAST
@given(limits=input_limits(), u_acc=maybe_u, u_ccc=maybe_u, u_pcc=maybe_u, v=rationals(0, 40, 100))
def test_safety_filter_algebra(limits, u_acc, u_ccc, u_pcc, v):
    inputs = (u_acc, u_ccc, u_pcc)
    if all(x is None for x in inputs):
        return
    u, active = safety_filter_exact(u_acc, u_ccc, u_pcc, v, limits)
    un, an = safety_filter(*(None if x is None else float(x) for x in inputs), float(v), limits)
    assert close(un, u)
    assert an.dtype == np.int8 and int(an) == active.code
    assert ActiveController.from_code(int(an)) is active
    present = [x for x in inputs if x is not None]
    # sat(min) == min(sat): eq:safetyfilter, sat monotone
    assert u == min(saturate_exact(x, v, limits) for x in present)
    for x in present:
        assert u <= saturate_exact(x, v, limits)
    # the active controller is a minimiser, and ties go to the earliest (ACC, CCC, PCC)
    chosen = inputs[active.code]
    assert chosen is not None and chosen == min(present)
    assert all(x is None or x > chosen for x in inputs[: active.code])
    if u_pcc is not None and all(x is None or u_pcc < x for x in (u_acc, u_ccc)):
        assert active is ActiveController.PCC and u == saturate_exact(u_pcc, v, limits)
    # within the limits
    if limits.u_low is not None:
        assert u >= -limits.u_low
    up = upper_limit_exact(v, limits)
    if up is not None:
        assert u <= up


@settings(max_examples=40, deadline=None)
@given(limits=input_limits(),
       rows=st.lists(st.tuples(u_values, u_values, u_values, rationals(0, 40, 100)),
                     min_size=1, max_size=25))
def test_safety_filter_vectorised(limits, rows):
    cols = [np.array([float(r[i]) for r in rows]) for i in range(4)]
    u, active = safety_filter(*cols, limits)
    assert u.shape == active.shape == (len(rows),)
    for k, r in enumerate(rows):
        ue, ae = safety_filter_exact(*r, limits)
        assert close(u[k], ue) and active[k] == ae.code


_LEAVES = [H, V, V1, sympy.Symbol("x"), sympy.Integer(0), sympy.Rational(3, 7), sympy.Integer(-2),
           sympy.Float(0.5), sympy.sqrt(2), sympy.pi]


@st.composite
def _trees(draw, depth=3):
    """Random sympy trees over the law's symbols, another symbol, rationals, a float, sqrt(2), pi."""
    if depth == 0 or draw(st.booleans()):
        return draw(st.sampled_from(_LEAVES))
    kind = draw(st.sampled_from(["add", "mul", "pow", "sqrt"]))
    if kind == "pow":
        return sympy.Pow(draw(_trees(depth - 1)), draw(st.sampled_from([0, 1, 2, 3, -1])))
    if kind == "sqrt":
        return sympy.sqrt(draw(_trees(depth - 1)))
    args = draw(st.lists(_trees(depth - 1), min_size=2, max_size=3))
    return (sympy.Add if kind == "add" else sympy.Mul)(*args)


def _sympy_accepts(expr, region) -> bool:
    """The sympy tests of LawPiece.__post_init__, as they were before the plain-tree fast path."""
    allowed = {H, V, V1}
    if not expr.free_symbols <= allowed or not expr.is_polynomial(H, V, V1):
        return False
    if not all(c.is_Rational for c in sympy.Poly(expr, H, V, V1).coeffs()):
        return False
    for g in region:
        if (not g.free_symbols <= {H, V1} or not g.is_polynomial(H, V1)
                or sympy.Poly(g, H, V1).total_degree() > 1
                or not all(c.is_Rational for c in sympy.Poly(g, H, V1).coeffs())):
            return False
    return True


@settings(max_examples=150, deadline=None)
@given(_trees(), st.lists(_trees(depth=2), max_size=2))
def test_law_piece_accepts_exactly_what_the_sympy_tests_accept(expr, region):
    # the plain-tree walk only short-cuts expressions the sympy tests accept; everything else
    # is decided by those tests, so acceptance is unchanged
    from controllers.ccc_law import LawPiece
    from controllers.errors import ConfigError

    try:
        expected = _sympy_accepts(expr, region)
    except sympy.PolynomialError:
        expected = None  # the sympy tests themselves raise: LawPiece must not accept silently
    try:
        LawPiece(expr=expr, region=tuple(region), meaning="m", label="l")
        accepted = True
    except ConfigError:
        accepted = False
    except sympy.PolynomialError:
        accepted = None
    assert accepted == expected
