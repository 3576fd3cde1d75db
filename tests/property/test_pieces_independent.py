"""The ideal pieces of :func:`verify.pieces.build_pieces`, checked independently of the
coefficient-map arithmetic they are built with (verify/polynomial.py ``poly_add`` / ``mul`` /
``diff`` / ``substitute`` / ``drop_variable``).

Both the engine and the checker use those pieces, so a bug there would make both agree on a
wrong polynomial. Here, for random configurations (gains, each CCC variant, limits with and
without a power cap or an infinite one, rho models incl. formulas with ``min``/``max``) and
random exact rational states ``(b, v, v1)`` of the domain, and both ends of ``a1``:

* coverage: some piece (with that ``a1`` end) contains the state, and
* for every piece that contains it, ``p == multiplier * m`` where ``m`` is the margin of
  eq:app_CBF, ``m = (v1 - v) - rho_v u_eff - rho_v1 a1 + gamma b``, computed pointwise from
  ``controllers.ccc_command_exact`` and ``saturate_exact`` (``u_eff = 0`` on the stopped
  pieces, v = 0 with u <= 0) and from the rho branch's own sympy formula (``subs`` of the
  expression and of its ``sympy.diff``), with a plain evaluator of the coefficient map;
* the flint and the pure-Python exact backends give identical pieces.
"""

from __future__ import annotations

import functools
from fractions import Fraction as F

import pytest
import sympy
from hypothesis import HealthCheck, assume, given, settings, strategies as st

import rho_models
from controllers.ccc import CCCVariant
from controllers.ccc_law import ccc_command_exact
from controllers.saturation import saturate_exact
from controllers.symbols import v as V, v1 as V1
from verify import polynomial as P
from verify.config import config_with, load_config
from verify.pieces import build_pieces

from tests.property.strategies import RHO_EXPRESSION_FORMULAS

#: polynomial (no sqrt) rho models: the built-ins and formulas with min / max / if / Piecewise
_FORMULAS = tuple(f for f in RHO_EXPRESSION_FORMULAS if "sqrt" not in f) + ("max(d0, T*v - v1/2)",)


def _q(lo, hi, den):
    return st.integers(int(lo * den), int(hi * den)).map(lambda k: F(k, den))


@st.composite
def rho_instances(draw):
    name = draw(st.sampled_from(("time-headway", "braking", "quadratic-braking", "rss", "expression")))
    if name == "time-headway":
        p = {"d0": draw(_q(0, 10, 10)), "T": draw(_q(F(1, 10), 3, 10))}
    elif name in ("braking", "quadratic-braking"):
        p = {"d0": draw(_q(0, 10, 10)), "tau": draw(_q(0, 2, 10)), "a_e": draw(_q(F(1, 2), 10, 10)),
             "a_l": draw(_q(F(1, 2), 10, 10))}
    elif name == "rss":
        p = {"d0": draw(_q(0, 10, 10)), "r": draw(_q(0, 2, 10)), "a_acc": draw(_q(0, 3, 10)),
             "b_min": draw(_q(F(1, 2), 8, 10)), "b_max": draw(_q(F(1, 2), 10, 10))}
    else:
        p = {"formula": draw(st.sampled_from(_FORMULAS)),
             "params": {"d0": draw(_q(0, 10, 10)), "T": draw(_q(F(1, 10), 3, 10)), "c": draw(_q(0, 5, 10))}}
    return rho_models.make_rho_model(name, p)


def _maybe(strategy):
    return st.one_of(st.none(), strategy)


@st.composite
def configs(draw):
    base = load_config("touching_zero")
    over = dict(
        variant=draw(st.sampled_from(list(CCCVariant))),
        alpha=draw(_q(0, 2, 20)), beta=draw(_q(0, 2, 20)), alpha_cc=draw(_q(0, 2, 20)),
        kappa=draw(_q(F(1, 10), 2, 20)), h_st=draw(_q(0, 20, 2)),
        u_low=draw(_maybe(_q(F(1, 10), 10, 10))), u_up=draw(_maybe(_q(F(1, 10), 5, 10))),
        max_power=draw(_maybe(st.sampled_from([F(93000), F(20000), F(300000)]))),
        gamma=draw(_q(0, 2, 10)),
        v=(draw(st.sampled_from([F(0), F(1), F(5)])), draw(st.sampled_from([F(15), F(32)]))),
        v1=(F(0), draw(st.sampled_from([F(20), F(32)]))),
        a1=(draw(st.sampled_from([F(-3), F(-1), F(0)])), draw(st.sampled_from([F(0), F(2)]))),
        closing_max=draw(st.sampled_from([None, F(2), F(10)])),
        rho=draw(rho_instances()),
    )
    try:
        cfg = config_with(base, **over)
    except Exception as exc:  # noqa: BLE001 - a rule of the file (e.g. the domain): not a case
        from controllers.errors import CbfcertError

        assert isinstance(exc, CbfcertError), exc
        assume(False)
    assume(all(br.is_polynomial for br in cfg.rho.branches()))
    return cfg


@functools.lru_cache(maxsize=64)
def _pieces(cfg, b_lo=F(0)):
    return build_pieces(cfg, b_lo=b_lo)


@functools.lru_cache(maxsize=256)
def _branch_exprs(rho, ri):
    br = rho.branches()[ri]
    e = sympy.sympify(br.expr)
    return e, sympy.diff(e, V), sympy.diff(e, V1), tuple(br.region)


def _at(expr, v, v1) -> F:
    x = sympy.sympify(expr).subs({V: sympy.Rational(v.numerator, v.denominator),
                                  V1: sympy.Rational(v1.numerator, v1.denominator)})
    assert x.is_Rational, x
    return F(int(x.p), int(x.q))


def _eval(p: dict, pt) -> F:
    """A coefficient map at a point, without verify.polynomial."""
    total = F(0)
    for e, c in p.items():
        term = F(c)
        for x, k in zip(pt, e):
            term *= F(x) ** k
        total += term
    return total


def _in(pc, pt) -> bool:
    return (all(lo <= x <= hi for x, (lo, hi) in zip(pt, pc.box))
            and all(_eval(g, pt) >= 0 for g in pc.constraints))


def _margin(cfg, pc, b, v, v1, a1) -> F:
    """multiplier * m (eq:app_CBF) at the state, pointwise and from the piece's rho branch."""
    ri = int(pc.id.split("/")[0][1:])
    e, ev, ev1, _ = _branch_exprs(cfg.rho, ri)
    rho, rv, rv1 = _at(e, v, v1), _at(ev, v, v1), _at(ev1, v, v1)
    h = rho + b
    if "/stopped/" in pc.id:
        u_eff = F(0)
    else:
        u_eff = saturate_exact(ccc_command_exact(cfg.ccc, h, v, v1), v, cfg.limits)
    a = F(0) if pc.a1 is None else a1
    m = (v1 - v) - rv * u_eff - rv1 * a + F(cfg.gamma) * b
    mult = _eval(pc.multiplier, (b, v, v1) if len(pc.variables) == 3 else (b, v1))
    return mult * m


def _check_state(cfg, pset, b, v, v1):
    dom = cfg.domain
    if dom.closing_max is not None and abs(v - v1) > dom.closing_max:
        return
    branches = cfg.rho.branches()
    on = [ri for ri, br in enumerate(branches) if all(_at(g, v, v1) >= 0 for g in br.region)]
    assert on, ("no rho branch contains", v, v1)
    rho = _at(_branch_exprs(cfg.rho, on[0])[0], v, v1)
    if rho + b < 0:
        return  # h < 0: not in the domain
    h = rho + b
    at_jump = cfg.ccc.variant.value == "tapered" and h == cfg.ccc.h_cc
    a1lo, a1hi = dom.a1
    for a1 in {a1lo, a1hi}:
        hits = []
        for pc in pset.pieces:
            if pc.a1 is not None and pc.a1 != a1:
                continue
            pt = (b, v, v1) if len(pc.variables) == 3 else (b, v1)
            if len(pc.variables) == 2 and v != 0:
                continue
            if _in(pc, pt):
                hits.append(pc)
        assert hits, ("coverage", cfg.name, b, v, v1, a1)
        if at_jump:
            continue
        exact_true = []
        for pc in hits:
            pt = (b, v, v1) if len(pc.variables) == 3 else (b, v1)
            # on a boundary of rho's branches they agree in rho, not in rho_v: each piece is
            # checked against its own branch (_margin)
            want = _margin(cfg, pc, b, v, v1, a1)
            assert _eval(pc.p, pt) == want, (pc.id, pt, a1, _eval(pc.p, pt), want)
            if "/stopped/" in pc.id or v > 0 or ccc_command_exact(cfg.ccc, h, v, v1) >= 0:
                exact_true.append(pc)
        # the state's TRUE margin (u_eff = max(sat(u), 0) at v = 0) is some hit's
        assert exact_true, ("no piece with the true u_eff", b, v, v1, a1)


def _points(draw, cfg, pset, n):
    (vlo, vhi), (v1lo, v1hi) = cfg.domain.v, cfg.domain.v1
    out = []
    for _ in range(n):
        def coord(lo, hi):
            return draw(st.one_of(st.sampled_from([lo, hi]),
                                  st.integers(0, 256).map(lambda k: lo + (hi - lo) * F(k, 256)),
                                  st.integers(0, 10**6).map(lambda k: lo + (hi - lo) * F(k, 10**6 + 3))))
        b = coord(pset.b_lo, pset.b_max)
        v = coord(vlo, vhi)
        v1 = coord(v1lo, v1hi)
        if cfg.domain.closing_max is not None and draw(st.booleans()):
            v1 = min(max(v + draw(st.integers(-64, 64)) * cfg.domain.closing_max / 64, v1lo), v1hi)
        out.append((b, v, v1))
    return out


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.filter_too_much, HealthCheck.too_slow])
@given(cfg=configs(), tol=st.sampled_from([F(0), F(0), F(1, 10), F(2)]), data=st.data())
def test_pieces_are_the_pointwise_margin_and_cover_the_domain(cfg, tol, data):
    # tol > 0: the pieces of a tolerance claim, on b >= b_lo = -tol/gamma (same margin)
    pset = _pieces(cfg, -tol / F(cfg.gamma) if cfg.gamma else F(0))
    for b, v, v1 in _points(data.draw, cfg, pset, 12):
        _check_state(cfg, pset, b, v, v1)


@settings(max_examples=70, deadline=None, suppress_health_check=[HealthCheck.filter_too_much, HealthCheck.too_slow])
@given(cfg=configs(), data=st.data())
def test_every_piece_is_the_margin_at_points_of_its_region(cfg, data):
    # points drawn inside each piece's box (thin regions are hit by corners and the box's
    # own bounds, where the regime switches)
    pset = _pieces(cfg)
    for pc in pset.pieces:
        for _ in range(3):
            pt = tuple(data.draw(st.one_of(st.sampled_from([lo, hi, (lo + hi) / 2]),
                                           st.integers(0, 97).map(lambda k, lo=lo, hi=hi: lo + (hi - lo) * F(k, 97))))
                       for lo, hi in pc.box)
            if not _in(pc, pt):
                continue
            b, v1 = pt[0], pt[-1]
            v = pt[1] if len(pt) == 3 else F(0)
            ri = int(pc.id.split("/")[0][1:])
            rho = _at(_branch_exprs(cfg.rho, ri)[0], v, v1)
            if cfg.ccc.variant.value == "tapered" and rho + b == cfg.ccc.h_cc:
                continue
            a1 = pc.a1 if pc.a1 is not None else cfg.domain.a1[0]
            assert _eval(pc.p, pt) == _margin(cfg, pc, b, v, v1, a1), (pc.id, pt)


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.filter_too_much, HealthCheck.too_slow])
@given(cfg=configs(), tol=st.sampled_from([F(0), F(1, 10), F(3)]))
def test_both_backends_give_identical_pieces(cfg, tol):
    b_lo = -tol / F(cfg.gamma) if cfg.gamma else F(0)
    before = P.exact_backend()
    out = []
    try:
        for name in ("flint", "python"):
            P.set_exact_backend(name)
            P.clear_caches()
            ps = build_pieces(cfg, b_lo=b_lo)
            out.append(([pc.describe() for pc in ps.pieces], [pc.p for pc in ps.pieces],
                        [pc.constraints for pc in ps.pieces], ps.b_max, ps.h_star))
    finally:
        P.set_exact_backend(before)
        P.clear_caches()
    assert out[0] == out[1]


@pytest.mark.parametrize("name", ["touching_zero", "touching_zero_moving_lead", "touching_zero_truck", "molnar_chart",
                                  "molnar_tolerance", "ttc"])
def test_the_examples_pieces_are_the_pointwise_margin(name):
    cfg = load_config(name)
    if not all(br.is_polynomial for br in cfg.rho.branches()) or not cfg.implementation.is_ideal:
        pytest.skip("non-polynomial rho or a robust configuration")
    pset = _pieces(cfg)
    (vlo, vhi), (v1lo, v1hi) = cfg.domain.v, cfg.domain.v1
    for i in range(7):
        for j in range(7):
            for k in range(5):
                _check_state(cfg, pset, pset.b_lo + (pset.b_max - pset.b_lo) * F(k, 4),
                             vlo + (vhi - vlo) * F(i, 6), v1lo + (v1hi - v1lo) * F(j, 6))


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.filter_too_much, HealthCheck.too_slow])
@given(cfg=configs(), tol=st.sampled_from([F(0), F(1, 10), F(3)]))
def test_compiled_pieces_are_the_sympy_pieces_in_order(cfg, tol):
    # build_pieces and preliminary_pieces compose coefficient maps from parts shared by many
    # pieces (issue 14); the sympy loops, forced here, must give the same pieces, same order
    from verify import pieces as pieces_mod, preliminary as prelim_mod

    b_lo = -tol / F(cfg.gamma) if cfg.gamma else F(0)

    def run():
        P.clear_caches()
        ps = pieces_mod.build_pieces(cfg, b_lo=b_lo)
        valid, coll = prelim_mod.preliminary_pieces(cfg)
        return [(pc.describe(), pc.p, pc.multiplier, pc.constraints, pc.box, pc.a1)
                for pc in (*ps.pieces, *valid, *coll)]

    fast = run()
    saved = pieces_mod._compiled_branch, prelim_mod._exact_pieces
    pieces_mod._compiled_branch = lambda *a, **k: None
    prelim_mod._exact_pieces = lambda *a, **k: None
    try:
        slow = run()
    finally:
        pieces_mod._compiled_branch, prelim_mod._exact_pieces = saved
    assert fast == slow
