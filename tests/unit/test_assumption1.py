"""Assumption 1 (ass:rho, d rho/dv > 0): expected verdicts, exact counterexamples (verify/assumption1.py)."""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction
from typing import ClassVar

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
import sympy

import rho_models
from controllers.symbols import v as V, v1 as V1
from rho_models.base import AbstractRhoModel, ParamSpec, RhoBranch
from verify import assumption1 as a1mod
from verify.assumption1 import Assumption1Result, Assumption1Verdict, check_assumption1
from verify.domain import Domain

PROVEN, REFUTED, UNKNOWN = (Assumption1Verdict.PROVEN, Assumption1Verdict.REFUTED,
                            Assumption1Verdict.UNKNOWN)
FULL = Domain(v=(0, 32), v1=(0, 32), a1=(-3, 2))


def model(name: str, **params: object) -> AbstractRhoModel:
    return rho_models.make_rho_model(name, params)


def assert_counterexample_is_real(rho: AbstractRhoModel, dom: Domain,
                                  res: Assumption1Result) -> None:
    """The defining property of a refutation: exact re-evaluation has rho_v <= 0 in D."""
    assert res.counterexample is not None and res.failing_region
    cv, cv1, value = res.counterexample
    assert all(isinstance(x, Fraction) for x in res.counterexample)
    assert dom.contains(cv, cv1)
    _, rho_v, _ = rho.exact(cv, cv1)
    assert rho_v == value and rho_v <= 0


def assert_positive_on_grid(rho: AbstractRhoModel, dom: Domain) -> None:
    """Sanity for a proof (not the proof): numpy rho_v > 0 on a grid of the domain."""
    vv, ww = np.meshgrid(np.linspace(float(dom.v[0]), float(dom.v[1]), 41),
                         np.linspace(float(dom.v1[0]), float(dom.v1[1]), 41))
    mask = np.ones(vv.shape, bool)
    if dom.closing_max is not None:
        mask = np.abs(vv - ww) <= float(dom.closing_max)
    assert np.all(rho.rho_v(vv, ww)[mask] > 0)


CASES = [
    # (id, model name, parameters, domain, expected verdict)
    ("time-headway", "time-headway", dict(d0=2, T=2.25), FULL, PROVEN),
    ("braking-ae<al", "braking", dict(d0=3, tau=0.5, a_e=3, a_l=4), FULL, PROVEN),
    ("braking-ae=al", "braking", dict(d0=3, tau=0.6, a_e=4, a_l=4), FULL, PROVEN),
    ("braking-ae>al", "braking", dict(d0=3, tau=0.5, a_e=6, a_l=4), FULL, PROVEN),
    ("braking-tau0", "braking", dict(d0=3, tau=0, a_e=3, a_l=4), FULL, REFUTED),
    ("braking-tau0-ae>al", "braking", dict(d0=3, tau=0, a_e=6, a_l=4), FULL, REFUTED),
    ("quadratic-braking", "quadratic-braking", dict(d0=3, tau=0.5, a_e=3, a_l=4), FULL, PROVEN),
    ("quadratic-braking-tau0", "quadratic-braking", dict(d0=3, tau=0, a_e=3, a_l=4), FULL,
     REFUTED),
    ("sampled-braking", "sampled-braking", dict(d0=2, b=3, B=4, A=2, eps=0.1), FULL, PROVEN),
    ("ttc", "ttc", dict(d0=2, T=3), FULL, REFUTED),
    ("rss-clipped", "rss", dict(d0=2, r=0.5, a_acc=2, b_min=4, b_max=8), FULL, REFUTED),
    ("rss-unclipped", "rss", dict(d0=2, r=0.5, a_acc=2, b_min=4, b_max=8),
     Domain(v=(20, 32), v1=(20, 32), a1=(-3, 2), closing_max=2), PROVEN),
    ("rss-small-v1", "rss", dict(d0=2, r=0.5, a_acc=2, b_min=4, b_max=8),
     Domain(v=(0, 32), v1=(0, 1), a1=(-3, 2)), PROVEN),
]


@pytest.mark.parametrize("name,params,dom,expected", [c[1:] for c in CASES],
                         ids=[c[0] for c in CASES])
def test_expected_verdicts(name: str, params: dict, dom: Domain,
                           expected: Assumption1Verdict) -> None:
    rho = model(name, **params)
    res = check_assumption1(rho, dom)
    assert res.verdict is expected, res
    assert res.derivative and res.method
    if expected is REFUTED:
        assert_counterexample_is_real(rho, dom, res)
    else:
        assert res.counterexample is None and res.failing_region is None
        assert_positive_on_grid(rho, dom)


def test_quadratic_braking_tau0_fails_at_standstill() -> None:
    rho = model("quadratic-braking", d0=3, tau=0, a_e=3, a_l=4)
    res = check_assumption1(rho, FULL)
    assert res.counterexample is not None and res.counterexample[0] == 0
    assert "v = 0" in (res.failing_region or "")


@pytest.mark.parametrize("name,params", [("ttc", dict(d0=2, T=3)),
                                         ("rss", dict(d0=2, r=0.5, a_acc=2, b_min=4, b_max=8))])
def test_failing_region_names_the_faster_lead(name: str, params: dict) -> None:
    rho = model(name, **params)
    res = check_assumption1(rho, FULL)
    assert res.counterexample is not None
    cv, cv1, _ = res.counterexample
    assert cv < cv1
    assert "lead is faster than the truck (v < v1)" in (res.failing_region or "")


def test_expression_refuted_above_25() -> None:
    rho = model("expression", formula="d0 + T*v - 0.01*v**2", params={"d0": 2, "T": 0.5})
    res = check_assumption1(rho, FULL)
    assert res.verdict is REFUTED
    assert_counterexample_is_real(rho, FULL, res)
    assert res.counterexample is not None and res.counterexample[0] >= 25
    # below v = 25 the same formula is fine
    low = Domain(v=(0, 24), v1=(0, 32), a1=(-3, 2))
    assert check_assumption1(rho, low).verdict is PROVEN


def test_closing_bound_is_used() -> None:
    rho = model("ttc", d0=2, T=3)
    # the flat branch (v <= v1) is active even with |v - v1| <= 1: still refuted
    dom = Domain(v=(0, 32), v1=(0, 32), a1=(-3, 2), closing_max=1)
    res = check_assumption1(rho, dom)
    assert res.verdict is REFUTED
    assert_counterexample_is_real(rho, dom, res)
    assert abs(res.counterexample[0] - res.counterexample[1]) <= 1  # type: ignore[index]


def test_json_shape() -> None:
    res = check_assumption1(model("ttc", d0=2, T=3), FULL)
    d = res.to_dict()
    assert set(d) == {"verdict", "method", "derivative", "counterexample", "failing_region"}
    assert d["verdict"] == "refuted"
    assert set(d["counterexample"]) == {"v", "v1", "value"}  # type: ignore[arg-type]
    assert all(isinstance(x, str) for x in d["counterexample"].values())  # type: ignore[union-attr]
    ok = check_assumption1(model("time-headway", d0=2, T=2.25), FULL).to_dict()
    assert ok["counterexample"] is None and ok["failing_region"] is None
    assert ok["derivative"] == "9/4"


# ---------------------------------------------------------------------------------------
# local models (not registered) exercising branch-and-bound and the UNKNOWN verdict
# ---------------------------------------------------------------------------------------
@dataclass(frozen=True, kw_only=True)
class _Poly(AbstractRhoModel):
    """rho = d0 + integral of a given rho_v polynomial (test only, unregistered)."""

    name: ClassVar[str] = "test-poly"
    parameters: ClassVar[tuple[ParamSpec, ...]] = (ParamSpec("c", "s", "offset", ""),)
    c: Fraction

    def branches(self) -> list[RhoBranch]:
        c = sympy.Rational(self.c.numerator, self.c.denominator)
        # rho_v = (v - 1)^2 - v1/10 + c: not provable from a corner, needs subdivision
        expr = (V - 1) ** 3 / 3 - V * V1 / 10 + c * V
        return [RhoBranch(expr=expr, region=(), meaning="test polynomial")]

    def rho_v(self, v, v1):  # type: ignore[override]
        return (np.asarray(v) - 1) ** 2 - np.asarray(v1) / 10 + float(self.c)


@dataclass(frozen=True, kw_only=True)
class _Sqrt(AbstractRhoModel):
    name: ClassVar[str] = "test-sqrt"

    def branches(self) -> list[RhoBranch]:
        return [RhoBranch(expr=sympy.sqrt(V + 2) * 3, region=(), meaning="sqrt")]


SMALL = Domain(v=(0, 3), v1=(0, 2), a1=(-1, 1))


def test_branch_and_bound_proves() -> None:
    # min of rho_v on SMALL: v = 1, v1 = 2 -> -1/5 + c; c = 21/100 gives 1/100 > 0
    rho = _Poly(c=Fraction(21, 100))
    res = check_assumption1(rho, SMALL)
    assert res.verdict is PROVEN, res
    assert "branch-and-bound" in res.method


def test_branch_and_bound_refutes_an_off_grid_zero(monkeypatch: pytest.MonkeyPatch) -> None:
    # rho_v = (v - 1)^2 - v1/10 + 1/5 is exactly 0 only at v = 1, v1 = 2: not on the
    # sampling grid (v in {0, 4/3, 8/3, 4}), a box vertex found by bisection
    monkeypatch.setattr(a1mod, "GRID", 3)
    rho = _Poly(c=Fraction(1, 5))
    res = check_assumption1(rho, Domain(v=(0, 4), v1=(0, 2), a1=(-1, 1)))
    assert res.verdict is REFUTED
    assert res.counterexample == (1, 2, 0)


def test_effort_bound_gives_unknown(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(a1mod, "MAX_BOXES", 3)
    res = check_assumption1(_Poly(c=Fraction(21, 100)), SMALL)
    assert res.verdict is UNKNOWN and "stopped after 3 boxes" in res.method


def test_non_polynomial_branch_is_proven_by_exact_interval_bounds() -> None:
    # rho = 3 sqrt(v + 2): rho_v = 3/(2 sqrt(v + 2)) > 0, bounded by rigorous sqrt enclosures
    res = check_assumption1(_Sqrt(), SMALL)
    assert res.verdict is PROVEN and "interval branch-and-bound" in res.method


@dataclass(frozen=True, kw_only=True)
class _NegSqrt(AbstractRhoModel):
    name: ClassVar[str] = "test-negsqrt"

    def branches(self) -> list[RhoBranch]:
        return [RhoBranch(expr=10 - sympy.sqrt(V + 2), region=(), meaning="decreasing sqrt")]


def test_non_polynomial_branch_is_refuted_at_an_exact_point() -> None:
    res = check_assumption1(_NegSqrt(), SMALL)
    assert res.verdict is REFUTED
    assert res.counterexample[2] < 0


@dataclass(frozen=True, kw_only=True)
class _Sym(AbstractRhoModel):
    """A model whose branches() also accepts sympy symbols as parameters (test only)."""

    name: ClassVar[str] = "test-sym"
    tau: Fraction
    a_e: Fraction

    def branches(self) -> list[RhoBranch]:
        tau, a_e = sympy.sympify(self.tau), sympy.sympify(self.a_e)
        return [RhoBranch(expr=tau * V + V**2 / (2 * a_e) - V1**2 / 8, region=(), meaning="q")]


def test_symbolic_proof_for_all_parameters_of_the_same_sign() -> None:
    res = check_assumption1(_Sym(tau=Fraction(1, 2), a_e=Fraction(3)), FULL)
    assert res.verdict is PROVEN
    assert "symbolic: rho_v = tau + v/a_e > 0 for tau > 0, a_e > 0, v >= 0" in res.method
    # tau = 0: the symbolic step cannot prove it, the exact points refute it at v = 0
    res = check_assumption1(_Sym(tau=Fraction(0), a_e=Fraction(3)), FULL)
    assert res.verdict is REFUTED and res.counterexample is not None
    assert res.counterexample[0] == 0 and res.counterexample[2] == 0


# ---- issue 14: the specialised bounds are the same rationals --------------------------------
from hypothesis import given, settings, strategies as _st  # noqa: E402


@settings(max_examples=80, deadline=None)
@given(c=_st.lists(_st.fractions(-5, 5, max_denominator=7), min_size=3, max_size=3),
       terms=_st.sets(_st.sampled_from([(0, 0), (1, 0), (0, 1)]), min_size=1),
       v=_st.tuples(_st.fractions(-3, 3, max_denominator=5), _st.fractions(0, 4, max_denominator=5)),
       w=_st.tuples(_st.fractions(-3, 3, max_denominator=5), _st.fractions(0, 4, max_denominator=5)))
def test_affine_bounder_is_ipoly_bounds_and_the_exact_range(c, terms, v, w):
    from verify._interval import Box, Interval, ipoly_bounder, ipoly_bounds, ipoly_bounds_reference

    p = {e: Interval.point(x) for e, x in zip(sorted(terms), c)}
    box = Box((v[0], v[0] + v[1]), (w[0], w[0] + w[1]))
    got = ipoly_bounder(p)(box)
    assert got == ipoly_bounds(p, box) == ipoly_bounds_reference(p, box)
    # the exact range: attained at vertices (affine)
    vals = [sum(p[e].lo * (x ** e[0]) * (y ** e[1]) for e in p) for x in box.v for y in box.v1]
    assert (got.lo, got.hi) == (min(vals), max(vals))


def test_non_affine_bounder_delegates_to_ipoly_bounds():
    from verify._interval import Box, Interval, ipoly_bounder, ipoly_bounds

    p = {(2, 0): Interval.point(Fraction(-1, 6)), (0, 2): Interval.point(Fraction(1, 6)),
         (1, 0): Interval(Fraction(-1), Fraction(1, 2))}
    box = Box((Fraction(0), Fraction(3)), (Fraction(1), Fraction(2)))
    assert ipoly_bounder(p)(box) == ipoly_bounds(p, box)


@settings(max_examples=200, deadline=None)
@given(terms=_st.dictionaries(_st.tuples(_st.integers(0, 3), _st.integers(0, 3)),
                              _st.fractions(-9, 9, max_denominator=11), min_size=1, max_size=7),
       v=_st.tuples(_st.fractions(-5, 5, max_denominator=13), _st.fractions(0, 4, max_denominator=9)),
       w=_st.tuples(_st.fractions(-5, 5, max_denominator=13), _st.fractions(0, 4, max_denominator=9)))
def test_exact_non_affine_bounder_is_the_same_rationals_as_ipoly_bounds(terms, v, w):
    # polynomials with rational coefficients are bounded in integers (verify/_interval.py
    # _exact_bounder): the two enclosures must be exactly those of the Fraction reference,
    # also on degenerate (zero-width) boxes and with zero coefficients
    from verify._interval import Box, Interval, ipoly_bounder, ipoly_bounds, ipoly_bounds_reference

    p = {e: Interval.point(x) for e, x in terms.items()}
    box = Box((v[0], v[0] + v[1]), (w[0], w[0] + w[1]))
    got = ipoly_bounder(p)(box)
    assert got == ipoly_bounds_reference(p, box) == ipoly_bounds(p, box)
    assert type(got.lo) is Fraction and type(got.hi) is Fraction


_q = st.fractions(min_value=-20, max_value=20, max_denominator=12)


@settings(max_examples=300, deadline=None)
@given(st.lists(st.tuples(st.sampled_from([(0, 0), (1, 0), (0, 1), (2, 0), (1, 1)]), _q), max_size=4),
       _q, _q, st.fractions(min_value=Fraction(1, 16), max_value=10, max_denominator=16),
       st.fractions(min_value=Fraction(1, 16), max_value=10, max_denominator=16))
def test_outside_test_is_the_interval_bound_test(terms, v0, w0, dv, dw):
    # the branch-and-bound skips a box when the constraint's upper bound is < 0; the affine
    # shortcut must decide exactly as the interval bound does (and other polynomials use it)
    from verify._interval import Box, Interval, ipoly_bounder

    g = {}
    for e, c in terms:
        g[e] = Interval.point(c)
    if not g:
        g[(0, 0)] = Interval.point(Fraction(0))
    box = Box((v0, v0 + dv), (w0, w0 + dw))
    assert a1mod._upper_below_zero(g)(box) == (ipoly_bounder(g)(box).hi < 0)
