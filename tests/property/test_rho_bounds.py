"""``verify.pieces.rho_bounds`` bounds rho on D from both sides, also for a ``sqrt`` branch.

The lower bound is a claim the certificate prints (``domain.rho_bounds``, "rho on D" in the
report) and the tail of the pieces rests on it (``b_max = h_law - rho_min``, docs/verification.md#the-pieces):
a bound above some value of rho would be a false statement. The attack: a sqrt argument that
dips towards 0 inside a sub-box, where interval arithmetic overestimates its range below 0.
"""

from __future__ import annotations

import functools
from fractions import Fraction as F

from hypothesis import given, settings, strategies as st

import rho_models
from verify.config import config_with, load_config
from verify.enclosure import NowhereDefined, Undefined, enclose
from verify._interval import Interval
from verify.pieces import rho_bounds
from controllers.symbols import v as V, v1 as V1


@functools.lru_cache(maxsize=None)
def _cfg(formula: str):
    rho = rho_models.make_rho_model("expression", {"formula": formula, "params": {}})
    return config_with(load_config("touching_zero"), rho=rho)


def _value_enclosure(cfg, v: F, v1: F) -> Interval:
    (br,) = cfg.rho.branches()
    return enclose(br.expr, {V: Interval.point(v), V1: Interval.point(v1)}, 30)


def test_a_dip_inside_a_sub_box_is_bounded():
    # rho = 7.5 m at v = 5 (the sqrt argument (v - 5)^2 + 1 is least there); its naive range on
    # the sub-box [4, 6] reaches below 0, which once made the sub-box be skipped and the bound
    # read rho >= 14.2 m on D
    cfg = _cfg("2 + v/10 + 5*sqrt(v**2 - 10*v + 26)")
    lo, hi = rho_bounds(cfg)
    at = _value_enclosure(cfg, F(5), F(10))
    assert at.lo == at.hi == F(15, 2)
    assert lo <= F(15, 2) <= hi


#: sqrt arguments (v - p)^2 + q that dip inside a sub-box of the 16 x 16 grid (p = 5: [4, 6];
#: p = 20: [20, 22] starts at the dip)
FORMULAS = ["2 + v/10 + 5*sqrt(v**2 - 10*v + 26)", "2 + v/2 + 3*sqrt(v**2 - 40*v + 404)"]


@settings(max_examples=300, deadline=None)
@given(i=st.sampled_from(range(len(FORMULAS))), v=st.fractions(0, 32, max_denominator=64),
       v1=st.fractions(0, 32, max_denominator=8))
def test_rho_bounds_enclose_every_value(i, v, v1):
    cfg = _cfg(FORMULAS[i])
    lo, hi = rho_bounds_of(FORMULAS[i])
    at = _value_enclosure(cfg, v, v1)  # contains the exact value
    assert lo <= at.hi and at.lo <= hi, (FORMULAS[i], v, v1, lo, hi, at)


@functools.lru_cache(maxsize=None)
def rho_bounds_of(formula: str):
    return rho_bounds(_cfg(formula))


def test_defined_only_cuts_a_sqrt_argument_at_0():
    x = V
    with_dip = (x - 5) ** 2 + 1  # >= 1, but its naive range on [4, 6] is [-18, 22]
    import sympy

    e = sympy.sqrt(sympy.expand(with_dip))
    box = {V: Interval(F(4), F(6)), V1: Interval.point(F(0))}
    try:
        enclose(e, box)
        raise AssertionError("the naive range reaches below 0: Undefined expected")
    except NowhereDefined:
        raise AssertionError("the argument is positive at v = 5: not nowhere defined")
    except Undefined:
        pass
    iv = enclose(e, box, defined_only=True)
    assert iv.lo <= 1 <= iv.hi  # sqrt at v = 5
    # an argument below 0 on the whole box: defined nowhere
    neg = sympy.sqrt(-1 - V ** 2)
    try:
        enclose(neg, box, defined_only=True)
        raise AssertionError("NowhereDefined expected")
    except NowhereDefined:
        pass
