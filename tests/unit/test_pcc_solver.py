"""The PCC speed-profile solver: the optimum satisfies the transcription, monotone
convexification, no drive/brake overlap, infeasibility proofs, input checks, CSV export.

Short sub-routes keep every solve in the tens of milliseconds.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from controllers.errors import ConfigError, SolverError
from controllers.pcc_law import PiecewiseLinearProfile
from controllers.pcc_solver import (OVERLAP_TOL, PCCProblem, PCCSolution, PCCStatus, solve_pcc,
                                    write_profile_csv)
from controllers.route import Route
from controllers.routes import load_bundled_route
from controllers.vehicle import VehicleParams

VEHICLE = VehicleParams()
TRACK = dict(u_dr_max=2, u_br_max=4, p_max=93000, v0=2.5, vf=2.5)  # tab:NPG_parameters


@pytest.fixture(scope="module")
def sub_track() -> Route:
    """500 m of the bundled track (200 intervals): a start from 2.5 m/s and a sharp turn."""
    return load_bundled_route("track").sub_route(0, 500)


@pytest.fixture(scope="module")
def problem(sub_track: Route) -> PCCProblem:
    return PCCProblem(sub_track, VEHICLE, **TRACK)


@pytest.fixture(scope="module")
def t_least(problem: PCCProblem) -> float:
    t = problem.minimum_time_value()
    assert t is not None
    return t


def check_solution(problem: PCCProblem, sol: PCCSolution) -> None:
    """Every discretised constraint holds to solver tolerance."""
    assert sol.feasible and sol.status is PCCStatus.OPTIMAL
    E = sol.v ** 2 / 2
    viol = problem.violations(E, sol.u_dr, sol.u_br, sol.t_max)
    assert viol["dynamics"] < 1e-9, viol
    assert viol["speed"] < 1e-5 and viol["boundary"] < 1e-5, viol
    assert viol["u_dr"] < 1e-9 and viol["u_br"] < 1e-9, viol
    assert viol["power"] < 1e-7, viol
    assert viol["time"] <= 1e-6 * sol.t_max, viol
    assert viol["overlap"] == 0.0  # cancelled: u_dr * u_br == 0 exactly
    assert sol.overlap_max <= OVERLAP_TOL  # and the raw solver output had none either
    assert sol.energy == pytest.approx(float(problem.ds @ sol.u_dr), rel=1e-12)
    assert sol.travel_time == pytest.approx(problem.travel_time(E), rel=1e-12)
    assert sol.travel_time <= sol.t_max * (1 + 1e-7)
    hist = np.array(sol.history)
    assert np.all(np.diff(hist) <= 1e-9 * hist[0]), hist  # cost never increases


@pytest.mark.parametrize("factor", [1.02, 1.1, 1.4])
def test_optimum_satisfies_the_transcription(problem: PCCProblem, t_least: float,
                                             factor: float) -> None:
    sol = problem.solve(factor * t_least)
    check_solution(problem, sol)
    assert sol.s.shape == sol.v.shape == (problem.N + 1,)
    assert sol.u_dr.shape == sol.u_br.shape == (problem.N,)
    assert "never overlap" in sol.message


def test_power_limit_binds_and_tangents_are_conservative(problem: PCCProblem,
                                                         t_least: float) -> None:
    sol = problem.solve(1.02 * t_least)
    E_mid = 0.5 * (sol.v[:-1] ** 2 + sol.v[1:] ** 2) / 2
    slack = problem.g(E_mid) - sol.u_dr
    assert slack.min() > -1e-9  # the true power limit holds
    assert slack.min() < 1e-3  # ... and binds somewhere, so convexification matters


def test_solve_pcc_matches_problem_solve(sub_track: Route, problem: PCCProblem,
                                         t_least: float) -> None:
    sol = solve_pcc(sub_track, VEHICLE, t_max=1.1 * t_least, **TRACK)
    ref = problem.solve(1.1 * t_least)
    assert sol.energy == pytest.approx(ref.energy, rel=1e-6)


def test_time_budget_trades_against_energy(problem: PCCProblem, t_least: float) -> None:
    energies = [problem.solve(f * t_least).energy for f in (1.01, 1.05, 1.2, 1.5)]
    assert all(b <= a * (1 + 1e-7) for a, b in zip(energies, energies[1:])), energies
    assert energies[-1] < 0.8 * energies[0]


def test_least_time_budget_returns_the_fastest_profile(problem: PCCProblem,
                                                       t_least: float) -> None:
    sol = problem.solve(t_least)
    assert sol.feasible
    assert sol.travel_time <= t_least * (1 + 1e-6)


def test_impossible_budget_is_proven_infeasible(problem: PCCProblem, t_least: float) -> None:
    lower = problem.minimum_time_lower_bound()
    assert lower is not None and lower <= t_least * (1 + 1e-6)
    sol = problem.solve(0.9 * lower)
    assert not sol.feasible and sol.status is PCCStatus.INFEASIBLE
    assert f"no speed profile meets t_max = {0.9 * lower:.6g} s with P = 93000 W" in sol.message
    assert f"the least feasible t_max is about {t_least:.6g} s" in sol.message
    assert sol.t_min == pytest.approx(t_least) and sol.t_min_lower == pytest.approx(lower)
    assert sol.v.size == problem.N + 1  # the fastest profile, for plotting


def test_no_false_proof_between_the_bounds(problem: PCCProblem, t_least: float) -> None:
    lower = problem.minimum_time_lower_bound()
    sol = problem.solve(0.5 * (lower + t_least))
    assert sol.status is not PCCStatus.INFEASIBLE  # lower bound <= t_max: no proof claimed
    if not sol.feasible:
        assert sol.status is PCCStatus.UNDECIDED and "not proven" in sol.message


def test_speed_limits_impossible_for_any_budget() -> None:
    s = np.arange(0.0, 1001.0, 10.0)
    steep = Route(s=s, elevation=0.05 * s, v_max=np.full(s.size, 22.0),
                  v_min=np.full(s.size, 20.0), name="wall")
    prob = PCCProblem(steep, VEHICLE, u_dr_max=2, u_br_max=4, p_max=93000, v0=21, vf=21)
    sol = prob.solve(100.0)
    assert sol.status is PCCStatus.INFEASIBLE
    assert "for any t_max" in sol.message and "'wall'" in sol.message
    assert sol.v.size == 0 and np.isnan(sol.energy)
    with pytest.raises(SolverError, match="no speed profile"):
        sol.v_pcc(1.0)


def test_without_power_limit_one_conic_solve(sub_track: Route) -> None:
    prob = PCCProblem(sub_track, VEHICLE, u_dr_max=2, u_br_max=4, p_max=None, v0=2.5, vf=2.5)
    t = prob.minimum_time_value()
    sol = prob.solve(1.1 * t)
    check_solution(prob, sol)
    assert len(sol.history) == 1


def test_stored_problem_reuses_its_compilation(problem: PCCProblem, t_least: float) -> None:
    n = problem.subproblems
    sol = problem.solve(1.3 * t_least)
    assert sol.iterations == problem.subproblems - n <= 4


# ---------------------------------------------------------------------------- inputs
@pytest.mark.parametrize("kw, needle", [
    (dict(v0=20.0), "v0 = 20.0: must lie within the speed limits at s = 0.0 m"),
    (dict(vf=1.0), "vf = 1.0: must lie within"),
    (dict(v0=-1.0), "v0 = -1.0: must be a finite number > 0"),
    (dict(u_dr_max=0), "u_dr_max = 0: must be > 0"),
    (dict(p_max=-5), "p_max = -5"),
    (dict(v_min=30.0), "v_min = 30.0: must be <= v_max"),
])
def test_bad_parameters(sub_track: Route, kw: dict, needle: str) -> None:
    args = {**TRACK, **kw}
    with pytest.raises(ConfigError) as info:
        PCCProblem(sub_track, VEHICLE, **args)
    assert needle in str(info.value)


def test_positive_v_min_is_required() -> None:
    s = np.arange(0.0, 100.0, 10.0)
    r = Route(s=s, elevation=np.zeros(s.size), v_max=np.full(s.size, 10.0), name="flat")
    with pytest.raises(ConfigError, match=r"v_min = 0.0 at s = 0.0 m: must be > 0.*\[pcc\] v_min"):
        PCCProblem(r, VEHICLE, u_dr_max=2, u_br_max=4, p_max=93000, v0=5, vf=5)
    sol = solve_pcc(r, VEHICLE, u_dr_max=2, u_br_max=4, p_max=93000, v0=5, vf=5, v_min=1.0,
                    t_max=30.0)
    assert sol.feasible


def test_bad_budget(problem: PCCProblem) -> None:
    with pytest.raises(ConfigError, match="t_max = 0.0: must be a finite number > 0"):
        problem.solve(0.0)


# ---------------------------------------------------------------------------- export
def test_profile_csv_and_interpolation(tmp_path: Path, problem: PCCProblem,
                                       t_least: float) -> None:
    sol = problem.solve(1.1 * t_least)
    path = write_profile_csv(sol, tmp_path / "profile.csv")
    lines = path.read_text().splitlines()
    assert lines[0].startswith("#") and "s,v,u_dr,u_br" in lines
    rows = [ln for ln in lines if not ln.startswith("#")]
    assert rows[0] == "s,v,u_dr,u_br" and len(rows) == problem.N + 2
    arr = np.array([[float(x) for x in ln.split(",")] for ln in rows[1:]])
    data = {k: arr[:, i] for i, k in enumerate(rows[0].split(","))}
    np.testing.assert_allclose(data["s"], sol.s)
    np.testing.assert_allclose(data["v"], sol.v, rtol=1e-8)
    np.testing.assert_allclose(data["u_dr"][:-1], sol.u_dr, rtol=1e-8, atol=1e-15)
    np.testing.assert_allclose(data["u_br"][:-1], sol.u_br, rtol=1e-8, atol=1e-15)
    profile = PiecewiseLinearProfile(s=sol.s, v=sol.v)
    q = np.linspace(0, sol.s[-1], 37)
    np.testing.assert_allclose(profile(q), sol.v_pcc(q))


def test_backends_agree(sub_track: Route, problem: PCCProblem, t_least: float) -> None:
    """The cvxpy (DPP) model and the directly assembled conic program are the same problem."""
    assert problem.backend == "clarabel"
    ref = PCCProblem(sub_track, VEHICLE, backend="cvxpy", **TRACK)
    assert ref.minimum_time_value() == pytest.approx(t_least, rel=1e-7)
    for factor in (1.03, 1.3):
        a, b = problem.solve(factor * t_least), ref.solve(factor * t_least)
        check_solution(ref, b)
        assert a.energy == pytest.approx(b.energy, rel=1e-7)
        np.testing.assert_allclose(a.v, b.v, rtol=1e-5)
    assert ref.minimum_time_lower_bound() == pytest.approx(problem.minimum_time_lower_bound(),
                                                           rel=1e-7)
    with pytest.raises(ConfigError, match="backend = 'mosek'"):
        PCCProblem(sub_track, VEHICLE, backend="mosek", **TRACK)
