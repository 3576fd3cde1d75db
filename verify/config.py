"""The TOML parameter file: schema, loader, canonical writer.

One file describes one verification problem::

    name = "highway"                 # optional

    [vehicle]                        # optional; defaults = the paper's truck (tab:truckparameters)
    mass = 9000.0                    # m [kg]
    effective_mass = 9157.0          # m_eff [kg]
    tire_radius = 0.5                # R [m]
    rolling_resistance = 0.006       # gamma_r [-]
    air_drag = 3.84                  # k_air [kg/m]
    gravity = 9.81                   # g [m/s^2]

    [limits]                         # eq:adeslimits; inf = no limit
    max_decel = 3.0                  # u_low [m/s^2]
    max_accel = 2.0                  # u_up [m/s^2]
    max_power = 93000.0              # P [W]

    [ccc]                            # eq:safecontroller
    variant = "tapered"              # "tapered" (default) | "plain" | "molnar"
    h_st = 5.0                       # [m]
    kappa = 0.8                      # [1/s]
    v_max = 32.0                     # [m/s]
    alpha = 0.2                      # [1/s]
    beta = 0.5                       # [1/s]
    alpha_cc = 0.7                   # [1/s] (cruise gain, tapered; also the PCC gain)
    delta = 20.0                     # [m] (tapered only)

    [rho]                            # critical distance, `cbfcert models` lists the models
    model = "time-headway"
    d0 = 2.0
    T = 2.25
    # model = "expression": formula = "d0 + T*v" and a table [rho.params] d0 = 2.0 ...

    [domain]
    v = [0.0, 32.0]                  # [m/s]
    v1 = [0.0, 32.0]                 # [m/s]
    a1 = [-3.0, 2.0]                 # [m/s^2], must contain 0
    closing_max = 5.0                # optional bound on |v - v1| [m/s]; inf = none

    [cbf]
    gamma = 0.5                      # class-K alpha_c(b) = gamma b [1/s]

    [pcc]                            # optional (eq:PCCoptimization)
    v_min = 2.5                      # [m/s]
    u_dr_max = 2.0                   # [m/s^2]
    u_br_max = 4.0                   # [m/s^2]

    [implementation]                 # optional; all 0 = the ideal loop (docs/implementation.md)
    dt_c = 0.1                       # controller period [s]
    tau_a = 0.5                      # first-order actuator lag [s]
    e_h = 0.0                        # distance measurement error bound [m]
    e_v = 0.0                        # own-speed measurement error bound [m/s]
    e_v1 = 0.0                       # lead-speed measurement error bound [m/s]
    sigma_v2x = 0.0                  # largest V2X data age [s]
    # lag_window = 1.0               # s0 of the lag bound [s]; default: chosen

Numbers are TOML integers or floats, converted exactly from their decimal text
(``0.6`` is 3/5, :func:`controllers.exact.to_fraction`); a value no decimal can express
may be written as an exact rational string such as ``"1/3"``. Any other string where a
number belongs is an error. Every error is a :class:`~controllers.errors.ConfigError`
whose message names the file, the ``[section] key``, the value, the rule and the fix.
"""

from __future__ import annotations

import difflib
import functools
import hashlib
import json
import math
import re
from dataclasses import dataclass, field, fields
from fractions import Fraction
from pathlib import Path
from typing import Any, Mapping

from controllers._validate import check_nonnegative, check_positive, set_exact
from controllers.ccc import CCCParams, CCCVariant
from controllers.errors import CbfcertError, ConfigError, FormulaError, UnknownNameError
from controllers.exact import fraction_str, is_number, to_fraction
from controllers.implementation import IMPLEMENTATION_KEYS, Implementation
from controllers.limits import InputLimits
from controllers.vehicle import VehicleParams
from rho_models.base import AbstractRhoModel

from .domain import Domain

__all__ = [
    "Config",
    "PCCSettings",
    "load_config",
    "parse_config",
    "config_with",
    "override_names",
    "config_to_dict",
    "config_to_toml",
    "config_document",
    "config_from_document",
    "schema_kinds",
]


# ---------------------------------------------------------------------------------------
# value objects
# ---------------------------------------------------------------------------------------
@dataclass(frozen=True, kw_only=True)
class PCCSettings:
    """Settings of the predictive cruise controller's speed-profile optimisation.

    Attributes
    ----------
    v_min : Fraction
        Lowest admissible speed of the optimal profile [m/s], ``[0, 100]``.
    u_dr_max : Fraction
        Largest drive acceleration [m/s^2], ``(0, 20]``.
    u_br_max : Fraction
        Largest braking deceleration [m/s^2] (positive number), ``(0, 20]``.

    Values outside these documented plausible ranges are refused (ConfigError).
    """

    # defaults: tab:NPG_parameters
    v_min: Fraction = Fraction(5, 2)
    u_dr_max: Fraction = Fraction(2)
    u_br_max: Fraction = Fraction(4)

    def __post_init__(self) -> None:
        set_exact(self, "v_min", check_nonnegative(self.v_min, "v_min", "lowest PCC speed, m/s",
                                                   at_most=100))
        set_exact(self, "u_dr_max",
                  check_positive(self.u_dr_max, "u_dr_max", "largest drive acceleration, m/s^2",
                                 at_most=20))
        set_exact(self, "u_br_max",
                  check_positive(self.u_br_max, "u_br_max", "largest braking deceleration, m/s^2",
                                 at_most=20))


@dataclass(frozen=True, kw_only=True)
class Config:
    """A loaded parameter file.

    Attributes
    ----------
    name : str
        Problem name (TOML ``name``; default: the file's stem).
    path : Path or None
        The file it was read from; ``None`` for text parsed from a string or a config
        rebuilt by :func:`config_with`.
    source_text : str
        The file's text verbatim (canonical TOML for :func:`config_with` results).
    sha256 : str
        Hex SHA-256 of the UTF-8 bytes of ``source_text``.
    vehicle : VehicleParams
        Truck parameters ``[vehicle]``.
    limits : InputLimits
        Input limits ``[limits]`` (``effective_mass`` from ``[vehicle]``).
    ccc : CCCParams
        Controller parameters ``[ccc]``.
    rho : AbstractRhoModel
        Critical distance ``[rho]``.
    domain : Domain
        Verification domain ``[domain]``.
    gamma : Fraction
        Class-K gain ``alpha_c(b) = gamma b`` [1/s], ``(0, 1000]`` (``[cbf] gamma``).
    pcc : PCCSettings or None
        ``[pcc]`` settings, ``None`` when the section is absent.
    implementation : Implementation
        ``[implementation]`` (sampling, actuator lag, sensor error bounds, V2X data age);
        :attr:`Implementation.ideal` when the section is absent.
    """

    name: str
    path: Path | None = None
    source_text: str
    sha256: str = ""
    vehicle: VehicleParams = field(default_factory=VehicleParams)
    limits: InputLimits
    ccc: CCCParams
    rho: AbstractRhoModel
    domain: Domain
    gamma: Fraction
    pcc: PCCSettings | None = None
    implementation: Implementation = Implementation.ideal  # type: ignore[attr-defined]

    def __post_init__(self) -> None:
        digest = _sha256(self.source_text)
        if not self.sha256:
            set_exact(self, "sha256", digest)
        elif self.sha256 != digest:
            raise ConfigError(
                f"sha256 = {self.sha256!r}: does not match source_text (expected {digest}); "
                "leave sha256 empty to compute it"
            )
        set_exact(self, "gamma", check_positive(self.gamma, "gamma", "class-K gain, 1/s", at_most=1000))
        if self.path is not None and not isinstance(self.path, Path):
            set_exact(self, "path", Path(self.path))
        if getattr(self.rho, "user_formula", False):
            # a user formula: branch activity, definedness and continuity on D, decided exactly
            # (docs/verification.md#piecewise-rho); refused here so that every command, and
            # verify-certificate, sees the same verdict
            full = self.rho.full_model() if hasattr(self.rho, "full_model") else self.rho
            try:
                analysis = _rho_on_domain(full, self.domain)
            except FormulaError as err:
                raise FormulaError(f"[rho] formula = {getattr(self.rho, 'formula', '')!r}: {err}") from None
            # verify over the branches that matter on D: active, with interior points
            if hasattr(full, "on_domain") and tuple(analysis.keep) != tuple(full.branches()):
                set_exact(self, "rho", full.on_domain(analysis.keep))
            elif full is not self.rho:
                set_exact(self, "rho", full)


@functools.lru_cache(maxsize=256)
def _rho_on_domain(rho: AbstractRhoModel, domain: Domain):
    from .rho_domain import analyse_rho_on_domain

    return analyse_rho_on_domain(rho, domain)


def _sha256(text: str) -> str:
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


# ---------------------------------------------------------------------------------------
# schema
# ---------------------------------------------------------------------------------------
@dataclass(frozen=True)
class _Key:
    kind: str  # "number" | "limit" | "range" | "string" | "variant"
    meaning: str
    example: str
    required: bool = True


_INF_HINT = "use inf for no limit"

_SCHEMA: dict[str, dict[str, _Key]] = {
    "vehicle": {
        "mass": _Key("number", "truck mass m, kg", "9000.0", False),
        "effective_mass": _Key("number", "m_eff = m + I/R^2, kg", "9157.0", False),
        "tire_radius": _Key("number", "tire radius R, m", "0.5", False),
        "rolling_resistance": _Key("number", "rolling resistance gamma_r, -", "0.006", False),
        "air_drag": _Key("number", "air drag k_air, kg/m", "3.84", False),
        "gravity": _Key("number", "gravity g, m/s^2", "9.81", False),
    },
    "limits": {
        "max_decel": _Key("limit", "u_low, largest deceleration, m/s^2", "3.0"),
        "max_accel": _Key("limit", "u_up, largest acceleration, m/s^2", "2.0"),
        "max_power": _Key("limit", "P, powertrain power, W", "93000.0"),
    },
    "ccc": {
        "variant": _Key("variant", "CCC law variant", '"tapered"', False),
        "h_st": _Key("number", "stopping distance, m", "5.0"),
        "kappa": _Key("number", "range-policy gradient, 1/s", "0.8"),
        "v_max": _Key("number", "speed limit vbar, m/s", "32.0"),
        "alpha": _Key("number", "gain on the range-policy speed error, 1/s", "0.2"),
        "beta": _Key("number", "gain on the relative-speed error, 1/s", "0.5"),
        "alpha_cc": _Key("number", "cruise gain beyond h_CC, 1/s", "0.7", False),
        "delta": _Key("number", "taper length h_CC - h_go, m (tapered only)", "20.0", False),
    },
    "rho": {
        "model": _Key("string", "critical-distance model name, see `cbfcert models`",
                      '"time-headway"'),
    },
    "domain": {
        "v": _Key("range", "truck speed range, m/s", "[0.0, 32.0]"),
        "v1": _Key("range", "preceding-vehicle speed range, m/s", "[0.0, 32.0]"),
        "a1": _Key("range", "preceding-vehicle acceleration range, m/s^2", "[-3.0, 2.0]"),
        "closing_max": _Key("limit", "bound on |v - v1|, m/s", "5.0", False),
    },
    "cbf": {
        "gamma": _Key("number", "class-K gain, alpha_c(b) = gamma b, 1/s", "0.5"),
    },
    "pcc": {
        "v_min": _Key("number", "lowest PCC speed, m/s", "2.5", False),
        "u_dr_max": _Key("number", "largest drive acceleration, m/s^2", "2.0", False),
        "u_br_max": _Key("number", "largest braking deceleration, m/s^2", "4.0", False),
    },
    "implementation": {
        key: _Key("number", f"{meaning}, {unit}", "0.1" if key in ("dt_c", "tau_a") else "0.0", False)
        for key, (meaning, unit, _most) in IMPLEMENTATION_KEYS.items()
    },
}
_OPTIONAL_SECTIONS = {"vehicle", "pcc", "implementation"}
_SECTION_ORDER = ("vehicle", "limits", "ccc", "rho", "domain", "cbf", "pcc", "implementation")

_FRACTION_TEXT = re.compile(r"^\s*[+-]?\d+\s*/\s*\d+\s*$")
_BARE_KEY = re.compile(r"^[A-Za-z0-9_-]+$")


def _show(value: object) -> str:
    """A value as TOML text (how the user wrote it), for messages."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, Fraction):
        text = fraction_str(value)
        if len(text) > 40:  # never thousands of digits in a message
            try:
                return f"{float(value):.6g}"
            except OverflowError:
                return "1e+308 or more" if value > 0 else "-1e+308 or less"
        return text
    if isinstance(value, str):
        return json.dumps(value if len(value) <= 200 else value[:197] + "...", ensure_ascii=False)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_show(x) for x in value) + "]"
    if isinstance(value, Mapping):
        return "{" + ", ".join(f"{k} = {_show(x)}" for k, x in value.items()) + "}"
    return str(value)


def _in(err: CbfcertError, prefix: str) -> CbfcertError:
    """``err`` (same type) with message ``"<prefix> <message>"`` (prefix like ``[ccc]``)."""
    new = err.with_context(prefix)
    Exception.__init__(new, f"{prefix} {err}")
    return new


def _suggest(word: str, options: list[str]) -> str:
    close = difflib.get_close_matches(word, options, n=3, cutoff=0.7)
    return f"; did you mean {', '.join(repr(c) for c in close)}?" if close else ""


def _home_of(key: str, *, besides: str | None = None) -> str:
    """Hint when a key belongs to another section."""
    homes = [s for s, keys in _SCHEMA.items() if key in keys and s != besides]
    return f"; {key} belongs in [{homes[0]}]" if homes else ""


def _check_keys(section: str, table: Mapping[str, Any], allowed: list[str]) -> None:
    for key in table:
        if key not in allowed:
            hint = _home_of(key, besides=section) or _suggest(key, allowed)
            if key in _SCHEMA and not hint:
                hint = f"; [{key}] is a section: start it with its own header line [{key}]"
            raise ConfigError(
                f"[{section}] {key} = {_show(table[key])}: unknown key{hint} "
                f"(keys of [{section}]: {', '.join(allowed)})"
            )


def _number(section: str, key: str, value: object, meaning: str) -> object:
    """Type check; returns the raw TOML number (so messages show the file's text) or a Fraction."""
    if isinstance(value, str) and _FRACTION_TEXT.match(value):
        try:
            return to_fraction(value.replace(" ", ""), key)
        except ConfigError:  # "1/0"
            raise ConfigError(
                f"[{section}] {key} = {_show(value)}: not a number: an exact rational \"p/q\" "
                f"needs q != 0 ({meaning})") from None
    if is_number(value):
        return value
    spec = _SCHEMA.get(section, {}).get(key)
    example = f"; write e.g. {key} = {spec.example}" if spec is not None else ""
    raise ConfigError(
        f"[{section}] {key} = {_show(value)}: must be a number ({meaning}), not a "
        f"{_toml_type(value)}{example} (an exact rational may be written as a string \"p/q\")"
    )


def _toml_type(value: object) -> str:
    if isinstance(value, bool):
        return "boolean"
    if isinstance(value, str):
        return "string"
    if isinstance(value, (list, tuple)):
        return "list"
    if isinstance(value, Mapping):
        return "table"
    return type(value).__name__


def _typed(section: str, key: str, value: object) -> object:
    spec = _SCHEMA[section][key]
    if spec.kind == "number":
        return _number(section, key, value, spec.meaning)
    if spec.kind == "limit":
        if isinstance(value, float) and value == math.inf:
            return value
        return _number(section, key, value, spec.meaning + "; " + _INF_HINT)
    if spec.kind == "range":
        if not isinstance(value, list) or len(value) != 2:
            raise ConfigError(
                f"[{section}] {key} = {_show(value)}: must be a range [lo, hi] of two numbers "
                f"({spec.meaning}); write e.g. {key} = {spec.example}"
            )
        return [_number(section, key, x, spec.meaning) for x in value]
    if spec.kind in ("string", "variant"):
        if not isinstance(value, str):
            raise ConfigError(
                f"[{section}] {key} = {_show(value)}: must be a string ({spec.meaning}); "
                f"write e.g. {key} = {spec.example}"
            )
        if spec.kind == "variant":
            names = [x.value for x in CCCVariant]
            if value not in names:
                raise ConfigError(
                    f"[{section}] {key} = {_show(value)}: must be one of "
                    f"{', '.join(repr(n) for n in names)}{_suggest(value, names)}"
                )
        return value
    raise AssertionError(spec.kind)  # pragma: no cover


def _section(doc: Mapping[str, Any], section: str) -> dict[str, Any] | None:
    if section not in doc:
        if section in _OPTIONAL_SECTIONS:
            return None
        required = [f"{k} = {s.example}" for k, s in _SCHEMA[section].items() if s.required]
        raise ConfigError(
            f"[{section}]: missing required section; add it with at least: "
            + "; ".join(required)
        )
    table = doc[section]
    if not isinstance(table, dict):
        raise ConfigError(
            f"{section} = {_show(table)}: must be a table; write a section [{section}] "
            "with its keys below it"
        )
    return table


def _get(section: str, table: Mapping[str, Any], out: dict[str, object], key: str,
         name: str | None = None) -> None:
    """Type-check ``table[key]`` into ``out[name or key]``; a missing required key raises."""
    spec = _SCHEMA[section][key]
    if key in table:
        out[name or key] = _typed(section, key, table[key])
    elif spec.required:
        raise ConfigError(
            f"[{section}] {key}: missing required key ({spec.meaning}); add e.g. "
            f"{key} = {spec.example}"
        )


# ---------------------------------------------------------------------------------------
# parsing
# ---------------------------------------------------------------------------------------
def load_config(path: str | Path) -> Config:
    """Read and validate a parameter file.

    Parameters
    ----------
    path : str or Path
        The TOML file, or the bare name of a shipped preset or example (``"track"``,
        ``"highway"``, ``"touching_zero"``; ``cbfcert presets`` lists them) when no file of
        that name exists.

    Returns
    -------
    Config

    Raises
    ------
    ConfigError
        If the file cannot be read or breaks the schema (the message names the file).
    """
    from controllers.files import read_text_file

    from .shipped import resolve_parameter_file

    from .shipped import shipped_files

    p = resolve_parameter_file(path)
    label = str(path)
    if not p.exists():
        names = ", ".join(f.name for f in shipped_files())
        raise ConfigError(f"{label}: cannot read the parameter file (no such file); check the path, or give the "
                          f"name of a shipped preset or example ({names}; see cbfcert presets)")
    text = read_text_file(p, "parameter file", error=ConfigError)
    return _parse(text, label=label, path=p)


def parse_config(text: str, *, source: str = "<string>") -> Config:
    """Validate parameter-file text.

    Parameters
    ----------
    text : str
        TOML text.
    source : str
        Name used in error messages (a file name, ``"<string>"``).

    Returns
    -------
    Config
        With ``path = None``.
    """
    return _parse(text, label=source, path=None)


def _parse(text: str, *, label: str, path: Path | None) -> Config:
    try:
        return _build(text, label=label, path=path)
    except CbfcertError as err:
        raise err.with_context(label) from None


def _build(text: str, *, label: str, path: Path | None) -> Config:
    from controllers.files import parse_toml_text

    try:
        doc = parse_toml_text(text, "", error=ConfigError)
    except ConfigError as err:  # the caller prefixes the file name
        raise ConfigError(str(err).removeprefix(": ")) from None

    for key, value in doc.items():
        if key == "name":
            continue
        if key not in _SCHEMA:
            if isinstance(value, dict):
                raise ConfigError(
                    f"[{key}]: unknown section{_suggest(key, list(_SCHEMA))} "
                    f"(sections: {', '.join('[' + s + ']' for s in _SECTION_ORDER)})"
                )
            hint = _home_of(key) or _suggest(key, ["name"])
            raise ConfigError(
                f"{key} = {_show(value)}: unknown top-level key{hint} (only name = \"...\" "
                "goes above the first [section])"
            )

    name = doc.get("name")
    if name is None:
        name = path.stem if path is not None else "unnamed"
    elif not isinstance(name, str):
        raise ConfigError(f"name = {_show(name)}: must be a string; write e.g. name = \"highway\"")
    else:  # it names the output directory out/<name>: never a path
        from controllers.files import check_file_name

        check_file_name(name)

    # [vehicle]
    table = _section(doc, "vehicle") or {}
    _check_keys("vehicle", table, list(_SCHEMA["vehicle"]))
    kw: dict[str, object] = {}
    for key in _SCHEMA["vehicle"]:
        _get("vehicle", table, kw, key)
    try:
        vehicle = VehicleParams(**kw)  # type: ignore[arg-type]
    except CbfcertError as err:
        raise _in(err, "[vehicle]") from None

    # [limits]
    table = _section(doc, "limits")
    assert table is not None
    _check_keys("limits", table, list(_SCHEMA["limits"]))
    kw = {}
    _get("limits", table, kw, "max_decel", "u_low")
    _get("limits", table, kw, "max_accel", "u_up")
    _get("limits", table, kw, "max_power", "max_power")
    try:
        limits = InputLimits(effective_mass=vehicle.effective_mass, **kw)  # type: ignore[arg-type]
    except CbfcertError as err:
        raise _in(err, "[limits]") from None

    # [ccc]
    table = _section(doc, "ccc")
    assert table is not None
    _check_keys("ccc", table, list(_SCHEMA["ccc"]))
    kw = {}
    for key in _SCHEMA["ccc"]:
        _get("ccc", table, kw, key)
    variant = kw.get("variant", CCCVariant.TAPERED.value)
    if variant == CCCVariant.TAPERED.value:
        for key in ("alpha_cc", "delta"):
            if key not in kw:
                raise ConfigError(
                    f"[ccc] {key}: missing required key for variant = \"tapered\" "
                    f"({_SCHEMA['ccc'][key].meaning}); add e.g. {key} = {_SCHEMA['ccc'][key].example}"
                )
    elif "delta" in kw:
        raise ConfigError(
            f"[ccc] delta = {_show(table['delta'])}: only used by variant = \"tapered\" "
            f"(taper length), not by variant = {_show(variant)}; remove it or set "
            "variant = \"tapered\""
        )
    try:
        ccc = CCCParams(**kw)  # type: ignore[arg-type]
    except CbfcertError as err:
        raise _in(err, "[ccc]") from None

    # [rho]
    table = _section(doc, "rho")
    assert table is not None
    if "model" not in table:
        raise ConfigError(
            "[rho] model: missing required key (critical-distance model name); add e.g. "
            'model = "time-headway" and its parameters (`cbfcert models` lists them)'
        )
    model = _typed("rho", "model", table["model"])
    mapping = {k: x for k, x in table.items() if k != "model"}
    try:
        rho = _make_rho(str(model), mapping)
    except UnknownNameError as err:  # a wrong name in a file is a ConfigError like the rest
        raise ConfigError(f"[rho] {err}") from None
    except CbfcertError as err:
        raise _in(err, "[rho]") from None

    # [domain]
    table = _section(doc, "domain")
    assert table is not None
    _check_keys("domain", table, list(_SCHEMA["domain"]))
    kw = {}
    for key in _SCHEMA["domain"]:
        _get("domain", table, kw, key)
    try:
        domain = Domain(**kw)  # type: ignore[arg-type]
    except CbfcertError as err:
        raise _in(err, "[domain]") from None

    # [cbf]
    table = _section(doc, "cbf")
    assert table is not None
    _check_keys("cbf", table, list(_SCHEMA["cbf"]))
    kw = {}
    _get("cbf", table, kw, "gamma")
    try:
        gamma = check_positive(kw["gamma"], "gamma", "class-K gain, alpha_c(b) = gamma b, 1/s",
                               at_most=1000)
    except CbfcertError as err:
        raise _in(err, "[cbf]") from None

    # [pcc]
    table = _section(doc, "pcc")
    pcc = None
    if table is not None:
        _check_keys("pcc", table, list(_SCHEMA["pcc"]))
        kw = {}
        for key in _SCHEMA["pcc"]:
            _get("pcc", table, kw, key)
        try:
            pcc = PCCSettings(**kw)  # type: ignore[arg-type]
        except CbfcertError as err:
            raise _in(err, "[pcc]") from None

    implementation = _implementation_table(doc)

    return Config(
        name=name, path=path, source_text=text, sha256=_sha256(text), vehicle=vehicle,
        limits=limits, ccc=ccc, rho=rho, domain=domain, gamma=gamma, pcc=pcc,
        implementation=implementation,
    )


def _implementation_table(doc: Mapping[str, Any]) -> Implementation:
    """``[implementation]`` (optional): docs/implementation.md; absent = the ideal loop."""
    table = _section(doc, "implementation")
    if table is None:
        return Implementation.ideal  # type: ignore[attr-defined]
    _check_keys("implementation", table, list(_SCHEMA["implementation"]))
    kw: dict[str, object] = {}
    for key in _SCHEMA["implementation"]:
        _get("implementation", table, kw, key)
    try:
        return Implementation(**kw)  # type: ignore[arg-type]
    except CbfcertError as err:
        raise _in(err, "[implementation]") from None


def _make_rho(model: str, mapping: dict[str, Any]) -> AbstractRhoModel:
    import rho_models

    return rho_models.make_rho_model(model, mapping)


# ---------------------------------------------------------------------------------------
# canonical writer
# ---------------------------------------------------------------------------------------
_INF = math.inf


def _num_text(x: Fraction) -> str:
    """Exact TOML text of a rational: an integer, a decimal float, or a ``"p/q"`` string."""
    if x.denominator == 1:
        return str(x.numerator)
    f = float(x)
    if math.isfinite(f):
        r = repr(f)
        if Fraction(r) == x:
            return r
    return json.dumps(fraction_str(x))


def _value_text(value: object) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if value is _INF or (isinstance(value, float) and value == math.inf):
        return "inf"
    if isinstance(value, str):
        return json.dumps(value, ensure_ascii=False)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_value_text(x) for x in value) + "]"
    if is_number(value):
        return _num_text(to_fraction(value))
    raise ConfigError(f"cannot write {value!r} ({type(value).__name__}) as a TOML value")


def _key_text(key: str) -> str:
    return key if _BARE_KEY.match(key) else json.dumps(key, ensure_ascii=False)


def _rho_table(rho: AbstractRhoModel) -> dict[str, Any]:
    """The ``[rho]`` table of a model (``model`` then its parameters)."""
    out: dict[str, Any] = {"model": rho.name}
    to_mapping = getattr(rho, "to_mapping", None)
    params = to_mapping() if callable(to_mapping) else rho.parameter_values()
    for key, value in params.items():
        if key == "model":
            continue
        out[key] = _plain(value)
    return out


def _plain(value: object) -> Any:
    """Model parameter values as TOML-writable data (Fractions stay exact)."""
    if value is None:
        return _INF
    if isinstance(value, Mapping):
        return {str(k): _plain(x) for k, x in value.items()}
    if isinstance(value, (list, tuple)):
        if all(isinstance(x, tuple) and len(x) == 2 and isinstance(x[0], str) for x in value) \
                and value:
            return {k: _plain(x) for k, x in value}  # tuple of (name, value) pairs
        return [_plain(x) for x in value]
    if isinstance(value, (str, bool)) or is_number(value):
        return value
    try:
        return to_fraction(value)
    except CbfcertError:
        return str(value)


def _document(config: Config) -> dict[str, Any]:
    """The configuration as nested plain data in the TOML layout (exact numbers, inf)."""
    vh = config.vehicle
    lim = config.limits
    ccc = config.ccc
    dom = config.domain

    def lim_value(x: Fraction | None) -> Any:
        return _INF if x is None else x

    doc: dict[str, Any] = {"name": config.name}
    doc["vehicle"] = {f.name: getattr(vh, f.name) for f in fields(vh)}
    doc["limits"] = {"max_decel": lim_value(lim.u_low), "max_accel": lim_value(lim.u_up),
                     "max_power": lim_value(lim.max_power)}
    c: dict[str, Any] = {"variant": ccc.variant.value, "h_st": ccc.h_st, "kappa": ccc.kappa,
                         "v_max": ccc.v_max, "alpha": ccc.alpha, "beta": ccc.beta,
                         "alpha_cc": ccc.alpha_cc}
    if ccc.variant is CCCVariant.TAPERED:
        c["delta"] = ccc.delta
    doc["ccc"] = c
    doc["rho"] = _rho_table(config.rho)
    d: dict[str, Any] = {"v": list(dom.v), "v1": list(dom.v1), "a1": list(dom.a1)}
    if dom.closing_max is not None:
        d["closing_max"] = dom.closing_max
    doc["domain"] = d
    doc["cbf"] = {"gamma": config.gamma}
    if config.pcc is not None:
        doc["pcc"] = {f.name: getattr(config.pcc, f.name) for f in fields(config.pcc)}
    if not config.implementation.is_ideal:  # absent = ideal: ideal configs keep their text
        doc["implementation"] = config.implementation.as_mapping()
    return doc


def _write_toml(doc: Mapping[str, Any]) -> str:
    lines: list[str] = []
    for key, value in doc.items():
        if not isinstance(value, Mapping):
            lines.append(f"{_key_text(key)} = {_value_text(value)}")

    def table(header: str, tab: Mapping[str, Any]) -> None:
        lines.append("")
        lines.append(f"[{header}]")
        subs = []
        for k, x in tab.items():
            if isinstance(x, Mapping):
                subs.append((k, x))
            else:
                lines.append(f"{_key_text(k)} = {_value_text(x)}")
        for k, x in subs:
            table(f"{header}.{_key_text(k)}", x)

    for key, value in doc.items():
        if isinstance(value, Mapping):
            table(_key_text(key), value)
    return "\n".join(lines) + "\n"


def config_to_toml(config: Config) -> str:
    """Canonical TOML text of a configuration (parses back to an equal configuration)."""
    return _write_toml(_document(config))


# ---------------------------------------------------------------------------------------
# overrides, JSON
# ---------------------------------------------------------------------------------------
_OVERRIDES: dict[str, tuple[str, str]] = {
    **{k: ("ccc", k) for k in _SCHEMA["ccc"]},
    **{k: ("vehicle", k) for k in _SCHEMA["vehicle"]},
    **{k: ("limits", k) for k in _SCHEMA["limits"]},
    "u_low": ("limits", "max_decel"),
    "u_up": ("limits", "max_accel"),
    **{k: ("domain", k) for k in _SCHEMA["domain"]},
    "gamma": ("cbf", "gamma"),
    **{k: ("pcc", k) for k in _SCHEMA["pcc"]},
    **{k: ("implementation", k) for k in _SCHEMA["implementation"]},
}


def config_document(config: Config) -> dict[str, Any]:
    """The configuration as nested plain data in the TOML layout: ``{"ccc": {"kappa":
    Fraction(3, 5), ...}, "domain": {"v": [lo, hi], ...}, ...}`` (exact numbers,
    ``math.inf`` for no limit). A fresh copy: changing it does not change ``config``.
    :func:`config_from_document` turns an edited copy back into a validated
    configuration (``cbfcert sweep --over table.key=...`` edits it generically)."""
    import copy

    return copy.deepcopy(_document(config))


def config_from_document(doc: Mapping[str, Any], *, label: str) -> Config:
    """The validated configuration of a document in the layout of :func:`config_document`
    (written as canonical TOML and parsed again, so every rule of the file applies and
    errors name ``label`` and the ``[section] key``)."""
    return _parse(_write_toml(doc), label=label, path=None)


def schema_kinds() -> dict[str, dict[str, str]]:
    """Every ``[table] key`` the parameter file knows (besides the rho model's own
    parameters) with its kind: ``number``, ``limit`` (a number or ``inf``), ``range``
    (``[lo, hi]``), ``string`` or ``variant``."""
    return {section: {key: spec.kind for key, spec in keys.items()} for section, keys in _SCHEMA.items()}


def override_names() -> list[str]:
    """The parameter names :func:`config_with` (and ``cbfcert sweep --over``) accepts, sorted."""
    return sorted([*_OVERRIDES, "name", "rho"])


def _override_value(value: object) -> Any:
    if value is None:
        return _INF
    if isinstance(value, CCCVariant):
        return value.value
    if isinstance(value, (list, tuple)):
        return [_override_value(x) for x in value]
    if isinstance(value, float) and value == math.inf:
        return _INF
    if is_number(value):
        return to_fraction(value)
    return value


def config_with(config: Config, **overrides: object) -> Config:
    """A copy of ``config`` with parameters replaced by name, re-validated.

    Parameters
    ----------
    config : Config
        The base configuration.
    **overrides
        By TOML key: ``[ccc]`` keys (``alpha=0.3``, ``kappa``, ``h_st``, ``variant``, ...),
        ``gamma``, ``[limits]`` keys (``max_decel``/``u_low``, ``max_accel``/``u_up``,
        ``max_power``; ``None`` = no limit), ``[domain]`` keys (``v=(0, 30)``,
        ``closing_max``), ``[vehicle]``, ``[pcc]`` and ``[implementation]`` keys
        (``dt_c``, ``tau_a``, ``e_h``, ``e_v``, ``e_v1``, ``sigma_v2x``, ``lag_window``;
        ``None`` for ``lag_window`` = chosen), ``name``, and ``rho`` (a model
        instance). Floats are taken by their decimal text.

    Returns
    -------
    Config
        With ``source_text`` the canonical TOML of the result (so ``sha256`` identifies
        it) and ``path = None``.

    Raises
    ------
    ConfigError
        Unknown override name, or a value that breaks a rule.
    """
    doc = _document(config)
    for name, value in overrides.items():
        if name == "name":
            doc["name"] = value
        elif name == "rho":
            if not isinstance(value, AbstractRhoModel):
                raise ConfigError(
                    f"rho = {value!r}: must be a critical-distance model instance "
                    "(rho_models.make_rho_model(name, mapping))"
                )
            doc["rho"] = _rho_table(value)
        elif name == "lag_window" and value is None:  # None = chosen by the tool: no key
            doc.get("implementation", {}).pop("lag_window", None)
        elif name in _OVERRIDES:
            section, key = _OVERRIDES[name]
            doc.setdefault(section, {})[key] = _override_value(value)
            if section == "ccc" and key == "variant" and doc["ccc"]["variant"] != "tapered":
                doc["ccc"].pop("delta", None)
            if section == "ccc" and key == "variant" and doc["ccc"]["variant"] == "tapered":
                doc["ccc"].setdefault("delta", config.ccc.delta)
        else:
            known = sorted([*_OVERRIDES, "name", "rho"])
            raise ConfigError(
                f"config_with({name}=...): unknown parameter{_suggest(name, known)} "
                f"(known: {', '.join(known)})"
            )
    if "implementation" in doc:  # one canonical key order, whatever order the overrides came in
        table = doc["implementation"]
        doc["implementation"] = {k: table[k] for k in (*IMPLEMENTATION_KEYS, *table) if k in table}
    text = _write_toml(doc)

    def shown(x: object) -> str:
        return x.name if isinstance(x, AbstractRhoModel) else _show(_override_value(x))

    base = config.path if config.path is not None else config.name
    label = f"{base} (with {', '.join(f'{k}={shown(x)}' for k, x in overrides.items())})"
    return _parse(text, label=label, path=None)


def _json_value(value: Any) -> Any:
    if value is _INF or (isinstance(value, float) and value == math.inf):
        return None
    if isinstance(value, Mapping):
        return {k: _json_value(x) for k, x in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_value(x) for x in value]
    if isinstance(value, bool) or isinstance(value, str):
        return value
    if is_number(value):
        return fraction_str(to_fraction(value))
    return str(value)


def config_to_dict(config: Config) -> dict[str, Any]:
    """JSON-able form: the TOML layout with exact numbers as strings (``"3/5"``).

    ``null`` stands for an absent limit or bound (TOML ``inf``). Also carries ``path``
    (or ``null``) and ``sha256`` of the source text, and ``rho_expression`` (sympy text).
    """
    doc = _json_value(_document(config))
    doc.setdefault("pcc", None)
    doc["path"] = None if config.path is None else str(config.path)
    doc["sha256"] = config.sha256
    doc["rho_expression"] = str(config.rho.expression())
    return doc
