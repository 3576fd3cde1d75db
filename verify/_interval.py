"""Exact rational interval arithmetic for bivariate polynomials in ``(v, v1)``.

A polynomial is a dict ``{(i, j): Interval}`` of coefficients of ``v**i * v1**j``. The
coefficients are intervals so that an algebraic constant such as ``sqrt(2/3)`` (a
braking-model boundary) is enclosed by rational bounds; a rational coefficient is a
point interval. Every bound here is rigorous: no floats anywhere.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction

import sympy

from controllers.symbols import as_expr, v as V_SYM, v1 as V1_SYM

from .polynomial import exact_rationals, poly_eval

__all__ = ["Interval", "Box", "IPoly", "ipoly_from_sympy", "ipoly_bounds", "ipoly_bounder", "ipoly_eval_exact",
           "ipoly_is_exact", "ipoly_shift_exact", "ipoly_text", "tighten_linear"]


@dataclass(frozen=True, slots=True)
class Interval:
    """Closed interval ``[lo, hi]`` of rationals."""

    lo: Fraction
    hi: Fraction

    @staticmethod
    def point(x: Fraction | int) -> "Interval":
        x = Fraction(x)
        return Interval(x, x)

    def __add__(self, other: "Interval") -> "Interval":
        return Interval(self.lo + other.lo, self.hi + other.hi)

    def __mul__(self, other: "Interval") -> "Interval":
        if self.lo == self.hi and other.lo == other.hi:
            p = self.lo * other.lo
            return Interval(p, p)
        ps = (self.lo * other.lo, self.lo * other.hi, self.hi * other.lo, self.hi * other.hi)
        return Interval(min(ps), max(ps))

    def power(self, n: int) -> "Interval":
        """``{x**n : x in self}`` (exact, even powers non-negative)."""
        if n == 0:
            return Interval.point(1)
        a, b = self.lo ** n, self.hi ** n
        if n % 2 == 1:
            return Interval(a, b)
        if self.lo >= 0:
            return Interval(a, b)
        if self.hi <= 0:
            return Interval(b, a)
        return Interval(Fraction(0), max(a, b))


@dataclass(frozen=True, slots=True)
class Box:
    """Axis-aligned box ``[v_lo, v_hi] x [v1_lo, v1_hi]`` [m/s]."""

    v: tuple[Fraction, Fraction]
    v1: tuple[Fraction, Fraction]

    def center(self) -> tuple[Fraction, Fraction]:
        return (self.v[0] + self.v[1]) / 2, (self.v1[0] + self.v1[1]) / 2

    def vertices(self) -> list[tuple[Fraction, Fraction]]:
        return [(a, b) for a in self.v for b in self.v1]

    def split(self, scale: tuple[Fraction, Fraction]) -> tuple["Box", "Box"]:
        """Bisect along the side that is widest relative to ``scale``."""
        wv = (self.v[1] - self.v[0]) / scale[0]
        wv1 = (self.v1[1] - self.v1[0]) / scale[1]
        if wv >= wv1:
            m = (self.v[0] + self.v[1]) / 2
            return Box((self.v[0], m), self.v1), Box((m, self.v[1]), self.v1)
        m = (self.v1[0] + self.v1[1]) / 2
        return Box(self.v, (self.v1[0], m)), Box(self.v, (m, self.v1[1]))


IPoly = dict[tuple[int, int], Interval]


def _isqrt_bounds(q: Fraction, digits: int = 40) -> Interval:
    """Rational enclosure of ``sqrt(q)`` for rational ``q >= 0`` (integer square roots)."""
    scale = 10 ** digits
    num = q.numerator * q.denominator * scale * scale  # sqrt(q) = sqrt(num) / (den * scale)
    r = math.isqrt(num)
    den = q.denominator * scale
    lo = Fraction(r, den)
    hi = lo if r * r == num else Fraction(r + 1, den)
    return Interval(lo, hi)


def _enclose(c: sympy.Expr) -> Interval | None:
    """Rational enclosure of a real constant coefficient; ``None`` if not a real number."""
    if isinstance(c, sympy.Float):  # a float is no exact coefficient: no enclosure, no proof
        return None
    if c.is_Rational:
        return Interval.point(Fraction(int(c.p), int(c.q)))
    if not (c.is_number and c.is_real):
        return None
    # r * q**(1/2) with rational r, q: exact integer square root bounds
    coeff, rest = c.as_coeff_Mul()
    if coeff.is_Rational and rest.is_Pow and rest.exp == sympy.Rational(1, 2) \
            and rest.base.is_Rational and rest.base >= 0:
        s = _isqrt_bounds(Fraction(int(rest.base.p), int(rest.base.q)))
        return Interval.point(Fraction(int(coeff.p), int(coeff.q))) * s
    if coeff.is_Rational and rest.is_Pow and rest.exp == sympy.Rational(-1, 2) \
            and rest.base.is_Rational and rest.base > 0:
        inv = 1 / Fraction(int(rest.base.p), int(rest.base.q))
        s = _isqrt_bounds(inv)
        return Interval.point(Fraction(int(coeff.p), int(coeff.q))) * s
    # other real constants: 60-digit evaluation widened far beyond its error
    val = sympy.N(c, 60)
    if not val.is_real:
        return None
    mid = Fraction(str(val))
    pad = abs(mid) * Fraction(1, 10 ** 40) + Fraction(1, 10 ** 50)
    return Interval(mid - pad, mid + pad)


def ipoly_from_sympy(expr: sympy.Expr) -> IPoly | None:
    """The polynomial of ``expr`` in ``v, v1`` with enclosed coefficients, or ``None``."""
    expr = as_expr(expr)
    if not expr.is_polynomial(V_SYM, V1_SYM):
        return None
    free = expr.free_symbols - {V_SYM, V1_SYM}
    if free:
        return None
    try:
        poly = sympy.Poly(sympy.expand(expr), V_SYM, V1_SYM)
    except sympy.PolynomialError:
        return None
    out: IPoly = {}
    for (i, j), c in poly.terms():
        iv = _enclose(as_expr(c))
        if iv is None:
            return None
        out[(int(i), int(j))] = iv
    if not out:
        out[(0, 0)] = Interval.point(0)
    return out


def ipoly_is_exact(p: IPoly) -> bool:
    """True if every coefficient is a rational point (exact evaluation possible)."""
    return all(c.lo == c.hi for c in p.values())


def ipoly_eval_exact(p: IPoly, v: Fraction, v1: Fraction) -> Fraction:
    """Exact value at a rational point (requires :func:`ipoly_is_exact`); integer arithmetic
    (:func:`verify.polynomial.poly_eval`, the same value as term-by-term ``Fraction`` sums)."""
    return poly_eval({e: c.lo for e, c in p.items()}, (v, v1))


def _eval_interval(p: IPoly, x: Interval, y: Interval) -> Interval:
    total = Interval.point(0)
    for (i, j), c in p.items():
        total = total + c * x.power(i) * y.power(j)
    return total


def _shift(p: IPoly, cx: Fraction, cy: Fraction) -> IPoly:
    """Coefficients of ``q(dx, dy) = p(cx + dx, cy + dy)`` (interval coefficients)."""
    out: IPoly = {}
    for (i, j), c in p.items():
        for a in range(i + 1):
            ca = Fraction(math.comb(i, a)) * cx ** (i - a)
            for bb in range(j + 1):
                k = ca * math.comb(j, bb) * cy ** (j - bb)
                if k == 0:
                    continue
                term = c * Interval.point(k)
                key = (a, bb)
                out[key] = out[key] + term if key in out else term
    return out


def ipoly_bounds(p: IPoly, box: Box) -> Interval:
    """Rigorous enclosure of ``p`` over ``box``: the tighter of the centred and corner forms.

    With python-flint the same interval operations run on ``fmpq`` (exact rationals in C):
    every bound is the same rational as with ``Fraction`` (:func:`ipoly_bounds_reference`),
    only computed faster (the Assumption 1 branch-and-bound calls this thousands of times).
    """
    flint = exact_rationals()
    if flint is None:
        return ipoly_bounds_reference(p, box)
    Q = flint.fmpq
    q = [(i, j, Q(c.lo.numerator, c.lo.denominator), Q(c.hi.numerator, c.hi.denominator))
         for (i, j), c in p.items()]
    vlo, vhi = Q(box.v[0].numerator, box.v[0].denominator), Q(box.v[1].numerator, box.v[1].denominator)
    wlo, whi = Q(box.v1[0].numerator, box.v1[0].denominator), Q(box.v1[1].numerator, box.v1[1].denominator)
    cx, cy = (vlo + vhi) / 2, (wlo + whi) / 2
    rx, ry = vhi - cx, whi - cy
    zero = Q(0)
    c_lo, c_hi = _eval_q(_shift_q(q, cx, cy, Q), -rx, rx, -ry, ry, Q)
    k_lo, k_hi = _eval_q(_shift_q(q, vlo, wlo, Q), zero, 2 * rx, zero, 2 * ry, Q)
    lo, hi = max(c_lo, k_lo), min(c_hi, k_hi)
    return Interval(Fraction(int(lo.p), int(lo.q)), Fraction(int(hi.p), int(hi.q)))


def ipoly_bounder(p: IPoly):
    """``box -> ipoly_bounds(p, box)``, specialised once for ``p`` (same rationals, faster).

    An affine ``p = c00 + c10 v + c01 v1`` with rational (point) coefficients has as its
    centred and its corner form the exact range ``c00 + min/max(c10 vlo, c10 vhi) +
    min/max(c01 v1lo, c01 v1hi)`` (a point scaling and a sum of independent intervals are
    exact in interval arithmetic), so that range is computed directly; any other ``p`` with
    rational coefficients gets the same two enclosures in integers (:func:`_exact_bounder`,
    the same rationals), and a ``p`` with interval coefficients goes through
    :func:`ipoly_bounds`. The branch-and-bound of Assumption 1 bounds the same
    polynomials on thousands of boxes (closing-speed bands, affine ``rho_v``).
    """
    if all(i + j <= 1 for i, j in p) and ipoly_is_exact(p):
        zero = Fraction(0)
        c00 = p[(0, 0)].lo if (0, 0) in p else zero
        c10 = p[(1, 0)].lo if (1, 0) in p else zero
        c01 = p[(0, 1)].lo if (0, 1) in p else zero

        def affine(box: Box) -> Interval:
            a, b = c10 * box.v[0], c10 * box.v[1]
            c, d = c01 * box.v1[0], c01 * box.v1[1]
            if a > b:
                a, b = b, a
            if c > d:
                c, d = d, c
            return Interval(c00 + a + c, c00 + b + d)

        return affine
    if ipoly_is_exact(p):
        return _exact_bounder(p)
    return lambda box: ipoly_bounds(p, box)


def _exact_bounder(p: IPoly):
    """:func:`ipoly_bounds` of a polynomial with rational (point) coefficients, in integers.

    The same two enclosures, term by term in closed form, so the same rationals: with the
    coefficients ``c_ij = n_ij / L`` and, per axis, the box ``[A/l, C/l]`` written over ``D =
    2 l``, the centred form shifts to ``(A + C)/D`` with half-width ``(C - A)/D`` and the corner
    form to ``2A/D`` with width ``2(C - A)/D``. Times ``L D_v^dv D_v1^dv1`` every shifted
    coefficient ``W_ab`` is an integer, and the enclosure of ``W_ab x^a y^b`` over
    ``|x| <= r_x, |y| <= r_y`` (centred) is ``W_ab`` at ``a = b = 0``, ``+-|W_ab| r_x^a r_y^b``
    when ``a`` or ``b`` is odd, else between ``0`` and ``W_ab r_x^a r_y^b``; over ``0 <= x <=
    w_x, 0 <= y <= w_y`` (corner) between ``0`` and ``W_ab w_x^a w_y^b`` (exact interval powers
    and products of these symmetric or non-negative intervals, as in :func:`_eval_interval`).
    Both forms share the denominator, so their intersection is an integer max/min.
    Exact arithmetic throughout: the result equals :func:`ipoly_bounds_reference` (tested).
    """
    raw = [(i, j, c.lo) for (i, j), c in p.items() if c.lo != 0]
    L = math.lcm(*(c.denominator for _, _, c in raw)) if raw else 1
    terms = [(i, j, c.numerator * (L // c.denominator)) for i, j, c in raw]
    dv = max((i for i, _, _ in terms), default=0)
    dw = max((j for _, j, _ in terms), default=0)
    # per term: its (a, b) targets with the binomial products C(i, a) C(j, b)
    plan = [(i, j, n, [(a, b, math.comb(i, a) * math.comb(j, b)) for a in range(i + 1) for b in range(j + 1)])
            for i, j, n in terms]

    def axis(lo, hi):
        ld, hd = lo.denominator, hi.denominator
        lcd = ld if ld == hd else math.lcm(ld, hd)
        return lo.numerator * (lcd // ld), hi.numerator * (lcd // hd), 2 * lcd

    def form(px, rx, Dx, py, ry, Dy, centred):
        pxp = [px ** k for k in range(dv + 1)]
        pyp = [py ** k for k in range(dw + 1)]
        Dxp = [Dx ** k for k in range(dv + 1)]
        Dyp = [Dy ** k for k in range(dw + 1)]
        W: dict = {}
        for i, j, n, targets in plan:
            base_x = [pxp[i - a] * Dxp[dv - i] for a in range(i + 1)]
            base_y = [pyp[j - b] * Dyp[dw - j] for b in range(j + 1)]
            for a, b, cb in targets:
                key = (a, b)
                W[key] = W.get(key, 0) + n * cb * base_x[a] * base_y[b]
        rxp = [rx ** k for k in range(dv + 1)]
        ryp = [ry ** k for k in range(dw + 1)]
        lo = hi = 0
        for (a, b), w in W.items():
            if not w:
                continue
            if a == 0 and b == 0:
                lo += w
                hi += w
                continue
            m = w * rxp[a] * ryp[b]
            if centred and (a & 1 or b & 1):
                m = abs(m)
                lo -= m
                hi += m
            elif m > 0:
                hi += m
            else:
                lo += m
        return lo, hi

    def bound(box: Box) -> Interval:
        A, C, Dx = axis(*box.v)
        B, E, Dy = axis(*box.v1)
        c_lo, c_hi = form(A + C, C - A, Dx, B + E, E - B, Dy, True)
        k_lo, k_hi = form(2 * A, 2 * (C - A), Dx, 2 * B, 2 * (E - B), Dy, False)
        den = L * Dx ** dv * Dy ** dw
        return Interval(Fraction(max(c_lo, k_lo), den), Fraction(min(c_hi, k_hi), den))

    return bound


def _imul_q(alo, ahi, blo, bhi):
    if alo == ahi and blo == bhi:
        x = alo * blo
        return x, x
    ps = (alo * blo, alo * bhi, ahi * blo, ahi * bhi)
    return min(ps), max(ps)


def _ipow_q(lo, hi, n, Q):
    # Interval.power on fmpq
    if n == 0:
        return Q(1), Q(1)
    a, b = lo ** n, hi ** n
    if n % 2 == 1 or lo >= 0:
        return a, b
    if hi <= 0:
        return b, a
    return Q(0), max(a, b)


def _shift_q(q, cx, cy, Q):
    out: dict = {}
    for i, j, lo, hi in q:
        for a in range(i + 1):
            ca = math.comb(i, a) * cx ** (i - a)
            for bb in range(j + 1):
                k = ca * math.comb(j, bb) * cy ** (j - bb)
                if k == 0:
                    continue
                tl, th = _imul_q(lo, hi, k, k)
                key = (a, bb)
                if key in out:
                    ol, oh = out[key]
                    out[key] = (ol + tl, oh + th)
                else:
                    out[key] = (tl, th)
    return out


def _eval_q(q: dict, xlo, xhi, ylo, yhi, Q):
    tlo, thi = Q(0), Q(0)
    for (i, j), (lo, hi) in q.items():
        a = _imul_q(lo, hi, *_ipow_q(xlo, xhi, i, Q))
        a = _imul_q(*a, *_ipow_q(ylo, yhi, j, Q))
        tlo, thi = tlo + a[0], thi + a[1]
    return tlo, thi


def ipoly_bounds_reference(p: IPoly, box: Box) -> Interval:
    """:func:`ipoly_bounds` in ``Fraction`` arithmetic (the pure-Python path)."""
    cx, cy = box.center()
    rx, ry = box.v[1] - cx, box.v1[1] - cy
    centred = _eval_interval(_shift(p, cx, cy), Interval(-rx, rx), Interval(-ry, ry))
    corner = _eval_interval(_shift(p, box.v[0], box.v1[0]),
                            Interval(Fraction(0), 2 * rx), Interval(Fraction(0), 2 * ry))
    return Interval(max(centred.lo, corner.lo), min(centred.hi, corner.hi))


def ipoly_shift_exact(p: IPoly, cx: Fraction, cy: Fraction, sx: int = 1, sy: int = 1) -> IPoly:
    """``p(cx + sx t, cy + sy s)`` as a polynomial in ``(t, s)`` (signs ``sx, sy = +-1``)."""
    q = _shift(p, cx, cy)
    out: IPoly = {}
    for (i, j), c in q.items():
        sign = Interval.point((sx ** i) * (sy ** j))
        out[(i, j)] = c * sign
    return out


def ipoly_text(p: IPoly, x: str = "v", y: str = "v1") -> str:
    """Readable text of an exact polynomial (for method descriptions)."""
    if not ipoly_is_exact(p):
        return "<polynomial with algebraic coefficients>"
    xs, ys = sympy.symbols(f"{x} {y}")
    e = sum((sympy.Rational(c.lo.numerator, c.lo.denominator) * xs ** i * ys ** j
             for (i, j), c in p.items()), sympy.Integer(0))
    return sympy.sstr(e)


def tighten_linear(v: tuple[Fraction, Fraction], v1: tuple[Fraction, Fraction],
                   linear) -> tuple[tuple[Fraction, Fraction], tuple[Fraction, Fraction]] | None:
    """Shrink the box ``v x v1`` with linear constraints ``c_v v + c_w v1 + k >= 0``.

    ``linear`` yields exact ``(c_v, c_w, k)``. Only one-variable constraints move a bound (a
    two-variable one is left to the caller's branch-and-bound); a constant ``k < 0`` makes the
    set empty. Returns the shrunk ``(v, v1)`` or ``None`` when the set is provably empty.
    """
    (vlo, vhi), (wlo, whi) = v, v1
    for c_v, c_w, k in linear:
        if c_v != 0 and c_w == 0:
            x = -k / c_v
            if c_v > 0:
                vlo = max(vlo, x)
            else:
                vhi = min(vhi, x)
        elif c_w != 0 and c_v == 0:
            x = -k / c_w
            if c_w > 0:
                wlo = max(wlo, x)
            else:
                whi = min(whi, x)
        elif c_v == 0 and c_w == 0 and k < 0:
            return None
    if vlo > vhi or wlo > whi:
        return None
    return (vlo, vhi), (wlo, whi)
