"""Cross-check of the robust certificate (docs/implementation.md) with the closed loop (issue 16).

(a) Where the robust ``certify`` says ``certified`` (exact) for an implementation
    (``dt_c``, ``tau_a``, ``e_h``, ``e_v``, ``e_v1``, ``sigma_v2x``), ``stress`` with the same
    settings finds no checked sample with ``b < -eta - TOL_NUM``: the worst-case lead (hard
    braking to ``a1_min``, stop-and-go), initial states on the boundary ``b = 0``, a
    full-throttle nominal controller, and the measurement errors uniform in the box or
    adversarial (the worst corner per sample, or Hypothesis-chosen corner sequences).
(b) Where ``stress`` finds a violation, confirmed by an independent replay of the written
    scenario, the robust ``certify`` must not say ``certified``.

A certificate that the simulator refutes is a soundness bug: the test prints the violating
scenario (JSON, configuration embedded: ``cbfcert replay`` runs it) and fails.

The simulation models exactly what the claim assumes (verify/simulator.py): the command is
computed every ``dt_c`` (a multiple of the step ``DT``) from the state plus a bounded error
and held; the actuator ``a' = (c - a)/tau_a`` starts at the first command (``a(0) = c(0)``);
the V2X data is exactly ``sigma_v2x`` old (a packet every step, no loss); the saturation acts
at the true speed of the sample. Cut-ins are left out: a cut-in makes the state jump, so the
held command and the lagged acceleration come from before the jump, which the claim (one
preceding vehicle, continuous state) does not cover. A certificate for ``dt_c = 0``
(continuous time) is not cross-checked here: the simulation samples every step.

TOL_NUM, the numerical tolerance of the integrator: within a step the held command, the lag's
exponential and every vehicle's motion are integrated in closed form (exact stop and speed-cap
times; a lagged step in which the truck stops or starts is cut into 64 exact sub-steps, off by
at most about 2e-6 m per stop). What is left is float64 round-off on positions of at most a
few hundred metres over at most 400 steps (about 1e-11 m) and those stop sub-steps. The
samples are points of the continuous trajectory, which the claim covers at every time.
``TOL_NUM = 1e-4`` m is above both by a wide margin and far below every violation found
(``b = -3e-3`` m and beyond).

The default run is short (a few drawn implementations, small campaigns); the ``slow`` tests
search harder (``pytest -m slow``).
"""

from __future__ import annotations

import functools
from fractions import Fraction
from pathlib import Path

import pytest
from hypothesis import HealthCheck, event, given, note, settings
from hypothesis import strategies as st

from verify.config import config_with, load_config
from verify.engine import Verdict, certify
from verify.scenario import ErrorMode, parse_scenario, scenario_to_json
from verify.simulator import simulate
from verify.stress import StressOptions, run_stress

ROOT = Path(__file__).resolve().parents[2]
BASES = {
    "touching_zero": load_config(ROOT / "examples" / "touching_zero.toml"),
    "touching_zero_moving_lead": load_config(ROOT / "examples" / "touching_zero_moving_lead.toml"),
    "touching_zero_truck": load_config(ROOT / "examples" / "touching_zero_truck.toml"),
}

#: simulation step [s]; every period and delay drawn below is a multiple of it
DT = 0.05
#: numerical tolerance of the integrator [m] (module docstring)
TOL_NUM = 1e-4
#: scenario length [s]: long enough for braking to a stop from the top speed (32/3 s)
DURATION = 12.0

_NESTED = [h for h in HealthCheck if h.name in ("nested_given", "too_slow", "filter_too_much")]


@functools.lru_cache(maxsize=None)
def robust_result(name: str, items: tuple[tuple[str, str], ...]):
    """``(verdict, eta [m], config)`` of the robust certify of ``BASES[name]`` with ``items``."""
    cfg = config_with(BASES[name], **{k: Fraction(v) for k, v in items})
    res = certify(cfg, time_budget=60.0)
    eta = 0.0 if res.tolerance is None else float(res.tolerance / cfg.gamma)
    return res.verdict, eta, cfg


def _items(impl: dict[str, str]) -> tuple[tuple[str, str], ...]:
    return tuple(sorted(impl.items()))


def _campaign(cfg, *, mode: ErrorMode, seed: int, trials: int, tol: float, shrink: bool = False):
    options = StressOptions.from_implementation(
        cfg.implementation, dt=DT, duration=DURATION, trials=trials, seed=seed, error_mode=mode,
        tol=tol, cut_ins=False, shrink=shrink)
    return run_stress(cfg, options)


def _refuted(cfg, result) -> str:
    """The soundness-bug report: the violating scenario, replayable."""
    return (f"SOUNDNESS BUG: {cfg.name} with [implementation] {cfg.implementation.as_mapping()} is "
            f"certified, but the closed loop reaches b = {result.min_b!r} m.\nReproducer (cbfcert replay):\n"
            + scenario_to_json(result.scenario))


# multiples of DT, mostly inside what the moving-lead variant is certified for (dt_c <= 0.13 s,
# tau_a <= 0.0155 s at dt_c = 0.05 s, e_v <= 0.28 m/s, e_v1 <= 0.65 m/s; the benchmark's
# numbers), so that most drawn implementations are cross-checked
certifiable = st.fixed_dictionaries({
    "dt_c": st.sampled_from(["1/20", "1/20", "1/10"]),
    "tau_a": st.sampled_from(["0", "0", "0", "1/100"]),
    "e_h": st.sampled_from(["0", "1/2", "1"]),
    "e_v": st.sampled_from(["0", "1/20", "1/10"]),
    "e_v1": st.sampled_from(["0", "1/20", "1/10"]),
    "sigma_v2x": st.sampled_from(["0", "0", "1/20"]),
})


def _check_certified_survives(impl, mode, seed, trials, name="touching_zero_moving_lead"):
    verdict, eta, cfg = robust_result(name, _items(impl))
    event(f"robust verdict: {verdict.value}")
    note(f"implementation {impl}: {verdict.value}")
    if verdict is not Verdict.CERTIFIED:
        return
    result = _campaign(cfg, mode=mode, seed=seed, trials=trials, tol=eta + TOL_NUM, shrink=True)
    assert not result.violated, _refuted(cfg, result)
    assert result.min_b >= -eta - TOL_NUM


@given(impl=certifiable, mode=st.sampled_from([ErrorMode.UNIFORM, ErrorMode.WORST]), seed=st.integers(0, 2**16))
@settings(max_examples=3, deadline=None, suppress_health_check=_NESTED, derandomize=True)
def test_certified_implementation_survives_the_closed_loop(impl, mode, seed):
    """(a), short: a few implementations, 15 Hypothesis examples (batches of up to 8) each."""
    _check_certified_survives(impl, mode, seed, trials=15)


@pytest.mark.slow
@given(impl=certifiable, mode=st.sampled_from([ErrorMode.UNIFORM, ErrorMode.WORST]), seed=st.integers(0, 2**16))
@settings(max_examples=12, deadline=None, suppress_health_check=_NESTED)
def test_certified_implementation_survives_a_long_search(impl, mode, seed):
    """(a), long: 12 implementations, 200 Hypothesis examples (batches of up to 8) each."""
    _check_certified_survives(impl, mode, seed, trials=200)


# the heavy-truck variant under lag (lag window fixed at 0.5 s): certified up to tau_a = 0.8 s at
# dt_c = 0.1 s (the benchmark's numbers), with small sensor errors on top
certifiable_lag = st.fixed_dictionaries({
    "dt_c": st.sampled_from(["1/20", "1/10"]),
    "tau_a": st.sampled_from(["1/4", "1/2", "1/2", "4/5"]),
    "lag_window": st.just("1/2"),
    "e_h": st.sampled_from(["0", "0", "1/4"]),
    "e_v1": st.sampled_from(["0", "0", "1/50"]),
})


@given(impl=certifiable_lag, seed=st.integers(0, 2**16))
@settings(max_examples=2, deadline=None, suppress_health_check=_NESTED, derandomize=True)
def test_certified_lag_survives_the_closed_loop(impl, seed):
    """(a) under lag, short: the truck variant at 10 or 20 Hz with lags up to 0.8 s."""
    _check_certified_survives(impl, ErrorMode.WORST, seed, trials=15, name="touching_zero_truck")


@pytest.mark.slow
@given(impl=certifiable_lag, mode=st.sampled_from([ErrorMode.UNIFORM, ErrorMode.WORST]), seed=st.integers(0, 2**16))
@settings(max_examples=10, deadline=None, suppress_health_check=_NESTED)
def test_certified_lag_survives_a_long_search(impl, mode, seed):
    """(a) under lag, long: 10 implementations of the truck variant, 200 examples each."""
    _check_certified_survives(impl, mode, seed, trials=200, name="touching_zero_truck")


def test_the_documented_certified_settings_survive():
    """(a) at the settings docs/implementation.md reports certified: 10 Hz, no lag; and with
    sensor errors and V2X age (the worst corner per sample or corner sequences)."""
    for impl in ({"dt_c": "1/10"}, {"dt_c": "1/20", "e_h": "1/2", "e_v": "1/20", "e_v1": "1/20",
                                     "sigma_v2x": "1/20"}):
        verdict, eta, cfg = robust_result("touching_zero_moving_lead", _items(impl))
        assert verdict is Verdict.CERTIFIED, impl
        result = _campaign(cfg, mode=ErrorMode.WORST, seed=1, trials=20, tol=eta + TOL_NUM)
        assert not result.violated, _refuted(cfg, result)
    # the demonstration: the truck variant at 10 Hz with 0.5 s lag, and at its largest
    # certified lag 0.8 s (lag window 0.5 s)
    for impl in ({"dt_c": "1/10", "tau_a": "1/2", "lag_window": "1/2"},
                 {"dt_c": "1/10", "tau_a": "4/5", "lag_window": "1/2"}):
        verdict, eta, cfg = robust_result("touching_zero_truck", _items(impl))
        assert verdict is Verdict.CERTIFIED, impl
        result = _campaign(cfg, mode=ErrorMode.UNIFORM, seed=1, trials=30, tol=eta + TOL_NUM)
        assert not result.violated, _refuted(cfg, result)


# ---------------------------------------------------------------------------------------
# (b) a violation found by stress (confirmed by replay) -> not certified
# ---------------------------------------------------------------------------------------
def _check_violation_means_not_certified(name, impl, mode, seed, trials, *, drawn: bool = False):
    cfg = config_with(BASES[name], **{k: Fraction(v) for k, v in impl.items()})
    result = _campaign(cfg, mode=mode, seed=seed, trials=trials, tol=TOL_NUM)
    if drawn:
        event(f"stress: {'violation' if result.violated else 'none found'}")
    if not result.violated:
        return False
    # confirmed by replay: the written scenario, read back, simulated on its own
    again = parse_scenario(scenario_to_json(result.scenario))
    replay = simulate(again.config.load(), [again], record=False)
    assert bool(replay.violated[0]) and float(replay.min_b[0]) == result.min_b
    verdict, _, _ = robust_result(name, _items(impl))
    assert verdict is not Verdict.CERTIFIED, (
        f"SOUNDNESS BUG: {name} {impl} certified, refuted by\n{scenario_to_json(result.scenario)}")
    return True


@pytest.mark.parametrize("name, impl, mode", [
    # the example: 10 Hz with 0.5 s lag on the ideal-certified touching_zero
    ("touching_zero", {"dt_c": "1/10", "tau_a": "1/2"}, ErrorMode.UNIFORM),
    # margin 0 at standstill: an error on v lets the stopped truck creep
    ("touching_zero", {"e_v": "1/5"}, ErrorMode.WORST),
    # the moving-lead variant: a lead-speed error of 1 m/s, a speed error of 0.5 m/s, a 5 s lag
    ("touching_zero_moving_lead", {"e_v1": "1"}, ErrorMode.WORST),
    ("touching_zero_moving_lead", {"e_v": "1/2"}, ErrorMode.WORST),
    ("touching_zero_moving_lead", {"tau_a": "5"}, ErrorMode.UNIFORM),
])
def test_violation_found_means_not_certified(name, impl, mode):
    assert _check_violation_means_not_certified(name, impl, mode, seed=0, trials=200)


@pytest.mark.slow
def test_truck_violation_beyond_its_period_is_not_certified():
    """(b) on the heavy-truck variant at 0.5 s lag, beyond its certified period 0.13 s (benchmark:
    first violation found at 3.5 s; at 10 s the search finds one within a few examples). Slow only
    because the robust certify of so long a period takes about 10 s to give up."""
    assert _check_violation_means_not_certified(
        "touching_zero_truck", {"dt_c": "10", "tau_a": "1/2", "lag_window": "1/2"}, ErrorMode.UNIFORM,
        seed=0, trials=200)


violating = st.fixed_dictionaries({
    "dt_c": st.sampled_from(["0", "1/10", "1/2", "1"]),
    "tau_a": st.sampled_from(["0", "1/2", "2", "5"]),
    "e_v": st.sampled_from(["0", "1/5", "1/2", "1"]),
    "e_v1": st.sampled_from(["0", "1/2", "1"]),
    "sigma_v2x": st.sampled_from(["0", "1/10", "1/2"]),
})


@pytest.mark.slow
@given(name=st.sampled_from(sorted(BASES)), impl=violating,
       mode=st.sampled_from([ErrorMode.UNIFORM, ErrorMode.WORST]), seed=st.integers(0, 2**16))
@settings(max_examples=20, deadline=None, suppress_health_check=_NESTED)
def test_any_violation_found_means_not_certified(name, impl, mode, seed):
    _check_violation_means_not_certified(name, impl, mode, seed, trials=100, drawn=True)
