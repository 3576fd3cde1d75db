"""The verification domain ``D`` (docs/verification.md#the-domain-d): ranges of ``v``, ``v1``, ``a1``.

TOML section ``[domain]``::

    v = [0.0, 32.0]        # truck speed range [m/s]
    v1 = [0.0, 32.0]       # preceding-vehicle speed range [m/s]
    a1 = [-3.0, 2.0]       # preceding-vehicle acceleration range [m/s^2]
    closing_max = 5.0      # optional bound on |v - v1| [m/s]; inf (or absent) = none
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction

from controllers._validate import set_exact
from controllers.errors import ConfigError
from controllers.exact import is_number, to_fraction

__all__ = ["Domain"]

Range = tuple[Fraction, Fraction]


def _show(value: object) -> str:
    """The value as the user wrote it (TOML-like), for messages."""
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_show(x) for x in value) + "]"
    if isinstance(value, Fraction):
        from controllers.exact import fraction_str

        return fraction_str(value)
    if isinstance(value, str):
        return f'"{value}"'
    return repr(value) if isinstance(value, float) else str(value)


def _range(value: object, name: str, meaning: str, bound: int, low: int) -> Range:
    if not isinstance(value, (list, tuple)) or len(value) != 2:
        raise ConfigError(
            f"{name} = {_show(value)}: must be a range [lo, hi] of two numbers ({meaning})"
        )
    lo_raw, hi_raw = value
    for x in (lo_raw, hi_raw):
        if not is_number(x) or (isinstance(x, float) and not math.isfinite(x)):
            raise ConfigError(
                f"{name} = {_show(value)}: both ends must be finite numbers ({meaning})"
            )
    lo, hi = to_fraction(lo_raw, name), to_fraction(hi_raw, name)
    for x in (lo, hi):
        if x != 0 and abs(x) < Fraction(1, 10**9):
            raise ConfigError(
                f"{name} = {_show(value)}: an end is nonzero but smaller than 1e-09 in magnitude "
                f"({meaning}); write 0 or a plausible value"
            )
    if not (low <= lo and hi <= bound) and not lo < 0 <= low:  # a negative speed: own message
        raise ConfigError(
            f"{name} = {_show(value)}: outside the plausible range [{low}, {bound}] ({meaning}); "
            "values outside it are typing errors (a unit, a missing decimal point)"
        )
    if not lo < hi:
        raise ConfigError(
            f"{name} = {_show(value)}: empty range, must have lo < hi ({meaning}); "
            "write the smaller end first"
        )
    return lo, hi


@dataclass(frozen=True, kw_only=True)
class Domain:
    """Ranges of the states and the disturbance over which properties are verified.

    Attributes
    ----------
    v : tuple of Fraction
        ``(v_min, v_max)`` truck speed range [m/s], ``0 <= v_min < v_max <= 100``.
    v1 : tuple of Fraction
        ``(v1_min, v1_max)`` preceding-vehicle speed range [m/s], ``0 <= v1_min < v1_max <= 100``.
    a1 : tuple of Fraction
        ``(a1_min, a1_max)`` preceding-vehicle acceleration range [m/s^2],
        ``-50 <= a1_min <= 0 <= a1_max <= 50`` (a lead that may keep its speed).
    closing_max : Fraction or None
        Optional bound on ``|v - v1|`` [m/s], ``(0, 200]``; ``None`` (TOML ``inf``) = no bound.

    The upper and lower ends are the documented plausible ranges (100 m/s = 360 km/h,
    50 m/s^2 = 5 g); values outside them are refused (ConfigError).
    """

    v: Range
    v1: Range
    a1: Range
    closing_max: Fraction | None = None

    def __post_init__(self) -> None:
        v = _range(self.v, "v", "truck speed range, m/s", 100, 0)
        if v[0] < 0:
            raise ConfigError(
                f"v = {_show(self.v)}: lower end must be >= 0 (truck speed, m/s; "
                "the truck does not reverse)"
            )
        v1 = _range(self.v1, "v1", "preceding-vehicle speed range, m/s", 100, 0)
        if v1[0] < 0:
            raise ConfigError(
                f"v1 = {_show(self.v1)}: lower end must be >= 0 (preceding-vehicle speed, m/s)"
            )
        a1 = _range(self.a1, "a1", "preceding-vehicle acceleration range, m/s^2", 50, -50)
        if not a1[0] <= 0 <= a1[1]:
            raise ConfigError(
                f"a1 = {_show(self.a1)}: must contain 0, i.e. a1_min <= 0 <= a1_max "
                "(preceding-vehicle acceleration range, m/s^2; a lead keeping its speed is "
                "always admissible)"
            )
        cm = self.closing_max
        if cm is not None and not (isinstance(cm, float) and cm == math.inf):
            if not is_number(cm):
                raise ConfigError(
                    f"closing_max = {_show(cm)}: must be a number or inf "
                    "(bound on |v - v1|, m/s)"
                )
            cmf = to_fraction(cm, "closing_max")
            if cmf <= 0:
                raise ConfigError(
                    f"closing_max = {_show(cm)}: must be > 0 (bound on |v - v1|, m/s); "
                    "use inf for no bound"
                )
            if cmf > 200:
                raise ConfigError(
                    f"closing_max = {_show(cm)}: outside the plausible range (0, 200] (bound on "
                    "|v - v1|, m/s); use inf for no bound"
                )
        else:
            cmf = None
        if cmf is not None:
            # D = box ∩ {|v - v1| <= closing_max} must have interior points: v - v1 ranges over
            # [v_lo - v1_hi, v_hi - v1_lo], which must overlap (-closing_max, closing_max)
            lo_d, hi_d = v[0] - v1[1], v[1] - v1[0]
            if not (lo_d < cmf and hi_d > -cmf):
                gap = lo_d if lo_d >= cmf else -hi_d
                raise ConfigError(
                    f"domain is empty: v = {_show(self.v)} and v1 = {_show(self.v1)} are at least "
                    f"{_show(gap)} m/s apart, but closing_max = {_show(cm)} bounds |v - v1| (these "
                    "bounds exclude each other; widen a range or raise closing_max)")
        set_exact(self, "v", v)
        set_exact(self, "v1", v1)
        set_exact(self, "a1", a1)
        set_exact(self, "closing_max", cmf)

    def contains(self, v: object, v1: object) -> bool:
        """Exactly: is the speed pair ``(v, v1)`` [m/s] in the domain (ranges and closing bound)?"""
        v, v1 = to_fraction(v, "v"), to_fraction(v1, "v1")
        if not (self.v[0] <= v <= self.v[1] and self.v1[0] <= v1 <= self.v1[1]):
            return False
        return self.closing_max is None or abs(v - v1) <= self.closing_max
