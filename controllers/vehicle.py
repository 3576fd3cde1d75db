"""The truck: physical parameters of ``eq:vehiclemodel`` (defaults: ``tab:truckparameters``)."""

from __future__ import annotations

from dataclasses import dataclass, fields
from fractions import Fraction

from ._validate import cached_field_hash, check_positive, check_nonnegative, set_exact

__all__ = ["VehicleParams"]


@dataclass(frozen=True, kw_only=True)
class VehicleParams:
    """Physical parameters of the truck (``tab:truckparameters``).

    Attributes
    ----------
    mass : Fraction
        ``m`` [kg], plausible range ``[100, 200000]`` (a car to a road train).
    effective_mass : Fraction
        ``m_eff = m + I/R^2`` [kg], ``>= mass``, at most ``250000``.
    tire_radius : Fraction
        ``R`` [m], ``[0.1, 2]``.
    rolling_resistance : Fraction
        ``gamma_r`` [-], ``[0, 0.1]``.
    air_drag : Fraction
        ``k_air`` [kg/m], ``[0, 100]``.
    gravity : Fraction
        ``g`` [m/s^2], ``[1, 30]``.

    Values outside these documented plausible ranges are refused with a
    :class:`~controllers.errors.ConfigError` (they are typing errors, and extreme values
    overflow the floating-point paths).
    """

    mass: Fraction = Fraction(9000)
    effective_mass: Fraction = Fraction(9157)
    tire_radius: Fraction = Fraction(1, 2)
    rolling_resistance: Fraction = Fraction(6, 1000)
    air_drag: Fraction = Fraction(384, 100)
    gravity: Fraction = Fraction(981, 100)

    def __post_init__(self) -> None:
        set_exact(self, "mass", check_positive(self.mass, "mass", "truck mass m, kg",
                                               at_least=100, at_most=200000))
        set_exact(self, "effective_mass",
                  check_positive(self.effective_mass, "effective_mass", "m_eff, kg",
                                 at_least=100, at_most=250000))
        set_exact(self, "tire_radius", check_positive(self.tire_radius, "tire_radius", "R, m",
                                                      at_least=Fraction(1, 10), at_most=2))
        set_exact(self, "rolling_resistance",
                  check_nonnegative(self.rolling_resistance, "rolling_resistance", "gamma_r, -",
                                    at_most=Fraction(1, 10)))
        set_exact(self, "air_drag", check_nonnegative(self.air_drag, "air_drag", "k_air, kg/m",
                                                      at_most=100))
        set_exact(self, "gravity", check_positive(self.gravity, "gravity", "g, m/s^2",
                                                  at_least=1, at_most=30))
        if self.effective_mass < self.mass:
            from .errors import ConfigError

            raise ConfigError(
                f"effective_mass = {float(self.effective_mass)}: must be >= mass = "
                f"{float(self.mass)} (m_eff = m + I/R^2 includes rotating inertia)"
            )

    # cached: numpy paths look parameters up in lru_caches on every call
    __hash__ = cached_field_hash

    def as_dict(self) -> dict[str, Fraction]:
        return {f.name: getattr(self, f.name) for f in fields(self)}
