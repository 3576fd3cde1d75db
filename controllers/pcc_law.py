"""The predictive cruise controller (PCC), the nominal controller ``eq:nominalcontroller``.

    u_PCC(s, v) = alpha_cc (v_PCC(s) - v)

a variable-speed cruise controller tracking the optimal speed profile ``v_PCC`` (from
``eq:PCCoptimization``), which is given at points ``s_i`` and interpolated linearly in
between (:class:`PiecewiseLinearProfile`).
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction

import numpy as np

from .errors import ConfigError
from .exact import to_fraction
from .range_policy import _arr

__all__ = ["pcc_command", "pcc_command_exact", "PiecewiseLinearProfile"]


def pcc_command(v_pcc: np.ndarray, v: np.ndarray, alpha_cc: object) -> np.ndarray:
    """Nominal PCC command ``alpha_cc (v_PCC - v)`` [m/s^2] (``eq:nominalcontroller``).

    Parameters
    ----------
    v_pcc : array_like
        Target speed ``v_PCC(s)`` at the truck's position [m/s] (e.g. ``profile(s)``).
    v : array_like
        Truck speed [m/s].
    alpha_cc : number
        Cruise gain [1/s] (``CCCParams.alpha_cc``), ``>= 0``.

    Returns
    -------
    numpy.ndarray
        float64, the broadcast shape of ``v_pcc`` and ``v``. Not saturated.
    """
    gain = float(to_fraction(alpha_cc, "alpha_cc"))
    return np.asarray(gain * (_arr(v_pcc) - _arr(v)), dtype=np.float64)


def pcc_command_exact(v_pcc: object, v: object, alpha_cc: object) -> Fraction:
    """Exact ``alpha_cc (v_PCC - v)`` [m/s^2] at rational ``v_pcc``, ``v`` [m/s], ``alpha_cc`` [1/s]."""
    return to_fraction(alpha_cc, "alpha_cc") * (to_fraction(v_pcc, "v_pcc") - to_fraction(v, "v"))


@dataclass(frozen=True, eq=False)
class PiecewiseLinearProfile:
    """A speed profile ``v_PCC(s)`` given at points and interpolated linearly.

    Outside ``[s[0], s[-1]]`` the profile is held at its end values (``numpy.interp``).

    Attributes
    ----------
    s : numpy.ndarray
        Distance along the road [m], 1-D, finite, strictly increasing (read-only copy).
    v : numpy.ndarray
        Target speed [m/s] at ``s``, finite and ``>= 0``, same length (read-only copy).
    """

    s: np.ndarray
    v: np.ndarray

    def __post_init__(self) -> None:
        try:
            s = np.array(self.s, dtype=np.float64)
            v = np.array(self.v, dtype=np.float64)
        except (TypeError, ValueError):
            raise ConfigError(
                "PiecewiseLinearProfile: s [m] and v [m/s] must be 1-D arrays of numbers"
            ) from None
        if s.ndim != 1 or v.ndim != 1 or s.size == 0 or s.shape != v.shape:
            raise ConfigError(
                f"PiecewiseLinearProfile: s has shape {s.shape}, v has shape {v.shape}: "
                "must be non-empty 1-D arrays of the same length"
            )
        if not (np.all(np.isfinite(s)) and np.all(np.isfinite(v))):
            raise ConfigError("PiecewiseLinearProfile: s and v must be finite (no nan/inf)")
        steps = np.diff(s)
        if np.any(steps <= 0):
            i = int(np.argmax(steps <= 0))
            raise ConfigError(
                f"PiecewiseLinearProfile: s[{i}] = {s[i]}, s[{i + 1}] = {s[i + 1]}: s must be "
                "strictly increasing (sort the profile and drop repeated points)"
            )
        if np.any(v < 0):
            i = int(np.argmax(v < 0))
            raise ConfigError(f"PiecewiseLinearProfile: v[{i}] = {v[i]}: speeds must be >= 0 m/s")
        s.setflags(write=False)
        v.setflags(write=False)
        object.__setattr__(self, "s", s)
        object.__setattr__(self, "v", v)

    @classmethod
    def constant(cls, v: float) -> "PiecewiseLinearProfile":
        """A constant target speed ``v`` [m/s] everywhere."""
        return cls(s=np.array([0.0]), v=np.array([float(to_fraction(v, "v"))]))

    def __call__(self, s: np.ndarray) -> np.ndarray:
        """``v_PCC(s)`` [m/s] at distances ``s`` [m] (linear interpolation, clamped at the ends)."""
        return np.asarray(np.interp(_arr(s), self.s, self.v), dtype=np.float64)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, PiecewiseLinearProfile):
            return NotImplemented
        return bool(np.array_equal(self.s, other.s) and np.array_equal(self.v, other.v))

    __hash__ = None  # type: ignore[assignment]  # arrays: not hashable
