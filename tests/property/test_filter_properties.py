"""Properties of the min safety filter ``eq:safetyfilter`` (controllers/safety_filter.py).

``u = sat(min(u_ACC, u_CCC, u_PCC))`` must be no larger than any saturated safety command,
equal ``sat(u_PCC)`` whenever PCC asks for the least, stay inside the input limits
(``eq:adeslimits``), and report the minimiser as the active controller.
"""

from __future__ import annotations

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from controllers.safety_filter import ActiveController, safety_filter, safety_filter_exact
from controllers.saturation import effective_input, lower_limit, saturate, upper_limit
from tests.property.strategies import input_limits

_ACC, _CCC, _PCC = (c.code for c in (ActiveController.ACC, ActiveController.CCC, ActiveController.PCC))


def _commands(n: int):
    """Commands [m/s^2]: ordinary values, huge ones, exact ties and +inf (an absent controller)."""
    value = st.one_of(
        st.floats(-20.0, 20.0, allow_subnormal=False),
        st.sampled_from([-1e3, 1e3, 0.0, np.inf]),
    )
    return st.lists(value, min_size=n, max_size=n).map(lambda xs: np.array(xs, dtype=np.float64))


@st.composite
def filter_inputs(draw):
    n = draw(st.integers(1, 16))
    u_acc, u_ccc, u_pcc = (draw(_commands(n)) for _ in range(3))
    if draw(st.booleans()):  # exact ties between the controllers
        u_ccc = np.where(draw(st.lists(st.booleans(), min_size=n, max_size=n)), u_acc, u_ccc)
        u_pcc = np.where(draw(st.lists(st.booleans(), min_size=n, max_size=n)), u_ccc, u_pcc)
    # v = 0 exactly or v >= 1e-6 m/s: below ~1e-300 m/s, P/(m_eff v) overflows float64 in
    # controllers.saturation.upper_limit (a RuntimeWarning; reported, not this test's subject)
    v = np.array(draw(st.lists(st.one_of(st.just(0.0), st.floats(1e-6, 40.0)),
                               min_size=n, max_size=n)))
    return u_acc, u_ccc, u_pcc, v, draw(input_limits())


@given(filter_inputs())
def test_filter_is_below_every_saturated_safety_controller(args):
    u_acc, u_ccc, u_pcc, v, limits = args
    u, _ = safety_filter(u_acc, u_ccc, u_pcc, v, limits)
    for x in (u_acc, u_ccc, u_pcc):
        assert np.all(u <= saturate(x, v, limits))


@given(filter_inputs())
def test_filter_equals_saturated_pcc_when_pcc_is_smallest(args):
    u_acc, u_ccc, u_pcc, v, limits = args
    u, active = safety_filter(u_acc, u_ccc, u_pcc, v, limits)
    smallest = u_pcc < np.minimum(u_acc, u_ccc)
    np.testing.assert_array_equal(u[smallest], saturate(u_pcc, v, limits)[smallest])
    assert np.all(active[smallest] == _PCC)
    # ties go to the safety controllers (ACC first)
    assert np.all(active[u_acc <= np.minimum(u_ccc, u_pcc)] == _ACC)


@given(filter_inputs())
def test_filter_output_within_limits_and_active_is_the_minimiser(args):
    u_acc, u_ccc, u_pcc, v, limits = args
    u, active = safety_filter(u_acc, u_ccc, u_pcc, v, limits)
    assert active.dtype == np.int8
    assert np.all(u >= lower_limit(limits))
    assert np.all(u <= upper_limit(v, limits))
    stacked = np.stack([u_acc, u_ccc, u_pcc])
    chosen = stacked[active, np.arange(v.size)]
    np.testing.assert_array_equal(chosen, stacked.min(axis=0))
    # sat is monotone, so sat(min) = min(sat) (eq:safetyfilter)
    np.testing.assert_array_equal(u, np.min([saturate(x, v, limits) for x in stacked], axis=0))
    # a stopped truck does not reverse
    eff = effective_input(u, v, limits)
    assert np.all(eff[v == 0] >= 0)


@given(filter_inputs(), st.data())
def test_filter_agrees_with_its_exact_form(args, data):
    u_acc, u_ccc, u_pcc, v, limits = args
    i = data.draw(st.integers(0, v.size - 1))
    if not all(np.isfinite([u_acc[i], u_ccc[i], u_pcc[i]])):
        return  # the exact form takes None, not inf, for an absent controller
    u, active = safety_filter(u_acc, u_ccc, u_pcc, v, limits)
    ue, ae = safety_filter_exact(float(u_acc[i]), float(u_ccc[i]), float(u_pcc[i]), float(v[i]), limits)
    assert ae.code == int(active[i])
    assert abs(float(ue) - float(u[i])) <= 1e-9 * max(1.0, abs(float(ue)))
