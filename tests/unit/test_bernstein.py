"""Exact Bernstein prover: proofs re-check exactly, false claims never get a tree."""

from __future__ import annotations

import math
from fractions import Fraction as F

import pytest
import sympy
from hypothesis import example, given, settings, strategies as st

from controllers.errors import CertificateError
from controllers.symbols import b, v, v1
from verify.bernstein import (Leaf, check_tree, finalize_tree, search_tree, simplest_between,
                              simplest_between_reference)
from verify.polynomial import poly_degrees, poly_eval, poly_from_sympy, to_unit_box

VARS = (b, v, v1)


def _setup(p, gs, box):
    P = poly_from_sympy(p, VARS)
    G = [poly_from_sympy(g, VARS) for g in gs]
    deg = tuple(max(d) for d in zip(*[poly_degrees(q, 3) for q in [P, *G]]))
    lo = [F(x) for x, _ in box]
    hi = [F(x) for _, x in box]
    return to_unit_box(P, lo, hi, deg), [to_unit_box(g, lo, hi, deg) for g in G]


def test_touching_zero_at_a_vertex_is_proven():
    # zero exactly at the corner b = v = v1 = 0, like the standstill margin
    p = sympy.Rational(1, 2) * b + sympy.Rational(13, 40) * v1 + sympy.Rational(23, 40) * v - v * v1 / 50
    up, ugs = _setup(p, [2 - v + v1, 2 + v - v1], [(0, 10), (0, 32), (0, 32)])
    res = search_tree(up, ugs)
    tree = finalize_tree(res.tree, up, ugs)
    check_tree(tree, up, ugs)


def test_region_constraint_needs_a_multiplier():
    # p < 0 outside the band v - v1 <= 2, >= 0 inside, zero along its edge at b = 0
    p = 3 * (2 - v + v1) + b * v / 10
    up, ugs = _setup(p, [2 - v + v1, 2 + v - v1], [(0, 10), (0, 32), (0, 32)])
    tree = finalize_tree(search_tree(up, ugs).tree, up, ugs)
    assert any(isinstance(n, Leaf) and n.kind == "L" for n in tree.nodes)
    check_tree(tree, up, ugs)


def test_negative_somewhere_never_gets_a_tree():
    p = (v - 3) ** 2 - sympy.Rational(1, 1000) + b
    up, ugs = _setup(p, [], [(0, 1), (0, 10), (0, 1)])
    res = search_tree(up, ugs, max_boxes=20000)
    assert res.tree is None
    assert res.counterexamples


def test_tampered_tree_is_rejected():
    p = 3 * (2 - v + v1) + b * v / 10
    up, ugs = _setup(p, [2 - v + v1, 2 + v - v1], [(0, 10), (0, 32), (0, 32)])
    tree = finalize_tree(search_tree(up, ugs).tree, up, ugs)
    for i, node in enumerate(tree.nodes):
        if isinstance(node, Leaf) and node.kind == "L":
            tree.nodes[i] = Leaf("P")
            break
    with pytest.raises(CertificateError):
        check_tree(tree, up, ugs)


@settings(max_examples=40, deadline=None)
@given(coeffs=st.lists(st.integers(-5, 5), min_size=6, max_size=6), shift=st.integers(0, 40))
def test_random_polynomials_sound(coeffs, shift):
    """If a tree is produced it re-checks exactly, and the polynomial is >= 0 at grid points."""
    c = coeffs
    p = c[0] * b + c[1] * v + c[2] * v1 + c[3] * v * v1 + c[4] * b * v + c[5] * v1 ** 2 + shift
    up, ugs = _setup(p, [], [(0, 2), (0, 2), (0, 2)])
    res = search_tree(up, ugs, max_boxes=20000)
    P = poly_from_sympy(p, VARS)
    if res.tree is not None:
        try:
            tree = finalize_tree(res.tree, up, ugs)
        except CertificateError:
            return  # float search may be fooled; the exact check never is
        check_tree(tree, up, ugs)
        for i in range(5):
            for j in range(5):
                for k in range(5):
                    assert poly_eval(P, (F(i, 2), F(j, 2), F(k, 2))) >= 0


@given(lo=st.fractions(min_value=-10, max_value=10, max_denominator=50),
       w=st.fractions(min_value=0, max_value=3, max_denominator=50))
def test_simplest_between(lo, w):
    x = simplest_between(lo, lo + w)
    assert lo <= x <= lo + w
    # the integer recursion is the Fraction one: the same (unique) simplest rational
    assert x == simplest_between_reference(lo, lo + w)
    # and no rational with a smaller denominator lies in the interval
    for q in range(1, x.denominator):
        assert not any(lo <= F(k, q) <= lo + w for k in range(math.floor(lo * q), math.ceil((lo + w) * q) + 1))


@settings(max_examples=300, deadline=None)
@given(x=st.one_of(st.floats(min_value=0, max_value=1e12, allow_nan=False),
                   st.floats(min_value=-1e6, max_value=1e6, allow_nan=False),
                   st.fractions(min_value=-100, max_value=100)),
       den=st.one_of(st.sampled_from([1, 2, 10**3, 10**6, 10**9]), st.integers(1, 10**12)))
@example(x=F(1, 2), den=1).via("a tie: 0 and 1 are equally close")
@example(x=F(-5, 2), den=1).via("a tie below zero")
@example(x=F(7, 12), den=4).via("a tie between a convergent and a semiconvergent")
def test_integer_limit_denominator_is_fraction_limit_denominator(x, den):
    # the multipliers of the search are rounded in integers (verify/bernstein.py
    # _round_multipliers): the same rational as Fraction.limit_denominator, ties included
    from verify.bernstein import _limit_denominator

    q = F(x)
    want = q.limit_denominator(den)
    n, d = _limit_denominator(q.numerator, q.denominator, den)
    assert d > 0 and F(n, d) == want


@given(st.integers(1, 3).flatmap(lambda k: st.tuples(
    st.lists(st.integers(-60, 60), min_size=6, max_size=6),
    st.lists(st.lists(st.integers(-60, 60), min_size=6, max_size=6), min_size=k, max_size=k),
    st.lists(st.fractions(min_value=0, max_value=5, max_denominator=30), min_size=k, max_size=k),
    st.lists(st.fractions(min_value=F(1, 9), max_value=400, max_denominator=9), min_size=k + 1, max_size=k + 1))))
def test_multiplier_leaf_check_is_the_fraction_formula(case):
    # _check_leaf in integers accepts exactly when P - sum lambda_i S_p/S_i G_i >= 0 coefficientwise
    import numpy as np

    from verify.bernstein import _check_leaf

    P, Gs, lams, scales = case
    tens = {0: np.array(P, dtype=object)}
    for i, G in enumerate(Gs):
        tens[i + 1] = np.array(G, dtype=object)
    want = all(P[m] - sum(lam * scales[0] / scales[i + 1] * Gs[i][m] for i, lam in enumerate(lams)) >= 0
               for m in range(len(P)))
    leaf = Leaf("L", lambdas=tuple(enumerate(lams)))
    try:
        _check_leaf(leaf, tens, scales, "")
        got = True
    except CertificateError:
        got = False
    assert got == want


def test_two_multipliers_from_the_lp():
    # a box around the point where both region boundaries meet: no single multiplier works
    # (at v = 9, v1 = 7: g1 = 0, g2 = -1), but p - g1 - g2 = b >= 0
    g1, g2 = 2 - v + v1, 10 + v1 - 2 * v
    p = g1 + g2 + b
    up, ugs = _setup(p, [g1, g2], [(0, 1), (7, 9), (5, 7)])
    res = search_tree(up, ugs, lp_min_level=0)  # the LP decides the root box at once
    tree = finalize_tree(res.tree, up, ugs)
    check_tree(tree, up, ugs)
    assert len(tree.nodes) == 1 and tree.nodes[0].kind == "L" and len(tree.nodes[0].lambdas) == 2


def test_affine_ratio_along_a_boundary_is_still_refused_or_proven_exactly():
    p = (2 - v + v1) * (1 + v / 10) + b * v / 10
    up, ugs = _setup(p, [2 - v + v1, 2 + v - v1], [(0, 10), (0, 32), (0, 32)])
    res = search_tree(up, ugs, max_boxes=20000)
    if res.tree is not None:
        check_tree(finalize_tree(res.tree, up, ugs), up, ugs)


# ---- issue 14: faster primitives, same values ------------------------------------------------
@settings(max_examples=40, deadline=None)
@given(M=st.integers(1, 5), K=st.integers(1, 12), k=st.integers(2, 4), seed=st.integers(0, 10**6),
       zeros=st.floats(0.0, 0.9))
def test_lp_matrix_equals_the_block_construction(M, K, k, seed, zeros):
    """One CSC construction gives exactly the canonical matrix of the vstack/hstack blocks."""
    import numpy as np
    import scipy.sparse as sp

    from verify.bernstein import _lp_matrix

    rng = np.random.default_rng(seed)
    Gn = rng.normal(size=(M, K, k))
    Gn[rng.uniform(size=Gn.shape) < zeros] = 0.0  # stored zeros must vanish as in the sum
    n_mu = M * k
    rows = np.repeat(np.arange(M * K), k)
    cols = (np.arange(M)[:, None, None] * k + np.arange(k)[None, None, :]).repeat(K, axis=1).ravel()
    A1 = sp.csc_matrix((Gn.ravel(), (rows, cols)), shape=(M * K, n_mu + M))
    A1s = sp.csc_matrix((-np.ones(M * K), (np.arange(M * K), n_mu + np.repeat(np.arange(M), K))),
                        shape=(M * K, n_mu + M))
    ref = sp.vstack([A1 + A1s, -sp.identity(n_mu + M, format="csc"),
                     sp.hstack([sp.identity(n_mu), sp.csc_matrix((n_mu, M))])], format="csc")
    ref.sort_indices()
    got = _lp_matrix(Gn, M, K, k)
    assert got.shape == ref.shape
    assert np.array_equal(got.indptr, ref.indptr) and np.array_equal(got.indices, ref.indices)
    assert np.array_equal(got.data, ref.data)


@settings(max_examples=60, deadline=None)
@given(a=st.lists(st.integers(-50, 50), min_size=1, max_size=12), data=st.data())
def test_exact_single_lambda_is_the_largest_interval_choice(a, data):
    """Defining property: mu >= 0 with Bp - mu Bg >= 0 elementwise exists iff one is returned,
    and the returned mu satisfies it exactly (integer cross-multiplication, no Fraction per entry)."""
    import numpy as np

    from verify.bernstein import _exact_single_lambda

    c = data.draw(st.lists(st.integers(-20, 20), min_size=len(a), max_size=len(a)))
    Bp, Bg = np.array(a, dtype=object), np.array(c, dtype=object)
    mu = _exact_single_lambda(Bp, Bg)
    lo = max([F(0)] + [F(x, y) for x, y in zip(a, c) if y < 0])
    hi = min([F(x, y) for x, y in zip(a, c) if y > 0], default=None)
    feasible = all(x >= 0 for x, y in zip(a, c) if y == 0) and (hi is None or lo <= hi)
    assert (mu is not None) == feasible
    if mu is not None:
        assert mu >= 0 and all(x - mu * y >= 0 for x, y in zip(a, c))


@settings(max_examples=40, deadline=None)
@given(shape=st.lists(st.integers(1, 4), min_size=1, max_size=4), seed=st.integers(0, 10**6), data=st.data())
def test_apply_axis_is_the_tensordot_product(shape, seed, data):
    import numpy as np

    from verify.bernstein import _apply_axis

    rng = np.random.default_rng(seed)
    axis = data.draw(st.integers(0, len(shape) - 1))
    T = np.array(rng.integers(-10**6, 10**6, size=shape).tolist(), dtype=object).reshape(shape)
    T = T * (10**30)  # beyond int64: Python integers
    d = shape[axis]
    M = np.array(rng.integers(-9, 9, size=(d, d)).tolist(), dtype=object).reshape(d, d)
    ref = np.moveaxis(np.tensordot(M, T, axes=([1], [axis])), 0, axis)
    got = _apply_axis(M, T, axis)
    assert got.shape == ref.shape and all(x == y for x, y in zip(got.flat, ref.flat))


def test_lp_without_scipy_matrices_solves_like_scipy_matrices():
    """Clarabel given the numpy-built CSC arrays returns the floats it returns for the same
    matrices wrapped by scipy (the fallback of _multi_lambda_lp): the trees cannot change."""
    import clarabel
    import numpy as np

    from verify.bernstein import _lp_matrix

    rng = np.random.default_rng(7)
    M, K, k = 3, 8, 2
    Gn = rng.normal(size=(M, K, k))
    A = _lp_matrix(Gn, M, K, k)
    n_mu = M * k
    b = np.concatenate([rng.uniform(0, 1, M * K), np.zeros(n_mu + M), np.full(n_mu, 1e6)])
    q = np.concatenate([np.full(n_mu, 1e-7), np.ones(M)])
    from verify.bernstein import _CSC

    Pq = _CSC(shape=(n_mu + M, n_mu + M), indptr=np.zeros(n_mu + M + 1, dtype=np.int64),
              indices=np.zeros(0, dtype=np.int64), data=np.zeros(0))
    sols = []
    for P_, A_ in ((Pq, A), (Pq.to_scipy(), A.to_scipy())):
        st_ = clarabel.DefaultSettings()
        st_.verbose = False
        sols.append(np.asarray(clarabel.DefaultSolver(P_, q, A_, b, [clarabel.NonnegativeConeT(A.shape[0])],
                                                      st_).solve().x))
    assert np.array_equal(sols[0], sols[1])


# ---- issue 14: the margin simplex before the interior-point LP --------------------------------
def _margin_case(seed, K, k, margin, zeros):
    import numpy as np

    rng = np.random.default_rng(seed)
    G = rng.normal(size=(K, k))
    G[rng.uniform(size=(K, k)) < zeros] = 0.0
    mu = rng.uniform(0, 2, size=k) * (rng.uniform(size=k) < 0.7)
    s = margin + rng.uniform(0, 0.3, size=K)
    return G @ mu + s, G


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 10**6), K=st.integers(1, 40), k=st.integers(2, 8),
       margin=st.floats(0.01, 0.3), zeros=st.floats(0.0, 0.8))
def test_margin_simplex_finds_a_margin_where_one_exists(seed, K, k, margin, zeros):
    """P = G mu* + s with s >= margin: the simplex (optimal for the margin, capped at 1) must
    return mu >= 0 whose margin min(P - G mu) is at least min(margin, 1) (up to float error)."""
    import numpy as np

    from verify.bernstein import _Margin, _margin_simplex

    P, G = _margin_case(seed, K, k, margin, zeros)
    verdict, mu = _margin_simplex(P, G, cap=1.0)
    assert verdict is _Margin.FOUND
    assert (mu >= 0).all()
    assert (P - G @ mu).min() >= min(margin, 1.0) - 1e-9 * (1 + np.abs(P).max() + np.abs(G).max())


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 10**6), K=st.integers(1, 40), k=st.integers(2, 8), zeros=st.floats(0.0, 0.8),
       neg=st.floats(1e-6, 1.0))
def test_margin_simplex_refuses_an_infeasible_box(seed, K, k, zeros, neg):
    """A coefficient with P_j < 0 and every G_ij >= 0 makes P - G mu >= 0 impossible for mu >= 0:
    never 'found' (a float verdict of 'none' or 'unclear' only)."""
    import numpy as np

    from verify.bernstein import _Margin, _margin_simplex

    P, G = _margin_case(seed, K, k, 0.01, zeros)
    j = seed % K
    G[j] = np.abs(G[j])
    P[j] = -neg
    verdict, mu = _margin_simplex(P, G)
    assert verdict is not _Margin.FOUND and mu is None


def test_multi_lambda_agrees_with_the_interior_point_lp_on_feasibility():
    """Boxes with a margin: both methods find multipliers that leave P - sum mu G >= 0."""
    import numpy as np

    from verify.bernstein import _multi_lambda, _multi_lambda_lp

    rows = [_margin_case(s, 24, 5, 0.05, 0.3) for s in range(6)]
    P = np.stack([r[0] for r in rows])
    Gs = [np.stack([r[1][:, i] for r in rows]) for i in range(5)]
    for sols in (_multi_lambda(P, Gs), _multi_lambda_lp(P, Gs)):
        for r, mus in enumerate(sols):
            assert mus is not None
            assert (P[r] - sum(m * G[r] for m, G in zip(mus, Gs))).min() >= -1e-9


def test_prove_piece_repeats_the_search_when_lp_multipliers_fail_exactly(monkeypatch):
    """LP multipliers that do not survive the exact check at coarse boxes: prove_piece searches
    again with the LP from level 3 only, and what it returns passed check_tree."""
    from pathlib import Path

    from verify import prover
    from verify.bernstein import search_tree as real_search, tree_from_json
    from verify.config import load_config
    from verify.pieces import build_pieces

    root = Path(__file__).resolve().parents[2]
    pset = build_pieces(load_config(root / "examples" / "touching_zero.toml"))
    levels = []

    def spoiled(up, ugs, **kw):
        levels.append(kw["lp_min_level"])
        res = real_search(up, ugs, **kw)
        if kw["lp_min_level"] == 0 and res.tree is not None:
            # multipliers far too large: p - sum lambda g < 0 somewhere, the exact check fails
            res.tree.nodes = [("LM", tuple((i, 1e6) for i, _ in nd[1])) if isinstance(nd, tuple)
                              and nd[0] == "LM" else nd for nd in res.tree.nodes]
        return res

    monkeypatch.setattr(prover, "search_tree", spoiled)
    with_lm = 0
    for pc in pset.pieces:
        levels.clear()
        res0 = real_search(*prover.unit_polys(pc), lp_min_level=0)
        has_lm = res0.tree is not None and any(isinstance(nd, tuple) and nd[0] == "LM" for nd in res0.tree.nodes)
        pr = prover.prove_piece(pc, try_sos=False)
        if has_lm:
            with_lm += 1
            assert levels == [0, 3]
        else:
            assert levels == [0]
        if pr.status is prover.PieceStatus.PROVEN:
            up, ugs = prover.unit_polys(pc)
            check_tree(tree_from_json(pr.certificate["tree"], len(pc.variables), len(pc.constraints)),
                       up, ugs)
    assert with_lm >= 1  # the example exercises the repeat


@settings(max_examples=60, deadline=None)
@given(shape=st.lists(st.integers(1, 3), min_size=1, max_size=3), seed=st.integers(0, 10**6), data=st.data())
def test_root_box_decided_exactly_when_p_or_a_constraint_has_one_sign(shape, seed, data):
    """Defining property of the root fast path: all integer Bernstein coefficients of p >= 0
    gives the one-leaf tree P; otherwise the first g_i with all coefficients < 0 gives X i; the
    tree passes check_tree. Coefficients of 10**400 (beyond the float range) change nothing: the
    root decision is integer comparisons."""
    import numpy as np

    from verify.bernstein import bernstein_int
    from verify.polynomial import UnitPolynomial

    rng = np.random.default_rng(seed)
    big = data.draw(st.sampled_from([1, 10**400]))

    def poly():
        c = np.empty(tuple(shape), dtype=object)
        for idx in np.ndindex(*shape):
            c[idx] = int(rng.integers(-4, 5)) * big
        return UnitPolynomial(coeffs=c, scale=F(1))

    up = poly()
    ugs = [poly() for _ in range(data.draw(st.integers(0, 3)))]
    if data.draw(st.booleans()) and ugs:
        j = data.draw(st.integers(0, len(ugs) - 1))
        c = np.zeros(tuple(shape), dtype=object)
        c[(0,) * len(shape)] = -3 * big  # a negative constant: every Bernstein coefficient < 0
        ugs[j] = UnitPolynomial(coeffs=c, scale=F(1))
    p_pos = min(bernstein_int(up).flat) >= 0
    first_x = next((i for i, g in enumerate(ugs) if max(bernstein_int(g).flat) < 0), None)
    if not p_pos and first_x is None:
        return
    res = search_tree(up, ugs)
    assert res.boxes == 1 and len(res.tree.nodes) == 1
    leaf = res.tree.nodes[0]
    if p_pos:
        assert leaf == Leaf("P")
    else:
        assert leaf == Leaf("X", index=first_x)
    check_tree(res.tree, up, ugs)


def test_a_box_with_a_bad_region_corner_gets_no_lp(monkeypatch):
    """p < 0 at a corner inside the region: no certificate exists for the box, so the search
    reports the corner as a counterexample candidate without solving any LP."""
    from verify import bernstein

    def no_lp(*args, **kwargs):
        raise AssertionError("an LP for a box that has no certificate")

    monkeypatch.setattr(bernstein, "_multi_lambda", no_lp)
    monkeypatch.setattr(bernstein, "_multi_lambda_lp", no_lp)
    # at b = 0, v = 0, v1 = 0: p = -1 while g1 = 2 and g2 = 3 (inside the region)
    p = b + v + v1 - 1
    up, ugs = _setup(p, [2 - v + v1, 3 + v - v1], [(0, 4), (0, 4), (0, 4)])
    res = search_tree(up, ugs)
    assert res.tree is None and res.reason == "counterexample candidate"
    assert (0.0, 0.0, 0.0) in res.counterexamples
    # and the candidate really is a violation: p < 0 and every g_i >= 0 there
    assert poly_eval(poly_from_sympy(p, VARS), (F(0), F(0), F(0))) < 0
