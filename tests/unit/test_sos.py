"""Tests of the Putinar SOS prover and its exact checker (verify/sos.py, verify/_exact_linalg.py).

Defining properties: a certificate is returned only if it re-checks exactly; a tampered
certificate is rejected with a message saying what failed; a polynomial that is negative
somewhere on K never gets a certificate; certificates survive a JSON round trip.
"""

from __future__ import annotations

import copy
import json
import random
import time
from fractions import Fraction

import numpy as np
import pytest
import sympy

import verify.sos as sos
from controllers.errors import CertificateError, ConfigError
from controllers.symbols import b, h, v, v1
from verify._exact_linalg import ldl_t, psd_violation, solve_consistent, symmetry_violation
from verify.sos import (
    SOSCertificate,
    SOSTerm,
    box_constraints,
    check_sos_certificate,
    polynomial_from_sympy,
    sos_certify,
)

R = sympy.Rational
BVV1 = ("b", "v", "v1")
BOX10 = {"b": (0, 10), "v": (0, 10), "v1": (0, 10)}
# A CBF-like margin: zero at the corner b = v = v1 = 0 of the box, positive elsewhere.
CBF_MARGIN = R(1, 2) * b + R(3, 10) * v1 + R(1, 5) * v + R(1, 10) * v * v1


@pytest.fixture(scope="module")
def cbf_cert() -> SOSCertificate:
    cert = sos_certify(CBF_MARGIN, [], BVV1, box=BOX10)
    assert cert is not None
    return cert


def _replace_term(cert: SOSCertificate, k: int, **changes) -> SOSCertificate:
    terms = list(cert.multipliers)
    old = terms[k]
    fields = {"constraint": old.constraint, "basis": old.basis, "gram": old.gram}
    fields.update(changes)
    terms[k] = SOSTerm(**fields)
    return SOSCertificate(
        variables=cert.variables, degree=cert.degree, multipliers=tuple(terms),
        slack=cert.slack, box=cert.box,
    )


def _with_gram_entry(gram, i, j, value, symmetric=True):
    rows = [list(r) for r in gram]
    rows[i][j] = value
    if symmetric:
        rows[j][i] = value
    return tuple(tuple(r) for r in rows)


def _identity_at(cert, p, constraints, point) -> tuple[Fraction, Fraction]:
    """Both sides of p + slack = s0 + sum s_i g_i at a rational point, evaluated by sympy."""
    values = dict(zip(cert.variables, point))
    gs = [polynomial_from_sympy(g, cert.variables) for g in constraints]
    gs += box_constraints(cert.box, cert.variables)

    def ev(poly):
        total = Fraction(0)
        for e, c in poly.items():
            term = c
            for x, k in zip(point, e):
                term *= x**k
            total += term
        return total

    rhs = Fraction(0)
    for term in cert.multipliers:
        z = [ev({e: Fraction(1)}) for e in term.basis]
        s_val = sum(
            (term.gram[a][c] * z[a] * z[c] for a in range(len(z)) for c in range(len(z))),
            Fraction(0),
        )
        g_val = Fraction(1) if term.constraint is None else ev(gs[term.constraint])
        rhs += s_val * g_val
    expr = sympy.sympify(p)
    at = expr.subs({s: sympy.Rational(values[s.name].numerator, values[s.name].denominator)
                    for s in expr.free_symbols})
    lhs = Fraction(int(at.p), int(at.q)) + cert.slack
    return lhs, rhs


# --------------------------------------------------------------------------- polynomials


def test_polynomial_from_sympy_is_exact():
    p = R(1, 3) * v**2 - 2 * v * b + 5 + R(7, 10) * v1
    assert polynomial_from_sympy(p, BVV1) == {
        (0, 2, 0): Fraction(1, 3),
        (1, 1, 0): Fraction(-2),
        (0, 0, 0): Fraction(5),
        (0, 0, 1): Fraction(7, 10),
    }
    assert polynomial_from_sympy(sympy.Integer(0), BVV1) == {}
    assert polynomial_from_sympy(Fraction(3, 4), ("v",)) == {(0,): Fraction(3, 4)}


@pytest.mark.parametrize(
    "expr, fragment",
    [
        (sympy.Float(0.3) * v, "floating-point"),
        (1 / v, "polynomial"),
        (sympy.sqrt(v), "polynomial"),
        (sympy.sqrt(2) * v, "polynomial"),
        (h * v, "'h' is not one of the variables"),
        (v + sympy.Symbol("v"), "two different symbols"),
    ],
)
def test_polynomial_from_sympy_rejects(expr, fragment):
    with pytest.raises(ConfigError, match=fragment):
        polynomial_from_sympy(expr, BVV1)


def test_box_constraints_order():
    gs = box_constraints({"v1": (1, 3), "v": (0, 2)}, ("v", "v1"))
    assert gs == [
        {(1, 0): Fraction(1)},
        {(1, 0): Fraction(-1), (0, 0): Fraction(2)},
        {(2, 0): Fraction(-1), (1, 0): Fraction(2)},
        {(0, 1): Fraction(1), (0, 0): Fraction(-1)},
        {(0, 1): Fraction(-1), (0, 0): Fraction(3)},
        {(0, 2): Fraction(-1), (0, 1): Fraction(4), (0, 0): Fraction(-3)},
        # pairwise products (v - 0)(v1 - 1), (v - 0)(3 - v1), (2 - v)(v1 - 1), (2 - v)(3 - v1)
        {(1, 1): Fraction(1), (1, 0): Fraction(-1)},
        {(1, 1): Fraction(-1), (1, 0): Fraction(3)},
        {(1, 1): Fraction(-1), (0, 1): Fraction(2), (1, 0): Fraction(1), (0, 0): Fraction(-2)},
        {(1, 1): Fraction(1), (0, 1): Fraction(-2), (1, 0): Fraction(-3), (0, 0): Fraction(6)},
    ]
    assert len(box_constraints(BOX10, BVV1)) == 9 + 12


# --------------------------------------------------------------------------- exact linear algebra


F = Fraction


@pytest.mark.parametrize(
    "Q, psd",
    [
        ([[F(1)]], True),
        ([[F(0)]], True),
        ([[F(-1, 10**30)]], False),
        ([[F(1), F(1)], [F(1), F(1)]], True),  # singular PSD: zero pivot, zero row
        ([[F(0), F(0)], [F(0), F(5)]], True),
        ([[F(0), F(1)], [F(1), F(5)]], False),  # zero pivot with a nonzero row
        ([[F(1), F(2)], [F(2), F(3)]], False),
        ([[F(2), F(-1), F(0)], [F(-1), F(2), F(-1)], [F(0), F(-1), F(2)]], True),
        ([[F(1), F(1), F(1)], [F(1), F(1), F(1)], [F(1), F(1), F(1, 2)]], False),
    ],
)
def test_psd_violation_examples(Q, psd):
    assert (psd_violation(Q) is None) is psd


def test_psd_matches_sympy_on_random_integer_matrices():
    rng = random.Random(7)
    for trial in range(60):
        n = rng.choice([2, 3, 4])
        rank = rng.randint(0, n)
        B = sympy.Matrix(n, rank, lambda i, j: rng.randint(-3, 3)) if rank else sympy.zeros(n, 1)
        M = B * B.T
        if trial % 3 == 0:  # perturb a diagonal entry down: often indefinite
            k = rng.randrange(n)
            M[k, k] -= rng.randint(1, 3)
        Q = [[Fraction(int(M[i, j])) for j in range(n)] for i in range(n)]
        assert (psd_violation(Q) is None) is bool(M.is_positive_semidefinite), M


def test_ldl_reconstructs_matrix():
    Q = [[F(4), F(2), F(-2)], [F(2), F(10), F(2)], [F(-2), F(2), F(5, 2)]]
    L, D = ldl_t(Q)
    n = len(Q)
    for i in range(n):
        for j in range(n):
            assert sum(L[i][k] * D[k] * L[j][k] for k in range(n)) == Q[i][j]
    assert all(d >= 0 for d in D)


def test_symmetry_violation():
    assert symmetry_violation([[F(1), F(2)], [F(2), F(1)]]) is None
    assert "differs" in symmetry_violation([[F(1), F(2)], [F(3), F(1)]])
    assert "square" in symmetry_violation([[F(1), F(2)]])


def test_solve_consistent():
    M = [[F(1), F(2), F(3)], [F(2), F(4), F(6)], [F(0), F(1), F(1)]]  # rank 2
    y = solve_consistent(M, [F(6), F(12), F(2)])
    assert y is not None
    assert [sum(M[i][j] * y[j] for j in range(3)) for i in range(3)] == [6, 12, 2]
    assert solve_consistent(M, [F(6), F(13), F(2)]) is None


# --------------------------------------------------------------------------- checker by hand


def test_hand_written_certificate_checks_without_solver():
    # 1 - v + v^2 = [1, v] [[1, -1/2], [-1/2, 1]] [1, v]^T
    cert = SOSCertificate(
        variables=("v",), degree=2,
        multipliers=(SOSTerm(constraint=None, basis=((0,), (1,)),
                             gram=((F(1), F(-1, 2)), (F(-1, 2), F(1)))),),
    )
    check_sos_certificate(cert, 1 - v + v**2, [], ("v",))
    with pytest.raises(CertificateError, match="identity"):
        check_sos_certificate(cert, 1 - v + v**2 + R(1, 10**40), [], ("v",))


@pytest.mark.parametrize(
    "p, gram, fragment",
    [
        (2 * v, ((F(0), F(1)), (F(1), F(0))), "pivot 0 = 0 but entry"),
        (v**2 - 1, ((F(-1), F(0)), (F(0), F(1))), "pivot 0 = -1 < 0"),
        (v**2 - 2 * v, ((F(0), F(-1)), (F(-1), F(1))), "not PSD"),
    ],
)
def test_non_psd_gram_with_valid_identity_is_rejected(p, gram, fragment):
    cert = SOSCertificate(
        variables=("v",), degree=2,
        multipliers=(SOSTerm(constraint=None, basis=((0,), (1,)), gram=gram),),
    )
    with pytest.raises(CertificateError, match=fragment):
        check_sos_certificate(cert, p, [], ("v",))


# ------------------------------------------------------------------ certify: textbook cases


CASES = {
    "global 1 - v + v^2": (1 + v**2 - v, [], ("v",), None),
    "v(1-v) on g = v - v^2": (v * (1 - v), [v - v**2], ("v",), None),
    "v(1-v) on the box [0,1]": (v * (1 - v), [], ("v",), {"v": (0, 1)}),
    "v^2 on [-1,1] (zero at 0)": (v**2, [], ("v",), {"v": (-1, 1)}),
    "CBF margin on [0,10]^3 (zero at a corner)": (CBF_MARGIN, [], BVV1, BOX10),
    "box and closing speed 2 - (v - v1) >= 0": (
        (2 - v + v1) + R(1, 10) - b * (10 - b) / 1000, [2 - (v - v1)], BVV1, BOX10,
    ),
    "b(1 + v) on [0,10]^2 (zero on the face b = 0)": (
        b * (1 + v), [], ("b", "v"), {"b": (0, 10), "v": (0, 10)},
    ),
    "v*v1 + b on [0,10]^3 (zero on two edges)": (v * v1 + b, [], BVV1, BOX10),
    "highway box [25,32]^2": (
        (v - 28) ** 2 * (v1 - 26) ** 2 + (v1 - 25) * (v - 25) / 100 + R(1, 1000),
        [], ("v", "v1"), {"v": (25, 32), "v1": (25, 32)},
    ),
    "degree 6 on [0,10]^3": (
        (v - 5) ** 2 * (v1 - 3) ** 2 * (b - 2) ** 2 / 1000 + (b - 1) ** 2 / 10
        + R(1, 100) + v * v1 * b / 100, [], BVV1, BOX10,
    ),
}


@pytest.mark.parametrize("name", list(CASES))
def test_certificate_found_and_checked(name):
    p, gs, names, box = CASES[name]
    cert = sos_certify(p, gs, names, box=box)
    assert cert is not None, name
    assert cert.slack == 0 and cert.exact
    check_sos_certificate(cert, p, gs, names, box=box)
    again = SOSCertificate.from_json(json.loads(json.dumps(cert.to_json())))
    assert again == cert
    check_sos_certificate(again, p, gs, names, box=box)
    # independent of the checker's polynomial arithmetic: the identity at random points
    rng = random.Random(1)
    for _ in range(3):
        point = [Fraction(rng.randint(-50, 50), rng.randint(1, 9)) for _ in names]
        lhs, rhs = _identity_at(cert, p, gs, point)
        assert lhs == rhs


def test_closing_constraint_is_needed():
    p, gs, names, box = CASES["box and closing speed 2 - (v - v1) >= 0"]
    assert p.subs({b: 0, v: 10, v1: 0}) < 0  # negative outside the closing-speed half-space
    assert sos_certify(p, [], names, box=box) is None


def test_degree_6_three_variables_is_fast():
    p, gs, names, box = CASES["degree 6 on [0,10]^3"]
    sos_certify(1 + v**2, [], ("v",))  # warm up the cvxpy import
    t0 = time.perf_counter()
    cert = sos_certify(p, gs, names, box=box, degree=6)
    assert cert is not None and cert.degree == 6
    assert time.perf_counter() - t0 < 4.0  # typically ~0.3 s


def test_zero_polynomial_gets_the_empty_certificate():
    cert = sos_certify(sympy.Integer(0), [], ("v",))
    assert cert is not None and cert.multipliers == ()
    check_sos_certificate(cert, 0, [], ("v",))


# ------------------------------------------------------------------ never a false certificate


NEGATIVE = {
    "v - 1/2 on [0,1]": (v - R(1, 2), [], ("v",), {"v": (0, 1)}, {v: 0}),
    "-(v-1)^2 - 1/100 globally": (-((v - 1) ** 2) - R(1, 100), [], ("v",), None, {v: 1}),
    "v*v1 - 1 on [0,2]^2": (
        v * v1 - 1, [], ("v", "v1"), {"v": (0, 2), "v1": (0, 2)}, {v: 0, v1: 0},
    ),
    "CBF margin minus a corner bump": (
        CBF_MARGIN - R(1, 100), [], BVV1, BOX10, {b: 0, v: 0, v1: 0},
    ),
    "slightly negative only at the far corner": (
        1 + R(1, 10) * b - v * v1 / 99, [], BVV1, BOX10, {b: 0, v: 10, v1: 10},
    ),
    "tiny dip -1/10^6 inside g": (
        (v - R(1, 2)) ** 2 - R(1, 10**6), [v * (1 - v)], ("v",), None, {v: R(1, 2)},
    ),
}


@pytest.mark.parametrize("name", list(NEGATIVE))
def test_negative_somewhere_gives_none(name):
    p, gs, names, box, witness = NEGATIVE[name]
    assert sympy.sympify(p).subs(witness) < 0  # the test case really is negative on K
    assert sos_certify(p, gs, names, box=box) is None
    assert sos_certify(p, gs, names, box=box, degree=4) is None


def test_random_polynomials_certificate_implies_nonnegative_on_grid():
    """Seeded random quadratics/cubics on a box: a certificate is never contradicted."""
    rng = random.Random(3)
    names, box = ("v", "v1"), {"v": (0, 4), "v1": (-2, 2)}
    grid = [(Fraction(i, 2), Fraction(j, 2) - 2) for i in range(9) for j in range(9)]
    outcomes = []
    for _ in range(12):
        coeffs = {(i, j): Fraction(rng.randint(-6, 6), rng.choice([1, 2, 4]))
                  for i in range(4) for j in range(4) if i + j <= 3}
        coeffs[(0, 0)] = Fraction(rng.randint(-2, 25))
        p = {e: c for e, c in coeffs.items() if c}
        cert = sos_certify(p, [], names, box=box, time_limit=5.0)
        grid_min = min(sos._evaluate(p, x) for x in grid)
        outcomes.append(cert is not None)
        if cert is not None:
            check_sos_certificate(cert, p, [], names, box=box)
            assert grid_min >= 0, (p, grid_min)
    assert any(outcomes) and not all(outcomes)  # the sample has both kinds


def test_unverified_projection_never_escapes(monkeypatch):
    """If the exact projection is skipped, the rounded Grams miss the identity: None."""
    monkeypatch.setattr(sos, "_project", lambda target, blocks, Qs: Qs)
    p, gs, names, box = CASES["degree 6 on [0,10]^3"]
    assert sos_certify(p, gs, names, box=box, degree=6) is None


def test_garbage_solver_output_never_escapes(monkeypatch):
    rng = np.random.default_rng(0)

    def fake_solve(target, blocks, n, d, deadline):
        Qs = []
        for blk in blocks:
            A = rng.normal(size=(len(blk.basis), len(blk.basis)))
            Qs.append(A + A.T)
        return 1.0, Qs, None

    monkeypatch.setattr(sos, "_solve_sdp", fake_solve)
    assert sos_certify(v - R(1, 2), [], ("v",), box={"v": (0, 1)}) is None
    assert sos_certify(CBF_MARGIN - 1, [], BVV1, box=BOX10) is None


def test_time_limit_is_respected():
    p, gs, names, box = CASES["degree 6 on [0,10]^3"]
    t0 = time.perf_counter()
    assert sos_certify(p, gs, names, box=box, degree=8, time_limit=1e-6) is None
    assert time.perf_counter() - t0 < 2.0


# --------------------------------------------------------------------------- tolerance


def test_two_interior_zeros_need_tolerance():
    p, box = (v - R(1, 4)) ** 2 * (v - R(3, 4)) ** 2, {"v": (0, 1)}
    assert sos_certify(p, [], ("v",), box=box) is None  # zeros at 1/4 and 3/4: no interior
    tol = Fraction(1, 10**6)
    cert = sos_certify(p, [], ("v",), box=box, tolerance=tol)
    assert cert is not None and cert.slack == tol and not cert.exact
    check_sos_certificate(cert, p, [], ("v",), box=box, tolerance=tol)
    with pytest.raises(CertificateError, match="exceeds tolerance"):
        check_sos_certificate(cert, p, [], ("v",), box=box)


@pytest.mark.parametrize(
    "p, names, box",
    [
        ((v - R(1, 2)) ** 2, ("v",), {"v": (0, 1)}),  # interior rational zero
        ((v - 3) ** 2 + (v1 - 7) ** 2 + b * (v + 1) / 10, BVV1, BOX10),  # zero at (0, 3, 7)
        (  # zero at the far corner (0, 10, 10)
            R(1, 2) * b + R(3, 10) * (10 - v1) + R(1, 5) * (10 - v) + (10 - v) * (10 - v1) / 10,
            BVV1, BOX10,
        ),
    ],
)
def test_single_rational_zero_is_centred_and_certified_exactly(p, names, box):
    cert = sos_certify(p, [], names, box=box)
    assert cert is not None and cert.exact
    check_sos_certificate(cert, p, [], names, box=box)


def test_irrational_zero_gives_none():
    assert sos_certify((v**2 - R(1, 2)) ** 2, [], ("v",), box={"v": (0, 1)}) is None


def test_exact_certificate_preferred_when_tolerance_given():
    cert = sos_certify(CBF_MARGIN, [], BVV1, box=BOX10, tolerance=Fraction(1, 1000))
    assert cert is not None and cert.slack == 0


# --------------------------------------------------------------------------- tampering


def test_tamper_one_gram_entry_asymmetric(cbf_cert):
    k = max(range(len(cbf_cert.multipliers)), key=lambda i: len(cbf_cert.multipliers[i].basis))
    t = cbf_cert.multipliers[k]
    bad = _replace_term(cbf_cert, k, gram=_with_gram_entry(t.gram, 0, 1, t.gram[0][1] + 1, False))
    with pytest.raises(CertificateError, match=rf"multiplier {k} .*not symmetric: entry \(0,1\)"):
        check_sos_certificate(bad, CBF_MARGIN, [], BVV1, box=BOX10)


def test_tamper_one_gram_entry_symmetric(cbf_cert):
    t = cbf_cert.multipliers[0]
    gram = _with_gram_entry(t.gram, 0, 0, t.gram[0][0] + F(1, 10**30))
    bad = _replace_term(cbf_cert, 0, gram=gram)
    with pytest.raises(CertificateError, match="identity .* fails"):
        check_sos_certificate(bad, CBF_MARGIN, [], BVV1, box=BOX10)


def test_tamper_basis_exponent(cbf_cert):
    t = cbf_cert.multipliers[0]
    basis = list(t.basis)
    e = list(basis[-1])
    e[0] += 1
    basis[-1] = tuple(e)
    bad = _replace_term(cbf_cert, 0, basis=tuple(basis))
    with pytest.raises(CertificateError, match="identity .* fails|degree"):
        check_sos_certificate(bad, CBF_MARGIN, [], BVV1, box=BOX10)


def test_tamper_drop_term(cbf_cert):
    for k in range(len(cbf_cert.multipliers)):
        terms = cbf_cert.multipliers[:k] + cbf_cert.multipliers[k + 1:]
        bad = SOSCertificate(variables=BVV1, degree=cbf_cert.degree, multipliers=terms,
                             box=cbf_cert.box)
        with pytest.raises(CertificateError, match="identity .* fails"):
            check_sos_certificate(bad, CBF_MARGIN, [], BVV1, box=BOX10)


def test_tamper_change_p(cbf_cert):
    for q in (CBF_MARGIN + R(1, 10**20), CBF_MARGIN - R(1, 10**20) * v, CBF_MARGIN.subs(v1, v)):
        with pytest.raises(CertificateError, match="identity .* fails"):
            check_sos_certificate(cbf_cert, q, [], BVV1, box=BOX10)


def test_tamper_constraint_index(cbf_cert):
    k = next(i for i, t in enumerate(cbf_cert.multipliers) if t.constraint is not None)
    bad = _replace_term(cbf_cert, k, constraint=99)
    with pytest.raises(CertificateError, match="out of range"):
        check_sos_certificate(bad, CBF_MARGIN, [], BVV1, box=BOX10)
    other = (cbf_cert.multipliers[k].constraint + 1) % 9
    bad = _replace_term(cbf_cert, k, constraint=other)
    with pytest.raises(CertificateError, match="identity .* fails|degree"):
        check_sos_certificate(bad, CBF_MARGIN, [], BVV1, box=BOX10)


def test_tamper_slack_and_degree(cbf_cert):
    more_slack = SOSCertificate(variables=BVV1, degree=cbf_cert.degree,
                                multipliers=cbf_cert.multipliers, slack=F(1, 10), box=cbf_cert.box)
    with pytest.raises(CertificateError, match="exceeds tolerance"):
        check_sos_certificate(more_slack, CBF_MARGIN, [], BVV1, box=BOX10)
    with pytest.raises(CertificateError, match="identity"):  # within tolerance, but wrong
        check_sos_certificate(more_slack, CBF_MARGIN, [], BVV1, box=BOX10, tolerance=1)
    low = SOSCertificate(variables=BVV1, degree=cbf_cert.degree - 1,
                         multipliers=cbf_cert.multipliers, box=cbf_cert.box)
    with pytest.raises(CertificateError, match="degree"):
        check_sos_certificate(low, CBF_MARGIN, [], BVV1, box=BOX10)


def test_claim_mismatch(cbf_cert):
    with pytest.raises(CertificateError, match="box"):
        check_sos_certificate(cbf_cert, CBF_MARGIN, [], BVV1)
    with pytest.raises(CertificateError, match="box"):
        check_sos_certificate(cbf_cert, CBF_MARGIN, [], BVV1, box=dict(BOX10, b=(0, 20)))
    with pytest.raises(CertificateError, match="variables"):
        check_sos_certificate(cbf_cert, CBF_MARGIN, [], ("v", "b", "v1"), box=BOX10)
    with pytest.raises(CertificateError, match="malformed"):
        check_sos_certificate(cbf_cert, CBF_MARGIN + sympy.Float(0.5), [], BVV1, box=BOX10)
    with pytest.raises(CertificateError, match="expected SOSCertificate"):
        check_sos_certificate(cbf_cert.to_json(), CBF_MARGIN, [], BVV1, box=BOX10)


# --------------------------------------------------------------------------- JSON and shape


def test_json_is_exact_strings(cbf_cert):
    data = cbf_cert.to_json()
    text = json.dumps(data)
    assert "." not in text.replace('"format"', "")  # no float anywhere
    gram = data["multipliers"][0]["gram"]
    assert all(isinstance(x, str) for row in gram for x in row)
    assert SOSCertificate.from_json(json.loads(text)) == cbf_cert


def _mutations():
    def set_path(data, path, value):
        d = data
        for k in path[:-1]:
            d = d[k]
        d[path[-1]] = value
        return data

    def delete(data, key):
        del data[key]
        return data

    yield "not a dict", lambda d: [d]
    yield "missing key", lambda d: delete(d, "slack")
    yield "unknown key", lambda d: set_path(d, ("extra",), 1)
    yield "wrong format", lambda d: set_path(d, ("format",), "other")
    yield "float gram entry", lambda d: set_path(d, ("multipliers", 0, "gram", 0, 0), 0.5)
    yield "bad rational", lambda d: set_path(d, ("multipliers", 0, "gram", 0, 0), "1/0")
    yield "ragged gram", lambda d: set_path(d, ("multipliers", 0, "gram", 0), ["1"])
    yield "gram row count", lambda d: set_path(d, ("multipliers", 0, "gram"), [["1"]])
    yield "negative exponent", lambda d: set_path(d, ("multipliers", 0, "basis", 0), [-1, 0, 0])
    yield "short exponent", lambda d: set_path(d, ("multipliers", 0, "basis", 0), [0, 0])
    yield "duplicate basis", lambda d: set_path(
        d, ("multipliers", 0, "basis", 1), list(d["multipliers"][0]["basis"][0]))
    yield "bool degree", lambda d: set_path(d, ("degree",), True)
    yield "negative slack", lambda d: set_path(d, ("slack",), "-1/2")
    yield "float slack", lambda d: set_path(d, ("slack",), 0.0)
    yield "string constraint", lambda d: set_path(d, ("multipliers", 0, "constraint"), "0")
    yield "box unknown variable", lambda d: set_path(d, ("box", 0, 0), "h")
    yield "box lo > hi", lambda d: set_path(d, ("box", 0), ["b", "5", "1"])
    yield "duplicate variables", lambda d: set_path(d, ("variables",), ["b", "b", "v1"])
    yield "multipliers not a list", lambda d: set_path(d, ("multipliers",), {"a": 1})


@pytest.mark.parametrize("name, mutate", list(_mutations()))
def test_from_json_rejects_malformed(cbf_cert, name, mutate):
    data = mutate(copy.deepcopy(cbf_cert.to_json()))
    with pytest.raises(CertificateError):
        SOSCertificate.from_json(data)


def test_term_constructor_validates():
    with pytest.raises(CertificateError, match="exact rational"):
        SOSTerm(constraint=None, basis=((0,),), gram=((0.5,),))
    with pytest.raises(CertificateError, match="rows"):
        SOSTerm(constraint=None, basis=((0,), (1,)), gram=((F(1),),))
    with pytest.raises(CertificateError, match="constraint"):
        SOSTerm(constraint=-2, basis=((0,),), gram=((F(1),),))
    assert SOSTerm(constraint=-1, basis=((0,),), gram=((F(1),),)).constraint is None


# --------------------------------------------------------------------------- input errors


@pytest.mark.parametrize(
    "kwargs, fragment",
    [
        ({"box": {"h": (0, 1)}}, "box variable 'h'"),
        ({"box": {"v": (1, 0)}}, "lo <= hi"),
        ({"tolerance": -1}, "tolerance"),
        ({"degree": -2}, "degree"),
        ({"time_limit": 0}, "time_limit"),
    ],
)
def test_sos_certify_rejects_bad_input(kwargs, fragment):
    with pytest.raises(ConfigError, match=fragment):
        sos_certify(1 + v**2, [], ("v",), **kwargs)


def test_sos_certify_rejects_float_polynomial():
    with pytest.raises(ConfigError, match="floating-point"):
        sos_certify(0.5 * v + 1, [], ("v",), box={"v": (0, 1)})
