"""Properties of the PCC speed-profile solver (Hypothesis).

* the tangent of the power limit lies below it and the chord above it (why every
  iterate is feasible and why the relaxation proves infeasibility);
* the optimal energy is non-increasing in the travel-time budget;
* on random short routes the solution satisfies every discretised constraint and the
  travel-time bounds are ordered: relaxation bound <= least time found <= T <= t_max.

Solves are on short routes (<= 240 intervals) and the example counts are small, so the
module runs in a few seconds.
"""

from __future__ import annotations

import functools

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from controllers.pcc_solver import PCCProblem, PCCStatus, power_chord, power_tangent
from controllers.route import Route
from controllers.routes import load_bundled_route
from controllers.vehicle import VehicleParams

VEHICLE = VehicleParams()
P_PER_MASS = 93000 / 9157  # P/m_eff [m^2/s^3]


@functools.lru_cache(maxsize=1)
def track_problem() -> tuple[PCCProblem, float]:
    """600 m of the track (240 intervals) around a sharp turn, downhill; compiled once."""
    route = load_bundled_route("track").sub_route(1800, 2400)
    prob = PCCProblem(route, VEHICLE, u_dr_max=2, u_br_max=4, p_max=93000, v0=8.0, vf=8.0,
                      v_min=2.5)
    t = prob.minimum_time_value()
    assert t is not None
    return prob, t


energies_ = st.floats(min_value=0.5, max_value=600.0, allow_nan=False)


@settings(max_examples=200)
@given(at=energies_, e=energies_, other=energies_)
def test_tangent_below_chord_above_the_power_limit(at: float, e: float, other: float) -> None:
    g = P_PER_MASS / np.sqrt(2 * e)
    a, b = power_tangent(P_PER_MASS, np.array([at]))
    assert a[0] + b[0] * e <= g * (1 + 1e-12) + 1e-12  # inner approximation
    lo, hi = min(at, other), max(at, other)
    if lo <= e <= hi:
        a, b = power_chord(P_PER_MASS, np.array([lo]), np.array([hi]))
        assert a[0] + b[0] * e >= g * (1 - 1e-12) - 1e-12  # relaxation


@settings(max_examples=8)
@given(st.lists(st.floats(min_value=1.0, max_value=1.6, allow_nan=False), min_size=2,
                max_size=3, unique=True))
def test_energy_is_non_increasing_in_the_time_budget(factors: list[float]) -> None:
    prob, t_least = track_problem()
    sols = [prob.solve(f * t_least) for f in sorted(factors)]
    assert all(s.feasible for s in sols)
    energies = [s.energy for s in sols]
    for tighter, looser in zip(energies, energies[1:]):
        assert looser <= tighter * (1 + 1e-6) + 1e-9, energies


@st.composite
def short_routes(draw: st.DrawFn) -> Route:
    """100 intervals of 5 m: smooth hills (grades up to ~6 %) and a dip in v_max."""
    s = np.arange(0.0, 501.0, 5.0)
    x = s / s[-1]
    amp1 = draw(st.floats(-8.0, 8.0))
    amp2 = draw(st.floats(-3.0, 3.0))
    elevation = 100 + amp1 * np.sin(np.pi * x) + amp2 * np.sin(3 * np.pi * x)
    v_top = draw(st.floats(8.0, 25.0))
    dip_at = draw(st.floats(0.2, 0.8))
    dip = draw(st.floats(0.0, 0.5))
    v_max = v_top * (1 - dip * np.exp(-0.5 * ((x - dip_at) / 0.05) ** 2))
    return Route(s=s, elevation=elevation, v_max=v_max, v_min=np.full(s.size, 2.0),
                 name="random")


@settings(max_examples=6)
@given(route=short_routes(), factor=st.floats(1.0, 1.5), v0=st.floats(2.0, 8.0),
       vf=st.floats(2.0, 8.0))
def test_random_routes_solution_satisfies_the_transcription(route: Route, factor: float,
                                                             v0: float, vf: float) -> None:
    prob = PCCProblem(route, VEHICLE, u_dr_max=2, u_br_max=4, p_max=93000, v0=v0, vf=vf)
    t_least = prob.minimum_time_value()
    lower = prob.minimum_time_lower_bound()
    assert t_least is not None and lower is not None
    assert lower <= t_least * (1 + 1e-6)
    sol = prob.solve(factor * t_least)
    assert sol.status is PCCStatus.OPTIMAL
    viol = prob.violations(sol.v ** 2 / 2, sol.u_dr, sol.u_br, sol.t_max)
    assert viol["dynamics"] < 1e-9
    assert max(viol["speed"], viol["boundary"]) < 1e-5
    assert max(viol["u_dr"], viol["u_br"], viol["power"]) < 1e-7
    assert viol["time"] <= 1e-6 * sol.t_max and viol["overlap"] == 0.0
    assert lower <= sol.travel_time * (1 + 1e-6)
    hist = np.array(sol.history)
    assert np.all(np.diff(hist) <= 1e-9 * max(1.0, hist[0]))
    # a budget below the proven bound is always refuted, never "undecided"
    assert prob.solve(0.95 * lower).status is PCCStatus.INFEASIBLE
