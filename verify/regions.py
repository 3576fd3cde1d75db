"""Certified convex regions of CCC gains (docs/regions.md#convexity).

For a fixed state ``x = (h, v, v1)`` and lead acceleration ``a1`` the CCC command is affine
in the gains, ``u_CCC = l0(x) + l(x)·theta`` with ``theta`` two of ``(alpha, beta,
alpha_cc)`` (eq:safecontroller), and the CBF margin (eq:app_CBF) is

    m(x; theta) = c(x) - rho_v sat(u_CCC) + gamma b,     c = (v1 - v) - rho_v1 a1.

``sat`` is monotone and ``rho_v > 0`` (Assumption 1), so with ``y = (c + gamma b)/rho_v``,
``lo`` the lower clip (``-u_low``; ``0`` at ``v = 0``, where the truck does not reverse) and
``up`` the upper clip (``min(u_up, P/(m_eff v))``), the gains that pass at ``x`` are

* none when ``y < lo`` (even full braking fails: the limits allow no safe input there);
* all when ``y >= up`` (even full acceleration passes);
* otherwise exactly the half-plane ``l·theta <= y - l0`` (between the clips ``sat(u) <= y``
  iff ``u <= y``, see :func:`state_cuts`).

The certified set is the intersection of these sets over ``C ∩ D``: it is CONVEX. Hence

* every convex combination of engine-certified gains is safe: the convex hull of certified
  points (the *inner polygon*) is certified by its vertices' certificates;
* each admissible state gives an exact *cut*: a half-plane containing every safe gain, so
  the box intersected with cuts (the *outer polygon*) contains the true safe region.

With ``gamma`` as an axis the margin is affine in ``(theta, gamma)`` too, and the argument
holds when there is no upper input limit (``m >= 0`` iff ``u <= y(gamma)`` and
``y(gamma) >= lo``: two half-planes). With an upper limit the set of passing
``(theta, gamma)`` at one state is ``{y >= lo} ∩ ({u <= y} ∪ {y >= up})``, a union that is
not convex, so convexity is not guaranteed and :func:`compute_region` refuses that case.

Algorithm (:func:`compute_region`): dense sampled states give float half-planes; LPs over
them (cvxpy + Clarabel) give the Chebyshev centre (a first interior point) and support
points in many directions, whose binding states become exact cuts. Then, repeatedly, the
inner edge with the largest gap to the outer polygon picks the outer vertex farthest
beyond it; that point is checked against the sampled states (a violated state gives an
exact cut at once) and otherwise sent to the engine (``verify.engine.certify``, exact
certificates): certified -> a new inner vertex, falsified -> an exact cut from the
counterexample (deepened by a local search), inconclusive -> bisection between the inner
polygon and that point. It stops at ``area(inner)/area(outer) >= tightness`` or at the
time budget. Every inner vertex is engine-certified (method ``"engine"``); nothing else
is counted as certified.
"""

from __future__ import annotations

import concurrent.futures as cf
import dataclasses
import enum
import functools
import math
import time
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Callable, Iterable, Sequence

import numpy as np

from controllers.ccc_law import ccc_command, ccc_command_exact
from controllers.errors import ConfigError
from controllers.exact import fraction_str, parse_fraction, to_fraction
from controllers.saturation import lower_limit, upper_limit, upper_limit_exact

__all__ = [
    "AXES",
    "CONVEXITY_WORDS",
    "DEFAULT_RANGES",
    "RegionStatus",
    "StateCut",
    "Cut",
    "CertifiedVertex",
    "RegionResult",
    "compute_region",
    "parse_axes",
    "parse_range",
    "region_box",
    "check_convexity",
    "state_cuts",
    "make_cut",
    "gains_config",
    "convex_hull",
    "polygon_area",
    "box_polygon",
    "clip_polygon",
    "polygon_points",
    "outer_polygon",
    "canonical_polygon",
    "point_in_polygon",
    "molnar_closed_form_region",
    "molnar_chart_region",
]

#: The gains a region may be drawn over (two at a time).
AXES = ("alpha", "beta", "alpha_cc", "gamma")

#: Default ranges of the axes [1/s] when ``--range`` is not given.
DEFAULT_RANGES: dict[str, tuple[Fraction, Fraction]] = {
    "alpha": (Fraction(0), Fraction(2)),
    "beta": (Fraction(0), Fraction(2)),
    "alpha_cc": (Fraction(0), Fraction(2)),
    "gamma": (Fraction(1, 20), Fraction(2)),
}

Point = tuple[Fraction, Fraction]
Line = tuple[Fraction, Fraction, Fraction]  # (a_x, a_y, b): a·z <= b
Box = tuple[tuple[Fraction, Fraction], tuple[Fraction, Fraction]]

CONVEXITY_WORDS = (
    "For a fixed state x = (h, v, v1) and lead acceleration a1, u_CCC is affine in the gains "
    "(eq:safecontroller) and the CBF margin m = (v1 - v) - rho_v sat(u_CCC) - rho_v1 a1 + gamma b "
    "(eq:app_CBF) has sat monotone and rho_v > 0 (Assumption 1); so the gains with m(x) >= 0 form a "
    "half-plane, the whole plane, or nothing (docs/regions.md#convexity; with gamma as an axis and no upper "
    "input limit: an intersection of two half-planes). The safe set C ∩ D does not depend on the "
    "gains, so the set of gains satisfying the CBF condition on all of C ∩ D is an intersection of "
    "convex sets, hence convex. Each vertex of the inner polygon has an engine certificate (exact, "
    "re-checkable) that m >= 0 on C ∩ D for its gains; every point of the polygon is a convex "
    "combination of the vertices and therefore satisfies m >= 0 at every state too: the whole "
    "polygon is certified."
)


class RegionStatus(enum.Enum):
    """Outcome of a region computation."""

    NONEMPTY = "non-empty"  #: at least one engine-certified gain
    EMPTY = "empty"  #: proven: no gain in the box satisfies the CBF condition
    UNDECIDED = "undecided"  #: neither (time budget, inconclusive engine runs)

    @property
    def exit_code(self) -> int:
        return {"non-empty": 0, "empty": 1, "undecided": 3}[self.value]


# ---------------------------------------------------------------------------------------
# arguments
# ---------------------------------------------------------------------------------------


def _gain_name(name: str) -> str:
    """A gain by its bare name or, as ``cbfcert sweep --over`` names parameters, by its
    ``table.key`` (``ccc.alpha``, ``cbf.gamma``)."""
    name = name.strip()
    for table, gains in (("ccc.", ("alpha", "beta", "alpha_cc")), ("cbf.", ("gamma",))):
        if name.startswith(table) and name[len(table):] in gains:
            return name[len(table):]
    return name


def parse_axes(text: str | Sequence[str]) -> tuple[str, str]:
    """``"alpha,beta"`` (or ``"ccc.alpha,ccc.beta"``) -> ``("alpha", "beta")``; two distinct
    names of :data:`AXES`."""
    names = [_gain_name(t) for t in (text.split(",") if isinstance(text, str) else text)]
    if len(names) != 2 or len(set(names)) != 2 or any(n not in AXES for n in names):
        raise ConfigError(
            f"--axes {text if isinstance(text, str) else ','.join(text)!r}: must name two different "
            f"gains of {', '.join(AXES)}, e.g. --axes alpha,beta"
        )
    return names[0], names[1]


def parse_range(text: str) -> tuple[str, tuple[Fraction, Fraction]]:
    """``"alpha=0:2"`` (or ``"ccc.alpha=0:2"``) -> ``("alpha", (0, 2))`` (exact numbers)."""
    if "=" not in text or ":" not in text:
        raise ConfigError(f"--range {text!r}: write name=low:high, e.g. --range alpha=0:1.2")
    name, _, spec = text.partition("=")
    name = _gain_name(name)
    lo_t, _, hi_t = spec.partition(":")
    lo = parse_fraction(lo_t, f"--range {name} low")
    hi = parse_fraction(hi_t, f"--range {name} high")
    return name, (lo, hi)


#: Largest bound of a box [1/s]: the plausible ranges of alpha, beta, alpha_cc and of gamma.
MAX_GAIN = 100
MAX_GAMMA = 1000


def _short(x: Fraction) -> str:
    text = fraction_str(x)
    if len(text) <= 30:
        return text
    try:
        return f"{float(x):.6g}"
    except OverflowError:
        return "1e+308 or more"


def region_box(axes: tuple[str, str], ranges: dict[str, tuple[object, object]] | None = None) -> Box:
    """The box of the two axes: given ranges or :data:`DEFAULT_RANGES`, validated.

    Raises
    ------
    ConfigError
        A range for a name that is not an axis, ``low >= high``, a negative gain bound, or
        ``gamma <= 0``.
    """
    ranges = dict(ranges or {})
    for name in ranges:
        if name not in axes:
            raise ConfigError(
                f"--range {name}=...: {name!r} is not one of the axes {axes[0]},{axes[1]}; "
                "give ranges only for the axes"
            )
    box = []
    for ax in axes:
        lo, hi = ranges.get(ax, DEFAULT_RANGES[ax])
        lo, hi = to_fraction(lo, f"{ax} low"), to_fraction(hi, f"{ax} high")
        if not lo < hi:
            raise ConfigError(f"--range {ax}={fraction_str(lo)}:{fraction_str(hi)}: needs low < high")
        if ax == "gamma" and lo <= 0:
            raise ConfigError(
                f"--range gamma={fraction_str(lo)}:{fraction_str(hi)}: gamma must be > 0 "
                "(class-K gain); use e.g. gamma=0.05:2"
            )
        if lo < 0:
            raise ConfigError(
                f"--range {ax}={fraction_str(lo)}:{fraction_str(hi)}: gains must be >= 0; "
                f"use e.g. {ax}=0:{fraction_str(hi)}"
            )
        top = MAX_GAMMA if ax == "gamma" else MAX_GAIN
        if hi > top:  # the plausible range of the gains (controllers.CCCParams, [cbf] gamma)
            raise ConfigError(
                f"--range {ax}=...: high = {_short(hi)} is outside the plausible range of {ax} "
                f"[0, {top}] (1/s); use e.g. {ax}=0:2"
            )
        box.append((lo, hi))
    return (box[0], box[1])


def check_convexity(config, axes: tuple[str, str]) -> None:
    """Raise :class:`ConfigError` where convexity of the region is not guaranteed.

    With ``gamma`` as an axis and an upper input limit (``max_accel`` or ``max_power``
    finite), the passing ``(theta, gamma)`` at one state form a non-convex union (module
    docstring), so certified vertices would not certify a polygon.
    """
    impl = config.implementation
    if impl.tau_a > 0 and impl.lag_window is None:
        # the default window s0 depends on the gains (verify.robust.default_lag_window), so the
        # vertices would prove (R) for different (s0, eps, E); the half-plane argument at a fixed
        # (x, e, a1, a_w) needs one condition for every gain (docs/implementation.md)
        raise ConfigError(
            f"[implementation] tau_a = {_short(impl.tau_a)} without lag_window: the default lag window depends on "
            f"the gains, so the vertices of a region over ({axes[0]}, {axes[1]}) would prove different robust "
            "conditions and would not certify the polygon; give lag_window (compute_region chooses one for the "
            "whole box with verify.robust.with_common_lag_window)")
    if "gamma" in axes:
        # the argument needs rho_v > 0: where rho_v < 0 the passing set at a state is
        # {sat(u) >= y}, and the LOWER limit then makes it a non-convex union in (theta, gamma)
        from .assumption1 import check_assumption1

        a1 = check_assumption1(config.rho, config.domain)
        if a1.verdict.value != "proven":
            raise ConfigError(
                f"--axes {axes[0]},{axes[1]}: with gamma as an axis the region is convex only where rho_v > 0 "
                f"on D (Assumption 1), which is {a1.verdict.value} here: where rho_v <= 0 the gains passing at a "
                "state form a non-convex union in (theta, gamma), so certifying vertices would not certify the "
                "polygon; fix gamma in [cbf] and use two of alpha, beta, alpha_cc")
    if "gamma" in axes and (config.limits.u_up is not None or config.limits.max_power is not None):
        raise ConfigError(
            f"--axes {axes[0]},{axes[1]}: with gamma as an axis the region is convex only without an "
            "upper input limit (max_accel = inf and max_power = inf): with one, the gains passing at a "
            "state form {y >= lo} ∩ ({u <= y} ∪ {y >= up}) with y affine in gamma, which is not convex, "
            "so certifying vertices would not certify the polygon; fix gamma in [cbf] and use two of "
            "alpha, beta, alpha_cc, or remove the upper limits"
        )


def gains_config(base, axes: tuple[str, str], point: Sequence[Fraction]):
    """``config_with(base, axes[0]=point[0], axes[1]=point[1])`` (exact)."""
    from .config import config_with

    return config_with(base, **{axes[0]: Fraction(point[0]), axes[1]: Fraction(point[1])})


# ---------------------------------------------------------------------------------------
# exact plane geometry
# ---------------------------------------------------------------------------------------


def _cross(o: Point, a: Point, b: Point) -> Fraction:
    return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])


def convex_hull(points: Iterable[Sequence[Fraction]]) -> list[Point]:
    """Exact convex hull, counter-clockwise from the lexicographically least point,
    without collinear points (Andrew's monotone chain)."""
    pts = sorted({(Fraction(p[0]), Fraction(p[1])) for p in points})
    if len(pts) <= 2:
        return pts
    lower: list[Point] = []
    for p in pts:
        while len(lower) >= 2 and _cross(lower[-2], lower[-1], p) <= 0:
            lower.pop()
        lower.append(p)
    upper: list[Point] = []
    for p in reversed(pts):
        while len(upper) >= 2 and _cross(upper[-2], upper[-1], p) <= 0:
            upper.pop()
        upper.append(p)
    return lower[:-1] + upper[:-1]


def polygon_area(points: Sequence[Point]) -> Fraction:
    """Exact area (shoelace) of a simple polygon given counter-clockwise; 0 if degenerate."""
    n = len(points)
    if n < 3:
        return Fraction(0)
    s = Fraction(0)
    for i in range(n):
        x0, y0 = points[i]
        x1, y1 = points[(i + 1) % n]
        s += x0 * y1 - x1 * y0
    return abs(s) / 2


def canonical_polygon(points: Sequence[Point]) -> list[Point]:
    """A convex polygon's vertices without repeats or collinear points, counter-clockwise
    from the lexicographically least vertex (the form :func:`convex_hull` returns)."""
    return convex_hull(points)


def box_polygon(box: Box) -> list[tuple[Point, Line]]:
    """The box as a clip polygon: ``(vertex, line of the edge to the next vertex)``, ccw."""
    (x0, x1), (y0, y1) = box
    z = Fraction(0)
    return [((x0, y0), (z, Fraction(-1), -y0)), ((x1, y0), (Fraction(1), z, x1)),
            ((x1, y1), (z, Fraction(1), y1)), ((x0, y1), (Fraction(-1), z, -x0))]


def _meet(e: Line, l: Line, p: Point, q: Point, fp: Fraction, fq: Fraction) -> Point:
    det = e[0] * l[1] - e[1] * l[0]
    if det != 0:
        return ((e[2] * l[1] - e[1] * l[2]) / det, (e[0] * l[2] - e[2] * l[0]) / det)
    t = fp / (fp - fq)
    return (p[0] + t * (q[0] - p[0]), p[1] + t * (q[1] - p[1]))


def clip_polygon(poly: list[tuple[Point, Line]], line: Line) -> list[tuple[Point, Line]]:
    """Exact Sutherland-Hodgman clip of a convex polygon by ``a·z <= b``.

    New vertices are computed as the meet of two original lines (not by interpolation), so
    their denominators stay small. Returns ``[]`` when less than a triangle is left.
    """
    a0, a1, b = line
    out: list[tuple[Point, Line]] = []
    n = len(poly)
    for i in range(n):
        p, e = poly[i]
        q = poly[(i + 1) % n][0]
        fp = a0 * p[0] + a1 * p[1] - b
        fq = a0 * q[0] + a1 * q[1] - b
        if fp <= 0:
            out.append((p, e))
            if fq > 0:
                out.append((_meet(e, line, p, q, fp, fq), line))
        elif fq <= 0:
            out.append((_meet(e, line, p, q, fp, fq), e))
    # a repeated vertex keeps the edge leaving it (its last occurrence)
    clean: list[tuple[Point, Line]] = []
    for v, e in out:
        if clean and clean[-1][0] == v:
            clean[-1] = (v, e)
        else:
            clean.append((v, e))
    while len(clean) > 1 and clean[0][0] == clean[-1][0]:
        clean.pop()  # cyclically the first entry is the later occurrence
    if len(clean) < 3 or polygon_area([v for v, _ in clean]) == 0:
        return []
    return clean


def polygon_points(poly: list[tuple[Point, Line]]) -> list[Point]:
    """The vertices of a clip polygon in canonical form."""
    return canonical_polygon([v for v, _ in poly])


def outer_polygon(box: Box, lines: Iterable[Line]) -> list[tuple[Point, Line]]:
    """``box ∩ {a·z <= b for each line}`` as a clip polygon (``[]`` when empty or flat)."""
    poly = box_polygon(box)
    for ln in lines:
        if not poly:
            break
        poly = clip_polygon(poly, ln)
    return poly


def point_in_polygon(points: Sequence[Point], z: Sequence[Fraction]) -> bool:
    """Exact: ``z`` lies in the closed convex polygon ``points`` (ccw)."""
    n = len(points)
    if n < 3:
        return False
    zz = (Fraction(z[0]), Fraction(z[1]))
    return all(_cross(points[i], points[(i + 1) % n], zz) >= 0 for i in range(n))


def _poly_line_values(poly_pts: Sequence[Point], line: Line) -> list[Fraction]:
    return [line[0] * p[0] + line[1] * p[1] - line[2] for p in poly_pts]


# ---------------------------------------------------------------------------------------
# cuts: exact half-planes from states
# ---------------------------------------------------------------------------------------


@dataclass(frozen=True, kw_only=True)
class StateCut:
    """What one state says about the gains (exact).

    Attributes
    ----------
    infeasible : str or None
        Words when no gain passes at this state (then ``forms`` is empty).
    forms : tuple of (kind, Line)
        Half-planes ``a·z <= b`` of the axes that every passing gain satisfies. ``kind``:
        ``"input-bound"`` (``u_CCC <= y``) or ``"braking-limit"`` (``y >= lo``, gamma axis).
    """

    infeasible: str | None
    forms: tuple[tuple[str, Line], ...]


def _lower_clip(limits, v: Fraction) -> Fraction | None:
    lo = None if limits.u_low is None else -limits.u_low
    if v == 0:  # a stopped truck does not reverse: u_eff = max(sat(u), 0)
        lo = Fraction(0) if lo is None else max(lo, Fraction(0))
    return lo


def _admissible(config, h: Fraction, v: Fraction, v1: Fraction, a1: Fraction) -> bool:
    from .margin import exact_margin

    return exact_margin(config, h, v, v1, a1) is not None


def _law_coefficients(config, axes: tuple[str, str], h: Fraction, v: Fraction, v1: Fraction
                      ) -> tuple[Fraction, tuple[Fraction, Fraction]]:
    """``u_CCC = l0 + l·z`` at ``(h, v, v1)`` for the axis gains ``z`` (exact; gamma: 0)."""
    ccc = config.ccc
    gains = {"alpha": ccc.alpha, "beta": ccc.beta, "alpha_cc": ccc.alpha_cc}
    zero = {k: (Fraction(0) if k in axes else x) for k, x in gains.items()}
    l0 = ccc_command_exact(dataclasses.replace(ccc, **zero), h, v, v1)
    ls = []
    for ax in axes:
        if ax == "gamma":
            ls.append(Fraction(0))
        else:
            unit = {k: Fraction(1 if k == ax else 0) for k in gains}
            ls.append(ccc_command_exact(dataclasses.replace(ccc, **unit), h, v, v1))
    return l0, (ls[0], ls[1])


def state_cuts(config, axes: tuple[str, str], h: Fraction, v: Fraction, v1: Fraction,
               a1: Fraction) -> StateCut:
    """The exact constraint that the state ``(h, v, v1, a1)`` puts on the axis gains.

    With ``y = (c + gamma b)/rho_v``: ``y < lo`` -> no gain passes; ``y >= up`` -> every gain
    passes; otherwise passing <=> ``u_CCC(z) <= y`` (``lo <= y < up``: if ``u <= y`` then
    ``sat(u) <= max(lo, y) = y``; if ``u > y`` then ``min(u, up) > y`` so ``sat(u) > y``).
    With gamma an axis (no upper limit): ``rho_v l·z - b gamma <= c - rho_v l0`` and, with a
    braking limit, ``-b gamma <= c - rho_v lo``.

    Raises
    ------
    ConfigError
        The state is not admissible (outside ``C ∩ D`` or the ``a1`` boundary rules).
    """
    h, v, v1, a1 = (to_fraction(x, n) for x, n in ((h, "h"), (v, "v"), (v1, "v1"), (a1, "a1")))
    if not _admissible(config, h, v, v1, a1):
        raise ConfigError(
            f"state h={fraction_str(h)}, v={fraction_str(v)}, v1={fraction_str(v1)}, a1={fraction_str(a1)}: "
            "not an admissible state of C ∩ D (h >= rho, (v, v1) in D, a1 in range and its boundary rules)"
        )
    rho, rv, rv1 = config.rho.exact(v, v1)
    b = h - rho
    c = (v1 - v) - rv1 * a1
    lo = _lower_clip(config.limits, v)
    up = upper_limit_exact(v, config.limits)
    l0, (la, lb) = _law_coefficients(config, axes, h, v, v1)
    if rv <= 0:  # the margin does not fall with u: no constraint on the gains
        return StateCut(infeasible=None, forms=())
    def num(x: Fraction) -> str:
        return fraction_str(x) if x.denominator <= 100 else f"{fraction_str(x)} (≈ {float(x):.5g})"

    where = f"at h = {num(h)} m, v = {num(v)} m/s, v1 = {num(v1)} m/s, a1 = {num(a1)} m/s^2"

    if "gamma" not in axes:
        y = (c + config.gamma * b) / rv
        if lo is not None and y < lo:
            return StateCut(infeasible=(
                f"no gains work: {where} the limits allow no safe input: the CBF condition needs "
                f"u_eff <= {num(y)} m/s^2 but the input cannot go below "
                f"{fraction_str(lo)} m/s^2" + (" (the stopped truck does not reverse)" if v == 0 else
                                                " (-u_low)")), forms=())
        if up is not None and y >= up:
            return StateCut(infeasible=None, forms=())
        line: Line = (la, lb, y - l0)
        if la == 0 and lb == 0:
            if line[2] < 0:
                return StateCut(infeasible=(
                    f"no gains in the axes work: {where} the command does not depend on "
                    f"{axes[0]}, {axes[1]} and exceeds the largest input the condition allows, "
                    f"{num(y)} m/s^2"), forms=())
            return StateCut(infeasible=None, forms=())
        return StateCut(infeasible=None, forms=(("input-bound", line),))
    gi = axes.index("gamma")
    forms: list[tuple[str, Line]] = []
    coef = [rv * la, rv * lb]
    coef[gi] -= b
    line = (coef[0], coef[1], c - rv * l0)
    if coef[0] == 0 and coef[1] == 0:
        if line[2] < 0:
            return StateCut(infeasible=(
                f"no gains in the axes work: {where} the margin is {fraction_str(line[2])} < 0 whatever "
                f"{axes[0]}, {axes[1]}"), forms=())
    else:
        forms.append(("input-bound", line))
    if lo is not None:
        bc = [Fraction(0), Fraction(0)]
        bc[gi] = -b
        bl = (bc[0], bc[1], c - rv * lo)
        if b == 0:
            if bl[2] < 0:
                return StateCut(infeasible=(
                    f"no gains work: {where} (on the boundary b = 0) the limits allow no safe input: "
                    f"the condition needs u_eff <= {fraction_str(c / rv)} m/s^2 below the lowest input "
                    f"{fraction_str(lo)} m/s^2"), forms=())
        else:
            forms.append(("braking-limit", bl))
    return StateCut(infeasible=None, forms=tuple(forms))


@dataclass(frozen=True, kw_only=True)
class Cut:
    """An exact cutting plane: every safe gain satisfies ``normal·z <= bound``.

    Attributes
    ----------
    state : (h, v, v1, a1)
        The admissible state it comes from [m, m/s, m/s, m/s^2].
    kind : str
        ``"input-bound"`` or ``"braking-limit"`` (see :func:`state_cuts`).
    normal, bound
        The half-plane in the axes' coordinates (exact).
    witness : (Fraction, Fraction)
        Gains in the box beyond the cut, ...
    witness_margin : Fraction
        ... whose exact margin at ``state`` is this negative number.
    source : str
        ``"engine counterexample"``, ``"sampled state"`` or ``"local search"``.
    """

    state: tuple[Fraction, Fraction, Fraction, Fraction]
    kind: str
    normal: tuple[Fraction, Fraction]
    bound: Fraction
    witness: tuple[Fraction, Fraction]
    witness_margin: Fraction
    source: str

    @property
    def line(self) -> Line:
        return (self.normal[0], self.normal[1], self.bound)

    def inequality(self, axes: tuple[str, str]) -> str:
        terms = []
        for c, n in zip(self.normal, axes):
            if c:
                terms.append(f"{'-' if c < 0 else '+'} {fraction_str(abs(c))}*{n}")
        text = " ".join(terms).lstrip("+ ") if terms else "0"
        return f"{text} <= {fraction_str(self.bound)}"


def make_cut(config, axes: tuple[str, str], state: Sequence[Fraction], candidates: Sequence[Point], *,
             source: str, kind: str | None = None) -> Cut | None:
    """The exact cut of ``state`` that excludes the most of ``candidates`` (e.g. the current
    outer polygon's vertices, or a falsified gain), with the most violating candidate as
    witness whose exact margin is confirmed negative; ``None`` if no form excludes any."""
    from .margin import exact_margin

    h, v, v1, a1 = (Fraction(x) for x in state)
    sc = state_cuts(config, axes, h, v, v1, a1)
    best = None
    for k, line in sc.forms:
        if kind is not None and k != kind:
            continue
        vals = _poly_line_values(candidates, line)
        i = max(range(len(vals)), key=lambda j: vals[j]) if vals else None
        if i is None or vals[i] <= 0:
            continue
        norm = math.hypot(float(line[0]), float(line[1])) or 1.0
        depth = float(vals[i]) / norm
        if best is None or depth > best[0]:
            best = (depth, k, line, candidates[i])
    if best is None:
        return None
    _, k, line, w = best
    cx = exact_margin(gains_config(config, axes, w), h, v, v1, a1)
    if cx is None or cx.margin >= 0:  # pragma: no cover - the derivation says it must be negative
        raise AssertionError(f"cut witness {w} has margin {None if cx is None else cx.margin} >= 0")
    return Cut(state=(h, v, v1, a1), kind=k, normal=(line[0], line[1]), bound=line[2],
               witness=(w[0], w[1]), witness_margin=cx.margin, source=source)


# ---------------------------------------------------------------------------------------
# sampled states (float64): half-planes for LPs and quick checks
# ---------------------------------------------------------------------------------------

_NICE_DENS = (1, 2, 3, 4, 5, 6, 8, 10, 12, 15, 16, 20, 25, 30, 32, 40, 50, 64, 100, 128, 200,
              250, 500, 1000, 2000, 5000, 10**4, 10**5, 10**6)


def _nice(x: float, lo: Fraction, hi: Fraction, tol: float) -> Fraction:
    """The rational with the smallest denominator within ``tol`` of ``x`` in ``[lo, hi]``."""
    if x <= float(lo) + tol * 1e-3:
        return lo
    if x >= float(hi) - tol * 1e-3:
        return hi
    for den in _NICE_DENS:
        f = Fraction(round(x * den), den)
        if lo <= f <= hi and abs(float(f) - x) <= tol:
            return f
    return min(max(Fraction(x), lo), hi)


class _Samples:
    """Sampled admissible states and their float half-planes in unit-box coordinates ``s``
    (``z = lo + w s``); rows normalised to ``|a| = 1``. A state is stored as ``(b, v, v1, a1)``
    with ``b`` the height above the lowest admissible headway: ``h = max(rho, 0) + b``."""

    def __init__(self, config, axes: tuple[str, str], box: Box, *, seed: int = 0,
                 n_grid: int = 33, n_random: int = 40_000) -> None:
        self.config, self.axes, self.box = config, axes, box
        self.zlo = np.array([float(box[0][0]), float(box[1][0])])
        self.w = np.array([float(box[0][1] - box[0][0]), float(box[1][1] - box[1][0])])
        dom, ccc = config.domain, config.ccc
        rng = np.random.default_rng(seed)
        self.h_exact: list[Fraction] = []
        vlo, vhi = float(dom.v[0]), float(dom.v[1])
        v1lo, v1hi = float(dom.v1[0]), float(dom.v1[1])
        h_law = float(ccc.h_law_constant)
        g = np.linspace(0.0, 1.0, n_grid)
        vg, wg = vlo + (vhi - vlo) * g, v1lo + (v1hi - v1lo) * g
        rho_min = float(np.min(config.rho(*np.meshgrid(vg, wg))))
        self.b_max = max(h_law - rho_min, 1.0) * 1.2
        bb = np.concatenate([[0.0], np.geomspace(1e-3, 1.0, 23)]) * self.b_max
        B_, V_, W_ = np.meshgrid(bb, vg, wg, indexing="ij")
        parts_b, parts_v, parts_w, parts_h = [B_.ravel()], [V_.ravel()], [W_.ravel()], [np.full(B_.size, -1)]
        # states on the law's breakpoints (h = h_st, h_go, h_CC and just above the jump)
        breaks = [ccc.h_st, ccc.h_go] + ([ccc.h_cc, ccc.h_cc + Fraction(1, 10**6)]
                                         if ccc.variant.value == "tapered" else [])
        g2 = np.linspace(0.0, 1.0, 2 * n_grid + 1)
        Vb, Wb = np.meshgrid(vlo + (vhi - vlo) * g2, v1lo + (v1hi - v1lo) * g2, indexing="ij")
        Vb, Wb = Vb.ravel(), Wb.ravel()
        rb = config.rho(Vb, Wb)
        for hb in breaks:
            self.h_exact.append(Fraction(hb))
            bh = float(hb) - np.maximum(rb, 0.0)
            sel = bh >= 0
            parts_b.append(bh[sel]); parts_v.append(Vb[sel]); parts_w.append(Wb[sel])
            parts_h.append(np.full(int(sel.sum()), len(self.h_exact) - 1))
        n = n_random
        parts_b.append(rng.uniform(0, 1, n) ** 2 * self.b_max)
        parts_v.append(rng.uniform(vlo, vhi, n)); parts_w.append(rng.uniform(v1lo, v1hi, n))
        parts_h.append(np.full(n, -1))
        b = np.concatenate(parts_b); v = np.concatenate(parts_v); v1 = np.concatenate(parts_w)
        hcode = np.concatenate(parts_h)
        ok = np.ones(b.shape, dtype=bool)
        if dom.closing_max is not None:
            ok &= np.abs(v - v1) <= float(dom.closing_max)
        b, v, v1, hcode = b[ok], v[ok], v1[ok], hcode[ok]
        a1s = []
        for a in (dom.a1[0], dom.a1[1]):
            av = np.full(b.shape, float(a))
            if a < 0:
                av = np.where(v1 <= v1lo, 0.0, av)
            if a > 0:
                av = np.where(v1 >= v1hi, 0.0, av)
            a1s.append(av)
        self.b = np.concatenate([b, b]); self.v = np.concatenate([v, v]); self.v1 = np.concatenate([v1, v1])
        self.a1 = np.concatenate(a1s); self.hcode = np.concatenate([hcode, hcode])
        self._rows()

    def add_states(self, b, v, v1, a1, hcode=None) -> None:
        """Append states (float arrays; ``hcode`` >= 0 marks an exact breakpoint headway) and
        rebuild the rows."""
        self.b = np.concatenate([self.b, b]); self.v = np.concatenate([self.v, v])
        self.v1 = np.concatenate([self.v1, v1]); self.a1 = np.concatenate([self.a1, a1])
        self.hcode = np.concatenate([self.hcode, np.full(len(b), -1) if hcode is None else hcode])
        self._rows()

    def state_rows(self, b, v, v1, a1):
        """Float rows of states: ``(A (k, 2), c (k,), kind (k,), idx (k,), infeasible mask)``
        in unit-box coordinates, ``A`` normalised. ``idx`` indexes the given states."""
        cfg, axes = self.config, self.axes
        rho = cfg.rho(v, v1)
        rv = cfg.rho.rho_v(v, v1) * np.ones_like(v)
        rv1 = cfg.rho.rho_v1(v, v1) * np.ones_like(v)
        h = np.maximum(rho, 0.0) + b  # b here: height above the lowest admissible h = max(rho, 0)
        b = h - rho
        ccc = cfg.ccc
        gains = {"alpha": ccc.alpha, "beta": ccc.beta, "alpha_cc": ccc.alpha_cc}
        zero = {k: (Fraction(0) if k in axes else x) for k, x in gains.items()}
        l0 = ccc_command(dataclasses.replace(ccc, **zero), h, v, v1)
        ls = []
        for ax in axes:
            if ax == "gamma":
                ls.append(np.zeros_like(v))
            else:
                unit = {k: Fraction(1 if k == ax else 0) for k in gains}
                ls.append(ccc_command(dataclasses.replace(ccc, **unit), h, v, v1))
        c = (v1 - v) - rv1 * a1
        lo = np.full_like(v, lower_limit(cfg.limits))
        lo = np.where(v == 0, np.maximum(lo, 0.0), lo)
        up = upper_limit(v, cfg.limits)
        pos = rv > 0
        A_list, c_list, kind_list, idx_list = [], [], [], []
        infeasible = np.zeros(v.shape, dtype=bool)
        if "gamma" not in axes:
            y = np.where(pos, (c + float(cfg.gamma) * b) / np.where(pos, rv, 1.0), np.inf)
            infeasible |= pos & (y < lo)
            sel = pos & (y >= lo) & (y < up)
            A = np.stack([ls[0], ls[1]], axis=1)[sel]
            cc = (y - l0)[sel]
            A_list.append(A); c_list.append(cc); kind_list.append(np.zeros(len(cc), dtype=int))
            idx_list.append(np.nonzero(sel)[0])
        else:
            gi = axes.index("gamma")
            coef = [rv * ls[0], rv * ls[1]]
            coef[gi] = coef[gi] - b
            A = np.stack(coef, axis=1)[pos]
            A_list.append(A); c_list.append((c - rv * l0)[pos])
            kind_list.append(np.zeros(int(pos.sum()), dtype=int)); idx_list.append(np.nonzero(pos)[0])
            if np.isfinite(lo).any():
                fin = pos & np.isfinite(lo)
                bc = [np.zeros_like(v), np.zeros_like(v)]
                bc[gi] = -b
                A2 = np.stack(bc, axis=1)[fin]
                c2 = (c - rv * np.where(np.isfinite(lo), lo, 0.0))[fin]
                infeasible |= fin & (b <= 0) & (c - rv * np.where(np.isfinite(lo), lo, 0.0) < 0)
                A_list.append(A2); c_list.append(c2); kind_list.append(np.ones(len(c2), dtype=int))
                idx_list.append(np.nonzero(fin)[0])
        A = np.concatenate(A_list) if A_list else np.zeros((0, 2))
        cc = np.concatenate(c_list) if c_list else np.zeros(0)
        kind = np.concatenate(kind_list) if kind_list else np.zeros(0, dtype=int)
        idx = np.concatenate(idx_list) if idx_list else np.zeros(0, dtype=int)
        # to unit-box coordinates: a·z = a·zlo + (a*w)·s
        cs = cc - A @ self.zlo
        As = A * self.w
        nrm = np.linalg.norm(As, axis=1)
        flat = nrm <= 1e-12 * (1.0 + np.abs(cs))
        infeasible[idx[flat & (cs < 0)]] = True
        keep = ~flat
        As, cs, kind, idx, nrm = As[keep], cs[keep], kind[keep], idx[keep], nrm[keep]
        As = As / nrm[:, None]
        cs = cs / nrm
        # rows that do not cut the unit box say nothing here
        reach = np.maximum(As[:, 0], 0) + np.maximum(As[:, 1], 0)
        cutting = cs < reach
        return As[cutting], cs[cutting], kind[cutting], idx[cutting], infeasible

    def _rows(self) -> None:
        A, c, kind, idx, inf = self.state_rows(self.b, self.v, self.v1, self.a1)
        self.A, self.c, self.kind, self.idx, self.infeasible = A, c, kind, idx, inf
        # a reduced set for the LPs: per direction bin the row closest to the box centre
        if len(c):
            ang = np.arctan2(A[:, 1], A[:, 0])
            bins = np.floor((ang + np.pi) / (2 * np.pi) * 2048).astype(int)
            d = c - A @ np.array([0.5, 0.5])
            order = np.lexsort((d, bins))
            first = np.ones(len(order), dtype=bool)
            first[1:] = bins[order][1:] != bins[order][:-1]
            self.lp_rows = order[first]
        else:
            self.lp_rows = np.zeros(0, dtype=int)

    def exact_state(self, i: int) -> tuple[Fraction, Fraction, Fraction, Fraction] | None:
        """A rational admissible state at (or next to) sampled state ``i``."""
        dom = self.config.domain
        v = _nice(float(self.v[i]), *dom.v, tol=1e-6 * float(dom.v[1] - dom.v[0] or 1))
        v1 = _nice(float(self.v1[i]), *dom.v1, tol=1e-6 * float(dom.v1[1] - dom.v1[0] or 1))
        a = float(self.a1[i])
        a1 = Fraction(0) if a == 0 else (dom.a1[0] if a < 0 else dom.a1[1])
        try:
            rho = self.config.rho.exact(v, v1)[0]
        except Exception:
            return None
        code = int(self.hcode[i])
        if code >= 0 and self.h_exact[code] >= rho:
            h = self.h_exact[code]
        else:
            b = _nice(float(self.b[i]), Fraction(0), Fraction(10**9), tol=1e-7 * self.b_max)
            h = max(rho, Fraction(0)) + b
        if not _admissible(self.config, h, v, v1, a1):
            return None
        return (h, v, v1, a1)

    def violated(self, z: Point, tol: float = 1e-9) -> np.ndarray:
        """Indices of rows violated at gains ``z``, deepest first."""
        s = (np.array([float(z[0]), float(z[1])]) - self.zlo) / self.w
        depth = self.A @ s - self.c
        bad = np.nonzero(depth > tol)[0]
        return bad[np.argsort(-depth[bad])]

    def to_s(self, z: Sequence[Fraction]) -> np.ndarray:
        return (np.array([float(z[0]), float(z[1])]) - self.zlo) / self.w

    def line_to_s(self, line: Line) -> tuple[np.ndarray, float]:
        a = np.array([float(line[0]), float(line[1])])
        cs = float(line[2]) - a @ self.zlo
        As = a * self.w
        n = np.linalg.norm(As) or 1.0
        return As / n, cs / n


class _LP:
    """Support-function and Chebyshev-centre LPs over half-planes in unit-box coordinates
    (cvxpy + Clarabel). Floating point: only used to place candidates, never as proof."""

    def __init__(self, A: np.ndarray, c: np.ndarray) -> None:
        import cvxpy as cp

        self.A, self.c = A, c
        self._s = cp.Variable(2)
        self._d = cp.Parameter(2)
        cons = [self._s >= 0, self._s <= 1]
        self._rows = None
        if len(c):
            self._rows = A @ self._s <= c
            cons.append(self._rows)
        self._support = cp.Problem(cp.Maximize(self._d @ self._s), cons)
        r = cp.Variable()
        ccons = [self._s >= r, self._s <= 1 - r]
        self._crow = None
        if len(c):
            self._crow = A @ self._s + r <= c
            ccons.append(self._crow)
        self._r = r
        self._cheb = cp.Problem(cp.Maximize(r), ccons)

    def _solve(self, prob) -> bool:
        import cvxpy as cp

        try:
            prob.solve(solver=cp.CLARABEL)
        except cp.SolverError:
            return False
        return prob.status in ("optimal", "optimal_inaccurate")

    def support(self, d: np.ndarray) -> tuple[np.ndarray | None, list[int]]:
        """Maximiser of ``d·s`` and the rows binding there (largest duals first)."""
        self._d.value = np.asarray(d, dtype=float)
        if not self._solve(self._support):
            return None, []
        binding: list[int] = []
        if self._rows is not None and self._rows.dual_value is not None:
            dual = np.asarray(self._rows.dual_value).ravel()
            top = np.argsort(-dual)[:3]
            binding = [int(i) for i in top if dual[i] > 1e-7]
        return np.asarray(self._s.value, dtype=float), binding

    def chebyshev(self) -> tuple[np.ndarray | None, float, list[int]]:
        """Centre and radius of the largest disc in the sampled polygon; binding rows."""
        if not self._solve(self._cheb):
            return None, -math.inf, []
        binding: list[int] = []
        if self._crow is not None and self._crow.dual_value is not None:
            dual = np.asarray(self._crow.dual_value).ravel()
            top = np.argsort(-dual)[:4]
            binding = [int(i) for i in top if dual[i] > 1e-7]
        return np.asarray(self._s.value, dtype=float), float(self._r.value), binding


# ---------------------------------------------------------------------------------------
# engine calls (top-level so a process pool can run them)
# ---------------------------------------------------------------------------------------


@functools.lru_cache(maxsize=8)
def _parsed(text: str):
    from .config import parse_config

    return parse_config(text, source="region base configuration")


def certify_gains(config_text: str, axes: tuple[str, str], point: tuple[str, str],
                  time_budget: float) -> dict:
    """Engine verdict at gains ``point`` (exact strings) of the base configuration text.

    Returns a JSON-able dict: ``verdict``, ``seconds``, ``certificate`` (certified),
    ``counterexample`` (falsified: exact strings of h, v, v1, a1, margin).
    """
    from .certificate import certificate_from_result
    from .engine import Verdict, certify

    import warnings

    from controllers.errors import CbfcertError

    base = _parsed(config_text)
    z = (parse_fraction(point[0], axes[0]), parse_fraction(point[1], axes[1]))
    t0 = time.perf_counter()
    try:
        cfg = gains_config(base, axes, z)
        with warnings.catch_warnings():
            # float LP/SDP accuracy warnings inside the provers: their results are re-checked
            # exactly, so they are no evidence either way
            warnings.simplefilter("ignore", UserWarning)
            res = certify(cfg, time_budget=time_budget, falsify_first=False)
    except CbfcertError as err:
        return {"verdict": "inconclusive", "seconds": time.perf_counter() - t0, "point": list(point),
                "error": str(err)}
    out: dict = {"verdict": res.verdict.value, "seconds": res.seconds, "point": list(point)}
    if res.verdict is Verdict.CERTIFIED:
        out["certificate"] = certificate_from_result(
            res, command=f"cbfcert region vertex {axes[0]}={point[0]} {axes[1]}={point[1]}")
    cx = res.counterexample
    if cx is not None:
        out["counterexample"] = {k: fraction_str(getattr(cx, k)) for k in ("h", "v", "v1", "a1", "margin")}
    if res.cbf_valid.holds is False and res.cbf_valid.witness:
        out["cbf_invalid"] = {"words": res.cbf_valid.words, "witness": res.cbf_valid.witness}
    return out


# ---------------------------------------------------------------------------------------
# results
# ---------------------------------------------------------------------------------------


@dataclass(frozen=True, kw_only=True)
class CertifiedVertex:
    """An inner-polygon vertex: gains with the engine certificate that proves them.

    ``method`` is always ``"engine"``: the vertex was certified by ``verify.engine.certify``.
    """

    point: Point
    certificate: dict
    seconds: float
    method: str = "engine"


@dataclass(frozen=True, kw_only=True)
class RegionResult:
    """A certified inner polygon and a proven outer polygon of the safe gains in a box.

    Attributes
    ----------
    config : Config
        The base configuration (other gains fixed from it).
    axes : (str, str)
        The two gains; points are ``(axes[0], axes[1])``.
    box : ((lo, hi), (lo, hi))
        The gain box searched [1/s].
    status : RegionStatus
    vertices : tuple of CertifiedVertex
        The inner polygon's vertices (ccw), each engine-certified.
    outer : tuple of Point
        ``box ∩ cuts`` (ccw); the safe gains of the box lie inside it.
    cuts : tuple of Cut
        The cuts forming the outer polygon's edges (all cuts when it is empty).
    inner_area, outer_area : Fraction
        Exact areas [1/s^2].
    tightness : Fraction
        ``inner_area / outer_area`` (0 when the outer polygon is flat or empty).
    empty_reason : str or None
        Why no gain works (``status == EMPTY``).
    empty_state : tuple or None
        A state at which no gain of the box passes (when that is the reason).
    falsified, inconclusive : tuple of Point
        Gains the engine falsified / could not decide.
    certified_points : int
        Engine-certified gains found (interior ones included).
    stats : dict
        Counts and times.
    seconds : float
        Wall-clock time [s].
    """

    config: object
    axes: tuple[str, str]
    box: Box
    status: RegionStatus
    vertices: tuple[CertifiedVertex, ...]
    outer: tuple[Point, ...]
    cuts: tuple[Cut, ...]
    inner_area: Fraction
    outer_area: Fraction
    tightness: Fraction
    empty_reason: str | None = None
    empty_state: tuple[Fraction, Fraction, Fraction, Fraction] | None = None
    falsified: tuple[Point, ...] = ()
    inconclusive: tuple[Point, ...] = ()
    certified_points: int = 0
    stats: dict = field(default_factory=dict)
    seconds: float = 0.0
    notes: tuple[str, ...] = ()

    @property
    def inner(self) -> tuple[Point, ...]:
        return tuple(v.point for v in self.vertices)

    @property
    def empty(self) -> bool:
        return self.status is RegionStatus.EMPTY


# ---------------------------------------------------------------------------------------
# the search
# ---------------------------------------------------------------------------------------


class _Search:
    def __init__(self, config, axes, box, *, workers: int, call_budget: float, seed: int,
                 progress: Callable[[str, float, int], None] | None) -> None:
        self.config, self.axes, self.box = config, axes, box
        self.text = config.source_text
        self.workers = max(1, int(workers))
        self.call_budget = call_budget
        self.progress = progress
        self.t0 = time.perf_counter()
        self.samples = _Samples(config, axes, box, seed=seed)
        self.cuts: list[Cut] = []
        self.poly = box_polygon(box)
        self.certified: dict[Point, CertifiedVertex] = {}
        self.falsified: list[Point] = []
        self.inconclusive: set[Point] = set()
        self.tried: set[Point] = set()
        self.pool: cf.ProcessPoolExecutor | None = None
        self.stats = {"engine_calls": 0, "engine_seconds": 0.0, "certified": 0, "falsified": 0,
                      "inconclusive": 0, "cuts_sampled": 0, "cuts_engine": 0, "cuts_local": 0,
                      "sampled_states": int(len(self.samples.b)), "lp_solves": 0}
        self.empty_reason: str | None = None
        self.empty_state = None
        self.notes: list[str] = []
        self.rng = np.random.default_rng(seed + 1)
        self._bad_rows: set[tuple[int, int]] = set()

    # -- geometry ------------------------------------------------------------------------
    def outer_pts(self) -> list[Point]:
        return polygon_points(self.poly) if self.poly else []

    def add_cut(self, cut: Cut | None) -> bool:
        if cut is None or not self.poly:
            return False
        line = cut.line
        vals = _poly_line_values([v for v, _ in self.poly], line)
        if max(vals) <= 0:
            return False
        for p in self.certified:
            if line[0] * p[0] + line[1] * p[1] > line[2]:  # pragma: no cover - soundness guard
                raise AssertionError(f"cut {cut} excludes the certified gains {p}: engine and cut disagree")
        self.cuts.append(cut)
        self.poly = clip_polygon(self.poly, line)
        key = {"engine counterexample": "cuts_engine", "sampled state": "cuts_sampled"}.get(cut.source, "cuts_local")
        self.stats[key] += 1
        if not self.poly:
            self.empty_reason = ("every gain of the box fails the CBF condition at one of the states of "
                                 f"the {len(self.cuts)} cuts (their half-planes do not meet in the box)")
        return True

    def cut_from_row(self, row: int, candidates: Sequence[Point], source: str) -> Cut | None:
        key = (int(self.samples.idx[row]), int(self.samples.kind[row]))
        if key in self._bad_rows:
            return None
        st = self.samples.exact_state(key[0])
        if st is None:
            self._bad_rows.add(key)
            return None
        sc = state_cuts(self.config, self.axes, *st)
        if sc.infeasible:
            self.set_infeasible(st, sc.infeasible)
            return None
        kind = "input-bound" if self.samples.kind[row] == 0 else "braking-limit"
        return make_cut(self.config, self.axes, st, candidates, source=source, kind=kind)

    def set_infeasible(self, state, words: str) -> None:
        if self.empty_reason is None:
            self.empty_reason = words
            self.empty_state = tuple(state)

    # -- engine --------------------------------------------------------------------------
    def remaining(self, budget: float) -> float:
        return budget - (time.perf_counter() - self.t0)

    def mean_call(self) -> float:
        """Average wall-clock seconds of one engine call so far (1 s before the first)."""
        n = self.stats["engine_calls"]
        return self.stats["engine_seconds"] / n if n else 1.0

    def run_engine(self, points: list[Point], budget_left: float) -> list[dict]:
        tb = max(1.0, min(self.call_budget, budget_left - self.mean_call()))
        args = [(fraction_str(p[0]), fraction_str(p[1])) for p in points]
        self.stats["engine_calls"] += len(points)
        if self.workers == 1 or len(points) == 1 and self.pool is None:
            outs = [certify_gains(self.text, self.axes, a, tb) for a in args]
        else:
            if self.pool is None:
                from .workers import process_pool

                self.pool = process_pool(self.workers)
            futs = [self.pool.submit(certify_gains, self.text, self.axes, a, tb) for a in args]
            outs = [f.result() for f in futs]
        for o in outs:
            self.stats["engine_seconds"] += o["seconds"]
        return outs

    def absorb(self, p: Point, out: dict) -> None:
        """Record one engine result at gains ``p``."""
        self.tried.add(p)
        verdict = out["verdict"]
        if verdict == "certified":
            self.certified[p] = CertifiedVertex(point=p, certificate=out["certificate"], seconds=out["seconds"])
            self.stats["certified"] += 1
        elif verdict == "falsified" and out.get("counterexample"):
            self.stats["falsified"] += 1
            self.falsified.append(p)
            cx = out["counterexample"]
            st = tuple(parse_fraction(cx[k], k) for k in ("h", "v", "v1", "a1"))
            sc = state_cuts(self.config, self.axes, *st)
            if sc.infeasible:
                self.set_infeasible(st, sc.infeasible)
                return
            cut = make_cut(self.config, self.axes, st, [p], source="engine counterexample")
            if cut is None:  # pragma: no cover - a counterexample at p must exclude p
                raise AssertionError(f"engine counterexample at {p} gives no cut excluding it")
            self.add_cut(cut)
            self.deepen(st, p)
        else:
            self.stats["inconclusive"] += 1
            self.inconclusive.add(p)
            if out.get("error"):
                self.notes.append(f"engine error at {fraction_str(p[0])}, {fraction_str(p[1])}: {out['error']}")
            if out.get("cbf_invalid"):
                self.notes.append("engine: " + out["cbf_invalid"]["words"])

    def neighbours(self, h: float, v: float, v1: float, a1: float, code: int, *, k: int,
                   scales: Sequence[float]):
        """Float states near ``(h, v, v1, a1)``: at the lowest headway, at the same headway
        (binding states often sit on a law breakpoint such as h = h_go; ``code`` >= 0 marks
        it exact) and at nearby heights, for each relative scale."""
        S = self.samples
        dom = self.config.domain
        rho0 = float(np.asarray(self.config.rho(np.array([v]), np.array([v1]))).ravel()[0])
        b0 = max(h - max(rho0, 0.0), 0.0)
        bs, vs, ws, hs = [], [], [], []
        for scale in scales:
            sv = scale * float(dom.v[1] - dom.v[0] or 1)
            sw = scale * float(dom.v1[1] - dom.v1[0] or 1)
            vq = np.clip(v + self.rng.normal(0, sv, k), float(dom.v[0]), float(dom.v[1]))
            wq = np.clip(v1 + self.rng.normal(0, sw, k), float(dom.v1[0]), float(dom.v1[1]))
            rq = np.maximum(np.asarray(self.config.rho(vq, wq), dtype=float) * np.ones_like(vq), 0.0)
            bq = np.clip(b0 + self.rng.normal(0, scale * S.b_max, k), 0, None)
            third = k // 3
            bq[:third] = 0.0
            bq[third:2 * third] = h - rq[third:2 * third]
            hq = np.full(k, -1)
            if code >= 0:
                hq[third:2 * third] = code
            keep = bq >= 0
            bs.append(bq[keep]); vs.append(vq[keep]); ws.append(wq[keep]); hs.append(hq[keep])
        bq, vq, wq, hq = (np.concatenate(x) for x in (bs, vs, ws, hs))
        if dom.closing_max is not None:
            ok = np.abs(vq - wq) <= float(dom.closing_max)
            bq, vq, wq, hq = bq[ok], vq[ok], wq[ok], hq[ok]
        aq = np.full(len(bq), a1)
        aq = np.where((wq <= float(dom.v1[0])) & (aq < 0), 0.0, aq)
        aq = np.where((wq >= float(dom.v1[1])) & (aq > 0), 0.0, aq)
        return bq, vq, wq, aq, hq

    def deepen(self, state, p: Point) -> None:
        """Local search around a counterexample for the deepest cut at ``p``."""
        S = self.samples
        code = next((i for i, hb in enumerate(S.h_exact) if hb == state[0]), -1)
        h, v, v1, a1 = (float(x) for x in state)
        start = len(S.b)
        S.add_states(*self.neighbours(h, v, v1, a1, code, k=1000, scales=(0.05, 0.01, 0.002)))
        bad = S.violated(p)
        bad = [r for r in bad if S.idx[r] >= start][:2]
        for r in bad:
            self.add_cut(self.cut_from_row(int(r), [p] + [v for v, _ in self.poly], "local search"))

    def precheck(self, p: Point) -> bool:
        """Cut ``p`` off with a violated sampled state (exactly confirmed). True if cut."""
        S = self.samples
        for r in S.violated(p)[:4]:
            cut = self.cut_from_row(int(r), [p], "sampled state")
            if self.empty_reason is not None:
                return True
            if cut is not None and self.add_cut(cut):
                return True
        return False

    # -- candidates ----------------------------------------------------------------------
    def nice_point(self, target: Point, tol: float, outer: list[Point]) -> Point:
        (x0, x1), (y0, y1) = self.box
        tx, ty = float(target[0]), float(target[1])
        wx, wy = float(x1 - x0), float(y1 - y0)
        for den in _NICE_DENS:
            best = None
            for x in {Fraction(math.floor(tx * den), den), Fraction(math.ceil(tx * den), den)}:
                for y in {Fraction(math.floor(ty * den), den), Fraction(math.ceil(ty * den), den)}:
                    if abs(float(x) - tx) > tol * wx or abs(float(y) - ty) > tol * wy:
                        continue
                    if not (x0 <= x <= x1 and y0 <= y <= y1) or not point_in_polygon(outer, (x, y)):
                        continue
                    d = (float(x) - tx) ** 2 + (float(y) - ty) ** 2
                    if best is None or d < best[0]:
                        best = (d, (x, y))
            if best is not None:
                return best[1]
        return (Fraction(target[0]), Fraction(target[1]))

    def ray_exit(self, inner: list[Point], c: Point, p: Point) -> Fraction:
        """Largest ``t`` in [0, 1] with ``c + t (p - c)`` in the inner polygon."""
        t = Fraction(1)
        n = len(inner)
        d = (p[0] - c[0], p[1] - c[1])
        for i in range(n):
            a, b = inner[i], inner[(i + 1) % n]
            nx, ny = b[1] - a[1], a[0] - b[0]  # outward normal (ccw polygon)
            den = nx * d[0] + ny * d[1]
            if den > 0:
                t = min(t, (nx * (a[0] - c[0]) + ny * (a[1] - c[1])) / den)
        return max(t, Fraction(0))

    def query_for(self, target: Point, inner: list[Point], c: Point, outer: list[Point]) -> Point | None:
        """The next gain to try toward an outer vertex ``target``: the vertex itself (nicely
        rounded inward), else halving toward the inner polygon past inconclusive tries."""
        q = self.nice_point(target, 1e-4, outer)
        if q not in self.tried:
            return q
        if len(inner) >= 3 and point_in_polygon(inner, c):
            t_in = self.ray_exit(inner, c, target)
        else:
            t_in = Fraction(0)
        lo = (c[0] + t_in * (target[0] - c[0]), c[1] + t_in * (target[1] - c[1]))
        hi = target
        for _ in range(14):
            mid = ((lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2)
            q = self.nice_point(mid, 2e-5, outer)
            if q in self.certified or point_in_polygon(inner, q) and len(inner) >= 3:
                return None
            if q not in self.tried:
                return q
            hi = mid
        return None

    def ray_to_outer(self, c: Point, m: Point) -> Point:
        """The point where the ray from ``c`` through ``m`` leaves the outer polygon."""
        t: Fraction | None = None
        d = (m[0] - c[0], m[1] - c[1])
        for _, (a0, a1, b) in self.poly:
            den = a0 * d[0] + a1 * d[1]
            if den > 0:
                ti = (b - a0 * c[0] - a1 * c[1]) / den
                t = ti if t is None or ti < t else t
        t = Fraction(1) if t is None else max(t, Fraction(0))
        return (c[0] + t * d[0], c[1] + t * d[1])

    def candidates(self, limit: int, *, split: bool = False) -> list[Point]:
        """Next gains to try, from the inner edges with the largest gaps to the outer polygon.

        Per edge: the outer vertex farthest beyond it (closes a corner), or the outer
        boundary point on the ray from the centre through the edge's midpoint (splits the
        edge; preferred with ``split``, used to add vertices once the area is tight).
        """
        outer = self.outer_pts()
        inner = convex_hull(self.certified)
        c = self.center
        out: list[Point] = []
        if len(inner) >= 3:
            items = []
            for i in range(len(inner)):
                a, b = inner[i], inner[(i + 1) % len(inner)]
                n = (b[1] - a[1], a[0] - b[0])
                thr = n[0] * a[0] + n[1] * a[1]
                beyond = clip_polygon(self.poly, (-n[0], -n[1], -thr))
                area = polygon_area([v for v, _ in beyond]) if beyond else Fraction(0)
                if area > 0:
                    length = float((b[0] - a[0]) ** 2) / self._w2[0] + float((b[1] - a[1]) ** 2) / self._w2[1]
                    items.append((float(area), length, a, b, n))
            items.sort(key=lambda it: -(it[1] if split else it[0]))
            for area, _, a, b, n in items:
                for kind in (("split", "vertex") if split else ("vertex", "split")):
                    if kind == "vertex":
                        target = max(outer, key=lambda z: n[0] * z[0] + n[1] * z[1])
                    else:
                        target = self.ray_to_outer(c, ((a[0] + b[0]) / 2, (a[1] + b[1]) / 2))
                    q = self.query_for(target, inner, c, outer)
                    if q is not None and q not in out:
                        out.append(q)
                        break
                if len(out) >= limit:
                    break
        else:
            targets = sorted(outer, key=lambda z: -(float((z[0] - c[0]) ** 2) / self._w2[0]
                                                    + float((z[1] - c[1]) ** 2) / self._w2[1]))
            for p in targets:
                q = self.query_for(p, inner, c, outer)
                if q is not None and q not in out:
                    out.append(q)
                if len(out) >= limit:
                    break
        return out

    # -- phases --------------------------------------------------------------------------
    def initial_cuts(self, n_dirs: int = 24) -> None:
        S = self.samples
        inf = np.nonzero(S.infeasible)[0]
        for i in inf[:20]:
            st = S.exact_state(int(i))
            if st is None:
                continue
            sc = state_cuts(self.config, self.axes, *st)
            if sc.infeasible:
                self.set_infeasible(st, sc.infeasible)
                return
        for rnd in range(2):
            rows = S.lp_rows
            lp = _LP(S.A[rows], S.c[rows])
            seeds: set[int] = set()
            for k in range(n_dirs):
                ang = 2 * math.pi * (k + 0.5 * rnd) / n_dirs
                s, binding = lp.support(np.array([math.cos(ang), math.sin(ang)]))
                self.stats["lp_solves"] += 1
                for j in binding:
                    seeds.add(int(S.idx[rows[j]]))
                    self.add_cut(self.cut_from_row(int(rows[j]), [v for v, _ in self.poly], "sampled state"))
                    if not self.poly or self.empty_reason:
                        return
            if rnd == 0 and seeds:
                # densify the samples around the binding states, then query the supports again
                new = [self.neighbours(float(S.b[i]) + max(float(np.asarray(self.config.rho(
                    np.array([S.v[i]]), np.array([S.v1[i]]))).ravel()[0]), 0.0),
                    float(S.v[i]), float(S.v1[i]), float(S.a1[i]), int(S.hcode[i]), k=300,
                    scales=(0.02, 0.004)) for i in sorted(seeds)[:64]]
                S.add_states(*(np.concatenate([n[j] for n in new]) for j in range(5)))

    def find_center(self, budget: float) -> Point | None:
        """A first engine-certified gain: the Chebyshev centre of the sampled polygon (an LP),
        re-solved after every cut; the configured gains; then random interior points."""
        S = self.samples
        ccc = self.config.ccc
        own = tuple({"alpha": ccc.alpha, "beta": ccc.beta, "alpha_cc": ccc.alpha_cc,
                     "gamma": self.config.gamma}[a] for a in self.axes)
        for attempt in range(16):
            if self.remaining(budget) <= 0 or not self.poly or self.empty_reason:
                return None
            outer = self.outer_pts()
            rows = S.lp_rows
            A, c = S.A[rows], S.c[rows]
            if self.cuts:
                extra = [S.line_to_s(ct.line) for ct in self.cuts]
                A = np.vstack([A, [e[0] for e in extra]])
                c = np.concatenate([c, [e[1] for e in extra]])
            s, r, binding = _LP(A, c).chebyshev()
            self.stats["lp_solves"] += 1
            if s is None or r <= 1e-9:
                # the sampled half-planes (nearly) miss each other: make the binding ones exact
                for j in binding:
                    if j < len(rows):
                        self.add_cut(self.cut_from_row(int(rows[j]), [v for v, _ in self.poly], "sampled state"))
                if not self.poly or self.empty_reason:
                    return None
                outer = self.outer_pts()
                s = S.to_s((sum(p[0] for p in outer) / len(outer), sum(p[1] for p in outer) / len(outer)))
                r = 0.0
            zf = S.zlo + S.w * np.asarray(s)
            target = (Fraction(float(zf[0])), Fraction(float(zf[1])))
            cands = [self.nice_point(target, max(min(0.5 * r, 0.02), 1e-4), outer)]
            if point_in_polygon(outer, own):
                cands.append(own)
            # random interior points (convex combinations of the outer vertices) as fallbacks
            for _ in range(2):
                wts = self.rng.dirichlet(np.ones(len(outer)))
                zr = (sum(Fraction(float(w)) * p[0] for w, p in zip(wts, outer)),
                      sum(Fraction(float(w)) * p[1] for w, p in zip(wts, outer)))
                cands.append(self.nice_point(zr, 0.01, outer))
            p = next((q for q in cands if q not in self.tried), None)
            if p is None:
                continue
            if self.precheck(p):
                continue
            self.absorb(p, self.run_engine([p], self.remaining(budget))[0])
            if p in self.certified:
                return p
        return None

    def run(self, *, tightness: float, budget: float, min_vertices: int) -> None:
        self.initial_cuts()
        if self.empty_reason or not self.poly:
            return
        self._w2 = (float(self.box[0][1] - self.box[0][0]) ** 2, float(self.box[1][1] - self.box[1][0]) ** 2)
        c = self.find_center(budget)
        if c is None:
            return
        self.center = c
        # stop when one more round of engine calls would overrun the budget
        while self.remaining(budget) > max(0.5, 1.2 * self.mean_call()) and self.poly and not self.empty_reason:
            inner = convex_hull(self.certified)
            oa = polygon_area(self.outer_pts())
            ia = polygon_area(inner)
            tight = float(ia / oa) if oa > 0 else 0.0
            if self.progress:
                self.progress("refining", tight, len(inner))
            if tight >= tightness and len(inner) >= min_vertices:
                break
            cands = self.candidates(4 * self.workers, split=tight >= tightness)
            if not cands:
                if tight < tightness:
                    self.notes.append("no further candidates: every gap is bounded by inconclusive gains")
                break
            batch: list[Point] = []
            cut_added = False
            for q in cands:
                if self.precheck(q):
                    cut_added = True
                    break
                batch.append(q)
                if len(batch) >= self.workers:
                    break
            if self.empty_reason:
                return
            if cut_added and len(batch) < self.workers:
                continue
            if not batch:
                continue
            outs = self.run_engine(batch, self.remaining(budget))
            for q, out in zip(batch, outs):
                self.absorb(q, out)
                if self.empty_reason:
                    return

    def close(self, *, interrupted: bool = False) -> None:
        if self.pool is not None:
            from .workers import shutdown_pool

            shutdown_pool(self.pool, interrupted=interrupted)
            self.pool = None

    def result(self) -> RegionResult:
        inner = convex_hull(self.certified)
        vertices = tuple(self.certified[p] for p in inner)
        outer = self.outer_pts()
        if self.empty_reason is not None:
            status = RegionStatus.EMPTY
        elif self.certified:
            status = RegionStatus.NONEMPTY
        else:
            status = RegionStatus.UNDECIDED
        if status is RegionStatus.EMPTY and self.empty_state is None:
            cuts = tuple(self.cuts)
        else:
            edge_lines = {ln for _, ln in self.poly}
            cuts = tuple(ct for ct in self.cuts if ct.line in edge_lines)
        if status is RegionStatus.EMPTY:
            vertices, outer = (), []
        ia, oa = polygon_area(inner) if vertices else Fraction(0), polygon_area(outer)
        tight = ia / oa if oa > 0 else Fraction(0)
        return RegionResult(
            config=self.config, axes=self.axes, box=self.box, status=status, vertices=vertices,
            outer=tuple(outer), cuts=cuts, inner_area=ia, outer_area=oa, tightness=tight,
            empty_reason=self.empty_reason, empty_state=self.empty_state,
            falsified=tuple(self.falsified), inconclusive=tuple(sorted(self.inconclusive)),
            certified_points=len(self.certified),
            stats={**self.stats, "sampled_states": int(len(self.samples.b)), "cuts_total": len(self.cuts), "engine_seconds": round(self.stats["engine_seconds"], 3)},
            seconds=time.perf_counter() - self.t0, notes=tuple(self.notes))


def compute_region(config, axes: Sequence[str] | str = ("alpha", "beta"), box: Box | None = None, *,
                   tightness: float = 0.98, time_budget: float = 60.0, workers: int = 2,
                   call_budget: float = 10.0, min_vertices: int = 0, seed: int = 0,
                   progress: Callable[[str, float, int], None] | None = None) -> RegionResult:
    """Certified inner and proven outer polygon of the gains that satisfy the CBF condition.

    Parameters
    ----------
    config : verify.config.Config
        Base configuration; the gains not on the axes stay as in it.
    axes : two of ``alpha, beta, alpha_cc, gamma``
    box : ((lo, hi), (lo, hi)), optional
        Gain ranges [1/s] (default :data:`DEFAULT_RANGES`).
    tightness : float
        Stop when ``area(inner)/area(outer)`` reaches it (and ``min_vertices`` is met).
    time_budget : float
        Wall-clock budget [s] for the whole computation.
    workers : int
        Engine processes (1 = in this process).
    call_budget : float
        Prover budget per engine call [s].
    min_vertices : int
        Keep refining until the inner polygon has this many vertices.

    Returns
    -------
    RegionResult

    Raises
    ------
    ConfigError
        Bad axes or box, or gamma as an axis with an upper input limit (not convex).
    """
    axes_t = parse_axes(axes)
    box = region_box(axes_t) if box is None else region_box(axes_t, {axes_t[0]: box[0], axes_t[1]: box[1]})
    # one lag window for the whole box (chosen at the configuration's own gains), so that every
    # vertex proves the same (R) (docs/implementation.md#regions-sweeps-envelopes-the-largest-lag)
    from .robust import with_common_lag_window

    chosen = config.implementation.tau_a > 0 and config.implementation.lag_window is None
    config = with_common_lag_window(config)
    check_convexity(config, axes_t)
    s = _Search(config, axes_t, box, workers=workers, call_budget=call_budget, seed=seed, progress=progress)
    if chosen:
        s.notes.append(f"lag window s0 = {fraction_str(config.implementation.lag_window)} s chosen once, at the "
                       "configured gains, for every gain pair of the box (one robust condition for the region)")
    try:
        s.run(tightness=tightness, budget=time_budget, min_vertices=min_vertices)
    except BaseException as exc:  # Ctrl-C / SIGTERM: stop the workers now, not after their tasks
        s.close(interrupted=not isinstance(exc, Exception))
        raise
    s.close()
    return s.result()


# ---------------------------------------------------------------------------------------
# the closed-form region of Molnar, Orosz & Ames (docs/regions.md#the-closed-form-chart)
# ---------------------------------------------------------------------------------------


def _molnar_params(config):
    ccc, rho = config.ccc, config.rho
    if ccc.variant.value != "molnar" or rho.name != "time-headway":
        raise ConfigError("the closed-form region needs variant = \"molnar\" and rho model \"time-headway\"")
    p = dict(rho.parameter_values())
    T, d_sf = Fraction(p["T"]), Fraction(p["d0"])
    return ccc.kappa, T, d_sf, ccc.h_st, ccc.v_max


def molnar_closed_form_region(config, box: Box) -> list[Point]:
    """The exact region of docs/regions.md#the-closed-form-chart in ``(alpha, beta)`` ∩ ``box`` (exact polygon, ccw):
    ``alpha >= (1/T - beta) vmax / (kappa (h_st - d_sf) + (1 - kappa T) vmax)`` and
    ``alpha >= (beta - 1/T) vmax / (kappa (h_st - d_sf))`` (valid for ``kappa T <= 1``, some
    ``gamma``)."""
    kappa, T, d_sf, h_st, vmax = _molnar_params(config)
    k1 = vmax / (kappa * (h_st - d_sf) + (1 - kappa * T) * vmax)
    k2 = vmax / (kappa * (h_st - d_sf))
    # alpha >= k1 (1/T - beta)  <=>  -alpha - k1 beta <= -k1/T ; alpha >= k2 (beta - 1/T)
    lines = [(Fraction(-1), -k1, -k1 / T), (Fraction(-1), k2, k2 / T)]
    return polygon_points(outer_polygon(box, lines))


def molnar_chart_region(config, box: Box) -> list[Point]:
    """Molnar, Orosz & Ames's sufficient chart ``alpha >= |1/T - beta| vmax/(kappa (h_st - d_sf))``
    ∩ ``box`` in ``(alpha, beta)`` (exact polygon, ccw)."""
    kappa, T, d_sf, h_st, vmax = _molnar_params(config)
    k2 = vmax / (kappa * (h_st - d_sf))
    lines = [(Fraction(-1), -k2, -k2 / T), (Fraction(-1), k2, k2 / T)]
    return polygon_points(outer_polygon(box, lines))
