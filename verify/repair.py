"""Minimal repairs: the certified parameter set nearest to the given one.

``nearest_repair(config, ["ccc.alpha", "cbf.gamma"])`` searches, among configurations that differ
from ``config`` only in the listed parameters (``section.key`` as in
:mod:`verify.envelope`), for a **certified** one nearest to ``config`` in the norm

    d(x, x0) = max_i |x_i - x0_i| / s_i,    s_i = |x0_i| (or 1 in the key's unit if x0_i = 0)

the largest *relative* change of any varied parameter (dimensionless, so metres, 1/s and
m/s^2 can be compared: ``d = 0.1`` means no parameter moved by more than 10 %). Every
candidate is certified by the engine; the reported one has its certificate, re-checked by
:func:`verify.certificate.verify_certificate`.

How the search works, and what it proves:

* **All varied parameters monotone** (domain ends, ``domain.closing_max``, ``cbf.gamma``,
  the input limits under Assumption 1; :class:`verify.envelope.AxisStructure`): moving every
  parameter by the same relative step ``d`` in its favourable direction dominates every
  point at distance ``<= d``, so the verdict is monotone in ``d`` along that diagonal and a
  bisection on ``d`` brackets the *exact* nearest distance: certified at ``d_c``,
  falsified at ``d_f``, and every configuration closer than ``d_f`` is falsified.
  If the most favourable corner of the allowed box is falsified, *no* certified
  configuration exists in the box (exit 1).
* **A single gain** (``ccc.alpha``, ``ccc.beta``, ``ccc.alpha_cc``): the certified
  values form an interval, so the two rays out of ``x0`` are scanned and the first
  transition found is the nearest (proven).
* **Otherwise** (``rho`` parameters, ``h_st``, ``kappa``, ``delta``, mixtures): the
  ``3^k - 1`` rays ``x0 + d s ⊙ scale`` (``s`` in ``{-1, 0, 1}^k``) are scanned at
  ``steps`` distance levels up to ``max_change``, level by level; the first level with a
  certified candidate is refined by bisection along its rays. The result is the nearest
  certified configuration *found*, not proven nearest.
"""

from __future__ import annotations

import itertools
import time
from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path
from typing import Any, Callable, Sequence

from controllers.errors import ConfigError
from controllers.exact import fraction_str, to_fraction

from .envelope import (AxisStructure, Evaluator, PointLog, PointResult, axis_value, default_range, parse_axis,
                       relative_width, short_decimal_between, value_text)

__all__ = ["RepairResult", "nearest_repair", "nearest_in_polygon", "repair_json", "NORM_WORDS", "LOG_NAME"]

LOG_NAME = "repair.jsonl"

NORM_WORDS = ("d(x, x0) = max over the varied parameters of |x_i - x0_i| / s_i with s_i = |x0_i| "
              "(1 in the parameter's unit when x0_i = 0): the largest relative change of any varied "
              "parameter, dimensionless (d = 0.1: no parameter moved by more than 10 %)")


@dataclass(frozen=True, kw_only=True)
class RepairResult:
    """The answer of :func:`nearest_repair`.

    Attributes
    ----------
    found : PointResult or None
        The nearest certified configuration found (its values, certificate).
    distance : Fraction or None
        Its distance ``d`` from the given parameters.
    distance_falsified : Fraction or None
        A distance below which (on the searched rays, or everywhere when ``proven``)
        every configuration is falsified.
    proven : bool
        The distance is the exact nearest distance within the bracket (monotone or
        single-interval case).
    exit_code : int
        0 found, 1 proven that none exists in the allowed box, 3 undecided.
    reason : str or None
        Why none was found, or in what sense the found one is nearest.
    """

    config: object
    keys: list
    original: dict
    box: dict
    found: PointResult | None
    distance: Fraction | None
    distance_falsified: Fraction | None
    proven: bool
    exit_code: int
    reason: str | None
    candidates: list
    seconds: float
    evaluated: int
    reused: int
    log_path: str
    recheck: dict = field(default_factory=dict)
    notes: list = field(default_factory=list)


def _scales(x0: dict[str, Fraction]) -> dict[str, Fraction]:
    return {k: (abs(v) if v != 0 else Fraction(1)) for k, v in x0.items()}


def _distance(x: dict[str, Fraction], x0: dict[str, Fraction], s: dict[str, Fraction]) -> Fraction:
    return max(abs(x[k] - x0[k]) / s[k] for k in x0)


def nearest_repair(config, keys: Sequence[str], *, box: dict | None = None, max_change: Fraction = Fraction(1),
           steps: int = 8, rel_width: Fraction = Fraction(1, 100), time_budget: float = 30.0,
           out_dir: Path, resume: bool = False, overwrite: bool = False, command: str = "",
           max_seconds: float | None = None, progress: Callable[[str], None] | None = None) -> RepairResult:
    """Search the certified configuration nearest to ``config`` varying only ``keys``.

    Parameters
    ----------
    config : Config
    keys : sequence of str
        ``section.key`` parameters to vary (at most 4).
    box : dict, optional
        ``{key: (lo, hi)}`` allowed values (default: ``x0 ± max_change * s``, kept valid).
    max_change : Fraction
        Largest relative change searched (default 1 = 100 %).
    steps : int
        Distance levels scanned on the rays (non-monotone search).
    rel_width : Fraction
        Relative width to which the distance is bisected.
    time_budget : float
        Engine budget per candidate [s].
    out_dir : Path
        ``repair.jsonl`` (resumable log) and ``certificates/``.
    """
    t0 = time.perf_counter()
    # under lag: one window for every evaluated point (interval/convexity arguments need one (R))
    from .robust import with_common_lag_window

    config = with_common_lag_window(config)
    keys = [k.strip() for k in keys]
    if not keys:
        raise ConfigError("--vary: give at least one parameter, e.g. --vary ccc.alpha,cbf.gamma")
    if len(set(keys)) != len(keys):
        raise ConfigError(f"--vary {','.join(keys)}: a parameter is listed twice")
    if len(keys) > 4:
        raise ConfigError(f"--vary {','.join(keys)}: at most 4 parameters (the search scans 3^k - 1 rays)")
    max_change = to_fraction(max_change, "--max-change")
    if max_change <= 0:
        raise ConfigError(f"--max-change {fraction_str(max_change)}: must be > 0 (relative change, e.g. 0.5)")
    if steps < 1:
        raise ConfigError(f"--steps {steps}: must be >= 1")
    axes = {k: parse_axis(config, k) for k in keys}
    x0: dict[str, Fraction] = {}
    for k in keys:
        v = axis_value(config, k)
        if v is None:
            raise ConfigError(f"--vary {k}: the parameter is unbounded (inf) in this configuration; "
                              f"set a finite value first (--set {k}=...)")
        x0[k] = v
    s = _scales(x0)
    box = dict(box or {})
    for k in box:
        if k not in keys:
            raise ConfigError(f"--domain {k}=...: {k} is not a --vary parameter ({', '.join(keys)})")
    bx: dict[str, tuple[Fraction, Fraction]] = {}
    for k in keys:
        if k in box:
            bx[k] = tuple(box[k])
            continue
        lo, hi = x0[k] - max_change * s[k], x0[k] + max_change * s[k]
        if k.startswith("domain."):  # keep the domain valid (non-empty ranges, closing bound > 0)
            vlo, vhi = default_range(config, axes[k])
            lo, hi = max(lo, min(vlo, x0[k])), min(hi, max(vhi, x0[k]))
        bx[k] = (lo, hi)
    log = PointLog(Path(out_dir) / LOG_NAME, {"config_sha256": config.sha256, "axes": keys, "mode": "repair"},
                   resume=resume, overwrite=overwrite)
    ev = Evaluator(config, Path(out_dir), log, time_budget=time_budget, command=command,
                   deadline=None if max_seconds is None else t0 + max_seconds, progress=progress)
    cands: list[tuple[Fraction, PointResult]] = []

    def at(x: dict[str, Fraction]) -> PointResult:
        pr = ev.evaluate(x)
        if pr.verdict not in ("invalid",):
            cands.append((_distance(x, x0, s), pr))
        return pr

    def inside(x: dict[str, Fraction]) -> bool:
        return all(bx[k][0] <= x[k] <= bx[k][1] for k in keys)

    def finish(found, dist, dist_f, proven, code, reason, notes=()) -> RepairResult:
        recheck: dict = {}
        if found is not None:
            ok, msg = ev.recheck(found)
            recheck = {"ok": ok, "message": msg}
            if not ok:  # never report what does not re-check
                found, dist, dist_f, proven, code = None, None, None, False, 3
                reason = f"the candidate's certificate did not re-check: {msg}"
        return RepairResult(config=config, keys=keys, original=x0, box=bx, found=found, distance=dist,
                            distance_falsified=dist_f, proven=proven, exit_code=code, reason=reason,
                            candidates=sorted(cands, key=lambda c: c[0]), seconds=time.perf_counter() - t0,
                            evaluated=ev.evaluated, reused=ev.reused, log_path=str(log.path),
                            recheck=recheck, notes=list(notes))

    start = at(dict(x0))
    if start.certified:
        return finish(start, Fraction(0), None, True, 0, "the given parameters are already certified")

    gains = [_REGION_AXES.get(k) for k in keys]
    if len(keys) == 2 and all(gains) and not _region_refused(config, tuple(gains)):
        return _region_repair(config, keys, tuple(gains), x0, s, bx, ev, at, finish, time_budget, max_seconds,
                              rel_width)

    monotone = all(a.structure is AxisStructure.MONOTONE for a in axes.values())
    if monotone:
        sign = {k: (-1 if axes[k].persists == "down" else 1) for k in keys}

        def point(d: Fraction) -> dict[str, Fraction]:
            x = {}
            for k in keys:
                v = x0[k] + sign[k] * d * s[k]
                x[k] = min(max(v, bx[k][0]), bx[k][1])
            return x

        d_max = max((x0[k] - bx[k][0]) / s[k] if sign[k] < 0 else (bx[k][1] - x0[k]) / s[k] for k in keys)
        if d_max <= 0:
            return finish(None, None, None, False, 3, "the allowed box has no room in the favourable direction")
        corner = point(d_max)
        rc = at(corner)
        if rc.falsified:
            ok, msg = ev.recheck(rc)  # the proof of "none exists" rests on this counterexample
            if not ok:
                return finish(None, None, None, False, 3, f"undecided: the corner's counterexample did not re-check ({msg})")
            why = ", ".join(f"{k} = {value_text(corner[k])}" for k in keys)
            return finish(None, None, None, True, 1,
                          f"none exists along these parameters in the allowed box: the most favourable corner "
                          f"({why}) is falsified, and by monotonicity every other point of the box is too")
        if not rc.certified:
            return finish(None, None, None, False, 3,
                          f"undecided: the most favourable corner is {rc.verdict}")
        d_c, d_f = d_max, Fraction(0)
        best = rc
        while relative_width(d_c, d_f) > rel_width and not ev.out_of_time():
            mid = short_decimal_between(d_f, d_c)
            r = at(point(mid))
            if not (r.certified or r.falsified):  # undecided: try a third of the way from each end
                for t in (Fraction(1, 3), Fraction(2, 3)):
                    alt = short_decimal_between(d_f + (d_c - d_f) * (t - Fraction(1, 12)),
                                                d_f + (d_c - d_f) * (t + Fraction(1, 12)))
                    ra = at(point(alt))
                    if ra.certified or ra.falsified:
                        mid, r = alt, ra
                        break
            if r.certified:
                d_c, best = mid, r
            elif r.falsified:
                d_f = mid
            else:
                low = at(point(d_f))
                if not (low.falsified and ev.recheck(low)[0]):
                    return finish(best, d_c, None, False, 0, f"certified at distance {value_text(d_c)}; "
                                  f"bisection stopped: {r.verdict} at d = {value_text(mid)}")
                return finish(best, d_c, d_f, True, 0,
                              f"nearest distance in ({value_text(d_f)}, {value_text(d_c)}] (proven by "
                              f"monotonicity); bisection stopped: {r.verdict} at d = {value_text(mid)}")
        low = at(point(d_f))  # the lower bound rests on this counterexample (d_f = 0: the given point)
        ok, msg = ev.recheck(low) if low.falsified else (False, f"verdict {low.verdict}")
        if not ok:
            return finish(best, _distance(best.values, x0, s), None, False, 0,
                          f"certified at distance {value_text(d_c)}; no proven lower bound ({msg})")
        return finish(best, _distance(best.values, x0, s), d_f, True, 0,
                      f"nearest distance in ({value_text(d_f)}, {value_text(d_c)}]: every configuration closer "
                      f"than {value_text(d_f)} is falsified (proven: all varied parameters are monotone)")

    # ray search
    dirs = [d for d in itertools.product((-1, 0, 1), repeat=len(keys)) if any(d)]
    levels = [max_change * Fraction(j, steps) for j in range(1, steps + 1)]
    prev = Fraction(0)
    for lev in levels:
        hits: list[tuple[tuple, PointResult]] = []
        for dvec in dirs:
            x = {k: x0[k] + sd * lev * s[k] for k, sd in zip(keys, dvec)}
            if not inside(x):
                continue
            r = at(x)
            if r.certified:
                hits.append((dvec, r))
        if ev.out_of_time():
            break
        if hits:
            best_d, best = lev, hits[0][1]
            dist_f = None
            for dvec, r in hits:
                lo_d, hi_d, hi_r = prev, lev, r
                while relative_width(hi_d, lo_d) > rel_width and not ev.out_of_time():
                    mid = short_decimal_between(lo_d, hi_d)
                    x = {k: x0[k] + sd * mid * s[k] for k, sd in zip(keys, dvec)}
                    rm = at(x)
                    if rm.certified:
                        hi_d, hi_r = mid, rm
                    elif rm.falsified:
                        lo_d = mid
                    else:
                        break
                if hi_d < best_d or (hi_d == best_d and best is None):
                    best_d, best, dist_f = hi_d, hi_r, lo_d
            lo_pt = None
            if dist_f is not None and best is not None:
                dvec_best = [int((best.values[k] - x0[k]) / abs(best.values[k] - x0[k])) if best.values[k] != x0[k]
                             else 0 for k in keys]
                lo_pt = {k: x0[k] + sd * dist_f * s[k] for k, sd in zip(keys, dvec_best)}
            lo_rec = start if dist_f == 0 else (ev.log.get(lo_pt) if lo_pt is not None else None)
            lo_falsified = (dist_f is not None and lo_rec is not None and lo_rec.falsified
                            and ev.recheck(lo_rec)[0])
            single_interval = (len(keys) == 1 and axes[keys[0]].structure is AxisStructure.INTERVAL
                               and start.falsified and lo_falsified)
            if single_interval:
                reason = (f"nearest distance in ({value_text(dist_f or Fraction(0))}, {value_text(best_d)}] "
                          "(proven: the certified values of a single gain form an interval not containing "
                          "the given value)")
            else:
                reason = (f"nearest certified configuration found on {len(dirs)} rays: the first of {steps} distance "
                          f"levels with a certified candidate was d = {value_text(lev)}, refined by bisection along "
                          f"its ray to d = {value_text(best_d)}; an upper bound on the nearest distance, not proven "
                          "nearest: the verdict is not known to be monotone in these parameters")
            return finish(best, _distance(best.values, x0, s), dist_f, single_interval, 0, reason)
        prev = lev
    n_f = sum(1 for _, p in cands if p.falsified)
    n_i = sum(1 for _, p in cands if p.verdict == "inconclusive")
    stopped = " (stopped: the run's time limit was reached)" if ev.out_of_time() else ""
    return finish(None, None, None, False, 3,
                  f"none found along these parameters: no certified candidate on the {len(dirs)} rays at {steps} "
                  f"distance levels up to a relative change of {value_text(max_change)} ({n_f} falsified, "
                  f"{n_i} inconclusive, {len(ev.invalid)} not valid configurations){stopped}; not proven "
                  "that none exists (the verdict is not known to be monotone in these parameters)")


def repair_json(res: RepairResult) -> dict[str, Any]:
    """The ``--json`` object: the issue's shape (values as exact strings) plus details."""
    f = res.found
    return {
        "found": f is not None,
        "parameters": {} if f is None else {k: value_text(f.values[k]) for k in res.keys},
        "distance": None if res.distance is None else value_text(res.distance),
        "certificate": None if f is None else f.certificate,
        "reason": res.reason,
        "seconds": round(res.seconds, 3),
        "vary": list(res.keys),
        "original": {k: value_text(v) for k, v in res.original.items()},
        "box": {k: [value_text(a), value_text(b)] for k, (a, b) in res.box.items()},
        "norm": NORM_WORDS,
        "nearest": "proven" if (f is not None and res.proven) else ("found by search" if f is not None else None),
        "distance_falsified_below": None if res.distance_falsified is None else value_text(res.distance_falsified),
        "exit_code": res.exit_code,
        "recheck": res.recheck,
        "evaluated": res.evaluated,
        "reused": res.reused,
        "log": res.log_path,
        "config": {"name": res.config.name, "sha256": res.config.sha256},
        "candidates": [{"distance": value_text(d), "verdict": p.verdict,
                        "parameters": {k: value_text(v) for k, v in p.values.items()}} for d, p in res.candidates],
        "notes": list(res.notes),
    }


# ---------------------------------------------------------------------------------------
# two convex gains: through the region machinery
# ---------------------------------------------------------------------------------------
_REGION_AXES = {"ccc.alpha": "alpha", "ccc.beta": "beta", "ccc.alpha_cc": "alpha_cc", "cbf.gamma": "gamma"}


def _region_refused(config, gains: tuple[str, str]) -> bool:
    from .regions import check_convexity
    from .robust import with_common_lag_window

    try:
        check_convexity(with_common_lag_window(config), gains)  # compute_region fixes the window
    except ConfigError:
        return True
    return False


def nearest_in_polygon(points: Sequence[tuple[Fraction, Fraction]], x0: Sequence[Fraction],
                       s: Sequence[Fraction]) -> tuple[Fraction, tuple[Fraction, Fraction]] | None:
    """Exact nearest point of a closed convex polygon to ``x0`` in ``max_i |x_i - x0_i| / s_i``.

    The smallest box ``x0 ± t s`` meeting the polygon touches it at a polygon vertex or with
    a box corner on a polygon edge, so those candidates suffice. Returns ``(t, point)``, or
    ``None`` for an empty polygon.
    """
    from .regions import point_in_polygon

    pts = [(Fraction(a), Fraction(b)) for a, b in points]
    if not pts:
        return None
    x0 = (Fraction(x0[0]), Fraction(x0[1]))
    if len(pts) >= 3 and point_in_polygon(pts, x0):
        return Fraction(0), x0
    best: tuple[Fraction, tuple[Fraction, Fraction]] | None = None
    for p in pts:
        t = max(abs(p[0] - x0[0]) / s[0], abs(p[1] - x0[1]) / s[1])
        if best is None or t < best[0]:
            best = (t, p)
    n = len(pts)
    for i in range(n if n > 2 else n - 1):
        p, q = pts[i], pts[(i + 1) % n]
        dx, dy = q[0] - p[0], q[1] - p[1]
        for sx, sy in ((1, 1), (1, -1), (-1, 1), (-1, -1)):
            # x0 + t (sx s0, sy s1) = p + lam (q - p)
            a11, a12, b1 = sx * s[0], -dx, p[0] - x0[0]
            a21, a22, b2 = sy * s[1], -dy, p[1] - x0[1]
            det = a11 * a22 - a12 * a21
            if det == 0:
                continue
            t = (b1 * a22 - a12 * b2) / det
            lam = (a11 * b2 - a21 * b1) / det
            if t >= 0 and 0 <= lam <= 1 and (best is None or t < best[0]):
                best = (t, (p[0] + lam * dx, p[1] + lam * dy))
    return best


def _short_point_inside(poly, z, x0, sc, d_max):
    """A point with few decimals inside the convex polygon ``poly``, near ``z``, at distance
    ``<= d_max`` from ``x0`` (rounded toward the polygon's centroid), or ``None``."""
    import math

    from .regions import point_in_polygon

    pts = [(Fraction(a), Fraction(b)) for a, b in poly]
    if len(pts) < 3:
        return None
    cx = sum(p[0] for p in pts) / len(pts)
    cy = sum(p[1] for p in pts) / len(pts)
    for k in range(1, 13):
        q = Fraction(10) ** k
        def toward(zi, ci):
            return Fraction(math.ceil(zi * q) if ci >= zi else math.floor(zi * q)) / q
        cand = (toward(z[0], cx), toward(z[1], cy))
        d = max(abs(cand[0] - x0[0]) / sc[0], abs(cand[1] - x0[1]) / sc[1])
        if d <= d_max and point_in_polygon(pts, cand):
            return cand
    return None


def _region_repair(config, keys, gains, x0, s, bx, ev, at, finish, time_budget, max_seconds, rel_width):
    """Two gains: the certified inner polygon and the proven outer polygon of the region give
    the nearest distance between ``d(outer)`` (a proven lower bound) and ``d(inner)``."""
    from .regions import RegionStatus, compute_region

    box = []
    for k, g in zip(keys, gains):
        lo, hi = bx[k]
        lo = max(lo, Fraction(0)) if g != "gamma" else max(lo, x0[k] / 1000)
        box.append((lo, hi))
    budget = max(30.0, min(300.0, 10 * time_budget)) if max_seconds is None else max(10.0, 0.8 * max_seconds)
    reg = compute_region(config, gains, (box[0], box[1]), time_budget=budget, workers=1,
                         call_budget=min(time_budget, 10.0))
    where = f"{keys[0]} in [{value_text(box[0][0])}, {value_text(box[0][1])}], " \
            f"{keys[1]} in [{value_text(box[1][0])}, {value_text(box[1][1])}]"
    if reg.status is RegionStatus.EMPTY:
        return finish(None, None, None, True, 1,
                      f"none exists along these parameters in the box {where}: the gain region is proven empty "
                      f"({reg.empty_reason})")
    if reg.status is not RegionStatus.NONEMPTY or not reg.inner:
        return finish(None, None, None, False, 3,
                      f"undecided: the region computation over {where} found no certified gain "
                      f"({reg.status.value} in {reg.seconds:.0f} s)")
    sc = (s[keys[0]], s[keys[1]])
    x0p = (x0[keys[0]], x0[keys[1]])
    inner = nearest_in_polygon(reg.inner, x0p, sc)
    outer = nearest_in_polygon(reg.outer, x0p, sc) if reg.outer else None
    d_lo = outer[0] if outer is not None else None
    notes = [f"gain region over {where}: {len(reg.inner)} certified vertices, inner/outer area "
             f"{float(reg.tightness):.3f}, {reg.seconds:.1f} s"]
    # the nearest point of the inner polygon is certified by convexity; certify it directly too
    # (first a short decimal point of the inner polygon within the requested width of it)
    nice = _short_point_inside(reg.inner, inner[1], x0p, sc, inner[0] * (1 + rel_width) + (rel_width if inner[0] == 0 else 0))
    verts = sorted((tuple(v) for v in reg.inner),
                   key=lambda p: max(abs(p[0] - x0p[0]) / sc[0], abs(p[1] - x0p[1]) / sc[1]))
    for pt in ([nice] if nice is not None else []) + [inner[1]] + verts:
        r = at({keys[0]: pt[0], keys[1]: pt[1]})
        if r.certified:
            d = max(abs(pt[0] - x0p[0]) / sc[0], abs(pt[1] - x0p[1]) / sc[1])
            bound = (f"every gain pair closer than {value_text(d_lo)} lies outside the proven outer polygon, so "
                     "none is certified" if d_lo is not None else "no lower bound (no outer polygon)")
            return finish(r, d, d_lo, d_lo is not None, 0,
                          f"nearest distance in [{value_text(d_lo) if d_lo is not None else '?'}, {value_text(d)}]: "
                          + ("a short decimal point of the certified inner polygon of the convex gain region within "
                           f"the requested relative width ({value_text(rel_width)}) of its nearest point "
                           f"(distance {value_text(inner[0])})" if pt == nice and pt != inner[1] else
                           "the nearest point of the certified inner polygon of the convex gain region")
                          + f"; {bound}",
                          notes)
    return finish(None, None, d_lo, False, 3, "undecided: no point of the inner polygon re-certified", notes)
