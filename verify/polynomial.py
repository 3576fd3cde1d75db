"""Exact multivariate polynomials as ``{exponent tuple: Fraction}`` and their unit-box form.

The provers work on a box ``lo <= x <= hi`` mapped to the unit cube ``x = lo + (hi - lo) s``;
:class:`UnitPolynomial` holds the integer coefficient tensor of ``S * p(lo + w s)`` for a
positive integer scale ``S`` (signs are all a proof needs).
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction
from math import comb, lcm
from typing import Mapping, Sequence

import numpy as np
import sympy

from controllers.errors import CertificateError
from controllers.exact import fraction_str, parse_fraction

__all__ = [
    "Poly",
    "poly_from_sympy",
    "poly_to_str",
    "poly_to_json",
    "poly_from_json",
    "poly_eval",
    "poly_degrees",
    "UnitPolynomial",
    "to_unit_box",
]

Poly = dict[tuple[int, ...], Fraction]


def poly_from_sympy(expr: sympy.Expr, variables: Sequence[sympy.Symbol]) -> Poly:
    """Exact coefficients of a polynomial sympy expression (rational coefficients)."""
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


def _axis_matrix(lo: Fraction, w: Fraction, d: int) -> list[list[Fraction]]:
    # x = lo + w s  =>  x^i = sum_m C(i, m) lo^(i-m) w^m s^m ; T[m][i]
    return [[Fraction(comb(i, m)) * lo ** (i - m) * w ** m if m <= i else Fraction(0)
             for i in range(d + 1)] for m in range(d + 1)]


def to_unit_box(p: Poly, lo: Sequence[Fraction], hi: Sequence[Fraction],
                degrees: Sequence[int]) -> UnitPolynomial:
    """Map ``p`` from the box to the unit cube exactly; pad to ``degrees`` per axis."""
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
