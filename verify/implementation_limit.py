"""The largest implementation parameter a configuration is certified for (docs/implementation.md).

Along one ``[implementation]`` key (``tau_a``, ``dt_c``, ``sigma_v2x``, ``e_h``, ``e_v``, ``e_v1``),
everything else fixed, the robust condition is monotone: a larger value only enlarges the error
box ``E`` (every bound of :func:`verify.robust.robust_condition` is non-decreasing in each key)
and never lowers the lag weight ``eps`` (``s0 = tau_a`` keeps ``eps`` fixed; a fixed
``lag_window`` makes it grow with ``tau_a``), and (R) at the worst ``a_w`` falls as ``eps`` grows.
So (R) at a value implies (R) at every smaller value, and bisection between a certified and a
not-certified value brackets the largest certified value. The bracket is "certified at ``x``
(its certificate), not certified at ``y``": not certified is ``falsified`` or ``inconclusive``
within the budget, never a proof that ``y`` is unsafe.
"""

from __future__ import annotations

import enum
import time
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Callable

from controllers.errors import ConfigError
from controllers.exact import fraction_str

__all__ = ["LimitStatus", "LimitPoint", "LimitResult", "largest_certified", "LIMIT_KEYS"]

#: option name (as on the command line) -> [implementation] key, unit
LIMIT_KEYS: dict[str, tuple[str, str]] = {
    "lag": ("tau_a", "s"), "dt-c": ("dt_c", "s"), "v2x-delay": ("sigma_v2x", "s"),
    "error-h": ("e_h", "m"), "error-v": ("e_v", "m/s"), "error-v1": ("e_v1", "m/s"),
}


class LimitStatus(enum.Enum):
    """Outcome of the search."""

    BRACKETED = "bracketed"            # certified at lo, not at hi, hi - lo <= width
    WHOLE_RANGE = "certified on the whole range"
    NONE = "not certified at the low end"

    @property
    def exit_code(self) -> int:
        return {LimitStatus.BRACKETED: 0, LimitStatus.WHOLE_RANGE: 0, LimitStatus.NONE: 3}[self]


@dataclass(frozen=True, kw_only=True)
class LimitPoint:
    """One evaluated value: ``value`` [unit of the key], its verdict, the seconds it took."""

    value: Fraction
    verdict: str
    seconds: float


@dataclass(frozen=True, kw_only=True)
class LimitResult:
    """The bracket along ``key``.

    Attributes
    ----------
    key : str
        The ``[implementation]`` key.
    unit : str
    status : LimitStatus
    certified : Fraction or None
        Largest value certified (its certificate is :attr:`certificate`).
    not_certified : Fraction or None
        Smallest value found not certified (``None`` for :attr:`LimitStatus.WHOLE_RANGE`).
    points : tuple of LimitPoint
        Every evaluation, in order.
    certificate : dict or None
        The certificate document at :attr:`certified`.
    """

    key: str
    unit: str
    status: LimitStatus
    certified: Fraction | None
    not_certified: Fraction | None
    points: tuple[LimitPoint, ...] = field(default_factory=tuple)
    certificate: dict | None = None
    seconds: float = 0.0
    monotone: str = ""

    def to_json(self) -> dict:
        return {
            "key": self.key, "unit": self.unit, "status": self.status.value,
            "certified": None if self.certified is None else fraction_str(self.certified),
            "not_certified": None if self.not_certified is None else fraction_str(self.not_certified),
            "points": [{"value": fraction_str(p.value), "verdict": p.verdict, "seconds": round(p.seconds, 3)}
                       for p in self.points],
            "monotone": self.monotone,
            "seconds": round(self.seconds, 3),
        }


def _short_between(lo: Fraction, hi: Fraction) -> Fraction:
    """A short rational strictly between ``lo < hi`` near the midpoint (readable brackets)."""
    mid = (lo + hi) / 2
    for den in (1, 2, 4, 5, 10, 20, 50, 100, 1000, 10**4, 10**6):
        q = Fraction(round(mid * den), den)
        if lo < q < hi and abs(q - mid) <= (hi - lo) / 4:
            return q
    return mid


def largest_certified(config, key: str, lo: Fraction, hi: Fraction, *, rel_width: Fraction = Fraction(1, 20),
                      tolerance: Fraction | None = None, time_budget: float = 60.0,
                      progress: Callable[[str], None] | None = None) -> LimitResult:
    """Bisect ``key`` on ``[lo, hi]`` for the largest value whose robust condition is certified.

    Parameters
    ----------
    config : verify.config.Config
        The configuration; its other ``[implementation]`` keys stay as they are.
    key : str
        An ``[implementation]`` key of :data:`LIMIT_KEYS`.
    lo, hi : Fraction
        The range, ``0 <= lo < hi``.
    rel_width : Fraction
        Stop when ``not_certified - certified <= rel_width * not_certified``.
    tolerance : Fraction, optional
        Certify ``m >= -tolerance`` on ``b >= -tolerance/gamma`` (``certified-with-tolerance``).
    """
    from .certificate import certificate_from_result
    from .config import config_with
    from .engine import Verdict, certify

    keys = {k for k, _ in LIMIT_KEYS.values()}
    if key not in keys:
        raise ConfigError(f"--over {key}: must be one of {', '.join(sorted(LIMIT_KEYS))}")
    if not (0 <= lo < hi):
        raise ConfigError(f"--range {fraction_str(lo)}:{fraction_str(hi)}: need 0 <= lo < hi")
    if not 0 < rel_width < 1:
        raise ConfigError(f"--rel-width = {fraction_str(rel_width)}: must be in (0, 1)")
    unit = next(u for k, u in LIMIT_KEYS.values() if k == key)
    config_with(config, **{key: hi})  # a value outside the plausible range is bad input, before any work
    if key == "tau_a" and config.implementation.lag_window is None:
        monotone = ("not proven: the default lag window s0 is chosen per value of tau_a, so the error boxes of two "
                    "values need not be nested; the bracket is as evaluated (fix --lag-window for a proven-monotone "
                    "search)")
    else:
        monotone = ("proven: a larger value only enlarges the error box E and never lowers eps, so (R) at a value "
                    "implies (R) at every smaller one (docs/implementation.md)")
    t0 = time.perf_counter()
    points: list[LimitPoint] = []
    ok_verdicts = (Verdict.CERTIFIED, Verdict.CERTIFIED_WITH_TOLERANCE)

    def evaluate(x: Fraction):
        t = time.perf_counter()
        # tau_a = 0 under a fixed lag window: the lag-free condition (no window to state; it is implied by (R)
        # at every tau_a > 0 with that window, since s0 = 0, eps = 0 and E is smaller)
        drop = {"lag_window": None} if key == "tau_a" and x == 0 else {}
        res = certify(config_with(config, **{key: x}, **drop), tolerance=tolerance, time_budget=time_budget)
        points.append(LimitPoint(value=x, verdict=res.verdict.value, seconds=time.perf_counter() - t))
        if progress:
            progress(f"{key} = {fraction_str(x)} {unit}: {res.verdict.value}")
        return res if res.verdict in ok_verdicts else None

    best = evaluate(lo)
    if best is None:
        return LimitResult(key=key, unit=unit, status=LimitStatus.NONE, certified=None, not_certified=lo,
                           points=tuple(points), seconds=time.perf_counter() - t0, monotone=monotone)
    top = evaluate(hi)
    if top is not None:
        return LimitResult(key=key, unit=unit, status=LimitStatus.WHOLE_RANGE, certified=hi, not_certified=None,
                           points=tuple(points), certificate=certificate_from_result(top),
                           seconds=time.perf_counter() - t0, monotone=monotone)
    a, b = lo, hi
    while b - a > rel_width * b:
        x = _short_between(a, b)
        r = evaluate(x)
        if r is not None:
            a, best = x, r
        else:
            b = x
    return LimitResult(key=key, unit=unit, status=LimitStatus.BRACKETED, certified=a, not_certified=b,
                       points=tuple(points), certificate=certificate_from_result(best),
                       seconds=time.perf_counter() - t0, monotone=monotone)
