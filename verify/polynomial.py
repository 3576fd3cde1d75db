"""Exact multivariate polynomials as ``{exponent tuple: Fraction}`` and their unit-box form.

The provers work on a box ``lo <= x <= hi`` mapped to the unit cube ``x = lo + (hi - lo) s``;
:class:`UnitPolynomial` holds the integer coefficient tensor of ``S * p(lo + w s)`` for a
positive integer scale ``S`` (signs are all a proof needs).

Speed without a second meaning (issue 14): the sympy conversion runs on python-flint
(``fmpq_mpoly``) when it is installed, and otherwise on exact dict arithmetic in pure Python;
the unit-box transform and evaluation run on exact Python integers (faster than both
``Fraction`` and FLINT at these sizes). Both backends give the *same* ``Poly`` and the same
:class:`UnitPolynomial`
(``tests/property/test_exact_backends.py`` checks that, and that both agree with the
reference sympy / ``Fraction`` implementations kept here as ``*_reference``). Set
``CBFCERT_EXACT_BACKEND=python`` (or :func:`set_exact_backend`) to force the pure path.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from fractions import Fraction
from functools import lru_cache
from math import comb, gcd, lcm
from operator import add
from typing import Mapping, Sequence

import numpy as np
import sympy

from controllers.errors import CertificateError
from controllers.exact import fraction_str, parse_fraction

__all__ = [
    "Poly",
    "poly_from_sympy",
    "poly_add",
    "poly_mul",
    "poly_diff",
    "poly_substitute",
    "poly_drop_variable",
    "poly_to_str",
    "poly_to_json",
    "poly_from_json",
    "poly_eval",
    "nonneg_tester",
    "sign_oracle",
    "sign_values",
    "poly_degrees",
    "UnitPolynomial",
    "to_unit_box",
    "exact_backend",
    "exact_rationals",
    "set_exact_backend",
    "clear_caches",
]

Poly = dict[tuple[int, ...], Fraction]


def _flint_or_none():
    if os.environ.get("CBFCERT_EXACT_BACKEND", "").strip().lower() == "python":
        return None
    try:
        import flint
    except ImportError:
        return None
    return flint


_BACKEND: list = [_flint_or_none()]


def exact_backend() -> str:
    """``"flint"`` (python-flint arithmetic) or ``"python"`` (pure-Python exact fallback)."""
    return "python" if _BACKEND[0] is None else "flint"


def exact_rationals():
    """The python-flint module when the fast backend is on (its ``fmpq`` are exact rationals
    in C), else ``None`` (use ``Fraction``)."""
    return _BACKEND[0]


def set_exact_backend(name: str) -> None:
    """Force ``"python"`` or use ``"flint"`` (if installed); results are identical either way."""
    if name not in ("python", "flint"):
        raise ValueError(f"exact backend {name!r}: must be 'python' or 'flint'")
    if name == "python":
        _BACKEND[0] = None
    else:
        import flint

        _BACKEND[0] = flint
    clear_caches()


def clear_caches() -> None:
    """Forget memoised conversions (benchmarks time every run from a cold start)."""
    _from_sympy_cached.cache_clear()
    _axis_rows.cache_clear()
    _UNIT_MEMO.clear()


class _NotSimple(Exception):
    """The expression is not a plain polynomial tree (left to the sympy reference path)."""


def poly_from_sympy(expr: sympy.Expr, variables: Sequence[sympy.Symbol]) -> Poly:
    """Exact coefficients of a polynomial sympy expression (rational coefficients).

    A direct walk of the expression tree (``Add``/``Mul``/``Pow``/rationals/the variables),
    memoised per expression, without ``sympy.expand`` or ``sympy.Poly``; anything else
    (floats, other symbols, functions) goes to :func:`poly_from_sympy_reference`, which gives
    the same answer or the same error.
    """
    try:
        return dict(_from_sympy_cached(expr, tuple(variables)))
    except _NotSimple:
        return poly_from_sympy_reference(expr, variables)


@lru_cache(maxsize=4096)
def _from_sympy_cached(expr, variables: tuple) -> Poly:
    index = {x: i for i, x in enumerate(variables)}
    n = len(variables)
    flint = _BACKEND[0]
    if flint is None:
        return _walk_python(expr, index, n)
    ctx = flint.fmpq_mpoly_ctx.get(tuple(f"x{i}" for i in range(n)) or ("x0",), "lex")
    q = _walk_flint(expr, index, ctx, flint, {})
    out: Poly = {}
    for e, c in q.to_dict().items():
        out[tuple(int(k) for k in e)[:n] if n else ()] = Fraction(int(c.p), int(c.q))
    return out


def _rational_of(expr) -> Fraction:
    if expr.is_Rational:
        return Fraction(int(expr.p), int(expr.q))
    raise _NotSimple


def _walk_flint(expr, index, ctx, flint, memo):
    hit = memo.get(expr)
    if hit is not None:
        return hit
    if expr.is_Symbol:
        if expr not in index:
            raise _NotSimple
        out = ctx.gen(index[expr])
    elif expr.is_Number:
        c = _rational_of(expr)
        out = ctx.constant(flint.fmpq(c.numerator, c.denominator))
    elif expr.is_Add:
        out = ctx.constant(0)
        for a in expr.args:
            out = out + _walk_flint(a, index, ctx, flint, memo)
    elif expr.is_Mul:
        out = ctx.constant(1)
        for a in expr.args:
            out = out * _walk_flint(a, index, ctx, flint, memo)
    elif expr.is_Pow:
        base, ex = expr.args
        if not (ex.is_Integer and int(ex) >= 0):
            raise _NotSimple
        out = _walk_flint(base, index, ctx, flint, memo) ** int(ex)
    else:
        raise _NotSimple
    memo[expr] = out
    return out


def _padd(a: Poly, b: Poly) -> Poly:
    out = dict(a)
    for e, c in b.items():
        o = out.get(e)
        if o is None:
            if c:  # a term of b alone is kept as it is (no ``0 + c``, a new Fraction)
                out[e] = c
            continue
        s = o + c
        if s:
            out[e] = s
        else:
            del out[e]
    return out


def _pmul(a: Poly, b: Poly) -> Poly:
    """``a * b`` with the coefficients scaled to integers: ``a = A / L_a``, ``b = B / L_b``
    (``L`` the lcm of the denominators), so ``a b = (A B) / (L_a L_b)`` with the products and
    sums in Python integers and one ``Fraction`` per term of the result (the same value and
    the same term order as the ``Fraction`` sums; 3x faster, issue 14)."""
    if not a or not b:
        return {}
    la = lb = 1
    for c in a.values():
        la = lcm(la, _rational(c).denominator)
    for c in b.values():
        lb = lcm(lb, _rational(c).denominator)
    ib = [(e, _rational(c).numerator * (lb // _rational(c).denominator)) for e, c in b.items()]
    acc: dict = {}
    get = acc.get
    for e1, c in a.items():
        c = _rational(c)
        c1 = c.numerator * (la // c.denominator)
        for e2, c2 in ib:
            e = tuple(map(add, e1, e2))
            acc[e] = get(e, 0) + c1 * c2
    d = la * lb
    return {e: Fraction(k, d) for e, k in acc.items() if k}


def _walk_python(expr, index, n) -> Poly:
    zero = (0,) * n
    if expr.is_Symbol:
        if expr not in index:
            raise _NotSimple
        e = [0] * n
        e[index[expr]] = 1
        return {tuple(e): Fraction(1)}
    if expr.is_Number:
        c = _rational_of(expr)
        return {zero: c} if c else {}
    if expr.is_Add:
        out: Poly = {}
        for a in expr.args:
            out = _padd(out, _walk_python(a, index, n))
        return out
    if expr.is_Mul:
        out = {zero: Fraction(1)}
        for a in expr.args:
            out = _pmul(out, _walk_python(a, index, n))
        return out
    if expr.is_Pow:
        base, ex = expr.args
        if not (ex.is_Integer and int(ex) >= 0):
            raise _NotSimple
        b = _walk_python(base, index, n)
        out = {zero: Fraction(1)}
        for _ in range(int(ex)):
            out = _pmul(out, b)
        return out
    raise _NotSimple


def poly_add(a: Poly, b: Poly) -> Poly:
    """``a + b`` exactly (zero coefficients dropped)."""
    return _padd(a, b)


def poly_mul(a: Poly, b: Poly) -> Poly:
    """``a * b`` exactly (zero coefficients dropped)."""
    return _pmul(a, b)


def poly_diff(p: Poly, k: int) -> Poly:
    """``dp/dx_k`` exactly."""
    out: Poly = {}
    for e, c in p.items():
        if e[k]:
            d = list(e)
            d[k] -= 1
            out[tuple(d)] = c * e[k]
    return out


def poly_substitute(p: Poly, k: int, q: Poly) -> Poly:
    """``p`` with ``x_k`` replaced by the polynomial ``q`` (in the same variables), exactly:
    ``sum_e c_e q^(e_k) prod_(i != k) x_i^(e_i)`` (e.g. ``h = rho(v, v1) + b`` in the pieces)."""
    n = len(next(iter(q))) if q else (len(next(iter(p))) if p else 0)
    powers = [{(0,) * n: Fraction(1)}]
    out: Poly = {}
    for e, c in p.items():
        rest = tuple(0 if i == k else x for i, x in enumerate(e))
        if not e[k]:  # q^0 = 1: the term itself
            _add_term(out, rest, c)
            continue
        while len(powers) <= e[k]:
            powers.append(_pmul(powers[-1], q))
        for f, d in powers[e[k]].items():
            _add_term(out, tuple(map(add, f, rest)), c * d)
    return out


def _add_term(out: Poly, e: tuple[int, ...], c) -> None:
    """``out += c x^e`` in place, as :func:`poly_add` would (zero sums dropped, order kept)."""
    o = out.get(e)
    if o is None:
        if c:
            out[e] = c
        return
    s = o + c
    if s:
        out[e] = s
    else:
        del out[e]


def poly_drop_variable(p: Poly, k: int) -> Poly:
    """``p`` at ``x_k = 0``, as a polynomial in the other variables."""
    return {e[:k] + e[k + 1:]: c for e, c in p.items() if not e[k]}


def poly_from_sympy_reference(expr: sympy.Expr, variables: Sequence[sympy.Symbol]) -> Poly:
    """The reference conversion (``sympy.expand`` + ``sympy.Poly`` over QQ)."""
    P = sympy.Poly(sympy.expand(expr), *variables, domain=sympy.QQ)
    out: Poly = {}
    for monom, coeff in P.terms():
        c = Fraction(int(coeff.numerator), int(coeff.denominator))
        if c:
            out[tuple(int(e) for e in monom)] = c
    return out


def poly_degrees(p: Poly, n: int) -> tuple[int, ...]:
    degs = [0] * n
    for e in p:
        for i, k in enumerate(e):
            degs[i] = max(degs[i], k)
    return tuple(degs)


def poly_eval(p: Poly, point: Sequence[Fraction]) -> Fraction:
    """``p(point)`` exactly.

    In integers: with ``x_i = n_i / d_i`` and ``D_i`` the degree in ``x_i``,
    ``p(x) = sum_e c_e prod_i n_i^(e_i) d_i^(D_i - e_i) / prod_i d_i^(D_i)``; one ``Fraction``
    at the end (the same value as term-by-term ``Fraction`` arithmetic, which it replaces for
    speed: the coverage check evaluates thousands of constraints).
    """
    if not p:
        return Fraction(0)
    xs = [Fraction(x) for x in point]
    n = len(xs)
    degs = [0] * n
    L = 1
    for e, c in p.items():
        for i in range(n):
            if e[i] > degs[i]:
                degs[i] = e[i]
        L = lcm(L, c.denominator)
    # powers[i][k] = n_i^k d_i^(D_i - k)
    powers = []
    den = L
    for x, dmax in zip(xs, degs):
        nu, de = x.numerator, x.denominator
        powers.append([nu ** k * de ** (dmax - k) for k in range(dmax + 1)])
        den *= de ** dmax
    num = 0
    for e, c in p.items():
        t = c.numerator * (L // c.denominator)
        for i in range(n):
            t *= powers[i][e[i]]
        num += t
    return Fraction(num, den)


def nonneg_tester(polys: Sequence[Poly], n: int):
    """``point -> bool``: is every polynomial of ``polys`` ``>= 0`` at ``point`` (exactly)?"""
    signs = sign_oracle(polys, n)
    idx = range(len(polys))
    return lambda point: all(map(signs(point), idx))


def sign_oracle(polys: Sequence[Poly], n: int, *, strict: bool = False):
    """``point -> (k -> polys[k](point) >= 0)``, exact, each sign computed at most once per point
    (``> 0`` with ``strict``).

    Each polynomial is scaled by the positive lcm of its denominators once, and a point's
    powers ``n_i^k d_i^(D_i - k)`` (a positive factor ``prod d_i^(D_i)`` away from ``x^k``) are
    shared by all of them: only signs are needed (the coverage check of the checker).
    """
    values = sign_values(polys, n)

    def at(point: Sequence[Fraction]):
        sign = values(point)
        if strict:
            return lambda k: sign(k) > 0
        return lambda k: sign(k) >= 0

    return at


def sign_values(polys: Sequence[Poly], n: int):
    """``point -> (k -> sign of polys[k](point))`` in ``{-1, 0, 1}``, exact, each sign computed at
    most once per point (the integer evaluation of :func:`sign_oracle`), for callers that need
    both ``>= 0`` and ``> 0`` at the same point."""
    forms, degs = _sign_forms(polys, n)

    def at(point: Sequence[Fraction]):
        powers = _scaled_powers(point, degs)
        memo: dict[int, int] = {}

        def sign(k: int) -> int:
            hit = memo.get(k)
            if hit is None:
                total = 0
                for e, c in forms[k]:
                    for i in range(n):
                        c *= powers[i][e[i]]
                    total += c
                hit = memo[k] = (total > 0) - (total < 0)
            return hit

        return sign

    return at


def _sign_forms(polys: Sequence[Poly], n: int):
    """Each polynomial times the lcm of its denominators (integer terms) and the degree per axis."""
    degs = [0] * n
    forms = []
    for p in polys:
        L = 1
        for c in p.values():
            L = lcm(L, c.denominator)
        forms.append(tuple((e, c.numerator * (L // c.denominator)) for e, c in p.items()))
        for e in p:
            for i in range(n):
                if e[i] > degs[i]:
                    degs[i] = e[i]
    return forms, degs


def _scaled_powers(point: Sequence[Fraction], degs: Sequence[int]) -> list[list[int]]:
    """``[n_i^k d_i^(D_i - k) for k <= D_i]`` per axis (``x_i = n_i / d_i``): ``x^k`` times the
    positive ``d_i^(D_i)``."""
    powers = []
    for x, dmax in zip(point, degs):
        x = _rational(x)
        nu, de = x.numerator, x.denominator
        powers.append([nu ** k * de ** (dmax - k) for k in range(dmax + 1)])
    return powers


def poly_eval_reference(p: Poly, point: Sequence[Fraction]) -> Fraction:
    """Term-by-term ``Fraction`` evaluation; :func:`poly_eval` equals it exactly."""
    total = Fraction(0)
    for e, c in p.items():
        term = c
        for x, k in zip(point, e):
            if k:
                term *= Fraction(x) ** k
        total += term
    return total


def poly_to_str(p: Poly, names: Sequence[str]) -> str:
    """Readable exact text, e.g. ``'1/2*b + 13/40*v1 - v*v1'`` (deterministic order)."""
    if not p:
        return "0"
    parts = []
    for e in sorted(p, key=lambda e: (-sum(e), tuple(-k for k in e))):
        c = p[e]
        mon = "*".join(n if k == 1 else f"{n}**{k}" for n, k in zip(names, e) if k)
        mag = abs(c)
        if mon:
            txt = mon if mag == 1 else f"{fraction_str(mag)}*{mon}"
        else:
            txt = fraction_str(mag)
        parts.append(("- " if c < 0 else "+ ") + txt)
    s = " ".join(parts)
    return s[2:] if s.startswith("+ ") else "-" + s[1:]


def poly_to_json(p: Poly) -> list[list]:
    return [[list(e), fraction_str(c)] for e, c in sorted(p.items())]


def poly_from_json(data: object, n: int) -> Poly:
    if not isinstance(data, list):
        raise CertificateError("polynomial: must be a list of [exponents, coefficient] pairs")
    out: Poly = {}
    for item in data:
        if (not isinstance(item, list) or len(item) != 2 or not isinstance(item[0], list)
                or len(item[0]) != n or not all(isinstance(k, int) and k >= 0 for k in item[0])
                or not isinstance(item[1], str)):
            raise CertificateError(f"polynomial term {item!r}: must be [[{n} exponents], 'p/q']")
        out[tuple(item[0])] = parse_fraction(item[1], "coefficient")
    return out


@dataclass(frozen=True)
class UnitPolynomial:
    """``scale * p(lo + w s)`` on the unit cube as a dense integer tensor (object dtype).

    Attributes
    ----------
    coeffs : numpy.ndarray
        Power-basis coefficients in ``s`` (Python ints), shape ``degrees + 1``.
    scale : Fraction
        Positive factor: ``coeffs`` represent ``scale * p``.
    """

    coeffs: np.ndarray
    scale: Fraction


_UNIT_MEMO: dict = {}
_UNIT_MEMO_MAX = 4096


def to_unit_box(p: Poly, lo: Sequence[Fraction], hi: Sequence[Fraction],
                degrees: Sequence[int]) -> UnitPolynomial:
    """Map ``p`` from the box to the unit cube exactly (:func:`_unit_from_ints`), memoised on
    ``(p, lo, hi, degrees)``: pieces of one configuration share constraints on the same boxes
    (half the transforms of a certify run are repeats).

    The memo key is made of Python integers only: the terms ``(e, numerator, denominator)`` of
    ``p`` and, per axis, the integers ``(a, c, d)`` of ``lo = a/d``, ``hi = (a + c)/d`` (which
    the transform needs anyway). Hashing ``Fraction`` objects instead (``Fraction.__hash__``
    is a modular inverse, recomputed at every call) was a third of the cost of a memo hit.
    The key determines the value exactly (a different term order is merely a miss).

    The result is shared, so its tensor is made read-only; the value is the same either way.
    """
    terms = []
    for e, c in p.items():
        c = _rational(c)
        terms.append((e, c.numerator, c.denominator))
    axes = tuple(_axis_ints(lo[ax], hi[ax]) for ax in range(len(degrees)))
    key = (tuple(terms), axes, tuple(degrees))
    hit = _UNIT_MEMO.get(key)
    if hit is not None:
        return hit
    up = _unit_from_ints(terms, axes, tuple(degrees))
    up.coeffs.flags.writeable = False
    if len(_UNIT_MEMO) >= _UNIT_MEMO_MAX:
        _UNIT_MEMO.clear()
    _UNIT_MEMO[key] = up
    return up


def _axis_ints(lo, hi) -> tuple[int, int, int]:
    """``(a, c, d)`` with ``lo = a/d``, ``hi - lo = c/d`` and ``d`` the lcm of the reduced
    denominators of ``lo`` and ``hi`` (equal to that of ``lo`` and ``hi - lo``: each of the
    three denominators divides the lcm of the other two), without a ``Fraction`` subtraction."""
    lo_f, hi_f = _rational(lo), _rational(hi)
    ld, hd = lo_f.denominator, hi_f.denominator
    d = ld if ld == hd else lcm(ld, hd)
    a = lo_f.numerator * (d // ld)
    return a, hi_f.numerator * (d // hd) - a, d


def _unit_from_ints(terms, axes, degrees: tuple[int, ...]) -> UnitPolynomial:
    """The unit-box transform from integers: ``terms`` ``(e, num, den)``, ``axes`` ``(a, c, d)``;
    padded to ``degrees`` per axis.

    Exact integer arithmetic: with ``lo_i = a_i / d_i`` and ``w_i = hi_i - lo_i = c_i / d_i``,
    ``K x^e = K' c_e prod_i (a_i + c_i s_i)^(e_i) d_i^(D_i - e_i)`` is an integer polynomial
    in ``s`` (``K = L prod d_i^(D_i)``, ``L`` the lcm of the coefficient denominators); dividing
    by the gcd ``g`` of ``K`` and all its coefficients gives exactly the reduced tensor and
    scale of :func:`to_unit_box_reference` (the lcm of the reduced denominators is ``K / g``).

    The tensor is accumulated in a flat list of Python ints (row-major, the layout of
    ``np.ndarray.flat``) and wrapped in an array once: indexing an object array per term
    cost more than the products on the small tensors of a piece."""
    n = len(degrees)
    for e, _, _ in terms:
        if any(k > d for k, d in zip(e, degrees)):
            raise ValueError("degree tuple too small for polynomial")
    shape = tuple(d + 1 for d in degrees)
    size = 1
    strides = [0] * n
    for ax in range(n - 1, -1, -1):
        strides[ax] = size
        size *= shape[ax]
    L = lcm(*(den for _, _, den in terms)) if terms else 1
    K = L
    rows_of = []
    for ax in range(n):
        a, c, d = axes[ax]
        rows_of.append(_axis_rows(a, c, d, degrees[ax]))
        K *= d ** degrees[ax]
    # Python integers on both backends: for these small tensors they beat fmpz_mpoly products
    # (measured 2.5x on the pieces of the benchmark set, tests/benchmarks/bench_engine.py)
    flat = [0] * size
    for e, num, den in terms:
        # the partial products over the axes, with their flat offsets: (offset, value) pairs
        acc = [(0, num * (L // den))]
        for ax in range(n):
            row = rows_of[ax][e[ax]]
            st = strides[ax]
            acc = [(off + m * st, v * r) for off, v in acc for m, r in enumerate(row)]
        for off, v in acc:
            flat[off] += v
    g = gcd(K, *flat)
    if g != 1:
        flat = [x // g for x in flat]
    ints = np.empty(size, dtype=object)
    ints[:] = flat
    return UnitPolynomial(coeffs=ints.reshape(shape), scale=Fraction(K // g))


def _rational(x):
    """``x`` itself when it is already an exact rational (``Fraction`` or ``int``, both have
    ``numerator``/``denominator``), else ``Fraction(x)``: the same value without a new object
    per coefficient (the unit-box transform runs thousands of times per certify)."""
    return x if type(x) is Fraction or type(x) is int else Fraction(x)


@lru_cache(maxsize=1024)
def _axis_rows(a: int, c: int, d: int, deg: int) -> tuple[tuple[int, ...], ...]:
    """Row ``i``: coefficients in ``s`` of ``(a + c s)^i d^(deg - i)`` (``x^i d^deg``, x = (a + c s)/d)."""
    rows = []
    for i in range(deg + 1):
        rows.append(tuple(comb(i, m) * a ** (i - m) * c ** m * d ** (deg - i) for m in range(i + 1)))
    return tuple(rows)


def _axis_matrix(lo: Fraction, w: Fraction, d: int) -> list[list[Fraction]]:
    # x = lo + w s  =>  x^i = sum_m C(i, m) lo^(i-m) w^m s^m ; T[m][i]
    return [[Fraction(comb(i, m)) * lo ** (i - m) * w ** m if m <= i else Fraction(0)
             for i in range(d + 1)] for m in range(d + 1)]


def to_unit_box_reference(p: Poly, lo: Sequence[Fraction], hi: Sequence[Fraction],
                          degrees: Sequence[int]) -> UnitPolynomial:
    """The reference transform (``Fraction`` tensors); :func:`to_unit_box` equals it exactly."""
    n = len(degrees)
    shape = tuple(d + 1 for d in degrees)
    T = np.empty(shape, dtype=object)
    T.fill(Fraction(0))
    for e, c in p.items():
        if any(k > d for k, d in zip(e, degrees)):
            raise ValueError("degree tuple too small for polynomial")
        T[e] = T[e] + c
    for ax in range(n):
        M = np.array(_axis_matrix(Fraction(lo[ax]), Fraction(hi[ax]) - Fraction(lo[ax]),
                                  degrees[ax]), dtype=object)
        T = np.moveaxis(np.tensordot(M, T, axes=([1], [ax])), 0, ax)
    den = 1
    for x in T.flat:
        den = lcm(den, Fraction(x).denominator)
    ints = np.empty(shape, dtype=object)
    for idx, x in np.ndenumerate(T):
        ints[idx] = int(Fraction(x) * den)
    return UnitPolynomial(coeffs=ints, scale=Fraction(den))


def poly_from_mapping(data: Mapping[tuple[int, ...], Fraction]) -> Poly:
    return {tuple(k): Fraction(v) for k, v in data.items() if v}
