"""Plant and head-to-tail string stability of the delayed linearised CCC.

See docs/regions.md#stability-and-string-stability-charts.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from controllers.errors import ConfigError
from verify.stability import (
    chart_data,
    d_subdivision_curve,
    head_to_tail_gain,
    max_gain,
    min_string_margin,
    plant_stability_boundary,
    plant_stable,
    string_band,
    string_margin,
    string_stability_boundary,
    string_stable,
    transfer_function,
)

KAPPA, SIGMA = 0.6, 0.6  # the track parameters (tab:NPG_parameters), delay 0.6 s


def _brute_max_gain(alpha, beta, kappa, sigma, w_max=20.0, n=400_001):
    """Independent reference: |T(jw)| from the complex transfer function on a dense grid."""
    w = np.linspace(1e-6, w_max, n)
    g = np.abs(transfer_function(1j * w, alpha, beta, kappa, sigma))
    i = int(np.argmax(g))
    return float(g[i]), float(w[i])


def _rhp_roots_argument_principle(alpha, beta, kappa, sigma, n=200_001):
    """Independent reference: number of roots of D(s) = s^2 + (alpha+beta) s e^{-s sigma}
    + alpha kappa e^{-s sigma} with Re s > 0, from the winding of D(jw) (Z = n/2 - dArg/pi)."""
    p, q = alpha + beta, alpha * kappa
    w_max = 50.0 * (abs(p) + abs(q) + 1.0)
    w = np.linspace(0.0, w_max, n)
    s = 1j * w
    d = s * s + (p * s + q) * np.exp(-s * sigma)
    ang = np.unwrap(np.angle(d))
    tail = (math.pi - ang[-1] + math.pi) % (2 * math.pi) - math.pi  # beyond w_max arg D -> pi
    delta = ang[-1] + tail - ang[0]
    return round(1 - delta / math.pi), float(np.min(np.abs(d[1:]) / (1 + w[1:] ** 2)))


# ---------------------------------------------------------------------------------------
# check points from the issue (kappa = 0.6, sigma = 0.6)
# ---------------------------------------------------------------------------------------


def test_check_point_string_stable():
    assert plant_stable(0.4, 0.5, KAPPA, SIGMA)
    assert string_stable(0.4, 0.5, KAPPA, SIGMA)
    assert max_gain(0.4, 0.5, KAPPA, SIGMA) == (1.0, 0.0)  # sup approached as w -> 0+
    ref, _ = _brute_max_gain(0.4, 0.5, KAPPA, SIGMA)
    assert ref <= 1.0 + 1e-12


@pytest.mark.parametrize(
    ("alpha", "beta", "expected", "w_expected"),
    [(0.4, 0.3, 1.048, 0.3747), (0.6, 0.8, 1.223, 1.7662)],
)
def test_check_points_string_unstable(alpha, beta, expected, w_expected):
    value, w = max_gain(alpha, beta, KAPPA, SIGMA)
    assert round(value, 3) == expected
    assert w == pytest.approx(w_expected, abs=1e-3)
    ref, w_ref = _brute_max_gain(alpha, beta, KAPPA, SIGMA)
    assert value >= ref - 1e-12  # the refinement never loses to a dense grid
    assert value == pytest.approx(ref, abs=1e-8)
    assert w == pytest.approx(w_ref, abs=1e-3)
    assert plant_stable(alpha, beta, KAPPA, SIGMA)
    assert not string_stable(alpha, beta, KAPPA, SIGMA)


def test_check_point_values_to_more_digits():
    assert max_gain(0.4, 0.3, KAPPA, SIGMA)[0] == pytest.approx(1.0476434, abs=1e-6)
    assert max_gain(0.6, 0.8, KAPPA, SIGMA)[0] == pytest.approx(1.2233379, abs=1e-6)


def test_band_at_alpha_04():
    """At alpha = 0.4 the string-stable beta form the band [0.4, 0.75143]: the lower edge is
    the low-frequency line beta = kappa - alpha/2, the upper edge a resonance near 1.39 rad/s."""
    lo, hi = string_band(0.4, KAPPA, SIGMA)
    assert lo == pytest.approx(KAPPA - 0.4 / 2, abs=1e-12)
    assert hi == pytest.approx(0.7514280, abs=1e-6)
    assert string_stable(0.4, hi - 1e-6, KAPPA, SIGMA)
    assert not string_stable(0.4, hi + 1e-6, KAPPA, SIGMA)
    assert string_stable(0.4, lo + 1e-6, KAPPA, SIGMA)
    assert not string_stable(0.4, lo - 1e-6, KAPPA, SIGMA)
    value, w = max_gain(0.4, hi + 1e-4, KAPPA, SIGMA)
    assert 1.0 < value < 1.001 and w == pytest.approx(1.3925, abs=2e-3)


def test_gain_over_beta_is_a_band():
    """min_w G is concave in beta (G is affine in beta), so string stability at fixed alpha
    holds on an interval; along beta it matches the computed band."""
    betas = np.linspace(-0.5, 2.0, 251)
    margins = np.array([min_string_margin(0.4, b, KAPPA, SIGMA)[0] for b in betas])
    assert np.all(np.diff(margins, 2) <= 1e-9)
    lo, hi = string_band(0.4, KAPPA, SIGMA)
    for b, m in zip(betas, margins):
        if min(abs(b - lo), abs(b - hi)) > 1e-6:
            assert (m >= 0) == (lo <= b <= hi)
            assert string_stable(0.4, b, KAPPA, SIGMA) == (lo <= b <= hi)


# ---------------------------------------------------------------------------------------
# the string margin G and the w -> 0 limit
# ---------------------------------------------------------------------------------------


@pytest.mark.parametrize(("alpha", "beta"), [(0.4, 0.5), (0.4, 0.3), (0.6, 0.8), (1.1, 0.2), (0.05, 0.9)])
def test_margin_identity(alpha, beta):
    """w^2 G(w) = |den|^2 - |num|^2, i.e. (1 - |T|^2) |den|^2 = w^2 G."""
    w = np.linspace(1e-3, 8.0, 2001)
    s = 1j * w
    num = beta * s + alpha * KAPPA
    den = s * s * np.exp(s * SIGMA) + (alpha + beta) * s + alpha * KAPPA
    lhs = w * w * string_margin(w, alpha, beta, KAPPA, SIGMA)
    assert np.allclose(lhs, np.abs(den) ** 2 - np.abs(num) ** 2, rtol=1e-10, atol=1e-12)
    assert np.allclose(head_to_tail_gain(w, alpha, beta, KAPPA, SIGMA), np.abs(num / den), rtol=1e-12)


def test_low_frequency_limit():
    """|T(0)| = 1 and G(0) = alpha (alpha + 2 beta - 2 kappa): the curvature condition."""
    alpha = 0.4
    assert head_to_tail_gain(0.0, alpha, 0.5, KAPPA, SIGMA) == pytest.approx(1.0)
    assert string_margin(0.0, alpha, 0.5, KAPPA, SIGMA) == pytest.approx(alpha * (alpha + 1.0 - 1.2))
    edge = KAPPA - alpha / 2
    below = max_gain(alpha, edge - 1e-3, KAPPA, SIGMA)
    assert below[0] > 1.0 and 0 < below[1] < 0.2  # a low-frequency peak just above 1
    assert max_gain(alpha, edge + 1e-3, KAPPA, SIGMA) == (1.0, 0.0)


def test_no_delay():
    """sigma = 0: plant stable iff alpha > 0 and alpha + beta > 0; no upper band edge."""
    assert plant_stable(0.4, -0.3, KAPPA, 0.0)
    assert not plant_stable(0.4, -0.5, KAPPA, 0.0)
    assert not plant_stable(0.0, 1.0, KAPPA, 0.0)
    lo, hi = string_band(0.4, KAPPA, 0.0)
    assert lo == pytest.approx(0.4) and hi == math.inf
    assert string_stable(0.4, 5.0, KAPPA, 0.0)


# ---------------------------------------------------------------------------------------
# plant stability
# ---------------------------------------------------------------------------------------


def test_plant_stable_matches_argument_principle():
    rng = np.random.default_rng(1)
    checked = 0
    for _ in range(60):
        alpha, beta = rng.uniform(-0.2, 2.8), rng.uniform(-1.5, 3.0)
        sigma = rng.choice([0.3, 0.6, 1.0])
        z, closeness = _rhp_roots_argument_principle(alpha, beta, KAPPA, sigma)
        if closeness < 1e-3 or abs(alpha) < 1e-3:
            continue  # too close to a boundary for the reference's grid
        checked += 1
        assert plant_stable(alpha, beta, KAPPA, sigma) == (z == 0), (alpha, beta, sigma, z)
    assert checked >= 40


def test_d_subdivision_curve_is_on_the_axis():
    w = np.linspace(0.1, 6.0, 50)
    beta, alpha = d_subdivision_curve(w, KAPPA, SIGMA)
    s = 1j * w
    residual = s * s * np.exp(s * SIGMA) + (alpha + beta) * s + alpha * KAPPA
    assert np.max(np.abs(residual)) < 1e-12


def test_plant_boundary_first_lobe():
    pb = plant_stability_boundary(KAPPA, SIGMA)
    # s = 0 boundary: alpha = 0 for beta in (0, pi/(2 sigma)); s = jw: the lobe from the
    # origin to (pi/(2 sigma), 0)
    assert len(pb.segments) == 2
    lobe = max(pb.segments, key=len)
    assert np.allclose(lobe[0], [0.0, 0.0], atol=1e-6)
    assert np.allclose(lobe[-1], [math.pi / (2 * SIGMA), 0.0], atol=1e-5)
    line = min(pb.segments, key=len)
    assert np.allclose(line[:, 1], 0.0)
    assert line[0, 0] == 0.0 and line[-1, 0] == pytest.approx(math.pi / (2 * SIGMA), abs=1e-12)
    # crossing the lobe flips stability
    w = 1.5
    b, a = d_subdivision_curve(w, KAPPA, SIGMA)
    assert plant_stable(a * 0.99, b * 0.99, KAPPA, SIGMA) != plant_stable(a * 1.01, b * 1.01, KAPPA, SIGMA)
    # the shading polygon row at alpha = 0.4 equals the exact interval
    (lo, hi), = next(iv for a_, iv in zip(pb.alpha, pb.intervals) if abs(a_ - 0.4) < 0.02)
    assert plant_stable(pb.alpha[0], 0.5 * (lo + hi), KAPPA, SIGMA)
    for poly in pb.polygons:
        assert np.allclose(poly[0], poly[-1])


def test_string_boundary_band():
    sb = string_stability_boundary(KAPPA, SIGMA, (0.0, 1.4), (-0.5, 1.5), n_alpha=29)
    ok = ~np.isnan(sb.beta_lower)
    assert ok.any() and not ok.all()  # the band closes below alpha = 1.4
    i = int(np.argmin(np.abs(sb.alpha - 0.4)))
    lo, hi = string_band(float(sb.alpha[i]), KAPPA, SIGMA)
    assert sb.beta_lower[i] == lo and sb.beta_upper[i] == hi
    tip = max(float(seg[:, 1].max()) for seg in sb.segments)
    assert 1.1 < tip < 1.2
    assert string_band(tip - 1e-6, KAPPA, SIGMA) is not None
    assert string_band(tip + 1e-6, KAPPA, SIGMA) is None
    for poly in sb.polygons:
        assert np.allclose(poly[0], poly[-1])


def test_chart_data_is_json():
    data = chart_data(KAPPA, SIGMA, (0.0, 1.3), (0.0, 1.5), n_alpha=21, n_curve=100)
    text = json.dumps(data, allow_nan=False)
    back = json.loads(text)
    assert back["kappa"] == KAPPA and back["plant_boundary"] and back["string_region"]
    assert len(back["string_band"]["alpha"]) == 21


def test_validation():
    with pytest.raises(ConfigError, match="kappa"):
        plant_stable(0.4, 0.5, 0.0, SIGMA)
    with pytest.raises(ConfigError, match="sigma"):
        max_gain(0.4, 0.5, KAPPA, -0.1)
    with pytest.raises(ConfigError, match="alpha"):
        string_band(0.0, KAPPA, SIGMA)
    with pytest.raises(ConfigError, match="alpha_range"):
        string_stability_boundary(KAPPA, SIGMA, (1.0, 0.0), (0.0, 1.0))
    assert not plant_stable(-0.1, 0.5, KAPPA, SIGMA)
    assert not string_stable(0.0, 0.5, KAPPA, SIGMA)


# ---------------------------------------------------------------------------------------
# the chart
# ---------------------------------------------------------------------------------------


def test_safety_stability_chart(tmp_path):
    from matplotlib.figure import Figure

    from reports.charts import safety_stability_chart

    data = chart_data(KAPPA, SIGMA, (0.0, 1.3), (0.0, 1.5), n_alpha=21, n_curve=100)
    data = json.loads(json.dumps(data))  # exactly what a result file would hold
    square = [[0.45, 0.35], [0.6, 0.35], [0.6, 0.45], [0.45, 0.45]]
    png, svg = safety_stability_chart(
        tmp_path / "chart", **data, safety_region=square, outer_region=[square],
        point={"beta": 0.5, "alpha": 0.4}, title="kappa = 0.6, sigma = 0.6",
    )
    assert png.stat().st_size > 1000 and svg.read_text().startswith("<?xml")
    ax = Figure().add_subplot()
    assert safety_stability_chart(
        ax, plant_boundary=np.array([[0.0, 0.0], [1.0, 1.0]]), string_boundary=[], point=(0.5, 0.4)
    ) is ax
    with pytest.raises(TypeError):
        safety_stability_chart(42, plant_boundary=[], string_boundary=[])
