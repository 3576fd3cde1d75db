"""Sampled-data ACC safe distance (Loos, Platzer & Nistor, FM 2011), docs/rho-models.md#sampled-braking.

``rho = d0 + v^2/(2b) - v1^2/(2B) + (A/b + 1)(A eps^2/2 + eps v)``: the truck may
accelerate at ``A`` for one sampling period ``eps`` before braking at ``b`` (at least),
while the lead brakes at ``B`` (at most).
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction
from typing import ClassVar

import numpy as np
import sympy

from controllers.symbols import v as V, v1 as V1

from .base import AbstractRhoModel, ParamSpec, RhoBranch, _as_arrays, _rat, register_rho_model
from .ranges import check_plausible_parameters

__all__ = ["SampledBraking"]


@register_rho_model
@dataclass(frozen=True, kw_only=True)
class SampledBraking(AbstractRhoModel):
    """Loos-Platzer-Nistor safe distance for sampled-data ACC [m] (one polynomial branch).

    ``rho_v = v/b + (A/b + 1) eps``: Assumption 1 holds for ``v > 0`` (or ``eps > 0``).

    Parameters
    ----------
    d0 : Fraction
        Standstill gap [m], ``>= 0``.
    b : Fraction
        Least braking deceleration of the truck [m/s^2], ``> 0``.
    B : Fraction
        Greatest braking deceleration of the lead vehicle [m/s^2], ``> 0``.
    A : Fraction
        Greatest truck acceleration during one sampling period [m/s^2], ``>= 0``.
    eps : Fraction
        Sampling period (control cycle) [s], ``>= 0``.
    """

    name: ClassVar[str] = "sampled-braking"
    parameters: ClassVar[tuple[ParamSpec, ...]] = (
        ParamSpec("d0", "m", "standstill gap", ">= 0"),
        ParamSpec("b", "m/s^2", "least braking deceleration of the truck", "> 0"),
        ParamSpec("B", "m/s^2", "greatest braking deceleration of the lead vehicle", "> 0"),
        ParamSpec("A", "m/s^2", "greatest truck acceleration during one sampling period", ">= 0"),
        ParamSpec("eps", "s", "sampling period (control cycle)", ">= 0"),
    )
    source: ClassVar[str] = (
        "S. M. Loos, A. Platzer and L. Nistor, 'Adaptive cruise control: hybrid, "
        "distributed, and now formally verified', FM 2011, LNCS 6664"
    )
    formula: ClassVar[str] = "d0 + v^2/(2b) - v1^2/(2B) + (A/b + 1)(A eps^2/2 + eps v)"

    d0: Fraction
    b: Fraction
    B: Fraction
    A: Fraction
    eps: Fraction

    def __post_init__(self) -> None:
        self._validate_parameters()
        check_plausible_parameters(self)  # documented ranges: rho_models/ranges.py

    def branches(self) -> list[RhoBranch]:
        d0, b, B, A, eps = (_rat(x) for x in (self.d0, self.b, self.B, self.A, self.eps))
        expr = d0 + V**2 / (2 * b) - V1**2 / (2 * B) + (A / b + 1) * (A * eps**2 / 2 + eps * V)
        return [
            RhoBranch(
                expr=sympy.expand(expr),
                region=(),
                meaning="everywhere: rho = d0 + v^2/(2b) - v1^2/(2B) + (A/b + 1)(A eps^2/2 + eps v)",
            )
        ]

    def _floats(self) -> tuple[float, float, float, float, float]:
        return tuple(float(x) for x in (self.d0, self.b, self.B, self.A, self.eps))  # type: ignore

    def __call__(self, v: np.ndarray, v1: np.ndarray) -> np.ndarray:
        v, v1 = _as_arrays(v, v1)
        d0, b, B, A, eps = self._floats()
        return d0 + v**2 / (2 * b) - v1**2 / (2 * B) + (A / b + 1) * (A * eps**2 / 2 + eps * v)

    def rho_v(self, v: np.ndarray, v1: np.ndarray) -> np.ndarray:
        v, v1 = _as_arrays(v, v1)
        d0, b, B, A, eps = self._floats()
        return v / b + (A / b + 1) * eps

    def rho_v1(self, v: np.ndarray, v1: np.ndarray) -> np.ndarray:
        v, v1 = _as_arrays(v, v1)
        return -v1 / float(self.B)
