"""Input limits ``eq:adeslimits``: ``-u_low <= u <= min(u_up, P/(m_eff v))``."""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction

from ._validate import cached_field_hash, check_limit, check_positive, set_exact

__all__ = ["InputLimits"]


@dataclass(frozen=True, kw_only=True)
class InputLimits:
    """Actuator limits of the truck.

    Attributes
    ----------
    u_low : Fraction or None
        Maximum deceleration [m/s^2] (positive number), ``[0.01, 20]``; ``None`` = no limit
        (TOML ``inf``). TOML key ``max_decel``.
    u_up : Fraction or None
        Maximum acceleration [m/s^2], ``[0.01, 20]``; ``None`` = no limit. TOML key ``max_accel``.
    max_power : Fraction or None
        Powertrain power ``P`` [W], ``[100, 10^7]``; ``None`` = no limit. TOML key ``max_power``.
    effective_mass : Fraction
        ``m_eff`` [kg], ``[100, 250000]``, for the power term ``P/(m_eff v)``.

    Values outside these documented plausible ranges are refused (ConfigError).
    """

    u_low: Fraction | None = Fraction(4)
    u_up: Fraction | None = Fraction(2)
    max_power: Fraction | None = Fraction(93000)
    effective_mass: Fraction = Fraction(9157)

    def __post_init__(self) -> None:
        set_exact(self, "u_low", check_limit(self.u_low, "max_decel", "u_low, m/s^2",
                                             at_least=Fraction(1, 100), at_most=20))
        set_exact(self, "u_up", check_limit(self.u_up, "max_accel", "u_up, m/s^2",
                                            at_least=Fraction(1, 100), at_most=20))
        set_exact(self, "max_power", check_limit(self.max_power, "max_power", "P, W",
                                                 at_least=100, at_most=10**7))
        set_exact(self, "effective_mass",
                  check_positive(self.effective_mass, "effective_mass", "m_eff, kg",
                                 at_least=100, at_most=250000))

    # cached: numpy paths look parameters up in lru_caches on every call
    __hash__ = cached_field_hash

    @property
    def power_per_mass(self) -> Fraction | None:
        """``P/m_eff`` [W/kg = m^2/s^3], or ``None`` without a power limit."""
        return None if self.max_power is None else self.max_power / self.effective_mass

    @property
    def v_power(self) -> Fraction | None:
        """Speed [m/s] above which the power limit is tighter than ``u_up``: ``P/(m_eff u_up)``.

        ``None`` when there is no power limit; ``0`` when there is a power limit but no ``u_up``
        (the power term binds at every ``v > 0``).
        """
        if self.max_power is None:
            return None
        if self.u_up is None:
            return Fraction(0)
        return self.max_power / (self.effective_mass * self.u_up)
