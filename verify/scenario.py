"""Closed-loop scenario files: the documented JSON format and its validation.

A scenario says what happens on the road (the truck's initial state, the connected
vehicle's (CV's) acceleration profile, non-connected vehicles (nCVs) cutting in), what
the truck senses (radar, V2X), which nominal controller the safety filter
``eq:safetyfilter`` guards, and how the controller is implemented (sample period, actuator
lag, truck model). ``docs/scenario-format.md`` documents every key; :func:`load_scenario`
and :func:`parse_scenario` validate a file and raise :class:`ScenarioError` naming the
key, the value and the rule; :func:`scenario_to_dict` writes the canonical form back.

Numbers here are float64 (simulation, never a proof path). JSON has no infinity: ``null``
stands for "no limit" where a key allows it.
"""

from __future__ import annotations

import difflib
import enum
import json
import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Mapping

from controllers.errors import CbfcertError, ScenarioError

__all__ = [
    "SCENARIO_VERSION",
    "ScenarioError",
    "NominalKind",
    "TruckModel",
    "LagStart",
    "ErrorMode",
    "InitialState",
    "LeadSegment",
    "LeadProfile",
    "CutIn",
    "RadarSpec",
    "V2XSpec",
    "NominalSpec",
    "ScheduleSegment",
    "ImplementationSpec",
    "CornerSegment",
    "MeasurementSpec",
    "CheckSpec",
    "EmbeddedConfig",
    "Expected",
    "Scenario",
    "parse_scenario",
    "load_scenario",
    "scenario_from_dict",
    "scenario_to_dict",
    "scenario_to_json",
    "save_scenario",
]

#: The format version this module reads and writes.
SCENARIO_VERSION = 1

_INF = math.inf


class NominalKind(enum.Enum):
    """The nominal controller the safety filter guards (``u_PCC`` in ``eq:safetyfilter``)."""

    PCC = "pcc"  #: eq:nominalcontroller, alpha_cc (v_PCC(s) - v) on a speed profile
    FULL_THROTTLE = "full-throttle"  #: u = +inf (saturates at the upper limit): a misbehaving PCC
    CONSTANT = "constant"  #: a constant commanded acceleration u
    SCHEDULE = "schedule"  #: piecewise-constant commanded acceleration in time


class TruckModel(enum.Enum):
    """Which truck model the simulator integrates."""

    REDUCED = "reduced"  #: eq:vehiclemodel_control, vdot = u
    FULL = "full"  #: eq:vehiclemodel2 with a low-level controller compensating f1, f2


class LagStart(enum.Enum):
    """The actuator state ``a(0)`` of a lagged actuator (``a' = (u - a)/tau_a``)."""

    ZERO = "zero"  #: a(0) = 0: the truck starts at constant speed (the format's default)
    COMMAND = "command"  #: a(0) = c(0), the first applied command: what the robust certificate assumes


class ErrorMode(enum.Enum):
    """How the bounded measurement errors ``|n_h| <= e_h``, ``|n_v| <= e_v``, ``|n_v1| <= e_v1`` are drawn."""

    UNIFORM = "uniform"  #: uniform in the box, independently per controller sample and sensor
    WORST = "worst"  #: per sample the corner of the box that maximises the applied command
    SEQUENCE = "sequence"  #: a given piecewise-constant sequence of corners in time


# ---------------------------------------------------------------------------------------
# value objects
# ---------------------------------------------------------------------------------------
def _finite(value: object, name: str, rule: str = "") -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ScenarioError(f"{name} = {_show(value)}: must be a number" + (f" ({rule})" if rule else ""))
    x = float(value)
    if not math.isfinite(x):
        raise ScenarioError(f"{name} = {_show(value)}: must be a finite number" + (f" ({rule})" if rule else ""))
    return x


def _nonneg(value: object, name: str, meaning: str) -> float:
    x = _finite(value, name, meaning)
    if x < 0:
        raise ScenarioError(f"{name} = {_show(value)}: must be >= 0 ({meaning})")
    return x


def _pos(value: object, name: str, meaning: str) -> float:
    x = _finite(value, name, meaning)
    if x <= 0:
        raise ScenarioError(f"{name} = {_show(value)}: must be > 0 ({meaning})")
    return x


def _limit(value: object, name: str, meaning: str) -> float:
    """A positive limit; ``None``/``inf`` = no limit (returned as ``inf``)."""
    if value is None or (isinstance(value, float) and value == _INF):
        return _INF
    return _pos(value, name, meaning + "; null for no limit")


def _set(obj: object, name: str, value: object) -> None:
    object.__setattr__(obj, name, value)


@dataclass(frozen=True, kw_only=True)
class InitialState:
    """Initial state of the truck and the CV.

    Attributes
    ----------
    h : float
        Headway to the CV [m], ``>= 0``.
    v : float
        Truck speed [m/s], ``>= 0``.
    v1 : float
        CV speed [m/s], ``>= 0``.
    s : float
        Truck position along the road [m] (for the PCC profile and the grade).
    """

    h: float
    v: float
    v1: float
    s: float = 0.0

    def __post_init__(self) -> None:
        _set(self, "h", _nonneg(self.h, "initial.h", "headway to the CV, m"))
        _set(self, "v", _nonneg(self.v, "initial.v", "truck speed, m/s; the truck does not reverse"))
        _set(self, "v1", _nonneg(self.v1, "initial.v1", "CV speed, m/s"))
        _set(self, "s", _finite(self.s, "initial.s", "truck position, m"))


@dataclass(frozen=True, kw_only=True)
class LeadSegment:
    """One piece of the CV's piecewise-constant acceleration.

    Attributes
    ----------
    duration : float
        Length of the piece [s], ``> 0``.
    a1 : float
        Commanded acceleration [m/s^2]; the speed is held inside
        ``[LeadProfile.v1_min, LeadProfile.v1_max]`` (then the acceleration is 0).
    """

    duration: float
    a1: float

    def __post_init__(self) -> None:
        _set(self, "duration", _pos(self.duration, "duration", "segment length, s"))
        _set(self, "a1", _finite(self.a1, "a1", "CV acceleration, m/s^2"))


@dataclass(frozen=True, kw_only=True)
class LeadProfile:
    """The CV's motion: acceleration segments one after another, then ``a1 = 0``.

    Attributes
    ----------
    segments : tuple of LeadSegment
        In time order from ``t = 0``.
    v1_min : float
        Speed floor [m/s] (``>= 0``; the CV does not reverse).
    v1_max : float
        Speed cap [m/s] (``inf`` = none; JSON ``null``).
    """

    segments: tuple[LeadSegment, ...] = ()
    v1_min: float = 0.0
    v1_max: float = _INF

    def __post_init__(self) -> None:
        _set(self, "segments", tuple(self.segments))
        _set(self, "v1_min", _nonneg(self.v1_min, "lead.v1_min", "CV speed floor, m/s"))
        _set(self, "v1_max", _limit(self.v1_max, "lead.v1_max", "CV speed cap, m/s"))
        if self.v1_max <= self.v1_min:
            raise ScenarioError(
                f"lead.v1_max = {_show(self.v1_max)}: must be > lead.v1_min = {_show(self.v1_min)} "
                "(CV speed range, m/s)"
            )

    def a1_at(self, t: float) -> float:
        """Commanded acceleration [m/s^2] at time ``t`` [s] (0 after the last segment)."""
        end = 0.0
        for seg in self.segments:
            end += seg.duration
            if t + 1e-9 < end:
                return seg.a1
        return 0.0


@dataclass(frozen=True, kw_only=True)
class CutIn:
    """A non-connected vehicle (nCV) that appears between the truck and the CV.

    Attributes
    ----------
    t : float
        Time it appears [s], ``>= 0``.
    gap : float or None
        Its headway to the truck when it appears [m] (``h^r`` jumps to it), ``>= 0``.
    margin : float or None
        Instead of ``gap``: appear at ``h = rho(v, v) + margin`` (``b = margin``, in m),
        i.e. relative to the safe set at that moment. Exactly one of ``gap``/``margin``.
    v : float
        Its speed when it appears [m/s], ``>= 0``.
    a : float
        Its constant acceleration afterwards [m/s^2] (speed held inside the lead's range).
    t_out : float or None
        Time it leaves the lane [s] (``None`` = stays).
    """

    t: float
    v: float
    gap: float | None = None
    margin: float | None = None
    a: float = 0.0
    t_out: float | None = None

    def __post_init__(self) -> None:
        _set(self, "t", _nonneg(self.t, "t", "cut-in time, s"))
        _set(self, "v", _nonneg(self.v, "v", "nCV speed, m/s"))
        _set(self, "a", _finite(self.a, "a", "nCV acceleration, m/s^2"))
        if (self.gap is None) == (self.margin is None):
            raise ScenarioError(
                f"gap = {_show(self.gap)}, margin = {_show(self.margin)}: give exactly one of "
                "gap (headway at the cut-in, m) and margin (b = h - rho at the cut-in, m)"
            )
        if self.gap is not None:
            _set(self, "gap", _nonneg(self.gap, "gap", "headway at the cut-in, m"))
        else:
            _set(self, "margin", _finite(self.margin, "margin", "b at the cut-in, m"))
        if self.t_out is not None:
            t_out = _finite(self.t_out, "t_out", "time the nCV leaves, s")
            if t_out <= self.t:
                raise ScenarioError(
                    f"t_out = {_show(self.t_out)}: must be > t = {_show(self.t)} "
                    "(the nCV leaves after it cut in); null = stays"
                )
            _set(self, "t_out", t_out)


@dataclass(frozen=True, kw_only=True)
class RadarSpec:
    """The range sensor: it measures headway and speed of the CLOSEST preceding vehicle.

    Attributes
    ----------
    enabled : bool
        ``False`` = no radar, hence no ACC in the filter (the track experiment).
    range : float
        Detection range [m] (``inf`` = unlimited; JSON ``null``); beyond it ACC sees no
        target and commands cruise at ``v_max``.
    noise_h : float
        Standard deviation of the headway error [m], ``>= 0``.
    noise_v : float
        Standard deviation of the speed error [m/s], ``>= 0``.
    """

    enabled: bool = True
    range: float = _INF
    noise_h: float = 0.0
    noise_v: float = 0.0

    def __post_init__(self) -> None:
        _bool(self.enabled, "radar.enabled")
        _set(self, "range", _limit(self.range, "radar.range", "detection range, m"))
        _set(self, "noise_h", _nonneg(self.noise_h, "radar.noise_h", "headway noise std, m"))
        _set(self, "noise_v", _nonneg(self.noise_v, "radar.noise_v", "speed noise std, m/s"))

    @property
    def ideal(self) -> bool:
        return self.range == _INF and self.noise_h == 0 and self.noise_v == 0


@dataclass(frozen=True, kw_only=True)
class V2XSpec:
    """Connectivity to the CV: packets with the CV's GPS position and speed.

    Attributes
    ----------
    enabled : bool
        ``False`` = no V2X, hence no CCC in the filter.
    period : float
        Packet period [s] (paper: 10 Hz, 0.1 s); ``0`` = a packet every simulation step.
        A multiple of ``dt``.
    loss : float
        Probability that a packet is lost, in ``[0, 1)``.
    latency : float
        Delivery delay [s], ``>= 0``, a multiple of ``dt``. Before the first packet
        arrives CCC has no data and is left out of the minimum.
    noise_h : float
        Standard deviation of the GPS position error (on ``h^c``) [m].
    noise_v : float
        Standard deviation of the GPS speed error (on ``v1^c``) [m/s].
    extrapolate : bool
        ``True``: ``h^c`` is extrapolated with the packet's speed over the packet's age.
    """

    enabled: bool = True
    period: float = 0.1
    loss: float = 0.0
    latency: float = 0.0
    noise_h: float = 0.0
    noise_v: float = 0.0
    extrapolate: bool = False

    def __post_init__(self) -> None:
        _bool(self.enabled, "v2x.enabled")
        _bool(self.extrapolate, "v2x.extrapolate")
        _set(self, "period", _nonneg(self.period, "v2x.period", "packet period, s; 0 = every step"))
        loss = _nonneg(self.loss, "v2x.loss", "packet-loss probability")
        if loss >= 1:
            raise ScenarioError(f"v2x.loss = {_show(self.loss)}: must be < 1 (packet-loss probability)")
        _set(self, "loss", loss)
        _set(self, "latency", _nonneg(self.latency, "v2x.latency", "delivery delay, s"))
        _set(self, "noise_h", _nonneg(self.noise_h, "v2x.noise_h", "GPS position noise std, m"))
        _set(self, "noise_v", _nonneg(self.noise_v, "v2x.noise_v", "GPS speed noise std, m/s"))

    @property
    def ideal(self) -> bool:
        return self.period == 0 and self.loss == 0 and self.latency == 0 and self.noise_h == 0 and self.noise_v == 0


@dataclass(frozen=True, kw_only=True)
class ScheduleSegment:
    """A piece of a ``schedule`` nominal controller: command ``u`` [m/s^2] for ``duration`` [s]."""

    duration: float
    u: float

    def __post_init__(self) -> None:
        _set(self, "duration", _pos(self.duration, "duration", "segment length, s"))
        _set(self, "u", _finite(self.u, "u", "commanded acceleration, m/s^2"))


@dataclass(frozen=True, kw_only=True)
class NominalSpec:
    """The nominal controller (``u_PCC`` slot of ``eq:safetyfilter``).

    Attributes
    ----------
    kind : NominalKind
        ``pcc``, ``full-throttle``, ``constant`` or ``schedule``.
    s, v : tuple of float
        ``pcc``: the speed profile ``v_PCC(s)`` at points ``s`` [m] (strictly increasing),
        speeds ``v`` [m/s] (``>= 0``), linear in between, held beyond the ends.
    alpha_cc : float or None
        ``pcc``: gain [1/s]; ``None`` = the configuration's ``[ccc] alpha_cc``.
    u : float
        ``constant``: the command [m/s^2].
    segments : tuple of ScheduleSegment
        ``schedule``: commands in time order; the last one is held.
    """

    kind: NominalKind = NominalKind.PCC
    s: tuple[float, ...] = ()
    v: tuple[float, ...] = ()
    alpha_cc: float | None = None
    u: float = 0.0
    segments: tuple[ScheduleSegment, ...] = ()

    def __post_init__(self) -> None:
        if not isinstance(self.kind, NominalKind):
            try:
                _set(self, "kind", NominalKind(self.kind))
            except ValueError:
                raise ScenarioError(
                    f"nominal.kind = {_show(self.kind)}: must be one of "
                    + ", ".join(repr(k.value) for k in NominalKind)
                    + _suggest(str(self.kind), [k.value for k in NominalKind])
                ) from None
        _set(self, "s", tuple(_finite(x, f"nominal.profile.s[{i}]", "profile position, m") for i, x in enumerate(self.s)))
        _set(self, "v", tuple(_nonneg(x, f"nominal.profile.v[{i}]", "profile speed, m/s") for i, x in enumerate(self.v)))
        _set(self, "segments", tuple(self.segments))
        _set(self, "u", _finite(self.u, "nominal.u", "commanded acceleration, m/s^2"))
        if self.alpha_cc is not None:
            _set(self, "alpha_cc", _nonneg(self.alpha_cc, "nominal.alpha_cc", "PCC gain, 1/s"))
        if self.kind is NominalKind.PCC:
            if len(self.s) != len(self.v) or not self.s:
                raise ScenarioError(
                    f"nominal.s has {len(self.s)} points, nominal.v has {len(self.v)}: a pcc "
                    "profile needs the same number (>= 1) of positions s [m] and speeds v [m/s]"
                )
            from controllers.pcc_law import PiecewiseLinearProfile

            try:  # the controllers' own profile validation (strictly increasing s, v >= 0)
                PiecewiseLinearProfile(s=self.s, v=self.v)
            except CbfcertError as err:
                raise ScenarioError(f"nominal: {err}") from None
        if self.kind is NominalKind.SCHEDULE and not self.segments:
            raise ScenarioError(
                "nominal.segments = []: a schedule needs at least one segment "
                '{"duration": s, "u": m/s^2}'
            )

    def profile(self):
        """The ``pcc`` speed profile as a :class:`controllers.pcc_law.PiecewiseLinearProfile`."""
        from controllers.pcc_law import PiecewiseLinearProfile

        return PiecewiseLinearProfile(s=self.s, v=self.v)


@dataclass(frozen=True, kw_only=True)
class ImplementationSpec:
    """How the controller runs on the truck.

    Attributes
    ----------
    dt_c : float or None
        Controller sample period [s] (zero-order hold), a multiple of ``dt``;
        ``None`` = every simulation step.
    lag : float
        First-order actuator lag ``tau_a`` [s] (``0`` = none): ``a' = (u - a)/tau_a``.
    model : TruckModel
        ``reduced`` (``vdot = u``) or ``full`` (``eq:vehiclemodel2``).
    grade_s, grade_phi : tuple of float
        Road slope ``phi(s)`` [rad] at positions ``s`` [m] (linear in between, held at the
        ends); empty = flat. Used by the full model and by the energy ``eq:energy``.
    grade_error : float
        Error of the low-level controller's grade estimate [rad]: it compensates
        ``f1(phi + grade_error)`` (full model only).
    lag_start : LagStart
        The lagged actuator's initial state: ``zero`` (``a(0) = 0``, the default) or
        ``command`` (``a(0) = c(0)``, the first applied command, as the robust certificate
        assumes). No effect without lag.
    """

    dt_c: float | None = None
    lag: float = 0.0
    model: TruckModel = TruckModel.REDUCED
    grade_s: tuple[float, ...] = ()
    grade_phi: tuple[float, ...] = ()
    grade_error: float = 0.0
    lag_start: LagStart = LagStart.ZERO

    def __post_init__(self) -> None:
        if self.dt_c is not None:
            _set(self, "dt_c", _pos(self.dt_c, "implementation.dt_c", "controller sample period, s"))
        _set(self, "lag", _nonneg(self.lag, "implementation.lag", "actuator time constant, s"))
        _set(self, "lag_start", _enum(LagStart, self.lag_start, "implementation.lag_start"))
        if not isinstance(self.model, TruckModel):
            try:
                _set(self, "model", TruckModel(self.model))
            except ValueError:
                raise ScenarioError(
                    f"implementation.model = {_show(self.model)}: must be one of "
                    + ", ".join(repr(k.value) for k in TruckModel)
                ) from None
        gs = tuple(_finite(x, f"implementation.grade.s[{i}]", "m") for i, x in enumerate(self.grade_s))
        gp = tuple(_finite(x, f"implementation.grade.phi[{i}]", "rad") for i, x in enumerate(self.grade_phi))
        if len(gs) != len(gp):
            raise ScenarioError(
                f"implementation.grade.s has {len(gs)} points, grade.phi has {len(gp)}: "
                "must have the same length"
            )
        for i in range(1, len(gs)):
            if gs[i] <= gs[i - 1]:
                raise ScenarioError(
                    f"implementation.grade.s[{i}] = {_show(gs[i])}: must be > grade.s[{i - 1}] = "
                    f"{_show(gs[i - 1])} (strictly increasing positions, m)"
                )
        for i, p in enumerate(gp):
            if abs(p) >= math.pi / 4:
                raise ScenarioError(
                    f"implementation.grade.phi[{i}] = {_show(p)}: must be within (-pi/4, pi/4) "
                    "(road slope in radians, not percent: 5 % is 0.05)"
                )
        _set(self, "grade_s", gs)
        _set(self, "grade_phi", gp)
        _set(self, "grade_error", _finite(self.grade_error, "implementation.grade_error", "rad"))
        if abs(self.grade_error) >= math.pi / 4:
            raise ScenarioError(
                f"implementation.grade_error = {_show(self.grade_error)}: must be within "
                "(-pi/4, pi/4) (rad)"
            )

    def grade_at(self, s: float) -> float:
        """Road slope [rad] at position ``s`` [m]."""
        if not self.grade_s:
            return 0.0
        import numpy as np

        return float(np.interp(s, self.grade_s, self.grade_phi))


#: the corners' sign keys, in the order of the paper's state (h, v, v1)
_CORNER_KEYS = ("h", "v", "v1")


@dataclass(frozen=True, kw_only=True)
class CornerSegment:
    """One piece of a ``sequence`` of measurement-error corners.

    Attributes
    ----------
    duration : float
        Length of the piece [s], ``> 0``.
    h, v, v1 : int
        Sign (``-1`` or ``+1``) of the error on ``h``, ``v``, ``v1``: the measurement is
        ``h + h e_h``, ``v + v e_v``, ``v1 + v1 e_v1`` during the piece.
    """

    duration: float
    h: int
    v: int
    v1: int

    def __post_init__(self) -> None:
        _set(self, "duration", _pos(self.duration, "duration", "segment length, s"))
        for key in _CORNER_KEYS:
            x = getattr(self, key)
            if isinstance(x, bool) or x not in (-1, 1):
                raise ScenarioError(f"{key} = {_show(x)}: must be -1 or 1 (sign of the error on {key})")
            _set(self, key, int(x))


@dataclass(frozen=True, kw_only=True)
class MeasurementSpec:
    """Bounded measurement errors on what the controllers see (the robust certificate's error box).

    The controllers (ACC, CCC, the nominal controller) compute their commands from
    ``h + n_h``, ``v + n_v``, ``v1 + n_v1`` with ``|n_h| <= e_h``, ``|n_v| <= e_v``,
    ``|n_v1| <= e_v1``: radar (ACC) and V2X (CCC) have their own errors on ``h`` and ``v1``,
    the truck's speed error ``n_v`` is shared; the saturation ``eq:adeslimits`` (the
    actuator's limit) acts at the true speed. On top of the
    Gaussian noise of :class:`RadarSpec` and :class:`V2XSpec` (unbounded, so outside any
    certificate).

    Attributes
    ----------
    e_h : float
        Bound on the headway error [m], ``>= 0``.
    e_v : float
        Bound on the truck-speed error [m/s], ``>= 0``.
    e_v1 : float
        Bound on the preceding-vehicle speed error [m/s], ``>= 0``.
    mode : ErrorMode
        ``uniform`` (random in the box per controller sample), ``worst`` (per sample the
        corner maximising the applied command), ``sequence`` (the corners of ``corners``).
    corners : tuple of CornerSegment
        ``sequence``: corners in time order from ``t = 0``; the last one is held.
    """

    e_h: float = 0.0
    e_v: float = 0.0
    e_v1: float = 0.0
    mode: ErrorMode = ErrorMode.UNIFORM
    corners: tuple[CornerSegment, ...] = ()

    def __post_init__(self) -> None:
        _set(self, "e_h", _nonneg(self.e_h, "measurement.e_h", "headway error bound, m"))
        _set(self, "e_v", _nonneg(self.e_v, "measurement.e_v", "truck-speed error bound, m/s"))
        _set(self, "e_v1", _nonneg(self.e_v1, "measurement.e_v1", "lead-speed error bound, m/s"))
        _set(self, "mode", _enum(ErrorMode, self.mode, "measurement.mode"))
        _set(self, "corners", tuple(self.corners))
        if self.mode is ErrorMode.SEQUENCE and not self.corners:
            raise ScenarioError(
                'measurement.corners = []: mode "sequence" needs at least one corner '
                '{"duration": s, "h": +-1, "v": +-1, "v1": +-1}'
            )
        if self.mode is not ErrorMode.SEQUENCE and self.corners:
            raise ScenarioError(
                f"measurement.corners: only for mode \"sequence\" (mode = {_show(self.mode)})"
            )

    @property
    def zero(self) -> bool:
        """No measurement error at all."""
        return self.e_h == 0 and self.e_v == 0 and self.e_v1 == 0

    def corner_at(self, t: float) -> tuple[int, int, int]:
        """``sequence``: the signs ``(h, v, v1)`` at time ``t`` [s] (the last corner held)."""
        end = 0.0
        for seg in self.corners:
            end += seg.duration
            if t + 1e-9 < end:
                return seg.h, seg.v, seg.v1
        last = self.corners[-1]
        return last.h, last.v, last.v1


@dataclass(frozen=True, kw_only=True)
class CheckSpec:
    """How a simulated run is judged.

    Attributes
    ----------
    tol : float
        A violation is ``b < -tol`` [m] at a checked sample (see ``docs/scenario-format.md``).
    """

    tol: float = 0.05

    def __post_init__(self) -> None:
        _set(self, "tol", _nonneg(self.tol, "check.tol", "violation tolerance on b, m"))


@dataclass(frozen=True, kw_only=True)
class EmbeddedConfig:
    """The configuration a scenario was found with, embedded so ``cbfcert replay`` is self-contained.

    Attributes
    ----------
    name : str
        Configuration name.
    sha256 : str
        Hex SHA-256 of ``text`` (checked on load).
    text : str
        The TOML text verbatim.
    """

    name: str
    sha256: str
    text: str

    def __post_init__(self) -> None:
        import hashlib

        for key in ("name", "sha256", "text"):
            if not isinstance(getattr(self, key), str):
                raise ScenarioError(f"config.{key} = {_show(getattr(self, key))}: must be a string")
        digest = hashlib.sha256(self.text.encode("utf-8")).hexdigest()
        if digest != self.sha256:
            raise ScenarioError(
                f"config.sha256 = {self.sha256!r}: does not match config.text (its SHA-256 is "
                f"{digest}); the embedded configuration was edited: restore it or drop the key"
            )

    def load(self):
        """Parse the embedded TOML (a :class:`verify.config.Config`)."""
        from .config import parse_config

        return parse_config(self.text, source=f"scenario config {self.name!r}")


@dataclass(frozen=True, kw_only=True)
class Expected:
    """What the run gave when the scenario was written (``cbfcert replay`` compares).

    Attributes
    ----------
    min_b : float or None
        Smallest checked ``b`` [m] (``None`` = no sample was checked).
    violated : bool
        Whether ``b < -tol`` at a checked sample.
    """

    min_b: float | None
    violated: bool

    def __post_init__(self) -> None:
        if self.min_b is not None:
            _set(self, "min_b", _finite(self.min_b, "expected.min_b", "m"))
        _bool(self.violated, "expected.violated")


@dataclass(frozen=True, kw_only=True)
class Scenario:
    """One closed-loop scenario (see ``docs/scenario-format.md``).

    Attributes
    ----------
    duration : float
        Simulated time [s], ``> 0``.
    dt : float
        Integration step [s], ``> 0``, at most ``duration``.
    initial : InitialState
    lead : LeadProfile
    cut_ins : tuple of CutIn
    radar : RadarSpec
    v2x : V2XSpec
    nominal : NominalSpec
    implementation : ImplementationSpec
    measurement : MeasurementSpec
        Bounded measurement errors (default none).
    check : CheckSpec
    seed : int
        Seed of the sensor noise and packet loss (``>= 0``); the run is deterministic
        given the scenario.
    name, description : str
    config : EmbeddedConfig or None
    expected : Expected or None
    """

    duration: float
    dt: float = 0.01
    initial: InitialState
    lead: LeadProfile = field(default_factory=LeadProfile)
    cut_ins: tuple[CutIn, ...] = ()
    radar: RadarSpec = field(default_factory=RadarSpec)
    v2x: V2XSpec = field(default_factory=V2XSpec)
    nominal: NominalSpec = field(default_factory=lambda: NominalSpec(kind=NominalKind.FULL_THROTTLE))
    implementation: ImplementationSpec = field(default_factory=ImplementationSpec)
    measurement: MeasurementSpec = field(default_factory=MeasurementSpec)
    check: CheckSpec = field(default_factory=CheckSpec)
    seed: int = 0
    name: str = ""
    description: str = ""
    config: EmbeddedConfig | None = None
    expected: Expected | None = None

    def __post_init__(self) -> None:
        _set(self, "duration", _pos(self.duration, "duration", "simulated time, s"))
        _set(self, "dt", _pos(self.dt, "dt", "integration step, s"))
        if self.dt > self.duration:
            raise ScenarioError(f"dt = {_show(self.dt)}: must be <= duration = {_show(self.duration)} (s)")
        if self.duration / self.dt > MAX_STEPS:
            # a bound on the work one scenario file can ask for (the paper's runs need ~12 000 steps)
            raise ScenarioError(
                f"duration / dt = {self.duration / self.dt:.3g}: more than {MAX_STEPS} steps; use a larger dt "
                "or a shorter duration"
            )
        _set(self, "cut_ins", tuple(self.cut_ins))
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ScenarioError(f"seed = {_show(self.seed)}: must be an integer >= 0 (noise and packet loss)")
        if self.seed >= 2**63:
            raise ScenarioError(f"seed = {self.seed}: must be < 2**63")
        for key in ("name", "description"):
            if not isinstance(getattr(self, key), str):
                raise ScenarioError(f"{key} = {_show(getattr(self, key))}: must be a string")
        dt = self.dt
        if self.v2x.enabled:
            _multiple(self.v2x.period, dt, "v2x.period", allow_zero=True)
            _multiple(self.v2x.latency, dt, "v2x.latency", allow_zero=True)
        if self.implementation.dt_c is not None:
            _multiple(self.implementation.dt_c, dt, "implementation.dt_c", allow_zero=False)
        for i, c in enumerate(self.cut_ins):
            if c.v < self.lead.v1_min or c.v > self.lead.v1_max:
                raise ScenarioError(
                    f"cut_ins[{i}].v = {_show(c.v)}: must be inside the lead's speed range "
                    f"[lead.v1_min, lead.v1_max] = [{_show(self.lead.v1_min)}, {_show(self.lead.v1_max)}] m/s"
                )
        v1 = self.initial.v1
        if v1 < self.lead.v1_min or v1 > self.lead.v1_max:
            raise ScenarioError(
                f"initial.v1 = {_show(v1)}: must be inside [lead.v1_min, lead.v1_max] = "
                f"[{_show(self.lead.v1_min)}, {_show(self.lead.v1_max)}] m/s"
            )

    @property
    def n_steps(self) -> int:
        """Number of integration steps ``ceil(duration/dt)`` (a tiny round-off is forgiven)."""
        return max(1, math.ceil(self.duration / self.dt - 1e-9))

    @property
    def controller_ratio(self) -> int:
        """Simulation steps per controller sample (``dt_c/dt``, 1 when ``dt_c`` is ``None``)."""
        if self.implementation.dt_c is None:
            return 1
        return max(1, round(self.implementation.dt_c / self.dt))

    @property
    def ideal(self) -> bool:
        """Ideal implementation: every step sampled, no lag, exact sensors, reduced model."""
        return (
            self.controller_ratio == 1
            and self.implementation.lag == 0
            and self.implementation.model is TruckModel.REDUCED
            and self.radar.ideal
            and self.v2x.ideal
            and self.measurement.zero
        )

    def with_(self, **changes: object) -> "Scenario":
        """A copy with fields replaced (validated again)."""
        return replace(self, **changes)


def _enum(cls, value: object, name: str):
    """``value`` as a member of the enum ``cls`` (given as the member or its JSON string)."""
    if isinstance(value, cls):
        return value
    try:
        return cls(value)
    except (ValueError, TypeError):
        options = [k.value for k in cls]
        raise ScenarioError(
            f"{name} = {_show(value)}: must be one of {', '.join(repr(k) for k in options)}"
            + _suggest(str(value), options)
        ) from None


def _bool(value: object, name: str) -> None:
    if not isinstance(value, bool):
        raise ScenarioError(f"{name} = {_show(value)}: must be true or false")


#: the most integration steps one scenario may ask for (duration / dt)
MAX_STEPS = 100_000


def _multiple(value: float, dt: float, name: str, *, allow_zero: bool) -> None:
    if value == 0 and allow_zero:
        return
    k = value / dt
    if round(k) < 1 or abs(k - round(k)) > 1e-6 * max(1.0, k):
        raise ScenarioError(
            f"{name} = {_show(value)}: must be a whole multiple of dt = {_show(dt)} s "
            f"({'0 or ' if allow_zero else ''}k * dt with k = 1, 2, ...)"
        )


# ---------------------------------------------------------------------------------------
# JSON <-> objects
# ---------------------------------------------------------------------------------------
def _show(value: object) -> str:
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, enum.Enum):
        return json.dumps(value.value)
    if isinstance(value, (str, list, dict)):
        text = json.dumps(value)
        return text if len(text) <= 80 else text[:77] + "..."
    return str(value)


def _suggest(word: str, options: list[str]) -> str:
    close = difflib.get_close_matches(word, options, n=3, cutoff=0.6)
    return f"; did you mean {', '.join(repr(c) for c in close)}?" if close else ""


def _table(doc: object, where: str, allowed: list[str], required: tuple[str, ...] = ()) -> dict[str, Any]:
    if not isinstance(doc, dict):
        raise ScenarioError(f"{where} = {_show(doc)}: must be a JSON object with keys {', '.join(allowed)}")
    for key in doc:
        if key not in allowed:
            raise ScenarioError(
                f"{where}.{key} = {_show(doc[key])}: unknown key{_suggest(key, allowed)} "
                f"(keys of {where}: {', '.join(allowed)})".replace("<root>.", "")
            )
    for key in required:
        if key not in doc:
            raise ScenarioError(f"{where}.{key}: missing required key".replace("<root>.", ""))
    return doc


def _list(value: object, where: str) -> list[Any]:
    if not isinstance(value, list):
        raise ScenarioError(f"{where} = {_show(value)}: must be a JSON list")
    return value


def _build(cls, where: str, kwargs: dict[str, Any]):
    """``cls(**kwargs)``; a field's message naming a bare key gets the key path prefixed."""
    try:
        return cls(**kwargs)
    except ScenarioError as err:
        msg = str(err)
        top = where.split("[", 1)[0].split(".", 1)[0]
        if where != "<root>" and not msg.startswith(top):
            msg = f"{where}.{msg}"
        raise ScenarioError(msg) from None


_ROOT_KEYS = ["version", "name", "description", "duration", "dt", "seed", "initial", "lead",
              "cut_ins", "radar", "v2x", "nominal", "implementation", "measurement", "check",
              "config", "expected"]


def scenario_from_dict(doc: Mapping[str, Any]) -> Scenario:
    """Validate a decoded JSON document and build the :class:`Scenario`.

    Raises
    ------
    ScenarioError
        Naming the key path (e.g. ``lead.segments[2].a1``), the value and the rule.
    """
    doc = _table(dict(doc) if isinstance(doc, Mapping) else doc, "<root>", _ROOT_KEYS,
                 ("version", "duration", "initial"))
    version = doc["version"]
    if version != SCENARIO_VERSION or isinstance(version, bool):
        raise ScenarioError(
            f"version = {_show(version)}: must be {SCENARIO_VERSION} (the scenario format this "
            "cbfcert reads; see docs/scenario-format.md)"
        )
    kw: dict[str, Any] = {}
    for key in ("name", "description", "duration", "dt", "seed"):
        if key in doc:
            kw[key] = doc[key]
    ini = _table(doc["initial"], "initial", ["h", "v", "v1", "s"], ("h", "v", "v1"))
    kw["initial"] = _build(InitialState, "initial", dict(ini))

    if "lead" in doc:
        lead = _table(doc["lead"], "lead", ["segments", "v1_min", "v1_max"])
        segs = []
        for i, seg in enumerate(_list(lead.get("segments", []), "lead.segments")):
            where = f"lead.segments[{i}]"
            seg = _table(seg, where, ["duration", "a1"], ("duration", "a1"))
            segs.append(_build(LeadSegment, where, dict(seg)))
        lk = {k: lead[k] for k in ("v1_min", "v1_max") if k in lead}
        kw["lead"] = _build(LeadProfile, "lead", {"segments": tuple(segs), **lk})

    cuts = []
    for i, c in enumerate(_list(doc.get("cut_ins", []), "cut_ins")):
        where = f"cut_ins[{i}]"
        c = _table(c, where, ["t", "gap", "margin", "v", "a", "t_out"], ("t", "v"))
        cuts.append(_build(CutIn, where, dict(c)))
    kw["cut_ins"] = tuple(cuts)

    if "radar" in doc:
        r = _table(doc["radar"], "radar", ["enabled", "range", "noise_h", "noise_v"])
        kw["radar"] = _build(RadarSpec, "radar", dict(r))
    if "v2x" in doc:
        x = _table(doc["v2x"], "v2x", ["enabled", "period", "loss", "latency", "noise_h",
                                        "noise_v", "extrapolate"])
        kw["v2x"] = _build(V2XSpec, "v2x", dict(x))
    if "nominal" in doc:
        kw["nominal"] = _nominal_from(doc["nominal"])
    if "implementation" in doc:
        im = _table(doc["implementation"], "implementation",
                    ["dt_c", "lag", "lag_start", "model", "grade", "grade_error"])
        ik = {k: im[k] for k in ("dt_c", "lag", "lag_start", "model", "grade_error") if k in im}
        if "grade" in im:
            g = _table(im["grade"], "implementation.grade", ["s", "phi"], ("s", "phi"))
            ik["grade_s"] = tuple(_list(g["s"], "implementation.grade.s"))
            ik["grade_phi"] = tuple(_list(g["phi"], "implementation.grade.phi"))
        kw["implementation"] = _build(ImplementationSpec, "implementation", ik)
    if "measurement" in doc:
        me = _table(doc["measurement"], "measurement", ["e_h", "e_v", "e_v1", "mode", "corners"])
        mk = {k: me[k] for k in ("e_h", "e_v", "e_v1", "mode") if k in me}
        corners = []
        for i, seg in enumerate(_list(me.get("corners", []), "measurement.corners")):
            where = f"measurement.corners[{i}]"
            seg = _table(seg, where, ["duration", *_CORNER_KEYS], ("duration", *_CORNER_KEYS))
            corners.append(_build(CornerSegment, where, dict(seg)))
        mk["corners"] = tuple(corners)
        kw["measurement"] = _build(MeasurementSpec, "measurement", mk)
    if "check" in doc:
        ch = _table(doc["check"], "check", ["tol"])
        kw["check"] = _build(CheckSpec, "check", dict(ch))
    if doc.get("config") is not None:
        cf = _table(doc["config"], "config", ["name", "sha256", "text"], ("name", "sha256", "text"))
        kw["config"] = _build(EmbeddedConfig, "config", dict(cf))
    if doc.get("expected") is not None:
        ex = _table(doc["expected"], "expected", ["min_b", "violated"], ("min_b", "violated"))
        kw["expected"] = _build(Expected, "expected", dict(ex))
    return _build(Scenario, "<root>", kw)


def _nominal_from(doc: object) -> NominalSpec:
    nom = _table(doc, "nominal", ["kind", "profile", "v", "alpha_cc", "u", "segments"], ("kind",))
    kind = nom["kind"]
    kinds = [k.value for k in NominalKind]
    if kind not in kinds:
        raise ScenarioError(
            f"nominal.kind = {_show(kind)}: must be one of {', '.join(repr(k) for k in kinds)}"
            f"{_suggest(str(kind), kinds)}"
        )
    allowed = {
        "pcc": {"kind", "profile", "v", "alpha_cc"},
        "full-throttle": {"kind"},
        "constant": {"kind", "u"},
        "schedule": {"kind", "segments"},
    }[kind]
    for key in nom:
        if key not in allowed:
            raise ScenarioError(
                f"nominal.{key} = {_show(nom[key])}: not a key of nominal kind {kind!r} "
                f"(its keys: {', '.join(sorted(allowed))})"
            )
    kw: dict[str, Any] = {"kind": NominalKind(kind)}
    if kind == "pcc":
        if ("profile" in nom) == ("v" in nom):
            raise ScenarioError(
                "nominal: a pcc controller needs exactly one of profile "
                '{"s": [m...], "v": [m/s...]} and v (a constant target speed, m/s)'
            )
        if "profile" in nom:
            p = _table(nom["profile"], "nominal.profile", ["s", "v"], ("s", "v"))
            kw["s"] = tuple(_list(p["s"], "nominal.profile.s"))
            kw["v"] = tuple(_list(p["v"], "nominal.profile.v"))
        else:
            kw["s"] = (0.0,)
            kw["v"] = (nom["v"],)
        if nom.get("alpha_cc") is not None:
            kw["alpha_cc"] = nom["alpha_cc"]
    elif kind == "constant":
        if "u" not in nom:
            raise ScenarioError("nominal.u: missing required key of nominal kind 'constant' (m/s^2)")
        kw["u"] = nom["u"]
    elif kind == "schedule":
        segs = []
        for i, seg in enumerate(_list(nom.get("segments", []), "nominal.segments")):
            where = f"nominal.segments[{i}]"
            seg = _table(seg, where, ["duration", "u"], ("duration", "u"))
            segs.append(_build(ScheduleSegment, where, dict(seg)))
        kw["segments"] = tuple(segs)
    return _build(NominalSpec, "nominal", kw)


def parse_scenario(text: str, *, source: str = "<string>") -> Scenario:
    """Parse and validate scenario JSON text.

    Raises
    ------
    ScenarioError
        Invalid JSON or a broken rule; the message starts with ``source``.
    """
    from controllers.files import parse_json_text

    # guarded: huge integers, deep nesting, NaN -> ScenarioError naming the source
    doc = parse_json_text(text, source, error=ScenarioError, what="scenario file")
    try:
        return scenario_from_dict(doc)
    except ScenarioError as err:
        raise ScenarioError(f"{source}: {err}") from None


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario file (see ``docs/scenario-format.md``)."""
    from controllers.files import read_text_file

    p = Path(path)
    text = read_text_file(p, "scenario file", error=ScenarioError)
    return parse_scenario(text, source=str(p))


def _num_out(x: float) -> float | None:
    return None if x == _INF else x


def scenario_to_dict(sc: Scenario) -> dict[str, Any]:
    """The canonical JSON document of a scenario (every key written; ``inf`` as ``null``)."""
    nom = sc.nominal
    nd: dict[str, Any] = {"kind": nom.kind.value}
    if nom.kind is NominalKind.PCC:
        nd["profile"] = {"s": list(nom.s), "v": list(nom.v)}
        if nom.alpha_cc is not None:
            nd["alpha_cc"] = nom.alpha_cc
    elif nom.kind is NominalKind.CONSTANT:
        nd["u"] = nom.u
    elif nom.kind is NominalKind.SCHEDULE:
        nd["segments"] = [{"duration": s.duration, "u": s.u} for s in nom.segments]
    im = sc.implementation
    me = sc.measurement
    doc: dict[str, Any] = {
        "version": SCENARIO_VERSION,
        "name": sc.name,
        "description": sc.description,
        "duration": sc.duration,
        "dt": sc.dt,
        "seed": sc.seed,
        "initial": {"h": sc.initial.h, "v": sc.initial.v, "v1": sc.initial.v1, "s": sc.initial.s},
        "lead": {
            "segments": [{"duration": s.duration, "a1": s.a1} for s in sc.lead.segments],
            "v1_min": sc.lead.v1_min,
            "v1_max": _num_out(sc.lead.v1_max),
        },
        "cut_ins": [
            {k: v for k, v in (("t", c.t), ("gap", c.gap), ("margin", c.margin), ("v", c.v),
                               ("a", c.a), ("t_out", c.t_out))
             if v is not None or k == "t_out"}
            for c in sc.cut_ins
        ],
        "radar": {"enabled": sc.radar.enabled, "range": _num_out(sc.radar.range),
                  "noise_h": sc.radar.noise_h, "noise_v": sc.radar.noise_v},
        "v2x": {"enabled": sc.v2x.enabled, "period": sc.v2x.period, "loss": sc.v2x.loss,
                "latency": sc.v2x.latency, "noise_h": sc.v2x.noise_h, "noise_v": sc.v2x.noise_v,
                "extrapolate": sc.v2x.extrapolate},
        "nominal": nd,
        "implementation": {"dt_c": im.dt_c, "lag": im.lag, "lag_start": im.lag_start.value,
                           "model": im.model.value,
                           "grade": {"s": list(im.grade_s), "phi": list(im.grade_phi)},
                           "grade_error": im.grade_error},
        "measurement": {"e_h": me.e_h, "e_v": me.e_v, "e_v1": me.e_v1, "mode": me.mode.value,
                        "corners": [{"duration": c.duration, "h": c.h, "v": c.v, "v1": c.v1}
                                    for c in me.corners]},
        "check": {"tol": sc.check.tol},
    }
    if sc.config is not None:
        doc["config"] = {"name": sc.config.name, "sha256": sc.config.sha256, "text": sc.config.text}
    if sc.expected is not None:
        doc["expected"] = {"min_b": sc.expected.min_b, "violated": sc.expected.violated}
    return doc


def scenario_to_json(sc: Scenario) -> str:
    """Canonical JSON text (2-space indent, floats as the shortest round-tripping decimal)."""
    return json.dumps(scenario_to_dict(sc), indent=2, allow_nan=False) + "\n"


def save_scenario(sc: Scenario, path: str | Path) -> Path:
    """Write :func:`scenario_to_json` to ``path`` (parents created)."""
    from controllers.files import atomic_write_text

    p = Path(path)
    atomic_write_text(p, scenario_to_json(sc))  # temp file + rename: never half a scenario
    return p
