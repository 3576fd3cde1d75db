"""The paper's experiments in simulation: on-track (``sec:NPG``) and highway (``sec:Kentucky``).

Each experiment drives the truck over a bundled route (``controllers/routes``, SYNTHETIC
imitations of the paper's roads) with the full truck model ``eq:vehiclemodel2`` (grade,
rolling resistance, air drag, a low-level controller compensating ``f1``/``f2``), three
ways, as in ``tab:NPG_results`` / ``tab:Kentucky_results``:

* ``PCC`` -- the predictive cruise controller ``eq:nominalcontroller`` alone, no
  preceding vehicle (radar and V2X off), tracking the optimal-in-energy profile
  ``v_PCC(s)`` of ``eq:PCCoptimization`` (:mod:`controllers.pcc_solver`);
* ``CCC`` (track) / ``ACC/CCC`` (highway) -- the safety-oriented controllers only
  (``eq:safecontroller`` on V2X, and on radar where the truck has one; the nominal slot of
  ``eq:safetyfilter`` is left open), behind the connected vehicle (CV);
* ``filter`` -- the safety filter ``eq:safetyfilter``, ``min(u_ACC, u_CCC, u_PCC)``, behind
  the same CV.

The CV's speed profile is designed like the paper's. Track: heavy traffic with slowdowns
and stops (``fig:NPG_ACC``), below the road's speed limit. Highway: the CV slows down so
that the truck catches up (Sec. A, B, C of ``fig:Kentucky_INT``), accelerates uphill at the
start of both climbs (energy-adverse), and non-connected vehicles (nCVs) cut in between
the truck and the CV (faster ones the ACC ignores, and a slower one it engages). On the
synthetic highway (15.6 km, its length chosen so that the paper's finish times of 577 to
583 s are drivable by the paper's 93 kW truck, see ``controllers/routes/_generate.py``) the
climbs start at about 3 km and 11 km; the paper's road has its uphill accelerations at
3 km and 14.5 km, where ours runs downhill.

The CV profile is a target speed along the CV's position (cruise speed capped by the road
limit, slowdowns and stops) smoothed by forward/backward passes with the CV's acceleration
limits, so ``v1^2`` is linear in position between grid points and the profile is an exact
sequence of constant accelerations (:class:`verify.scenario.LeadProfile`).

Finish times: like the paper's PCC travel-time budget taken from a benchmark run
(``sec:nominalcontroller``), the PCC budget ``t_max`` is the finish time the CCC run is
expected to have behind the nominal CV (the CV's time to reach ``s_f`` plus the
equilibrium headway of the range policy), so PCC and CCC finish at similar times; where
that is tighter than 1.01 x the least feasible time (the highway: 575.9 s against
1.01 x 572.4 s), the budget is the latter. ``ExperimentSpec.t_max`` overrides it.

Repetitions: ``runs`` noisy repetitions (the paper repeated each configuration 8-10
times) differ by seeded small variations of the CV profile (speeds, event positions,
standstill times), sensor noise (radar, V2X GPS noise, packet loss and latency), a
sampled controller and an error in the low-level controller's grade estimate. A separate
*ideal* repetition (nominal CV profile, exact sensors, no grade error, controller every
step) backs the safety claim: the filter keeps ``b = h - rho(v, v1) >= 0``.

Energies are ``w`` (``eq:energy`` with ``eq:drivetorque_from_accel``) at the moment the
truck crosses the end of the route ``s_f``; savings are per repetition against the CCC run
of the same repetition (same CV, same noise seed).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from controllers.errors import ConfigError, UnknownNameError

from .scenario import (
    CutIn,
    ImplementationSpec,
    InitialState,
    LeadProfile,
    LeadSegment,
    NominalKind,
    NominalSpec,
    RadarSpec,
    Scenario,
    TruckModel,
    V2XSpec,
)
from .simulator import SimulationResult, simulate

__all__ = [
    "B_TOL",
    "CONTROLLERS",
    "EXPERIMENT_NAMES",
    "PAPER_VALUES",
    "SpeedEvent",
    "CVDesign",
    "CVProfile",
    "CutInDesign",
    "Perturbation",
    "ExperimentSpec",
    "RunMetrics",
    "ExperimentResult",
    "get_experiment",
    "experiment_names",
    "cv_profile",
    "equilibrium_headway",
    "perturbed_design",
    "build_scenarios",
    "run_experiment",
    "experiment_document",
    "table_rows",
    "plot_traces",
    "plot_energy",
]

#: The three runs of every experiment, in table order.
CONTROLLERS = ("PCC", "CCC", "filter")
#: Trace sample spacing the experiments record [s] (``record_every * dt``).
_RECORD_PERIOD = 0.1
#: Headway [m] of the (absent) CV in the PCC-alone run: far beyond every sensor.
_FAR = 1.0e6


# ---------------------------------------------------------------------------------------
# the CV's speed profile
# ---------------------------------------------------------------------------------------
def _check(value: object, name: str, meaning: str, *, lo: float | None = None,
           strict: bool = False) -> float:
    try:
        x = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise ConfigError(f"{name} = {value!r}: must be a number ({meaning})") from None
    if not math.isfinite(x):
        raise ConfigError(f"{name} = {value}: must be finite ({meaning})")
    if lo is not None and (x <= lo if strict else x < lo):
        raise ConfigError(f"{name} = {value}: must be {'>' if strict else '>='} {lo:g} ({meaning})")
    return x


@dataclass(frozen=True, kw_only=True)
class SpeedEvent:
    """A traffic event on the CV's path: its speed is at most ``v`` at position ``s``.

    Attributes
    ----------
    s : float
        Road position of the CV [m].
    v : float
        Speed there [m/s], ``>= 0``; ``0`` is a stop (red squares in ``fig:NPG_ACC``),
        ``> 0`` a slowdown (magenta triangles).
    dwell : float
        Standstill time of a stop [s], ``>= 0`` (slowdowns: 0).
    label : str
        Name shown in figures (e.g. ``"stop"``, ``"Sec. A"``).
    """

    s: float
    v: float
    dwell: float = 0.0
    label: str = ""

    def __post_init__(self) -> None:
        object.__setattr__(self, "s", _check(self.s, "event.s", "CV position, m", lo=0))
        object.__setattr__(self, "v", _check(self.v, "event.v", "CV speed, m/s", lo=0))
        object.__setattr__(self, "dwell", _check(self.dwell, "event.dwell", "standstill time, s", lo=0))
        if self.dwell > 0 and self.v > 0:
            raise ConfigError(f"event at s = {self.s:g} m: dwell = {self.dwell:g} s needs v = 0 "
                              f"(a stop), got v = {self.v:g} m/s")


@dataclass(frozen=True, kw_only=True)
class CVDesign:
    """How the CV drives: cruise speeds, events, acceleration limits.

    Attributes
    ----------
    cruise : tuple of (float, float)
        ``(s_from [m], v [m/s])``: the CV's desired speed from road position ``s_from`` on
        (piecewise constant; the first entry must start at 0).
    events : tuple of SpeedEvent
        Slowdowns and stops.
    a_acc, a_dec : float
        The CV's acceleration and deceleration [m/s^2], ``> 0``.
    v_end : float
        Speed [m/s] the CV slows to for the finish (reached when the truck, following at
        the range policy's equilibrium headway, is at the end of the route).
    road_margin : float
        The CV stays this much below the road's speed limit ``v_max(s)`` [m/s].
    ds : float
        Grid spacing of the profile [m].
    """

    cruise: tuple[tuple[float, float], ...]
    events: tuple[SpeedEvent, ...] = ()
    a_acc: float = 1.0
    a_dec: float = 1.5
    v_end: float = 2.5
    road_margin: float = 0.5
    ds: float = 5.0

    def __post_init__(self) -> None:
        cruise = tuple((float(a), float(b)) for a, b in self.cruise)
        if not cruise or cruise[0][0] != 0.0:
            raise ConfigError("cruise: must start with an entry (0, v) (desired CV speed from s = 0)")
        for i, (a, b) in enumerate(cruise):
            _check(b, f"cruise[{i}].v", "desired CV speed, m/s", lo=0, strict=True)
            if i and a <= cruise[i - 1][0]:
                raise ConfigError(f"cruise[{i}].s_from = {a:g}: must be > cruise[{i - 1}].s_from = "
                                  f"{cruise[i - 1][0]:g} (increasing positions, m)")
        object.__setattr__(self, "cruise", cruise)
        object.__setattr__(self, "events", tuple(sorted(self.events, key=lambda e: e.s)))
        for key, meaning in (("a_acc", "CV acceleration, m/s^2"), ("a_dec", "CV deceleration, m/s^2"),
                             ("ds", "profile grid, m")):
            object.__setattr__(self, key, _check(getattr(self, key), key, meaning, lo=0, strict=True))
        object.__setattr__(self, "v_end", _check(self.v_end, "v_end", "final CV speed, m/s", lo=0,
                                                 strict=True))
        object.__setattr__(self, "road_margin", _check(self.road_margin, "road_margin",
                                                       "margin below v_max(s), m/s", lo=0))


@dataclass(frozen=True, kw_only=True, eq=False)
class CVProfile:
    """The CV's motion: a :class:`LeadProfile` and its nominal trajectory.

    Attributes
    ----------
    lead : LeadProfile
        Constant-acceleration segments from ``t = 0`` (``v1`` capped at ``v1_max``).
    t, s1, v1 : numpy.ndarray
        The exact trajectory at the segment ends: time [s], road position [m], speed [m/s].
    """

    lead: LeadProfile
    t: np.ndarray
    s1: np.ndarray
    v1: np.ndarray

    def speed_at(self, t: np.ndarray | float) -> np.ndarray:
        """CV speed [m/s] at times ``t`` [s] (piecewise linear in time: exact)."""
        return np.interp(t, self.t, self.v1)

    def position_at(self, t: np.ndarray | float) -> np.ndarray:
        """CV position [m] at times ``t`` [s] (exact: trapezoid within each segment)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        k = np.clip(np.searchsorted(self.t, t, side="right") - 1, 0, self.t.size - 2)
        tau = np.clip(t - self.t[k], 0.0, None)
        dur = self.t[k + 1] - self.t[k]
        a = np.divide(self.v1[k + 1] - self.v1[k], dur, out=np.zeros_like(dur), where=dur > 0)
        inside = tau <= dur
        s_in = self.s1[k] + self.v1[k] * tau + 0.5 * a * tau ** 2
        s_out = self.s1[k + 1] + self.v1[k + 1] * (tau - dur)  # after the last segment
        return np.where(inside, s_in, s_out)


def cv_profile(design: CVDesign, route, *, s_start: float, v_start: float, s_stop: float,
               s_end_from: float = math.inf, v1_max: float = math.inf) -> CVProfile:
    """The CV's motion from road position ``s_start`` (speed ``v_start``) to ``s_stop``.

    Target speed on a grid of spacing ``design.ds``: the cruise speed, capped by the road
    limit ``v_max(s) - road_margin`` (within the route) and by the events; ``v_end`` from
    ``s_end_from`` on; then a forward pass (``v^2`` grows at most
    ``2 a_acc ds``) and a backward pass (falls at most ``2 a_dec ds``). Between grid points
    ``v^2`` is linear in ``s``: constant acceleration, exact segments.

    Parameters
    ----------
    design : CVDesign
    route : controllers.route.Route
        Road speed limits ``v_max(s)``.
    s_start, v_start : float
        Initial position [m] and speed [m/s] of the CV.
    s_stop : float
        Last position of the profile [m] (the CV cruises on at its last speed).
    s_end_from : float
        Position [m] from which the CV drives at ``design.v_end`` (the finish).
    v1_max : float
        Speed cap of the lead in the simulator [m/s] (checked).

    Raises
    ------
    ConfigError
        An event outside ``[s_start, s_stop]``, two stops on adjacent grid points, or a
        profile that cannot start at ``v_start``.
    """
    ds = design.ds
    n = max(2, int(math.ceil((s_stop - s_start) / ds)) + 1)
    s = s_start + ds * np.arange(n)
    starts = np.array([c[0] for c in design.cruise])
    speeds = np.array([c[1] for c in design.cruise])
    v_des = speeds[np.clip(np.searchsorted(starts, s, side="right") - 1, 0, None)]
    on_road = s <= route.s[-1]
    road = np.interp(s, route.s, route.v_max) - design.road_margin
    v_des = np.where(on_road, np.minimum(v_des, road), v_des)
    v_des = np.where(s >= s_end_from, design.v_end, v_des)
    dwell = np.zeros(n)
    for ev in design.events:
        if not (s_start < ev.s < s[-1]):
            raise ConfigError(f"event {ev.label or ''} at s = {ev.s:g} m: must lie inside the CV's "
                              f"path ({s_start:g}, {s[-1]:g}) m")
        i = int(round((ev.s - s_start) / ds))
        v_des[i] = min(v_des[i], ev.v)
        dwell[i] = max(dwell[i], ev.dwell)
    v_des = np.maximum(v_des, 0.0)
    v_des[0] = v_start
    v2 = v_des ** 2
    for i in range(n - 1):  # forward: acceleration limit
        v2[i + 1] = min(v2[i + 1], v2[i] + 2 * design.a_acc * ds)
    for i in range(n - 2, -1, -1):  # backward: deceleration limit
        v2[i] = min(v2[i], v2[i + 1] + 2 * design.a_dec * ds)
    v = np.sqrt(v2)
    if v[0] < v_start - 1e-9:
        raise ConfigError(f"CV profile: cannot start at v1 = {v_start:g} m/s: the first event is "
                          f"closer than the braking distance v^2/(2 a_dec) = "
                          f"{v_start ** 2 / (2 * design.a_dec):.4g} m")
    if np.any((v[:-1] == 0) & (v[1:] == 0)):
        raise ConfigError("CV profile: two stops on adjacent grid points; move the stops apart")
    if np.max(v) > v1_max + 1e-9:
        raise ConfigError(f"CV profile: speed {np.max(v):.4g} m/s above the lead's cap v1_max = "
                          f"{v1_max:g} m/s; lower the cruise speeds")
    segs: list[tuple[float, float]] = []  # (duration, a1)
    ts, ss, vs = [0.0], [float(s[0])], [float(v[0])]

    def push(duration: float, a: float, s_end: float, v_end: float) -> None:
        if segs and abs(segs[-1][1] - a) <= 1e-12:
            segs[-1] = (segs[-1][0] + duration, a)
        else:
            segs.append((duration, a))
        ts.append(ts[-1] + duration)
        ss.append(s_end)
        vs.append(v_end)

    for i in range(n - 1):
        if dwell[i] > 0 and v[i] == 0:
            push(dwell[i], 0.0, float(s[i]), 0.0)
        va, vb = float(v[i]), float(v[i + 1])
        duration = 2 * ds / (va + vb)
        push(duration, (vb * vb - va * va) / (2 * ds), float(s[i + 1]), vb)
    lead = LeadProfile(segments=tuple(LeadSegment(duration=d, a1=a) for d, a in segs),
                       v1_min=0.0, v1_max=v1_max)
    return CVProfile(lead=lead, t=np.array(ts), s1=np.array(ss), v1=np.array(vs))


@dataclass(frozen=True, kw_only=True)
class CutInDesign:
    """A non-connected vehicle cutting in between the truck and the CV (``fig:scheme`` (c)).

    Attributes
    ----------
    s : float
        Road position of the truck [m] where it happens (converted to a time with the
        nominal CV trajectory and the equilibrium headway).
    dv : float
        Its speed minus the CV's nominal speed at that time [m/s] (> 0: faster, ACC is not
        engaged; < 0: slower, ACC engages).
    margin : float
        ``b = h - rho(v, v1)`` at the cut-in [m], ``>= 0`` (it cuts in outside the truck's
        critical distance).
    duration : float
        Time it stays in the lane [s].
    a : float
        Its acceleration while in the lane [m/s^2].
    """

    s: float
    dv: float
    margin: float
    duration: float
    a: float = 0.0

    def __post_init__(self) -> None:
        _check(self.s, "cut_in.s", "truck position, m", lo=0)
        _check(self.dv, "cut_in.dv", "nCV speed minus CV speed, m/s")
        _check(self.margin, "cut_in.margin", "b at the cut-in, m", lo=0)
        _check(self.duration, "cut_in.duration", "time in the lane, s", lo=0, strict=True)
        _check(self.a, "cut_in.a", "nCV acceleration, m/s^2")


@dataclass(frozen=True, kw_only=True)
class Perturbation:
    """What differs between the noisy repetitions (all seeded).

    Attributes
    ----------
    speed_rel : float
        Std of the relative change of every cruise and slowdown speed of the CV [-].
    position_std : float
        Std of the shift of every event's position [m].
    dwell_rel : float
        Std of the relative change of every standstill time [-].
    grade_error_std : float
        Std of the low-level controller's grade-estimate error [rad] (one value per run).
    radar_noise_h, radar_noise_v : float
        Radar headway [m] and speed [m/s] noise std.
    v2x_period, v2x_latency, v2x_loss : float
        V2X packet period [s], latency [s], loss probability.
    v2x_noise_h, v2x_noise_v : float
        GPS position [m] and speed [m/s] noise std on the V2X data.
    dt_c : float
        Controller sample period [s] (zero-order hold).
    """

    speed_rel: float = 0.02
    position_std: float = 10.0
    dwell_rel: float = 0.2
    grade_error_std: float = 0.002
    radar_noise_h: float = 0.3
    radar_noise_v: float = 0.1
    v2x_period: float = 0.1
    v2x_latency: float = 0.1
    v2x_loss: float = 0.02
    v2x_noise_h: float = 0.5
    v2x_noise_v: float = 0.1
    dt_c: float = 0.1

    def __post_init__(self) -> None:
        for f in ("speed_rel", "position_std", "dwell_rel", "grade_error_std", "radar_noise_h",
                  "radar_noise_v", "v2x_period", "v2x_latency", "v2x_loss", "v2x_noise_h",
                  "v2x_noise_v"):
            object.__setattr__(self, f, _check(getattr(self, f), f, "perturbation std / setting", lo=0))
        object.__setattr__(self, "dt_c", _check(self.dt_c, "dt_c", "controller period, s", lo=0,
                                                strict=True))


def perturbed_design(design: CVDesign, rng: np.random.Generator, pert: Perturbation) -> CVDesign:
    """A small random variation of ``design`` (the paper's live CV re-enacting the profile).

    Cruise speeds and slowdown speeds are scaled by ``1 + N(0, speed_rel)`` (clipped to
    +-3 std), event positions shifted by ``N(0, position_std)``, standstill times scaled
    by ``1 + N(0, dwell_rel)`` (at least 1 s).
    """
    def scale(std: float) -> float:
        return 1.0 + std * float(np.clip(rng.standard_normal(), -3, 3))

    cruise = tuple((a, b * scale(pert.speed_rel)) for a, b in design.cruise)
    events = tuple(
        replace(ev, s=ev.s + pert.position_std * float(np.clip(rng.standard_normal(), -3, 3)),
                v=ev.v * scale(pert.speed_rel),
                dwell=max(1.0, ev.dwell * scale(pert.dwell_rel)) if ev.dwell > 0 else 0.0)
        for ev in design.events)
    return replace(design, cruise=cruise, events=events)


# ---------------------------------------------------------------------------------------
# experiment definitions
# ---------------------------------------------------------------------------------------
@dataclass(frozen=True, kw_only=True)
class ExperimentSpec:
    """One of the paper's experiments.

    Attributes
    ----------
    name : str
        ``"track"`` or ``"highway"`` (also the preset and route name).
    title : str
        One line for tables and reports.
    route : str or controllers.route.Route
        Bundled route name (:func:`controllers.routes.route_path`), or a route (a variation
        of the experiment, e.g. the track with its elevation flattened).
    preset : str
        Parameter preset (:func:`controllers.presets.preset_path`).
    v0, vf : float
        Truck speed at the start and the end of the route [m/s] (PCC boundary conditions).
    cv : CVDesign
        The CV's profile.
    cut_ins : tuple of CutInDesign
        nCVs cutting in (CCC and filter runs).
    radar : bool
        Whether the truck uses its radar (ACC in the filter); the track runs use V2X only.
    radar_range : float
        Radar detection range [m].
    perturbation : Perturbation
        Differences between repetitions.
    controller_names : dict
        Table labels of the three runs.
    dt : float
        Simulation step [s].
    t_max : float or None
        PCC travel-time budget [s]; ``None``: the CCC run's expected finish (at least 1.01 x
        the least feasible time), like the paper's budget from a benchmark run.
    findings : tuple of str
        Why this experiment's numbers differ from the paper's, as measured with
        ``tests/benchmarks/experiment_variations.py`` (one variation at a time); written to the
        experiment document and shown in its report. Measurements of the bundled design,
        not of the run at hand: the script re-measures them.
    """

    name: str
    title: str
    route: Any
    preset: str
    v0: float
    vf: float
    cv: CVDesign
    cut_ins: tuple[CutInDesign, ...] = ()
    radar: bool = True
    radar_range: float = math.inf
    perturbation: Perturbation = field(default_factory=Perturbation)
    controller_names: Mapping[str, str] = field(default_factory=lambda: {
        "PCC": "PCC", "CCC": "CCC", "filter": "safety filter"})
    dt: float = 0.05
    t_max: float | None = None
    findings: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        from controllers.route import Route

        if not isinstance(self.route, (str, Route)):
            raise ConfigError(f"route = {self.route!r}: must be a bundled route name or a Route")
        if self.t_max is not None:
            object.__setattr__(self, "t_max", _check(self.t_max, "t_max",
                                                     "PCC travel-time budget, s", lo=0, strict=True))
        for key, meaning in (("v0", "truck speed at the start, m/s"),
                             ("vf", "truck speed at the end, m/s"), ("dt", "simulation step, s")):
            object.__setattr__(self, key, _check(getattr(self, key), key, meaning, lo=0, strict=True))
        if not float(self.radar_range) > 0:
            raise ConfigError(f"radar_range = {self.radar_range}: must be > 0 (m; inf = unlimited)")
        object.__setattr__(self, "cut_ins", tuple(self.cut_ins))
        object.__setattr__(self, "findings", tuple(str(f) for f in self.findings))
        for ctrl in CONTROLLERS:
            if ctrl not in self.controller_names:
                raise ConfigError(f"controller_names: missing {ctrl!r} (table labels of the three runs)")


#: The paper's reported values (tab:NPG_results "Recorded" and "Live"; tab:Kentucky_results).
#: Entries: ``energy`` [J/kg], ``saving`` [%] as ``(mean, std)`` or a number, ``finish_time`` [s].
PAPER_VALUES: dict[str, dict[str, dict[str, Any]]] = {
    "track": {
        "PCC": {"saving": (23.0, 4.0), "saving_live": (25.0, 4.0)},
        "CCC": {},
        "filter": {"saving": (18.0, 3.0), "saving_live": (18.0, 5.0)},
    },
    "highway": {
        "PCC": {"energy": 6396.0, "saving": 3.6, "finish_time": 579.0},
        "CCC": {"energy": 6635.0, "finish_time": 577.0},
        "filter": {"energy": 6350.0, "saving": 4.3, "finish_time": 583.0},
    },
}

#: Measured with ``python tests/benchmarks/experiment_variations.py --runs 4 --dt 0.1`` (seed 0),
#: one change at a time; the table is in docs/experiments.md.
_TRACK_FINDINGS = (
    "The PCC's travel-time budget sets most of the gap. The experiment gives PCC the CCC run's "
    "finish time, t_max = 379 s = 1.44 x the least time of the track (262.7 s), and PCC saves "
    "52.5 ± 0.3 %. With t_max = 1.05 / 1.08 / 1.1 / 1.15 / 1.2 / 1.3 x the least time it saves "
    "8.0 / 17.4 / 22.5 / 32.4 / 39.4 / 47.5 %: the paper's 23 ± 4 % corresponds to a budget of "
    "about 1.1 x the least time (289 s). The paper takes its budget from an expert driver's "
    "benchmark run and reports neither it nor the track finish times.",
    "No single budget gives both of the paper's savings with this CV: at 1.1 x the PCC profile is "
    "faster than the CV, the filter follows the CV with CCC and saves 1.4 ± 0.4 % (paper 18 ± 3 %); "
    "at 1.2 x PCC saves 39.4 % and the filter 21.0 %. Without the CV's two stops and with "
    "t_max = 1.2 x the least time: PCC 32.9 ± 0.6 %, filter 23.0 ± 2.2 %.",
    "The CV profile sets the CCC energy: without the two stops CCC uses 510 instead of 564 J/kg "
    "and PCC saves 40.9 %; with the stops turned into slowdowns to 4 m/s 47.2 %; with no events "
    "at all 30.4 %; with gentler CV accelerations (0.3 / 0.5 m/s²) 51.7 %. The paper's recorded "
    "CV profile (fig:NPG_ACC) is not published as data.",
    "The grade hardly matters on the track: with the elevation flattened PCC saves 53.6 ± 0.4 % "
    "and the filter 42.4 ± 0.4 % (bundled: 52.5 % and 43.3 %).",
)

_TRACK = ExperimentSpec(
    name="track",
    title="On-track experiments (sec:NPG): PCC, CCC and the safety filter behind a CV in heavy traffic",
    route="track",
    preset="track",
    v0=2.5,
    vf=2.5,
    cv=CVDesign(
        cruise=((0.0, 10.0),),  # capped by v_max(s) - 0.5 at the turns (8 m/s) and the rough section
        events=(
            SpeedEvent(s=640.0, v=4.0, label="slowdown"),
            SpeedEvent(s=1230.0, v=0.0, dwell=5.0, label="stop"),
            SpeedEvent(s=1680.0, v=0.0, dwell=5.0, label="stop"),
            SpeedEvent(s=2450.0, v=5.0, label="slowdown"),
        ),
        a_acc=0.5,
        a_dec=0.8,
        v_end=2.5,
        road_margin=0.5,
    ),
    radar=False,  # sec:NPG: closed track without nCVs, CCC on V2X only
    controller_names={"PCC": "PCC", "CCC": "CCC", "filter": "safety filter"},
    findings=_TRACK_FINDINGS,
)

#: Measured with 4 noisy repetitions, dt = 0.1 s, seed 0 (docs/experiments.md).
_HIGHWAY_FINDINGS = (
    "Finish times: on the 15.6 km route (its length chosen so that the paper's 577 to 583 s are "
    "drivable by the 93 kW truck: the least time is 572.4 s) the runs finish in 579 / 579 / 584 s "
    "(PCC / ACC/CCC / filter; paper 579 / 577 / 583 s).",
    "Energies: the model's energy is almost all the work against drag and rolling resistance, "
    "(k_air v²/m_eff + g gamma m/m_eff) x 15.6 km = 5636 J/kg at the average speed of 26.9 m/s; "
    "the runs use 5620 / 5730 / 5567 J/kg. The paper's 6396 / 6635 / 6350 J/kg are 14 to 16 % "
    "higher; without the paper's measured road and torques this part of the gap is not attributed "
    "further here.",
    "Savings (1.9 / 2.8 % against the paper's 3.6 / 4.3 %) come from the hills and the CV's "
    "energy-adverse accelerations: with the elevation flattened they fall to 1.2 / 1.6 %, without "
    "the nCV cut-ins they are 1.6 / 2.0 %. The synthetic climbs (from about 3 km and 11 km) are "
    "not the paper's (uphill accelerations at 3 km and 14.5 km).",
)

_HIGHWAY = ExperimentSpec(
    name="highway",
    title="Highway experiments (sec:Kentucky): PCC, ACC/CCC and the safety filter behind a CV, "
          "with nCV cut-ins",
    route="highway",
    preset="highway",
    v0=26.0,
    vf=26.0,
    cv=CVDesign(
        # cruise speeds: the paper's CV design ("a similar finish time as the PCC run") on
        # the 15.6 km route: 0.7 m/s above the 19 km route's design, so the ACC/CCC run
        # finishes in about 579 s (tab:Kentucky_results: 577 s; PCC 579 s)
        cruise=(
            (0.0, 27.2),
            (3000.0, 28.2),    # uphill acceleration on the first climb (energy-adverse)
            (5400.0, 26.3),    # slower on the descent
            (8200.0, 27.2),
            (11000.0, 28.2),   # uphill acceleration on the second climb
            (13300.0, 26.3),   # slower on the descent, to the end
        ),
        events=(
            SpeedEvent(s=2100.0, v=25.2, label="Sec. A"),   # the truck catches up and engages
            SpeedEvent(s=10400.0, v=24.0, label="Sec. C"),
        ),
        a_acc=0.3,
        a_dec=0.4,
        v_end=26.0,
        road_margin=0.0,
        ds=10.0,
    ),
    cut_ins=(
        CutInDesign(s=4500.0, dv=2.0, margin=30.0, duration=25.0),    # faster: ACC ignores it
        CutInDesign(s=7500.0, dv=-1.5, margin=15.0, duration=20.0),   # Sec. B: ACC engages
        CutInDesign(s=15500.0, dv=2.0, margin=30.0, duration=25.0),   # faster again
    ),
    radar=True,
    radar_range=150.0,
    # an expert driver re-enacts 26.5 m/s to about +-0.15 m/s: 2 % would shift the drag
    # energy by more than the saving being measured
    perturbation=Perturbation(speed_rel=0.005, position_std=20.0),
    controller_names={"PCC": "PCC", "CCC": "ACC/CCC", "filter": "safety filter"},
    findings=_HIGHWAY_FINDINGS,
)

_EXPERIMENTS = {"track": _TRACK, "highway": _HIGHWAY}
#: Names of the defined experiments.
EXPERIMENT_NAMES: tuple[str, ...] = tuple(_EXPERIMENTS)


def experiment_names() -> tuple[str, ...]:
    """Names of the defined experiments (``track``, ``highway``)."""
    return EXPERIMENT_NAMES


def get_experiment(name: str) -> ExperimentSpec:
    """The experiment called ``name``.

    Raises
    ------
    UnknownNameError
        With a close-match suggestion.
    """
    if name not in _EXPERIMENTS:
        import difflib

        close = difflib.get_close_matches(str(name), EXPERIMENT_NAMES, n=1)
        hint = f"did you mean {close[0]!r}?" if close else f"known: {', '.join(EXPERIMENT_NAMES)}"
        raise UnknownNameError(f"experiment {name!r}: no such experiment; {hint}")
    return _EXPERIMENTS[name]


# ---------------------------------------------------------------------------------------
# scenarios of one experiment
# ---------------------------------------------------------------------------------------
def _ccc_floats(config) -> tuple[float, float, float]:
    c = config.ccc
    return float(c.h_st), float(c.kappa), float(c.v_max)


def equilibrium_headway(config, v: np.ndarray | float) -> np.ndarray:
    """``V^{-1}(v) = h_st + v/kappa`` [m] (``eq:rangepolicy``), the range policy's target headway."""
    h_st, kappa, v_max = _ccc_floats(config)
    return h_st + np.minimum(np.asarray(v, dtype=float), v_max) / kappa


def _follower_time(profile: CVProfile, config, s_truck: float, *, t_end: float) -> float:
    """First time [s] a truck following the CV at the equilibrium headway reaches ``s_truck``."""
    t = np.arange(0.0, t_end, 0.1)
    pos = profile.position_at(t) - equilibrium_headway(config, profile.speed_at(t))
    k = int(np.searchsorted(np.maximum.accumulate(pos), s_truck))
    if k >= t.size:
        raise ConfigError(f"the CV profile does not bring a follower to s = {s_truck:g} m within "
                          f"{t_end:g} s; check the CV design")
    if k == 0:
        return 0.0
    p0, p1 = pos[k - 1], pos[k]
    return float(t[k - 1] + 0.1 * (s_truck - p0) / (p1 - p0)) if p1 > p0 else float(t[k])


@dataclass(frozen=True, eq=False)
class _Plan:
    """Everything the repetitions share: route, grade, PCC profile, timings."""

    spec: ExperimentSpec
    config: Any
    route: Any
    phi: np.ndarray
    pcc: Any           # PCCSolution
    t_max: float
    t_ccc_estimate: float
    h0: float
    duration: float
    cv_nominal: CVProfile
    t_max_rule: str = ""


def _cv_for(spec: ExperimentSpec, config, route, h0: float, design: CVDesign) -> CVProfile:
    """The CV's motion for ``design``: from ``h0`` ahead of the truck to 400 m past ``s_f``,
    slowing to ``v_end`` where a follower at the equilibrium headway crosses ``s_f``."""
    s_f = float(route.s[-1])
    return cv_profile(design, route, s_start=h0, v_start=spec.v0, s_stop=s_f + 400.0,
                      s_end_from=s_f + float(equilibrium_headway(config, design.v_end)),
                      v1_max=float(config.domain.v1[1]))


def _plan(spec: ExperimentSpec, config) -> _Plan:
    from controllers.pcc_solver import PCCProblem
    from controllers.routes import load_bundled_route

    route = load_bundled_route(spec.route) if isinstance(spec.route, str) else spec.route
    phi = np.asarray(route.slope(), dtype=float)
    h0 = float(equilibrium_headway(config, spec.v0))
    cv = _cv_for(spec, config, route, h0, spec.cv)
    horizon = float(cv.t[-1]) + 600.0
    t_ccc = _follower_time(cv, config, float(route.s[-1]), t_end=horizon)

    pcc = config.pcc
    if pcc is None:
        raise ConfigError(f"configuration {config.name!r}: has no [pcc] section: the experiment needs "
                          "v_min, u_dr_max, u_br_max of eq:PCCoptimization")
    p_max = config.limits.max_power
    problem = PCCProblem(route, config.vehicle, u_dr_max=pcc.u_dr_max, u_br_max=pcc.u_br_max,
                         p_max=None if p_max is None else float(p_max), v0=spec.v0, vf=spec.vf,
                         v_min=float(pcc.v_min) if pcc.v_min > 0 else None)
    t_least = problem.minimum_time_value()
    if t_least is None:
        raise ConfigError(f"route {route.name!r}: no speed profile meets the PCC limits of "
                          f"{config.name!r}; check [pcc] and the route's v_min/v_max")
    # the budget from the benchmark (CCC) run, never tighter than 1 % above the least time
    if spec.t_max is not None:
        t_max, rule = float(spec.t_max), "given by the experiment's t_max"
    elif t_ccc >= 1.01 * t_least:
        t_max, rule = t_ccc, "the expected CCC finish time behind the nominal CV"
    else:
        t_max, rule = 1.01 * t_least, (f"1.01 x the least feasible time {t_least:.1f} s; the "
                                       f"expected CCC finish {t_ccc:.1f} s is tighter")
    sol = problem.solve(t_max)
    if not sol.feasible:
        raise ConfigError(f"PCC profile on {route.name!r} with t_max = {t_max:.1f} s: {sol.message}")
    duration = math.ceil((1.5 * max(t_ccc, t_max) + 120.0) / 10.0) * 10.0
    return _Plan(spec=spec, config=config, route=route, phi=phi, pcc=sol, t_max=t_max,
                 t_ccc_estimate=t_ccc, h0=h0, duration=duration, cv_nominal=cv,
                 t_max_rule=rule)


def _cut_ins(plan: _Plan, cv: CVProfile) -> tuple[CutIn, ...]:
    out = []
    v_cap = float(plan.config.domain.v1[1])
    for c in plan.spec.cut_ins:
        t = _follower_time(cv, plan.config, c.s, t_end=plan.duration)
        v = float(np.clip(cv.speed_at(t) + c.dv, 0.0, v_cap))
        out.append(CutIn(t=round(t, 1), v=v, margin=c.margin, a=c.a, t_out=round(t, 1) + c.duration))
    return tuple(out)


def build_scenarios(plan: _Plan, *, ideal: bool, rng: np.random.Generator | None = None,
                    seed: int = 0) -> dict[str, Scenario]:
    """The three scenarios (``PCC``, ``CCC``, ``filter``) of one repetition.

    ``ideal``: the nominal CV profile, exact sensors, no grade error, the controller every
    step. Otherwise ``rng`` draws the variations of :class:`Perturbation`, and ``seed``
    seeds the simulator's sensor noise and packet loss.
    """
    spec, cfg = plan.spec, plan.config
    pert = spec.perturbation
    if ideal:
        cv = plan.cv_nominal
        grade_error, dt_c = 0.0, None
        radar = RadarSpec(enabled=spec.radar, range=spec.radar_range)
        v2x = V2XSpec(enabled=True, period=0.0)
    else:
        if rng is None:
            raise ConfigError("build_scenarios: a noisy repetition needs rng")
        cv = _cv_for(spec, cfg, plan.route, plan.h0, perturbed_design(spec.cv, rng, pert))
        grade_error = pert.grade_error_std * float(np.clip(rng.standard_normal(), -3, 3))
        dt_c = pert.dt_c
        radar = RadarSpec(enabled=spec.radar, range=spec.radar_range, noise_h=pert.radar_noise_h,
                          noise_v=pert.radar_noise_v)
        v2x = V2XSpec(enabled=True, period=pert.v2x_period, latency=pert.v2x_latency,
                      loss=pert.v2x_loss, noise_h=pert.v2x_noise_h, noise_v=pert.v2x_noise_v)
    impl = ImplementationSpec(dt_c=dt_c, model=TruckModel.FULL, grade_s=tuple(plan.route.s.tolist()),
                              grade_phi=tuple(plan.phi.tolist()), grade_error=grade_error)
    v_pcc = NominalSpec(kind=NominalKind.PCC, s=tuple(plan.pcc.s.tolist()), v=tuple(plan.pcc.v.tolist()))
    # ACC/CCC without PCC: the nominal slot holds the no-target cruise law alpha_cc (v_max - v)
    # (what ACC/CCC command without a target), so only ACC and CCC act while they see one
    cruise = NominalSpec(kind=NominalKind.PCC, s=(0.0,), v=(float(cfg.ccc.v_max),))
    cuts = _cut_ins(plan, cv)
    common = dict(duration=plan.duration, dt=spec.dt, implementation=impl, seed=int(seed))
    follow = dict(initial=InitialState(h=plan.h0, v=spec.v0, v1=spec.v0), lead=cv.lead,
                  cut_ins=cuts, radar=radar, v2x=v2x)
    return {
        "PCC": Scenario(name=f"{spec.name}-PCC", initial=InitialState(h=_FAR, v=spec.v0, v1=spec.v0),
                        lead=LeadProfile(v1_max=cv.lead.v1_max), radar=RadarSpec(enabled=False),
                        v2x=V2XSpec(enabled=False, period=0.0), nominal=v_pcc, **common),
        "CCC": Scenario(name=f"{spec.name}-CCC", nominal=cruise, **follow, **common),
        "filter": Scenario(name=f"{spec.name}-filter", nominal=v_pcc, **follow, **common),
    }


# ---------------------------------------------------------------------------------------
# running and summarising
# ---------------------------------------------------------------------------------------
@dataclass(frozen=True, kw_only=True)
class RunMetrics:
    """One simulated run, evaluated up to the moment the truck crosses the route's end ``s_f``.

    Attributes
    ----------
    controller : str
        ``PCC``, ``CCC`` or ``filter``.
    repetition : int
        0, 1, ... for the noisy repetitions; -1 for the ideal one.
    seed : int
        Simulator seed (sensor noise, packet loss).
    finished : bool
        The truck reached ``s_f`` within the simulated time.
    energy : float
        ``w(s_f)`` [J/kg] (``eq:energy``); at the end of the run if not finished.
    finish_time : float
        Time [s] at ``s_f`` (nan if not finished).
    min_h, min_b : float or None
        Smallest headway to the closest vehicle and ``b = h - rho(v, v1)`` [m]; None in the
        PCC run (no preceding vehicle).
    active_share : dict
        Share of samples each controller was active (ACC, CCC, PCC).
    """

    controller: str
    repetition: int
    seed: int
    finished: bool
    energy: float
    finish_time: float
    min_h: float | None
    min_b: float | None
    active_share: dict[str, float]

    def to_json(self) -> dict[str, Any]:
        return {"controller": self.controller, "repetition": self.repetition, "seed": self.seed,
                "finished": self.finished, "energy": _fin(self.energy),
                "finish_time": _fin(self.finish_time), "min_h": _fin(self.min_h),
                "min_b": _fin(self.min_b), "active_share": dict(self.active_share)}


def _fin(x: float | None) -> float | None:
    return None if x is None or not math.isfinite(float(x)) else float(x)


def _metrics(row: dict[str, np.ndarray], s_f: float, controller: str, repetition: int,
             seed: int) -> tuple[RunMetrics, int]:
    s, t, w = row["s"], row["t"], row["w"]
    k = int(np.searchsorted(s, s_f, side="left"))  # s is non-decreasing
    finished = k < s.size
    if finished and k > 0 and s[k] > s[k - 1]:
        lam = (s_f - s[k - 1]) / (s[k] - s[k - 1])
        t_f = float(t[k - 1] + lam * (t[k] - t[k - 1]))
        w_f = float(w[k - 1] + lam * (w[k] - w[k - 1]))
    elif finished:
        t_f, w_f = float(t[k]), float(w[k])
    else:
        k = s.size - 1
        t_f, w_f = math.nan, float(w[-1])
    upto = slice(0, k + 1)
    if controller == "PCC":
        min_h = min_b = None
    else:
        min_h, min_b = float(np.min(row["h"][upto])), float(np.min(row["b"][upto]))
    act = row["active"][upto]
    share = {name: float(np.mean(act == code)) for code, name in enumerate(("ACC", "CCC", "PCC"))}
    return RunMetrics(controller=controller, repetition=repetition, seed=seed, finished=finished,
                      energy=w_f, finish_time=t_f, min_h=min_h, min_b=min_b,
                      active_share=share), k


def _stat(xs: Sequence[float | None]) -> dict[str, float | None] | None:
    vals = [float(x) for x in xs if x is not None and math.isfinite(float(x))]
    if not vals:
        return None
    a = np.asarray(vals)
    return {"mean": float(a.mean()), "std": float(a.std(ddof=1)) if a.size > 1 else 0.0,
            "n": int(a.size)}


#: Tolerance [m] on ``b >= 0`` in the ideal filter run (floating point and the first-order
#: closed-loop time step).
B_TOL = 1e-3


@dataclass(frozen=True, eq=False)
class ExperimentResult:
    """Outcome of :func:`run_experiment`.

    Attributes
    ----------
    spec : ExperimentSpec
    config : verify.config.Config
    runs : int
        Noisy repetitions per controller.
    seed : int
        Base seed.
    t_max : float
        PCC travel-time budget [s].
    t_ccc_estimate : float
        Expected finish time of the CCC run behind the nominal CV [s].
    t_max_rule : str
        Where ``t_max`` comes from, in words.
    pcc_energy, pcc_travel_time : float
        Optimal energy [J/kg] and travel time [s] of the PCC profile (eq:PCCoptimization).
    metrics : tuple of RunMetrics
        Every run (noisy repetitions, then the ideal ones).
    rows : tuple of dict
        The table: one row per controller (mean +- std over the noisy repetitions, the
        ideal run, the paper's values).
    ordering_ok : bool
        Mean energies of PCC and filter below CCC's, and the ideal filter run's
        ``min b >= -B_TOL``.
    min_b_filter : float
        Smallest ``b`` [m] of the ideal filter run.
    seconds : float
        Wall time [s].
    traces : dict
        The ideal runs' traces up to the finish (``controller -> {field: array}``).
    energy_curves : dict
        ``controller -> list of (s, w)`` arrays of the noisy repetitions.
    pcc_profile : tuple of numpy.ndarray
        ``(s, v_PCC, w*)``: the optimal profile and its cumulative energy.
    route : controllers.route.Route
    cv_events : tuple of SpeedEvent
    """

    spec: ExperimentSpec
    config: Any
    runs: int
    seed: int
    t_max: float
    t_ccc_estimate: float
    pcc_energy: float
    pcc_travel_time: float
    metrics: tuple[RunMetrics, ...]
    rows: tuple[dict[str, Any], ...]
    ordering_ok: bool
    min_b_filter: float
    seconds: float
    traces: dict[str, dict[str, np.ndarray]]
    energy_curves: dict[str, list[tuple[np.ndarray, np.ndarray]]]
    pcc_profile: tuple[np.ndarray, np.ndarray, np.ndarray]
    route: Any
    cv_events: tuple[SpeedEvent, ...] = ()
    t_max_rule: str = ""


def run_experiment(spec: ExperimentSpec | str, config=None, *, runs: int = 8, seed: int = 0,
                   dt: float | None = None,
                   progress: Callable[[str], None] | None = None) -> ExperimentResult:
    """Simulate one experiment: PCC alone, CCC and the safety filter, ``runs`` noisy
    repetitions each plus one ideal repetition, in one batch.

    Parameters
    ----------
    spec : ExperimentSpec or str
        The experiment (or its name).
    config : verify.config.Config, optional
        Parameters; default the experiment's preset.
    runs : int
        Noisy repetitions per controller, ``>= 1``.
    seed : int
        Base seed, ``>= 0``: repetition ``i`` draws its variations from
        ``numpy.random.default_rng([seed, i])`` and seeds the sensor noise with
        ``seed * 1000 + i``.
    dt : float, optional
        Simulation step [s] (default ``spec.dt``); a divisor of 0.1 s.
    progress : callable, optional
        ``progress(phase)`` when a phase starts (the PCC profile, the simulation batch, the
        metrics), for a progress display; the result does not depend on it.

    Raises
    ------
    ConfigError
        Bad arguments, a configuration without ``[pcc]``, an infeasible PCC budget.
    """
    start = time.perf_counter()
    if isinstance(spec, str):
        spec = get_experiment(spec)
    if isinstance(runs, bool) or not isinstance(runs, int) or runs < 1:
        raise ConfigError(f"runs = {runs!r}: must be an integer >= 1 (noisy repetitions per controller)")
    if isinstance(seed, bool) or not isinstance(seed, int) or not (0 <= seed < 2**40):
        raise ConfigError(f"seed = {seed!r}: must be an integer in [0, 2**40)")
    if dt is not None:
        dt = _check(dt, "dt", "simulation step, s", lo=0, strict=True)
        ratio = _RECORD_PERIOD / dt
        if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
            raise ConfigError(f"dt = {dt:g}: must divide {_RECORD_PERIOD:g} s (e.g. 0.1, 0.05, 0.02)")
        spec = replace(spec, dt=dt)
    if config is None:
        from controllers.presets import preset_path

        from .config import load_config

        config = load_config(preset_path(spec.preset))
    if progress is not None:
        progress("PCC profile (eq:PCCoptimization)")
    plan = _plan(spec, config)

    batch: list[Scenario] = []
    keys: list[tuple[str, int, int]] = []
    for i in range(runs):
        rng = np.random.default_rng([seed, i])
        sc_seed = seed * 1000 + i
        for ctrl, sc in build_scenarios(plan, ideal=False, rng=rng, seed=sc_seed).items():
            batch.append(sc)
            keys.append((ctrl, i, sc_seed))
    for ctrl, sc in build_scenarios(plan, ideal=True).items():
        batch.append(sc)
        keys.append((ctrl, -1, 0))
    every = max(1, int(round(_RECORD_PERIOD / spec.dt)))
    if progress is not None:
        progress(f"simulating {len(batch)} runs ({runs} noisy + 1 ideal per controller)")
    res: SimulationResult = simulate(config, batch, record=True, record_every=every)

    s_f = float(plan.route.s[-1])
    metrics: list[RunMetrics] = []
    traces: dict[str, dict[str, np.ndarray]] = {}
    curves: dict[str, list[tuple[np.ndarray, np.ndarray]]] = {c: [] for c in CONTROLLERS}
    for j, (ctrl, rep, sc_seed) in enumerate(keys):
        row = res.trace.row(j)
        m, k = _metrics(row, s_f, ctrl, rep, sc_seed)
        metrics.append(m)
        cut = slice(0, k + 1)
        if rep < 0:
            traces[ctrl] = {key: val[cut].copy() for key, val in row.items()}
        else:
            step = max(1, (k + 1) // 1500)
            curves[ctrl].append((row["s"][cut][::step].copy(), row["w"][cut][::step].copy()))
    del res

    if progress is not None:
        progress("metrics")
    rows = _rows(spec, metrics)
    by = {(m.controller, m.repetition): m for m in metrics}
    ideal_filter = by[("filter", -1)]
    min_b_filter = float(ideal_filter.min_b) if ideal_filter.min_b is not None else math.inf
    mean = {r["controller"]: r["energy"]["mean"] for r in rows}
    all_finished = all(m.finished for m in metrics)
    ordering_ok = bool(all_finished and mean["PCC"] < mean["CCC"] and mean["filter"] < mean["CCC"]
                       and min_b_filter >= -B_TOL)
    sol = plan.pcc
    w_star = np.concatenate(([0.0], np.cumsum(np.diff(sol.s) * sol.u_dr)))
    return ExperimentResult(
        spec=spec, config=config, runs=runs, seed=seed, t_max=plan.t_max,
        t_ccc_estimate=plan.t_ccc_estimate, pcc_energy=float(sol.energy),
        pcc_travel_time=float(sol.travel_time), metrics=tuple(metrics), rows=tuple(rows),
        ordering_ok=ordering_ok, min_b_filter=min_b_filter,
        seconds=time.perf_counter() - start, traces=traces, energy_curves=curves,
        pcc_profile=(np.asarray(sol.s), np.asarray(sol.v), w_star), route=plan.route,
        cv_events=spec.cv.events, t_max_rule=plan.t_max_rule)


def _rows(spec: ExperimentSpec, metrics: Sequence[RunMetrics]) -> list[dict[str, Any]]:
    by = {(m.controller, m.repetition): m for m in metrics}
    reps = sorted({m.repetition for m in metrics if m.repetition >= 0})
    paper = PAPER_VALUES.get(spec.name, {})
    rows = []
    for ctrl in CONTROLLERS:
        noisy = [by[(ctrl, r)] for r in reps]
        savings = [100.0 * (1.0 - by[(ctrl, r)].energy / by[("CCC", r)].energy) for r in reps]
        ideal = by[(ctrl, -1)]
        ccc_ideal = by[("CCC", -1)]
        pv = paper.get(ctrl, {})
        rows.append({
            "controller": ctrl,
            "label": spec.controller_names.get(ctrl, ctrl),
            "runs": len(noisy),
            "energy": _stat([m.energy for m in noisy]),
            "saving": None if ctrl == "CCC" else _stat(savings),
            "finish_time": _stat([m.finish_time for m in noisy]),
            "min_h": _stat([m.min_h for m in noisy]),
            "min_b": _stat([m.min_b for m in noisy]),
            "active_share": {k: float(np.mean([m.active_share[k] for m in noisy]))
                             for k in ("ACC", "CCC", "PCC")},
            "ideal": {
                "energy": _fin(ideal.energy),
                "saving": None if ctrl == "CCC" else _fin(100.0 * (1.0 - ideal.energy / ccc_ideal.energy)),
                "finish_time": _fin(ideal.finish_time),
                "min_h": _fin(ideal.min_h),
                "min_b": _fin(ideal.min_b),
            },
            "paper": {k: (list(v) if isinstance(v, tuple) else v) for k, v in pv.items()},
        })
    return rows


# ---------------------------------------------------------------------------------------
# the result document and figures
# ---------------------------------------------------------------------------------------
def _pm(stat: dict | None, digits: int) -> str:
    if stat is None:
        return "-"
    return f"{stat['mean']:.{digits}f} ± {stat['std']:.{digits}f}"


def _paper_text(value: Any, digits: int = 0) -> str:
    if value is None:
        return "-"
    if isinstance(value, (list, tuple)):
        return f"{value[0]:.{digits}f} ± {value[1]:.{digits}f}"
    return f"{value:.{digits}f}"


def table_rows(rows: Sequence[Mapping[str, Any]]) -> list[dict[str, str]]:
    """The table as text cells (ours mean ± std beside the paper's values)."""
    out = []
    for r in rows:
        p = r.get("paper") or {}
        out.append({
            "controller": str(r["label"]),
            "energy w [J/kg]": _pm(r["energy"], 0),
            "saving vs CCC [%]": _pm(r["saving"], 1),
            "finish time [s]": _pm(r["finish_time"], 1),
            "min h [m]": _pm(r["min_h"], 2),
            "min b [m]": _pm(r["min_b"], 2),
            "paper w [J/kg]": _paper_text(p.get("energy")),
            # the track's savings are whole percent (23 ± 4), the highway's have one decimal
            "paper saving [%]": _paper_text(p.get("saving"), 0 if isinstance(p.get("saving"), list) else 1),
            "paper finish [s]": _paper_text(p.get("finish_time")),
        })
    return out


def experiment_document(result: ExperimentResult, *, figures: Sequence[str] = (),
                        command: str | None = None) -> dict[str, Any]:
    """The ``experiment.json`` document (``"kind": "experiment"``) of a result."""
    import datetime as _dt

    from .certificate import canonical_digest, tool_versions

    spec, cfg = result.spec, result.config
    names = spec.controller_names
    rows = list(result.rows)
    mean = {r["controller"]: r for r in rows}
    sv = {c: (mean[c]["saving"] or {}).get("mean") for c in ("PCC", "filter")}
    summary = (
        f"{spec.name}: {result.runs} noisy repetition(s) per controller on the synthetic "
        f"{result.route.name!r} route ({result.route.length / 1000:.1f} km), full truck model. "
        f"Saving vs {names['CCC']}: PCC {sv['PCC']:.1f} %, safety filter {sv['filter']:.1f} %; "
        f"ideal filter run min b = {result.min_b_filter:.3g} m. Ordering as in the paper "
        f"(PCC and filter below {names['CCC']}, b >= 0): {'yes' if result.ordering_ok else 'NO'}.")
    doc: dict[str, Any] = {
        "kind": "experiment",
        "schema_version": "1",
        "name": spec.name,
        "title": spec.title,
        "summary": summary,
        "created_utc": _dt.datetime.now(_dt.timezone.utc).replace(microsecond=0).isoformat(),
        "tool": tool_versions(),
        "config": {"name": cfg.name, "path": str(cfg.path) if cfg.path else None,
                   "sha256": cfg.sha256, "text": cfg.source_text},
        "route": {"name": result.route.name, "length": result.route.length,
                  "points": result.route.n_points, "synthetic": True},
        "settings": {"runs": result.runs, "seed": result.seed, "dt": spec.dt,
                     "t_max": result.t_max, "t_max_rule": result.t_max_rule,
                     "t_ccc_estimate": result.t_ccc_estimate,
                     "pcc_energy": result.pcc_energy, "pcc_travel_time": result.pcc_travel_time,
                     "v0": spec.v0, "vf": spec.vf, "radar": spec.radar,
                     "radar_range": _fin(spec.radar_range), "b_tol": B_TOL},
        "ordering_ok": result.ordering_ok,
        "min_b_filter": _fin(result.min_b_filter),
        "seconds": result.seconds,
        "table": table_rows(rows),
        "rows": rows,
        "paper": {c: {k: (list(v) if isinstance(v, tuple) else v) for k, v in d.items()}
                  for c, d in PAPER_VALUES.get(spec.name, {}).items()},
        "runs": [m.to_json() for m in result.metrics],
        "figures": [str(f) for f in figures],
        "differences": list(spec.findings),
    }
    if command:
        doc["command"] = command
    doc["digest"] = canonical_digest(doc)  # `cbfcert report` refuses an edited file
    return doc


_COLORS = {"ACC": "tab:purple", "CCC": "tab:red", "PCC": "tab:green"}


#: Legends beside the axes (never over the data).
_SIDE = {"loc": "upper left", "bbox_to_anchor": (1.01, 1.0), "frameon": False, "borderaxespad": 0.0}


def _figure(rows: int, aspect: float):
    """A figure at print size: the report's text width (:data:`reports.TEXT_WIDTH_IN`), so
    the tick labels (:data:`reports.TICK_PT`) have their printed size."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    from reports import print_figure

    fig, axs = print_figure(1.0, aspect, rows=rows, sharex=True)
    FigureCanvasAgg(fig)
    for a in axs:
        a.grid(True, lw=0.3, alpha=0.6)
    return fig, axs


def _save(fig, path: Path) -> Path:
    from controllers.files import atomic_output

    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_output(path) as tmp:  # an interrupted run leaves no half-written figure
        fig.savefig(tmp, dpi=200, format="png", metadata={"Software": None})
    with atomic_output(path.with_suffix(".svg")) as tmp:
        fig.savefig(tmp, format="svg", metadata={"Date": None, "Creator": None})
    return path


def _input_axis(cfg, tr: Mapping[str, np.ndarray]) -> tuple[float, float]:
    """The u axis: the input limits and the real values of ``u`` and ``u_PCC``, padded."""
    lo = -float(cfg.limits.u_low) if cfg.limits.u_low is not None else -5.0
    hi = float(cfg.limits.u_up) if cfg.limits.u_up is not None else 3.0
    for key in ("u", "u_pcc"):
        x = np.asarray(tr[key])[np.isfinite(tr[key])]
        if x.size:
            lo, hi = min(lo, float(x.min())), max(hi, float(x.max()))
    pad = 0.06 * (hi - lo)
    return lo - pad, hi + pad


def plot_traces(result: ExperimentResult, path: str | Path) -> Path:
    """``fig:NPG_INT`` / ``fig:Kentucky_INT`` for the ideal safety-filter run (PNG + SVG).

    Panels over the truck's position ``s``: (a) headway ``h`` (radar ``h^r`` and V2X
    ``h^c``), the critical distance ``rho(v, v1)`` and the range policy's target
    ``V^{-1}(v)``; (b) ``b = h - rho``; (c) speeds: truck ``v``, CV ``v1^c``, closest
    vehicle ``v1``, ``v_PCC(s)``; (d) controller outputs ``u_PCC``, ``u_CCC``, ``u_ACC``
    and the filtered ``u``, with the active controller shaded.
    """
    from reports import print_style

    with print_style():
        return _plot_traces(result, Path(path))


def _plot_traces(result: ExperimentResult, path: Path) -> Path:
    tr = result.traces["filter"]
    cfg = result.config
    s = tr["s"]
    fig, ax = _figure(4, 1.12)
    name = result.spec.controller_names.get("filter", "safety filter")
    ax[0].plot(s, tr["h"], color="tab:blue", lw=1.2, label="h (closest\nvehicle)")
    if np.any(np.isfinite(tr["h_r"])) and result.spec.radar:
        ax[0].plot(s, tr["h_r"], color="tab:purple", lw=0.8, alpha=0.8, label="h^r (radar)")
    ax[0].plot(s, tr["h_c"], color="tab:cyan", lw=0.8, alpha=0.8, label="h^c (V2X, CV)")
    ax[0].plot(s, tr["rho"], color="tab:red", ls="--", lw=1, label="rho(v, v1)\n(critical distance)")
    ax[0].plot(s, equilibrium_headway(cfg, tr["v"]), color="tab:orange", ls=":", lw=1.2,
               label="V^-1(v)\n(target headway)")
    top = float(np.nanpercentile(tr["h"], 98)) * 1.3 + 10
    ax[0].set_ylim(0, top)
    ax[0].set_ylabel("headway [m]")
    ax[0].legend(**_SIDE)
    fig.suptitle(f"{result.spec.name}: {name} (ideal run), full truck model, synthetic route")

    ax[1].plot(s, tr["b"], color="k", lw=1, label="b = h - rho")
    ax[1].axhline(0.0, color="tab:red", lw=0.8)
    kmin = int(np.argmin(tr["b"]))
    ax[1].plot([s[kmin]], [tr["b"][kmin]], "rv", label=f"min b = {tr['b'][kmin]:.3g} m")
    ax[1].set_ylim(min(-1.0, float(tr["b"][kmin]) - 1), float(np.nanpercentile(tr["b"], 98)) * 1.3 + 5)
    ax[1].set_ylabel("b [m]")
    ax[1].legend(**_SIDE)

    ax[2].plot(s, tr["v"], color="tab:blue", lw=1.3, label="v (truck)")
    ax[2].plot(s, tr["v1_c"], color="tab:cyan", lw=1, label="v1^c (CV, V2X)")
    if result.spec.cut_ins:
        ax[2].plot(s, tr["v1"], color="tab:purple", lw=0.8, alpha=0.7, label="v1 (closest\nvehicle)")
    ax[2].plot(s, tr["v_pcc"], color="0.4", ls=":", lw=1.4, label="v_PCC(s)")
    ax[2].plot(result.route.s, result.route.v_max, color="k", ls="--", lw=0.8, label="v_max(s)")
    ax[2].set_ylabel("speed [m/s]")
    ax[2].legend(**_SIDE)

    lo, hi = _input_axis(cfg, tr)
    for code, (ctrl, color) in enumerate(_COLORS.items()):
        y = tr[f"u_{ctrl.lower()}"]
        if np.any(np.isfinite(y)) and not (ctrl == "ACC" and not result.spec.radar):
            fin = y[np.isfinite(y)]
            note = (f"\n(cut; min {float(fin.min()):.3g})" if np.any(fin < lo) else "") + \
                   (f"\n(cut; max {float(fin.max()):.3g})" if np.any(fin > hi) else "")
            ax[3].plot(s, np.clip(y, lo, hi), color=color, lw=0.9, label=f"u_{ctrl}{note}")
        act = tr["active"] == code
        if act.any():
            ax[3].fill_between(s, lo, hi, where=act, color=color, alpha=0.12, step="post",
                               lw=0, label=f"{ctrl} active")
    ax[3].plot(s, tr["u"], color="k", lw=1.1, label="u = sat(min(...))")
    ax[3].set_ylim(lo, hi)
    ax[3].set_ylabel("input u [m/s²]")
    ax[3].set_xlabel("truck position s [m]")
    ax[3].legend(**_SIDE)
    return _save(fig, path)


def plot_energy(result: ExperimentResult, path: str | Path) -> Path:
    """Energy curves ``w(s)`` of the three runs (``fig:NPG_PCC`` (d), PNG + SVG).

    Thick: the ideal runs; thin: the noisy repetitions; dotted grey: the optimal profile's
    own energy ``w*`` (``eq:PCCoptimization``). Top panel: the route's elevation.
    """
    from reports import print_style

    with print_style():
        return _plot_energy(result, Path(path))


def _plot_energy(result: ExperimentResult, path: Path) -> Path:
    fig, ax = _figure(2, 0.62)
    ax[0].plot(result.route.s, result.route.elevation, color="tab:brown")
    ax[0].set_ylabel("elevation E [m]")
    fig.suptitle(f"{result.spec.name}: energy per unit effective mass w(s) (eq:energy)")
    colors = {"PCC": "tab:green", "CCC": "tab:red", "filter": "tab:blue"}
    for ctrl in CONTROLLERS:
        label = result.spec.controller_names.get(ctrl, ctrl)
        for s, w in result.energy_curves.get(ctrl, []):
            ax[1].plot(s, w, color=colors[ctrl], lw=0.6, alpha=0.35)
        tr = result.traces[ctrl]
        ax[1].plot(tr["s"], tr["w"], color=colors[ctrl], lw=1.8,
                   ls="--" if ctrl == "filter" else "-", label=f"{label}\n(ideal run)")
    s, _, w_star = result.pcc_profile
    ax[1].plot(s, w_star, color="0.4", ls=":", lw=1.6, label="optimal\nprofile w*")
    ax[1].plot([], [], color="0.5", lw=0.6, label="noisy runs\n(thin)")
    ax[1].set_xlabel("truck position s [m]")
    ax[1].set_ylabel("energy w [J/kg]")
    # a figure legend beside both panels keeps their s axes aligned
    fig.legend(*ax[1].get_legend_handles_labels(), loc="outside right center", frameon=False)
    return _save(fig, path)
