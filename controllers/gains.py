"""Headway-dependent gains ``A(h)`` (``eq:A(s,h1)``) and ``B(h)`` (``eq:B(s,h1)``).

``tapered`` (the paper's law), with ``h_CC = h_go + delta``:

* ``A(h) = alpha`` for ``h <= h_CC`` and ``alpha_cc`` for ``h > h_CC``. This is a JUMP:
  at ``h = h_CC`` exactly the paper's convention is ``A = alpha``; a verifier has to check
  both values there (docs/models.md#gains, and :func:`controllers.ccc_law.ccc_law_pieces`).
* ``B(h) = beta`` for ``h <= h_go``, ``beta (h_CC - h)/delta`` for ``h_go < h < h_CC``,
  ``0`` for ``h >= h_CC`` (continuous).

``plain`` and ``molnar``: ``A = alpha`` and ``B = beta`` for every ``h``.
"""

from __future__ import annotations

from fractions import Fraction

import numpy as np

from .ccc import CCCParams, CCCVariant
from .exact import to_fraction
from .range_policy import _arr, _floats

__all__ = ["gain_A", "gain_B", "gain_A_exact", "gain_B_exact"]


def gain_A(h: np.ndarray, params: CCCParams) -> np.ndarray:
    """Gain ``A(h)`` [1/s] on the range-policy speed error (``eq:A(s,h1)``).

    Parameters
    ----------
    h : array_like
        Headway [m].
    params : CCCParams
        Controller parameters.

    Returns
    -------
    numpy.ndarray
        float64, shape of ``h``: ``alpha`` where ``h <= h_CC`` (``h_CC`` included),
        ``alpha_cc`` where ``h > h_CC`` (tapered); ``alpha`` everywhere otherwise.
    """
    p = _floats(params)
    h = _arr(h)
    if params.variant is not CCCVariant.TAPERED:
        return np.full(h.shape, p.alpha, dtype=np.float64)
    return np.asarray(np.where(h <= p.h_cc, p.alpha, p.alpha_cc), dtype=np.float64)


def gain_B(h: np.ndarray, params: CCCParams) -> np.ndarray:
    """Gain ``B(h)`` [1/s] on the relative-speed error (``eq:B(s,h1)``).

    Parameters
    ----------
    h : array_like
        Headway [m].
    params : CCCParams
        Controller parameters.

    Returns
    -------
    numpy.ndarray
        float64, shape of ``h``: tapered ``beta`` up to ``h_go``, linear taper
        ``beta (h_CC - h)/delta`` to 0 at ``h_CC``, 0 beyond; ``beta`` everywhere otherwise.
    """
    p = _floats(params)
    h = _arr(h)
    if params.variant is not CCCVariant.TAPERED:
        return np.full(h.shape, p.beta, dtype=np.float64)
    taper = p.beta * (p.h_cc - h) / p.delta
    out = np.minimum(np.maximum(taper, 0.0), p.beta)
    # The end points exactly (the float taper may round off beta or 0 there).
    out = np.where(h <= p.h_go, p.beta, out)
    return np.asarray(np.where(h >= p.h_cc, 0.0, out), dtype=np.float64)


def gain_A_exact(h: object, params: CCCParams) -> Fraction:
    """Exact ``A(h)`` [1/s] at a rational headway ``h`` [m]; ``A(h_CC) = alpha``."""
    h = to_fraction(h, "h")
    if params.variant is CCCVariant.TAPERED and h > params.h_cc:
        return params.alpha_cc
    return params.alpha


def gain_B_exact(h: object, params: CCCParams) -> Fraction:
    """Exact ``B(h)`` [1/s] at a rational headway ``h`` [m]."""
    h = to_fraction(h, "h")
    if params.variant is not CCCVariant.TAPERED or h <= params.h_go:
        return params.beta
    if h >= params.h_cc:
        return Fraction(0)
    return params.beta * (params.h_cc - h) / params.delta
