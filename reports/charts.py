"""Figures from plain data: the safety/stability chart and sweep heatmaps.

Functions here take numbers (arrays, lists of ``[beta, alpha]`` points, dicts loaded from
result JSON) and never import :mod:`verify`; e.g. the dict of
``verify.stability.chart_data`` unpacks straight into :func:`safety_stability_chart`.
Each function draws on a given matplotlib ``Axes`` or, given a path, writes
``<path>.png`` and ``<path>.svg`` (the suffix of ``path`` is replaced) and returns the
written paths. No pyplot state is touched (figures are :class:`matplotlib.figure.Figure`
objects), so this is safe in worker processes and tests.

Convention (Orosz group): stability charts are drawn in the ``(beta, alpha)`` plane,
``beta`` [1/s] on the x axis, ``alpha`` [1/s] on the y axis.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.colors import BoundaryNorm, ListedColormap
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch, Polygon

__all__ = ["safety_stability_chart", "heatmap", "VERDICT_COLORS", "save_figure"]

#: Colours of the verdict categories in heatmaps (other categories get tab10 colours).
VERDICT_COLORS: dict[str, str] = {
    "certified": "#1a9850",
    "certified-with-tolerance": "#a6d96a",
    "falsified": "#d73027",
    "inconclusive": "#bdbdbd",
}

_PLANT_COLOR = "#c6dbef"
_PLANT_EDGE = "#2171b5"
_STRING_COLOR = "#74c476"
_STRING_EDGE = "#006d2c"
_SAFE_COLOR = "#fd8d3c"
_SAFE_EDGE = "#a63603"
_OUTER_EDGE = "#54278f"


# ---------------------------------------------------------------------------------------
# helpers
# ---------------------------------------------------------------------------------------


def _as_curves(data: Any, name: str) -> list[np.ndarray]:
    """Normalise one polyline ``(N, 2)`` or a list of them to a list of float arrays
    (``None`` coordinates, from JSON, become ``nan``)."""
    if data is None:
        return []
    if isinstance(data, np.ndarray) and data.ndim == 2:
        curves = [data]
    else:
        items = list(data)
        if not items:
            return []
        first = np.asarray(items[0], dtype=object)
        curves = [items] if first.ndim == 1 and len(first) == 2 and _is_scalar(items[0][0]) else items
    out = []
    for c in curves:
        try:
            arr = np.array(
                [[np.nan if x is None else float(x) for x in p] for p in c], dtype=float
            ).reshape(-1, 2)
        except (TypeError, ValueError):
            raise ValueError(f"{name}: every point must be a (beta, alpha) pair of numbers") from None
        if len(arr):
            out.append(arr)
    return out


def _is_scalar(x: Any) -> bool:
    return x is None or np.isscalar(x)


def save_figure(fig: Figure, path: str | Path) -> tuple[Path, Path]:
    """Write ``fig`` as ``<path>.png`` (150 dpi) and ``<path>.svg`` (reproducible: fixed
    hash salt, no date). Returns the two paths."""
    base = Path(path)
    base = base.with_suffix("") if base.suffix.lower() in {".png", ".svg", ".pdf"} else base
    from controllers.files import atomic_output

    png, svg = base.with_name(base.name + ".png"), base.with_name(base.name + ".svg")
    with atomic_output(png) as tmp:  # temp file + rename: never half a figure
        fig.savefig(tmp, dpi=150, metadata={"Software": None})
    import matplotlib

    with matplotlib.rc_context({"svg.hashsalt": "cbfcert"}):
        with atomic_output(svg) as tmp:
            fig.savefig(tmp, metadata={"Date": None, "Creator": None})
    return png, svg


def _target(ax_or_path: Any, figsize: tuple[float, float]) -> tuple[Axes, Figure | None]:
    if isinstance(ax_or_path, Axes):
        return ax_or_path, None
    if isinstance(ax_or_path, (str, Path)):
        fig = Figure(figsize=figsize, layout="constrained")
        return fig.add_subplot(), fig
    raise TypeError(
        f"ax_or_path = {ax_or_path!r}: must be a matplotlib Axes or a file path (str or Path)"
    )


# ---------------------------------------------------------------------------------------
# the safety / stability chart
# ---------------------------------------------------------------------------------------


def safety_stability_chart(
    ax_or_path: Axes | str | Path,
    *,
    plant_boundary: Any,
    string_boundary: Any,
    safety_region: Any = None,
    outer_region: Any = None,
    point: tuple[float, float] | Mapping[str, float] | None = None,
    title: str | None = None,
    plant_region: Any = None,
    string_region: Any = None,
    alpha_range: Sequence[float] | None = None,
    beta_range: Sequence[float] | None = None,
    kappa: float | None = None,
    sigma: float | None = None,
    string_band: Any = None,
) -> Axes | tuple[Path, Path]:
    """Stability, string-stability and safety regions of the CCC gains in the ``(beta, alpha)`` plane.

    Parameters
    ----------
    ax_or_path : Axes or path
        Draw on this Axes, or write ``<path>.png`` and ``<path>.svg``.
    plant_boundary, string_boundary : polyline or list of polylines
        Boundary curves, each ``(N, 2)`` of ``(beta, alpha)`` [1/s] (arrays or nested
        lists; ``None`` entries break a line).
    safety_region : polygon or list of polygons, optional
        Gains certified safe (e.g. the convex certified region), ``(beta, alpha)`` vertices.
    outer_region : polygon or list of polygons, optional
        An outer bound of the safe gains (drawn as a dashed outline, not shaded).
    point : (beta, alpha) or {"alpha": .., "beta": ..}, optional
        The configured gains, marked with a star.
    title : str, optional
        Axes title.
    plant_region, string_region : polygon or list of polygons, optional
        Areas to shade as plant stable / string stable (as produced by ``chart_data``).
    alpha_range, beta_range : (low, high), optional
        Axis limits [1/s]; default: the data's extent.
    kappa, sigma, string_band : optional
        The other keys of a ``chart_data`` dict, accepted so that
        ``safety_stability_chart(ax, **data)`` works; ``kappa`` and ``sigma`` complete a
        missing title, ``string_band`` is not drawn.

    Returns
    -------
    Axes or (Path, Path)
        The Axes drawn on, or the written PNG and SVG paths.
    """
    ax, fig = _target(ax_or_path, (6.4, 5.0))
    handles: list[Any] = []

    for poly in _as_curves(plant_region, "plant_region"):
        ax.add_patch(Polygon(poly, closed=True, facecolor=_PLANT_COLOR, edgecolor="none", zorder=1))
    if plant_region is not None:
        handles.append(Patch(facecolor=_PLANT_COLOR, label="plant stable"))
    for poly in _as_curves(string_region, "string_region"):
        ax.add_patch(Polygon(poly, closed=True, facecolor=_STRING_COLOR, alpha=0.6,
                             edgecolor="none", zorder=2))
    if string_region is not None:
        handles.append(Patch(facecolor=_STRING_COLOR, alpha=0.6, label="string stable"))
    safe = _as_curves(safety_region, "safety_region")
    for poly in safe:
        ax.add_patch(Polygon(poly, closed=True, facecolor=_SAFE_COLOR, alpha=0.45,
                             edgecolor=_SAFE_EDGE, hatch="//", linewidth=1.2, zorder=3))
    if safe:
        handles.append(Patch(facecolor=_SAFE_COLOR, alpha=0.45, edgecolor=_SAFE_EDGE, hatch="//",
                             label="certified safe"))
    outer = _as_curves(outer_region, "outer_region")
    for poly in outer:
        ax.add_patch(Polygon(poly, closed=True, fill=False, edgecolor=_OUTER_EDGE,
                             linestyle="--", linewidth=1.2, zorder=4))
    if outer:
        handles.append(Line2D([], [], color=_OUTER_EDGE, linestyle="--", label="safe: outer bound"))

    plant = _as_curves(plant_boundary, "plant_boundary")
    for c in plant:
        ax.plot(c[:, 0], c[:, 1], color=_PLANT_EDGE, linewidth=1.6, zorder=5)
    if plant:
        handles.append(Line2D([], [], color=_PLANT_EDGE, linewidth=1.6, label="stability boundary"))
    string = _as_curves(string_boundary, "string_boundary")
    for c in string:
        ax.plot(c[:, 0], c[:, 1], color=_STRING_EDGE, linewidth=1.6, linestyle="-.", zorder=5)
    if string:
        handles.append(Line2D([], [], color=_STRING_EDGE, linewidth=1.6, linestyle="-.",
                              label="string-stability boundary"))

    if point is not None:
        if isinstance(point, Mapping):
            pb, pa = float(point["beta"]), float(point["alpha"])
        else:
            pb, pa = (float(x) for x in point)
        ax.plot([pb], [pa], marker="*", markersize=13, color="black", linestyle="none", zorder=6)
        handles.append(Line2D([], [], marker="*", markersize=11, color="black", linestyle="none",
                              label=rf"configured gains ($\beta$ = {pb:g}, $\alpha$ = {pa:g})"))

    everything = plant + string + safe + outer + _as_curves(plant_region, "") + _as_curves(string_region, "")
    if beta_range is None or alpha_range is None:
        pts = np.vstack(everything) if everything else np.zeros((0, 2))
        pts = pts[np.all(np.isfinite(pts), axis=1)]
        if point is not None:
            pts = np.vstack([pts, [[pb, pa]]])
        if len(pts):
            lo, hi = pts.min(axis=0), pts.max(axis=0)
            pad = 0.05 * np.maximum(hi - lo, 1e-3)
            if beta_range is None:
                beta_range = (lo[0] - pad[0], hi[0] + pad[0])
            if alpha_range is None:
                alpha_range = (min(0.0, lo[1]), hi[1] + pad[1])
    if beta_range is not None:
        ax.set_xlim(float(beta_range[0]), float(beta_range[1]))
    if alpha_range is not None:
        ax.set_ylim(float(alpha_range[0]), float(alpha_range[1]))
    ax.set_xlabel(r"$\beta$ [1/s]")
    ax.set_ylabel(r"$\alpha$ [1/s]")
    if title is None and kappa is not None and sigma is not None:
        title = rf"$\kappa$ = {float(kappa):g} 1/s, $\sigma$ = {float(sigma):g} s"
    if title:
        ax.set_title(title)
    ax.grid(True, linewidth=0.4, alpha=0.5)
    if handles:
        ax.legend(handles=handles, loc="best", fontsize="small", framealpha=0.9)
    if fig is not None:
        return save_figure(fig, ax_or_path)  # type: ignore[arg-type]
    return ax


# ---------------------------------------------------------------------------------------
# heatmaps of sweeps
# ---------------------------------------------------------------------------------------


def _edges(centers: np.ndarray) -> np.ndarray:
    """Cell edges around (possibly non-uniform) sorted cell centres."""
    c = np.asarray(centers, dtype=float)
    if len(c) == 1:
        return np.array([c[0] - 0.5, c[0] + 0.5])
    mid = 0.5 * (c[1:] + c[:-1])
    return np.concatenate([[c[0] - (mid[0] - c[0])], mid, [c[-1] + (c[-1] - mid[-1])]])


def heatmap(
    ax_or_path: Axes | str | Path,
    *,
    x_values: Sequence[Any],
    y_values: Sequence[Any],
    values: Sequence[Sequence[Any]],
    x_name: str,
    y_name: str,
    title: str | None = None,
    categories: Sequence[str] | None = None,
    colors: Mapping[str, str] | None = None,
    value_label: str | None = None,
    annotate: bool = False,
    labels: Mapping[str, str] | None = None,
) -> Axes | tuple[Path, Path]:
    """A 2-D grid of sweep results: verdict categories or numbers (e.g. region areas).

    Parameters
    ----------
    ax_or_path : Axes or path
        Draw on this Axes, or write ``<path>.png`` and ``<path>.svg``.
    x_values, y_values : sequence of numbers or words
        Grid coordinates (cell centres; numbers or exact-number strings such as ``"3/5"``;
        an axis with a word, e.g. a CCC variant, is drawn at 0, 1, ... labelled by its words).
    values : 2-D sequence, shape ``(len(y_values), len(x_values))``
        Strings (categories, e.g. verdicts) or numbers; ``None`` = missing (left blank).
    x_name, y_name : str
        Axis labels (with units).
    title : str, optional
        Axes title.
    categories : sequence of str, optional
        Order of the categories in the legend (default: verdict order, then first seen).
    colors : mapping, optional
        Category colours (default :data:`VERDICT_COLORS`, then tab10).
    value_label : str, optional
        Colour-bar label for numeric values.
    annotate : bool
        Write each cell's value in it (black or white, whichever reads on the cell colour).
    labels : mapping, optional
        Display names of the categories (legend and cell labels).

    A bare parameter name as ``x_name`` / ``y_name`` (``alpha``) gets its symbol and unit
    (``α [1/s] (alpha)``). A grid with one row and no ``y_name`` (a 1-D sweep) is drawn
    as a line plot over ``x`` instead of a one-row heat map.
    """
    from fractions import Fraction

    def num(x: Any) -> float:
        return float(Fraction(x)) if isinstance(x, str) else float(x)

    def coords(values: Sequence[Any]) -> tuple[np.ndarray, list[str] | None]:
        """Numbers as they are; an axis with a word (a CCC variant, ``inf``) as 0, 1, ...
        with the words as tick labels."""
        try:
            return np.array([num(v) for v in values]), None
        except (ValueError, ZeroDivisionError, TypeError, OverflowError):
            return np.arange(len(values), dtype=float), [str(v) for v in values]

    xs, x_ticks = coords(x_values)
    ys, y_ticks = coords(y_values)
    grid = [list(row) for row in values]
    if len(grid) != len(ys) or any(len(row) != len(xs) for row in grid):
        raise ValueError(
            f"values: must have shape (len(y_values), len(x_values)) = ({len(ys)}, {len(xs)})"
        )
    x_name, y_name = _axis_label(x_name), _axis_label(y_name)
    names = dict(labels or {})
    if len(ys) == 1 and not y_name:
        return _line(ax_or_path, xs, grid[0], x_name=x_name, title=title, categories=categories,
                     colors=colors, value_label=value_label, names=names, x_ticks=x_ticks)
    ax, fig = _target(ax_or_path, (6.4, 5.0))
    flat = [v for row in grid for v in row if v is not None]
    categorical = any(isinstance(v, str) for v in flat)
    xe, ye = _edges(xs), _edges(ys)
    cell_rgb: dict[tuple[int, int], tuple[float, float, float]] = {}
    if categorical:
        present = [str(v) for v in flat]
        if categories is not None:
            seen = [str(c) for c in categories]
        else:  # verdicts in their canonical order, then the rest in order of appearance
            seen = [c for c in VERDICT_COLORS if c in present]
        for v in present:
            if v not in seen:
                seen.append(v)
        palette = dict(VERDICT_COLORS)
        palette.update(colors or {})
        tab = ["#1f77b4", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2", "#17becf", "#bcbd22"]
        cols = [palette.get(c, tab[k % len(tab)]) for k, c in enumerate(seen)]
        index = {c: k for k, c in enumerate(seen)}
        data = np.ma.masked_invalid(
            np.array([[np.nan if v is None else index[str(v)] for v in row] for row in grid], dtype=float)
        )
        cmap = ListedColormap(cols)
        norm = BoundaryNorm(np.arange(-0.5, len(cols) + 0.5), len(cols))
        ax.pcolormesh(xe, ye, data, cmap=cmap, norm=norm, edgecolors="white", linewidth=0.5)
        ax.legend(handles=[Patch(facecolor=c, label=names.get(n, n)) for c, n in zip(cols, seen)],
                  loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize="small")
        from matplotlib.colors import to_rgb

        for iy, row in enumerate(grid):
            for ix, v in enumerate(row):
                if v is not None:
                    cell_rgb[(iy, ix)] = to_rgb(cols[index[str(v)]])
    else:
        data = np.ma.masked_invalid(
            np.array([[np.nan if v is None else float(v) for v in row] for row in grid], dtype=float)
        )
        mesh = ax.pcolormesh(xe, ye, data, cmap="viridis", edgecolors="white", linewidth=0.5)
        cbar = ax.figure.colorbar(mesh, ax=ax)
        if value_label:
            cbar.set_label(value_label)
        for iy, row in enumerate(grid):
            for ix, v in enumerate(row):
                if v is not None and math.isfinite(float(v)):
                    cell_rgb[(iy, ix)] = tuple(mesh.cmap(mesh.norm(float(v)))[:3])
    if annotate:
        for iy, row in enumerate(grid):
            for ix, v in enumerate(row):
                if v is None:
                    continue
                text = names.get(v, v) if isinstance(v, str) else (
                    f"{v:.3g}" if math.isfinite(float(v)) else str(v))
                r, g, b = cell_rgb.get((iy, ix), (1.0, 1.0, 1.0))
                dark = 0.2126 * r + 0.7152 * g + 0.0722 * b < 0.5
                ax.text(xs[ix], ys[iy], str(text).replace(" ", "\n") if len(str(text)) > 10 else text,
                        ha="center", va="center", fontsize=8,
                        color="white" if dark else "black")
    ax.set_xlim(xe[0], xe[-1])
    ax.set_ylim(ye[0], ye[-1])
    if x_ticks is not None:
        ax.set_xticks(xs, x_ticks)
    if y_ticks is not None:
        ax.set_yticks(ys, y_ticks)
    ax.set_xlabel(x_name)
    ax.set_ylabel(y_name)
    if title:
        ax.set_title(title)
    if fig is not None:
        return save_figure(fig, ax_or_path)  # type: ignore[arg-type]
    return ax


def _axis_label(name: str) -> str:
    """``alpha`` -> ``α [1/s]  (alpha)``: a bare parameter name gets its symbol and unit."""
    if not name or "[" in name or " " in name:
        return name
    from ._symbols import param_info, unit_text

    sym, _, unit, _ = param_info(name)
    if sym in ("-", "") or sym == name and not unit:
        return name
    unit = unit_text(unit)
    return f"{sym} [{unit}]  ({name})" if unit and unit != "-" else f"{sym}  ({name})"


def _line(ax_or_path: Axes | str | Path, xs: np.ndarray, values: Sequence[Any], *, x_name: str,
          title: str | None, categories: Sequence[str] | None, colors: Mapping[str, str] | None,
          value_label: str | None, names: Mapping[str, str],
          x_ticks: Sequence[str] | None = None) -> Axes | tuple[Path, Path]:
    """A 1-D sweep: categories as levels joined by a line, or numbers as a line plot
    (``x_ticks``: the words of an axis of words, drawn at 0, 1, ...)."""
    ax, fig = _target(ax_or_path, (6.4, 3.2))
    order = np.argsort(xs)
    xs = np.asarray(xs)[order]
    vals = [values[i] for i in order]
    if any(isinstance(v, str) for v in vals):
        seen = [str(c) for c in categories] if categories is not None else \
            [c for c in VERDICT_COLORS if c in {str(v) for v in vals if v is not None}]
        for v in vals:
            if v is not None and str(v) not in seen:
                seen.append(str(v))
        palette = dict(VERDICT_COLORS)
        palette.update(colors or {})
        ys = [np.nan if v is None else seen.index(str(v)) for v in vals]
        ax.plot(xs, ys, "-", color="0.6", lw=1.0, drawstyle="steps-mid", zorder=1)
        for x, y, v in zip(xs, ys, vals):
            if v is not None:
                ax.plot([x], [y], "o", ms=7, color=palette.get(str(v), "#555555"), zorder=2)
        ax.set_yticks(range(len(seen)), [names.get(c, c) for c in seen])
        ax.set_ylim(-0.6, len(seen) - 0.4)
    else:
        ys = [np.nan if v is None else float(v) for v in vals]
        ax.plot(xs, ys, "-o", color="#1f77b4", ms=4, lw=1.4)
        if value_label:
            ax.set_ylabel(value_label)
    if x_ticks is not None:
        ax.set_xticks(range(len(x_ticks)), list(x_ticks))
    ax.set_xlabel(x_name)
    ax.grid(True, linewidth=0.4, alpha=0.5)
    if title:
        ax.set_title(title)
    if fig is not None:
        return save_figure(fig, ax_or_path)  # type: ignore[arg-type]
    return ax
