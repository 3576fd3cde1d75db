"""Plant and head-to-tail string stability of the linearised CCC with delay.

Documented in docs/regions.md#stability-and-string-stability-charts.

Linearising ``eq:safecontroller`` about an equilibrium where ``V'(h) = kappa`` and the
taper is inactive, with a feedback delay ``sigma`` [s], gives the head-to-tail transfer
function from the preceding vehicle's speed to the truck's speed

    T(s) = (beta s + alpha kappa) e^{-s sigma}
           / (s^2 + (alpha + beta) s e^{-s sigma} + alpha kappa e^{-s sigma}).

*Plant stability*: all roots of ``D(s) = s^2 + (alpha + beta) s e^{-s sigma} + alpha kappa
e^{-s sigma}`` (equivalently of the quasi-polynomial ``s^2 e^{s sigma} + (alpha + beta) s +
alpha kappa``) lie in the open left half-plane. Decided by Stepan's theorem (a closed form
of the argument principle for retarded systems, Stepan 1989, "Retarded dynamical systems"):
with ``R(w) = Re D(jw)``, ``S(w) = Im D(jw)`` and ``rho_1 >= ... >= rho_r >= 0`` the
nonnegative zeros of ``R``, a degree-2 system is stable iff ``S(rho_k) != 0`` and
``sum_k (-1)^k sgn S(rho_k) = -1``. The boundary in the ``(beta, alpha)`` plane comes from
D-subdivision: a root on the imaginary axis at ``s = 0`` means ``alpha kappa = 0``; at
``s = j w`` (``w > 0``) the real and imaginary parts give, in closed form,

    alpha(w) = w^2 cos(w sigma) / kappa,    beta(w) = w sin(w sigma) - alpha(w).

*String stability* (head-to-tail): ``|T(jw)| <= 1`` for all ``w > 0``. Because ``|T(0)| = 1``
the raw gain is useless near ``w = 0`` (``1 - |T|`` cancels); we use instead the exact
margin

    G(w) = (|den(jw)|^2 - |num(jw)|^2) / w^2
         = w^2 + alpha^2 + 2 alpha beta - 2 alpha kappa cos(w sigma) - 2 (alpha + beta) w sin(w sigma),

so ``|T(jw)| <= 1  <=>  G(w) >= 0`` with no division and no cancellation; ``G(0) =
alpha (alpha + 2 beta - 2 kappa)`` is the classical low-frequency (curvature) condition
``beta >= kappa - alpha/2``. ``G`` is *affine in beta* for each ``w``, so for fixed ``alpha``
the string-stable ``beta`` form an interval (an intersection of half-lines) -- a band in
the chart, not a half-plane: at ``kappa = sigma = 0.6``, ``alpha = 0.4`` it is
``0.4 <= beta <= 0.75143``. The band's edges are computed directly as
``sup / inf`` of ``-c0(w)/c1(w)`` where ``G = c0 + beta c1``. Where the plant boundary is
crossed at ``jw0`` the gain is infinite (``G(w0) < 0``), so for ``alpha > 0`` a band never
straddles a plant-stability boundary; one plant-stability test per band decides it.

Everything here is floating-point numerics for charts and sanity checks; it is not on a
proof path. Units: ``alpha, beta, kappa`` [1/s], ``sigma`` [s], ``w`` [rad/s].
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.optimize import brentq, minimize_scalar

from controllers.errors import ConfigError

__all__ = [
    "transfer_function",
    "head_to_tail_gain",
    "string_margin",
    "min_string_margin",
    "max_gain",
    "string_stable",
    "plant_stable",
    "d_subdivision_curve",
    "PlantStabilityBoundary",
    "StringStabilityBoundary",
    "plant_stability_boundary",
    "string_stability_boundary",
    "string_band",
    "chart_data",
]

#: Samples per period ``2 pi / sigma`` of the delay terms on the frequency grids.
_PER_PERIOD = 256
#: Minimum number of grid points of a frequency grid.
_MIN_GRID = 2048
#: Number of local grid optima refined by a bounded scalar minimisation.
_N_REFINE = 8


# ---------------------------------------------------------------------------------------
# argument checks
# ---------------------------------------------------------------------------------------


def _real(value: object, name: str) -> float:
    if isinstance(value, bool):
        raise ConfigError(f"{name} = {value!r}: must be a number, not a boolean")
    try:
        x = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise ConfigError(f"{name} = {value!r}: must be a real number") from None
    if not math.isfinite(x):
        raise ConfigError(f"{name} = {value!r}: must be a finite number")
    return x


def _check_plant(kappa: object, sigma: object) -> tuple[float, float]:
    k = _real(kappa, "kappa")
    s = _real(sigma, "sigma")
    if k <= 0:
        raise ConfigError(f"kappa = {kappa}: must be > 0 (range-policy gradient V'(h), 1/s)")
    if s < 0:
        raise ConfigError(f"sigma = {sigma}: must be >= 0 (feedback delay, s)")
    return k, s


def _check_range(rng: object, name: str) -> tuple[float, float]:
    try:
        lo, hi = rng  # type: ignore[misc]
    except (TypeError, ValueError):
        raise ConfigError(f"{name} = {rng!r}: must be a pair (low, high)") from None
    lo, hi = _real(lo, f"{name}[0]"), _real(hi, f"{name}[1]")
    if not lo < hi:
        raise ConfigError(f"{name} = ({lo}, {hi}): must have low < high")
    return lo, hi


def _grid_size(w_max: float, sigma: float) -> int:
    periods = w_max * sigma / (2 * math.pi)
    return int(max(_MIN_GRID, math.ceil(periods * _PER_PERIOD) + 1))


# ---------------------------------------------------------------------------------------
# frequency response and string stability
# ---------------------------------------------------------------------------------------


def transfer_function(s: Any, alpha: float, beta: float, kappa: float, sigma: float) -> Any:
    """Head-to-tail transfer function ``T(s)``, vectorised over ``s``
    (docs/regions.md#stability-and-string-stability-charts).

    Parameters
    ----------
    s : complex or array of complex
        Laplace variable [1/s].
    alpha, beta : float
        CCC gains [1/s].
    kappa : float
        Range-policy gradient ``V'(h)`` [1/s].
    sigma : float
        Feedback delay [s].

    Returns
    -------
    complex or ndarray
        ``T(s)``; numerator and denominator are multiplied by ``e^{s sigma}`` (same value,
        no overflow of ``e^{-s sigma}`` in the left half-plane).
    """
    s = np.asarray(s, dtype=complex)
    num = beta * s + alpha * kappa
    den = s * s * np.exp(s * sigma) + (alpha + beta) * s + alpha * kappa
    return num / den


def head_to_tail_gain(w: Any, alpha: float, beta: float, kappa: float, sigma: float) -> Any:
    """``|T(jw)|`` for real frequencies ``w`` [rad/s] (dimensionless)."""
    w = np.asarray(w, dtype=float)
    num2 = (alpha * kappa) ** 2 + (beta * w) ** 2
    den2 = (alpha * kappa - w * w * np.cos(w * sigma)) ** 2 + (
        (alpha + beta) * w - w * w * np.sin(w * sigma)
    ) ** 2
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.sqrt(num2 / den2)


def string_margin(w: Any, alpha: float, beta: float, kappa: float, sigma: float) -> Any:
    """The exact string-stability margin ``G(w) = (|den|^2 - |num|^2)/w^2`` [1/s^2].

    ``|T(jw)| <= 1`` iff ``G(w) >= 0``; ``G(0) = alpha (alpha + 2 beta - 2 kappa)`` is the
    ``w -> 0`` limit (no cancellation: the formula is a polynomial-trigonometric closed form).
    """
    w = np.asarray(w, dtype=float)
    return (
        w * w
        + alpha * alpha
        + 2 * alpha * beta
        - 2 * alpha * kappa * np.cos(w * sigma)
        - 2 * (alpha + beta) * w * np.sin(w * sigma)
    )


def _refine_minima(
    f: Any, w: np.ndarray, values: np.ndarray, *, n_refine: int = _N_REFINE
) -> tuple[float, float]:
    """Minimum of a smooth ``f`` sampled as ``values`` on the grid ``w``: refine the
    ``n_refine`` smallest local grid minima by a bounded Brent search on the neighbouring
    cells. Returns ``(value, argmin)``."""
    n = len(w)
    interior = np.flatnonzero((values[1:-1] <= values[:-2]) & (values[1:-1] <= values[2:])) + 1
    cand = list(interior)
    if values[0] <= values[1]:
        cand.append(0)
    if values[-1] <= values[-2]:
        cand.append(n - 1)
    cand = sorted(set(cand), key=lambda i: values[i])[:n_refine]
    best_v, best_w = float(values[cand[0]]), float(w[cand[0]])
    span = float(w[-1] - w[0])
    for i in cand:
        lo, hi = float(w[max(i - 1, 0)]), float(w[min(i + 1, n - 1)])
        res = minimize_scalar(
            lambda x: float(f(x)), bounds=(lo, hi), method="bounded",
            options={"xatol": 1e-13 * max(span, 1.0)},
        )
        for x, v in ((float(res.x), float(res.fun)), (float(w[i]), float(values[i]))):
            if v < best_v:
                best_v, best_w = v, x
    return best_v, best_w


def min_string_margin(
    alpha: float, beta: float, kappa: float, sigma: float
) -> tuple[float, float]:
    """``min_{w >= 0} G(w)`` and its argument (docs/regions.md#stability-and-string-stability-charts).

    The minimum is searched on ``[0, W]`` with ``W`` from the bound
    ``G(w) >= w^2 - 2|alpha + beta| w + alpha^2 + 2 alpha beta - 2|alpha kappa|``: beyond
    ``W`` the margin exceeds the minimum found. A dense linear grid (256 points per period
    ``2 pi/sigma``) is refined near its smallest local minima.

    Returns
    -------
    (float, float)
        ``(G_min [1/s^2], w_at_min [rad/s])``; ``G_min >= 0`` iff ``|T(jw)| <= 1`` for all w.
    """
    kappa, sigma = _check_plant(kappa, sigma)
    a, b = _real(alpha, "alpha"), _real(beta, "beta")
    p = abs(a + b)
    c = b * b + 2 * abs(a * kappa)  # discriminant of the lower bound
    w_max = p + math.sqrt(c) + 1e-9
    g = lambda x: string_margin(x, a, b, kappa, sigma)  # noqa: E731
    for _ in range(4):
        w = np.linspace(0.0, w_max, _grid_size(w_max, sigma))
        value, arg = _refine_minima(g, w, g(w))
        # lower bound >= value beyond w_needed: no smaller minimum hides further out
        w_needed = p + math.sqrt(max(c + value, 0.0)) + 1e-9
        if w_needed <= w_max * (1 + 1e-12):
            break
        w_max = w_needed
    return value, arg


def max_gain(alpha: float, beta: float, kappa: float, sigma: float) -> tuple[float, float]:
    """``sup_{w > 0} |T(jw)|`` and the frequency where it is attained.

    ``|T(0)| = 1``, so the supremum is at least 1. If ``min G >= 0`` the supremum is exactly
    1, approached as ``w -> 0+``: returned as ``(1.0, 0.0)`` (decided by the exact margin
    ``G``, not by comparing ``|T|`` with ``1 + tol``). Otherwise the gain is maximised on the
    frequencies where ``G < 0`` (dense grid plus bounded Brent refinement near the largest
    local grid maxima). The frequency response is evaluated even when the plant is unstable
    (then it is not a steady-state gain; see :func:`string_stable`).

    Returns
    -------
    (float, float)
        ``(max |T(jw)|, w_at_max [rad/s])``; ``inf`` if ``T`` has a pole on the axis.
    """
    kappa, sigma = _check_plant(kappa, sigma)
    a, b = _real(alpha, "alpha"), _real(beta, "beta")
    g_min, _ = min_string_margin(a, b, kappa, sigma)
    if g_min >= 0:
        return 1.0, 0.0
    p = abs(a + b)
    w_max = p + math.sqrt(b * b + 2 * abs(a * kappa)) + 1e-9  # G > 0 beyond: |T| < 1
    w = np.linspace(0.0, w_max, _grid_size(w_max, sigma))[1:]
    neg = lambda x: -float(head_to_tail_gain(x, a, b, kappa, sigma))  # noqa: E731
    vals = -head_to_tail_gain(w, a, b, kappa, sigma)
    if not np.all(np.isfinite(vals)):
        i = int(np.flatnonzero(~np.isfinite(vals))[0])
        return math.inf, float(w[i])
    value, arg = _refine_minima(neg, w, vals)
    return -value, arg


def string_stable(
    alpha: float, beta: float, kappa: float, sigma: float, *, tol: float = 1e-12
) -> bool:
    """Head-to-tail string stability: plant stable and ``|T(jw)| <= 1`` for all ``w > 0``.

    A string-stability verdict presupposes a stable plant (otherwise ``|T(jw)|`` is no
    steady-state gain), so an unstable plant is never string stable. The gain condition is
    ``min_w G(w) >= -tol`` with the exact margin ``G`` [1/s^2] (see :func:`string_margin`);
    ``tol`` only absorbs rounding of points exactly on the boundary.
    """
    kappa, sigma = _check_plant(kappa, sigma)
    if not plant_stable(alpha, beta, kappa, sigma):
        return False
    g_min, _ = min_string_margin(alpha, beta, kappa, sigma)
    return g_min >= -tol


# ---------------------------------------------------------------------------------------
# plant stability
# ---------------------------------------------------------------------------------------


def _plant_re(w: Any, a: float, b: float, kappa: float, sigma: float) -> Any:
    return -w * w + (a + b) * w * np.sin(w * sigma) + a * kappa * np.cos(w * sigma)


def _plant_im(w: Any, a: float, b: float, kappa: float, sigma: float) -> Any:
    return (a + b) * w * np.cos(w * sigma) - a * kappa * np.sin(w * sigma)


def plant_stable(alpha: float, beta: float, kappa: float, sigma: float) -> bool:
    """True iff every characteristic root of the delayed linearised CCC has ``Re s < 0``.

    Stepan's theorem for ``D(s) = s^2 + (alpha + beta) s e^{-s sigma} + alpha kappa
    e^{-s sigma}`` (degree ``n = 2m``, ``m = 1``): with ``R(w) = Re D(jw)``, ``S(w) = Im
    D(jw)`` and the nonnegative zeros ``rho_1 >= rho_2 >= ... >= rho_r`` of ``R``, stable iff
    all ``S(rho_k) != 0`` and ``sum_{k=1}^r (-1)^k sgn S(rho_k) = (-1)^m m = -1``. ``R(w) < 0``
    for ``w > (|alpha+beta| + sqrt((alpha+beta)^2 + 4|alpha kappa|))/2``, so there are finitely
    many zeros; they are bracketed on a dense grid and polished by Brent's method (a missed
    pair of nearly coincident zeros contributes 0 to the sum). ``alpha kappa <= 0`` is
    unstable: a root at ``s = 0`` or a positive real root.

    Parameters
    ----------
    alpha, beta : float
        Gains [1/s].
    kappa : float
        Range-policy gradient [1/s], ``> 0``.
    sigma : float
        Delay [s], ``>= 0`` (``sigma = 0`` reduces to Hurwitz: ``alpha > 0``, ``alpha + beta > 0``).
    """
    kappa, sigma = _check_plant(kappa, sigma)
    a, b = _real(alpha, "alpha"), _real(beta, "beta")
    q = a * kappa
    if q <= 0:
        return False
    p = a + b
    w_max = (abs(p) + math.sqrt(p * p + 4 * q)) / 2 * (1 + 1e-9) + 1e-12
    w = np.linspace(0.0, w_max, _grid_size(w_max, sigma))
    r = _plant_re(w, a, b, kappa, sigma)
    zeros: list[float] = [float(w[i]) for i in np.flatnonzero(r == 0.0)]
    f = lambda x: float(_plant_re(x, a, b, kappa, sigma))  # noqa: E731
    for i in np.flatnonzero(r[:-1] * r[1:] < 0):
        zeros.append(brentq(f, float(w[i]), float(w[i + 1]), xtol=1e-15, rtol=1e-15))
    zeros.sort(reverse=True)
    total = 0
    for k, rho in enumerate(zeros, start=1):
        s_val = float(_plant_im(rho, a, b, kappa, sigma))
        if s_val == 0.0:
            return False  # a root on the imaginary axis
        total += (-1) ** k * (1 if s_val > 0 else -1)
    return total == -1


def d_subdivision_curve(w: Any, kappa: float, sigma: float) -> tuple[Any, Any]:
    """The D-subdivision curve of roots ``s = jw`` in closed form.

    From ``(jw)^2 e^{jw sigma} + (alpha + beta) jw + alpha kappa = 0``: real part
    ``alpha kappa = w^2 cos(w sigma)``, imaginary part ``alpha + beta = w sin(w sigma)``.

    Returns
    -------
    (beta, alpha) : arrays [1/s]
        Points of the ``(beta, alpha)`` plane where ``jw`` is a characteristic root.
    """
    kappa, sigma = _check_plant(kappa, sigma)
    w = np.asarray(w, dtype=float)
    alpha = w * w * np.cos(w * sigma) / kappa
    beta = w * np.sin(w * sigma) - alpha
    return beta, alpha


# ---------------------------------------------------------------------------------------
# boundaries in the (beta, alpha) plane
# ---------------------------------------------------------------------------------------


@dataclass(frozen=True, kw_only=True, eq=False)
class PlantStabilityBoundary:
    """Plant-stability boundary and region in the ``(beta, alpha)`` plane.

    Attributes
    ----------
    kappa, sigma : float
        Plant parameters [1/s], [s].
    alpha_range, beta_range : (float, float)
        The chart box [1/s].
    segments : tuple of ndarray
        Boundary polylines, each ``(N, 2)`` with columns ``(beta, alpha)``: the parts of the
        D-subdivision curves (``alpha = 0`` and ``(beta(w), alpha(w))``) across which the
        stability verdict changes, clipped to the box.
    polygons : tuple of ndarray
        Closed polygons ``(N, 2)`` of ``(beta, alpha)`` covering the stable set in the box
        (for shading), built from rows of exact ``beta`` intervals.
    alpha : ndarray
        The rows used for the polygons [1/s].
    intervals : tuple of tuple of (float, float)
        For each row, the stable ``beta`` intervals inside ``beta_range``.
    """

    kappa: float
    sigma: float
    alpha_range: tuple[float, float]
    beta_range: tuple[float, float]
    segments: tuple[np.ndarray, ...]
    polygons: tuple[np.ndarray, ...]
    alpha: np.ndarray
    intervals: tuple[tuple[tuple[float, float], ...], ...]


@dataclass(frozen=True, kw_only=True, eq=False)
class StringStabilityBoundary:
    """Head-to-tail string-stability boundary in the ``(beta, alpha)`` plane.

    For each ``alpha`` the string-stable ``beta`` are the interval
    ``[beta_lower, beta_upper]`` (``nan`` where empty; ``beta_upper = inf`` without delay).

    Attributes
    ----------
    kappa, sigma : float
        Plant parameters [1/s], [s].
    alpha_range, beta_range : (float, float)
        The chart box [1/s] (``beta`` values are exact, not clipped to it).
    alpha, beta_lower, beta_upper : ndarray
        The band per row [1/s].
    segments : tuple of ndarray
        Boundary polylines ``(N, 2)`` of ``(beta, alpha)``: lower edges, upper edges and the
        caps where a band closes inside the box.
    polygons : tuple of ndarray
        Closed polygons of the string-stable set (``beta`` clipped to ``beta_range``).
    """

    kappa: float
    sigma: float
    alpha_range: tuple[float, float]
    beta_range: tuple[float, float]
    alpha: np.ndarray
    beta_lower: np.ndarray
    beta_upper: np.ndarray
    segments: tuple[np.ndarray, ...]
    polygons: tuple[np.ndarray, ...]


def _default_ranges(kappa: float, sigma: float) -> tuple[tuple[float, float], tuple[float, float]]:
    """The box around the first D-subdivision lobe ``w in [0, pi/(2 sigma)]``."""
    if sigma == 0:
        return (0.0, 2.0 * kappa + 1.0), (-1.0, 2.0 * kappa + 1.0)
    w = np.linspace(0.0, math.pi / (2 * sigma), 2001)
    beta, alpha = d_subdivision_curve(w, kappa, sigma)
    return (0.0, 1.05 * float(alpha.max())), (min(0.0, 1.05 * float(beta.min())), 1.05 * float(beta.max()))


def _alpha_rows(alpha_range: tuple[float, float], n: int) -> np.ndarray:
    lo, hi = alpha_range
    scale = max(abs(lo), abs(hi), 1.0)
    lo = max(lo, 1e-9 * scale)  # alpha <= 0 is never stable: start just above 0
    if lo >= hi:
        return np.zeros(0)
    return np.linspace(lo, hi, n)


def _plant_intervals(
    alpha: float, kappa: float, sigma: float, beta_range: tuple[float, float]
) -> list[tuple[float, float]]:
    """Stable ``beta`` intervals at fixed ``alpha > 0``, exact up to root polishing.

    The verdict changes only where the row crosses a D-subdivision curve: at ``beta(w)``
    for the ``w`` solving ``w^2 cos(w sigma) = alpha kappa`` (finitely many inside the box).
    One Stepan test per piece between consecutive crossings decides it.
    """
    b_lo, b_hi = beta_range
    if alpha <= 0:
        return []
    cuts = [b_lo, b_hi]
    if sigma > 0:
        # |alpha + beta| = |w sin| and alpha kappa = w^2 cos => w^2 <= ... bounded by the box
        bmax = max(abs(b_lo), abs(b_hi))
        w_max = max(1.0, math.hypot(kappa * alpha, alpha + bmax)) * (1 + 1e-9) + 1.0
        w = np.linspace(0.0, w_max, _grid_size(w_max, sigma))
        f = w * w * np.cos(w * sigma) - alpha * kappa
        fs = lambda x: x * x * math.cos(x * sigma) - alpha * kappa  # noqa: E731
        roots = [float(w[i]) for i in np.flatnonzero(f == 0.0)]
        for i in np.flatnonzero(f[:-1] * f[1:] < 0):
            roots.append(brentq(fs, float(w[i]), float(w[i + 1]), xtol=1e-15, rtol=1e-15))
        for x in roots:
            beta = x * math.sin(x * sigma) - alpha
            if b_lo < beta < b_hi:
                cuts.append(beta)
    else:
        if b_lo < -alpha < b_hi:  # sigma = 0: Hurwitz boundary alpha + beta = 0
            cuts.append(-alpha)
    cuts = sorted(set(cuts))
    out: list[tuple[float, float]] = []
    for lo, hi in zip(cuts[:-1], cuts[1:]):
        if plant_stable(alpha, 0.5 * (lo + hi), kappa, sigma):
            if out and out[-1][1] == lo:
                out[-1] = (out[-1][0], hi)
            else:
                out.append((lo, hi))
    return out


def _zero_alpha_intervals(
    kappa: float, sigma: float, beta_range: tuple[float, float], eps: float
) -> list[tuple[float, float]]:
    """The ``beta`` intervals of the line ``alpha = 0`` bounding the stable set: the limit
    ``alpha -> 0+`` of :func:`_plant_intervals`. The D-subdivision curve meets ``alpha = 0``
    at ``w = 0`` (``beta = 0``) and where ``cos(w sigma) = 0`` (``beta = w sin(w sigma)``);
    the pieces between are tested at ``alpha = eps``."""
    b_lo, b_hi = beta_range
    cuts = {b_lo, b_hi}
    if b_lo < 0.0 < b_hi:
        cuts.add(0.0)
    if sigma > 0:
        bmax = max(abs(b_lo), abs(b_hi))
        k = 0
        while (w := (2 * k + 1) * math.pi / (2 * sigma)) <= bmax:
            beta = w * math.sin(w * sigma)
            if b_lo < beta < b_hi:
                cuts.add(beta)
            k += 1
    pts = sorted(cuts)
    out: list[tuple[float, float]] = []
    for lo, hi in zip(pts[:-1], pts[1:]):
        if plant_stable(eps, 0.5 * (lo + hi), kappa, sigma):
            if out and out[-1][1] == lo:
                out[-1] = (out[-1][0], hi)
            else:
                out.append((lo, hi))
    return out


def _rows_to_polygons(
    alphas: np.ndarray, rows: list[list[tuple[float, float]]]
) -> list[np.ndarray]:
    """Chain per-row intervals into polygons (a strip continues while its interval
    overlaps exactly one interval of the next row)."""
    polygons: list[np.ndarray] = []
    open_strips: list[tuple[list, list, tuple[float, float]]] = []

    def close(strip: tuple[list, list, tuple[float, float]]) -> None:
        left, right, _ = strip
        pts = left + right[::-1]
        if len(pts) >= 3:
            pts.append(pts[0])
            polygons.append(np.array(pts, dtype=float))

    for a, ivs in zip(alphas, rows):
        new_strips = []
        used = set()
        for lo, hi in ivs:
            matches = [k for k, s in enumerate(open_strips) if s[2][0] <= hi and lo <= s[2][1]]
            if len(matches) == 1 and matches[0] not in used:
                k = matches[0]
                overl = [iv for iv in ivs if open_strips[k][2][0] <= iv[1] and iv[0] <= open_strips[k][2][1]]
                if len(overl) == 1:
                    used.add(k)
                    left, right, _ = open_strips[k]
                    left.append((lo, a))
                    right.append((hi, a))
                    new_strips.append((left, right, (lo, hi)))
                    continue
            new_strips.append(([(lo, a)], [(hi, a)], (lo, hi)))
        for k, s in enumerate(open_strips):
            if k not in used:
                close(s)
        open_strips = new_strips
    for s in open_strips:
        close(s)
    return polygons


def _split_runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """Maximal runs ``[i, j)`` of True in a boolean array."""
    runs = []
    i, n = 0, len(mask)
    while i < n:
        if mask[i]:
            j = i
            while j < n and mask[j]:
                j += 1
            runs.append((i, j))
            i = j
        else:
            i += 1
    return runs


def _curve_samples(
    kappa: float,
    sigma: float,
    alpha_range: tuple[float, float],
    beta_range: tuple[float, float],
    w_max: float,
    n_curve: int,
) -> list[np.ndarray]:
    """Frequencies sampling the D-subdivision curve inside the box, one array per piece
    inside: spaced by arc length (``n_curve`` steps per box diagonal), with the exact
    points where the curve crosses the box edges (Brent on the violated coordinate)."""
    (a_lo, a_hi), (b_lo, b_hi) = alpha_range, beta_range
    diag = math.hypot(a_hi - a_lo, b_hi - b_lo)
    n_fine = max(20 * n_curve, _grid_size(w_max, sigma) * 8)
    w = np.linspace(0.0, w_max, n_fine)
    beta, alpha = d_subdivision_curve(w, kappa, sigma)
    inside = (alpha >= a_lo) & (alpha <= a_hi) & (beta >= b_lo) & (beta <= b_hi)

    def box_violation(x: float) -> float:
        b, a = d_subdivision_curve(x, kappa, sigma)
        return float(max(a_lo - a, a - a_hi, b_lo - b, b - b_hi))

    pieces = []
    for i, j in _split_runs(inside):
        ws = list(w[i:j])
        if i > 0:
            ws.insert(0, brentq(box_violation, float(w[i - 1]), float(w[i]), xtol=1e-15))
        if j < n_fine:
            ws.append(brentq(box_violation, float(w[j - 1]), float(w[j]), xtol=1e-15))
        ws_arr = np.array(ws)
        b, a = d_subdivision_curve(ws_arr, kappa, sigma)
        arc = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(b), np.diff(a)))])
        step = diag / n_curve
        marks = np.searchsorted(arc, np.arange(0.0, arc[-1], step))
        idx = np.unique(np.concatenate([[0, len(ws_arr) - 1], marks]))
        pieces.append(ws_arr[idx])
    return pieces


def plant_stability_boundary(
    kappa: float,
    sigma: float,
    alpha_range: tuple[float, float] | None = None,
    beta_range: tuple[float, float] | None = None,
    *,
    n_curve: int = 400,
    n_alpha: int = 121,
) -> PlantStabilityBoundary:
    """Plant-stability boundary of the delayed CCC in the ``(beta, alpha)`` plane.

    D-subdivision: the candidate boundaries are the line ``alpha = 0`` (root ``s = 0``) and
    the closed-form curve :func:`d_subdivision_curve` (roots ``s = jw``). A curve point is
    kept when :func:`plant_stable` differs at the two points offset along the curve normal
    (1e-6 of the box diagonal), so the result is the boundary of the stable set, not all
    of the D-subdivision curves.

    Parameters
    ----------
    kappa : float
        Range-policy gradient [1/s].
    sigma : float
        Delay [s].
    alpha_range, beta_range : (float, float), optional
        Chart box [1/s]; default: a box around the first lobe ``w in [0, pi/(2 sigma)]``.
    n_curve : int
        Classified samples of the parametric curve per box diagonal of arc length.
    n_alpha : int
        Rows for the shading polygons.
    """
    kappa, sigma = _check_plant(kappa, sigma)
    d_alpha, d_beta = _default_ranges(kappa, sigma)
    alpha_range = d_alpha if alpha_range is None else _check_range(alpha_range, "alpha_range")
    beta_range = d_beta if beta_range is None else _check_range(beta_range, "beta_range")
    (a_lo, a_hi), (b_lo, b_hi) = alpha_range, beta_range
    diag = math.hypot(a_hi - a_lo, b_hi - b_lo)
    eps = 1e-6 * diag
    segments: list[np.ndarray] = []

    # s = 0: alpha = 0, boundary where the side alpha > 0 is stable
    if a_lo <= 0.0 <= a_hi:
        for lo, hi in _zero_alpha_intervals(kappa, sigma, beta_range, eps):
            segments.append(np.array([[lo, 0.0], [hi, 0.0]]))

    # s = jw: the parametric curve; w bounded since w^4 cos^2 + w^2 sin^2 = (kappa alpha)^2 + (alpha+beta)^2
    if sigma > 0:
        amax = max(abs(a_lo), abs(a_hi))
        bmax = max(abs(b_lo), abs(b_hi))
        w_max = max(1.0, math.hypot(kappa * amax, amax + bmax)) * (1 + 1e-9)

        def on_boundary(x: float) -> bool:
            """Stability differs across the curve at w = x (offsets along the normal)."""
            beta, alpha = d_subdivision_curve(x, kappa, sigma)
            c, s = math.cos(x * sigma), math.sin(x * sigma)
            da = (2 * x * c - sigma * x * x * s) / kappa  # closed-form tangent
            db = s + sigma * x * c - da
            norm = math.hypot(da, db)
            if norm == 0:
                return False
            nb, na = -da / norm, db / norm
            return plant_stable(alpha + eps * na, beta + eps * nb, kappa, sigma) != plant_stable(
                alpha - eps * na, beta - eps * nb, kappa, sigma
            )

        def switch(x_out: float, x_in: float) -> float:
            # the boundary ends at a corner (another boundary meets it): bisect for it
            for _ in range(40):
                mid = 0.5 * (x_out + x_in)
                if on_boundary(mid):
                    x_in = mid
                else:
                    x_out = mid
            return x_in

        for ws in _curve_samples(kappa, sigma, alpha_range, beta_range, w_max, n_curve):
            keep = np.array([on_boundary(float(x)) for x in ws], dtype=bool)
            for i, j in _split_runs(keep):
                run = list(ws[i:j])
                if i > 0:
                    run.insert(0, switch(float(ws[i - 1]), float(ws[i])))
                if j < len(ws):
                    run.append(switch(float(ws[j]), float(ws[j - 1])))
                if len(run) >= 2:
                    beta, alpha = d_subdivision_curve(np.array(run), kappa, sigma)
                    segments.append(np.column_stack([beta, alpha]))
    else:
        # sigma = 0: Hurwitz, boundary alpha + beta = 0 (with alpha > 0)
        lo, hi = max(a_lo, 0.0, -b_hi), min(a_hi, -b_lo)
        if lo < hi:
            segments.append(np.array([[-lo, lo], [-hi, hi]]))

    alphas = _alpha_rows(alpha_range, n_alpha)
    rows = [_plant_intervals(float(a), kappa, sigma, beta_range) for a in alphas]
    polygons = _rows_to_polygons(alphas, rows)
    return PlantStabilityBoundary(
        kappa=kappa, sigma=sigma, alpha_range=alpha_range, beta_range=beta_range,
        segments=tuple(segments), polygons=tuple(polygons), alpha=alphas,
        intervals=tuple(tuple(r) for r in rows),
    )


def string_band(alpha: float, kappa: float, sigma: float) -> tuple[float, float] | None:
    """The ``beta`` interval where ``|T(jw)| <= 1`` for all ``w`` at fixed ``alpha`` [1/s].

    Writing ``G(w) = c0(w) + beta c1(w)`` with ``c0 = w^2 + alpha^2 - 2 alpha kappa cos(w
    sigma) - 2 alpha w sin(w sigma)`` and ``c1 = 2 alpha - 2 w sin(w sigma)``, the condition
    ``G(w) >= 0`` for all ``w`` is ``sup_{c1 > 0} -c0/c1 <= beta <= inf_{c1 < 0} -c0/c1`` and
    ``c0 >= 0`` where ``c1 = 0``. ``w = 0`` gives ``beta >= kappa - alpha/2``. The search
    range in ``w`` is bounded in closed form (see the code); grid optima are refined.

    This is the gain condition only; combine with :func:`plant_stable` (one point of the
    band decides it, see the module docstring).

    Returns
    -------
    (beta_lower, beta_upper) or None
        ``None`` if the band is empty; ``beta_upper = inf`` when ``sigma = 0``.
    """
    kappa, sigma = _check_plant(kappa, sigma)
    a = _real(alpha, "alpha")
    if a <= 0:
        raise ConfigError(f"alpha = {alpha}: must be > 0 for a string-stability band (gain, 1/s)")
    if sigma == 0:
        return kappa - a / 2, math.inf

    def c0(x: Any) -> Any:
        return x * x + a * a - 2 * a * kappa * np.cos(x * sigma) - 2 * a * x * np.sin(x * sigma)

    def c1(x: Any) -> Any:
        return 2 * a - 2 * x * np.sin(x * sigma)

    def ratio(x: Any) -> Any:
        return -c0(x) / c1(x)

    w_max = a + math.sqrt(2 * a * kappa) + 4 * math.pi / sigma
    for _ in range(6):
        w = np.linspace(0.0, w_max, _grid_size(w_max, sigma))
        v0, v1 = c0(w), c1(w)
        # c1 = 0 with c0 < 0: G(w) = c0 < 0 for every beta
        for i in np.flatnonzero(v1[:-1] * v1[1:] < 0):
            wz = brentq(lambda x: float(c1(x)), float(w[i]), float(w[i + 1]), xtol=1e-15)
            if float(c0(wz)) < 0:
                return None
        pos, neg = v1 > 0, v1 < 0
        with np.errstate(divide="ignore", invalid="ignore"):
            r = np.where(v1 != 0, -v0 / v1, np.nan)
        lower = _refine_masked(lambda x: -float(ratio(x)), w, -r, pos)
        upper = _refine_masked(lambda x: float(ratio(x)), w, r, neg)
        beta_lo = -lower if lower is not None else -math.inf
        beta_hi = upper if upper is not None else math.inf
        # beyond w_need no constraint can tighten the band (bounds derived in the docstring):
        # c1 < 0 side: -c0/c1 >= u/2 - alpha kappa/u, u = w - alpha;
        # c1 > 0 side: -c0/c1 <= -((w - alpha)^2 - 2 alpha kappa)/(2 (w + alpha)).
        need = [0.0]
        if math.isfinite(beta_hi):
            need.append(a + beta_hi + math.sqrt(beta_hi * beta_hi + 2 * a * kappa))
        if math.isfinite(beta_lo):
            disc = beta_lo * beta_lo - 4 * a * beta_lo + 2 * a * kappa
            need.append(a - beta_lo + math.sqrt(max(disc, 0.0)))
        w_need = max(need) * (1 + 1e-9) + 1e-9
        if w_need <= w_max and math.isfinite(beta_hi):
            break
        w_max = max(w_need, 2 * w_max)
    if beta_lo > beta_hi:
        return None
    return beta_lo, beta_hi


def _refine_masked(f: Any, w: np.ndarray, values: np.ndarray, mask: np.ndarray) -> float | None:
    """Minimum of ``f`` over the grid points in ``mask``, refined in each run of ``mask``."""
    best: float | None = None
    for i, j in _split_runs(mask):
        sub_w, sub_v = w[i:j], values[i:j]
        if j - i == 1:
            v = float(sub_v[0])
        elif j - i == 2:
            v = float(min(sub_v))
        else:
            v, _ = _refine_minima(f, sub_w, sub_v, n_refine=3)
        if best is None or v < best:
            best = v
    return best


def string_stability_boundary(
    kappa: float,
    sigma: float,
    alpha_range: tuple[float, float],
    beta_range: tuple[float, float],
    *,
    n_alpha: int = 121,
) -> StringStabilityBoundary:
    """Head-to-tail string-stability boundary: per ``alpha`` row the band of :func:`string_band`,
    kept where the plant is stable (tested at the band's midpoint).

    The string-stable set is a band (for fixed ``alpha`` an interval in ``beta``, because
    ``G`` is affine in ``beta``), bounded below by the low-frequency line ``beta = kappa -
    alpha/2`` (or a low-frequency peak) and above by a resonance peak reaching
    ``|T| = 1``; so the boundary consists of two curves plus caps where the band closes.

    Parameters
    ----------
    kappa, sigma : float
        Range-policy gradient [1/s], delay [s].
    alpha_range, beta_range : (float, float)
        Chart box [1/s].
    n_alpha : int
        Number of ``alpha`` rows.
    """
    kappa, sigma = _check_plant(kappa, sigma)
    alpha_range = _check_range(alpha_range, "alpha_range")
    beta_range = _check_range(beta_range, "beta_range")
    b_lo, b_hi = beta_range
    alphas = _alpha_rows(alpha_range, n_alpha)

    def band_at(a: float) -> tuple[float, float] | None:
        band = string_band(a, kappa, sigma)
        if band is None:
            return None
        lo, hi = band
        probe = 0.5 * (lo + hi) if math.isfinite(hi) else lo + 1.0
        return band if plant_stable(a, probe, kappa, sigma) else None

    bands = [band_at(float(a)) for a in alphas]
    lower = np.array([b[0] if b else np.nan for b in bands])
    upper = np.array([b[1] if b else np.nan for b in bands])
    segments: list[np.ndarray] = []
    polygons: list[np.ndarray] = []
    for i, j in _split_runs(~np.isnan(lower)):
        rows_a = list(alphas[i:j])
        rows_b = [bands[k] for k in range(i, j)]
        caps = []
        # where the band closes between two rows, bisect alpha for the last non-empty band
        for k, nb, end in ((i, i - 1, 0), (j - 1, j, len(rows_a))):
            if not 0 <= nb < len(alphas):
                continue
            a_in, a_out = float(alphas[k]), float(alphas[nb])
            b_in = bands[k]
            for _ in range(40):
                mid = 0.5 * (a_in + a_out)
                b_mid = band_at(mid)
                if b_mid is None:
                    a_out = mid
                else:
                    a_in, b_in = mid, b_mid
            rows_a.insert(end, a_in)
            rows_b.insert(end, b_in)
            if math.isfinite(b_in[1]):
                caps.append(np.array([[b_in[0], a_in], [b_in[1], a_in]]))
        aa = np.array(rows_a)
        lo = np.array([b[0] for b in rows_b])
        hi = np.array([b[1] for b in rows_b])
        segments.append(np.column_stack([lo, aa]))
        if np.all(np.isfinite(hi)):
            segments.append(np.column_stack([hi, aa]))
        segments.extend(cap for cap in caps if cap[0, 0] < cap[1, 0])
        rows = [[(max(l_, b_lo), min(h_, b_hi))] if max(l_, b_lo) < min(h_, b_hi) else []
                for l_, h_ in zip(lo, hi)]
        polygons.extend(_rows_to_polygons(aa, rows))
    return StringStabilityBoundary(
        kappa=kappa, sigma=sigma, alpha_range=alpha_range, beta_range=beta_range,
        alpha=alphas, beta_lower=lower, beta_upper=upper,
        segments=tuple(segments), polygons=tuple(polygons),
    )


def _jsonable_points(arr: np.ndarray) -> list[list[float | None]]:
    return [[(float(x) if math.isfinite(x) else None) for x in row] for row in np.asarray(arr)]


def _jsonable_values(arr: np.ndarray) -> list[float | None]:
    return [(float(x) if math.isfinite(x) else None) for x in np.asarray(arr, dtype=float)]


def chart_data(
    kappa: float,
    sigma: float,
    alpha_range: tuple[float, float] | None = None,
    beta_range: tuple[float, float] | None = None,
    *,
    n_alpha: int = 121,
    n_curve: int = 400,
) -> dict[str, Any]:
    """JSON-able stability chart data for :func:`reports.charts.safety_stability_chart`.

    Returns
    -------
    dict
        ``kappa``, ``sigma``, ``alpha_range``, ``beta_range``; ``plant_boundary``,
        ``plant_region``, ``string_boundary``, ``string_region`` (lists of polylines /
        polygons, each a list of ``[beta, alpha]``); ``string_band`` with per-row
        ``alpha``, ``beta_lower``, ``beta_upper`` (``null`` = empty / unbounded).
    """
    plant = plant_stability_boundary(
        kappa, sigma, alpha_range, beta_range, n_curve=n_curve, n_alpha=n_alpha
    )
    string = string_stability_boundary(
        plant.kappa, plant.sigma, plant.alpha_range, plant.beta_range, n_alpha=n_alpha
    )
    return {
        "kappa": plant.kappa,
        "sigma": plant.sigma,
        "alpha_range": list(plant.alpha_range),
        "beta_range": list(plant.beta_range),
        "plant_boundary": [_jsonable_points(s) for s in plant.segments],
        "plant_region": [_jsonable_points(p) for p in plant.polygons],
        "string_boundary": [_jsonable_points(s) for s in string.segments],
        "string_region": [_jsonable_points(p) for p in string.polygons],
        "string_band": {
            "alpha": _jsonable_values(string.alpha),
            "beta_lower": _jsonable_values(string.beta_lower),
            "beta_upper": _jsonable_values(string.beta_upper),
        },
    }
