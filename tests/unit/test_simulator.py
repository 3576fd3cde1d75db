"""Unit tests of the closed-loop simulator (verify/simulator.py) and the scenario format (verify/scenario.py)."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import numpy as np
import pytest

from controllers.errors import ScenarioError
from controllers.truck import f1, f2
from verify.config import load_config
from verify.scenario import (
    CutIn,
    ImplementationSpec,
    InitialState,
    LeadProfile,
    LeadSegment,
    NominalKind,
    NominalSpec,
    RadarSpec,
    Scenario,
    ScheduleSegment,
    TruckModel,
    V2XSpec,
    load_scenario,
    parse_scenario,
    scenario_from_dict,
    scenario_to_dict,
    scenario_to_json,
)
from verify.simulator import TRACE_FIELDS, simulate, simulate_loop

ROOT = Path(__file__).resolve().parents[2]
TOUCHING = ROOT / "examples" / "touching_zero.toml"
HIGHWAY = ROOT / "controllers" / "presets" / "highway.toml"


@pytest.fixture(scope="module")
def tz():
    return load_config(TOUCHING)


@pytest.fixture(scope="module")
def hw():
    return load_config(HIGHWAY)


def _open_loop(**kw) -> Scenario:
    """No radar, no V2X: the truck follows its nominal command alone (a closed form exists)."""
    base = dict(duration=10.0, dt=0.05, initial=InitialState(h=100.0, v=10.0, v1=12.0),
                radar=RadarSpec(enabled=False), v2x=V2XSpec(enabled=False))
    base.update(kw)
    return Scenario(**base)


def _rho(cfg, v, v1):
    return float(cfg.rho(np.array([v]), np.array([v1]))[0])


# ---------------------------------------------------------------------------------------
# exact kinematics
# ---------------------------------------------------------------------------------------
def test_closed_form_constant_accelerations(tz):
    """Piecewise-constant inputs on the step grid: positions and speeds are exact."""
    sc = _open_loop(
        lead=LeadProfile(segments=(LeadSegment(duration=2.0, a1=1.0), LeadSegment(duration=8.0, a1=-3.0))),
        nominal=NominalSpec(kind=NominalKind.SCHEDULE, segments=(
            ScheduleSegment(duration=3.0, u=0.5), ScheduleSegment(duration=7.0, u=-2.0))),
    )
    res = simulate(tz, [sc])
    tr = res.trace.row(0)
    t = tr["t"]
    # truck (below the power limit P/(m_eff v) > 0.88 m/s^2 up to 11.5 m/s): 0.5 m/s^2 for
    # 3 s, then -2 until it stops (v = 11.5 at t = 3, stops at t = 8.75 after 33.0625 m)
    v_truck = np.where(t <= 3, 10 + 0.5 * t, np.maximum(11.5 - 2 * (t - 3), 0.0))
    s_truck = np.where(t <= 3, 10 * t + 0.25 * t**2,
                       np.where(t <= 8.75, 32.25 + 11.5 * (t - 3) - (t - 3) ** 2, 32.25 + 33.0625))
    # lead: +1 for 2 s (14 m/s), then -3: stops at t = 2 + 14/3
    t_stop = 2 + 14 / 3
    v_lead = np.where(t <= 2, 12 + t, np.maximum(14 - 3 * (t - 2), 0.0))
    s_lead = np.where(t <= 2, 100 + 12 * t + 0.5 * t**2,
                      np.where(t <= t_stop, 126 + 14 * (t - 2) - 1.5 * (t - 2) ** 2, 126 + 14**2 / 6))
    np.testing.assert_allclose(tr["v"], v_truck, atol=1e-9)
    np.testing.assert_allclose(tr["s"], s_truck, atol=1e-9)
    np.testing.assert_allclose(tr["v1"], v_lead, atol=1e-9)
    np.testing.assert_allclose(tr["h"], s_lead - s_truck, atol=1e-9)
    np.testing.assert_allclose(tr["b"], tr["h"] - tz.rho(tr["v"], tr["v1"]), atol=1e-12)


def test_stop_mid_step_is_exact(tz):
    """Braking to a standstill inside a step: the stopping distance is v^2/(2 a), no reversing."""
    sc = _open_loop(initial=InitialState(h=100.0, v=1.0, v1=0.0), duration=1.0, dt=0.3,
                    nominal=NominalSpec(kind=NominalKind.CONSTANT, u=-3.0))
    tr = simulate(tz, [sc]).trace.row(0)
    assert tr["v"][-1] == 0.0
    assert np.all(tr["v"] >= 0)
    assert tr["s"][-1] == pytest.approx(1.0 / 6.0, abs=1e-12)


def test_speed_caps_hold_the_lead(tz):
    sc = _open_loop(initial=InitialState(h=50.0, v=0.0, v1=30.0),
                    lead=LeadProfile(segments=(LeadSegment(duration=10.0, a1=2.0),), v1_max=31.0),
                    nominal=NominalSpec(kind=NominalKind.CONSTANT, u=0.0))
    tr = simulate(tz, [sc]).trace.row(0)
    assert tr["v1"].max() == 31.0
    # 0.5 s accelerating to the cap, then 9.5 s at 31 m/s
    assert tr["h"][-1] == pytest.approx(50 + 30 * 0.5 + 0.25 + 31 * 9.5, abs=1e-9)


def test_energy_cruise_closed_form(tz):
    """Constant speed on a flat road: w = (f1(0) + f2(v)) v t (eq:energy)."""
    v = 20.0
    sc = _open_loop(initial=InitialState(h=100.0, v=v, v1=v), nominal=NominalSpec(kind=NominalKind.CONSTANT, u=0.0))
    res = simulate(tz, [sc])
    expected = float(f1(0.0, tz.vehicle) + f2(v, tz.vehicle)) * v * sc.duration
    assert res.energy[0] == pytest.approx(expected, rel=1e-12)
    assert res.trace.w[0, -1] == pytest.approx(expected, rel=1e-12)


def test_actuator_lag_step_response(tz):
    """First-order lag: v(t) = v0 + u (t - tau (1 - exp(-t/tau))) (exact for the held command)."""
    tau, u = 0.4, 0.5  # below the power limit up to 12 m/s
    sc = _open_loop(nominal=NominalSpec(kind=NominalKind.CONSTANT, u=u),
                    implementation=ImplementationSpec(lag=tau), duration=3.0, dt=0.01)
    tr = simulate(tz, [sc]).trace.row(0)
    t = tr["t"]
    np.testing.assert_allclose(tr["v"], 10 + u * (t - tau * (1 - np.exp(-t / tau))), atol=1e-9)


def test_full_model_exact_grade_estimate_equals_reduced(tz):
    """With an exact grade estimate the low-level controller cancels f1, f2 (eq:vehiclemodel2 -> eq:vehiclemodel_control)."""
    grade = dict(grade_s=(0.0, 50.0, 120.0), grade_phi=(0.0, 0.03, -0.02))
    nom = NominalSpec(kind=NominalKind.CONSTANT, u=0.3)
    red = simulate(tz, [_open_loop(nominal=nom, implementation=ImplementationSpec(**grade))]).trace.row(0)
    full = simulate(tz, [_open_loop(nominal=nom, implementation=ImplementationSpec(model=TruckModel.FULL, **grade))]).trace.row(0)
    np.testing.assert_allclose(full["v"], red["v"], atol=1e-9)
    # a wrong estimate is a disturbance f1(phi + err) - f1(phi) ~ g err on a flat road
    err = 0.01
    off = simulate(tz, [_open_loop(nominal=nom, implementation=ImplementationSpec(model=TruckModel.FULL, grade_error=err))]).trace.row(0)
    dist = float(f1(err, tz.vehicle) - f1(0.0, tz.vehicle))
    assert off["v"][-1] - red["v"][-1] == pytest.approx(dist * 10.0, rel=1e-6)


def test_full_model_downhill_brakes_less_than_commanded(hw):
    """Downhill, the compensated brake command saturates: the truck decelerates less than u_low."""
    phi = -0.05
    sc = _open_loop(initial=InitialState(h=500.0, v=25.0, v1=25.0), duration=2.0, dt=0.01,
                    nominal=NominalSpec(kind=NominalKind.CONSTANT, u=-10.0),
                    implementation=ImplementationSpec(model=TruckModel.FULL, grade_s=(0.0,), grade_phi=(phi,)))
    tr = simulate(hw, [sc]).trace.row(0)
    decel = (tr["v"][0] - tr["v"][-1]) / 2.0
    u_low = float(hw.limits.u_low)
    # the slope pulls with (m g/m_eff)(sin phi + gamma_r cos phi) = -0.42 m/s^2, drag helps 0.26
    assert decel < u_low - 0.1


def test_zero_order_hold(tz):
    sc = Scenario(duration=4.0, dt=0.02, initial=InitialState(h=30.0, v=15.0, v1=14.0),
                  lead=LeadProfile(segments=(LeadSegment(duration=4.0, a1=-1.0),)),
                  v2x=V2XSpec(period=0.0), implementation=ImplementationSpec(dt_c=0.1))
    tr = simulate(tz, [sc]).trace.row(0)
    u = tr["u"][:-1].reshape(-1, 5)
    assert np.all(u == u[:, :1])  # held for 5 steps
    assert len(np.unique(u[:, 0])) > 5  # and it does change between samples


# ---------------------------------------------------------------------------------------
# sensors, cut-ins, checking
# ---------------------------------------------------------------------------------------
def test_v2x_latency_and_period(tz):
    sc = Scenario(duration=5.0, dt=0.01, initial=InitialState(h=40.0, v=10.0, v1=12.0),
                  lead=LeadProfile(segments=(LeadSegment(duration=5.0, a1=-0.5),)),
                  v2x=V2XSpec(period=0.1, latency=0.2))
    tr = simulate(tz, [sc]).trace.row(0)
    t = tr["t"]
    assert np.all(np.isnan(tr["h_c"][t < 0.2 - 1e-9]))  # no packet yet: CCC absent
    assert np.all(np.isinf(tr["u_ccc"][t < 0.2 - 1e-9]))
    s1 = tr["s"] + tr["h"]  # no nCV: the closest vehicle is the CV
    for k in range(len(t)):
        if t[k] < 0.2 - 1e-9:
            continue
        gen = math.floor(round((t[k] - 0.2) / 0.1, 6)) * 10  # newest packet's step
        assert tr["h_c"][k] == pytest.approx(s1[gen] - tr["s"][k], abs=1e-9)
        assert tr["v1_c"][k] == pytest.approx(tr["v1"][gen], abs=1e-12)


def test_v2x_loss_rate_and_determinism(tz):
    base = Scenario(duration=60.0, dt=0.05, initial=InitialState(h=40.0, v=10.0, v1=10.0),
                    v2x=V2XSpec(period=0.05, loss=0.3), seed=11)
    a = simulate(tz, [base]).trace.row(0)
    updates = np.count_nonzero(np.diff(a["v1_c"][1:]) != 0)  # the CV keeps its speed: count packets via h_c
    fresh = np.count_nonzero(np.isclose(a["h_c"], a["h"], atol=1e-12))
    assert 0.6 < fresh / len(a["t"]) < 0.8  # 70 % of the packets arrive
    assert updates == 0
    b = simulate(tz, [base]).trace.row(0)
    np.testing.assert_array_equal(a["h_c"], b["h_c"])
    c = simulate(tz, [base.with_(seed=12)]).trace.row(0)
    assert not np.array_equal(np.isnan(a["h_c"]) | (a["h_c"] == a["h"]), c["h_c"] == c["h"])


def test_scenario_alone_equals_scenario_in_batch(tz, hw):
    """Counter-based noise: a scenario gives bit-identical results alone or inside a batch."""
    noisy = Scenario(duration=8.0, dt=0.02, initial=InitialState(h=45.0, v=20.0, v1=19.0), seed=5,
                     lead=LeadProfile(segments=(LeadSegment(duration=3.0, a1=-2.0), LeadSegment(duration=3.0, a1=1.0))),
                     radar=RadarSpec(range=60.0, noise_h=0.5, noise_v=0.2),
                     v2x=V2XSpec(period=0.1, loss=0.2, latency=0.1, noise_h=1.0, noise_v=0.3, extrapolate=True),
                     cut_ins=(CutIn(t=2.0, gap=15.0, v=18.0, a=-0.5, t_out=5.0),),
                     implementation=ImplementationSpec(dt_c=0.1, lag=0.2, model=TruckModel.FULL,
                                                       grade_s=(0.0, 100.0), grade_phi=(0.01, -0.02), grade_error=0.005))
    other = Scenario(duration=5.0, dt=0.02, initial=InitialState(h=80.0, v=10.0, v1=15.0),
                     nominal=NominalSpec(kind=NominalKind.PCC, s=(0.0, 100.0), v=(10.0, 20.0)), seed=9)
    alone = simulate(hw, [noisy])
    batch = simulate(hw, [other, noisy, other])
    for name in TRACE_FIELDS:
        np.testing.assert_array_equal(alone.trace.data[name][0], batch.trace.data[name][1], err_msg=name)
    assert alone.min_b[0] == batch.min_b[1]
    assert batch.steps.tolist() == [250, 400, 250]
    short = simulate(hw, [other])
    assert batch.energy[0] == short.energy[0] == short.trace.w[0, -1]  # at its own end
    assert alone.energy[0] == batch.energy[1]


def test_radar_range_and_cut_in_jump(tz):
    sc = Scenario(duration=6.0, dt=0.01, initial=InitialState(h=120.0, v=20.0, v1=20.0),
                  radar=RadarSpec(range=100.0), v2x=V2XSpec(period=0.0),
                  cut_ins=(CutIn(t=3.0, gap=30.0, v=18.0),))
    tr = simulate(tz, [sc]).trace.row(0)
    before = tr["t"] < 3.0 - 1e-9
    assert np.all(np.isnan(tr["h_r"][before]))  # CV beyond the range
    k = int(np.argmax(~before))
    assert tr["h_r"][k] == pytest.approx(30.0)  # the cut-in: h^r jumps to the nCV
    assert tr["h_c"][k] == pytest.approx(tr["h_c"][k - 1], abs=1.0)  # CCC still sees the CV
    assert tr["v1"][k] == 18.0


def test_margin_cut_in_lands_on_the_boundary(tz):
    sc = Scenario(duration=3.0, dt=0.01, initial=InitialState(h=150.0, v=20.0, v1=20.0),
                  v2x=V2XSpec(period=0.0), cut_ins=(CutIn(t=1.0, margin=0.0, v=20.0),))
    res = simulate(tz, [sc])
    tr = res.trace.row(0)
    k = int(round(1.0 / 0.01))
    assert tr["b"][k] == pytest.approx(0.0, abs=1e-9)
    assert tr["checked"][k]


def test_checking_stops_outside_domain_and_restarts_after_a_cut_in(tz):
    # touching_zero: |v - v1| <= 2; the lead brakes hard, so the state leaves D
    sc = Scenario(duration=8.0, dt=0.01, initial=InitialState(h=47.0, v=20.0, v1=20.0),
                  lead=LeadProfile(segments=(LeadSegment(duration=3.0, a1=-3.0),)),
                  v2x=V2XSpec(period=0.0), cut_ins=(CutIn(t=5.0, margin=1.0, v=12.0),))
    res = simulate(tz, [sc])
    tr = res.trace.row(0)
    assert res.left_domain[0]
    out = np.argmax(~tr["in_domain"])
    assert not tr["checked"][out:int(5.0 / 0.01)].any()
    k = int(5.0 / 0.01)
    assert tr["b"][k] == pytest.approx(1.0)  # the nCV is the closest vehicle now
    assert tr["checked"][k] == bool(tr["in_domain"][k])


def test_cut_in_outside_safe_set_is_not_checked(tz):
    sc = Scenario(duration=3.0, dt=0.01, initial=InitialState(h=150.0, v=20.0, v1=20.0),
                  v2x=V2XSpec(period=0.0), cut_ins=(CutIn(t=1.0, gap=5.0, v=20.0),))
    res = simulate(tz, [sc])
    tr = res.trace.row(0)
    k = 100
    assert tr["b"][k] < 0 and not tr["checked"][k:].any()
    assert not res.violated[0]
    assert res.min_b_all[0] < -10


def test_highway_preset_is_violated_by_a_stopped_lead(hw):
    """Truck at v_max on the boundary of C behind a stopped CV: the tapered CCC cruises until
    h < h_CC and cannot stop within rho (the braking critical distance)."""
    v = 32.0
    sc = Scenario(duration=20.0, dt=0.02, initial=InitialState(h=_rho(hw, v, 0.0), v=v, v1=0.0),
                  v2x=V2XSpec(period=0.0), nominal=NominalSpec(kind=NominalKind.FULL_THROTTLE))
    res = simulate(hw, [sc])
    assert res.violated[0] and res.min_b[0] < -50


# ---------------------------------------------------------------------------------------
# cross-check against the plain loop
# ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("nominal", [
    NominalSpec(kind=NominalKind.FULL_THROTTLE),
    NominalSpec(kind=NominalKind.PCC, s=(0.0, 60.0, 200.0), v=(18.0, 25.0, 10.0)),
    NominalSpec(kind=NominalKind.SCHEDULE, segments=(ScheduleSegment(duration=1.0, u=2.0), ScheduleSegment(duration=2.0, u=-1.0))),
])
def test_batch_matches_plain_loop(tz, nominal):
    scs = [
        Scenario(duration=6.0, dt=0.02, initial=InitialState(h=40.0 + 5 * i, v=15.0 + i, v1=16.0), v2x=V2XSpec(period=0.0),
                 lead=LeadProfile(segments=(LeadSegment(duration=2.0, a1=-2.5), LeadSegment(duration=2.0, a1=1.5)), v1_max=32.0),
                 cut_ins=(CutIn(t=1.5 + i, margin=0.5, v=14.0, a=-1.0, t_out=4.5),) if i % 2 else (),
                 implementation=ImplementationSpec(dt_c=0.06 if i == 2 else None), nominal=nominal)
        for i in range(3)
    ]
    res = simulate(tz, scs)
    for i, sc in enumerate(scs):
        ref = simulate_loop(tz, sc)
        row = res.trace.row(i)
        for key in ("h", "v", "v1", "u", "b", "w"):
            np.testing.assert_allclose(row[key], ref[key], atol=1e-9, err_msg=key)
        np.testing.assert_array_equal(row["active"], ref["active"])
        assert res.min_b[i] == pytest.approx(ref["min_b"], abs=1e-9)


def test_plain_loop_refuses_what_it_does_not_model(tz):
    with pytest.raises(ScenarioError, match="simulate_loop"):
        simulate_loop(tz, _open_loop(implementation=ImplementationSpec(lag=0.1)))


def test_summary_only_run_agrees_with_recorded_run(tz):
    scs = [Scenario(duration=12.0, dt=0.02, initial=InitialState(h=40.0, v=17.0, v1=16.0), v2x=V2XSpec(period=0.0),
                    lead=LeadProfile(segments=(LeadSegment(duration=4.0, a1=-1.0),)), seed=i) for i in range(2)]
    a = simulate(tz, scs, record=True)
    b = simulate(tz, scs, record=False)
    c = simulate(tz, scs, record=True, record_every=7)
    for key in ("min_b", "t_min_b", "min_b_all", "energy", "fraction_checked", "fraction_in_domain"):
        np.testing.assert_array_equal(getattr(a, key), getattr(b, key), err_msg=key)
        np.testing.assert_array_equal(getattr(a, key), getattr(c, key), err_msg=key)
    np.testing.assert_array_equal(c.trace.b, a.trace.b[:, ::7])
    np.testing.assert_array_equal(c.trace.t, a.trace.t[::7])
    d = simulate(tz, scs, record=False, stop_early=True)
    np.testing.assert_array_equal(a.violated, d.violated)


def test_batch_errors(tz):
    with pytest.raises(ScenarioError, match="at least one"):
        simulate(tz, [])
    with pytest.raises(ScenarioError, match="one dt"):
        simulate(tz, [_open_loop(), _open_loop(dt=0.1)])
    with pytest.raises(ScenarioError, match="stop_early"):
        simulate(tz, [_open_loop()], record=True, stop_early=True)


# ---------------------------------------------------------------------------------------
# scenario files
# ---------------------------------------------------------------------------------------
def _doc(**changes):
    doc = {"version": 1, "duration": 5.0, "dt": 0.01, "initial": {"h": 30.0, "v": 10.0, "v1": 10.0}}
    doc.update(changes)
    return doc


@pytest.mark.parametrize("changes, pattern", [
    ({"version": 2}, r"version = 2: must be 1"),
    ({"duration": -1}, r"duration = -1: must be > 0"),
    ({"dt": 10.0}, r"dt = 10.0: must be <= duration"),
    ({"durration": 5}, r"durration = 5: unknown key; did you mean 'duration'"),
    ({"initial": {"h": 30.0, "v": -1.0, "v1": 10.0}}, r"initial.v = -1.0: must be >= 0"),
    ({"initial": {"h": 30.0, "v": 1.0}}, r"initial.v1: missing required key"),
    ({"lead": {"segments": [{"duration": 1, "a1": 0}, {"duration": -2.0, "a1": 1}]}},
     r"lead.segments\[1\].duration = -2.0: must be > 0"),
    ({"lead": {"segments": [{"duration": 1, "a": 0}]}}, r"lead.segments\[0\].a = 0: unknown key"),
    ({"lead": {"v1_max": 5.0}}, r"initial.v1 = 10.0: must be inside"),
    ({"cut_ins": [{"t": 1, "v": 5}]}, r"cut_ins\[0\].gap = null, margin = null: give exactly one"),
    ({"cut_ins": [{"t": 3, "v": 5, "gap": 10, "t_out": 2}]}, r"cut_ins\[0\].t_out = 2: must be > t = 3"),
    ({"v2x": {"latency": 0.015}}, r"v2x.latency = 0.015: must be a whole multiple of dt = 0.01"),
    ({"v2x": {"loss": 1.0}}, r"v2x.loss = 1.0: must be < 1"),
    ({"radar": {"range": 0}}, r"radar.range = 0: must be > 0"),
    ({"radar": {"enabled": "yes"}}, r"radar.enabled = \"yes\": must be true or false"),
    ({"nominal": {"kind": "pc"}}, r"nominal.kind = \"pc\": must be one of .*did you mean 'pcc'"),
    ({"nominal": {"kind": "pcc", "profile": {"s": [0, 0], "v": [1, 2]}}}, r"strictly increasing"),
    ({"nominal": {"kind": "constant"}}, r"nominal.u: missing required key"),
    ({"nominal": {"kind": "full-throttle", "u": 3}}, r"nominal.u = 3: not a key of nominal kind 'full-throttle'"),
    ({"implementation": {"dt_c": 0.015}}, r"implementation.dt_c = 0.015: must be a whole multiple of dt"),
    ({"implementation": {"model": "exact"}}, r"implementation.model = \"exact\": must be one of"),
    ({"implementation": {"grade": {"s": [0], "phi": [5.0]}}}, r"radians, not percent"),
    ({"seed": -3}, r"seed = -3: must be an integer >= 0"),
    ({"config": {"name": "x", "sha256": "00", "text": "a"}}, r"config.sha256 = '00': does not match"),
])
def test_scenario_errors_name_key_value_and_rule(changes, pattern):
    with pytest.raises(ScenarioError, match=pattern):
        scenario_from_dict(_doc(**changes))


def test_invalid_json_and_missing_file(tmp_path):
    with pytest.raises(ScenarioError, match="not valid JSON"):
        parse_scenario("{", source="x.json")
    with pytest.raises(ScenarioError, match="no such scenario file"):
        load_scenario(tmp_path / "missing.json")
    assert issubclass(ScenarioError, ValueError)


def test_round_trip(tz):
    sc = Scenario(duration=8.0, dt=0.02, initial=InitialState(h=45.0, v=20.0, v1=19.0, s=3.0), seed=5,
                  lead=LeadProfile(segments=(LeadSegment(duration=3.0, a1=-2.0),), v1_max=32.0),
                  radar=RadarSpec(range=60.0, noise_h=0.5), v2x=V2XSpec(loss=0.2, latency=0.1, extrapolate=True),
                  cut_ins=(CutIn(t=2.0, gap=15.0, v=18.0, t_out=5.0), CutIn(t=1.0, margin=0.0, v=3.0)),
                  nominal=NominalSpec(kind=NominalKind.PCC, s=(0.0, 100.0), v=(10.0, 20.0), alpha_cc=0.5),
                  implementation=ImplementationSpec(dt_c=0.1, lag=0.2, model=TruckModel.FULL, grade_s=(0.0,), grade_phi=(0.01,)))
    text = scenario_to_json(sc)
    again = parse_scenario(text)
    assert again == sc
    assert scenario_to_dict(again) == json.loads(text)
    assert json.loads(text)["lead"]["v1_max"] == 32.0 and json.loads(text)["radar"]["range"] == 60.0


def test_documented_example_is_valid(hw):
    text = (ROOT / "docs" / "scenario-format.md").read_text(encoding="utf-8")
    block = re.search(r"```json\n(.*?)```", text, re.S).group(1)
    sc = parse_scenario(block, source="docs/scenario-format.md")
    res = simulate(hw, [sc], record=False)
    assert res.steps[0] == 1500
    assert np.isfinite(res.energy[0]) and res.energy[0] > 0
