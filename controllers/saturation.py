"""Input saturation ``eq:adeslimits``: ``-u_low <= u <= min(u_up, P/(m_eff v))``.

``sat(u)`` clips the commanded acceleration to this interval. Conventions (docs/models.md#input-limits,
docs/verification.md#the-face-v-0):

* at ``v <= 0`` the power term is absent: the upper bound is ``u_up``;
* a limit that is ``None`` (TOML ``inf``) is no bound;
* the *effective* input at ``v == 0`` is ``max(sat(u), 0)``: a stopped truck does not
  reverse (:func:`effective_input`).

``sat`` is monotone non-decreasing in ``u``, which is why the safety filter may take the
minimum before or after saturating (``eq:safetyfilter``).
"""

from __future__ import annotations

import functools
from fractions import Fraction
from typing import TYPE_CHECKING

from .exact import to_fraction
from .limits import InputLimits
from .range_policy import _arr

if TYPE_CHECKING:  # numpy is imported where it is used: `cbfcert --help` does not load it
    import numpy as np

__all__ = [
    "lower_limit",
    "upper_limit",
    "saturate",
    "effective_input",
    "upper_limit_exact",
    "saturate_exact",
    "effective_input_exact",
]


@functools.lru_cache(maxsize=64)
def _float_limits(limits: InputLimits) -> tuple[float, float, float | None]:
    import numpy as np  # lazily: `cbfcert --help` must not pay for numpy
    u_low = np.inf if limits.u_low is None else float(limits.u_low)
    u_up = np.inf if limits.u_up is None else float(limits.u_up)
    ppm = None if limits.power_per_mass is None else float(limits.power_per_mass)
    return u_low, u_up, ppm


def lower_limit(limits: InputLimits) -> float:
    """Lower bound ``-u_low`` [m/s^2] (``-inf`` without a braking limit)."""
    return -_float_limits(limits)[0]


def upper_limit(v: np.ndarray, limits: InputLimits) -> np.ndarray:
    """Upper bound ``min(u_up, P/(m_eff v))`` [m/s^2] at truck speed ``v`` [m/s].

    Parameters
    ----------
    v : array_like
        Truck speed [m/s]. Where ``v <= 0`` the power term is absent.
    limits : InputLimits
        Actuator limits; ``None`` entries are no bound (``+inf``).

    Returns
    -------
    numpy.ndarray
        float64, shape of ``v``; ``+inf`` where nothing bounds the acceleration.
    """
    import numpy as np  # lazily: `cbfcert --help` must not pay for numpy
    _, u_up, ppm = _float_limits(limits)
    v = _arr(v)
    up = np.full(v.shape, u_up, dtype=np.float64)
    if ppm is None:
        return up
    pos = v > 0
    with np.errstate(over="ignore"):  # P/(m_eff v) -> inf as v -> 0+: no bound, as at v = 0
        power = np.divide(ppm, v, out=np.full(v.shape, np.inf), where=pos)
    return np.asarray(np.minimum(up, power), dtype=np.float64)


def saturate(u: np.ndarray, v: np.ndarray, limits: InputLimits) -> np.ndarray:
    """``sat(u)``: clip ``u`` [m/s^2] to ``[-u_low, min(u_up, P/(m_eff v))]`` (``eq:adeslimits``).

    Parameters
    ----------
    u : array_like
        Commanded acceleration [m/s^2].
    v : array_like
        Truck speed [m/s] (for the power term).
    limits : InputLimits
        Actuator limits.

    Returns
    -------
    numpy.ndarray
        float64, the broadcast shape of ``u`` and ``v``.
    """
    import numpy as np  # lazily: `cbfcert --help` must not pay for numpy
    u, v = np.broadcast_arrays(_arr(u), _arr(v))
    lo = lower_limit(limits)
    up = upper_limit(v, limits)
    return np.asarray(np.minimum(np.maximum(u, lo), up), dtype=np.float64)


def effective_input(u: np.ndarray, v: np.ndarray, limits: InputLimits) -> np.ndarray:
    """The acceleration the truck really gets [m/s^2]: ``sat(u)``, and ``max(sat(u), 0)`` at ``v == 0``.

    A stopped truck does not reverse (docs/verification.md#the-face-v-0), so braking at standstill has no
    effect on ``vdot``.

    Parameters
    ----------
    u : array_like
        Commanded acceleration [m/s^2].
    v : array_like
        Truck speed [m/s].
    limits : InputLimits
        Actuator limits.

    Returns
    -------
    numpy.ndarray
        float64, the broadcast shape of ``u`` and ``v``.
    """
    import numpy as np  # lazily: `cbfcert --help` must not pay for numpy
    u, v = np.broadcast_arrays(_arr(u), _arr(v))
    s = saturate(u, v, limits)
    return np.asarray(np.where(v == 0, np.maximum(s, 0.0), s), dtype=np.float64)


def upper_limit_exact(v: object, limits: InputLimits) -> Fraction | None:
    """Exact upper bound [m/s^2] at rational ``v`` [m/s]; ``None`` when unbounded."""
    v = to_fraction(v, "v")
    bounds = [] if limits.u_up is None else [limits.u_up]
    ppm = limits.power_per_mass
    if ppm is not None and v > 0:
        bounds.append(ppm / v)
    return min(bounds) if bounds else None


def saturate_exact(u: object, v: object, limits: InputLimits) -> Fraction:
    """Exact ``sat(u)`` [m/s^2] at rational ``u`` [m/s^2] and ``v`` [m/s]."""
    u = to_fraction(u, "u")
    if limits.u_low is not None:
        u = max(u, -limits.u_low)
    up = upper_limit_exact(v, limits)
    if up is not None:
        u = min(u, up)
    return u


def effective_input_exact(u: object, v: object, limits: InputLimits) -> Fraction:
    """Exact effective input [m/s^2]: ``sat(u)``, and ``max(sat(u), 0)`` at ``v == 0``."""
    s = saturate_exact(u, v, limits)
    return max(s, Fraction(0)) if to_fraction(v, "v") == 0 else s
