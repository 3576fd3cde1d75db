"""The robust condition of an implementation (docs/implementation.md), as properties.

* the CCC law in measured coordinates: the pieces of :func:`verify.robust.measured_law_pieces`
  cover every measured ``(h, v1)`` (also negative ones) and agree with ``ccc_command_exact``;
* the pieces of (R) cover the set (states and errors) and each piece's polynomial is its
  multiplier times the left side of (R), evaluated independently from the pointwise law;
* the lag weight is a rational upper bound of ``exp(-s0/tau)``; the error box is nested in
  ``dt_c`` and ``tau_a`` (so certification is monotone along them);
* with every perturbation zero the pieces are exactly the ideal ones.
"""

from __future__ import annotations

import functools
import math
from fractions import Fraction as F

import pytest
from hypothesis import assume, example, given, settings, strategies as st

from controllers.ccc_law import ccc_command_exact
from verify.config import config_with, load_config
from verify.pieces import build_pieces
from verify.polynomial import poly_eval
from verify.robust import (ERROR_SYMBOLS, build_robust_pieces, lag_weight, measured_law_pieces,
                           robust_condition, robust_margin_exact)

CONFIGS = ("touching_zero", "track", "highway", "molnar_chart")
#: with finite braking and acceleration limits (the robust condition needs both)
ROBUST_CONFIGS = ("touching_zero", "track", "highway", "touching_zero_moving_lead", "touching_zero_truck")


@functools.lru_cache(maxsize=None)
def _base(name: str):
    return load_config(name)


def _frac(k: int, lo: F, hi: F, n: int = 64) -> F:
    return lo + (hi - lo) * F(k % (n + 1), n)


@settings(max_examples=300, deadline=None)
@given(name=st.sampled_from(CONFIGS), h=st.integers(-4000, 40000), v=st.integers(-100, 4000),
       v1=st.integers(-500, 4000))
def test_measured_law_pieces_cover_and_agree(name, h, v, v1):
    params = _base(name).ccc
    hq, vq, v1q = F(h, 100), F(v, 100), F(v1, 100)
    hits = [lp for lp in measured_law_pieces(params) if lp.contains(hq, v1q)]
    assert hits, (name, hq, v1q)
    at_jump = params.variant.value == "tapered" and hq == params.h_cc
    exact = ccc_command_exact(params, hq, vq, v1q)
    if not at_jump:
        for lp in hits:
            assert lp.evaluate_exact(hq, vq, v1q) == exact, (name, lp.label, hq, vq, v1q)


@settings(max_examples=120, deadline=None)
@given(name=st.sampled_from(ROBUST_CONFIGS), dt_c=st.sampled_from(["0", "0.1", "0.25"]),
       tau=st.sampled_from(["0", "0.3", "0.5"]), e_h=st.sampled_from(["0", "0.5"]), e_v=st.sampled_from(["0", "0.2"]),
       e_v1=st.sampled_from(["0", "0.3"]), sigma=st.sampled_from(["0", "0.2"]),
       ks=st.lists(st.integers(0, 64), min_size=7, max_size=7), a1_end=st.booleans())
def test_robust_pieces_are_the_condition(name, dt_c, tau, e_h, e_v, e_v1, sigma, ks, a1_end):
    cfg = config_with(_base(name), dt_c=F(dt_c), tau_a=F(tau), e_h=F(e_h), e_v=F(e_v), e_v1=F(e_v1),
                      sigma_v2x=F(sigma))
    assume(not cfg.implementation.is_ideal)
    pset = _pieces(cfg)
    dom = cfg.domain
    b = _frac(ks[0], pset.b_lo, pset.b_max)
    v, v1 = _frac(ks[1], *dom.v), _frac(ks[2], *dom.v1)
    if dom.closing_max is not None:
        assume(abs(v - v1) <= dom.closing_max)
    errs = {n: _frac(k, lo, hi) for (n, lo, hi), k in zip(pset.error_box, ks[3:])}
    assume(v + errs.get("e_p", 0) >= 0)
    rho, _, _ = cfg.rho.exact(v, v1)
    assume(rho + b >= 0)
    a1 = dom.a1[1] if a1_end else dom.a1[0]
    names = ("b", "v", "v1") + tuple(n for n, _, _ in pset.error_box)
    pt = (b, v, v1) + tuple(errs[n] for n in names[3:])
    h_meas = rho + b + errs.get("e_h", 0)
    at_jump = cfg.ccc.variant.value == "tapered" and h_meas == cfg.ccc.h_cc
    hits = [pc for pc in pset.pieces if pc.variables == names and (pc.a1 is None or pc.a1 == a1)
            and all(lo <= x <= hi for x, (lo, hi) in zip(pt, pc.box))
            and all(poly_eval(g, pt) >= 0 for g in pc.constraints)]
    assert hits, (name, pt)
    if at_jump:
        return
    from controllers.symbols import v as V, v1 as V1

    on_branches = [br for br in cfg.rho.branches() if all(g.subs({V: v, V1: v1}) >= 0 for g in br.region)]
    if len(on_branches) > 1:
        # on a boundary of rho's branches (e.g. highway's v1 = v - 3/2) the branches agree in
        # rho but not in rho_v, rho_v1; robust_margin_exact uses the branch rho.exact picks, a
        # piece its own: each piece is checked against its branch at the interior points
        return
    for pc in hits:
        a_w = None
        if "/aw-low/" in pc.id:
            a_w = -cfg.limits.u_low
        r = robust_margin_exact(cfg, b=b, v=v, v1=v1, a1=a1 if pc.a1 is not None else F(0), a_w=a_w,
                                **{n: errs[n] for n in names[3:]})
        if pc.a1 is None:  # rho_v1 = 0: a1 does not enter
            r = robust_margin_exact(cfg, b=b, v=v, v1=v1, a1=F(0), a_w=a_w, **{n: errs[n] for n in names[3:]})
        assert poly_eval(pc.p, pt) == poly_eval(pc.multiplier, pt) * r, (pc.id, pt)


@functools.lru_cache(maxsize=None)
def _pieces(cfg):
    return build_robust_pieces(cfg)


@settings(max_examples=200, deadline=None)
@given(p=st.integers(1, 1200), q=st.integers(1, 100))
def test_lag_weight_bounds_the_exponential(p, q):
    s0, tau = F(p, 20), F(q, 20)
    eps, n = lag_weight(s0, tau)
    assert eps >= F(math.exp(-float(s0 / tau))) * (1 - F(1, 10**12))  # float exp: 1e-12 slack
    # exactly: 1/eps is a partial sum of the exponential series, so 1/eps <= e^r
    r = min(s0 / tau, F(40))
    assert 1 / eps == sum(r ** k / math.factorial(k) for k in range(n + 1))
    assert float(eps) <= math.exp(-float(r)) * (1 + 1e-3)  # and tight


@settings(max_examples=60, deadline=None)
@given(name=st.sampled_from(ROBUST_CONFIGS), a=st.integers(0, 20), b=st.integers(0, 20), tau=st.integers(0, 10))
def test_error_box_is_nested_in_the_period_and_the_lag(name, a, b, tau):
    lo, hi = sorted((F(a, 40), F(b, 40)))
    base = _base(name)
    small = robust_condition(config_with(base, dt_c=lo, tau_a=F(tau, 10)))
    large = robust_condition(config_with(base, dt_c=hi, tau_a=F(tau, 10)))
    assert small.eps == large.eps
    for x, y in ((small.box.h, large.box.h), (small.box.v1, large.box.v1), (small.box.p, large.box.p)):
        assert x[0] <= y[0] and x[1] <= y[1]
    if tau:  # a fixed lag window: the same box, a larger eps for a larger lag
        lo_t = robust_condition(config_with(base, dt_c=lo, tau_a=F(tau, 10), lag_window=1))
        hi_t = robust_condition(config_with(base, dt_c=lo, tau_a=F(tau, 10) + F(1, 10), lag_window=1))
        assert lo_t.eps <= hi_t.eps and lo_t.box == hi_t.box


@settings(max_examples=60, deadline=None)
@given(name=st.sampled_from(ROBUST_CONFIGS), tau=st.integers(1, 50), alpha=st.integers(1, 24),
       beta=st.integers(0, 24), alpha_cc=st.integers(1, 24))
def test_common_lag_window_gives_one_condition_for_every_gain(name, tau, alpha, beta, alpha_cc):
    # a gain region (or an envelope) under lag proves ONE (s0, eps, E) for all its gains: the
    # half-plane argument at a fixed (x, e, a1, a_w) needs it (docs/implementation.md)
    from verify.robust import with_common_lag_window

    base = with_common_lag_window(config_with(_base(name), tau_a=F(tau, 100)))
    assert base.implementation.lag_window is not None
    assert with_common_lag_window(base) is base  # a stated window is kept
    other = config_with(base, alpha=F(alpha, 20), beta=F(beta, 20), alpha_cc=F(alpha_cc, 20))
    assert robust_condition(other) == robust_condition(base)


@settings(max_examples=200, deadline=None)
@given(name=st.sampled_from(ROBUST_CONFIGS), e_v1=st.integers(0, 20), sigma=st.integers(0, 20),
       age=st.integers(0, 20), n=st.integers(-100, 100), c=st.integers(0, 100), a=st.integers(0, 100),
       b=st.integers(0, 100))
@example(name="touching_zero", e_v1=10, sigma=10, age=20, n=100, c=0, a=0, b=0)  # the worst case, upper end
@example(name="touching_zero", e_v1=10, sigma=10, age=20, n=-100, c=0, a=100, b=100)  # lower end
def test_error_box_covers_v2x_extrapolation_with_the_measured_lead_speed(name, e_v1, sigma, age, n, c, a, b):
    # the V2X position s1(t0) + (v1(t0) + noise) sigma' (verify/simulator.py extrapolates with
    # the received speed), sigma' <= sigma_v2x, |noise| <= e_v1, the lead's acceleration
    # piecewise constant in [a1_min, a1_max]: its headway error lies in E's e_h range
    base = _base(name)
    cfg = config_with(base, e_v1=F(e_v1, 10), sigma_v2x=F(sigma, 10))
    box = robust_condition(cfg).box
    a1lo, a1hi = cfg.domain.a1
    s1 = F(sigma, 10) * F(age, 20)  # the packet's age sigma'
    noise = F(e_v1, 10) * F(n, 100)
    cut = s1 * F(c, 100)
    acc1, acc2 = a1lo + (a1hi - a1lo) * F(a, 100), a1lo + (a1hi - a1lo) * F(b, 100)
    # int_0^s1 (v1(u) - v1(t0)) du with v1' = acc1 on [0, cut], acc2 on [cut, s1]
    drift = acc1 * (s1 * cut - cut * cut / 2) + acc2 * (s1 - cut) ** 2 / 2
    error = noise * s1 - drift
    assert -box.h[0] <= error <= box.h[1], (error, box.h)


@pytest.mark.parametrize("name", CONFIGS + ("touching_zero_moving_lead", "touching_zero_truck", "ttc", "molnar_tolerance"))
def test_zero_perturbation_gives_the_ideal_pieces(name):
    base = _base(name)
    zero = config_with(base, dt_c=0, tau_a=0, e_h=0, e_v=0, e_v1=0, sigma_v2x=0)
    assert zero.implementation.is_ideal
    assert [p.describe() for p in build_pieces(zero).pieces] == [p.describe() for p in build_pieces(base).pieces]


def test_no_braking_limit_is_refused_with_the_key():
    from controllers.errors import ConfigError

    with pytest.raises(ConfigError, match=r"\[limits\] max_decel = inf"):
        build_pieces(config_with(_base("molnar_chart"), dt_c=F(1, 10)))


def test_error_symbols_are_the_schema_names():
    import json
    from pathlib import Path

    schema = json.loads((Path(__file__).parents[2] / "verify/schemas/certificate-v1.json").read_text())
    names = schema["$defs"]["piece"]["properties"]["variables"]["items"]["enum"]
    assert set(names) == {"b", "v", "v1"} | {str(s) for s in ERROR_SYMBOLS}
