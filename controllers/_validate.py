"""Small argument checks used by ``__post_init__`` of the parameter dataclasses.

Each returns the value as an exact :class:`~fractions.Fraction` (or ``None`` for an absent
limit) so dataclasses can normalise their fields with ``object.__setattr__``.
"""

from __future__ import annotations

from dataclasses import fields
from fractions import Fraction

from .errors import ConfigError
from .exact import to_fraction

__all__ = ["check_positive", "check_nonnegative", "check_limit", "set_exact", "cached_field_hash"]


def _num(value: object, name: str) -> Fraction:
    return to_fraction(value, name)


def check_positive(value: object, name: str, meaning: str = "") -> Fraction:
    x = _num(value, name)
    if x <= 0:
        raise ConfigError(f"{name} = {value}: must be > 0" + (f" ({meaning})" if meaning else ""))
    return x


def check_nonnegative(value: object, name: str, meaning: str = "") -> Fraction:
    x = _num(value, name)
    if x < 0:
        raise ConfigError(f"{name} = {value}: must be >= 0" + (f" ({meaning})" if meaning else ""))
    return x


def check_limit(value: object, name: str, meaning: str = "") -> Fraction | None:
    """A positive limit, or ``None``/``inf`` for "no limit"."""
    if value is None:
        return None
    if isinstance(value, float) and value == float("inf"):
        return None
    return check_positive(value, name, meaning + ("; use inf for no limit" if meaning else "use inf for no limit"))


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
