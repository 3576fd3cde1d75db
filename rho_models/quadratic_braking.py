"""Smooth braking distance: ``rho = d0 + tau v + v^2/(2 a_e) - v1^2/(2 a_l)`` (docs/rho-models.md#quadratic-braking)."""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction
from typing import ClassVar

import numpy as np

from controllers.symbols import v as V, v1 as V1

from .base import AbstractRhoModel, ParamSpec, RhoBranch, _as_arrays, _rat, register_rho_model
from .ranges import check_plausible_parameters

__all__ = ["QuadraticBraking"]


@register_rho_model
@dataclass(frozen=True, kw_only=True)
class QuadraticBraking(AbstractRhoModel):
    """Smooth quadratic braking distance (one polynomial branch; may be negative).

    ``rho(v, v1) = d0 + tau v + v^2/(2 a_e) - v1^2/(2 a_l)`` [m]: the He-Orosz distance
    without the clipping, as used for a smooth CBF in Alan et al. 2022. ``rho_v =
    tau + v/a_e > 0`` for ``v > 0`` (or ``tau > 0``), so Assumption 1 holds on ``v > 0``.

    Parameters
    ----------
    d0 : Fraction
        Standstill gap [m], ``>= 0``.
    tau : Fraction
        Reaction time headway [s], ``>= 0``.
    a_e : Fraction
        Truck (ego) braking deceleration [m/s^2], ``> 0``.
    a_l : Fraction
        Lead-vehicle braking deceleration [m/s^2], ``> 0``.
    """

    name: ClassVar[str] = "quadratic-braking"
    parameters: ClassVar[tuple[ParamSpec, ...]] = (
        ParamSpec("d0", "m", "standstill gap", ">= 0"),
        ParamSpec("tau", "s", "reaction time headway", ">= 0"),
        ParamSpec("a_e", "m/s^2", "truck (ego) braking deceleration", "> 0"),
        ParamSpec("a_l", "m/s^2", "lead-vehicle braking deceleration", "> 0"),
    )
    source: ClassVar[str] = (
        "smooth variant of He & Orosz 2018 (Alan, Taylor, He, Ames & Orosz, 'Control "
        "barrier functions and input-to-state safety with application to automated "
        "vehicles', IEEE Trans. Control Systems Technology, 2023)"
    )
    formula: ClassVar[str] = "d0 + tau v + v^2/(2 a_e) - v1^2/(2 a_l)"

    d0: Fraction
    tau: Fraction
    a_e: Fraction
    a_l: Fraction

    def __post_init__(self) -> None:
        self._validate_parameters()
        check_plausible_parameters(self)  # documented ranges: rho_models/ranges.py

    def branches(self) -> list[RhoBranch]:
        d0, tau, a_e, a_l = (_rat(x) for x in (self.d0, self.tau, self.a_e, self.a_l))
        expr = d0 + tau * V + V**2 / (2 * a_e) - V1**2 / (2 * a_l)
        return [
            RhoBranch(
                expr=expr,
                region=(),
                meaning="everywhere: rho = d0 + tau v + v^2/(2 a_e) - v1^2/(2 a_l)",
            )
        ]

    def __call__(self, v: np.ndarray, v1: np.ndarray) -> np.ndarray:
        v, v1 = _as_arrays(v, v1)
        d0, tau, a_e, a_l = (float(x) for x in (self.d0, self.tau, self.a_e, self.a_l))
        return d0 + tau * v + v**2 / (2 * a_e) - v1**2 / (2 * a_l)

    def rho_v(self, v: np.ndarray, v1: np.ndarray) -> np.ndarray:
        v, v1 = _as_arrays(v, v1)
        return float(self.tau) + v / float(self.a_e)

    def rho_v1(self, v: np.ndarray, v1: np.ndarray) -> np.ndarray:
        v, v1 = _as_arrays(v, v1)
        return -v1 / float(self.a_l)
