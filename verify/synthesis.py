"""Critical-distance synthesis: the tightest ``rho`` of a family that a controller certifies.

"What distance does this controller really keep?" For a family such as ``time-headway``
(``rho = d0 + T v``) or ``braking`` (He & Orosz), :func:`tightest_rho` switches the
configuration's critical distance to that family (the other parameters as given) and
runs :func:`verify.envelope.certified_envelope` down along one parameter (``T``, ``tau`` or
``d0``): the least certified value found, with its certificate, and the falsified value
next to it with its exact counterexample. The ``rho`` parameters are not known to be
monotone (changing ``rho`` moves the safe set while the controller stays put), so the
search samples the range and claims only the evaluated values.

The command-line form is ``cbfcert envelope CONFIG --set rho.model=time-headway --set
rho.d0=3 --set rho.T=2 --over rho.T --direction down``.
"""

from __future__ import annotations

from fractions import Fraction
from pathlib import Path
from typing import Any, Mapping

from controllers.errors import ConfigError

from .envelope import EnvelopeResult, certified_envelope

__all__ = ["rho_family_config", "tightest_rho"]


def rho_family_config(config, family: str, params: Mapping[str, Any] | None = None):
    """``config`` with its critical distance replaced by model ``family`` with ``params``
    (missing parameters taken from the current model when it has them)."""
    import rho_models

    from .config import config_with

    cls = rho_models.get_rho_model(family)
    current = dict(config.rho.parameter_values())
    kw = dict(params or {})
    for name in getattr(cls, "__dataclass_fields__", {}):
        if name not in kw and name in current:
            kw[name] = current[name]
    return config_with(config, rho=rho_models.make_rho_model(family, kw))


def tightest_rho(config, family: str, parameter: str, *, params: Mapping[str, Any] | None = None,
                 range_: tuple[Fraction, Fraction] | None = None, out_dir: Path, **kw: Any) -> EnvelopeResult:
    """The least value of ``parameter`` of the ``family`` critical distance that certifies.

    Parameters
    ----------
    config : Config
    family : str
        Registered model name (``time-headway``, ``braking``, ...).
    parameter : str
        The parameter to tighten (``T``, ``tau``, ``d0``, ...).
    params : mapping, optional
        The family's other parameters.
    range_ : (Fraction, Fraction), optional
        Search range (default :func:`verify.envelope.default_range`).
    out_dir : Path
    **kw
        Passed to :func:`verify.envelope.certified_envelope` (``rel_width``, ``samples``,
        ``time_budget``, ``resume``, ...).
    """
    cfg = rho_family_config(config, family, params)
    key = f"rho.{parameter}"
    if parameter not in cfg.rho.parameter_values():
        raise ConfigError(f"{family}: no parameter {parameter!r} (parameters: "
                          f"{', '.join(cfg.rho.parameter_values())})")
    return certified_envelope(cfg, [key], direction="down", ranges=None if range_ is None else {key: range_},
                    out_dir=out_dir, **kw)
