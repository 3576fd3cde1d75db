"""Hypothesis strategies for closed-loop scenarios, shared by the property tests and ``cbfcert stress``.

Everything is drawn inside a configuration's verification domain ``D`` (docs/verification.md#the-domain-d)
so that a run that violates ``b >= 0`` inside ``D`` contradicts the CBF claim:

* :func:`lead_profiles` -- the CV's acceleration within ``[a1_min, a1_max]`` and speed held
  in ``[v1_min, v1_max]``: random piecewise-constant segments, hard braking to a standstill
  (optionally driving off again), and stop-and-go waves like the track experiment's CV
  profile (repeated slow-downs and stops, ``fig:NPG_ACC``);
* :func:`initial_states` -- ``(h, v, v1)`` in ``C ∩ D``: ``h = rho(v, v1) + b0``, ``b0 >= 0``
  (often exactly 0, on the boundary of the safe set);
* :func:`cut_ins` -- nCVs appearing between truck and CV (time, gap or margin, speed,
  acceleration, optional cut-out);
* :func:`radar_specs`, :func:`v2x_specs`, :func:`implementations` -- sensor and
  implementation imperfections (range, noise, packet loss, latency, sample period, lag,
  full truck model with a wrong grade estimate);
* :func:`measurement_specs` -- bounded measurement errors (the robust certificate's error
  box): uniform in the box, the worst corner per sample, or a drawn sequence of corners;
* :func:`nominal_controllers` -- PCC on random speed profiles and adversarial stand-ins for
  a misbehaving nominal controller (always full throttle, constant or random commands);
* :func:`scenarios` / :func:`scenario_batches` -- whole :class:`~verify.scenario.Scenario`
  objects.

Values are drawn so that Hypothesis shrinks them towards plain numbers (segment ends on the
step grid, round speeds), which keeps a shrunk counterexample readable.
"""

from __future__ import annotations

import math

import numpy as np
from hypothesis import assume, strategies as st

from .scenario import (
    CheckSpec,
    CornerSegment,
    CutIn,
    ErrorMode,
    ImplementationSpec,
    InitialState,
    LeadProfile,
    LeadSegment,
    MeasurementSpec,
    NominalKind,
    NominalSpec,
    RadarSpec,
    Scenario,
    ScheduleSegment,
    TruckModel,
    V2XSpec,
)

__all__ = [
    "default_tol",
    "domain_floats",
    "accelerations",
    "lead_segments",
    "lead_profiles",
    "piecewise_lead",
    "hard_braking_lead",
    "stop_and_go_lead",
    "initial_states",
    "cut_ins",
    "radar_specs",
    "v2x_specs",
    "ideal_radar",
    "ideal_v2x",
    "implementations",
    "ideal_implementation",
    "measurement_specs",
    "nominal_controllers",
    "full_throttle",
    "scenarios",
    "scenario_batches",
]


def _floats(lo: float, hi: float, **kwargs) -> st.SearchStrategy[float]:
    """Finite floats in ``[lo, hi]`` without subnormals (they only exercise round-off)."""
    return st.floats(lo, hi, allow_nan=False, allow_infinity=False, allow_subnormal=False, **kwargs)


def default_tol(dt: float) -> float:
    """Violation tolerance [m] on ``b`` for a run with step ``dt`` [s].

    The closed loop is integrated to first order (module doc of :mod:`verify.simulator`): a
    sampled controller that satisfies the CBF condition exactly on the boundary can dip
    below ``b = 0`` by ``O(dt)`` per unit of ``b``'s curvature. ``0.02 + 2 dt`` metres stays
    above that dip for the certified example configurations (measured in
    ``tests/property/test_closed_loop_properties.py``) and far below any real violation.
    """
    return round(0.02 + 2.0 * dt, 9)


def domain_floats(config) -> dict[str, float]:
    """The domain's bounds as floats: ``v_lo, v_hi, v1_lo, v1_hi, a1_lo, a1_hi, closing``."""
    d = config.domain
    return {
        "v_lo": float(d.v[0]), "v_hi": float(d.v[1]),
        "v1_lo": float(d.v1[0]), "v1_hi": float(d.v1[1]),
        "a1_lo": float(d.a1[0]), "a1_hi": float(d.a1[1]),
        "closing": math.inf if d.closing_max is None else float(d.closing_max),
    }


def _grid(dt: float, lo: float, hi: float) -> st.SearchStrategy[float]:
    """Durations [s] on the step grid, ``k dt`` in ``[lo, hi]`` (shrinks to short ones)."""
    k_lo = max(1, math.ceil(lo / dt - 1e-9))
    k_hi = max(k_lo, math.floor(hi / dt + 1e-9))
    return st.integers(k_lo, k_hi).map(lambda k: round(k * dt, 12))


def accelerations(lo: float, hi: float) -> st.SearchStrategy[float]:
    """Accelerations [m/s^2] in ``[lo, hi]``, the extremes and 0 drawn often."""
    specials = sorted({x for x in (lo, hi, 0.0) if lo <= x <= hi})
    return st.one_of(st.sampled_from(specials), _floats(lo, hi))


def lead_segments(config, *, dt: float, duration: float, max_segments: int = 6):
    """Lists of :class:`LeadSegment` with ``a1`` in the domain's range."""
    f = domain_floats(config)
    seg = st.builds(
        lambda d, a: LeadSegment(duration=d, a1=a),
        _grid(dt, 0.2, max(0.2, duration / 2)),
        accelerations(f["a1_lo"], f["a1_hi"]),
    )
    return st.lists(seg, min_size=1, max_size=max_segments).map(tuple)


def _profile(config, segments) -> LeadProfile:
    f = domain_floats(config)
    return LeadProfile(segments=tuple(segments), v1_min=f["v1_lo"], v1_max=f["v1_hi"])


def piecewise_lead(config, *, dt: float, duration: float) -> st.SearchStrategy[LeadProfile]:
    """Random piecewise-constant acceleration."""
    return lead_segments(config, dt=dt, duration=duration).map(lambda segs: _profile(config, segs))


@st.composite
def hard_braking_lead(draw, config, *, dt: float, duration: float) -> LeadProfile:
    """Cruise, then brake (hardest by default) to a standstill, optionally drive off again."""
    f = domain_floats(config)
    a_lo, a_hi = f["a1_lo"], f["a1_hi"]
    segs = []
    t0 = draw(_grid(dt, 0, duration / 2)) if duration / 2 >= dt else 0.0
    if t0 > 0:
        segs.append(LeadSegment(duration=t0, a1=0.0))
    brake = draw(st.one_of(st.just(a_lo), _floats(a_lo, a_lo / 2))) if a_lo < 0 else 0.0
    t_brake = draw(_grid(dt, 0.5, duration))
    segs.append(LeadSegment(duration=t_brake, a1=brake))
    if a_hi > 0 and draw(st.booleans()):
        segs.append(LeadSegment(duration=draw(_grid(dt, 0.5, duration)),
                                a1=draw(st.one_of(st.just(a_hi), _floats(0, a_hi)))))
    return _profile(config, segs)


@st.composite
def stop_and_go_lead(draw, config, *, dt: float, duration: float) -> LeadProfile:
    """Slow-downs and stops followed by accelerations, like the track experiment's CV."""
    f = domain_floats(config)
    a_lo, a_hi = f["a1_lo"], f["a1_hi"]
    segs = []
    for _ in range(draw(st.integers(1, 3))):
        if a_lo < 0:
            segs.append(LeadSegment(duration=draw(_grid(dt, 0.5, 10)),
                                    a1=draw(_floats(a_lo, a_lo / 4))))
        if draw(st.booleans()):
            segs.append(LeadSegment(duration=draw(_grid(dt, 0.2, 5)), a1=0.0))
        if a_hi > 0:
            segs.append(LeadSegment(duration=draw(_grid(dt, 0.5, 10)),
                                    a1=draw(_floats(a_hi / 4, a_hi))))
        if draw(st.booleans()):
            segs.append(LeadSegment(duration=draw(_grid(dt, 0.2, 5)), a1=0.0))
    return _profile(config, segs or [LeadSegment(duration=dt, a1=0.0)])


def lead_profiles(config, *, dt: float = 0.02, duration: float = 20.0) -> st.SearchStrategy[LeadProfile]:
    """Any of :func:`piecewise_lead`, :func:`hard_braking_lead`, :func:`stop_and_go_lead`."""
    return st.one_of(
        piecewise_lead(config, dt=dt, duration=duration),
        hard_braking_lead(config, dt=dt, duration=duration),
        stop_and_go_lead(config, dt=dt, duration=duration),
    )


@st.composite
def initial_states(draw, config, *, b_max: float = 30.0) -> InitialState:
    """A state in ``C ∩ D``: speeds in the ranges (closing bound respected), ``h = rho + b0``."""
    f = domain_floats(config)
    # the ends of the range, and slow leads just above the lowest speed: near standstill the
    # margin of the CBF condition is smallest (touching_zero's is 0 there)
    slow = [min(f["v1_lo"] + d, f["v1_hi"]) for d in (0.5, 1.0, 2.0)]
    v1 = draw(st.one_of(st.sampled_from(sorted({f["v1_lo"], f["v1_hi"], *slow})), _floats(f["v1_lo"], f["v1_hi"])))
    lo = max(f["v_lo"], v1 - f["closing"])
    hi = min(f["v_hi"], v1 + f["closing"])
    assume(lo <= hi)  # no admissible truck speed for this lead speed (a narrow domain)
    v = draw(st.one_of(st.sampled_from(sorted({lo, hi, min(max(v1, lo), hi)})), _floats(lo, hi)))
    b0 = draw(st.one_of(st.just(0.0), _floats(0.0, b_max)))
    rho = float(config.rho(np.array([v]), np.array([v1]))[0])
    return InitialState(h=max(rho, 0.0) + b0, v=v, v1=v1)


def cut_ins(config, *, dt: float, duration: float, max_size: int = 2) -> st.SearchStrategy[tuple[CutIn, ...]]:
    """nCV cut-ins: appear at ``t`` with a gap (or a margin ``b`` over ``rho``) and a speed."""
    f = domain_floats(config)

    @st.composite
    def one(draw) -> CutIn:
        t = draw(_grid(dt, 0.0, duration)) if duration >= dt else 0.0
        v = draw(_floats(f["v1_lo"], f["v1_hi"]))
        a = draw(accelerations(f["a1_lo"], f["a1_hi"]))
        t_out = None
        if draw(st.booleans()):
            t_out = round(t + draw(_grid(dt, 0.5, 20.0)), 12)
        if draw(st.booleans()):
            return CutIn(t=t, margin=draw(st.one_of(st.just(0.0), _floats(0.0, 20.0))), v=v, a=a, t_out=t_out)
        return CutIn(t=t, gap=draw(_floats(0.5, 80.0)), v=v, a=a, t_out=t_out)

    return st.lists(one(), max_size=max_size).map(tuple)


def ideal_radar() -> st.SearchStrategy[RadarSpec]:
    """Exact, unlimited radar."""
    return st.just(RadarSpec())


def ideal_v2x() -> st.SearchStrategy[V2XSpec]:
    """Exact V2X, a packet every step, no loss or latency."""
    return st.just(V2XSpec(period=0.0))


def radar_specs(*, max_noise_h: float = 1.0, max_noise_v: float = 0.5) -> st.SearchStrategy[RadarSpec]:
    """Imperfect radars: range limit, headway and speed noise."""
    return st.builds(
        RadarSpec,
        range=st.one_of(st.just(math.inf), _floats(30.0, 300.0)),
        noise_h=st.one_of(st.just(0.0), _floats(0.0, max_noise_h)),
        noise_v=st.one_of(st.just(0.0), _floats(0.0, max_noise_v)),
    )


@st.composite
def v2x_specs(draw, *, dt: float, max_latency: float = 0.5) -> V2XSpec:
    """Imperfect V2X: 10 Hz (or slower) packets, loss, latency, GPS noise (times on the step grid)."""
    period = draw(st.sampled_from([0.1, 0.2]))
    period = max(dt, round(round(period / dt) * dt, 12))
    latency = draw(_grid(dt, 0.0, max_latency)) if draw(st.booleans()) else 0.0
    return V2XSpec(
        period=period,
        loss=draw(st.one_of(st.just(0.0), _floats(0.0, 0.5))),
        latency=latency,
        noise_h=draw(st.one_of(st.just(0.0), _floats(0.0, 2.0))),
        noise_v=draw(st.one_of(st.just(0.0), _floats(0.0, 0.5))),
        extrapolate=draw(st.booleans()),
    )


def ideal_implementation() -> st.SearchStrategy[ImplementationSpec]:
    """Controller every step, no lag, reduced model."""
    return st.just(ImplementationSpec())


@st.composite
def implementations(draw, *, dt: float) -> ImplementationSpec:
    """Sample period (zero-order hold), actuator lag, full model with grade and a wrong estimate."""
    k = draw(st.integers(1, 10))
    full = draw(st.booleans())
    grade_s: tuple[float, ...] = ()
    grade_phi: tuple[float, ...] = ()
    if full:
        n = draw(st.integers(1, 4))
        steps = draw(st.lists(_floats(20.0, 500.0), min_size=n, max_size=n))
        grade_s = tuple(float(x) for x in np.cumsum([0.0] + steps[:-1]))
        grade_phi = tuple(draw(st.lists(_floats(-0.06, 0.06), min_size=n, max_size=n)))
    return ImplementationSpec(
        dt_c=None if k == 1 else round(k * dt, 12),
        lag=draw(st.one_of(st.just(0.0), _floats(0.0, 0.6))),
        model=TruckModel.FULL if full else TruckModel.REDUCED,
        grade_s=grade_s,
        grade_phi=grade_phi,
        grade_error=draw(st.one_of(st.just(0.0), _floats(-0.03, 0.03))) if full else 0.0,
    )


def measurement_specs(*, e_h: float, e_v: float, e_v1: float, mode: ErrorMode, dt: float,
                      duration: float, max_corners: int = 8) -> st.SearchStrategy[MeasurementSpec]:
    """Bounded measurement errors ``|n_h| <= e_h``, ``|n_v| <= e_v``, ``|n_v1| <= e_v1``.

    ``uniform``: uniform in the box at every controller sample. ``worst``: the adversary --
    either the corner that maximises the applied command at every sample (greedy) or a
    drawn sequence of corners in time (Hypothesis searches over the switching times and
    signs; a corner held while the truck closes in can beat the greedy choice).
    """
    box = dict(e_h=e_h, e_v=e_v, e_v1=e_v1)
    if mode is ErrorMode.UNIFORM:
        return st.just(MeasurementSpec(mode=ErrorMode.UNIFORM, **box))
    if mode is ErrorMode.SEQUENCE:
        raise ValueError("measurement_specs: draw 'worst' (greedy corners or sequences), not 'sequence'")
    sign = st.sampled_from([1, -1])
    corner = st.builds(lambda d, a, b, c: CornerSegment(duration=d, h=a, v=b, v1=c),
                       _grid(dt, dt, max(dt, duration / 2)), sign, sign, sign)
    sequences = st.lists(corner, min_size=1, max_size=max_corners).map(
        lambda cs: MeasurementSpec(mode=ErrorMode.SEQUENCE, corners=tuple(cs), **box))
    return st.one_of(st.just(MeasurementSpec(mode=ErrorMode.WORST, **box)), sequences)


def full_throttle() -> st.SearchStrategy[NominalSpec]:
    """The nominal controller always asks for full throttle (a misbehaving PCC)."""
    return st.just(NominalSpec(kind=NominalKind.FULL_THROTTLE))


def nominal_controllers(config, *, dt: float = 0.02, duration: float = 20.0) -> st.SearchStrategy[NominalSpec]:
    """PCC on random speed profiles, and adversarial nominal controllers of every kind."""
    v_top = float(config.ccc.v_max) * 1.2 + 1.0
    u_lo = -(float(config.limits.u_low) + 1.0 if config.limits.u_low is not None else 10.0)
    u_hi = float(config.limits.u_up) + 1.0 if config.limits.u_up is not None else 10.0
    commands = st.one_of(st.sampled_from([u_lo, 0.0, u_hi]), _floats(u_lo, u_hi))
    pcc_const = st.builds(
        lambda v, a: NominalSpec(kind=NominalKind.PCC, s=(0.0,), v=(v,), alpha_cc=a),
        _floats(0.0, v_top),
        st.one_of(st.none(), _floats(0.0, 2.0)),
    )

    @st.composite
    def pcc_profile(draw) -> NominalSpec:
        n = draw(st.integers(2, 6))
        gaps = draw(st.lists(_floats(5.0, 400.0), min_size=n - 1, max_size=n - 1))
        s = tuple(float(x) for x in np.cumsum([0.0] + gaps))
        if any(b <= a for a, b in zip(s, s[1:])):  # float round-off on huge sums: keep it strict
            s = tuple(float(i) * 10.0 for i in range(n))
        v = tuple(draw(st.lists(_floats(0.0, v_top), min_size=n, max_size=n)))
        return NominalSpec(kind=NominalKind.PCC, s=s, v=v)

    schedule = st.lists(
        st.builds(lambda d, u: ScheduleSegment(duration=d, u=u), _grid(dt, 0.2, max(0.2, duration / 2)), commands),
        min_size=1, max_size=6,
    ).map(lambda segs: NominalSpec(kind=NominalKind.SCHEDULE, segments=tuple(segs)))
    return st.one_of(
        full_throttle(),
        commands.map(lambda u: NominalSpec(kind=NominalKind.CONSTANT, u=u)),
        schedule,
        pcc_const,
        pcc_profile(),
    )


@st.composite
def scenarios(
    draw,
    config,
    *,
    dt: float = 0.02,
    duration: float = 20.0,
    lead=None,
    initial=None,
    cuts=None,
    radar=None,
    v2x=None,
    implementation=None,
    nominal=None,
    measurement=None,
    tol: float | None = None,
) -> Scenario:
    """A whole scenario inside the configuration's domain.

    Parameters
    ----------
    config : verify.config.Config
    dt, duration : float
        Step and length [s] (fixed, so scenarios batch together).
    lead, initial, cuts, radar, v2x, implementation, nominal, measurement : SearchStrategy, optional
        Override a part; defaults: :func:`lead_profiles`, :func:`initial_states`,
        :func:`cut_ins`, ideal sensors and implementation, :func:`nominal_controllers`, no
        measurement error.
        Pass ``st.just(())`` as ``cuts`` for no cut-ins.
    tol : float, optional
        ``check.tol`` [m]; default :func:`default_tol`.
    """
    return Scenario(
        duration=duration,
        dt=dt,
        seed=draw(st.integers(0, 2**32 - 1)),
        initial=draw(initial if initial is not None else initial_states(config)),
        lead=draw(lead if lead is not None else lead_profiles(config, dt=dt, duration=duration)),
        cut_ins=draw(cuts if cuts is not None else cut_ins(config, dt=dt, duration=duration)),
        radar=draw(radar if radar is not None else ideal_radar()),
        v2x=draw(v2x if v2x is not None else ideal_v2x()),
        implementation=draw(implementation if implementation is not None else ideal_implementation()),
        nominal=draw(nominal if nominal is not None else nominal_controllers(config, dt=dt, duration=duration)),
        measurement=draw(measurement) if measurement is not None else MeasurementSpec(),
        check=CheckSpec(tol=default_tol(dt) if tol is None else tol),
    )


def scenario_batches(config, *, max_size: int = 8, **kwargs) -> st.SearchStrategy[list[Scenario]]:
    """Lists of 1..``max_size`` scenarios sharing ``dt`` (one Hypothesis example, one batch)."""
    return st.lists(scenarios(config, **kwargs), min_size=1, max_size=max_size)
