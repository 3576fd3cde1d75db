"""Attack on the robust condition (R) (docs/implementation.md): a robust certificate can never
hold where the ideal one fails, and it carries over to every smaller implementation.

(R) at the error 0 with the weight ``eps`` on the worst acceleration is at most the ideal margin
(``m(x, a_w) <= m(x, c)``), so "certified under an implementation" must imply "certified in the
ideal loop". A configuration whose ideal condition is falsified with an exact counterexample
(the presets) must therefore never get a robust ``certified``, whatever the implementation: if it
did, one of the two printed verdicts would be false. And without lag the error boxes of a
smaller implementation are nested in those of a larger one, so the certified settings are
closed downwards.
"""

from __future__ import annotations

from fractions import Fraction as F

import pytest
from hypothesis import example, given, settings, strategies as st

from verify.config import config_with, load_config
from verify.engine import Verdict, certify

small = st.sampled_from([F(0), F(1, 100), F(1, 20), F(1, 10), F(3, 10)])
implementations = st.fixed_dictionaries({
    "dt_c": small, "e_h": small, "e_v": small, "e_v1": small, "sigma_v2x": small,
}).filter(lambda d: any(d.values()))


@pytest.mark.parametrize("preset", ["track", "highway"])
@settings(max_examples=3, deadline=None, derandomize=True)
@given(impl=implementations)
def test_falsified_ideal_is_never_robust_certified(preset, impl):
    base = load_config(preset)
    assert certify(base, time_budget=30).verdict is Verdict.FALSIFIED  # the premise
    res = certify(config_with(base, **impl), time_budget=30)
    assert res.verdict is not Verdict.CERTIFIED, impl


@settings(max_examples=4, deadline=None, derandomize=True)
@given(impl=implementations)
@example(impl={"dt_c": F(1, 10), "e_h": F(0), "e_v": F(0), "e_v1": F(0), "sigma_v2x": F(0)})  # certified
@example(impl={"dt_c": F(1, 20), "e_h": F(1, 10), "e_v": F(1, 20), "e_v1": F(1, 20), "sigma_v2x": F(1, 20)})
def test_certified_settings_are_closed_downwards(impl):
    base = load_config("touching_zero_moving_lead")
    res = certify(config_with(base, **impl), time_budget=30)
    if res.verdict is not Verdict.CERTIFIED:
        return
    assert certify(base, time_budget=30).verdict is Verdict.CERTIFIED
    half = {k: v / 2 for k, v in impl.items()}
    # nested error boxes: every piece of the smaller implementation is implied by the larger's
    assert certify(config_with(base, **half), time_budget=30).verdict is Verdict.CERTIFIED, half


def test_certified_lag_of_the_truck_is_closed_downwards():
    """touching_zero_truck at 10 Hz with 0.5 s lag (lag window 0.5 s, docs/implementation.md):
    halving dt_c, tau_a and s0 together keeps eps (same s0/tau_a) and halves the age A, so the
    error box is nested and (R) stays certified; and the ideal condition holds."""
    base = load_config("touching_zero_truck")
    impl = {"dt_c": F(1, 10), "tau_a": F(1, 2), "lag_window": F(1, 2)}
    assert certify(config_with(base, **impl), time_budget=30).verdict is Verdict.CERTIFIED
    half = {k: v / 2 for k, v in impl.items()}
    assert certify(config_with(base, **half), time_budget=30).verdict is Verdict.CERTIFIED, half
    assert certify(base, time_budget=30).verdict is Verdict.CERTIFIED
