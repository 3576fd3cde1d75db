"""The exact CBF margin at a rational state, and counterexamples (docs/verification.md).

``m = (v1 - v) - rho_v u_eff - rho_v1 a1 + gamma b`` (eq:app_CBF) evaluated in rational
arithmetic; where rho is irrational at the point (a ``sqrt`` branch) by a rigorous rational
enclosure. Part of the trusted base of ``verify-certificate`` (docs/trusted-base.md): no float,
no sampling.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction

from controllers.ccc_law import ccc_command_exact
from controllers.exact import fraction_str
from controllers.saturation import effective_input_exact

__all__ = ["Counterexample", "exact_margin", "rho_upper"]


@dataclass(frozen=True, kw_only=True)
class Counterexample:
    """A state and lead acceleration where the exact CBF margin is negative.

    All fields exact: ``h`` [m], ``v``, ``v1`` [m/s], ``a1`` [m/s^2], ``margin`` [m/s],
    ``b = h - rho`` [m], ``u_ccc`` the commanded and ``u_eff`` the applied acceleration,
    ``u_allowed`` the largest acceleration the condition allows there (``None`` if
    ``rho_v <= 0``).

    Where rho is irrational at ``(v, v1)`` (a ``sqrt`` branch), ``exact`` is False: ``margin`` is
    then a rigorous rational *upper bound* of the margin (``margin_bounds`` its enclosure), ``rho``
    an upper bound of rho (so ``b = h - rho`` is a lower bound), ``u_allowed`` is ``None``; a
    negative ``margin`` still proves a negative margin, exactly.
    """

    h: Fraction
    v: Fraction
    v1: Fraction
    a1: Fraction
    margin: Fraction
    b: Fraction
    rho: Fraction
    u_ccc: Fraction
    u_eff: Fraction
    u_allowed: Fraction | None
    exact: bool = True
    margin_bounds: tuple[Fraction, Fraction] | None = None

    def to_json(self) -> dict:
        out = {k: fraction_str(getattr(self, k)) for k in
               ("h", "v", "v1", "a1", "margin", "b", "rho", "u_ccc", "u_eff")}
        out["u_allowed"] = None if self.u_allowed is None else fraction_str(self.u_allowed)
        out["float"] = {k: float(getattr(self, k)) for k in ("h", "v", "v1", "a1", "margin")}
        out["exact"] = self.exact
        out["margin_bounds"] = (None if self.margin_bounds is None else
                                [fraction_str(self.margin_bounds[0]), fraction_str(self.margin_bounds[1])])
        return out


def exact_margin(config, h: Fraction, v: Fraction, v1: Fraction, a1: Fraction) -> Counterexample | None:
    """Exact margin at a rational state, or ``None`` if the state is not admissible.

    Admissible: ``(v, v1)`` in the domain (incl. ``closing_max``), ``h >= max(rho, 0)``, ``a1`` in
    range, and the boundary rules ``v1 = v1_min => a1 >= 0``, ``v1 = v1_max => a1 <= 0``.
    """
    dom = config.domain
    if not (dom.v[0] <= v <= dom.v[1] and dom.v1[0] <= v1 <= dom.v1[1] and dom.a1[0] <= a1 <= dom.a1[1]):
        return None
    if dom.closing_max is not None and abs(v - v1) > dom.closing_max:
        return None
    if (v1 == dom.v1[0] and a1 < 0) or (v1 == dom.v1[1] and a1 > 0):
        return None
    try:
        rho, rv, rv1 = config.rho.exact(v, v1)
    except Exception:  # noqa: BLE001 - not rational there (sqrt): decide by rigorous enclosure
        return _enclosed_margin(config, h, v, v1, a1)
    if h < rho or h < 0:
        return None
    u = ccc_command_exact(config.ccc, h, v, v1)
    ueff = effective_input_exact(u, v, config.limits)
    b = h - rho
    m = (v1 - v) - rv * ueff - rv1 * a1 + config.gamma * b
    allowed = ((v1 - v) - rv1 * a1 + config.gamma * b) / rv if rv > 0 else None
    return Counterexample(h=h, v=v, v1=v1, a1=a1, margin=m, b=b, rho=rho, u_ccc=u, u_eff=ueff,
                          u_allowed=allowed)


def _active_branch(config, v: Fraction, v1: Fraction):
    """The first branch whose region provably contains ``(v, v1)`` (``None`` if undecided)."""
    from .enclosure import Undefined, decide_sign

    for br in config.rho.branches():
        try:
            signs = [decide_sign(g, v, v1)[0] for g in br.region]
        except (Undefined, TypeError):
            return None
        if any(sg is None for sg in signs):
            return None  # containment itself undecided: no confirmation here
        if all(sg >= 0 for sg in signs):
            return br
    return None


def _rho_enclosure(config, v: Fraction, v1: Fraction):
    """Rigorous enclosures of ``(rho, rho_v, rho_v1)`` at a rational point, or ``None``."""
    import sympy

    from controllers.symbols import v as V, v1 as V1

    from ._interval import Interval
    from .enclosure import DIGITS, Undefined, enclose

    br = _active_branch(config, v, v1)
    if br is None:
        return None
    env = {V: Interval.point(v), V1: Interval.point(v1)}
    try:
        return tuple(enclose(e, env, DIGITS[1]) for e in (br.expr, sympy.diff(br.expr, V), sympy.diff(br.expr, V1)))
    except (Undefined, TypeError):
        return None


def _enclosed_margin(config, h: Fraction, v: Fraction, v1: Fraction, a1: Fraction) -> Counterexample | None:
    """The margin at a rational state where rho is irrational: a rigorous rational enclosure."""
    from ._interval import Interval

    enc = _rho_enclosure(config, v, v1)
    if enc is None:
        return None
    rho_i, rv_i, rv1_i = enc
    if h < rho_i.hi or h < 0:  # admissible only if h >= rho is certain
        return None
    u = ccc_command_exact(config.ccc, h, v, v1)
    ueff = effective_input_exact(u, v, config.limits)
    m = (Interval.point(v1 - v) + rv_i * Interval.point(-ueff) + rv1_i * Interval.point(-a1)
         + Interval.point(config.gamma) * (Interval.point(h) + Interval(-rho_i.hi, -rho_i.lo)))
    # short outward roundings (10^-9): still rigorous bounds, and readable
    lo, hi, rho_up = _down(m.lo), _up(m.hi), _up(rho_i.hi)
    return Counterexample(h=h, v=v, v1=v1, a1=a1, margin=hi, b=h - rho_up, rho=rho_up, u_ccc=u,
                          u_eff=ueff, u_allowed=None, exact=False, margin_bounds=(lo, hi))


def _up(x: Fraction, den: int = 10**9) -> Fraction:
    return Fraction(math.ceil(x * den), den)


def _down(x: Fraction, den: int = 10**9) -> Fraction:
    return Fraction(math.floor(x * den), den)


def rho_upper(config, v: Fraction, v1: Fraction) -> Fraction | None:
    try:
        return config.rho.exact(v, v1)[0]
    except Exception:  # noqa: BLE001 - irrational there: a short rigorous upper bound instead
        enc = _rho_enclosure(config, v, v1)
        return None if enc is None else _up(enc[0].hi, 1000)


