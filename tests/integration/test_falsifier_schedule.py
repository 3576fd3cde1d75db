"""The default (first-confirmed) schedule of ``certify`` (issue 14's adaptive sample budget).

The coarse sub-grid runs first; the provers run next when it shows no negative float margin;
the dense grid, the breakpoint states, the random and refinement stages run only when some
piece is not proven. What must hold whatever the schedule: the coarse and the dense grid
together evaluate exactly the dense grid, a certified run paid the coarse grid only, every
falsified answer carries an exact counterexample and its certificate verifies, and a miss of
the coarse grid changes which stage answers, never the verdict.
"""

from __future__ import annotations

import math
from pathlib import Path
from unittest import mock

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

import verify.falsifier as falsifier
from verify.certificate import certificate_from_result
from verify.checker import verify_certificate
from verify.config import load_config, parse_config
from verify.engine import Verdict, certify
from verify.falsifier import Search, exact_margin
from verify.pieces import build_pieces

ROOT = Path(__file__).resolve().parents[2]
CONFIGS = {name: load_config(path) for name, path in {
    "track": ROOT / "controllers" / "presets" / "track.toml",
    "highway": ROOT / "controllers" / "presets" / "highway.toml",
    "touching_zero": ROOT / "examples" / "touching_zero.toml",
    "molnar_chart": ROOT / "examples" / "molnar_chart.toml",
    "molnar_tolerance": ROOT / "examples" / "molnar_tolerance.toml",
    "ttc": ROOT / "examples" / "ttc.toml",
}.items()}
B_MAX = {name: float(build_pieces(cfg).b_max) for name, cfg in CONFIGS.items()}


def _coarse_states(name: str) -> int:
    s = Search(CONFIGS[name], b_max=B_MAX[name])
    s.coarse()
    return s.total


@settings(max_examples=60, deadline=None)
@given(name=st.sampled_from(sorted(CONFIGS)), n_grid=st.integers(2, 24), n_coarse=st.integers(2, 30))
def test_coarse_then_the_dense_stages_evaluate_the_quick_states_once(name, n_grid, n_coarse):
    """coarse() + grid() + breakpoints() evaluate the states of quick() once: the same count,
    and the same least float margins (bit for bit)."""
    cfg, b_max = CONFIGS[name], B_MAX[name]
    split = Search(cfg, b_max=b_max, n_grid=n_grid, n_coarse=n_coarse)
    split.coarse()
    split.grid()
    split.breakpoints()
    whole = Search(cfg, b_max=b_max, n_grid=n_grid)
    whole.quick()
    assert split.total == whole.total
    # each keeps the 16 least margins per a1 end and per evaluation, so both hold the 16 least overall
    least = min(16, len(whole.worst))
    assert [w[0] for w in sorted(split.worst)[:least]] == [w[0] for w in sorted(whole.worst)[:least]]
    assert (math.isnan(split.min_margin) and math.isnan(whole.min_margin)) or split.min_margin == whole.min_margin


def test_coarse_then_rest_samples_the_states_of_the_whole_search():
    cfg, b_max = CONFIGS["track"], B_MAX["track"]
    staged = Search(cfg, b_max=b_max)
    staged.coarse()
    staged.grid()
    staged.breakpoints()
    cx = staged.finish()
    whole = Search(cfg, b_max=b_max)
    whole.quick()
    cx_whole = whole.finish()
    assert staged.total == whole.total
    assert cx is not None and cx_whole is not None and cx.margin < 0 and cx_whole.margin < 0


def test_stages_run_once_and_the_coarse_grid_first():
    cfg, b_max = CONFIGS["touching_zero"], B_MAX["touching_zero"]
    s = Search(cfg, b_max=b_max)
    s.grid()
    with pytest.raises(RuntimeError):
        s.coarse()
    with pytest.raises(RuntimeError):
        s.grid()
    s.breakpoints()
    with pytest.raises(RuntimeError):
        s.breakpoints()
    with pytest.raises(ValueError, match="n_coarse = 1"):
        Search(cfg, b_max=b_max, n_coarse=1)


@pytest.mark.parametrize("name", ["touching_zero", "molnar_chart"])
def test_a_certified_run_samples_the_coarse_stage_only(name):
    res = certify(CONFIGS[name], time_budget=60)
    assert res.verdict is Verdict.CERTIFIED
    assert res.falsifier.states == _coarse_states(name)
    dense = Search(CONFIGS[name], b_max=B_MAX[name])
    dense.quick()
    assert res.falsifier.states < dense.total


@pytest.mark.parametrize("name", ["track", "highway", "molnar_tolerance", "ttc"])
def test_a_falsified_preset_is_answered_by_the_coarse_stage(name):
    cfg = CONFIGS[name]
    res = certify(cfg, time_budget=60)
    assert res.verdict is Verdict.FALSIFIED and "provers" not in res.timings
    assert res.falsifier.states == _coarse_states(name)
    cx = res.counterexample
    assert exact_margin(cfg, cx.h, cx.v, cx.v1, cx.a1).margin == cx.margin < 0
    assert verify_certificate(certificate_from_result(res)).ok


#: braking rho below its threshold (tau = 1.0) under a narrow closing bound: falsified, but no
#: sampled state of the coarse or the dense grid shows it (the benchmark's narrow/braking tau=1.0)
NARROW_BRAKING = """name = "narrow_braking"
[rho]
model = "braking"
d0 = 2.0
tau = 1.0
a_e = 3.0
a_l = 3.0
[limits]
max_decel = 3.0
max_accel = 2.0
max_power = 93000.0
[ccc]
variant = "tapered"
h_st = 5.0
kappa = 0.4
v_max = 32.0
alpha = 0.4
beta = 0.3
alpha_cc = 0.7
delta = 20.0
[domain]
v = [0.0, 32.0]
v1 = [0.0, 32.0]
a1 = [-3.0, 2.0]
closing_max = 0.5
[cbf]
gamma = 0.5
"""


def test_a_coarse_miss_is_answered_by_a_prover_and_verifies():
    """The coarse stage shows no negative margin: the provers run, and their exactly confirmed
    candidate is the answer (the dense stages never ran)."""
    cfg = parse_config(NARROW_BRAKING)
    res = certify(cfg, time_budget=60)
    s = Search(cfg, b_max=float(build_pieces(cfg).b_max))
    assert s.coarse() >= 0
    assert res.verdict is Verdict.FALSIFIED and "provers" in res.timings
    assert res.falsifier.states == s.total
    cx = res.counterexample
    assert exact_margin(cfg, cx.h, cx.v, cx.v1, cx.a1).margin == cx.margin < 0
    assert verify_certificate(certificate_from_result(res)).ok


@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(name=st.sampled_from(sorted(CONFIGS) + ["narrow_braking"]), n_coarse=st.sampled_from([2, 3, 5]))
def test_coarse_grid_size_never_changes_the_verdict(name, n_coarse):
    """Whatever the coarse stage misses, the verdict is the exhaustive search's."""
    cfg = CONFIGS[name] if name in CONFIGS else parse_config(NARROW_BRAKING)
    with mock.patch.object(falsifier, "N_COARSE", n_coarse):
        fast = certify(cfg, time_budget=60)
    slow = certify(cfg, time_budget=60, worst_counterexample=True)
    assert fast.verdict is slow.verdict
    if fast.verdict is Verdict.FALSIFIED:
        cx = fast.counterexample
        assert exact_margin(cfg, cx.h, cx.v, cx.v1, cx.a1).margin == cx.margin < 0
        assert fast.falsifier.states <= slow.falsifier.states


def test_states_outside_c_are_never_candidates():
    """Where rho < 0 the states with b < -rho have h < 0: not states of C ∩ D (exact_margin
    rejects them). Their float margins can be the least of all (here about -85 at v = v1 = 32,
    where rho is about -434 m); they must not take the places kept for exact confirmation."""
    text = NARROW_BRAKING.replace('''model = "braking"
d0 = 2.0
tau = 1.0
a_e = 3.0
a_l = 3.0''', '''model = "sampled-braking"
d0 = "51/10"
b = "29/10"
B = "4/5"
A = "3/10"
eps = "7/10"''')
    cfg = parse_config(text)
    assert float(cfg.rho(np.array([32.0]), np.array([32.0]))[0]) < -400
    s = Search(cfg, b_max=float(build_pieces(cfg).b_max))
    s.coarse()
    h = cfg.rho(np.array([w[2] for w in s.worst]), np.array([w[3] for w in s.worst])) + np.array(
        [w[1] for w in s.worst])
    assert h.min() >= -1e-6
    res = certify(cfg, time_budget=60)
    assert res.verdict is Verdict.FALSIFIED and res.falsifier.states == s.total  # the coarse stage answered
    cx = res.counterexample
    assert exact_margin(cfg, cx.h, cx.v, cx.v1, cx.a1).margin == cx.margin < 0
