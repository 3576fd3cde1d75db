"""Unit tests of ``controllers``: the laws at their breakpoints, saturation, the filter,
the PCC profile, the truck model and energy, and the presets."""

from __future__ import annotations

import math
import tomllib
from fractions import Fraction

import numpy as np
import pytest
import sympy

import controllers
from controllers import (
    ActiveController,
    CCCParams,
    CCCVariant,
    ConfigError,
    InputLimits,
    LawPiece,
    PiecewiseLinearProfile,
    UnknownNameError,
    VehicleParams,
    acc_command,
    ccc_command,
    ccc_command_exact,
    ccc_law_pieces,
    drive_input,
    effective_input,
    effective_input_exact,
    energy,
    f1,
    f2,
    gain_A,
    gain_B,
    pcc_command,
    pcc_command_exact,
    preset_names,
    preset_path,
    range_policy,
    safety_filter,
    safety_filter_exact,
    saturate,
    saturate_exact,
    speed_policy,
    truck_acceleration,
    upper_limit,
)
from controllers.symbols import h as H, v as V, v1 as V1

F = Fraction
TRACK = dict(h_st=5, kappa=0.6, v_max=15, alpha=0.4, beta=0.5, alpha_cc=0.9, delta=20)


def track(variant: CCCVariant = CCCVariant.TAPERED) -> CCCParams:
    return CCCParams(variant=variant, **TRACK)  # h_go = 30, h_CC = 50


# ---------------------------------------------------------------------------------------
# range policy, speed policy, gains
# ---------------------------------------------------------------------------------------
def test_breakpoints_of_track_params():
    p = track()
    assert p.h_go == 30 and p.h_cc == 50


@pytest.mark.parametrize("variant", [CCCVariant.TAPERED, CCCVariant.PLAIN])
def test_range_policy_floored(variant):
    p = track(variant)
    h = np.array([0.0, 2.0, 5.0, 10.0, 30.0, 40.0, 1e6])
    np.testing.assert_allclose(range_policy(h, p), [0, 0, 0, 3, 15, 15, 15], atol=1e-12)


def test_range_policy_molnar_not_floored():
    p = track(CCCVariant.MOLNAR)
    h = np.array([0.0, 5.0, 10.0, 30.0, 40.0])
    np.testing.assert_allclose(range_policy(h, p), [-3, 0, 3, 15, 15], atol=1e-12)


def test_speed_policy():
    np.testing.assert_array_equal(speed_policy([0, 7, 15, 20], track()), [0, 7, 15, 15])


def test_gains_tapered_conventions():
    p = track()
    h = np.array([0.0, 30.0, 40.0, 50.0, 50.000001, 80.0])
    np.testing.assert_array_equal(gain_A(h, p), [0.4, 0.4, 0.4, 0.4, 0.9, 0.9])
    np.testing.assert_allclose(gain_B(h, p), [0.5, 0.5, 0.25, 0.0, 0.0, 0.0], atol=1e-12)


@pytest.mark.parametrize("variant", [CCCVariant.PLAIN, CCCVariant.MOLNAR])
def test_gains_constant_without_taper(variant):
    p = track(variant)
    h = np.array([0.0, 30.0, 50.0, 80.0])
    np.testing.assert_array_equal(gain_A(h, p), 0.4)
    np.testing.assert_array_equal(gain_B(h, p), 0.5)


# ---------------------------------------------------------------------------------------
# CCC / ACC law
# ---------------------------------------------------------------------------------------
def test_ccc_values_and_exact_at_breakpoints():
    p = track()
    # (h, v, v1) -> u by hand: A (V - v) + B (W - v)
    cases = {
        (F(0), F(5), F(7)): F(2, 5) * (0 - 5) + F(1, 2) * (7 - 5),
        (F(5), F(5), F(7)): F(2, 5) * (0 - 5) + F(1, 2) * (7 - 5),
        (F(30), F(5), F(20)): F(2, 5) * (15 - 5) + F(1, 2) * (15 - 5),
        (F(40), F(5), F(7)): F(2, 5) * (15 - 5) + F(1, 4) * (7 - 5),
        (F(50), F(5), F(7)): F(2, 5) * (15 - 5),  # the jump: A(h_CC) = alpha
        (F(60), F(5), F(7)): F(9, 10) * (15 - 5),
    }
    for (h, v, v1), u in cases.items():
        assert ccc_command_exact(p, h, v, v1) == u
        assert ccc_command(p, float(h), float(v), float(v1)) == pytest.approx(float(u), abs=1e-12)


def test_ccc_broadcasting_and_dtype():
    p = track()
    h = np.linspace(0, 80, 5).reshape(5, 1)
    v = np.array([0.0, 5.0, 10.0])
    out = ccc_command(p, h, v, 7)
    assert out.shape == (5, 3) and out.dtype == np.float64
    for i in range(5):
        for j in range(3):
            assert out[i, j] == pytest.approx(float(ccc_command_exact(p, h[i, 0], v[j], 7)))
    assert isinstance(ccc_command(p, 1, 2, 3), np.ndarray)


def test_acc_is_the_same_law():
    assert acc_command is ccc_command
    assert controllers.acc_command_exact is ccc_command_exact


# ---------------------------------------------------------------------------------------
# pieces
# ---------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "variant, n", [(CCCVariant.TAPERED, 7), (CCCVariant.PLAIN, 6), (CCCVariant.MOLNAR, 4)]
)
def test_piece_counts_and_form(variant, n):
    pieces = ccc_law_pieces(track(variant))
    assert len(pieces) == n
    assert len({p.label for p in pieces}) == n
    for p in pieces:
        assert isinstance(p, LawPiece) and p.meaning and p.label
        assert p.expr.free_symbols <= {H, V, V1}
        assert all(c.is_Rational for c in sympy.Poly(p.expr, H, V, V1).coeffs())
        for g in p.region:
            assert g.free_symbols <= {H, V1} and sympy.Poly(g, H, V1).total_degree() <= 1


def test_pieces_degenerate_band_and_zero_beta():
    p = CCCParams(**{**TRACK, "h_st": 0})
    assert not any(pc.label.startswith("h in [0, h_st]") for pc in ccc_law_pieces(p))
    p = CCCParams(**{**TRACK, "beta": 0}, variant=CCCVariant.PLAIN)
    pieces = ccc_law_pieces(p)
    assert len(pieces) == 3 and all(V1 not in pc.expr.free_symbols for pc in pieces)


def test_law_piece_rejects_non_polynomial():
    with pytest.raises(ConfigError):
        LawPiece(expr=sympy.sqrt(H), region=(H,), meaning="x", label="x")
    with pytest.raises(ConfigError):
        LawPiece(expr=H, region=(H * V1,), meaning="x", label="x")
    with pytest.raises(ConfigError):
        LawPiece(expr=H * sympy.Float(0.1), region=(H,), meaning="x", label="x")


@pytest.mark.parametrize("variant", list(CCCVariant), ids=lambda x: x.value)
def test_pieces_on_a_grid_through_every_breakpoint(variant):
    """Every grid point is covered; containing pieces give the law (both laws at h_CC)."""
    p = track(variant)
    pieces = ccc_law_pieces(p)
    hs = [F(0), F(1), F(5), F(9, 2), F(11, 2), F(17), F(30), F(31), F(40), F(50), F(101, 2), F(90)]
    for h in hs:
        for v1 in (F(0), F(7), F(15), F(20)):
            for v in (F(0), F(12)):
                inside = [pc for pc in pieces if pc.contains(h, v1)]
                assert inside
                vals = {pc.evaluate_exact(h, v, v1) for pc in inside}
                law = ccc_command_exact(p, h, v, v1)
                if variant is CCCVariant.TAPERED and h == p.h_cc:
                    assert vals == {F(2, 5) * (15 - v), F(9, 10) * (15 - v)}
                else:
                    assert vals == {law}


# ---------------------------------------------------------------------------------------
# saturation
# ---------------------------------------------------------------------------------------
LIM = InputLimits()  # u_low 4, u_up 2, P 93 kW, m_eff 9157 kg


def test_upper_limit_power_term():
    v_p = float(LIM.v_power)  # 5.078 m/s
    up = upper_limit([-1.0, 0.0, 1.0, v_p, 10.0], LIM)
    np.testing.assert_allclose(up, [2, 2, 2, 2, 93000 / 9157 / 10])


def test_saturate_and_effective_input():
    np.testing.assert_allclose(saturate([-10, -1, 5, 5], [1, 1, 1, 20], LIM),
                               [-4, -1, 2, 93000 / 9157 / 20])
    np.testing.assert_array_equal(effective_input([-3.0, -3.0, 1.0], [0.0, 0.5, 0.0], LIM),
                                  [0.0, -3.0, 1.0])
    assert effective_input_exact(-3, 0, LIM) == 0
    assert saturate_exact(5, 20, LIM) == F(93000, 9157 * 20)


def test_no_limits():
    free = InputLimits(u_low=None, u_up=None, max_power=None)
    np.testing.assert_array_equal(saturate([-100.0, 100.0], [0.0, 30.0], free), [-100, 100])
    assert np.all(np.isinf(upper_limit([0.0, 10.0], free)))
    only_power = InputLimits(u_up=None)
    assert upper_limit(0.0, only_power) == np.inf  # no power term at standstill
    assert saturate_exact(50, 0, only_power) == 50


def test_saturate_no_warnings_at_zero_speed():
    # pytest turns warnings into errors: the power term must not divide by zero
    saturate(np.ones(3), np.zeros(3), LIM)


# ---------------------------------------------------------------------------------------
# safety filter
# ---------------------------------------------------------------------------------------
def test_active_controller_codes():
    assert [c.code for c in ActiveController] == [0, 1, 2]
    assert [c.value for c in ActiveController] == ["ACC", "CCC", "PCC"]
    assert ActiveController.from_code(2) is ActiveController.PCC
    with pytest.raises(ConfigError):
        ActiveController.from_code(3)


def test_safety_filter_examples():
    u, a = safety_filter([1.0, -5.0, 3.0, 0.5], [2.0, 0.0, 3.0, 0.5], [0.0, 1.0, 3.0, 0.5],
                         [10.0, 10.0, 10.0, 10.0], LIM)
    np.testing.assert_allclose(u, [0.0, -4.0, 93000 / 9157 / 10, 0.5])
    np.testing.assert_array_equal(a, [2, 0, 0, 0])  # ties -> ACC
    assert a.dtype == np.int8


def test_safety_filter_absent_controllers():
    u, a = safety_filter(None, [1.0, -1.0], [0.5, 0.5], 1.0, LIM)
    np.testing.assert_array_equal(u, [0.5, -1.0])
    np.testing.assert_array_equal(a, [2, 1])
    u, a = safety_filter(None, None, 5.0, 1.0, LIM)
    assert u == 2.0 and a == 2
    assert safety_filter_exact(None, 1, 1, 1, LIM) == (1, ActiveController.CCC)
    with pytest.raises(ConfigError):
        safety_filter(None, None, None, 1.0, LIM)
    with pytest.raises(ConfigError):
        safety_filter_exact(None, None, None, 1, LIM)


def test_safety_filter_passes_pcc_when_smallest():
    u, a = safety_filter_exact(1, F(1, 2), F(1, 4), 3, LIM)
    assert (u, a) == (F(1, 4), ActiveController.PCC)


# ---------------------------------------------------------------------------------------
# PCC
# ---------------------------------------------------------------------------------------
def test_pcc_command():
    np.testing.assert_allclose(pcc_command([10.0, 12.0], 11.0, F(9, 10)), [-0.9, 0.9])
    assert pcc_command_exact(12, 11, "0.9") == F(9, 10)


def test_profile_interpolation_and_clamping():
    prof = PiecewiseLinearProfile(s=[0.0, 100.0, 200.0], v=[10.0, 20.0, 10.0])
    np.testing.assert_allclose(prof([-5.0, 0.0, 50.0, 150.0, 250.0]), [10, 10, 15, 15, 10])
    assert prof(50.0).shape == ()
    with pytest.raises(ValueError):
        prof.s[0] = 3.0  # read-only copy
    const = PiecewiseLinearProfile.constant(25)
    np.testing.assert_array_equal(const([0.0, 1e4]), [25.0, 25.0])
    assert prof == PiecewiseLinearProfile(s=[0, 100, 200], v=[10, 20, 10])


@pytest.mark.parametrize(
    "s, v",
    [([0.0, 0.0], [1.0, 2.0]), ([1.0, 0.0], [1.0, 2.0]), ([0.0, 1.0], [1.0]), ([], []),
     ([0.0, np.nan], [1.0, 1.0]), ([0.0, 1.0], [1.0, -1.0])],
)
def test_profile_validation(s, v):
    with pytest.raises(ConfigError):
        PiecewiseLinearProfile(s=s, v=v)


# ---------------------------------------------------------------------------------------
# truck model and energy
# ---------------------------------------------------------------------------------------
VEH = VehicleParams()
MG = 9000 * 9.81 / 9157
K = 3.84 / 9157


def test_resistances():
    assert f1(0.0, VEH) == pytest.approx(MG * 0.006)
    phi = 0.03
    assert f1(phi, VEH) == pytest.approx(MG * (math.sin(phi) + 0.006 * math.cos(phi)))
    assert f2(20.0, VEH) == pytest.approx(K * 400)
    assert f1(0.0) == f1(0.0, VEH)  # default truck = tab:truckparameters


def test_truck_acceleration_and_drive_input_inverse():
    u_hat = np.array([-2.0, 0.0, 0.3, 1.5])
    v = np.array([5.0, 10.0, 20.0, 30.0])
    phi = np.array([0.0, 0.02, -0.01, 0.05])
    vdot = truck_acceleration(u_hat, v, phi, VEH)
    np.testing.assert_allclose(drive_input(vdot, v, phi, VEH), np.maximum(u_hat, 0), atol=1e-12)


def test_energy_flat_constant_speed():
    t = np.linspace(0.0, 100.0, 11)
    v = np.full_like(t, 20.0)
    w = energy(t, v, np.zeros_like(t), 0.0, VEH)
    np.testing.assert_allclose(w, (MG * 0.006 + K * 400) * 20 * t)
    # without rolling resistance only the drag remains: w = f2(v) v t
    no_roll = VehicleParams(rolling_resistance=0)
    w = energy(t, v, np.zeros_like(t), np.zeros_like(t), no_roll)
    np.testing.assert_allclose(w, f2(20.0, no_roll) * 20 * t)


def test_energy_constant_acceleration_closed_form():
    a, v0, T = 0.5, 5.0, 30.0
    t = np.linspace(0.0, T, 30001)
    v = v0 + a * t
    w = energy(t, v, np.full_like(t, a), 0.0, VEH)
    c0 = MG * 0.006
    vt = v0 + a * T
    exact = (a + c0) * (vt**2 - v0**2) / (2 * a) + K * (vt**4 - v0**4) / (4 * a)
    assert w[-1] == pytest.approx(exact, rel=1e-7)
    assert w[0] == 0 and np.all(np.diff(w) >= 0)
    # frictionless: the energy is the kinetic energy gained per unit mass
    ideal = VehicleParams(rolling_resistance=0, air_drag=0)
    w = energy(t, v, np.full_like(t, a), 0.0, ideal)
    np.testing.assert_allclose(w, (v**2 - v0**2) / 2, rtol=1e-9, atol=1e-9)


def test_energy_braking_and_downhill_is_free():
    t = np.linspace(0.0, 10.0, 101)
    v = 20.0 - t
    assert energy(t, v, np.full_like(t, -1.0), 0.0, VEH)[-1] == 0.0
    assert energy(t, np.full_like(t, 20.0), np.zeros_like(t), -0.1, VEH)[-1] == 0.0


def test_energy_validation():
    with pytest.raises(ConfigError):
        energy([0.0, 2.0, 1.0], [1.0, 1.0, 1.0], [0.0, 0.0, 0.0], 0.0)
    with pytest.raises(ConfigError):
        energy([0.0, 1.0], [1.0, 1.0, 1.0], [0.0, 0.0, 0.0], 0.0)
    with pytest.raises(ConfigError):
        energy(np.zeros((2, 2)), 1.0, 0.0, 0.0)


# ---------------------------------------------------------------------------------------
# presets
# ---------------------------------------------------------------------------------------
SCHEMA = {
    "vehicle": {"mass", "effective_mass", "tire_radius", "rolling_resistance", "air_drag", "gravity"},
    "limits": {"max_decel", "max_accel", "max_power"},
    "ccc": {"variant", "h_st", "kappa", "v_max", "alpha", "beta", "alpha_cc", "delta"},
    "rho": {"model", "d0", "tau", "a_e", "a_l"},
    "domain": {"v", "v1", "a1", "closing_max"},
    "cbf": {"gamma"},
    "pcc": {"v_min", "u_dr_max", "u_br_max"},
}
PAPER = {
    "track": dict(ccc=dict(h_st=5, kappa=F(3, 5), v_max=15, alpha=F(2, 5), beta=F(1, 2),
                           alpha_cc=F(9, 10), delta=20),
                  limits=dict(max_decel=4, max_accel=2, max_power=93000),
                  rho=dict(d0=3, tau=F(3, 5), a_e=4, a_l=4),
                  domain=dict(v=[0, 15], v1=[0, 15], a1=[-4, 2]),
                  pcc=dict(v_min=F(5, 2), u_dr_max=2, u_br_max=4)),
    "highway": dict(ccc=dict(h_st=5, kappa=F(4, 5), v_max=32, alpha=F(1, 5), beta=F(1, 2),
                             alpha_cc=F(7, 10), delta=20),
                    limits=dict(max_decel=3, max_accel=2, max_power=93000),
                    rho=dict(d0=3, tau=F(1, 2), a_e=3, a_l=3),
                    domain=dict(v=[0, 32], v1=[0, 32], a1=[-3, 2]),
                    pcc=dict(v_min=25, u_dr_max=2, u_br_max=3)),
}


def _load(name):
    with preset_path(name).open("rb") as fh:
        return tomllib.load(fh)


def test_preset_names_and_paths():
    assert preset_names() == ["highway", "track"]
    for n in preset_names():
        assert preset_path(n).is_file()
        assert preset_path(n + ".toml") == preset_path(n)


def test_preset_typo_suggests():
    with pytest.raises(UnknownNameError, match="did you mean 'highway'"):
        preset_path("higway")
    with pytest.raises(KeyError):
        preset_path("nowhere")


@pytest.mark.parametrize("name", ["track", "highway"])
def test_preset_schema_and_paper_values(name):
    doc = _load(name)
    assert doc["name"] == name
    assert set(doc) - {"name"} <= set(SCHEMA)
    for table, keys in SCHEMA.items():
        assert set(doc.get(table, {})) <= keys, table
    for table, values in PAPER[name].items():
        for key, expected in values.items():
            got = doc[table][key]
            if isinstance(expected, list):
                assert [F(str(x)) for x in got] == expected, (table, key)
            else:
                assert controllers.to_fraction(got) == expected, (table, key)
    assert doc["rho"]["model"] == "braking"
    assert doc["cbf"]["gamma"] == 0.5
    lo, hi = doc["domain"]["a1"]
    assert lo <= 0 <= hi
    # the tables build the parameter objects
    ccc = CCCParams(**doc["ccc"])
    veh = VehicleParams(**doc["vehicle"])
    assert veh == VehicleParams()  # tab:truckparameters
    lim = doc["limits"]
    InputLimits(u_low=lim["max_decel"], u_up=lim["max_accel"], max_power=lim["max_power"],
                effective_mass=veh.effective_mass)
    assert ccc.variant is CCCVariant.TAPERED
    assert doc["domain"]["v"][1] == ccc.v_max
