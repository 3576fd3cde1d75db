"""Closed-loop properties of the safety filter in simulation (verify/simulator.py, verify/stress.py).

1. A certified configuration stays safe: for ``examples/touching_zero.toml`` (an SMT solver
   proved the CBF condition) with an ideal implementation, ``b(t) >= -tol`` at every
   checked sample (the state started in ``C`` and stayed in ``D``) of every generated
   scenario, whatever the nominal controller does. How often scenarios leave ``D`` is
   counted and reported (``-s`` or the Hypothesis statistics show it).
2. A configuration that violates the condition is falsified: the falsifier finds a
   violating scenario for the highway preset with its braking critical distance, and the
   scenario replays exactly and survives a finer step.
3. The simulator against closed forms (piecewise-constant accelerations: exact) and against
   a fine-step reference (first order, as designed: inputs held over a step).

Each Hypothesis example simulates a small batch; sizes keep the ``ci`` profile (500
examples) within tens of seconds per property.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import event, given, note, settings
from hypothesis import strategies as st

from verify.config import load_config
from verify.scenario import (
    CutIn,
    InitialState,
    LeadProfile,
    LeadSegment,
    NominalKind,
    NominalSpec,
    RadarSpec,
    Scenario,
    ScheduleSegment,
    V2XSpec,
    parse_scenario,
    scenario_to_json,
)
from verify.simulator import simulate
from verify.stress import StressOptions, run_stress
from tests.property.strategies import (
    default_tol,
    implementations,
    radar_specs,
    scenario_batches,
    scenarios,
    v2x_specs,
)

ROOT = Path(__file__).resolve().parents[2]
TOUCHING = load_config(ROOT / "examples" / "touching_zero.toml")
HIGHWAY = load_config(ROOT / "controllers" / "presets" / "highway.toml")

DT = 0.025
DURATION = 5.0
#: the closed-loop properties simulate whole batches: at most 200 examples each, so that the default
#: test run (the ci profile's 500) stays under its 10-minute budget on 2 cores
_AT_MOST = settings(max_examples=min(200, settings.default.max_examples))

_COUNTS = {"scenarios": 0, "left_domain": 0, "checked_samples": 0.0, "min_b": math.inf}


def teardown_module(module) -> None:  # the report asked for: how often scenarios leave D
    n = _COUNTS["scenarios"]
    if n:
        print(
            f"\n[closed loop, touching_zero] {n} scenarios: {_COUNTS['left_domain']} "
            f"({100 * _COUNTS['left_domain'] / n:.0f} %) left D (samples after that unchecked); "
            f"mean checked share {100 * _COUNTS['checked_samples'] / n:.0f} %; "
            f"smallest checked b = {_COUNTS['min_b']:.3g} m"
        )


# ---------------------------------------------------------------------------------------
# 1. certified configuration: no violation inside D, any nominal controller
# ---------------------------------------------------------------------------------------
@_AT_MOST
@given(scenario_batches(TOUCHING, max_size=3, dt=DT, duration=DURATION))
def test_certified_configuration_keeps_b_nonnegative_in_domain(batch):
    res = simulate(TOUCHING, batch, record=False)
    tol = default_tol(DT)
    left = int(np.count_nonzero(res.left_domain))
    _COUNTS["scenarios"] += len(batch)
    _COUNTS["left_domain"] += left
    _COUNTS["checked_samples"] += float(np.sum(res.fraction_checked))
    _COUNTS["min_b"] = min(_COUNTS["min_b"], float(res.min_b.min()))
    event(f"scenarios leaving D: {left} of {len(batch)}")
    for i in range(len(batch)):
        if res.min_b[i] < -tol or res.violated[i]:
            note(f"scenario {i}: {res.summary(i)}")
        assert res.min_b[i] >= -tol, (batch[i], res.summary(i))
        assert not res.violated[i]


# ---------------------------------------------------------------------------------------
# 2. a configuration that violates the condition is falsified
# ---------------------------------------------------------------------------------------
def test_falsifier_finds_a_violation_of_the_highway_preset(tmp_path):
    result = run_stress(HIGHWAY, StressOptions(trials=40, seed=1), database_dir=tmp_path / ".hypothesis")
    assert result.violated
    sc = result.scenario
    assert sc is not None and sc.expected is not None and sc.expected.violated
    assert result.min_b < -sc.check.tol
    # the shrunk scenario starts in C inside D and the lead respects D
    d = HIGHWAY.domain
    ini = sc.initial
    assert float(d.v[0]) <= ini.v <= float(d.v[1]) and float(d.v1[0]) <= ini.v1 <= float(d.v1[1])
    rho0 = float(HIGHWAY.rho(np.array([ini.v]), np.array([ini.v1]))[0])
    assert ini.h - rho0 >= -1e-9
    assert all(float(d.a1[0]) <= g.a1 <= float(d.a1[1]) for g in sc.lead.segments)
    # it replays exactly, from its own JSON, with the embedded configuration
    again = parse_scenario(scenario_to_json(sc))
    replay = simulate(again.config.load(), [again], record=False)
    assert float(replay.min_b[0]) == result.min_b
    # and it is no artefact of the step: a 5x finer step violates as well
    fine = simulate(HIGHWAY, [again.with_(dt=again.dt / 5, check=again.check.__class__(tol=default_tol(again.dt / 5)))],
                    record=False)
    assert fine.violated[0]
    # a rerun replays the stored example first
    rerun = run_stress(HIGHWAY, StressOptions(trials=40, seed=1), database_dir=tmp_path / ".hypothesis")
    assert rerun.violated and rerun.trials <= 3 and rerun.min_b == result.min_b


# ---------------------------------------------------------------------------------------
# 3. simulator vs closed form and vs a fine-step reference
# ---------------------------------------------------------------------------------------
def _exact_motion(v0: float, segments: list[tuple[float, float]], lo: float, hi: float, times: np.ndarray):
    """Closed-form speed and distance under piecewise-constant accelerations, speed in [lo, hi]."""
    v_out = np.empty_like(times)
    s_out = np.empty_like(times)
    for k, t in enumerate(times):
        v, s, t0 = v0, 0.0, 0.0
        for dur, a in segments + [(math.inf, 0.0)]:
            d = min(dur, t - t0)
            if d <= 0:
                break
            bound = hi if a > 0 else lo
            t_hit = (bound - v) / a if a != 0 else math.inf
            if t_hit < d:  # reaches the bound, then stays there
                s += v * t_hit + 0.5 * a * t_hit**2 + bound * (d - t_hit)
                v = bound
            else:
                s += v * d + 0.5 * a * d * d
                v += a * d
            t0 += dur
        v_out[k], s_out[k] = v, s
    return v_out, s_out


_GRID = 0.05


def _segments(a_lo, a_hi, max_size=4):
    return st.lists(
        st.tuples(st.integers(1, 40).map(lambda k: k * _GRID),
                  st.floats(a_lo, a_hi, allow_subnormal=False)),
        min_size=1, max_size=max_size,
    )


@_AT_MOST
@given(
    v0=st.floats(0.0, 4.0), v10=st.floats(0.0, 30.0),
    lead=_segments(-3.0, 2.0), truck=_segments(-3.0, 0.8),
)
def test_piecewise_constant_accelerations_are_integrated_exactly(v0, v10, lead, truck):
    """Open loop (no radar, no V2X, commands below the power limit): exact trajectories."""
    sc = Scenario(
        duration=6.0, dt=_GRID, initial=InitialState(h=50.0, v=v0, v1=v10),
        lead=LeadProfile(segments=tuple(LeadSegment(duration=d, a1=a) for d, a in lead), v1_max=32.0),
        radar=RadarSpec(enabled=False), v2x=V2XSpec(enabled=False),
        nominal=NominalSpec(kind=NominalKind.SCHEDULE,
                            segments=tuple(ScheduleSegment(duration=d, u=a) for d, a in truck)),
    )
    tr = simulate(TOUCHING, [sc]).trace.row(0)
    t = tr["t"]
    # the last schedule segment is held (the lead's acceleration drops to 0 after its last)
    truck_held = truck + [(math.inf, truck[-1][1])]
    v, s = _exact_motion(v0, truck_held, 0.0, math.inf, t)
    v1, s1 = _exact_motion(v10, lead, 0.0, 32.0, t)
    np.testing.assert_allclose(tr["v"], v, atol=1e-8)
    np.testing.assert_allclose(tr["s"], s, atol=1e-7)
    np.testing.assert_allclose(tr["v1"], v1, atol=1e-8)
    np.testing.assert_allclose(tr["h"], 50.0 + s1 - s, atol=1e-7)


def _reference_scenario(dt: float, nominal: NominalSpec) -> Scenario:
    return Scenario(
        duration=16.0, dt=dt, initial=InitialState(h=40.0, v=12.0, v1=14.0), v2x=V2XSpec(period=0.0),
        lead=LeadProfile(segments=(LeadSegment(duration=4.0, a1=-1.5), LeadSegment(duration=4.0, a1=1.0),
                                   LeadSegment(duration=4.0, a1=-0.5)), v1_max=15.0),
        nominal=nominal,
    )


@pytest.mark.parametrize("config", [TOUCHING, HIGHWAY], ids=lambda c: c.name)
@pytest.mark.parametrize("nominal", [
    NominalSpec(kind=NominalKind.PCC, s=(0.0, 100.0, 300.0), v=(12.0, 15.0, 8.0)),
    NominalSpec(kind=NominalKind.FULL_THROTTLE),
], ids=["pcc", "full-throttle"])
def test_first_order_convergence_to_a_fine_step_reference(config, nominal):
    """Closed loop (controller evaluated at the start of each step): error ~ dt (order 1)."""
    h_ref = 0.04 / 32
    ref = simulate(config, [_reference_scenario(h_ref, nominal)]).trace
    errors = []
    for dt in (0.04, 0.02, 0.01):
        tr = simulate(config, [_reference_scenario(dt, nominal)]).trace
        step = round(dt / h_ref)
        errors.append(max(np.max(np.abs(tr.v[0] - ref.v[0][::step])), np.max(np.abs(tr.h[0] - ref.h[0][::step]))))
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all((orders > 0.85) & (orders < 1.3)), (errors, orders)


# ---------------------------------------------------------------------------------------
# the scenario format and determinism over generated scenarios (imperfect implementations)
# ---------------------------------------------------------------------------------------
_OTHERS = [  # batch neighbours that take other code paths (a stop, a cut-in, noisy sensors)
    Scenario(duration=1.0, dt=0.05, initial=InitialState(h=3.0, v=0.5, v1=0.0),
             nominal=NominalSpec(kind=NominalKind.CONSTANT, u=-4.0), v2x=V2XSpec(period=0.0)),
    Scenario(duration=2.0, dt=0.05, initial=InitialState(h=60.0, v=20.0, v1=25.0), seed=3,
             cut_ins=(CutIn(t=0.5, margin=0.0, v=15.0, a=-3.0, t_out=1.5),),
             radar=RadarSpec(range=40.0, noise_h=1.0), v2x=V2XSpec(loss=0.5, latency=0.2, noise_v=0.5)),
]


@_AT_MOST
@given(scenarios(HIGHWAY, dt=0.05, duration=1.5, radar=radar_specs(), v2x=v2x_specs(dt=0.05),
                 implementation=implementations(dt=0.05)),
       st.sampled_from(_OTHERS))
def test_scenarios_round_trip_and_simulate_independently_of_the_batch(sc, other):
    again = parse_scenario(scenario_to_json(sc))
    assert again == sc
    alone = simulate(HIGHWAY, [sc], record=False)
    batch = simulate(HIGHWAY, [other, again], record=False)
    for key in ("min_b", "min_b_all", "energy", "fraction_checked", "fraction_in_domain"):
        assert getattr(alone, key)[0] == getattr(batch, key)[1] or (
            np.isnan(getattr(alone, key)[0]) and np.isnan(getattr(batch, key)[1])), key
