"""Figures of a certification report (matplotlib, Agg; PNG for the PDF and SVG beside it).

* :func:`controller_figure` -- range policy ``V(h)``, speed policy ``W(v1)``, gains
  ``A(h)``, ``B(h)`` (the paper's ``fig:controllerFigures``);
* :func:`cbf_margin_figure` -- the CBF margin ``m`` over ``(v, v1)`` on the boundary
  ``b = 0`` of the safe set and at the worst ``b >= 0``, violated areas shaded, the
  counterexample marked;
* :func:`cbf_validity_figure` -- where full braking ``u = -u_low`` does not satisfy the
  CBF condition (``rho`` is not a valid CBF under the limits there).

The margin is computed in float64 numpy from the rebuilt parameters (:mod:`reports._params`)
with the controllers' own numpy laws:
``m = (v1 - v) - rho_v u_eff - rho_v1 a1 + gamma b``, ``u_eff =
effective_input(ccc_command(h, v, v1))``, ``h = rho + b``, minimised over both ends of the
``a1`` range (``m`` is affine in ``a1``; at ``v1 = 0`` only ``a1 >= 0``, at ``v1 = v1_max``
only ``a1 <= 0``, docs/verification.md#the-ends-of-a1). These pictures illustrate; the proof is the
certificate's exact pieces.

For fixed ``(v, v1)`` the margin is piecewise linear in ``b``: the law is affine in ``h``
between the breakpoints ``h_st, h_go, h_CC`` and saturation clips it. So its minimum over
``b`` is attained at a breakpoint, and :func:`worst_margin` evaluates exactly those
candidates (law breakpoints, both sides of the ``A`` jump, saturation kinks, ``b = 0``
and ``b = b_max``) instead of sampling ``b``.
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path

import numpy as np
from matplotlib.colors import TwoSlopeNorm
from matplotlib.figure import Figure

from controllers import (CCCVariant, ccc_command, effective_input, gain_A, gain_B,
                         lower_limit, range_policy, speed_policy, upper_limit)

from ._params import Setup

__all__ = ["MarginGrid", "margin_grid", "worst_margin", "controller_figure",
           "cbf_margin_figure", "cbf_validity_figure", "save_png_svg"]

#: Grid points per axis of the (v, v1) maps (a compromise: detail vs the 3 s budget).
GRID = 141
#: Text width of the report template [in]: figures are drawn at the size they are printed,
#: so the type sizes below (ticks 8.5 pt, labels 9 pt) are their sizes on paper.
TEXT_WIDTH_IN = (595.2756 - 2 * 56.6929) / 72.0
_TICK, _LABEL, _TITLE = 8.5, 9.0, 9.0
#: Margins below -TOL [m/s] count as violated in the pictures (float round-off aside).
TOL = 1e-9
_DPI = 170
_CMAP = "RdBu"
_VIOLATION = "#b2182b"


def save_png_svg(fig: Figure, stem: Path, *, dpi: int = _DPI) -> tuple[Path, Path]:
    """Write ``<stem>.png`` and ``<stem>.svg`` (reproducible SVG: fixed hash salt, no date)."""
    import matplotlib

    from controllers.files import atomic_output

    png, svg = stem.with_name(stem.name + ".png"), stem.with_name(stem.name + ".svg")
    with atomic_output(png) as tmp:
        fig.savefig(tmp, dpi=dpi, metadata={"Software": None})
    with matplotlib.rc_context({"svg.hashsalt": "cbfcert", "svg.fonttype": "path"}):
        with atomic_output(svg) as tmp:
            fig.savefig(tmp, metadata={"Date": None, "Creator": None})
    return png, svg


# ---------------------------------------------------------------------------------------
# numbers
# ---------------------------------------------------------------------------------------


@dataclass(frozen=True)
class MarginGrid:
    """The margin maps over a ``(v, v1)`` grid (rows ``v1``, columns ``v``), NaN outside D.

    Attributes
    ----------
    v, v1 : numpy.ndarray
        Axes [m/s].
    boundary : numpy.ndarray
        ``min_a1 m`` at ``b = 0`` [m/s].
    worst : numpy.ndarray
        ``min_{b >= 0} min_a1 m`` [m/s].
    braking : numpy.ndarray or None
        ``min_a1 m`` with ``u = -u_low`` at ``b = 0`` [m/s] (``None``: no braking limit).
    """

    v: np.ndarray
    v1: np.ndarray
    boundary: np.ndarray
    worst: np.ndarray
    braking: np.ndarray | None


def _a1_ends(setup: Setup, V1: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    a_lo, a_hi = float(setup.a1[0]), float(setup.a1[1])
    lo = np.where(V1 <= 0.0, max(a_lo, 0.0), a_lo)  # a stopped lead does not reverse
    hi = np.where(V1 >= float(setup.v1[1]), min(a_hi, 0.0), a_hi)  # nor leave D upward
    return lo, hi


def _margin(setup: Setup, H, V, V1, rho, rv, rv1, a1s) -> np.ndarray:
    u = ccc_command(setup.ccc, H, V, V1)
    ue = effective_input(u, V, setup.limits)
    base = (V1 - V) - rv * ue + float(setup.gamma) * (H - rho)
    return np.minimum(base - rv1 * a1s[0], base - rv1 * a1s[1])


def worst_margin(setup: Setup, V: np.ndarray, V1: np.ndarray, b_max: float) -> np.ndarray:
    """``min over b in [0, b_max]`` of ``min_a1 m`` at each ``(v, v1)`` (see the module doc)."""
    ccc = setup.ccc
    with np.errstate(all="ignore"):
        rho, rv, rv1 = setup.rho(V, V1), setup.rho.rho_v(V, V1), setup.rho.rho_v1(V, V1)
    a1s = _a1_ends(setup, V1)
    h_lo = np.maximum(rho, 0.0)  # C ∩ D: h >= rho and h >= 0
    h_hi = rho + b_max
    h_cc = float(ccc.h_cc)
    # segments on which the law is affine in h (the last one is constant)
    ends = sorted({0.0, float(ccc.h_st), float(ccc.h_go)}
                  | ({h_cc} if ccc.variant is CCCVariant.TAPERED else set()))
    after = np.nextafter(ends[-1], np.inf)
    segs = [(a, b) for a, b in zip(ends[:-1], ends[1:])]
    cands = [h_lo, h_hi] + [np.full(V.shape, e) for e in ends] + [np.full(V.shape, after)]
    levels = [np.full(V.shape, lower_limit(setup.limits)), upper_limit(V, setup.limits),
              np.zeros(V.shape)]
    with np.errstate(all="ignore"):
        for a, b in segs:
            a_eval = np.nextafter(a, np.inf) if (a == h_cc and ccc.variant is CCCVariant.TAPERED) else a
            ua, ub = ccc_command(ccc, a_eval, V, V1), ccc_command(ccc, b, V, V1)
            du = ub - ua
            for lev in levels:
                t = (lev - ua) / du
                ok = np.isfinite(t) & (t >= 0) & (t <= 1)
                cands.append(np.where(ok, a + t * (b - a), h_lo))
        # below h = 0 nothing; the taper's jump side: both values appear via h_cc and after
        worst = None
        for hc in cands:
            H = np.clip(hc, h_lo, h_hi)
            m = _margin(setup, H, V, V1, rho, rv, rv1, a1s)
            worst = m if worst is None else np.fmin(worst, m)
    return worst


def margin_grid(setup: Setup, n: int = GRID) -> MarginGrid:
    """Compute the margin maps of :class:`MarginGrid` on an ``n x n`` grid of D."""
    v = np.linspace(float(setup.v[0]), float(setup.v[1]), n)
    v1 = np.linspace(float(setup.v1[0]), float(setup.v1[1]), n)
    V, V1 = np.meshgrid(v, v1)
    outside = np.zeros(V.shape, bool)
    if setup.closing_max is not None:
        outside = np.abs(V - V1) > float(setup.closing_max) + 1e-12
    with np.errstate(all="ignore"):
        rho, rv, rv1 = setup.rho(V, V1), setup.rho.rho_v(V, V1), setup.rho.rho_v1(V, V1)
        a1s = _a1_ends(setup, V1)
        H0 = np.maximum(rho, 0.0)
        boundary = _margin(setup, H0, V, V1, rho, rv, rv1, a1s)
        b_max = float(setup.b_max) if setup.b_max is not None else \
            max(float(setup.ccc.h_law_constant) - float(np.nanmin(rho)), 0.0)
        worst = np.fmin(worst_margin(setup, V, V1, b_max), boundary)
        braking = None
        if setup.limits.u_low is not None:
            ue = effective_input(np.full(V.shape, -float(setup.limits.u_low)), V, setup.limits)
            base = (V1 - V) - rv * ue + float(setup.gamma) * (H0 - rho)
            braking = np.minimum(base - rv1 * a1s[0], base - rv1 * a1s[1])
    for arr in (boundary, worst) + ((braking,) if braking is not None else ()):
        arr[outside] = np.nan
    return MarginGrid(v=v, v1=v1, boundary=boundary, worst=worst, braking=braking)


# ---------------------------------------------------------------------------------------
# pictures
# ---------------------------------------------------------------------------------------


def _vlines(ax, marks: list[tuple[float, str]]) -> None:
    """Dashed lines at the law's breakpoints, named just above the axes (clear of the curves)."""
    from matplotlib.transforms import blended_transform_factory

    tr = blended_transform_factory(ax.transData, ax.transAxes)
    xs = sorted(x for x, _ in marks)
    span = ax.get_xlim()[1] - ax.get_xlim()[0]
    for x, label in marks:
        ax.axvline(x, color="0.55", lw=0.8, ls="--")
        # neighbours closer than ~8 % of the axis: push this label aside so both stay legible
        close = [y for y in xs if y != x and abs(y - x) < 0.08 * span]
        ha = "center" if not close else ("left" if x > min(close) else "right")
        ax.text(x, 1.01, label, transform=tr, ha=ha, va="bottom", fontsize=8, color="0.3")


def controller_figure(setup: Setup, stem: Path) -> tuple[Path, Path]:
    """``fig:controllerFigures``: ``V(h)``, ``W(v1)``, ``A(h)``, ``B(h)`` of the CCC."""
    ccc = setup.ccc
    vmax = float(ccc.v_max)
    h_st, h_go, h_cc = float(ccc.h_st), float(ccc.h_go), float(ccc.h_cc)
    tapered = ccc.variant is CCCVariant.TAPERED
    h_end = 1.25 * (h_cc if tapered else h_go)
    h = np.linspace(0.0, h_end, 600)
    h = np.union1d(h, [h_st, h_go] + ([h_cc, np.nextafter(h_cc, np.inf)] if tapered else []))
    fig = Figure(figsize=(TEXT_WIDTH_IN, 0.62 * TEXT_WIDTH_IN), layout="constrained")
    axs = fig.subplots(2, 2).ravel()
    marks = [(h_st, "h_st"), (h_go, "h_go")] + ([(h_cc, "h_CC")] if tapered else [])
    # (a) range policy
    ax = axs[0]
    ax.plot(h, range_policy(h, ccc), color="C0", lw=1.6)
    ax.set(xlabel="headway h [m]", ylabel="V(h) [m/s]", title="(a) range policy V(h)")
    _vlines(ax, marks)
    # (b) speed policy
    ax = axs[1]
    v1 = np.linspace(0.0, 1.3 * vmax, 300)
    ax.plot(v1, speed_policy(v1, ccc), color="C1", lw=1.6)
    _vlines(ax, [(vmax, "v_max")])
    ax.set(xlabel="lead speed v1 [m/s]", ylabel="W(v1) [m/s]", title="(b) speed policy W(v1)")
    # (c) gain A: a jump at h_CC (A(h_CC) = alpha, the paper's convention)
    ax = axs[2]
    A = gain_A(h, ccc)
    if tapered:
        left, right = h <= h_cc, h > h_cc
        ax.plot(h[left], A[left], color="C2", lw=1.6)
        ax.plot(h[right], A[right], color="C2", lw=1.6)
        ax.plot([h_cc], [float(ccc.alpha)], "o", color="C2", ms=4)
        ax.plot([h_cc], [float(ccc.alpha_cc)], "o", mfc="white", color="C2", ms=4)
    else:
        ax.plot(h, A, color="C2", lw=1.6)
    top = max(float(ccc.alpha), float(ccc.alpha_cc) if tapered else 0.0)
    ax.set_ylim(-0.05 * top - 0.01, 1.25 * top + 0.01)
    ax.set(xlabel="headway h [m]", ylabel="A(h) [1/s]", title="(c) gain A(h)")
    _vlines(ax, marks)
    # (d) gain B
    ax = axs[3]
    ax.plot(h, gain_B(h, ccc), color="C3", lw=1.6)
    bt = float(ccc.beta)
    ax.set_ylim(-0.05 * bt - 0.01, 1.25 * bt + 0.01)
    ax.set(xlabel="headway h [m]", ylabel="B(h) [1/s]", title="(d) gain B(h)")
    _vlines(ax, marks)
    for ax in axs:
        ax.grid(True, lw=0.3, alpha=0.6)
        ax.set_title(ax.get_title(), fontsize=_TITLE, pad=13)  # room for the breakpoint names
        ax.locator_params(nbins=6)
        ax.tick_params(labelsize=_TICK)
        ax.xaxis.label.set_fontsize(_LABEL)
        ax.yaxis.label.set_fontsize(_LABEL)
    return save_png_svg(fig, stem)


def _norm(*arrays: np.ndarray) -> TwoSlopeNorm:
    finite = [a[np.isfinite(a)] for a in arrays]
    finite = [a for a in finite if a.size]
    if not finite:
        return TwoSlopeNorm(vcenter=0.0, vmin=-1.0, vmax=1.0)
    lo = min(float(a.min()) for a in finite)
    hi = max(float(a.max()) for a in finite)
    # keep both colour ramps readable when one side is (nearly) empty
    lo, hi = min(lo, -0.25 * max(hi, 1e-3)), max(hi, 0.25 * max(-lo, 1e-3))
    return TwoSlopeNorm(vcenter=0.0, vmin=lo, vmax=hi)


def _map(ax, g: MarginGrid, m: np.ndarray, norm: TwoSlopeNorm, title: str):
    ext = (g.v[0], g.v[-1], g.v1[0], g.v1[-1])
    im = ax.imshow(np.ma.masked_invalid(m), origin="lower", extent=ext, aspect="auto",
                   cmap=_CMAP, norm=norm, interpolation="nearest")
    ax.set_facecolor("0.85")  # outside D (closing-speed bound)
    finite = np.isfinite(m)
    if finite.any() and np.nanmin(m) < -TOL:
        bad = np.where(finite, (m < -TOL).astype(float), np.nan)
        ax.contourf(g.v, g.v1, bad, levels=[0.5, 1.5], colors="none", hatches=["////"])
        ax.contour(g.v, g.v1, bad, levels=[0.5], colors=_VIOLATION, linewidths=1.2)
    ax.set_xlabel("truck speed v [m/s]", fontsize=_LABEL)
    ax.set_ylabel("lead speed v1 [m/s]", fontsize=_LABEL)
    ax.set_title(title, fontsize=_TITLE)
    ax.tick_params(labelsize=_TICK)
    ax.locator_params(nbins=6)
    return im


def _mark(ax, cx: dict | None, label: str) -> None:
    """Mark a state with a star; its label goes to the figure legend (never over the map)."""
    if not cx:
        return
    x, y = float(Fraction(str(cx["v"]))), float(Fraction(str(cx["v1"])))
    ax.plot([x], [y], marker="*", ms=13, mfc="yellow", mec="k", mew=0.9, zorder=5,
            clip_on=False, linestyle="none", label=label)


def _min_text(g: MarginGrid, m: np.ndarray) -> str:
    if not np.isfinite(m).any():
        return "no data"
    i = np.nanargmin(m)
    r, c = np.unravel_index(i, m.shape)
    val = m[r, c] if abs(m[r, c]) > TOL else 0.0  # float round-off of an exact 0
    return f"min m = {val:.3g} m/s at v = {g.v[c]:.3g}, v1 = {g.v1[r]:.3g}"


def cbf_margin_figure(setup: Setup, grid: MarginGrid, stem: Path,
                      counterexample: dict | None = None) -> tuple[Path, Path]:
    """The CBF margin over ``(v, v1)`` at ``b = 0`` and at the worst ``b``."""
    fig = Figure(figsize=(TEXT_WIDTH_IN, 0.56 * TEXT_WIDTH_IN), layout="constrained")
    axs = fig.subplots(1, 2, sharey=True)
    norm = _norm(grid.boundary, grid.worst)
    _map(axs[0], grid, grid.boundary, norm,
         f"on the boundary b = 0 (h = rho)\n{_min_text(grid, grid.boundary)}")
    im = _map(axs[1], grid, grid.worst, norm,
              f"at the worst b >= 0 (min over h >= rho)\n{_min_text(grid, grid.worst)}")
    axs[1].set_ylabel("")
    if counterexample:
        b = Fraction(counterexample.get("b") or 0)
        lab = (f"counterexample: b = {float(b):.4g} m, "
               f"m = {float(Fraction(counterexample['margin'])):.4g} m/s")
        _mark(axs[1], counterexample, lab)
        if b == 0:
            _mark(axs[0], counterexample, "_nolegend_")
        fig.legend(*axs[1].get_legend_handles_labels(), loc="outside lower center",
                   frameon=False, fontsize=_TICK)
    cb = fig.colorbar(im, ax=list(axs), fraction=0.04, pad=0.02)
    cb.set_label("min over a1 of m [m/s]  (hatched: m < 0)", fontsize=_LABEL)
    cb.ax.tick_params(labelsize=_TICK)
    return save_png_svg(fig, stem)


#: Printed width of the validity map (fraction of the text width).
VALIDITY_WIDTH = 0.75


def cbf_validity_figure(setup: Setup, grid: MarginGrid, stem: Path,
                        witness: dict | None = None) -> tuple[Path, Path] | None:
    """Where full braking ``u = -u_low`` violates the condition at ``b = 0`` (``None``: no limit)."""
    if grid.braking is None:
        return None
    fig = Figure(figsize=(VALIDITY_WIDTH * TEXT_WIDTH_IN, 0.78 * VALIDITY_WIDTH * TEXT_WIDTH_IN),
                 layout="constrained")
    ax = fig.subplots()
    m = grid.braking
    im = _map(ax, grid, m, _norm(m),
              f"full braking u = -u_low = {-float(setup.limits.u_low):.3g} m/s², b = 0\n"
              f"{_min_text(grid, m)}")
    if witness and "v" in witness and "v1" in witness:
        _mark(ax, witness, "witness")
        fig.legend(*ax.get_legend_handles_labels(), loc="outside lower center", frameon=False,
                   fontsize=_TICK)
    cb = fig.colorbar(im, ax=ax, fraction=0.06, pad=0.02)
    cb.set_label("margin, u = -u_low [m/s] (hatched: invalid)", fontsize=_LABEL)
    cb.ax.tick_params(labelsize=_TICK)
    return save_png_svg(fig, stem)
