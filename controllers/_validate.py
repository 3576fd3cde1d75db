"""Small argument checks used by ``__post_init__`` of the parameter dataclasses.

Each returns the value as an exact :class:`~fractions.Fraction` (or ``None`` for an absent
limit) so dataclasses can normalise their fields with ``object.__setattr__``.
"""

from __future__ import annotations

from dataclasses import fields
from fractions import Fraction

from .errors import ConfigError
from .exact import short_number_text, to_fraction

__all__ = ["check_positive", "check_nonnegative", "check_limit", "check_resolution", "set_exact",
           "cached_field_hash", "RESOLUTION"]


def _num(value: object, name: str) -> Fraction:
    return to_fraction(value, name)


#: Smallest nonzero magnitude of any parameter: ``1e-308`` is no measurement, and its
#: reciprocal overflows the floating-point paths.
RESOLUTION = Fraction(1, 10**9)


def check_resolution(x: Fraction, value: object, name: str, meaning: str = "") -> Fraction:
    """Refuse ``0 < |x| < 1e-9`` (write 0 for zero)."""
    if x != 0 and abs(x) < RESOLUTION:
        raise ConfigError(
            f"{name} = {_value_text(value)}: nonzero but smaller than 1e-09 in magnitude"
            + (f" ({meaning})" if meaning else "") + "; no parameter is that fine: write 0 or a "
            "plausible value")
    return x


def _plausible(x: Fraction, value: object, name: str, meaning: str, low: str,
               at_least: object, at_most: object, resolution: bool = True) -> Fraction:
    """Refuse ``x`` outside the documented plausible range ``[at_least, at_most]``
    (and, with ``resolution``, a nonzero ``|x| < 1e-9``, see :data:`RESOLUTION`)."""
    if resolution:
        check_resolution(x, value, name, meaning)
    lo = None if at_least is None else Fraction(at_least)
    hi = None if at_most is None else Fraction(at_most)
    if (lo is not None and x < lo) or (hi is not None and x > hi):
        lo_text = low if lo is None else f"[{_num_text(lo)}"
        hi_text = "inf)" if hi is None else f"{_num_text(hi)}]"
        raise ConfigError(
            f"{name} = {_value_text(value)}: outside the plausible range {lo_text}, {hi_text}"
            + (f" ({meaning})" if meaning else "")
            + "; values outside it are typing errors (a unit, a missing decimal point)"
        )
    return x


def _num_text(x: Fraction) -> str:
    """Short text of a bound or value for messages (never thousands of digits)."""
    return short_number_text(x)


def _value_text(value: object) -> str:
    if isinstance(value, Fraction):
        return _num_text(value)
    if isinstance(value, int) and not isinstance(value, bool):
        return _num_text(Fraction(value))
    return repr(value) if isinstance(value, float) else str(value)


def check_positive(value: object, name: str, meaning: str = "", *, at_least: object = None,
                   at_most: object = None, resolution: bool = True) -> Fraction:
    """``value > 0`` exactly, and within ``[at_least, at_most]`` when given.

    ``resolution=False`` exempts a value from :func:`check_resolution` (the gains, whose
    region search bisects towards 0 and never divides by them)."""
    x = _num(value, name)
    if x <= 0:
        raise ConfigError(f"{name} = {_value_text(value)}: must be > 0" + (f" ({meaning})" if meaning else ""))
    return _plausible(x, value, name, meaning, "(0", at_least, at_most, resolution)


def check_nonnegative(value: object, name: str, meaning: str = "", *, at_most: object = None,
                      resolution: bool = True) -> Fraction:
    """``value >= 0`` exactly, and ``<= at_most`` when given (see :func:`check_positive`)."""
    x = _num(value, name)
    if x < 0:
        raise ConfigError(f"{name} = {_value_text(value)}: must be >= 0" + (f" ({meaning})" if meaning else ""))
    return _plausible(x, value, name, meaning, "[0", None, at_most, resolution)


def check_limit(value: object, name: str, meaning: str = "", *, at_least: object = None,
                at_most: object = None) -> Fraction | None:
    """A positive limit in ``[at_least, at_most]``, or ``None``/``inf`` for "no limit"."""
    if value is None:
        return None
    if isinstance(value, float) and value == float("inf"):
        return None
    return check_positive(value, name, meaning + ("; use inf for no limit" if meaning else "use inf for no limit"),
                          at_least=at_least, at_most=at_most)


def set_exact(obj: object, name: str, value: object) -> None:
    """Assign on a frozen dataclass (inside ``__post_init__``)."""
    object.__setattr__(obj, name, value)


def cached_field_hash(obj: object) -> int:
    """``__hash__`` for frozen parameter dataclasses: the fields' hash, computed once.

    Hashing a tuple of Fractions on every lookup of the numpy paths' ``lru_cache``s
    dominated small simulation batches.
    """
    cached = obj.__dict__.get("_hash")
    if cached is None:
        cached = hash(tuple(getattr(obj, f.name) for f in fields(obj)))
        object.__setattr__(obj, "_hash", cached)
    return cached
