"""Rigorous rational enclosures of expressions in ``v, v1`` (with ``sqrt``), and exact signs.

A critical distance may contain ``sqrt``; at a rational point its value is then an algebraic
number, not a rational. This module decides such values exactly in the only way a small
trusted checker should: closed rational intervals that provably contain the value (interval
arithmetic, with ``sqrt`` bounded from integer square roots), refined until the sign is
decided. No float is used anywhere; an interval that still contains 0 after the finest
refinement means "undecided", never a sign.

Used by the exact analysis of rho on the domain (:mod:`verify.rho_domain`), the confirmation
of counterexamples where rho is irrational, the rigorous bounds of non-polynomial rho, and by
``verify-certificate`` (part of the trusted base, ``docs/trusted-base.md``).
"""

from __future__ import annotations

import math
from fractions import Fraction
from typing import Mapping

import sympy

from controllers.symbols import v as V_SYM, v1 as V1_SYM

from ._interval import Interval

__all__ = ["Undefined", "NowhereDefined", "enclose", "exact_value", "decide_sign", "DIGITS"]

#: decimal digits of the sqrt bounds, tried in this order until a sign is decided
DIGITS = (12, 30, 80, 200)


class Undefined(ArithmeticError):
    """The expression is not defined on the whole interval (``sqrt`` of a negative, ``1/0``)."""


class NowhereDefined(Undefined):
    """A ``sqrt`` argument is negative on the whole range: the expression is defined nowhere there."""


def _sqrt_interval(x: Interval, digits: int, *, defined_only: bool = False) -> Interval:
    if x.hi < 0:
        raise NowhereDefined(f"sqrt of an interval below 0 ([{x.lo}, {x.hi}])")
    if x.lo < 0:
        if not defined_only:
            raise Undefined(f"sqrt of an interval reaching below 0 ([{x.lo}, {x.hi}])")
        # where the expression is defined the argument is >= 0, so it lies in [0, hi] there
        x = Interval(Fraction(0), x.hi)
    return Interval(_sqrt_bound(x.lo, digits, up=False), _sqrt_bound(x.hi, digits, up=True))


def _sqrt_bound(q: Fraction, digits: int, *, up: bool) -> Fraction:
    """A rational ``r`` with ``r <= sqrt(q)`` (``up``: ``r >= sqrt(q)``), within ``10^-digits``."""
    if q == 0:
        return Fraction(0)
    n, d = q.numerator, q.denominator
    r = math.isqrt(n * d)  # sqrt(q) = sqrt(n d) / d
    if r * r == n * d:
        return Fraction(r, d)
    scale = 10 ** digits
    s = math.isqrt(n * d * scale * scale)  # s <= sqrt(n d) * scale < s + 1
    return Fraction(s + 1 if up else s, d * scale)


def _mul(a: Interval, b: Interval) -> Interval:
    return a * b


def _pow_int(a: Interval, n: int) -> Interval:
    if n >= 0:
        return a.power(n)
    if a.lo <= 0 <= a.hi:
        raise Undefined("division by an interval containing 0")
    inv = Interval(1 / a.hi, 1 / a.lo) if a.lo > 0 else Interval(1 / a.hi, 1 / a.lo)
    return inv.power(-n)


def enclose(expr: sympy.Basic, env: Mapping[sympy.Symbol, Interval], digits: int = DIGITS[0], *,
            defined_only: bool = False) -> Interval:
    """A closed rational interval containing ``expr`` for every value of the variables in ``env``.

    Parameters
    ----------
    expr : sympy.Expr
        Built from rationals, the symbols of ``env``, ``+``, ``*``, integer powers, ``sqrt``
        (power 1/2 and -1/2), ``Min``, ``Max`` and ``Abs``.
    env : mapping of Symbol to Interval
        Ranges of the variables (a point is an interval of width 0).
    digits : int
        Decimal digits of the ``sqrt`` bounds.
    defined_only : bool
        ``True``: the interval contains ``expr`` at every value of ``env`` where ``expr`` is
        defined (a ``sqrt`` argument whose range reaches below 0 is cut to its part ``>= 0``),
        which is what a bound of a branch on the points where it applies needs.

    Raises
    ------
    Undefined
        ``sqrt`` of a range reaching below 0 (unless ``defined_only``), or division by a range
        containing 0.
    NowhereDefined
        (an :class:`Undefined`) a ``sqrt`` argument is negative on its whole range: no value of
        ``env`` makes ``expr`` defined.
    TypeError
        A construct outside the list above (the caller decides; never silently a number).
    """
    memo: dict[sympy.Basic, Interval] = {}

    def rec(e: sympy.Basic) -> Interval:
        hit = memo.get(e)
        if hit is not None:
            return hit
        if e.is_Rational:
            out = Interval.point(Fraction(int(e.p), int(e.q)))
        elif e.is_Symbol:
            if e not in env:
                raise TypeError(f"no range given for {e}")
            out = env[e]
        elif isinstance(e, sympy.Add):
            out = Interval.point(0)
            for a in e.args:
                out = out + rec(a)
        elif isinstance(e, sympy.Mul):
            out = Interval.point(1)
            for a in e.args:
                out = _mul(out, rec(a))
        elif isinstance(e, sympy.Pow):
            base = rec(e.base)
            ex = e.exp
            if ex.is_Integer:
                out = _pow_int(base, int(ex))
            elif ex.is_Rational and ex.q == 2:
                root = _sqrt_interval(base, digits, defined_only=defined_only)
                out = _pow_int(root, int(ex.p))
            else:
                raise TypeError(f"exponent {ex} is not an integer or a half-integer")
        elif isinstance(e, (sympy.Min, sympy.Max)):
            vals = [rec(a) for a in e.args]
            if isinstance(e, sympy.Min):
                out = Interval(min(x.lo for x in vals), min(x.hi for x in vals))
            else:
                out = Interval(max(x.lo for x in vals), max(x.hi for x in vals))
        elif isinstance(e, sympy.Abs):
            a = rec(e.args[0])
            if a.lo >= 0:
                out = a
            elif a.hi <= 0:
                out = Interval(-a.hi, -a.lo)
            else:
                out = Interval(Fraction(0), max(-a.lo, a.hi))
        else:
            raise TypeError(f"cannot enclose {type(e).__name__} ({sympy.sstr(e)[:60]})")
        memo[e] = out
        return out

    return rec(expr)


def _point_env(v: Fraction, v1: Fraction) -> dict[sympy.Symbol, Interval]:
    return {V_SYM: Interval.point(Fraction(v)), V1_SYM: Interval.point(Fraction(v1))}


def exact_value(expr: sympy.Basic, v: Fraction, v1: Fraction) -> Fraction | None:
    """The value of ``expr`` at a rational point if it is rational there, else ``None``.

    Exact: a point enclosure of width 0 (all ``sqrt`` arguments perfect squares) is the value.

    Raises
    ------
    Undefined
        The expression is not defined at the point.
    """
    for digits in DIGITS[:1]:
        box = enclose(expr, _point_env(v, v1), digits)
        if box.lo == box.hi:
            return box.lo
    return None


def decide_sign(expr: sympy.Basic, v: Fraction, v1: Fraction,
                extra: Mapping[sympy.Symbol, Fraction] | None = None) -> tuple[int | None, Interval]:
    """The exact sign (-1, 0, 1) of ``expr`` at a rational point, with the enclosure that decides it.

    ``0`` is returned only when the enclosure is the single point 0 (an exactly rational zero).
    An algebraic zero (``sqrt(2)*sqrt(2) - 2`` written so that sympy keeps it) is undecided:
    ``(None, enclosure)``. Never a guess.

    Raises
    ------
    Undefined
        The expression is not defined at the point.
    """
    env = _point_env(v, v1)
    for sym, val in (extra or {}).items():
        env[sym] = Interval.point(Fraction(val))
    box = Interval.point(0)
    for digits in DIGITS:
        box = enclose(expr, env, digits)
        if box.lo > 0:
            return 1, box
        if box.hi < 0:
            return -1, box
        if box.lo == box.hi == 0:
            return 0, box
    return None, box
