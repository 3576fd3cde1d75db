"""Sweep axes over the parameter file's tables: ``--over table.key=VALUES``.

An axis names one entry of the parameter file (docs/parameter-file.md) by its table and
key, exactly as the TOML spells it: ``ccc.kappa``, ``rho.T``, ``ccc.variant``,
``limits.max_accel``, ``domain.closing_max``, and the two ends of a range as
``domain.v.lo`` / ``domain.v.hi``. The keys come from the file's schema and from the
configuration itself (the rho model's parameters, ``rho.params.NAME`` of an expression
model), so a table added to the schema is sweepable without a change here. A bare key
(``T``, ``kappa``, ``variant``, ``closing_max``, ``v.lo``) is accepted when exactly one
entry ends with it; the paper's symbols ``u_low`` / ``u_up`` / ``gamma`` name
``limits.max_decel`` / ``limits.max_accel`` / ``cbf.gamma``.

Values: ``lo:hi:n`` (n equally spaced exact values, both ends included), a comma list
(``0.2,0.4,0.8``; words for text entries: ``plain,molnar``; ``inf`` for a limit) or one
value. Every value, and every grid point, is checked against the file's rules before any
work (:func:`check_axes`), so ``--over kappa=-1`` fails at once, naming the key and the rule
(exit code 2).

A grid point is ``{canonical key: value}``; :func:`config_at` applies it to the base
configuration in one edit of its document (:func:`verify.config.config_document`), so the
two ends of a range may be swept together.
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

from controllers.errors import CbfcertError, ConfigError
from controllers.exact import fraction_str, parse_fraction

__all__ = ["SweepAxis", "sweep_keys", "resolve_key", "parse_axis", "config_at", "check_axes", "ALIASES",
           "axis_value_text"]

#: The paper's symbols for entries whose TOML key is a word.
ALIASES = {"u_low": "limits.max_decel", "u_up": "limits.max_accel", "gamma": "cbf.gamma"}

_FORMS = ("use table.key=lo:hi:n, table.key=v1,v2,... or table.key=value, e.g. ccc.kappa=0.2:0.8:4, "
          "rho.T=1:3:5 or ccc.variant=plain,molnar")


@dataclass(frozen=True, kw_only=True)
class SweepAxis:
    """One sweep axis.

    Attributes
    ----------
    key : str
        Canonical ``table.key`` (``rho.T``; a range end ``domain.v.lo``).
    kind : str
        ``number``, ``limit`` (a number or ``"inf"``), ``text`` (words such as a CCC
        variant).
    values : tuple
        Exact values in order: ``Fraction`` for numbers, ``str`` for words and ``"inf"``.
    """

    key: str
    kind: str
    values: tuple

    def __post_init__(self) -> None:
        if self.kind not in ("number", "limit", "text"):
            raise ConfigError(f"SweepAxis {self.key}: kind = {self.kind!r}: must be number, limit or text")
        if not self.values:
            raise ConfigError(f"--over {self.key}: has no values; give at least one")
        if len(set(self.values)) != len(self.values):
            raise ConfigError(f"--over {self.key}: repeated values; list each value once")


def _kind_of(value: Any, schema_kind: str | None) -> str | None:
    if schema_kind in ("string", "variant"):
        return "text"
    if schema_kind == "limit":
        return "limit"
    if schema_kind == "number":
        return "number"
    if isinstance(value, bool) or isinstance(value, Mapping):
        return None
    if isinstance(value, str):
        return "text"
    if isinstance(value, float) and math.isinf(value):
        return "limit"
    if isinstance(value, (int, float, Fraction)):
        return "number"
    return None


def sweep_keys(config) -> dict[str, str]:
    """Every sweepable entry of ``config``: ``{canonical key: kind}``.

    The schema's keys of every table (present or not, so an absent optional limit can be
    swept), range ends as ``.lo``/``.hi``, and the configuration's own rho parameters
    (tables the schema does not know are walked too). The configuration ``name`` is not
    an axis.
    """
    from .config import config_document, schema_kinds

    doc = config_document(config)
    schema = schema_kinds()
    out: dict[str, str] = {}

    def add(path: str, value: Any, schema_kind: str | None) -> None:
        if schema_kind == "range" or (schema_kind is None and isinstance(value, list) and len(value) == 2):
            out[f"{path}.lo"] = "number"
            out[f"{path}.hi"] = "number"
            return
        kind = _kind_of(value, schema_kind)
        if kind is not None:
            out[path] = kind

    def walk(prefix: str, table: Mapping[str, Any], schema_table: Mapping[str, str]) -> None:
        for key, value in table.items():
            if isinstance(value, Mapping):
                walk(f"{prefix}.{key}", value, {})
            else:
                add(f"{prefix}.{key}", value, schema_table.get(key))

    for section in [*schema, *(s for s in doc if s not in schema)]:
        table = doc.get(section)
        if section != "rho":
            for key, schema_kind in schema.get(section, {}).items():
                add(f"{section}.{key}", None if not isinstance(table, Mapping) else table.get(key), schema_kind)
        if isinstance(table, Mapping):
            walk(section, table, schema.get(section, {}))
    return dict(sorted(out.items()))


def resolve_key(config, text: str) -> tuple[str, str]:
    """The canonical key and kind of ``text`` (``T`` -> ``rho.T``) on ``config``.

    Raises
    ------
    ConfigError
        Unknown key (with close matches and the list), a bare key that several tables
        have (naming them), or a whole range (``domain.v``: sweep its ``.lo``/``.hi``).
    """
    keys = sweep_keys(config)
    name = text.strip()
    name = ALIASES.get(name, name)
    if name in keys:
        return name, keys[name]
    if f"{name}.lo" in keys or any(k.endswith(f".{name}.lo") for k in keys):
        whole = name if f"{name}.lo" in keys else next(k[:-3] for k in keys if k.endswith(f".{name}.lo"))
        raise ConfigError(f"--over {text}=...: {whole} is a range [lo, hi]; sweep one end: "
                          f"--over {whole}.lo=... or --over {whole}.hi=...")
    matches = [k for k in keys if k.endswith("." + name)]
    if len(matches) == 1:
        return matches[0], keys[matches[0]]
    if len(matches) > 1:
        raise ConfigError(f"--over {text}=...: ambiguous key (in {len(matches)} tables: "
                          f"{', '.join(matches)}); give table.key")
    bare = sorted({k.rsplit(".", 1)[-1] for k in keys} | set(ALIASES))
    close = difflib.get_close_matches(name, [*keys, *bare], n=3, cutoff=0.7)
    raise ConfigError(f"--over {text}=...: unknown parameter"
                      + (f"; did you mean {', '.join(map(repr, close))}?" if close else "")
                      + f" (parameters: {', '.join(keys)})")


def parse_axis(config, text: str) -> SweepAxis:
    """One ``--over`` text (``T=1:3:5``, ``ccc.variant=plain,molnar``) on ``config``."""
    from .sweep import range_values

    if not isinstance(text, str) or "=" not in text:
        raise ConfigError(f"--over {text!r}: missing '='; {_FORMS}")
    raw_key, _, spec = text.partition("=")
    key, kind = resolve_key(config, raw_key)
    spec = spec.strip()
    if not spec:
        raise ConfigError(f"--over {text}: no values; {_FORMS}")
    if ":" in spec:
        if kind == "text":
            raise ConfigError(f"--over {text}: {key} takes words, not a range lo:hi:n; list them: "
                              f"{key}=a,b")
        values: list[Any] = list(range_values(spec, where=f"--over {text}", label=f"--over {key}",
                                              forms=_FORMS))
    else:
        words = [w.strip() for w in spec.split(",")]
        if any(not w for w in words):
            raise ConfigError(f"--over {text}: an empty value in the list; {_FORMS}")
        if kind == "text":
            values = words
        else:
            values = []
            for w in words:
                if kind == "limit" and w.lower() == "inf":
                    values.append("inf")
                else:
                    values.append(parse_fraction(w, f"--over {key}"))
    if len(set(values)) != len(values):
        raise ConfigError(f"--over {text}: repeated values; list each value once")
    return SweepAxis(key=key, kind=kind, values=tuple(values))


def _set(doc: dict[str, Any], key: str, value: Any) -> None:
    parts = key.split(".")
    end = None
    if parts[-1] in ("lo", "hi") and len(parts) >= 3:
        end = parts.pop()
    table = doc
    for p in parts[:-1]:
        table = table.setdefault(p, {})
    x: Any = math.inf if value == "inf" else value
    if end is None:
        table[parts[-1]] = x
    else:
        lo, hi = table[parts[-1]]
        table[parts[-1]] = [x, hi] if end == "lo" else [lo, x]


def axis_value_text(value: Any) -> str:
    """A value as the user writes it (``0.6``, ``1/3``, ``molnar``, ``inf``), for messages."""
    if isinstance(value, str):
        return value
    text = fraction_str(value)
    if len(text) > 30:
        try:
            return f"{float(value):.6g}"
        except OverflowError:
            return "1e+308 or more"
    return text


def config_at(config, point: Mapping[str, Any]):
    """``config`` with every ``{canonical key: value}`` of ``point`` set, re-validated."""
    from .config import config_document, config_from_document, config_with

    point = dict(point)
    if "ccc.variant" in point:  # the taper length comes and goes with the tapered law
        config = config_with(config, variant=point.pop("ccc.variant"))
    doc = config_document(config)
    for key, value in point.items():
        _set(doc, key, value)
    base = config.path if config.path is not None else config.name
    label = f"{base} (with {', '.join(f'{k}={axis_value_text(v)}' for k, v in point.items())})"
    return config_from_document(doc, label=label)


def check_axes(config, axes: Sequence[SweepAxis]) -> None:
    """Refuse, before any work, a value the parameter file's rules reject.

    Every value of every axis is applied alone (the message names that axis), then every
    grid point (two entries swept together can break a rule only jointly, e.g. range ends
    that cross). A point costs about a millisecond to check and seconds to certify, so
    the whole grid is checked. The error names the axis or point, the value and the rule.
    """
    import itertools

    for axis in axes:
        for value in axis.values:
            try:
                config_at(config, {axis.key: value})
            except CbfcertError as err:
                raise ConfigError(f"--over {axis.key}={axis_value_text(value)}: {err}") from None
    if len(axes) > 1:
        for combo in itertools.product(*(a.values for a in axes)):
            point = dict(zip((a.key for a in axes), combo))
            try:
                config_at(config, point)
            except CbfcertError as err:
                shown = ", ".join(f"{k}={axis_value_text(v)}" for k, v in point.items())
                raise ConfigError(f"--over: the grid point {shown}: {err}") from None
