"""Range policy ``V(h)`` (``eq:rangepolicy``) and speed policy ``W(v1)`` (``eq:speedpolicy``).

Two evaluations that must agree (the tests check they do):

* numpy (float64, vectorised, broadcasting) for simulation and sampling;
* exact (:class:`~fractions.Fraction`) for the proof path.

Conventions (docs/models.md#range-policy):

* ``tapered`` and ``plain``: ``V = 0`` for ``h <= h_st``, ``kappa (h - h_st)`` for
  ``h_st < h < h_go``, ``v_max`` for ``h >= h_go``; ``V`` is continuous, so the boundary
  points belong to both neighbouring formulas.
* ``molnar``: ``V = min(kappa (h - h_st), v_max)``, *not* floored at 0 (negative below
  ``h_st``), as in Molnar, Orosz & Ames, CDC 2023 (arXiv 2309.00074).
* ``W(v1) = min(v1, v_max)`` for every variant.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from fractions import Fraction
from typing import TYPE_CHECKING

from .ccc import CCCParams, CCCVariant
from .exact import to_fraction

if TYPE_CHECKING:  # numpy is imported where it is used: `cbfcert --help` does not load it
    import numpy as np

__all__ = ["range_policy", "speed_policy", "range_policy_exact", "speed_policy_exact"]


@dataclass(frozen=True)
class _FloatParams:
    """float64 copies of the parameters (numpy path only; never used on a proof path)."""

    h_st: float
    kappa: float
    v_max: float
    alpha: float
    beta: float
    alpha_cc: float
    delta: float
    h_go: float
    h_cc: float


@functools.lru_cache(maxsize=64)
def _floats(params: CCCParams) -> _FloatParams:
    # h_go and h_cc are rounded from their exact values (not recomputed in floats), so a
    # float h that equals float(h_CC) takes the same side of the A-jump as the exact law.
    return _FloatParams(
        h_st=float(params.h_st),
        kappa=float(params.kappa),
        v_max=float(params.v_max),
        alpha=float(params.alpha),
        beta=float(params.beta),
        alpha_cc=float(params.alpha_cc),
        delta=float(params.delta),
        h_go=float(params.h_go),
        h_cc=float(params.h_cc),
    )


def _arr(x: object) -> np.ndarray:
    import numpy as np  # lazily: `cbfcert --help` must not pay for numpy
    return np.asarray(x, dtype=np.float64)


def range_policy(h: np.ndarray, params: CCCParams) -> np.ndarray:
    """Range policy ``V(h)`` [m/s] (``eq:rangepolicy``).

    Parameters
    ----------
    h : array_like
        Headway [m].
    params : CCCParams
        Controller parameters (``h_st`` [m], ``kappa`` [1/s], ``v_max`` [m/s], ``variant``).

    Returns
    -------
    numpy.ndarray
        ``V(h)`` [m/s], float64, same shape as ``h``. ``tapered``/``plain``: clipped to
        ``[0, v_max]``; ``molnar``: ``min(kappa (h - h_st), v_max)`` (no floor).
    """
    import numpy as np  # lazily: `cbfcert --help` must not pay for numpy
    p = _floats(params)
    h = _arr(h)
    lin = p.kappa * (h - p.h_st)
    if params.variant is CCCVariant.MOLNAR:
        out = np.minimum(lin, p.v_max)
    else:
        out = np.minimum(np.maximum(lin, 0.0), p.v_max)
    # At h >= h_go the policy is v_max exactly (kappa (h_go - h_st) may round below it).
    return np.asarray(np.where(h >= p.h_go, p.v_max, out), dtype=np.float64)


def speed_policy(v1: np.ndarray, params: CCCParams) -> np.ndarray:
    """Speed policy ``W(v1) = min(v1, v_max)`` [m/s] (``eq:speedpolicy``).

    Parameters
    ----------
    v1 : array_like
        Preceding-vehicle speed [m/s].
    params : CCCParams
        Controller parameters (``v_max`` [m/s]).

    Returns
    -------
    numpy.ndarray
        ``W(v1)`` [m/s], float64.
    """
    import numpy as np  # lazily: `cbfcert --help` must not pay for numpy
    return np.asarray(np.minimum(_arr(v1), _floats(params).v_max), dtype=np.float64)


def range_policy_exact(h: object, params: CCCParams) -> Fraction:
    """Exact ``V(h)`` [m/s] at a rational headway ``h`` [m] (same conventions as :func:`range_policy`)."""
    h = to_fraction(h, "h")
    lin = params.kappa * (h - params.h_st)
    if params.variant is CCCVariant.MOLNAR:
        return min(lin, params.v_max)
    return min(max(lin, Fraction(0)), params.v_max)


def speed_policy_exact(v1: object, params: CCCParams) -> Fraction:
    """Exact ``W(v1) = min(v1, v_max)`` [m/s] at a rational lead speed ``v1`` [m/s]."""
    return min(to_fraction(v1, "v1"), params.v_max)
