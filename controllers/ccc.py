"""Parameters of the safety-oriented connected cruise controller ``eq:safecontroller``.

The control laws themselves live in :mod:`controllers.ccc_law`.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass
from fractions import Fraction

from ._validate import cached_field_hash, check_nonnegative, check_positive, set_exact
from .errors import ConfigError

__all__ = ["CCCVariant", "CCCParams"]


class CCCVariant(enum.Enum):
    """Which CCC law (docs/models.md#the-ccc-law)."""

    TAPERED = "tapered"  #: eq:safecontroller with A(h), B(h) of eq:A(s,h1), eq:B(s,h1)
    PLAIN = "plain"  #: A = alpha, B = beta everywhere, V floored at 0
    MOLNAR = "molnar"  #: plain, V = min(kappa (h - h_st), vmax) not floored (arXiv 2309.00074)


@dataclass(frozen=True, kw_only=True)
class CCCParams:
    """CCC parameters in the paper's symbols.

    Attributes
    ----------
    variant : CCCVariant
        Law variant.
    h_st : Fraction
        Stopping distance of the range policy [m], ``[0, 1000]``.
    kappa : Fraction
        Range-policy gradient [1/s], ``(0, 100]``.
    v_max : Fraction
        Speed limit of the range/speed policy ``vbar`` [m/s], ``(0, 100]``.
    alpha : Fraction
        Gain on the range-policy speed error [1/s], ``[0, 100]``.
    beta : Fraction
        Gain on the relative-speed error [1/s], ``[0, 100]``.
    alpha_cc : Fraction
        Cruise gain beyond ``h_CC`` [1/s] (tapered only; also the PCC gain), ``[0, 100]``.
    delta : Fraction
        Taper length ``h_CC - h_go`` [m] (tapered only), ``(0, 10000]``.

    Values outside these documented plausible ranges are refused (ConfigError).
    """

    variant: CCCVariant = CCCVariant.TAPERED
    h_st: Fraction
    kappa: Fraction
    v_max: Fraction
    alpha: Fraction
    beta: Fraction
    alpha_cc: Fraction = Fraction(0)
    delta: Fraction = Fraction(20)

    def __post_init__(self) -> None:
        if not isinstance(self.variant, CCCVariant):
            try:
                set_exact(self, "variant", CCCVariant(self.variant))
            except ValueError:
                names = ", ".join(repr(x.value) for x in CCCVariant)
                raise ConfigError(f"variant = {self.variant!r}: must be one of {names}") from None
        set_exact(self, "h_st", check_nonnegative(self.h_st, "h_st", "stopping distance, m",
                                                  at_most=1000))
        set_exact(self, "kappa", check_positive(self.kappa, "kappa", "range-policy gradient, 1/s",
                                                at_most=100))
        set_exact(self, "v_max", check_positive(self.v_max, "v_max", "speed limit vbar, m/s",
                                                at_most=100))
        # gains: region axes, bisected towards 0 (no resolution floor)
        set_exact(self, "alpha", check_nonnegative(self.alpha, "alpha", "gain, 1/s", at_most=100,
                                                   resolution=False))
        set_exact(self, "beta", check_nonnegative(self.beta, "beta", "gain, 1/s", at_most=100,
                                                  resolution=False))
        set_exact(self, "alpha_cc", check_nonnegative(self.alpha_cc, "alpha_cc", "cruise gain, 1/s",
                                                      at_most=100, resolution=False))
        set_exact(self, "delta", check_positive(self.delta, "delta", "taper length h_CC - h_go, m",
                                                at_most=10000))

    # cached: numpy paths look parameters up in lru_caches on every call
    __hash__ = cached_field_hash

    @property
    def h_go(self) -> Fraction:
        """``h_st + v_max/kappa`` [m]: range policy saturates at ``v_max`` beyond it."""
        return self.h_st + self.v_max / self.kappa

    @property
    def h_cc(self) -> Fraction:
        """``h_go + delta`` [m]: beyond it the tapered CCC is a cruise controller."""
        return self.h_go + self.delta

    @property
    def h_law_constant(self) -> Fraction:
        """Headway [m] beyond which the law no longer depends on ``h`` (for the tail argument)."""
        return self.h_cc if self.variant is CCCVariant.TAPERED else self.h_go
