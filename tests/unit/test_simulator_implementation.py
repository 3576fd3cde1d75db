"""The simulator models what the robust certificate assumes (issue 16): bounded measurement
errors (uniform, worst corner, corner sequence), the actuator starting at the first applied
command, the exact lagged step, and the scenario format's new keys."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from controllers.ccc_law import ccc_command
from controllers.errors import ScenarioError
from controllers.safety_filter import safety_filter
from verify.config import load_config
from verify.scenario import (
    CornerSegment,
    ErrorMode,
    ImplementationSpec,
    InitialState,
    LagStart,
    LeadProfile,
    LeadSegment,
    MeasurementSpec,
    NominalKind,
    NominalSpec,
    RadarSpec,
    Scenario,
    V2XSpec,
    parse_scenario,
    scenario_from_dict,
    scenario_to_dict,
    scenario_to_json,
)
from verify.simulator import simulate, simulate_loop

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def tz():
    return load_config(ROOT / "examples" / "touching_zero.toml")


def _open_loop(**kw) -> Scenario:
    base = dict(duration=10.0, dt=0.05, initial=InitialState(h=100.0, v=10.0, v1=12.0),
                radar=RadarSpec(enabled=False), v2x=V2XSpec(enabled=False))
    base.update(kw)
    return Scenario(**base)


# ---------------------------------------------------------------------------------------
# actuator lag
# ---------------------------------------------------------------------------------------
@given(tau=st.floats(0.02, 2.0), u=st.floats(-0.5, 0.5), dt=st.sampled_from([0.01, 0.05, 0.1]))
@settings(max_examples=25, deadline=None)
def test_lagged_step_is_exact(tz, tau, u, dt):
    """a(0) = 0, held command u below the power limit: v = v0 + u (t - tau(1 - e^{-t/tau})), s = v0 t + u (t^2/2 - tau t + tau^2 (1 - e^{-t/tau}))."""
    sc = _open_loop(nominal=NominalSpec(kind=NominalKind.CONSTANT, u=u), duration=4.0, dt=dt,
                    implementation=ImplementationSpec(lag=tau))
    tr = simulate(tz, [sc]).trace.row(0)
    t = tr["t"]
    decay = -np.expm1(-t / tau)
    np.testing.assert_allclose(tr["v"], 10 + u * (t - tau * decay), atol=1e-9)
    np.testing.assert_allclose(tr["s"], 10 * t + u * (t * t / 2 - tau * t + tau * tau * decay), atol=1e-8)


def test_lag_start_command_starts_at_the_first_applied_command(tz):
    """lag_start = "command": a(0) = c(0), so a held command acts at once (v = v0 + u t)."""
    u = 0.4
    for start, expect_exact in ((LagStart.COMMAND, True), (LagStart.ZERO, False)):
        sc = _open_loop(nominal=NominalSpec(kind=NominalKind.CONSTANT, u=u), duration=3.0,
                        implementation=ImplementationSpec(lag=0.5, lag_start=start))
        tr = simulate(tz, [sc]).trace.row(0)
        exact = np.allclose(tr["v"], 10 + u * tr["t"], atol=1e-9)
        assert exact is expect_exact
        if expect_exact:
            np.testing.assert_allclose(tr["s"], 10 * tr["t"] + u * tr["t"] ** 2 / 2, atol=1e-9)


def test_lag_start_without_lag_changes_nothing(tz):
    nom = NominalSpec(kind=NominalKind.CONSTANT, u=0.3)
    a = simulate(tz, [_open_loop(nominal=nom)]).trace.row(0)
    b = simulate(tz, [_open_loop(nominal=nom, implementation=ImplementationSpec(lag_start="command"))]).trace.row(0)
    np.testing.assert_array_equal(a["v"], b["v"])


# ---------------------------------------------------------------------------------------
# bounded measurement errors
# ---------------------------------------------------------------------------------------
def _follow(meas: MeasurementSpec, **kw) -> Scenario:
    base = dict(duration=6.0, dt=0.05, initial=InitialState(h=40.0, v=16.0, v1=15.0),
                lead=LeadProfile(segments=(LeadSegment(duration=6.0, a1=-1.0),), v1_max=32.0),
                v2x=V2XSpec(period=0.0), measurement=meas)
    base.update(kw)
    return Scenario(**base)


def _first_command(tz, h, v, v1, nh_r, n1_r, nh_c, n1_c, nv):
    """The filtered command at t = 0 (full-throttle nominal) from measured data."""
    vm = v + nv
    u_acc = ccc_command(tz.ccc, h + nh_r, vm, v1 + n1_r)
    u_ccc = ccc_command(tz.ccc, h + nh_c, vm, v1 + n1_c)
    u, _ = safety_filter(u_acc, u_ccc, 1e3, v, tz.limits)  # the actuator's limit: the true speed
    return float(u)


def test_worst_mode_takes_the_corner_that_maximises_the_applied_command(tz):
    e = dict(e_h=1.5, e_v=0.3, e_v1=0.4)
    res = simulate(tz, [_follow(MeasurementSpec(mode="worst", **e))]).trace.row(0)
    h, v, v1 = 40.0, 16.0, 15.0
    best = -math.inf
    signs = (-1.0, 1.0)
    for a in signs:
        for b in signs:
            for c in signs:
                for d in signs:
                    for s in signs:
                        best = max(best, _first_command(tz, h, v, v1, a * e["e_h"], b * e["e_v1"],
                                                        c * e["e_h"], d * e["e_v1"], s * e["e_v"]))
    assert res["u"][0] == pytest.approx(best, abs=1e-12)
    ideal = simulate(tz, [_follow(MeasurementSpec())]).trace.row(0)
    assert res["u"][0] > ideal["u"][0]


def test_sequence_mode_uses_the_scheduled_corner(tz):
    corners = (CornerSegment(duration=1.0, h=1, v=-1, v1=1), CornerSegment(duration=1.0, h=-1, v=1, v1=-1))
    meas = MeasurementSpec(e_h=1.0, e_v=0.2, e_v1=0.3, mode="sequence", corners=corners)
    tr = simulate(tz, [_follow(meas)]).trace.row(0)
    assert tr["u"][0] == pytest.approx(_first_command(tz, 40.0, 16.0, 15.0, 1.0, 0.3, 1.0, 0.3, -0.2), abs=1e-12)
    # after 2 s the last corner is held
    k = 50
    h, v, v1 = tr["h"][k], tr["v"][k], tr["v1"][k]
    assert tr["u"][k] == pytest.approx(_first_command(tz, h, v, v1, -1.0, -0.3, -1.0, -0.3, 0.2), abs=1e-12)


@given(seed=st.integers(0, 2**32 - 1), e_h=st.floats(0, 3), e_v=st.floats(0, 1), e_v1=st.floats(0, 1))
@settings(max_examples=25, deadline=None)
def test_uniform_errors_stay_in_the_box(tz, seed, e_h, e_v, e_v1):
    """A uniform draw is a point of the box: its command lies between the box's extremes.

    At t = 0 the command is monotone along each axis here (h in the range policy's linear
    part, the speeds away from saturation), so the box's min and max are at corners."""
    meas = MeasurementSpec(e_h=e_h, e_v=e_v, e_v1=e_v1, mode="uniform")
    u = simulate(tz, [_follow(meas, seed=seed, duration=0.1)]).trace.row(0)["u"][0]
    corners = [_first_command(tz, 40.0, 16.0, 15.0, a * e_h, b * e_v1, c * e_h, d * e_v1, s * e_v)
               for a in (-1, 1) for b in (-1, 1) for c in (-1, 1) for d in (-1, 1) for s in (-1, 1)]
    assert min(corners) - 1e-12 <= u <= max(corners) + 1e-12


def test_uniform_errors_are_deterministic_and_batch_independent(tz):
    meas = MeasurementSpec(e_h=1.0, e_v=0.2, e_v1=0.3)
    a = _follow(meas, seed=3)
    b = _follow(MeasurementSpec(e_h=0.5, mode="worst"), seed=9)
    alone = simulate(tz, [a]).trace.row(0)
    both = simulate(tz, [b, a]).trace.row(1)
    np.testing.assert_array_equal(alone["u"], both["u"])
    assert not np.array_equal(alone["u"], simulate(tz, [_follow(meas, seed=4)]).trace.row(0)["u"])


def test_zero_errors_are_the_error_free_run(tz):
    a = simulate(tz, [_follow(MeasurementSpec(mode="worst"))]).trace.row(0)
    b = simulate(tz, [_follow(MeasurementSpec())]).trace.row(0)
    np.testing.assert_array_equal(a["b"], b["b"])


def test_simulate_loop_refuses_measurement_errors(tz):
    with pytest.raises(ScenarioError, match="measurement"):
        simulate_loop(tz, _follow(MeasurementSpec(e_h=1.0)))


# ---------------------------------------------------------------------------------------
# the scenario format
# ---------------------------------------------------------------------------------------
def test_round_trip_of_the_new_keys():
    sc = _follow(MeasurementSpec(e_h=0.5, e_v=0.1, e_v1=0.2, mode=ErrorMode.SEQUENCE,
                                 corners=(CornerSegment(duration=2.0, h=1, v=-1, v1=1),)),
                 implementation=ImplementationSpec(dt_c=0.1, lag=0.5, lag_start=LagStart.COMMAND))
    text = scenario_to_json(sc)
    again = parse_scenario(text)
    assert again == sc
    doc = json.loads(text)
    assert doc["implementation"]["lag_start"] == "command"
    assert doc["measurement"] == {"e_h": 0.5, "e_v": 0.1, "e_v1": 0.2, "mode": "sequence",
                                  "corners": [{"duration": 2.0, "h": 1, "v": -1, "v1": 1}]}
    assert scenario_to_dict(again) == doc


def test_old_files_read_with_the_defaults():
    sc = scenario_from_dict({"version": 1, "duration": 1.0, "initial": {"h": 30.0, "v": 1.0, "v1": 1.0}})
    assert sc.implementation.lag_start is LagStart.ZERO
    assert sc.measurement.zero and sc.measurement.mode is ErrorMode.UNIFORM


_BASE = {"version": 1, "duration": 1.0, "dt": 0.01, "initial": {"h": 30.0, "v": 1.0, "v1": 1.0}}


@pytest.mark.parametrize("changes, pattern", [
    ({"measurement": {"e_h": -1}}, r"measurement.e_h = -1: must be >= 0 \(headway error bound, m\)"),
    ({"measurement": {"e_v": float("inf")}}, r"measurement.e_v = inf: must be a finite number"),
    ({"measurement": {"mode": "wrost"}}, r"measurement.mode = \"wrost\": must be one of .*did you mean 'worst'"),
    ({"measurement": {"mode": "sequence"}}, r"measurement.corners = \[\]: mode \"sequence\" needs"),
    ({"measurement": {"corners": [{"duration": 1, "h": 1, "v": 1, "v1": 1}]}},
     r"measurement.corners: only for mode \"sequence\""),
    ({"measurement": {"mode": "sequence", "corners": [{"duration": 1, "h": 2, "v": 1, "v1": 1}]}},
     r"measurement.corners\[0\].h = 2: must be -1 or 1"),
    ({"measurement": {"mode": "sequence", "corners": [{"duration": 1, "h": 1, "v": 1}]}},
     r"measurement.corners\[0\].v1: missing required key"),
    ({"measurement": {"e_hh": 1}}, r"measurement.e_hh = 1: unknown key; did you mean 'e_h'"),
    ({"implementation": {"lag_start": "first"}}, r"implementation.lag_start = \"first\": must be one of 'zero', 'command'"),
])
def test_errors_name_key_value_and_rule(changes, pattern):
    with pytest.raises(ScenarioError, match=pattern):
        scenario_from_dict({**_BASE, **changes})


def _bisect(f, lo, hi, n=200):
    for _ in range(n):
        mid = 0.5 * (lo + hi)
        if f(lo) * f(mid) <= 0:
            hi = mid
        else:
            lo = mid
    return 0.5 * (lo + hi)


@pytest.mark.parametrize("start", [LagStart.ZERO, LagStart.COMMAND])
def test_lagged_stop_is_accurate(tz, start):
    """Braking to a stop through the lag: the truck stops where the exact solution stops.

    v(t) = v0 + u t + (a0 - u) tau (1 - e^{-t/tau}) until v = 0 (a stays negative, so it stays
    stopped); the stop falls inside a step, which the sub-steps resolve."""
    tau, u, v0 = 0.5, -0.8, 1.0  # u within the braking limit
    a0 = 0.0 if start is LagStart.ZERO else u
    sc = _open_loop(nominal=NominalSpec(kind=NominalKind.CONSTANT, u=u), duration=4.0,
                    initial=InitialState(h=100.0, v=v0, v1=12.0),
                    implementation=ImplementationSpec(lag=tau, lag_start=start))
    tr = simulate(tz, [sc]).trace.row(0)

    def vel(t):
        return v0 + u * t + (a0 - u) * tau * (-math.expm1(-t / tau))

    def dist(t):
        return v0 * t + u * t * t / 2 + (a0 - u) * tau * (t - tau * (-math.expm1(-t / tau)))

    t_stop = _bisect(vel, 0.0, 4.0)
    assert tr["v"][-1] == 0.0
    assert tr["s"][-1] == pytest.approx(dist(t_stop), abs=1e-10)  # one step without sub-steps: 4e-7


@given(data=st.data(), mode=st.sampled_from([ErrorMode.UNIFORM, ErrorMode.WORST]),
       e=st.tuples(st.floats(0, 5), st.floats(0, 2), st.floats(0, 2)),
       start=st.sampled_from(list(LagStart)))
@settings(max_examples=30, deadline=None)
def test_generated_measurement_scenarios_round_trip_and_replay(tz, data, mode, e, start):
    """Every scenario stress can draw under the implementation is written and read back
    unchanged, and the read-back scenario simulates bit for bit the same."""
    from verify.strategies import measurement_specs

    meas = data.draw(measurement_specs(e_h=e[0], e_v=e[1], e_v1=e[2], mode=mode, dt=0.05, duration=4.0))
    sc = _follow(meas, duration=4.0, implementation=ImplementationSpec(dt_c=0.1, lag=0.3, lag_start=start),
                 seed=data.draw(st.integers(0, 2**32)))
    again = parse_scenario(scenario_to_json(sc))
    assert again == sc
    a = simulate(tz, [sc], record=False)
    b = simulate(tz, [again], record=False)
    assert a.min_b[0] == b.min_b[0] and bool(a.violated[0]) == bool(b.violated[0])
