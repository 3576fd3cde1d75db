"""The fast exact primitives agree with the reference ones, on both backends (issue 14).

``verify.polynomial`` converts sympy expressions, maps polynomials to the unit box and
evaluates them with python-flint or with pure-Python integers; both must give exactly the
``Poly`` / :class:`UnitPolynomial` / value of the reference implementations (sympy ``Poly``,
``Fraction`` tensors, term-by-term ``Fraction`` evaluation), in any number of variables.
The falsifier's shared-base kernel must give bit-identical float margins.
"""

from __future__ import annotations

from fractions import Fraction as F
from pathlib import Path

import numpy as np
import pytest
import sympy
from hypothesis import given, strategies as st

from verify import polynomial as P
from verify.bernstein import bernstein_int

ROOT = Path(__file__).resolve().parents[2]
BACKENDS = ("python", "flint")
SYMS = sympy.symbols("b v v1 e_h e_v e_v1 z", real=True)


@pytest.fixture(params=BACKENDS)
def backend(request):
    before = P.exact_backend()
    P.set_exact_backend(request.param)
    yield request.param
    P.set_exact_backend(before)


def _with_backend(name, fn, *args):
    before = P.exact_backend()
    P.set_exact_backend(name)
    try:
        return fn(*args)
    finally:
        P.set_exact_backend(before)


rationals = st.fractions(min_value=-50, max_value=50, max_denominator=40)


@st.composite
def polys(draw, n=None, max_deg=3):
    n = draw(st.integers(1, 7)) if n is None else n
    degs = draw(st.lists(st.integers(0, max_deg), min_size=n, max_size=n))
    terms = draw(st.lists(st.tuples(st.tuples(*[st.integers(0, d) for d in degs]), rationals), max_size=8))
    p = {}
    for e, c in terms:
        p[e] = p.get(e, F(0)) + c
    return n, tuple(degs), {e: c for e, c in p.items() if c}


@st.composite
def boxes(draw, n):
    lo = draw(st.lists(st.fractions(min_value=-40, max_value=40, max_denominator=12), min_size=n, max_size=n))
    w = draw(st.lists(st.fractions(min_value=F(1, 8), max_value=40, max_denominator=12), min_size=n, max_size=n))
    return lo, [a + b for a, b in zip(lo, w)]


@st.composite
def exprs(draw, n, depth=3):
    """Random sympy expression trees (Add / Mul / Pow / rationals / the variables), unexpanded."""
    if depth == 0 or draw(st.booleans()):
        if draw(st.booleans()):
            return SYMS[draw(st.integers(0, n - 1))]
        return sympy.Rational(draw(rationals))
    kind = draw(st.sampled_from(["add", "mul", "pow"]))
    if kind == "pow":
        return sympy.Pow(draw(exprs(n, depth - 1)), draw(st.integers(0, 3)))
    args = draw(st.lists(exprs(n, depth - 1), min_size=2, max_size=3))
    return (sympy.Add if kind == "add" else sympy.Mul)(*args)  # evaluated, not expanded


@given(st.integers(1, 7).flatmap(lambda n: st.tuples(st.just(n), exprs(n))))
def test_sympy_conversion_matches_the_reference_on_both_backends(case):
    n, e = case
    variables = SYMS[:n]
    ref = P.poly_from_sympy_reference(e, variables)
    for name in BACKENDS:
        assert _with_backend(name, P.poly_from_sympy, e, variables) == ref


def test_sympy_conversion_falls_back_to_the_reference_on_other_expressions(backend):
    b, v = SYMS[:2]
    assert P.poly_from_sympy(sympy.Float(0.5) * b + v, (b, v)) == P.poly_from_sympy_reference(
        sympy.Float(0.5) * b + v, (b, v))
    for bad in (sympy.sqrt(v) + b, b / v, SYMS[5] * b):
        with pytest.raises(Exception) as fast:
            P.poly_from_sympy(bad, (b, v))
        with pytest.raises(Exception) as ref:
            P.poly_from_sympy_reference(bad, (b, v))
        assert type(fast.value) is type(ref.value)


@given(polys().flatmap(lambda npd: st.tuples(st.just(npd), boxes(npd[0]))))
def test_unit_box_transform_matches_the_reference_on_both_backends(case):
    (n, degs, p), (lo, hi) = case
    ref = P.to_unit_box_reference(p, lo, hi, degs)
    for name in BACKENDS:
        up = _with_backend(name, P.to_unit_box, p, lo, hi, degs)
        assert up.scale == ref.scale
        assert up.coeffs.shape == ref.coeffs.shape
        assert [type(x) for x in up.coeffs.flat] == [int] * up.coeffs.size
        assert list(up.coeffs.flat) == list(ref.coeffs.flat)


@given(polys(max_deg=3).flatmap(lambda npd: st.tuples(st.just(npd), boxes(npd[0]))))
def test_bernstein_vertex_coefficients_are_the_values_at_the_vertices(case):
    # defining property of the Bernstein form: the coefficient at a vertex of the unit cube is
    # the value of the polynomial there (times the positive scales); on both backends
    (n, degs, p), (lo, hi) = case
    from math import comb, lcm

    for name in BACKENDS:
        up = _with_backend(name, P.to_unit_box, p, lo, hi, degs)
        B = bernstein_int(up)
        L = 1  # bernstein_int scales axis by axis by lcm_m C(d, m) (verify/bernstein.py)
        for d in degs:
            L *= lcm(*(comb(d, m) for m in range(d + 1)))
        for corner in range(2 ** n):
            idx = tuple(degs[i] if corner >> i & 1 else 0 for i in range(n))
            pt = [hi[i] if corner >> i & 1 else lo[i] for i in range(n)]
            assert F(B[idx]) == L * up.scale * P.poly_eval_reference(p, pt)


@given(polys().flatmap(lambda npd: st.tuples(st.just(npd), st.lists(
    st.fractions(min_value=-30, max_value=30, max_denominator=1000), min_size=npd[0], max_size=npd[0]))))
def test_integer_evaluation_matches_fraction_evaluation(case):
    (n, _, p), pt = case
    assert P.poly_eval(p, pt) == P.poly_eval_reference(p, pt)


@given(st.integers(1, 6).flatmap(lambda n: st.tuples(
    st.lists(polys(n=n), max_size=4),
    st.lists(st.fractions(min_value=-10, max_value=10, max_denominator=100), min_size=n, max_size=n))))
def test_compiled_sign_tests_decide_like_evaluation(case):
    ps, pt = case
    n = len(pt)
    gs = [p for _, _, p in ps]
    assert P.nonneg_tester(gs, n)(pt) == all(P.poly_eval_reference(g, pt) >= 0 for g in gs)
    # each sign on its own, both the >= 0 and the strict > 0 oracle (Assumption 1 uses both)
    weak, strict = P.sign_oracle(gs, n)(pt), P.sign_oracle(gs, n, strict=True)(pt)
    sign = P.sign_values(gs, n)(pt)
    for k, g in enumerate(gs):
        val = P.poly_eval_reference(g, pt)
        assert weak(k) == (val >= 0) and strict(k) == (val > 0)
        assert sign(k) == (val > 0) - (val < 0)


@given(st.integers(1, 4).flatmap(lambda n: st.tuples(st.just(n), polys(n=n), polys(n=n))))
def test_products_and_sums_keep_the_term_order_of_fraction_arithmetic(case):
    # poly_mul scales to integers and poly_add keeps lone terms as they are: the same maps as
    # the Fraction loops they replace, key order included (pieces are compared in order)
    n, (_, _, a), (_, _, b) = case
    prod: dict = {}
    for e1, c1 in a.items():
        for e2, c2 in b.items():
            e = tuple(x + y for x, y in zip(e1, e2))
            prod[e] = prod.get(e, 0) + c1 * c2
    prod = {e: c for e, c in prod.items() if c}
    total = dict(a)
    for e, c in b.items():
        s = total.get(e, 0) + c
        if s:
            total[e] = s
        else:
            total.pop(e, None)
    assert list(P.poly_mul(a, b).items()) == list(prod.items())
    assert list(P.poly_add(a, b).items()) == list(total.items())


def _configs():
    from verify.config import load_config

    return {"track": load_config(ROOT / "controllers" / "presets" / "track.toml"),
            "touching_zero": load_config(ROOT / "examples" / "touching_zero.toml")}


CONFIGS = _configs()


@given(st.sampled_from(sorted(CONFIGS)), st.integers(1, 40_000), st.integers(0, 2**32 - 1))
def test_shared_base_margins_are_bit_identical(name, n, seed):
    from verify.falsifier import margin_numpy, margins_at_ends

    cfg = CONFIGS[name]
    rng = np.random.default_rng(seed)
    dom = cfg.domain
    b = rng.uniform(0, 60, n)
    v = rng.uniform(float(dom.v[0]), float(dom.v[1]), n)
    v1 = rng.uniform(float(dom.v1[0]), float(dom.v1[1]), n)
    ends = [np.full(n, float(dom.a1[0])), rng.uniform(float(dom.a1[0]), float(dom.a1[1]), n)]
    got = margins_at_ends(cfg, b, v, v1, ends)
    for a1, m in zip(ends, got):
        assert np.array_equal(m, margin_numpy(cfg, b, v, v1, a1))


def test_build_pieces_is_the_same_on_both_backends():
    from verify.pieces import build_pieces

    for cfg in CONFIGS.values():
        fast = _with_backend("flint", build_pieces, cfg)
        pure = _with_backend("python", build_pieces, cfg)
        assert [pc.describe() for pc in fast.pieces] == [pc.describe() for pc in pure.pieces]
        assert [pc.p for pc in fast.pieces] == [pc.p for pc in pure.pieces]


def test_verify_certificate_gives_the_same_report_on_both_backends():
    from verify.certificate import certificate_from_result
    from verify.checker import verify_certificate
    from verify.engine import certify

    for cfg in CONFIGS.values():
        doc = certificate_from_result(certify(cfg))
        reps = [_with_backend(name, verify_certificate, doc) for name in BACKENDS]
        assert reps[0].ok and reps[1].ok
        assert reps[0].checks == reps[1].checks


def test_adaptive_engine_returns_the_one_shot_falsifier_counterexample():
    # the staged search reproduces the one-shot falsifier: same exactly confirmed counterexample
    from verify.engine import Verdict, certify
    from verify.falsifier import falsify

    # (with worst_counterexample=True; the default stops at the first confirmed one, which is
    # exactly negative too and costs at most as many states)
    cfg = CONFIGS["track"]
    r = certify(cfg, worst_counterexample=True)
    cx, stats = falsify(cfg, b_max=float(r.piece_set.b_max))
    assert r.verdict is Verdict.FALSIFIED and cx is not None
    assert (r.counterexample.h, r.counterexample.v, r.counterexample.v1, r.counterexample.a1,
            r.counterexample.margin) == (cx.h, cx.v, cx.v1, cx.a1, cx.margin)
    assert r.counterexample.margin < 0
    first = certify(cfg)
    assert first.verdict is Verdict.FALSIFIED and first.counterexample.margin < 0
    assert first.falsifier.states < stats.states


@st.composite
def interval_polys(draw):
    from verify._interval import Interval

    terms = draw(st.lists(st.tuples(st.tuples(st.integers(0, 3), st.integers(0, 3)), rationals,
                                    st.fractions(min_value=0, max_value=2, max_denominator=9)),
                          min_size=1, max_size=6))
    return {e: Interval(c, c + w * draw(st.sampled_from([0, 1]))) for e, c, w in terms}


@given(interval_polys(), st.lists(st.fractions(min_value=-20, max_value=20, max_denominator=16), min_size=2,
                                  max_size=2),
       st.lists(st.fractions(min_value=F(1, 16), max_value=20, max_denominator=16), min_size=2, max_size=2))
def test_interval_bounds_on_fmpq_equal_the_fraction_bounds(p, lo, w):
    from verify._interval import Box, ipoly_bounds, ipoly_bounds_reference, ipoly_eval_exact

    box = Box((lo[0], lo[0] + w[0]), (lo[1], lo[1] + w[1]))
    ref = ipoly_bounds_reference(p, box)
    for name in BACKENDS:
        assert _with_backend(name, ipoly_bounds, p, box) == ref
    exact = {e: type(c)(c.lo, c.lo) for e, c in p.items()}
    assert ipoly_eval_exact(exact, lo[0], lo[1]) == sum(
        (c.lo * lo[0] ** i * lo[1] ** j for (i, j), c in exact.items()), F(0))


@given(st.sampled_from(sorted(CONFIGS)),
       st.fractions(min_value=0, max_value=32, max_denominator=997),
       st.fractions(min_value=0, max_value=32, max_denominator=997))
def test_exact_rho_equals_sympy_substitution(name, v, v1):
    # rho.exact evaluates its polynomial branches in integers: the values must be those of
    # substituting the rational point into the branch expressions
    rho = CONFIGS[name].rho
    V, V1 = sympy.symbols("v v1", real=True)
    got = rho.exact(v, v1)
    for br in rho.branches():
        if br.contains(v, v1):
            subs = {V: sympy.Rational(v.numerator, v.denominator), V1: sympy.Rational(v1.numerator, v1.denominator)}
            want = [e.subs(subs) for e in (br.expr, br.rho_v(), br.rho_v1())]
            assert got == tuple(F(int(x.p), int(x.q)) for x in want)
            break


@given(st.sampled_from(sorted(CONFIGS)), st.integers(1, 5000), st.integers(0, 2**32 - 1))
def test_rho_and_partials_are_the_three_methods_bit_for_bit(name, n, seed):
    rho = CONFIGS[name].rho
    rng = np.random.default_rng(seed)
    v, v1 = rng.uniform(0, 40, n), rng.uniform(0, 40, n)
    got = rho.rho_and_partials(v, v1)
    for a, b in zip(got, (rho(v, v1), rho.rho_v(v, v1), rho.rho_v1(v, v1))):
        assert np.array_equal(a, b)


def _sympy_poly(p, syms):
    return sympy.Add(*[sympy.Rational(c.numerator, c.denominator) * sympy.Mul(*[s ** k for s, k in zip(syms, e)])
                       for e, c in p.items()])


@given(st.integers(1, 4).flatmap(lambda n: st.tuples(st.just(n), polys(n=n), polys(n=n), st.integers(0, n - 1))))
def test_polynomial_operations_equal_sympy(case):
    # poly_add / poly_mul / poly_diff / poly_substitute / poly_drop_variable (the compiled
    # pieces of verify.pieces) are the sympy operations on the same polynomials, exactly
    n, (_, _, a), (_, _, b), k = case
    syms = SYMS[:n]
    A, Bq = _sympy_poly(a, syms), _sympy_poly(b, syms)
    ref = P.poly_from_sympy_reference
    assert P.poly_add(a, b) == ref(A + Bq, syms)
    assert P.poly_mul(a, b) == ref(A * Bq, syms)
    assert P.poly_diff(a, k) == ref(sympy.diff(A, syms[k]), syms)
    assert P.poly_substitute(a, k, b) == ref(A.subs(syms[k], Bq), syms)
    rest = syms[:k] + syms[k + 1:]
    if rest:
        assert P.poly_drop_variable(a, k) == ref(A.subs(syms[k], 0), rest)


def _shipped_configs():
    from controllers.presets import preset_names, preset_path
    from verify.config import load_config

    out = {f"preset:{n}": load_config(preset_path(n)) for n in preset_names()}
    out.update({f.name: load_config(f) for f in sorted((ROOT / "examples").glob("*.toml"))})
    return out


SHIPPED = _shipped_configs()


@given(st.sampled_from(sorted(SHIPPED)), st.sampled_from([F(0), F(-1, 20), F(-3, 2)]), st.sampled_from(BACKENDS))
def test_compiled_pieces_equal_the_sympy_pieces(name, b_lo, backend_name):
    # build_pieces composes exact coefficient maps once per rho branch; forcing the sympy loop
    # (every branch "not compiled") must give the same pieces, coefficient for coefficient
    from verify import pieces as pieces_mod

    cfg = SHIPPED[name]
    fast = _with_backend(backend_name, lambda: pieces_mod.build_pieces(cfg, b_lo=b_lo))
    saved = pieces_mod._compiled_branch
    pieces_mod._compiled_branch = lambda *a, **k: None
    try:
        slow = _with_backend(backend_name, lambda: pieces_mod.build_pieces(cfg, b_lo=b_lo))
    finally:
        pieces_mod._compiled_branch = saved
    assert [pc.describe() for pc in fast.pieces] == [pc.describe() for pc in slow.pieces]
    assert [(pc.p, pc.multiplier, pc.constraints, pc.box) for pc in fast.pieces] == [
        (pc.p, pc.multiplier, pc.constraints, pc.box) for pc in slow.pieces]


@given(st.sampled_from(sorted(SHIPPED)), st.sampled_from(BACKENDS))
def test_compiled_preliminary_pieces_equal_the_sympy_pieces(name, backend_name):
    # preliminary_pieces composes coefficient maps when rho is polynomial; the sympy path of
    # preliminary_specs + make_piece, forced here, must give the same pieces in the same order
    from verify import preliminary as prelim_mod

    cfg = SHIPPED[name]

    def run():
        valid, coll = prelim_mod.preliminary_pieces(cfg)
        return [(pc.describe(), pc.p, pc.multiplier, pc.constraints, pc.box) for pc in (*valid, *coll)]

    fast = _with_backend(backend_name, run)
    saved = prelim_mod._exact_pieces
    prelim_mod._exact_pieces = lambda *a, **k: None
    try:
        slow = _with_backend(backend_name, run)
    finally:
        prelim_mod._exact_pieces = saved
    assert fast == slow
