"""RSS safe longitudinal distance (Shalev-Shwartz, Shammah & Shashua 2017), docs/rho-models.md#rss.

``rho = d0 + max(0, v r + a_acc r^2/2 + (v + r a_acc)^2/(2 b_min) - v1^2/(2 b_max))``:
during the response time ``r`` the truck may still accelerate at ``a_acc``, then brakes
at ``b_min`` at least, while the lead brakes at ``b_max`` at most.
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction
from typing import ClassVar

import numpy as np

from controllers.symbols import v as V, v1 as V1

from .base import AbstractRhoModel, ParamSpec, RhoBranch, _as_arrays, _rat, register_rho_model
from .ranges import check_plausible_parameters

__all__ = ["RSS"]


@register_rho_model
@dataclass(frozen=True, kw_only=True)
class RSS(AbstractRhoModel):
    """Responsibility-Sensitive Safety minimum distance [m] (two polynomial branches).

    Where the bracket is clipped (lead much faster) ``rho_v = 0``: Assumption 1 fails
    there.

    Parameters
    ----------
    d0 : Fraction
        Standstill gap [m], ``>= 0``.
    r : Fraction
        Response time [s], ``>= 0``.
    a_acc : Fraction
        Worst-case truck acceleration during the response time [m/s^2], ``>= 0``.
    b_min : Fraction
        Least braking deceleration of the truck [m/s^2], ``> 0``.
    b_max : Fraction
        Greatest braking deceleration of the lead vehicle [m/s^2], ``> 0``.
    """

    name: ClassVar[str] = "rss"
    parameters: ClassVar[tuple[ParamSpec, ...]] = (
        ParamSpec("d0", "m", "standstill gap", ">= 0"),
        ParamSpec("r", "s", "response time", ">= 0"),
        ParamSpec("a_acc", "m/s^2", "worst-case truck acceleration during the response time", ">= 0"),
        ParamSpec("b_min", "m/s^2", "least braking deceleration of the truck", "> 0"),
        ParamSpec("b_max", "m/s^2", "greatest braking deceleration of the lead vehicle", "> 0"),
    )
    source: ClassVar[str] = (
        "S. Shalev-Shwartz, S. Shammah and A. Shashua, 'On a formal model of safe and "
        "scalable self-driving cars' (RSS), arXiv 1708.06374, 2017"
    )
    formula: ClassVar[str] = (
        "d0 + max(0, v r + a_acc r^2/2 + (v + r a_acc)^2/(2 b_min) - v1^2/(2 b_max))"
    )

    d0: Fraction
    r: Fraction
    a_acc: Fraction
    b_min: Fraction
    b_max: Fraction

    def __post_init__(self) -> None:
        self._validate_parameters()
        check_plausible_parameters(self)  # documented ranges: rho_models/ranges.py

    def bracket(self):
        """The RSS distance before clipping, a sympy polynomial in ``v, v1`` [m]."""
        r, a_acc, b_min, b_max = (_rat(x) for x in (self.r, self.a_acc, self.b_min, self.b_max))
        return V * r + a_acc * r**2 / 2 + (V + r * a_acc) ** 2 / (2 * b_min) - V1**2 / (2 * b_max)

    def branches(self) -> list[RhoBranch]:
        d0 = _rat(self.d0)
        br = self.bracket()
        return [
            RhoBranch(
                expr=d0 + br,
                region=(br,),
                meaning="lead not much faster: RSS bracket >= 0, rho = d0 + bracket",
            ),
            RhoBranch(
                expr=d0,
                region=(-br,),
                meaning="lead much faster: bracket clipped at 0, rho = d0",
            ),
        ]

    # ---- numpy ------------------------------------------------------------------------
    def _bracket(self, v: np.ndarray, v1: np.ndarray) -> np.ndarray:
        r, a_acc, b_min, b_max = (float(x) for x in (self.r, self.a_acc, self.b_min, self.b_max))
        return v * r + a_acc * r**2 / 2 + (v + r * a_acc) ** 2 / (2 * b_min) - v1**2 / (2 * b_max)

    def __call__(self, v: np.ndarray, v1: np.ndarray) -> np.ndarray:
        v, v1 = _as_arrays(v, v1)
        return float(self.d0) + np.maximum(self._bracket(v, v1), 0.0)

    def rho_v(self, v: np.ndarray, v1: np.ndarray) -> np.ndarray:
        v, v1 = _as_arrays(v, v1)
        r, a_acc, b_min = float(self.r), float(self.a_acc), float(self.b_min)
        return np.where(self._bracket(v, v1) > 0, r + (v + r * a_acc) / b_min, 0.0)

    def rho_v1(self, v: np.ndarray, v1: np.ndarray) -> np.ndarray:
        v, v1 = _as_arrays(v, v1)
        return np.where(self._bracket(v, v1) > 0, -v1 / float(self.b_max), 0.0)
