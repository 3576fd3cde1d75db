"""Exact numbers: parameters stay rational from the decimal text of the input.

``Fraction("0.6")`` is 3/5; ``Fraction(0.6)`` is a 53-bit binary approximation. TOML
gives floats, whose ``repr`` is the shortest decimal text that round-trips, so
``to_fraction(0.6) == Fraction(3, 5)``.
"""

from __future__ import annotations

import math
from fractions import Fraction
from numbers import Rational

__all__ = ["to_fraction", "fraction_str", "parse_fraction", "is_number"]


def is_number(value: object) -> bool:
    """True for int/float/Fraction but not bool."""
    return isinstance(value, (int, float, Rational)) and not isinstance(value, bool)


def to_fraction(value: object, name: str = "value") -> Fraction:
    """Convert an int, a finite float (via its decimal text), a Fraction or a decimal/rational string.

    Raises
    ------
    ConfigError
        If ``value`` is not a finite number.
    """
    from .errors import ConfigError

    if isinstance(value, bool):
        raise ConfigError(f"{name} = {value!r}: must be a number, not a boolean")
    if isinstance(value, Fraction):
        return value
    if isinstance(value, int):
        return Fraction(value)
    if isinstance(value, Rational):
        return Fraction(int(value.numerator), int(value.denominator))
    if isinstance(value, float):
        if not math.isfinite(value):
            raise ConfigError(f"{name} = {value!r}: must be a finite number")
        return Fraction(repr(float(value)))  # float(): numpy 2 repr is "np.float64(...)"
    if isinstance(value, str):
        return parse_fraction(value, name)
    try:  # sympy Rational, numpy scalars
        import sympy

        if isinstance(value, sympy.Rational):
            return Fraction(int(value.p), int(value.q))
    except ImportError:  # pragma: no cover
        pass
    try:
        import numpy as np

        if isinstance(value, np.integer):
            return Fraction(int(value))
        if isinstance(value, np.floating):
            return to_fraction(float(value), name)
    except ImportError:  # pragma: no cover
        pass
    raise ConfigError(f"{name} = {value!r}: must be a number (got {type(value).__name__})")


def parse_fraction(text: str, name: str = "value") -> Fraction:
    """Parse ``"63/2"``, ``"-0.25"``, ``"1e-3"`` exactly."""
    from .errors import ConfigError

    shown = text if len(text) <= 40 else text[:37] + "..."
    try:
        out = Fraction(text.strip())
    except (ValueError, ZeroDivisionError):
        raise ConfigError(
            f"{name} = {shown!r}: must be an exact number such as '3/5' or '0.6'"
            + (" (at most 4300 digits)" if len(text) > 4300 else "")
        ) from None
    return out


def fraction_str(x: Fraction | int) -> str:
    """Exact text of a rational: ``"63/2"``, ``"-3"``."""
    x = Fraction(x)
    return str(x.numerator) if x.denominator == 1 else f"{x.numerator}/{x.denominator}"


def short_number_text(x: Fraction) -> str:
    """Short text of an exact number for messages: never thousands of digits
    (an integer below 10^15 exactly, else the float that equals it, else 6 significant digits)."""
    if x.denominator == 1 and abs(x.numerator) < 10**15:
        return str(x.numerator)
    try:
        f = float(x)
    except OverflowError:
        return ("-" if x < 0 else "") + "1e+308 or more"
    return repr(f) if Fraction(repr(f)) == x else f"{f:.6g}"
