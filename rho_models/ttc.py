"""Time-to-collision critical distance ``rho = d0 + T max(0, v - v1)`` (docs/rho-models.md#ttc)."""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction
from typing import ClassVar

import numpy as np

from controllers.symbols import v as V, v1 as V1

from .base import AbstractRhoModel, ParamSpec, RhoBranch, _as_arrays, _rat, register_rho_model
from .ranges import check_plausible_parameters

__all__ = ["TTC"]


@register_rho_model
@dataclass(frozen=True, kw_only=True)
class TTC(AbstractRhoModel):
    """Minimum time to collision ``T``: ``rho = d0 + T max(0, v - v1)`` [m] (two branches).

    Violates Assumption 1 where ``v < v1`` (``rho_v = 0`` there): the verifier reports it.

    Parameters
    ----------
    d0 : Fraction
        Standstill gap [m], ``>= 0``.
    T : Fraction
        Minimum time to collision [s], ``> 0``.
    """

    name: ClassVar[str] = "ttc"
    parameters: ClassVar[tuple[ParamSpec, ...]] = (
        ParamSpec("d0", "m", "standstill gap", ">= 0"),
        ParamSpec("T", "s", "minimum time to collision", "> 0"),
    )
    source: ClassVar[str] = (
        "time to collision (e.g. Li et al. 2020, cited in the paper as Li__TTC:20)"
    )
    formula: ClassVar[str] = "d0 + T max(0, v - v1)"

    d0: Fraction
    T: Fraction

    def __post_init__(self) -> None:
        self._validate_parameters()
        check_plausible_parameters(self)  # documented ranges: rho_models/ranges.py

    def branches(self) -> list[RhoBranch]:
        d0, T = _rat(self.d0), _rat(self.T)
        return [
            RhoBranch(
                expr=d0 + T * (V - V1),
                region=(V - V1,),
                meaning="truck faster than lead (closing): rho = d0 + T (v - v1)",
            ),
            RhoBranch(
                expr=d0,
                region=(V1 - V,),
                meaning="lead at least as fast as the truck (opening): rho = d0",
            ),
        ]

    def __call__(self, v: np.ndarray, v1: np.ndarray) -> np.ndarray:
        v, v1 = _as_arrays(v, v1)
        return float(self.d0) + float(self.T) * np.maximum(v - v1, 0.0)

    def rho_v(self, v: np.ndarray, v1: np.ndarray) -> np.ndarray:
        v, v1 = _as_arrays(v, v1)
        return np.where(v > v1, float(self.T), 0.0)

    def rho_v1(self, v: np.ndarray, v1: np.ndarray) -> np.ndarray:
        v, v1 = _as_arrays(v, v1)
        return np.where(v > v1, -float(self.T), 0.0)
