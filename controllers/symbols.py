"""The paper's state symbols, shared by every symbolic form in the toolkit.

``h`` headway [m], ``v`` truck speed [m/s], ``v1`` preceding-vehicle speed [m/s],
``a1`` preceding-vehicle acceleration [m/s^2], ``b = h - rho(v, v1)`` the CBF value [m],
``u`` commanded acceleration [m/s^2].
"""

import sympy

__all__ = ["h", "v", "v1", "a1", "b", "u", "as_expr", "rational"]

h, v, v1, a1, b, u = sympy.symbols("h v v1 a1 b u", real=True)


def as_expr(x: object) -> sympy.Basic:
    """A sympy object from a sympy object or an exact number; text is refused.

    Use instead of ``sympy.sympify`` wherever a value could come from a file: sympify
    evaluates strings, and formulas from files go through the whitelist parser only.
    """
    from fractions import Fraction

    if isinstance(x, sympy.Basic):
        return x
    if isinstance(x, bool):
        raise TypeError("a boolean is not an expression")
    if isinstance(x, int):
        return sympy.Integer(x)
    if isinstance(x, Fraction):
        return sympy.Rational(x.numerator, x.denominator)
    raise TypeError(f"{type(x).__name__} is not a sympy expression or an exact number")


def rational(x: object) -> sympy.Rational:
    """Exact sympy Rational of an int, Fraction or decimal text (never through a float)."""
    from fractions import Fraction

    q = Fraction(x)
    return sympy.Rational(q.numerator, q.denominator)
