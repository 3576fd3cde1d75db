"""He & Orosz braking critical distance ``rho = d0 + b_hat(v, v1)``.

Documented in docs/rho-models.md#the-braking-distance-of-he-and-orosz.

``b_hat(v, v1)`` is the least initial headway ``h0`` such that ``h(t) >= tau v(t)`` for
all ``t >= 0`` when the truck brakes at ``a_e`` and the lead vehicle at ``a_l``, both
until standstill. With ``w = max(v - a_e tau, 0)``:

* ``a_e <= a_l``: ``tau v`` when ``v1 >= sqrt(a_l/a_e) w``, else
  ``tau v + w^2/(2 a_e) - v1^2/(2 a_l)``;
* ``a_e > a_l``: ``tau v`` when ``v1 >= w``; ``tau v + (w - v1)^2/(2 (a_e - a_l))`` when
  ``(a_l/a_e) w < v1 < w``; ``tau v + w^2/(2 a_e) - v1^2/(2 a_l)`` when ``v1 <= (a_l/a_e) w``.

The exact branches have polynomial regions: the split at ``v = a_e tau`` removes the
``max`` in ``w``, and ``v1 >= sqrt(a_l/a_e) w`` is written ``a_e v1^2 - a_l w^2 >= 0``
(equivalent because ``v1 >= 0`` and ``w >= 0`` there).
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction
from typing import ClassVar

import numpy as np

from controllers.symbols import v as V, v1 as V1

from .base import AbstractRhoModel, ParamSpec, RhoBranch, _as_arrays, _rat, register_rho_model
from .ranges import check_plausible_parameters

__all__ = ["Braking"]


@register_rho_model
@dataclass(frozen=True, kw_only=True)
class Braking(AbstractRhoModel):
    """He & Orosz (ITSC 2018) braking critical distance ``rho = d0 + b_hat(v, v1)`` [m].

    ``rho_v >= tau``, so Assumption 1 (``ass:rho``) holds when ``tau > 0``; with
    ``tau = 0`` (allowed) ``rho_v = 0`` wherever the lead is fast enough, and it fails.

    Parameters
    ----------
    d0 : Fraction
        Standstill gap [m], ``>= 0``.
    tau : Fraction
        Time headway kept while braking (reaction margin) [s], ``>= 0``.
    a_e : Fraction
        Truck (ego) braking deceleration [m/s^2], ``> 0``.
    a_l : Fraction
        Lead-vehicle braking deceleration [m/s^2], ``> 0``.
    """

    name: ClassVar[str] = "braking"
    parameters: ClassVar[tuple[ParamSpec, ...]] = (
        ParamSpec("d0", "m", "standstill gap", ">= 0"),
        ParamSpec("tau", "s", "time headway kept while braking (reaction margin)", ">= 0"),
        ParamSpec("a_e", "m/s^2", "truck (ego) braking deceleration", "> 0"),
        ParamSpec("a_l", "m/s^2", "lead-vehicle braking deceleration", "> 0"),
    )
    source: ClassVar[str] = (
        "C. R. He and G. Orosz, 'Safety guaranteed connected cruise control', IEEE ITSC 2018"
    )
    formula: ClassVar[str] = (
        "d0 + b_hat(v, v1), w = max(v - a_e tau, 0); a_e <= a_l: tau v + max(0, w^2/(2 a_e) "
        "- v1^2/(2 a_l)); a_e > a_l: tau v if v1 >= w, tau v + (w - v1)^2/(2(a_e - a_l)) if "
        "(a_l/a_e) w < v1 < w, tau v + w^2/(2 a_e) - v1^2/(2 a_l) if v1 <= (a_l/a_e) w"
    )

    d0: Fraction
    tau: Fraction
    a_e: Fraction
    a_l: Fraction

    def __post_init__(self) -> None:
        self._validate_parameters()
        check_plausible_parameters(self)  # documented ranges: rho_models/ranges.py

    # ---- exact form -------------------------------------------------------------------
    def branches(self) -> list[RhoBranch]:
        d0, tau, a_e, a_l = (_rat(x) for x in (self.d0, self.tau, self.a_e, self.a_l))
        lin = d0 + tau * V
        w = V - a_e * tau  # w on the branches where v >= a_e tau
        moving = V - a_e * tau  # region: v >= a_e tau, i.e. w = v - a_e tau >= 0
        full = lin + w**2 / (2 * a_e) - V1**2 / (2 * a_l)
        out: list[RhoBranch] = []
        if tau > 0:
            out.append(RhoBranch(
                expr=lin,
                region=(a_e * tau - V,),
                meaning="truck slow (v <= a_e tau, w = 0): braking ends within the "
                        "reaction margin, rho = d0 + tau v",
            ))
        if self.a_e <= self.a_l:
            # v1 >= c w with c = sqrt(a_l/a_e): linear when c is rational (e.g. a_e = a_l), else the
            # equivalent a_e v1^2 - a_l w^2 >= 0 (v1, w >= 0). The linear form matters to the
            # provers: with a_e = u_low the CBF margin vanishes along this boundary, and a
            # boundary that is a product of two lines is no numerical dead end only when linear.
            c = _rational_sqrt(self.a_l / self.a_e)
            fast = (V1 - _rat(c) * w) if c is not None else a_e * V1**2 - a_l * w**2
            out.append(RhoBranch(
                expr=lin,
                region=(moving, fast),
                meaning="lead fast enough (v1 >= sqrt(a_l/a_e) w): the truck never "
                        "closes in beyond the margin, rho = d0 + tau v",
            ))
            out.append(RhoBranch(
                expr=full,
                region=(moving, -fast),
                meaning="lead slow (v1 <= sqrt(a_l/a_e) w): closest approach after "
                        "both stop, rho = d0 + tau v + w^2/(2 a_e) - v1^2/(2 a_l)",
            ))
        else:
            out.append(RhoBranch(
                expr=lin,
                region=(moving, V1 - w),
                meaning="lead at least as fast as w = v - a_e tau: the gap only "
                        "opens, rho = d0 + tau v",
            ))
            out.append(RhoBranch(
                expr=lin + (w - V1) ** 2 / (2 * (a_e - a_l)),
                region=(moving, w - V1, a_e * V1 - a_l * w),
                meaning="truck faster than lead, lead still moving at the closest "
                        "approach: rho = d0 + tau v + (w - v1)^2/(2 (a_e - a_l))",
            ))
            out.append(RhoBranch(
                expr=full,
                region=(moving, a_l * w - a_e * V1),
                meaning="truck much faster than lead (v1 <= (a_l/a_e) w): lead stops "
                        "before the closest approach, rho = d0 + tau v + w^2/(2 a_e) "
                        "- v1^2/(2 a_l)",
            ))
        return out

    # ---- numpy ------------------------------------------------------------------------
    def _floats(self) -> tuple[float, float, float, float]:
        return float(self.d0), float(self.tau), float(self.a_e), float(self.a_l)

    def _cases(self, v: np.ndarray, v1: np.ndarray):
        """``w`` and masks of the branches other than ``rho = d0 + tau v``."""
        d0, tau, a_e, a_l = self._floats()
        w = np.maximum(v - a_e * tau, 0.0)
        if self.a_e <= self.a_l:
            full = (w > 0) & (a_l * w**2 > a_e * v1**2)
            mid = np.zeros(v.shape, dtype=bool)
        else:
            full = (w > 0) & (a_e * v1 <= a_l * w)
            mid = (v1 < w) & ~full
        return w, mid, full

    def __call__(self, v: np.ndarray, v1: np.ndarray) -> np.ndarray:
        v, v1 = _as_arrays(v, v1)
        return self._rho(v, v1, *self._cases(v, v1))

    def rho_v(self, v: np.ndarray, v1: np.ndarray) -> np.ndarray:
        v, v1 = _as_arrays(v, v1)
        return self._rho_v(v, v1, *self._cases(v, v1))

    def rho_v1(self, v: np.ndarray, v1: np.ndarray) -> np.ndarray:
        v, v1 = _as_arrays(v, v1)
        return self._rho_v1(v, v1, *self._cases(v, v1))

    def rho_and_partials(self, v: np.ndarray, v1: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        # the branch masks once for all three (same formulas, so the same floats)
        v, v1 = _as_arrays(v, v1)
        cases = self._cases(v, v1)
        return self._rho(v, v1, *cases), self._rho_v(v, v1, *cases), self._rho_v1(v, v1, *cases)

    def _rho(self, v, v1, w, mid, full):
        d0, tau, a_e, a_l = self._floats()
        extra = np.zeros(v.shape)
        if self.a_e > self.a_l:
            extra = np.where(mid, (w - v1) ** 2 / (2 * (a_e - a_l)), extra)
        extra = np.where(full, w**2 / (2 * a_e) - v1**2 / (2 * a_l), extra)
        return d0 + tau * v + extra

    def _rho_v(self, v, v1, w, mid, full):
        d0, tau, a_e, a_l = self._floats()
        out = np.full(v.shape, tau)
        if self.a_e > self.a_l:
            out = np.where(mid, tau + (w - v1) / (a_e - a_l), out)
        return np.where(full, tau + w / a_e, out)

    def _rho_v1(self, v, v1, w, mid, full):
        d0, tau, a_e, a_l = self._floats()
        out = np.zeros(v.shape)
        if self.a_e > self.a_l:
            out = np.where(mid, -(w - v1) / (a_e - a_l), out)
        return np.where(full, -v1 / a_l, out)


def _rational_sqrt(x: Fraction) -> Fraction | None:
    """``sqrt(x)`` if it is rational, else ``None``."""
    from math import isqrt

    x = Fraction(x)
    n, d = isqrt(x.numerator), isqrt(x.denominator)
    return Fraction(n, d) if n * n == x.numerator and d * d == x.denominator else None
