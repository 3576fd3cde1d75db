"""Certified envelopes: the boundary between certified and falsified along parameter axes.

An *axis* is a ``section.key`` of a numeric parameter of the parameter file
(``domain.closing_max``, ``domain.v.hi``, ``domain.a1.lo``, ``rho.tau``, ``rho.T``,
``ccc.h_st``, ``ccc.kappa``, ``cbf.gamma``, ``limits.max_decel``, ...). Along one axis,
everything else fixed, :func:`certified_envelope` finds the extreme certified value in the chosen
direction, bracketed to a relative width by

* a **certified** value, with its certificate file (written by
  :func:`verify.certificate.write_certificate` and re-checked by
  :func:`verify.certificate.verify_certificate` before it is reported), and
* a **falsified** value, with its exact counterexample (re-checked with
  :func:`verify.falsifier.exact_margin`: margin < 0 in rational arithmetic).

An ``inconclusive`` engine answer is *undecided*: it never counts as certified or
falsified.

What is known about the certified set along an axis (:class:`AxisStructure`):

``monotone``
    The claim "the CBF margin ``m(h, v, v1, a1) >= 0`` for every state of ``C ∩ D`` and
    every ``a1`` of the domain" quantifies over a set that *shrinks* when the domain
    shrinks (``domain.v.lo`` up, ``domain.v.hi`` down, same for ``v1`` and ``a1``,
    ``domain.closing_max`` down): a subset of the states inherits the inequality, so the
    certified values form a half-line and the bracket *is* the envelope. ``cbf.gamma`` is
    monotone too (``m`` grows with ``gamma`` because ``b = h - rho >= 0`` on ``C``), and so
    are the input limits when Assumption 1 holds (``m`` is affine in the applied input
    with slope ``-rho_v < 0``, and a larger ``u_low`` or a smaller ``u_up``/power can only
    lower ``sat(u_CCC)``).
``interval``
    ``ccc.alpha``, ``ccc.beta``, ``ccc.alpha_cc``: ``u_CCC`` is affine in the gains and
    ``sat`` is monotone, so for each state the admissible gains form a half-space (the
    gain region is convex); along one of them the certified values form an interval.
    Between two certified values every value is certified; beyond a falsified value next
    to a certified one no value is.
``unknown``
    Everything else (``ccc.h_st``, ``ccc.kappa``, ``ccc.delta``, ``ccc.v_max``, the
    ``rho`` parameters): not known to be monotone. The axis is sampled, each certified
    /falsified transition is bisected, and only the evaluated values are claimed.

Runs are resumable: every evaluated point is appended (flushed, fsynced) to a JSON-lines
log whose first line names the configuration's SHA-256 and the axes; ``resume=True``
reuses it and refuses a log written for another configuration or other axes.
"""

from __future__ import annotations

import enum
import json
import math
import os
import time
from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path
from typing import Any, Callable, Sequence

from controllers.errors import CbfcertError, ConfigError
from controllers.exact import fraction_str, parse_fraction, to_fraction

__all__ = [
    "AxisStructure",
    "Axis",
    "parse_axis",
    "parse_setting",
    "axis_value",
    "with_value",
    "with_settings",
    "default_range",
    "parse_range_text",
    "short_decimal_between",
    "relative_width",
    "PointResult",
    "PointLog",
    "Evaluator",
    "Bracket",
    "EnvelopeRow",
    "EnvelopeResult",
    "certified_envelope",
    "value_text",
    "LOG_NAME",
]

LOG_NAME = "envelope.jsonl"
_LOG_SCHEMA = "cbfcert-envelope-log"

_CERTIFIED = ("certified", "certified-with-tolerance")


class AxisStructure(enum.Enum):
    """What is proven about the certified set along one axis (see the module text)."""

    MONOTONE = "monotone"
    INTERVAL = "interval"
    UNKNOWN = "unknown"


@dataclass(frozen=True, kw_only=True)
class Axis:
    """One searchable parameter.

    Attributes
    ----------
    key : str
        ``section.key`` (``domain.v.hi``, ``rho.T``, ...).
    unit : str
        Its unit (``m/s``, ``1/s``, ``m``, ...).
    structure : AxisStructure
        What is proven about the certified set along it.
    persists : str or None
        For ``monotone`` axes: ``"down"`` when certified at ``x`` implies certified at
        every smaller value, ``"up"`` for every larger value; ``None`` otherwise.
    why : str
        The argument (or the lack of one), in words, for the report.
    """

    key: str
    unit: str
    structure: AxisStructure
    persists: str | None
    why: str

    def __post_init__(self) -> None:
        if self.persists not in (None, "up", "down"):
            raise ConfigError(f"Axis {self.key}: persists = {self.persists!r}: must be 'up', 'down' or None")
        if (self.persists is None) != (self.structure is not AxisStructure.MONOTONE):
            raise ConfigError(f"Axis {self.key}: a monotone axis needs persists, the others none")


_SHRINK_WHY = ("a smaller domain D is a subset of the states the claim quantifies over "
               "(m >= 0 for every state of C ∩ D and every a1 of the domain), so a certified "
               "D certifies every D inside it")

_DOMAIN_AXES = {
    "domain.v.lo": ("m/s", "up"), "domain.v.hi": ("m/s", "down"),
    "domain.v1.lo": ("m/s", "up"), "domain.v1.hi": ("m/s", "down"),
    "domain.a1.lo": ("m/s^2", "up"), "domain.a1.hi": ("m/s^2", "down"),
    "domain.closing_max": ("m/s", "down"),
}
_SIMPLE = {  # section.key -> (config_with name, unit)
    "ccc.h_st": ("h_st", "m"), "ccc.kappa": ("kappa", "1/s"), "ccc.v_max": ("v_max", "m/s"),
    "ccc.alpha": ("alpha", "1/s"), "ccc.beta": ("beta", "1/s"), "ccc.alpha_cc": ("alpha_cc", "1/s"),
    "ccc.delta": ("delta", "m"), "cbf.gamma": ("gamma", "1/s"),
    "limits.max_decel": ("max_decel", "m/s^2"), "limits.max_accel": ("max_accel", "m/s^2"),
    "limits.max_power": ("max_power", "W"),
    "vehicle.effective_mass": ("effective_mass", "kg"),
    "domain.closing_max": ("closing_max", "m/s"),
}
_GAINS = ("ccc.alpha", "ccc.beta", "ccc.alpha_cc")
_LIMIT_PERSISTS = {"limits.max_decel": "up", "limits.max_accel": "down", "limits.max_power": "down",
                   "vehicle.effective_mass": "up"}

_KEY_HELP = ("keys: domain.v.lo, domain.v.hi, domain.v1.lo, domain.v1.hi, domain.a1.lo, domain.a1.hi, "
             "domain.closing_max, ccc.h_st, ccc.kappa, ccc.v_max, ccc.alpha, ccc.beta, ccc.alpha_cc, "
             "ccc.delta, cbf.gamma, limits.max_decel, limits.max_accel, limits.max_power, "
             "vehicle.effective_mass, rho.<parameter of the rho model>")


def _rho_params(config) -> dict[str, Any]:
    vals = dict(config.rho.parameter_values())
    if "params" in vals and "formula" in vals:  # expression model: the named parameters
        return {k: v for k, v in dict(vals["params"]).items()}
    return vals


def _assumption1_proven(config) -> bool:
    from .assumption1 import check_assumption1

    return check_assumption1(config.rho, config.domain).verdict.value == "proven"


def parse_axis(config, key: str) -> Axis:
    """The :class:`Axis` for ``key`` on ``config`` (its structure and unit).

    Raises
    ------
    ConfigError
        Unknown key (the message lists the keys), or a parameter that is not a number
        of this configuration (e.g. ``ccc.delta`` of a plain CCC).
    """
    if not isinstance(key, str) or "." not in key:
        raise ConfigError(f"--over {key!r}: must be section.key, e.g. domain.closing_max or rho.T ({_KEY_HELP})")
    key = key.strip()
    if key in _DOMAIN_AXES:
        unit, persists = _DOMAIN_AXES[key]
        return Axis(key=key, unit=unit, structure=AxisStructure.MONOTONE, persists=persists,
                    why=f"proven monotone: {_SHRINK_WHY}")
    if key.startswith("rho."):
        name = key[4:]
        params = _rho_params(config)
        if name not in params or isinstance(params[name], (str, bool)):
            numeric = sorted(k for k, v in params.items() if not isinstance(v, (str, bool)) and v is not None
                             and not isinstance(v, dict))
            raise ConfigError(
                f"--over {key}: rho model {config.rho.name!r} has no numeric parameter {name!r} "
                f"(its parameters: {', '.join('rho.' + n for n in numeric)})")
        unit = ""
        for spec in getattr(config.rho, "parameters", ()):
            if getattr(spec, "name", None) == name:
                unit = spec.unit or ""
        return Axis(key=key, unit=unit, structure=AxisStructure.UNKNOWN, persists=None,
                    why=("not known to be monotone: changing rho moves the safe set C and the "
                         "controller does not move with it; evaluated values only"))
    if key not in _SIMPLE:
        raise ConfigError(f"--over {key}: unknown or non-numeric parameter ({_KEY_HELP})")
    if key == "ccc.delta" and config.ccc.variant.value != "tapered":
        raise ConfigError(f"--over ccc.delta: only the tapered CCC has a taper length (this one is "
                          f"{config.ccc.variant.value!r})")
    unit = _SIMPLE[key][1]
    if key in _GAINS:
        return Axis(key=key, unit=unit, structure=AxisStructure.INTERVAL, persists=None,
                    why=("proven an interval: u_CCC is affine in (alpha, beta, alpha_cc) and sat is "
                         "monotone, so for each state the admissible gains form a half-space; the "
                         "certified gains are convex, along one gain an interval"))
    if key == "cbf.gamma":
        return Axis(key=key, unit=unit, structure=AxisStructure.MONOTONE, persists="up",
                    why="proven monotone: m = ... + gamma b with b = h - rho >= 0 on C, so m grows with gamma")
    if key in _LIMIT_PERSISTS:
        impl = config.implementation
        if key == "limits.max_decel" and (impl.dt_c > 0 or impl.tau_a > 0):
            # (R): the command age A > 0 and E's e_p range [-A u_up, A u_low] grows with u_low
            # (docs/implementation.md, step 1), so a larger braking limit also enlarges E
            return Axis(key=key, unit=unit, structure=AxisStructure.UNKNOWN, persists=None,
                        why=("not known to be monotone under the implementation: a larger braking limit lowers "
                             "sat(u_CCC) but enlarges the error box E (e_p up to A u_low); evaluated values only"))
        if _assumption1_proven(config):
            return Axis(key=key, unit=unit, structure=AxisStructure.MONOTONE, persists=_LIMIT_PERSISTS[key],
                        why=("proven monotone: Assumption 1 (rho_v > 0 on D) is proven, m is affine in the "
                             "applied input with slope -rho_v, and this direction can only lower "
                             "sat(u_CCC) (a larger braking limit, a smaller acceleration or power limit)"))
        return Axis(key=key, unit=unit, structure=AxisStructure.UNKNOWN, persists=None,
                    why="not known to be monotone: Assumption 1 is not proven on D; evaluated values only")
    return Axis(key=key, unit=unit, structure=AxisStructure.UNKNOWN, persists=None,
                why=("not known to be monotone: the range policy and the gains' schedule move with "
                     "this parameter; evaluated values only"))


def axis_value(config, key: str) -> Fraction | None:
    """The current value of ``key`` in ``config`` (``None`` for an absent bound)."""
    dom = config.domain
    if key.startswith("domain.") and key.count(".") == 2:
        _, name, end = key.split(".")
        rng = getattr(dom, name)
        return rng[0] if end == "lo" else rng[1]
    if key == "domain.closing_max":
        return dom.closing_max
    if key.startswith("rho."):
        x = _rho_params(config)[key[4:]]
        return None if x is None else to_fraction(x, key)
    name = _SIMPLE[key][0]
    if key == "cbf.gamma":
        return config.gamma
    if key.startswith("limits."):
        return {"max_decel": config.limits.u_low, "max_accel": config.limits.u_up,
                "max_power": config.limits.max_power}[name]
    if key.startswith("vehicle."):
        return to_fraction(getattr(config.vehicle, name), key)
    return to_fraction(getattr(config.ccc, name), key)


def with_value(config, key: str, value: Fraction):
    """``config`` with parameter ``key`` (``section.key``) set to the exact ``value``."""
    from .config import config_with

    value = to_fraction(value, key)
    dom = config.domain
    if key.startswith("domain.") and key.count(".") == 2:
        _, name, end = key.split(".")
        if name not in ("v", "v1", "a1") or end not in ("lo", "hi"):
            raise ConfigError(f"{key}: unknown domain range end (domain.v.lo, domain.v1.hi, domain.a1.lo, ...)")
        lo, hi = getattr(dom, name)
        return config_with(config, **{name: (value, hi) if end == "lo" else (lo, value)})
    if key.startswith("rho."):
        import rho_models

        vals = dict(config.rho.parameter_values())
        pname = key[4:]
        if "params" in vals and "formula" in vals:
            params = dict(vals["params"])
            params[pname] = value
            vals = {"formula": vals["formula"], "params": params}
        else:
            vals[pname] = value
        try:
            rho = rho_models.make_rho_model(config.rho.name, vals)
        except CbfcertError as err:
            raise ConfigError(f"{key} = {fraction_str(value)}: {err}") from None
        return config_with(config, rho=rho)
    if key not in _SIMPLE:
        raise ConfigError(f"{key}: unknown parameter ({_KEY_HELP})")
    return config_with(config, **{_SIMPLE[key][0]: value})


def parse_setting(text: str) -> tuple[str, str]:
    """``KEY=VALUE`` of ``--set`` (``rho.model=time-headway``, ``domain.closing_max=1``)."""
    if not isinstance(text, str) or "=" not in text:
        raise ConfigError(f"--set {text!r}: must be KEY=VALUE, e.g. domain.closing_max=1 or rho.model=time-headway")
    key, _, value = text.partition("=")
    key, value = key.strip(), value.strip()
    if not key or not value:
        raise ConfigError(f"--set {text!r}: must be KEY=VALUE with both sides non-empty")
    return key, value


def with_settings(config, settings: Sequence[tuple[str, str]]):
    """Apply ``--set`` pairs in order. ``rho.model=NAME`` switches the critical-distance
    family (its parameters come from the ``rho.*`` settings that follow, missing ones from
    the current model when it has them)."""
    import rho_models

    settings = list(settings)
    i = 0
    while i < len(settings):
        key, raw = settings[i]
        if key == "rho.model":
            params: dict[str, Any] = {}
            j = i + 1
            while j < len(settings) and settings[j][0].startswith("rho.") and settings[j][0] != "rho.model":
                params[settings[j][0][4:]] = parse_fraction(settings[j][1], settings[j][0])
                j += 1
            cls = rho_models.get_rho_model(raw)
            names = [f for f in getattr(cls, "__dataclass_fields__", {})]
            old = _rho_params(config)
            for n in names:
                if n not in params and n in old:
                    params[n] = old[n]
            try:
                rho = rho_models.make_rho_model(raw, params)
            except CbfcertError as err:
                raise ConfigError(f"--set rho.model={raw}: {err}") from None
            from .config import config_with

            config = config_with(config, rho=rho)
            i = j
            continue
        if key in ("domain.closing_max", "limits.max_decel", "limits.max_accel", "limits.max_power") \
                and raw.lower() == "inf":
            from .config import config_with

            config = config_with(config, **{_SIMPLE[key][0]: None})
        else:
            parse_axis(config, key)  # a clear error for an unknown key
            config = with_value(config, key, parse_fraction(raw, key))
        i += 1
    return config


def default_range(config, axis: Axis) -> tuple[Fraction, Fraction]:
    """The search range when none is given.

    Domain ends ``v``/``v1``: from the current end to 1 % of the range short of the other
    end (the range must stay non-empty); ``domain.closing_max``: ``(0, largest |v - v1| of the domain]``;
    ``domain.a1.lo``/``hi``: between 0 and the current end; everything else
    ``[x/4, 4x]`` around the current value ``x > 0`` (``[0, 1]`` when ``x = 0``).
    """
    dom = config.domain
    key = axis.key
    if key.startswith("domain.") and key.count(".") == 2:
        _, name, end = key.split(".")
        lo, hi = getattr(dom, name)
        if name == "a1":
            return (lo, Fraction(0)) if end == "lo" else (Fraction(0), hi)
        gap = (hi - lo) / 100  # the range must stay non-empty
        return (lo, hi - gap) if end == "lo" else (lo + gap, hi)
    if key == "domain.closing_max":
        widest = max(dom.v[1] - dom.v1[0], dom.v1[1] - dom.v[0])
        return (widest / 1000, widest)
    x = axis_value(config, key)
    if x is None:
        raise ConfigError(f"--over {key}: the parameter is unbounded (inf) here; give --range lo:hi")
    if x == 0:
        return (Fraction(0), Fraction(1))
    a, b = sorted((x / 4, 4 * x))
    return (a, b)


def parse_range_text(text: str) -> tuple[str | None, Fraction, Fraction]:
    """``lo:hi`` or ``KEY=lo:hi`` (exact decimals or ``p/q``)."""
    key = None
    body = text
    if "=" in text:
        key, _, body = text.partition("=")
        key = key.strip()
    parts = body.split(":")
    if len(parts) != 2:
        raise ConfigError(f"--range {text!r}: must be lo:hi or KEY=lo:hi, e.g. --range 0.5:4")
    lo, hi = parse_fraction(parts[0], "--range lo"), parse_fraction(parts[1], "--range hi")
    if not lo < hi:
        raise ConfigError(f"--range {text!r}: empty range, must have lo < hi; write the smaller end first")
    return key, lo, hi


def value_text(x: Fraction) -> str:
    """Exact text of a value: terminating decimal if there is one, else ``p/q``."""
    from .sweep import value_text as _vt

    return _vt(x)


def short_decimal_between(a: Fraction, b: Fraction) -> Fraction:
    """The decimal with the fewest digits in the middle half of ``[a, b]`` (a readable midpoint)."""
    if a > b:
        a, b = b, a
    lo, hi = a + (b - a) / 4, b - (b - a) / 4
    for k in range(-6, 40):
        scale = Fraction(10) ** k
        x = Fraction(math.ceil(lo * scale)) / scale
        if x <= hi:
            return x
    return (a + b) / 2


def relative_width(c: Fraction, f: Fraction) -> Fraction:
    """``|c - f| / max(|c|, |f|)`` (dimensionless)."""
    den = max(abs(c), abs(f))
    return Fraction(0) if den == 0 else abs(c - f) / den


# ---------------------------------------------------------------------------------------
# evaluated points and their log
# ---------------------------------------------------------------------------------------
def _point_key(values: dict[str, Fraction]) -> str:
    return ",".join(f"{k}={value_text(values[k])}" for k in sorted(values))


@dataclass(frozen=True, kw_only=True)
class PointResult:
    """The engine's answer at one point.

    Attributes
    ----------
    values : dict of str to Fraction
        The axis values of the point.
    verdict : str
        ``certified``, ``certified-with-tolerance``, ``falsified`` or ``inconclusive``.
    seconds : float
        Engine wall time [s].
    certificate : str or None
        Certificate file (certified points).
    counterexample : dict or None
        ``{h, v, v1, a1, margin}`` as exact strings (falsified points).
    config_sha256 : str
        SHA-256 of the configuration evaluated (canonical TOML).
    time_budget : float
        Engine budget used [s].
    """

    values: dict
    verdict: str
    seconds: float
    certificate: str | None = None
    counterexample: dict | None = None
    config_sha256: str = ""
    time_budget: float = 0.0

    @property
    def certified(self) -> bool:
        return self.verdict in _CERTIFIED

    @property
    def falsified(self) -> bool:
        return self.verdict == "falsified"

    def to_json(self) -> dict[str, Any]:
        return {"key": _point_key(self.values), "point": {k: value_text(v) for k, v in sorted(self.values.items())},
                "verdict": self.verdict, "seconds": round(self.seconds, 4), "certificate": self.certificate,
                "counterexample": self.counterexample, "config_sha256": self.config_sha256,
                "time_budget": self.time_budget}

    @classmethod
    def from_json(cls, rec: dict) -> "PointResult":
        return cls(values={k: parse_fraction(v, k) for k, v in rec["point"].items()}, verdict=rec["verdict"],
                   seconds=float(rec.get("seconds", 0.0)), certificate=rec.get("certificate"),
                   counterexample=rec.get("counterexample"), config_sha256=rec.get("config_sha256", ""),
                   time_budget=float(rec.get("time_budget", 0.0)))


class PointLog:
    """A JSON-lines log of evaluated points, durable per line, keyed by the configuration
    hash and the axes in its first line.

    Parameters
    ----------
    path : Path
        The log file.
    header : dict
        Identity of the run: ``config_sha256``, ``axes`` (and anything else that must
        match on resume).
    resume : bool
        Reuse an existing log (refused if its header differs).
    overwrite : bool
        Start afresh even if the log holds points.
    """

    def __init__(self, path: Path, header: dict, *, resume: bool = False, overwrite: bool = False) -> None:
        if resume and overwrite:
            raise ConfigError("--resume and --overwrite: choose one")
        self.path = Path(path)
        self.header = {"log": _LOG_SCHEMA, **header}
        self.records: dict[str, PointResult] = {}
        self.path.parent.mkdir(parents=True, exist_ok=True)
        exists = self.path.exists() and self.path.stat().st_size > 0
        if exists and not resume and not overwrite:
            raise ConfigError(f"{self.path}: already holds evaluated points; pass --resume to continue "
                              f"that run or --overwrite to start again")
        if exists and resume:
            self._read()
        else:
            self.path.write_text(json.dumps(self.header, sort_keys=True) + "\n", encoding="utf-8")

    def _read(self) -> None:
        data = self.path.read_bytes()
        end = data.rfind(b"\n") + 1  # a line counts once its newline is written
        lines = [ln for ln in data[:end].split(b"\n") if ln.strip()]
        if end < len(data):
            with self.path.open("r+b") as fh:
                fh.truncate(end)
        try:
            head = json.loads(lines[0]) if lines else None
        except ValueError:
            head = None
        if not isinstance(head, dict) or head.get("log") != _LOG_SCHEMA:
            raise ConfigError(f"{self.path}: not an envelope/repair log (first line is not its header); "
                              "use another --out or --overwrite")
        for k, v in self.header.items():
            if head.get(k) != v:
                raise ConfigError(
                    f"{self.path}: --resume refused: the log was written for {k} = {head.get(k)!r}, "
                    f"this run has {k} = {v!r}; use another --out, or --overwrite to start again")
        for lineno, ln in enumerate(lines[1:], start=2):
            try:
                rec = json.loads(ln)
                pr = PointResult.from_json(rec)
            except (ValueError, KeyError, CbfcertError):
                raise ConfigError(f"{self.path}: line {lineno} is not a point record; restore it or remove "
                                  "the line") from None
            self.records[_point_key(pr.values)] = pr

    def get(self, values: dict[str, Fraction]) -> PointResult | None:
        return self.records.get(_point_key(values))

    def add(self, pr: PointResult) -> None:
        line = json.dumps(pr.to_json(), sort_keys=True, separators=(",", ":"))
        with self.path.open("a", encoding="utf-8") as fh:
            fh.write(line + "\n")
            fh.flush()
            os.fsync(fh.fileno())
        self.records[_point_key(pr.values)] = pr


def _slug(values: dict[str, Fraction]) -> str:
    parts = []
    for k in sorted(values):
        t = value_text(values[k]).replace("/", "_")
        parts.append(f"{k}={t}")
    return "__".join(parts)


class Evaluator:
    """Certify ``build(values)`` at points, with a log, certificates and counters.

    Parameters
    ----------
    config : Config
        The base configuration (after ``--set``).
    out_dir : Path
        Certificates go to ``out_dir/certificates/``.
    log : PointLog
        Where evaluated points are recorded and looked up.
    time_budget : float
        Engine budget per point [s].
    build : callable, optional
        ``build(config, values) -> Config``; default sets each ``section.key`` with
        :func:`with_value`.
    command : str
        Command line recorded in the certificates.
    deadline : float, optional
        ``time.perf_counter()`` value after which no new point is evaluated.
    """

    def __init__(self, config, out_dir: Path, log: PointLog, *, time_budget: float = 30.0,
                 build: Callable | None = None, command: str = "", deadline: float | None = None,
                 progress: Callable[[str], None] | None = None) -> None:
        self.config = config
        self.out_dir = Path(out_dir)
        self.log = log
        self.time_budget = float(time_budget)
        self.build = build or _build_default
        self.command = command
        self.deadline = deadline
        self.progress = progress
        self.evaluated = 0
        self.reused = 0
        self.invalid: dict[str, str] = {}

    def config_at(self, values: dict[str, Fraction]):
        return self.build(self.config, values)

    def out_of_time(self) -> bool:
        return self.deadline is not None and time.perf_counter() > self.deadline

    def evaluate(self, values: dict[str, Fraction]) -> PointResult:
        """The verdict at ``values`` (from the log when it is there and still usable)."""
        from .certificate import certificate_from_result, write_certificate
        from .engine import certify

        values = {k: to_fraction(v, k) for k, v in values.items()}
        old = self.log.get(values)
        if old is not None and self._usable(old):
            self.reused += 1
            return old
        try:
            cfg = self.config_at(values)
        except ConfigError as err:  # not a valid configuration: not a point of the search
            self.invalid[_point_key(values)] = str(err)
            return PointResult(values=values, verdict="invalid", seconds=0.0, counterexample={"reason": str(err)})
        if self.out_of_time():
            return PointResult(values=values, verdict="not-evaluated", seconds=0.0, config_sha256=cfg.sha256)
        t0 = time.perf_counter()
        res = certify(cfg, time_budget=self.time_budget)
        secs = time.perf_counter() - t0
        cert_path = None
        cx = None
        if res.verdict.value in _CERTIFIED:
            cert_path = self.out_dir / "certificates" / f"{_slug(values)}.json"
            write_certificate(certificate_from_result(res, command=self.command), cert_path)
            cert_path = str(cert_path)
        elif res.counterexample is not None:
            c = res.counterexample
            cx = {k: fraction_str(getattr(c, k)) for k in ("h", "v", "v1", "a1", "margin")}
        pr = PointResult(values=values, verdict=res.verdict.value, seconds=secs, certificate=cert_path,
                         counterexample=cx, config_sha256=cfg.sha256, time_budget=self.time_budget)
        self.log.add(pr)
        self.evaluated += 1
        if self.progress is not None:
            self.progress(f"{_point_key(values)}: {pr.verdict} ({secs:.1f} s)")
        return pr

    def _usable(self, pr: PointResult) -> bool:
        if pr.verdict == "inconclusive":
            return pr.time_budget >= self.time_budget  # retry with a larger budget
        if pr.certified:
            return pr.certificate is not None and Path(pr.certificate).is_file()
        return True

    def recheck(self, pr: PointResult) -> tuple[bool, str]:
        """Re-check the evidence of a decided point from its files alone.

        Certified: :func:`verify.certificate.verify_certificate` on its certificate, and
        the certificate's configuration is the one of this point. Falsified: the exact
        margin at the stored state is the stored negative number.
        """
        from . import exact_margin, load_certificate, verify_certificate  # public API (wherever they live)

        cfg = self.config_at(pr.values)
        if pr.certified:
            data = load_certificate(Path(pr.certificate))
            if (data.get("config") or {}).get("sha256") != cfg.sha256:
                return False, f"{pr.certificate}: certifies another configuration"
            rep = verify_certificate(data)
            if not rep.ok:
                bad = [f"{n}: {m}" for n, ok, m in rep.checks if not ok]
                return False, f"{pr.certificate}: verify-certificate failed ({'; '.join(bad[:2])})"
            return True, f"{pr.certificate}: verify-certificate passed ({len(rep.checks)} checks)"
        if pr.falsified:
            c = pr.counterexample or {}
            try:
                vals = {k: parse_fraction(c[k], k) for k in ("h", "v", "v1", "a1", "margin")}
            except (KeyError, CbfcertError):
                return False, "counterexample unreadable"
            ce = exact_margin(cfg, vals["h"], vals["v"], vals["v1"], vals["a1"])
            ok = ce is not None and ce.margin < 0 and ce.margin == vals["margin"]
            return ok, ("exact margin " + fraction_str(vals["margin"]) + " < 0 re-checked") if ok else \
                "the stored counterexample does not have the stored negative exact margin"
        return False, f"verdict {pr.verdict}"


def _build_default(config, values: dict[str, Fraction]):
    for k in sorted(values):
        config = with_value(config, k, values[k])
    return config


# ---------------------------------------------------------------------------------------
# the search
# ---------------------------------------------------------------------------------------
@dataclass(kw_only=True)
class Bracket:
    """The result along one axis (with the other axes fixed).

    Filled in by the search while it runs (hence not frozen); treat it as read-only afterwards.

    Attributes
    ----------
    certified : PointResult or None
        The extreme certified value found in the search direction.
    falsified : PointResult or None
        The falsified value next to it beyond (``None``: the range end is certified,
        or beyond is undecided).
    status : str
        ``bracketed`` (certified and falsified ends within ``relative_width``),
        ``wide`` (bracketed but the requested width was not reached: undecided points or
        the time limit), ``range-certified`` (the range end in the search direction is
        certified), ``none-on-range`` (proven: no certified value on the range),
        ``none-found`` (no certified value found; not proven), ``undecided-beyond``.
    relative_width : Fraction or None
        ``|c - f| / max(|c|, |f|)`` of the bracket.
    intervals : list of (Fraction, Fraction, bool)
        Certified intervals found: ``(lo, hi, proven_between)``; ``proven_between`` is
        true when every value between the ends is certified (monotone or interval axes).
    points : list of PointResult
        Every point evaluated along this axis, sorted by value.
    notes : list of str
        Why the search stopped where it did, and similar facts.
    """

    axis: str
    fixed: dict
    certified: PointResult | None = None
    falsified: PointResult | None = None
    status: str = "none-found"
    relative_width: Fraction | None = None
    intervals: list = field(default_factory=list)
    points: list = field(default_factory=list)
    notes: list = field(default_factory=list)
    recheck: dict = field(default_factory=dict)


def _search(ev: Evaluator, axis: Axis, lo: Fraction, hi: Fraction, direction: str, rel_width: Fraction,
            samples: int, fixed: dict) -> Bracket:
    br = Bracket(axis=axis.key, fixed=dict(fixed))
    seen: dict[Fraction, PointResult] = {}

    def at(x: Fraction) -> PointResult:
        if x not in seen:
            seen[x] = ev.evaluate({**fixed, axis.key: x})
        return seen[x]

    # far = the range end in the search direction; near = the other end
    far, near = (hi, lo) if direction == "up" else (lo, hi)
    c: Fraction | None = None
    beyond: Fraction | None = None
    if axis.structure is AxisStructure.MONOTONE:
        # inner = where certification persists toward; outer = the other end
        inner = lo if axis.persists == "down" else hi
        outer = hi if inner == lo else lo
        r_in = at(inner)
        if r_in.falsified:
            br.status = "none-on-range"
            br.falsified = r_in
            br.notes.append(f"falsified at {value_text(inner)}, the most favourable end of the range (by "
                            "monotonicity every other value of the range is falsified too): proven, no certified "
                            "value on the range")
        elif not r_in.certified:
            br.notes.append(f"{r_in.verdict} at {value_text(inner)} (the most favourable end): undecided")
        elif far == inner:
            c = inner
            br.status = "range-certified"
            br.notes.append(f"certified at {value_text(inner)}, the range end in the search direction")
        else:
            r_out = at(outer)
            if r_out.certified:
                c = outer
                br.status = "range-certified"
                br.notes.append(f"certified at {value_text(outer)}: by monotonicity the whole range is certified")
            else:
                c, beyond = inner, outer
    else:
        n = max(int(samples), 2)
        step = (hi - lo) / (n - 1)
        xs = sorted({lo, hi} | {short_decimal_between(lo + step * (i - Fraction(1, 4)), lo + step * (i + Fraction(1, 4)))
                                for i in range(1, n - 1)})
        for x in xs:
            at(x)
        cert = [x for x in xs if seen[x].certified]
        if not cert:
            br.status = "none-found"
            br.notes.append(f"no certified value among {len(xs)} sampled values on "
                            f"[{value_text(lo)}, {value_text(hi)}] (not proven: values between samples were not "
                            "evaluated)")
        else:
            c = max(cert) if direction == "up" else min(cert)
            nxt = [x for x in xs if (x > c if direction == "up" else x < c)]
            if not nxt:
                br.status = "range-certified"
                br.notes.append(f"certified at {value_text(c)}, the range end in the search direction")
            else:
                beyond = min(nxt) if direction == "up" else max(nxt)
    if c is not None and beyond is not None:
        _bisect(br, at, c, beyond, rel_width, ev)
    elif c is not None:
        br.certified = at(c)
    br.points = [seen[x] for x in sorted(seen)]
    br.intervals = _intervals(br.points, axis)
    return br


def _bisect(br: Bracket, at, c: Fraction, u: Fraction, rel_width: Fraction, ev: Evaluator) -> None:
    """Narrow (certified c, other u) until u is falsified and the width is reached."""
    f = u if at(u).falsified else None
    undecided: list[Fraction] = [] if f is not None else [u]
    while True:
        other = f if f is not None else u
        if relative_width(c, other) <= rel_width:
            break  # reached the width (with f undecided: certified up to the undecided end)
        if ev.out_of_time():
            br.notes.append("stopped: the run's time limit was reached")
            break
        mid = short_decimal_between(c, other)
        if mid in (c, other):
            break
        r = at(mid)
        if r.certified:
            c = mid
        elif r.falsified:
            f = u = mid
        else:
            # undecided: try the points a third of the way from each end before giving up
            moved = False
            for t in (Fraction(1, 3), Fraction(2, 3)):
                alt = short_decimal_between(c + (other - c) * (t - Fraction(1, 12)), c + (other - c) * (t + Fraction(1, 12)))
                ra = at(alt)
                if ra.certified:
                    c, moved = alt, True
                    break
                if ra.falsified:
                    f = u = alt
                    moved = True
                    break
                undecided.append(alt)
            undecided.append(mid)
            if not moved:
                br.notes.append("stopped: undecided (inconclusive) at " + ", ".join(value_text(x) for x in sorted(set(undecided))))
                break
    br.certified = at(c)
    if f is not None:
        br.falsified = at(f)
        br.relative_width = relative_width(c, f)
        br.status = "bracketed" if br.relative_width <= rel_width else "wide"
    else:
        br.status = "undecided-beyond"
        br.notes.append(f"beyond the certified value {value_text(c)} no falsified value was found (undecided)")


def _intervals(points: list[PointResult], axis: Axis) -> list:
    key = axis.key
    pts = [p for p in points if p.verdict not in ("invalid", "not-evaluated")]
    out = []
    run: list[Fraction] = []
    for p in pts:
        if p.certified:
            run.append(p.values[key])
        else:
            if run:
                out.append(run)
            run = []
    if run:
        out.append(run)
    proven = axis.structure is not AxisStructure.UNKNOWN
    if axis.structure is AxisStructure.INTERVAL and out:  # convex: the hull of all certified values
        allc = [x for r in out for x in r]
        return [(min(allc), max(allc), True)]
    return [(r[0], r[-1], proven or len(r) == 1) for r in out]


@dataclass(frozen=True, kw_only=True)
class EnvelopeRow:
    """One row of a two-axis envelope: the second axis fixed at ``value``."""

    value: Fraction
    bracket: Bracket


@dataclass(frozen=True, kw_only=True)
class EnvelopeResult:
    """The answer of :func:`certified_envelope`.

    Attributes
    ----------
    axes : list of Axis
        The searched axis first; with two axes the second one is the row axis.
    direction : str
        ``up`` (largest certified value) or ``down`` (least).
    ranges : dict
        ``{key: (lo, hi)}`` searched.
    brackets : list of EnvelopeRow or Bracket
        One bracket (one axis) or one row per value of the second axis.
    exit_code : int
        0 a certified value exists, 1 proven none on the range, 3 undecided.
    seconds : float
    """

    config: object
    axes: list
    direction: str
    ranges: dict
    rel_width: Fraction
    rows: list
    exit_code: int
    seconds: float
    evaluated: int
    reused: int
    staircase_certified: bool = False
    log_path: str = ""
    notes: list = field(default_factory=list)

    @property
    def best(self) -> Bracket | None:
        """The bracket whose certified value is extreme in the direction (any row)."""
        cands = [r.bracket for r in self.rows if r.bracket.certified is not None]
        if not cands:
            return None
        key = self.axes[0].key
        pick = max if self.direction == "up" else min
        return pick(cands, key=lambda b: b.certified.values[key])


def certified_envelope(config, keys: Sequence[str], *, direction: str | None = None,
             ranges: dict | None = None, rel_width: Fraction = Fraction(1, 1000), samples: int = 9,
             grid: Sequence[Fraction] | None = None, time_budget: float = 30.0, out_dir: Path,
             resume: bool = False, overwrite: bool = False, command: str = "",
             max_seconds: float | None = None, progress: Callable[[str], None] | None = None) -> EnvelopeResult:
    """Search the certified/falsified boundary along ``keys[0]`` (for each value of ``keys[1]``).

    Parameters
    ----------
    config : Config
    keys : sequence of str
        One or two ``section.key`` axes.
    direction : {"up", "down"}, optional
        ``down``: the least certified value (e.g. the tightest ``rho.T``); ``up``: the
        largest (e.g. the widest ``domain.closing_max``). Default: for a monotone axis the
        direction away from where certification persists, else ``down``.
    ranges : dict, optional
        ``{key: (lo, hi)}``; default :func:`default_range`.
    rel_width : Fraction
        Requested relative width of the bracket.
    samples : int
        Values sampled on non-monotone axes, and rows of a second axis without ``grid``.
    grid : sequence of Fraction, optional
        Values of the second axis (rows).
    time_budget : float
        Engine budget per point [s].
    out_dir : Path
        ``envelope.jsonl`` (the log) and ``certificates/`` go here.
    resume, overwrite : bool
        Continue the log / start afresh.
    max_seconds : float, optional
        Stop evaluating new points after this long (brackets then stay wider).

    Returns
    -------
    EnvelopeResult
    """
    t0 = time.perf_counter()
    keys = list(keys)
    if not 1 <= len(keys) <= 2:
        raise ConfigError(f"--over given {len(keys)} times: give one axis, or two for a staircase")
    if len(set(keys)) != len(keys):
        raise ConfigError(f"--over {keys[0]}: given twice; give two different axes")
    # under lag: one window for every point (chosen at the configuration's own values), so the
    # monotone/interval structure is about one robust condition (docs/implementation.md)
    from .robust import with_common_lag_window

    chosen = config.implementation.tau_a > 0 and config.implementation.lag_window is None
    config = with_common_lag_window(config)
    axes = [parse_axis(config, k) for k in keys]
    if direction is None:
        a = axes[0]
        direction = ("up" if a.persists == "down" else "down") if a.structure is AxisStructure.MONOTONE else "down"
    if direction not in ("up", "down"):
        raise ConfigError(f"--direction {direction!r}: must be 'up' or 'down'")
    rel_width = to_fraction(rel_width, "--rel-width")
    if not 0 < rel_width < 1:
        raise ConfigError(f"--rel-width {fraction_str(rel_width)}: must be in (0, 1), e.g. 1e-3")
    if samples < 2:
        raise ConfigError(f"--samples {samples}: must be >= 2")
    ranges = dict(ranges or {})
    for k in ranges:
        if k not in keys:
            raise ConfigError(f"--range {k}=...: {k} is not an --over axis ({', '.join(keys)})")
    if grid is not None and len(keys) == 2:
        grid = sorted(set(to_fraction(y, keys[1]) for y in grid))
        if keys[1] in ranges:
            raise ConfigError(f"--range {keys[1]}=...: {keys[1]} has its values from --grid; give one of them")
        ranges[keys[1]] = (grid[0], grid[-1])
    rng = {a.key: tuple(ranges.get(a.key) or default_range(config, a)) for a in axes}
    for a in axes:  # both ends must be valid configurations
        for x in rng[a.key]:
            try:
                with_value(config, a.key, x)
            except ConfigError as err:
                raise ConfigError(f"--range {a.key}={value_text(rng[a.key][0])}:{value_text(rng[a.key][1])}: "
                                  f"the end {value_text(x)} is not a valid configuration: {err}") from None
    out_dir = Path(out_dir)
    log = PointLog(out_dir / LOG_NAME, {"config_sha256": config.sha256, "axes": keys},
                   resume=resume, overwrite=overwrite)
    ev = Evaluator(config, out_dir, log, time_budget=time_budget, command=command,
                   deadline=None if max_seconds is None else t0 + max_seconds, progress=progress)
    rows: list[EnvelopeRow] = []
    notes: list[str] = []
    if chosen:
        notes.append(f"lag window s0 = {fraction_str(config.implementation.lag_window)} s chosen once, at the "
                     "configuration's own values, for every point (one robust condition along the axes)")
    row_changed = False  # the first axis's structure differs in some row
    lo, hi = rng[keys[0]]
    if len(keys) == 1:
        rows.append(EnvelopeRow(value=Fraction(0), bracket=_search(ev, axes[0], lo, hi, direction, rel_width,
                                                                     samples, {})))
    else:
        if grid is not None:
            ys = list(grid)
        else:
            ylo, yhi = rng[keys[1]]
            step = (yhi - ylo) / (samples - 1)
            ys = sorted({ylo, yhi} | {short_decimal_between(ylo + step * (i - Fraction(1, 4)),
                                                            ylo + step * (i + Fraction(1, 4)))
                                      for i in range(1, samples - 1)})
        for y in ys:
            try:
                with_value(config, keys[1], y)
            except ConfigError as err:
                raise ConfigError(f"{keys[1]} = {value_text(y)}: not a valid configuration: {err}") from None
            # what is proven along the first axis may depend on the row (Assumption 1 on a row's D)
            ax_row = parse_axis(with_value(config, keys[1], y), keys[0])
            if ax_row.structure is not axes[0].structure:
                row_changed = True
                notes.append(f"{keys[1]} = {value_text(y)}: {keys[0]} is {ax_row.structure.value} in this row "
                             f"({ax_row.why})")
            rows.append(EnvelopeRow(value=y, bracket=_search(ev, ax_row, lo, hi, direction, rel_width,
                                                             samples, {keys[1]: y})))
    # re-check every reported end from its files alone
    for row in rows:
        b = row.bracket
        for name in ("certified", "falsified"):
            pr = getattr(b, name)
            if pr is None:
                continue
            ok, msg = ev.recheck(pr)
            b.recheck[name] = {"ok": ok, "message": msg}
            if not ok:  # never report what does not re-check
                setattr(b, name, None)
                b.notes.append(f"the {name} end was dropped: {msg}")
                if name == "certified" or b.status == "none-on-range":  # the proof rested on it
                    b.status = "none-found"
                elif b.status in ("bracketed", "wide"):
                    b.status, b.relative_width = "undecided-beyond", None
    any_cert = any(r.bracket.certified is not None for r in rows)
    all_none = all(r.bracket.status == "none-on-range" for r in rows)
    exit_code = 0 if any_cert else (1 if all_none else 3)
    stair = (len(axes) == 2 and all(a.structure is AxisStructure.MONOTONE for a in axes) and any_cert
             and not row_changed)
    if ev.invalid:
        notes.append(f"{len(ev.invalid)} value(s) are not valid configurations and were skipped: "
                     + "; ".join(list(ev.invalid.values())[:2]))
    return EnvelopeResult(config=config, axes=axes, direction=direction, ranges=rng, rel_width=rel_width,
                          rows=rows, exit_code=exit_code, seconds=time.perf_counter() - t0,
                          evaluated=ev.evaluated, reused=ev.reused, staircase_certified=stair,
                          log_path=str(log.path), notes=notes)


# ---------------------------------------------------------------------------------------
# JSON
# ---------------------------------------------------------------------------------------
def _end_json(pr: PointResult | None, keys: list[str], *, certified: bool) -> dict | None:
    if pr is None:
        return None
    out: dict[str, Any] = {k: value_text(pr.values[k]) for k in keys if k in pr.values}
    if certified:
        out["certificate"] = pr.certificate
    else:
        out["counterexample"] = {k: pr.counterexample[k] for k in ("h", "v", "v1", "a1", "margin")}
    return out


def _bracket_json(b: Bracket, keys: list[str]) -> dict:
    return {
        "certified": _end_json(b.certified, keys, certified=True),
        "falsified": _end_json(b.falsified, keys, certified=False),
        "relative_width": None if b.relative_width is None else value_text(b.relative_width),
        "status": b.status,
        "certified_intervals": [{"lo": value_text(a), "hi": value_text(c), "proven_between": p}
                                for a, c, p in b.intervals],
        "points": [{**{k: value_text(v) for k, v in p.values.items()}, "verdict": p.verdict}
                      for p in b.points],
        "recheck": b.recheck,
        "notes": list(b.notes),
    }


def envelope_json(res: EnvelopeResult) -> dict:
    """The ``--json`` object: the issue's shape (values as exact strings) plus details."""
    keys = [a.key for a in res.axes]
    best = res.best
    first = res.rows[0].bracket
    shown = best if best is not None else first
    out: dict[str, Any] = {
        "axes": keys,
        "certified": _end_json(shown.certified, keys, certified=True),
        "falsified": _end_json(shown.falsified, keys, certified=False),
        "relative_width": None if shown.relative_width is None else value_text(shown.relative_width),
        "monotone": res.axes[0].structure is AxisStructure.MONOTONE,
        "seconds": round(res.seconds, 3),
        "direction": res.direction,
        "structure": res.axes[0].structure.value,
        "why": res.axes[0].why,
        "status": shown.status,
        "range": {k: [value_text(a), value_text(b)] for k, (a, b) in res.ranges.items()},
        "requested_relative_width": value_text(res.rel_width),
        "exit_code": res.exit_code,
        "evaluated": res.evaluated,
        "reused": res.reused,
        "log": res.log_path,
        "config": {"name": res.config.name, "sha256": res.config.sha256},
        "notes": list(res.notes),
    }
    if len(res.rows) == 1:
        out.update({k: v for k, v in _bracket_json(first, keys).items()
                    if k in ("certified_intervals", "recheck", "notes", "points")})
        out["notes"] = list(res.notes) + list(first.notes)
    else:
        out["rows"] = [{keys[1]: value_text(r.value), **_bracket_json(r.bracket, keys)} for r in res.rows]
        out["staircase_certified"] = res.staircase_certified
    return out
