"""Shared Hypothesis strategies (one module for every property test; sections per package)."""

# ---------------------------------------------------------------------------------------
# controllers: exact rationals, CCCParams, InputLimits, states (h, v, v1)
# ---------------------------------------------------------------------------------------
import math as _math
from fractions import Fraction as _Fraction

from hypothesis import strategies as _st

from controllers.ccc import CCCParams as _CCCParams, CCCVariant as _CCCVariant
from controllers.limits import InputLimits as _InputLimits


def rationals(lo, hi, denominator: int = 100):
    """Fractions ``k/denominator`` in ``[lo, hi]`` (exact, so numpy/exact comparisons are fair)."""
    lo_k = _math.ceil(_Fraction(lo) * denominator)
    hi_k = _math.floor(_Fraction(hi) * denominator)
    return _st.integers(lo_k, hi_k).map(lambda k: _Fraction(k, denominator))


def ccc_variants():
    return _st.sampled_from(list(_CCCVariant))


@_st.composite
def ccc_params(draw, variant=None):
    """CCCParams over a wide but realistic range (h_st may be 0; gains may be 0)."""
    if variant is None:
        variant = draw(ccc_variants())
    return _CCCParams(
        variant=variant,
        h_st=draw(rationals(0, 20, 2)),
        kappa=draw(rationals(_Fraction(1, 10), 2, 20)),
        v_max=draw(rationals(1, 40, 2)),
        alpha=draw(rationals(0, 2, 20)),
        beta=draw(rationals(0, 2, 20)),
        alpha_cc=draw(rationals(0, 2, 20)),
        delta=draw(rationals(1, 40, 2)),
    )


@_st.composite
def input_limits(draw, allow_none: bool = True):
    """InputLimits; each limit may be absent (None = TOML inf) when ``allow_none``."""

    def maybe(strategy):
        return _st.one_of(_st.none(), strategy) if allow_none else strategy

    return _InputLimits(
        u_low=draw(maybe(rationals(_Fraction(1, 10), 10, 10))),
        u_up=draw(maybe(rationals(_Fraction(1, 10), 5, 10))),
        max_power=draw(maybe(rationals(1000, 400000, 1))),
        effective_mass=draw(_st.one_of(_st.just(_Fraction(9157)), rationals(500, 40000, 1))),
    )


@_st.composite
def headways(draw, params):
    """Exact headways [m]: the law's breakpoints, points 1/100 m around them, or anywhere."""
    marks = [_Fraction(0), params.h_st, params.h_go, params.h_cc]
    special = draw(_st.sampled_from(marks))
    near = special + _Fraction(draw(_st.integers(-300, 300)), 100)
    anywhere = draw(rationals(0, params.h_cc * 2 + 10, 100))
    h = draw(_st.sampled_from([special, near, anywhere]))
    return max(h, _Fraction(0))


@_st.composite
def speeds(draw, v_max):
    """Exact speeds [m/s] in ``[0, 1.5 v_max]``, with 0 and v_max themselves likely."""
    v_max = _Fraction(v_max)
    return draw(_st.one_of(
        _st.sampled_from([_Fraction(0), v_max]),
        rationals(0, v_max * _Fraction(3, 2), 100),
    ))


@_st.composite
def ccc_states(draw, params):
    """An exact state ``(h, v, v1)`` for ``params``."""
    return draw(headways(params)), draw(speeds(params.v_max)), draw(speeds(params.v_max))
