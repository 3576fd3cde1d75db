"""Review (round 5, issue 14): Assumption 1's integer sign tables, point dedup and affine skip
never say "proven" wrongly, near the boundary of the assumption.

``rho = d0 + a v + b v^2 + c v v1 + d v1^2`` has ``rho_v = a + 2 b v + c v1``, affine in
``(v, v1)``: its least value on the speed box is the least at the four corners, an exact
rational computed here by hand. The coefficients are drawn so that this least value is within
a few thousandths of 0 (zero included), at a corner the strategy picks: PROVEN must mean
``min > 0``, REFUTED must give a point of the box where ``rho_v <= 0``.
"""

from __future__ import annotations

from fractions import Fraction as F

from hypothesis import given, settings, strategies as st

from verify.assumption1 import Assumption1Verdict, check_assumption1
from verify.config import parse_config

_CTL = """
[limits]
max_decel = 3.0
max_accel = 2.0
max_power = inf
[ccc]
variant = "tapered"
h_st = 5.0
kappa = 0.4
v_max = 32.0
alpha = 0.4
beta = 0.3
alpha_cc = 0.7
delta = 20.0
[cbf]
gamma = 0.5
"""


def _q(x: F) -> str:
    return str(x.numerator) if x.denominator == 1 else f'"{x}"'


@st.composite
def near_boundary(draw):
    vlo = F(draw(st.sampled_from([0, 0, 1, 3])))
    vhi = vlo + F(draw(st.integers(5, 30)))
    wlo = F(draw(st.sampled_from([0, 0, 2])))
    whi = wlo + F(draw(st.integers(5, 30)))
    b = F(draw(st.integers(-40, 40)), 1000)
    c = F(draw(st.integers(-100, 100)), 1000)
    d = F(draw(st.integers(-50, 50)), 1000)
    # choose a so that rho_v at the corner picked is delta (within a few thousandths of 0)
    cv, cw = draw(st.sampled_from([(vlo, wlo), (vlo, whi), (vhi, wlo), (vhi, whi)]))
    delta = F(draw(st.integers(-3, 3)), 1000)
    a = delta - 2 * b * cv - c * cw
    return (vlo, vhi), (wlo, whi), a, b, c, d


@settings(max_examples=60, deadline=None)
@given(case=near_boundary())
def test_proven_only_when_the_exact_least_rho_v_is_positive(case):
    (vlo, vhi), (wlo, whi), a, b, c, d = case
    text = (f'name = "a1"\n[rho]\nmodel = "expression"\nformula = "d0 + a*v + b*v**2 + c*v*v1 + e*v1**2"\n'
            f"[rho.params]\nd0 = 2\na = {_q(a)}\nb = {_q(b)}\nc = {_q(c)}\ne = {_q(d)}\n" + _CTL
            + f"[domain]\nv = [{_q(vlo)}, {_q(vhi)}]\nv1 = [{_q(wlo)}, {_q(whi)}]\na1 = [-3, 2]\n")
    cfg = parse_config(text, source="<review a1>")
    rv = lambda x, y: a + 2 * b * x + c * y  # noqa: E731
    least = min(rv(x, y) for x in (vlo, vhi) for y in (wlo, whi))
    res = check_assumption1(cfg.rho, cfg.domain)
    if res.verdict is Assumption1Verdict.PROVEN:
        assert least > 0, (case, res.method)
    elif res.verdict is Assumption1Verdict.REFUTED:
        assert least <= 0, (case, res.method)
    # UNKNOWN is allowed either way (undecided reported as undecided), but an affine rho_v is
    # decided at the corners: the tool should not need to give up here
    assert res.verdict is not Assumption1Verdict.UNKNOWN, (case, res.method)


@settings(max_examples=40, deadline=None)
@given(data=st.data())
def test_proven_only_when_positive_with_a_cubic_term(data):
    """``+ e v^3`` with ``b, e >= 0``: ``rho_v = a + 2 b v + c v1 + 3 e v^2`` is increasing in
    ``v >= 0`` (not affine: the branch-and-bound's case), so its least value is at ``v = v_lo``
    and an end of the ``v1`` range, again drawn within a few thousandths of 0."""
    vlo = F(data.draw(st.sampled_from([0, 1, 3])))
    vhi = vlo + F(data.draw(st.integers(5, 30)))
    wlo = F(data.draw(st.sampled_from([0, 2])))
    whi = wlo + F(data.draw(st.integers(5, 30)))
    b = F(data.draw(st.integers(0, 40)), 1000)
    e = F(data.draw(st.integers(0, 10)), 10000)
    c = F(data.draw(st.integers(-100, 100)), 1000)
    cw = data.draw(st.sampled_from([wlo, whi]))
    delta = F(data.draw(st.integers(-3, 3)), 1000)
    a = delta - 2 * b * vlo - c * cw - 3 * e * vlo ** 2
    text = (f'name = "a1"\n[rho]\nmodel = "expression"\nformula = "d0 + a*v + b*v**2 + c*v*v1 + e*v**3"\n'
            f"[rho.params]\nd0 = 2\na = {_q(a)}\nb = {_q(b)}\nc = {_q(c)}\ne = {_q(e)}\n" + _CTL
            + f"[domain]\nv = [{_q(vlo)}, {_q(vhi)}]\nv1 = [{_q(wlo)}, {_q(whi)}]\na1 = [-3, 2]\n")
    cfg = parse_config(text, source="<review a1 cubic>")
    least = min(a + 2 * b * vlo + c * y + 3 * e * vlo ** 2 for y in (wlo, whi))
    res = check_assumption1(cfg.rho, cfg.domain)
    if res.verdict is Assumption1Verdict.PROVEN:
        assert least > 0, res.method
    elif res.verdict is Assumption1Verdict.REFUTED:
        assert least <= 0, res.method
