"""Critical-distance models ``rho(v, v1)`` (docs/rho-models.md): registry and public API.

Every model is a frozen keyword-only dataclass registered by name (``time-headway``,
``braking``, ``quadratic-braking``, ``rss``, ``sampled-braking``, ``ttc``,
``expression``); build one from a parameter mapping with :func:`make_rho_model`, list
them with :func:`describe_models`. Third-party models register through the
``cbfcert.rho_models`` entry-point group.
"""

from __future__ import annotations

import difflib
from dataclasses import MISSING, fields
from collections.abc import Mapping

from controllers.errors import ConfigError

from ._parser import parse_formula as parse_formula
from .base import AbstractRhoModel as AbstractRhoModel
from .base import ParamSpec as ParamSpec
from .base import RhoBranch as RhoBranch
from .base import get_rho_model as get_rho_model
from .base import iter_rho_models as iter_rho_models
from .base import register_rho_model as register_rho_model
from .base import rho_model_names as rho_model_names
from .braking import Braking as Braking
from .expression import Expression as Expression
from .expression import FrozenParams as FrozenParams
from .quadratic_braking import QuadraticBraking as QuadraticBraking
from .rss import RSS as RSS
from .sampled_braking import SampledBraking as SampledBraking
from .time_headway import TimeHeadway as TimeHeadway
from .ttc import TTC as TTC

__all__ = [
    "AbstractRhoModel",
    "ParamSpec",
    "RhoBranch",
    "register_rho_model",
    "get_rho_model",
    "rho_model_names",
    "iter_rho_models",
    "make_rho_model",
    "from_mapping",
    "describe_models",
    "parse_formula",
    "TimeHeadway",
    "Braking",
    "QuadraticBraking",
    "RSS",
    "SampledBraking",
    "TTC",
    "Expression",
    "FrozenParams",
]


def make_rho_model(name: str, params: Mapping[str, object]) -> AbstractRhoModel:
    """Build a registered critical-distance model from a parameter mapping.

    Parameters
    ----------
    name : str
        Registered model name, e.g. ``"braking"`` (see :func:`rho_model_names`).
    params : mapping
        Parameter values by name (numbers, or exact text such as ``"3/5"``); for
        ``expression``: ``{"formula": str, "params": {name: number}}``.

    Returns
    -------
    AbstractRhoModel
        The validated model (parameters as exact Fractions).

    Raises
    ------
    UnknownNameError
        ``name`` is not a registered model (with close-match suggestions).
    ConfigError
        A parameter is unknown, missing, or breaks its rule; the message lists the
        expected names.
    """
    cls = get_rho_model(name)
    if not isinstance(params, Mapping):
        raise ConfigError(
            f"rho model {name!r}: parameters = {params!r}: must be a table/mapping of "
            "parameter names to values"
        )
    flds = [f for f in fields(cls) if f.init]
    expected = [f.name for f in flds]
    required = [
        f.name for f in flds if f.default is MISSING and f.default_factory is MISSING
    ]
    listing = ", ".join(_describe_param(cls, n) for n in expected)
    unknown = [k for k in params if k not in expected]
    if unknown:
        hints = []
        for k in unknown:
            close = difflib.get_close_matches(str(k), expected, n=1, cutoff=0.6)
            hints.append(f"{k!r}" + (f" (did you mean {close[0]!r}?)" if close else ""))
        raise ConfigError(
            f"rho model {name!r}: unknown parameter {', '.join(hints)}; expected: {listing}"
        )
    missing = [n for n in required if n not in params]
    if missing:
        raise ConfigError(
            f"rho model {name!r}: missing parameter {', '.join(repr(m) for m in missing)}; "
            f"expected: {listing}"
        )
    return cls(**dict(params))


from_mapping = make_rho_model  #: alias of :func:`make_rho_model`


def _describe_param(cls: type[AbstractRhoModel], pname: str) -> str:
    for spec in cls.parameters:
        if spec.name == pname:
            return f"{pname} [{spec.unit}]" if spec.unit and spec.unit != "-" else pname
    return pname


def describe_models() -> list[dict[str, object]]:
    """One record per registered model, for the ``cbfcert models`` listing.

    Returns
    -------
    list of dict
        Sorted by name; each ``{"name", "formula", "parameters": [{"name", "unit",
        "meaning", "rule"}], "source", "class"}``.
    """
    out: list[dict[str, object]] = []
    for cls in iter_rho_models():
        text = getattr(cls, "listing_formula", None) or cls.formula
        out.append({
            "name": cls.name,
            "formula": text if isinstance(text, str) else "",
            "parameters": [
                {"name": p.name, "unit": p.unit, "meaning": p.meaning, "rule": p.rule}
                for p in cls.parameters
            ],
            "source": cls.source,
            "class": f"{cls.__module__}.{cls.__qualname__}",
        })
    return out
