"""Constant time headway: ``rho = d0 + T v`` (docs/rho-models.md#time-headway)."""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction
from typing import ClassVar

import numpy as np

from controllers.symbols import v as V

from .base import AbstractRhoModel, ParamSpec, RhoBranch, _as_arrays, _rat, register_rho_model
from .ranges import check_plausible_parameters

__all__ = ["TimeHeadway"]


@register_rho_model
@dataclass(frozen=True, kw_only=True)
class TimeHeadway(AbstractRhoModel):
    """Constant time headway ``rho(v, v1) = d0 + T v`` [m].

    Satisfies Assumption 1 (``ass:rho``): ``rho_v = T > 0`` everywhere.

    Parameters
    ----------
    d0 : Fraction
        Standstill gap [m], ``>= 0``.
    T : Fraction
        Time headway [s], ``> 0``.
    """

    name: ClassVar[str] = "time-headway"
    parameters: ClassVar[tuple[ParamSpec, ...]] = (
        ParamSpec("d0", "m", "standstill gap", ">= 0"),
        ParamSpec("T", "s", "time headway", "> 0"),
    )
    source: ClassVar[str] = (
        "constant time headway (Ayres, Li, Schleuning & Young, 'Preferred time-headway "
        "of highway drivers', IEEE ITSC 2001)"
    )
    formula: ClassVar[str] = "d0 + T v"

    d0: Fraction
    T: Fraction

    def __post_init__(self) -> None:
        self._validate_parameters()
        check_plausible_parameters(self)  # documented ranges: rho_models/ranges.py

    def branches(self) -> list[RhoBranch]:
        return [
            RhoBranch(
                expr=_rat(self.d0) + _rat(self.T) * V,
                region=(),
                meaning="everywhere: rho = d0 + T v",
            )
        ]

    def __call__(self, v: np.ndarray, v1: np.ndarray) -> np.ndarray:
        v, v1 = _as_arrays(v, v1)
        return float(self.d0) + float(self.T) * v

    def rho_v(self, v: np.ndarray, v1: np.ndarray) -> np.ndarray:
        v, v1 = _as_arrays(v, v1)
        return np.full(v.shape, float(self.T))

    def rho_v1(self, v: np.ndarray, v1: np.ndarray) -> np.ndarray:
        v, v1 = _as_arrays(v, v1)
        return np.zeros(v.shape)
