"""The safety filter ``eq:safetyfilter``: ``u = sat(min(u_ACC, u_CCC, u_PCC))``.

PCC (the nominal, energy-optimal controller) is used as long as it asks for no more than
both safety-oriented controllers; otherwise the smaller of ACC (radar) and CCC (V2X)
takes over. ``sat`` (``eq:adeslimits``) is monotone, so ``sat(min(.)) = min(sat(.))``:
saturating before or after the minimum gives the same input.

Which controller is active is reported as an ``int8`` code per sample:

====  =========================  ==========================
code  :class:`ActiveController`  meaning
====  =========================  ==========================
0     ``ActiveController.ACC``   radar-fed safety controller
1     ``ActiveController.CCC``   V2X-fed safety controller
2     ``ActiveController.PCC``   nominal (predictive) controller
====  =========================  ==========================

Ties go to the safety controller, in the order ACC, CCC, PCC (the lowest code among the
minimisers). A controller that is absent (``None``, e.g. no radar target) counts as
``+inf``; where every present input is ``+inf`` the code is that of the first present one.
"""

from __future__ import annotations

import enum
from fractions import Fraction
from typing import TYPE_CHECKING

from .errors import ConfigError
from .exact import to_fraction
from .limits import InputLimits
from .range_policy import _arr
from .saturation import saturate, saturate_exact

if TYPE_CHECKING:  # numpy is imported where it is used: `cbfcert --help` does not load it
    import numpy as np

__all__ = ["ActiveController", "safety_filter", "safety_filter_exact"]


class ActiveController(enum.Enum):
    """Which controller the safety filter passes on (``eq:safetyfilter``)."""

    ACC = "ACC"  #: code 0, radar-fed safety-oriented controller
    CCC = "CCC"  #: code 1, connectivity-fed safety-oriented controller
    PCC = "PCC"  #: code 2, nominal predictive cruise controller

    @property
    def code(self) -> int:
        """The ``int8`` code used in :func:`safety_filter` output (0 ACC, 1 CCC, 2 PCC)."""
        return _ORDER.index(self)

    @classmethod
    def from_code(cls, code: int) -> "ActiveController":
        """Inverse of :attr:`code`."""
        try:
            return _ORDER[int(code)]
        except IndexError:
            raise ConfigError(f"active-controller code = {code}: must be 0 (ACC), 1 (CCC) or 2 (PCC)") from None


_ORDER: tuple[ActiveController, ...] = (ActiveController.ACC, ActiveController.CCC, ActiveController.PCC)


def safety_filter(
    u_acc: np.ndarray | None,
    u_ccc: np.ndarray | None,
    u_pcc: np.ndarray | None,
    v: np.ndarray,
    limits: InputLimits,
) -> tuple[np.ndarray, np.ndarray]:
    """Apply the min safety filter and saturate (``eq:safetyfilter``, ``eq:adeslimits``).

    Parameters
    ----------
    u_acc, u_ccc, u_pcc : array_like or None
        Commands [m/s^2] of ACC, CCC and PCC (unsaturated). ``None`` = controller absent
        (``+inf``); at least one must be given.
    v : array_like
        Truck speed [m/s] (for the power limit).
    limits : InputLimits
        Actuator limits.

    Returns
    -------
    u : numpy.ndarray
        ``sat(min(u_acc, u_ccc, u_pcc))`` [m/s^2], float64, broadcast shape.
    active : numpy.ndarray
        ``int8`` codes (0 ACC, 1 CCC, 2 PCC; :attr:`ActiveController.code`) of the
        minimiser; ties go to the lowest code.
    """
    import numpy as np  # lazily: `cbfcert --help` must not pay for numpy
    given = [(code, _arr(x)) for code, x in enumerate((u_acc, u_ccc, u_pcc)) if x is not None]
    if not given:
        raise ConfigError("safety_filter: u_acc, u_ccc and u_pcc are all None: give at least one")
    codes = np.array([c for c, _ in given], dtype=np.int8)
    stacked = np.stack(np.broadcast_arrays(*[x for _, x in given], _arr(v))[:-1])
    # argmin returns the first minimiser: with the stack in ACC, CCC, PCC order ties go to
    # the safety controllers, ACC first.
    active = codes[np.argmin(stacked, axis=0)].astype(np.int8)
    u_min = np.min(stacked, axis=0)
    return saturate(u_min, v, limits), np.asarray(active, dtype=np.int8)


def safety_filter_exact(
    u_acc: object | None,
    u_ccc: object | None,
    u_pcc: object | None,
    v: object,
    limits: InputLimits,
) -> tuple[Fraction, ActiveController]:
    """Exact safety filter at one rational sample: ``(sat(min(...)) [m/s^2], active controller)``.

    Same conventions as :func:`safety_filter` (``None`` = absent, ties to ACC, then CCC).
    """
    given = [
        (ctrl, to_fraction(x, f"u_{ctrl.value.lower()}"))
        for ctrl, x in zip(_ORDER, (u_acc, u_ccc, u_pcc))
        if x is not None
    ]
    if not given:
        raise ConfigError("safety_filter_exact: u_acc, u_ccc and u_pcc are all None: give at least one")
    best_ctrl, best = given[0]
    for ctrl, x in given[1:]:
        if x < best:  # strict: a tie keeps the earlier (safety) controller
            best_ctrl, best = ctrl, x
    return saturate_exact(best, v, limits), best_ctrl
