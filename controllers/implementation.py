"""The implementation of the controller: sampling, actuator lag, sensor error, V2X data age.

A certificate of the ideal loop (exact measurements, instant actuation, continuous time) says
nothing about a 10 Hz controller driving a powertrain with 0.5 s lag. :class:`Implementation`
names the six numbers the robust CBF condition of docs/implementation.md is derived from;
with all of them zero (:attr:`Implementation.ideal`) that condition is exactly the ideal one.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from fractions import Fraction

from ._validate import cached_field_hash, check_nonnegative, set_exact

__all__ = ["Implementation", "IMPLEMENTATION_KEYS"]

#: TOML keys of ``[implementation]`` in file order, with (meaning, unit, largest plausible value).
IMPLEMENTATION_KEYS: dict[str, tuple[str, str, int]] = {
    "dt_c": ("controller sample period (zero-order hold)", "s", 10),
    "tau_a": ("first-order actuator lag time constant", "s", 10),
    "e_h": ("bound on the distance measurement error |h_measured - h|", "m", 100),
    "e_v": ("bound on the own-speed measurement error |v_measured - v|", "m/s", 10),
    "e_v1": ("bound on the lead-speed measurement error |v1_measured - v1|", "m/s", 10),
    "sigma_v2x": ("largest age of the V2X data the controller uses", "s", 10),
    "lag_window": ("lag window s0 of the robust condition (optional; default: chosen)", "s", 60),
}


@dataclass(frozen=True, kw_only=True)
class Implementation:
    """How the certified controller is implemented (TOML ``[implementation]``).

    Attributes
    ----------
    dt_c : Fraction
        Controller period [s], ``[0, 10]``: the command is computed every ``dt_c`` and held
        (zero-order hold). ``0`` = continuous time.
    tau_a : Fraction
        First-order actuator lag ``tau_a`` [s], ``[0, 10]``: ``a' = (c - a)/tau_a`` with ``c``
        the held command. ``0`` = the command is the acceleration.
    e_h : Fraction
        Bound on the distance measurement error [m], ``[0, 100]``.
    e_v : Fraction
        Bound on the own-speed measurement error [m/s], ``[0, 10]``.
    e_v1 : Fraction
        Bound on the lead-speed measurement error [m/s], ``[0, 10]``.
    sigma_v2x : Fraction
        Largest age of the V2X data (position, speed of the lead) the command uses [s],
        ``[0, 10]``.
    lag_window : Fraction or None
        The window ``s0`` [s], ``(0, 60]``, of the lag bound (docs/implementation.md, step 2);
        ``None`` = chosen by the tool. Only meaningful with ``tau_a > 0``.

    Values outside these documented plausible ranges are refused (ConfigError).
    """

    dt_c: Fraction = Fraction(0)
    tau_a: Fraction = Fraction(0)
    e_h: Fraction = Fraction(0)
    e_v: Fraction = Fraction(0)
    e_v1: Fraction = Fraction(0)
    sigma_v2x: Fraction = Fraction(0)
    lag_window: Fraction | None = None

    def __post_init__(self) -> None:
        for name, (meaning, unit, most) in IMPLEMENTATION_KEYS.items():
            value = getattr(self, name)
            if name == "lag_window" and value is None:
                continue
            x = check_nonnegative(value, name, f"{meaning}, {unit}", at_most=most)
            if name == "lag_window" and x == 0:
                from .errors import ConfigError

                raise ConfigError(f"lag_window = 0: must be > 0 ({meaning}, {unit}); leave it out "
                                  "to let the tool choose")
            set_exact(self, name, x)
        if self.lag_window is not None and self.tau_a == 0:
            from .errors import ConfigError

            raise ConfigError(f"lag_window = {self.lag_window}: only meaningful with tau_a > 0 "
                              "(the lag window of the actuator-lag bound); remove it or set tau_a")

    __hash__ = cached_field_hash

    @property
    def is_ideal(self) -> bool:
        """True when every perturbation is zero (the robust condition is the ideal one)."""
        return all(getattr(self, f.name) in (0, None) for f in fields(self))

    def as_mapping(self) -> dict[str, Fraction]:
        """The TOML table (``lag_window`` only when set), exact values."""
        out = {f.name: getattr(self, f.name) for f in fields(self)}
        if out["lag_window"] is None:
            del out["lag_window"]
        return out

    def with_(self, **changes: object) -> "Implementation":
        """A copy with some fields replaced (re-validated)."""
        data = {f.name: getattr(self, f.name) for f in fields(self)}
        data.update(changes)
        return Implementation(**data)  # type: ignore[arg-type]


#: The ideal implementation (exact measurements, instant actuation, continuous time).
Implementation.ideal = Implementation()  # type: ignore[attr-defined]
