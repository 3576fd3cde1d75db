"""Rebuild the model objects a figure needs from a document's ``parameters`` tables.

Uses the :mod:`controllers` dataclasses and :func:`rho_models.make_rho_model` (never
the configuration parser of :mod:`verify`), so a report renders from the JSON alone.
A table that does not rebuild raises :class:`CertificateError` naming the key.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

from controllers import CCCParams, CCCVariant, InputLimits
from controllers.errors import CbfcertError, CertificateError
from rho_models import AbstractRhoModel, make_rho_model

__all__ = ["Setup", "setup_from_parameters"]


@dataclass(frozen=True, kw_only=True)
class Setup:
    """The controller, limits, critical distance and domain of a certification document.

    Attributes
    ----------
    ccc : CCCParams
    limits : InputLimits
    rho : AbstractRhoModel
    gamma : Fraction
        CBF class-K gain [1/s].
    v, v1, a1 : tuple of Fraction
        Domain ranges [m/s], [m/s], [m/s^2].
    closing_max : Fraction or None
        Bound on ``|v - v1|`` [m/s].
    b_max : Fraction or None
        Largest ``b = h - rho`` the pieces cover [m] (from the document's domain).
    """

    ccc: CCCParams
    limits: InputLimits
    rho: AbstractRhoModel
    gamma: Fraction
    v: tuple[Fraction, Fraction]
    v1: tuple[Fraction, Fraction]
    a1: tuple[Fraction, Fraction]
    closing_max: Fraction | None
    b_max: Fraction | None


def _fr(x: Any, where: str) -> Fraction:
    if isinstance(x, bool) or not isinstance(x, (str, int)):
        raise CertificateError(f"{where} = {x!r}: must be an exact number such as '3/5'")
    try:
        return Fraction(x)
    except (ValueError, ZeroDivisionError):
        raise CertificateError(f"{where} = {x!r}: must be an exact number such as '3/5'") from None


def _opt(x: Any, where: str) -> Fraction | None:
    return None if x is None else _fr(x, where)


def _range(x: Any, where: str) -> tuple[Fraction, Fraction]:
    if not isinstance(x, list) or len(x) != 2:
        raise CertificateError(f"{where} = {x!r}: must be [lo, hi]")
    lo, hi = _fr(x[0], where), _fr(x[1], where)
    if lo > hi:
        raise CertificateError(f"{where} = {x!r}: lo > hi")
    return lo, hi


def setup_from_parameters(doc: Mapping[str, Any]) -> Setup:
    """Rebuild :class:`Setup` from ``doc["parameters"]`` (and ``doc["domain"]``)."""
    p = doc["parameters"]
    try:
        c = p["ccc"]
        kw = {k: _fr(c[k], f"parameters.ccc.{k}") for k in
              ("h_st", "kappa", "v_max", "alpha", "beta") }
        for k in ("alpha_cc", "delta"):
            if c.get(k) is not None:
                kw[k] = _fr(c[k], f"parameters.ccc.{k}")
        ccc = CCCParams(variant=CCCVariant(c["variant"]) if c["variant"] in
                        {x.value for x in CCCVariant} else c["variant"], **kw)
        lim = p["limits"]
        m_eff = (p.get("vehicle") or {}).get("effective_mass", "9157")
        limits = InputLimits(u_low=_opt(lim.get("max_decel"), "parameters.limits.max_decel"),
                             u_up=_opt(lim.get("max_accel"), "parameters.limits.max_accel"),
                             max_power=_opt(lim.get("max_power"), "parameters.limits.max_power"),
                             effective_mass=_fr(m_eff, "parameters.vehicle.effective_mass"))
        rp = dict(p["rho"])
        name = rp.pop("model")
        rho = make_rho_model(name, rp)
        dom = p["domain"]
        gamma = _fr(p["cbf"]["gamma"], "parameters.cbf.gamma")
        d = doc.get("domain") or {}
        return Setup(ccc=ccc, limits=limits, rho=rho, gamma=gamma,
                     v=_range(dom["v"], "parameters.domain.v"),
                     v1=_range(dom["v1"], "parameters.domain.v1"),
                     a1=_range(dom["a1"], "parameters.domain.a1"),
                     closing_max=_opt(dom.get("closing_max"), "parameters.domain.closing_max"),
                     b_max=_opt(d.get("b_max"), "domain.b_max"))
    except CertificateError:
        raise
    except KeyError as err:
        raise CertificateError(f"parameters: missing key {err.args[0]!r}: cannot rebuild the "
                               "controller and critical distance for the figures") from None
    except CbfcertError as err:
        raise CertificateError(f"parameters do not describe a valid configuration: {err}") from None
    except (TypeError, ValueError, AttributeError) as err:
        raise CertificateError(f"parameters are malformed: {err}") from None
