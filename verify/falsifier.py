"""Sampling falsifier of the CBF condition, with exact confirmation of every counterexample.

The margin ``m = (v1 - v) - rho_v u_eff - rho_v1 a1 + gamma b`` (eq:app_CBF,
docs/verification.md#the-margin) is evaluated in vectorised numpy over ``C ∩ D`` with ``h = rho + b``: a dense
grid, uniform random states, states on the breakpoints ``h in {h_st, h_go, h_CC}`` (both
sides of the jump), both ends of ``a1``, then local refinement around the worst states. A
float result is only a candidate: :func:`exact_margin` re-evaluates it in rational
arithmetic and only a negative exact margin is reported. :class:`Search` runs these stages one
at a time, so the engine can stop after any of them (docs/proof-methods.md#sampling-falsifier).
"""

from __future__ import annotations

import enum
import math
import time
from dataclasses import dataclass
from fractions import Fraction

import numpy as np

from controllers.ccc_law import ccc_command
from controllers.saturation import effective_input

from .margin import Counterexample, exact_margin, rho_upper

__all__ = ["Counterexample", "margin_numpy", "margin_batched", "margins_at_ends", "exact_margin", "falsify",
           "FalsifierStats", "Search", "CounterexampleSearch"]


class CounterexampleSearch(enum.Enum):
    """Which counterexample a ``falsified`` verdict carries (both are exactly confirmed).

    ``FIRST_CONFIRMED`` (the default of ``certify``): the search stops at the first state whose
    exact margin is negative -- among the least float margins of the coarse grid, else of the
    dense grid, else of the dense grid and breakpoint states, else a prover's candidate -- so a
    falsified answer usually costs the coarse grid only. ``WORST_FOUND``
    (``certify --worst-counterexample``): the random and refinement stages run too and the
    counterexample is the exactly confirmed state of least float margin over all of them.
    """

    FIRST_CONFIRMED = "first-confirmed"
    WORST_FOUND = "worst-found"

    @property
    def words(self) -> str:
        return {"first-confirmed": "the first exactly confirmed counterexample (the search stopped there)",
                "worst-found": "the worst counterexample found (grid, breakpoint, random and refinement "
                               "states; exactly confirmed)"}[self.value]


@dataclass(frozen=True, kw_only=True)
class FalsifierStats:
    """What the sampling falsifier did.

    ``states`` float states evaluated; ``seconds`` [s] spent; ``min_margin`` [m/s] least float
    margin seen (a float, never evidence); ``search`` which counterexample was asked for.
    """

    states: int
    seconds: float
    min_margin: float
    search: CounterexampleSearch = CounterexampleSearch.WORST_FOUND

    def __post_init__(self) -> None:
        if self.states < 0 or self.seconds < 0:
            raise ValueError(f"FalsifierStats: states = {self.states}, seconds = {self.seconds}: must be >= 0")
        if not isinstance(self.search, CounterexampleSearch):
            raise TypeError(f"FalsifierStats.search = {self.search!r}: must be a CounterexampleSearch")

    @property
    def states_per_second(self) -> float:
        return self.states / self.seconds if self.seconds > 0 else float("inf")


def margin_numpy(config, b, v, v1, a1):
    """CBF margin [m/s] at ``h = rho(v, v1) + b`` (float64, vectorised)."""
    rho = config.rho(v, v1)
    h = rho + b
    u = ccc_command(config.ccc, h, v, v1)
    ueff = effective_input(u, v, config.limits)
    return (v1 - v) - config.rho.rho_v(v, v1) * ueff - config.rho.rho_v1(v, v1) * a1 + float(config.gamma) * b


def _margin_base(config, b, v, v1):
    """``((v1 - v) - rho_v u_eff, rho_v1, gamma b, h)``: the a1-free parts of :func:`margin_numpy`
    and the headway ``h = rho + b`` [m]."""
    rho, rho_v, rho_v1 = config.rho.rho_and_partials(v, v1)
    h = rho + b
    u = ccc_command(config.ccc, h, v, v1)
    ueff = effective_input(u, v, config.limits)
    return (v1 - v) - rho_v * ueff, rho_v1, float(config.gamma) * b, h


def margins_at_ends(config, b, v, v1, a1s: list) -> list:
    """:func:`margin_numpy` for each array in ``a1s`` (same shape as ``v``), bit for bit.

    The margin is affine in ``a1`` (eq:app_CBF): ``rho``, the law and ``sat`` are evaluated once
    per state and ``base - rho_v1 a1 + gamma b`` is formed with the same float operations, in
    the same order, as :func:`margin_numpy`. Cache-sized blocks, on two threads for large inputs.
    """
    base, rv1, gb, _ = _blocks(config, b, v, v1)
    return [base - rv1 * a1 + gb for a1 in a1s]


def _blocks(config, b, v, v1):
    """:func:`_margin_base` as four arrays of ``v``'s shape, in cache-sized blocks (on the
    thread pool when there are more than two blocks; the blocks are elementwise, so the same bits)."""
    n = v.size
    if n <= 2 * _CHUNK:
        return tuple(np.broadcast_to(x, v.shape) for x in _margin_base(config, b, v, v1))
    parts = tuple(np.empty(n) for _ in range(4))

    def job(i: int) -> None:
        s = slice(i, i + _CHUNK)
        for out, x in zip(parts, _margin_base(config, b[s], v[s], v1[s])):
            out[s] = x

    list(_pool().map(job, range(0, n, _CHUNK)))
    return parts


_POOL: list = []


def _pool():
    """One small thread pool for the process (numpy releases the GIL; starting threads per call
    cost more than the work on small batches)."""
    if not _POOL:
        from concurrent.futures import ThreadPoolExecutor

        _POOL.append(ThreadPoolExecutor(2))
    return _POOL[0]


#: points per axis of the coarse stage (a sub-grid of the dense grid and of the breakpoint
#: states) that the default (first-confirmed) search samples before the provers run. Measured
#: (issue 14; docs/proof-methods.md#sampling-falsifier) on the benchmark set with 100 random
#: configurations (102 falsified) and on 80 random rho models of tests/property/strategies.py
#: under the benchmark controller (74 falsified): 4, 8 and 16 points answer as many falsified
#: instances at once as the whole grid and breakpoint stage (101 and 69), at under 1 ms
#: against 7 to 16 ms (median CPU). Without the closing-bound refinement of the speed axes
#: (_sub_axis) 16 points answered 51 of the 74. 16 leaves a margin on the b axis at no
#: measurable cost (the stage is one evaluation, dominated by its fixed cost). A miss costs
#: the provers' time up to the first unproven piece, never a wrong answer.
N_COARSE = 16

#: headway [m] below 0 beyond which a float state is taken to lie outside C ∩ D (h >= 0)
_H_SLACK = 1e-6

_CHUNK = 16384  # states per block: keeps the ~20 temporaries of the law in L2 cache


def margin_batched(config, b, v, v1, a1, *, workers: int = 2):
    """:func:`margin_numpy` in cache-sized blocks on a small thread pool (numpy releases the GIL)."""
    from concurrent.futures import ThreadPoolExecutor

    b, v, v1, a1 = np.broadcast_arrays(*(np.asarray(x, dtype=np.float64) for x in (b, v, v1, a1)))
    n = v.size
    out = np.empty(n)
    if n <= 2 * _CHUNK:
        return margin_numpy(config, b, v, v1, a1)

    def job(i: int) -> None:
        s = slice(i, i + _CHUNK)
        out[s] = margin_numpy(config, b[s], v[s], v1[s], a1[s])

    if workers == 2:
        list(_pool().map(job, range(0, n, _CHUNK)))
    else:
        with ThreadPoolExecutor(workers) as ex:
            list(ex.map(job, range(0, n, _CHUNK)))
    return out


_DENOMINATORS = (1, 2, 4, 10, 100, 1000, 10**6)


def _short(x: float, den: int | None, lo: Fraction, hi: Fraction, *, down: bool = False) -> Fraction:
    """``x`` as a rational with denominator ``den`` (``None``: exactly), clamped to ``[lo, hi]``."""
    if den is None:
        f = Fraction(x)
    else:
        f = Fraction(math.floor(x * den) if down else round(x * den), den)
    return min(max(f, lo), hi)


def confirm(config, b: float, v: float, v1: float, a1: float, *,
            below: Fraction = Fraction(0)) -> Counterexample | None:
    """Exact confirmation of a float candidate: short rationals first (readable), then exactly.

    Accepted only with exact margin ``< below`` (``below = -eps`` under a tolerance ``eps``).
    ``b`` is rounded down: a smaller ``b`` only lowers ``gamma b``.
    """
    dom = config.domain
    a1q = Fraction(a1).limit_denominator(10**6)
    if not (dom.a1[0] <= a1q <= dom.a1[1]):
        a1q = Fraction(a1)
    for den in (*_DENOMINATORS, None):
        vq, v1q = _short(v, den, *dom.v), _short(v1, den, *dom.v1)
        bq = _short(b, den, Fraction(0), Fraction(10**9), down=True)
        rho = rho_upper(config, vq, v1q)
        if rho is None:  # no exact value or bound there: try the next rounding
            continue
        cx = exact_margin(config, rho + bq, vq, v1q, a1q)
        if cx is not None and cx.margin < below:
            return cx
    return None


def _sub_axis(n_points: int, k: int, step: float, closing_max: float | None) -> np.ndarray:
    """Indices of ``k`` evenly spread points of an axis of ``n_points`` (both ends included).

    Under a closing bound the speed axes get more points, until neighbours are at most
    ``closing_max`` apart (``step`` [m/s]: the axis spacing), or all of them: otherwise only the
    states with ``v = v1`` would pass the bound, and the states off the diagonal, where the
    margin is often least, would be left to the dense stages.
    """
    n = n_points - 1
    if closing_max is not None:
        gap = max(1, math.floor(closing_max / step)) if step > 0 else n
        k = max(k, math.ceil(n / gap) + 1)  # rounded linspace(0, n, k): gaps <= ceil(n / (k - 1))
    # k <= n_points: the points are at least one index apart, so the rounded ones are distinct
    return np.round(np.linspace(0, n, min(k, n_points))).astype(int)


class Search:
    """The falsifier's sample sequence in stages, so the engine can stop after any of them.

    ``quick()`` evaluates the dense grid and the controller breakpoints (no random numbers;
    ``grid()`` then ``breakpoints()``); ``finish()`` then runs the random states and the local
    refinement and confirms the worst states exactly. ``quick()`` followed by ``finish()``
    evaluates exactly the states, in exactly the order, of the one-shot :func:`falsify` (same
    seed, same float margins), so it returns the same counterexample (the worst-found search).

    The first-confirmed search starts with ``coarse()``, a sub-grid of the dense grid and of the
    breakpoint states, and ``rest()`` runs whatever has not run (the rest of the dense grid, of
    the breakpoints, then ``finish()``), confirming after each stage; coarse + rest evaluate the
    same states as quick + finish (in another order, so the worst-found counterexample is not
    theirs). The engine calls ``rest()`` only at the first piece the provers do not prove, or
    when the coarse stage saw a negative float margin that did not confirm (issue 14: the
    sample budget is spent where the proofs fail).
    """

    def __init__(self, config, *, b_max: float, n_grid: int = 48, n_random: int = 200_000,
                 seed: int = 0, refine_rounds: int = 6, max_confirm: int = 20,
                 below: Fraction = Fraction(0), n_coarse: int | None = None) -> None:
        n_coarse = N_COARSE if n_coarse is None else n_coarse  # read here, so a test can lower it
        if n_grid < 2 or n_coarse < 2:
            raise ValueError(f"Search: n_grid = {n_grid}, n_coarse = {n_coarse}: must be >= 2 (both ends of each axis)")
        self.config, self.b_max, self.n_grid, self.n_random = config, b_max, n_grid, n_random
        self.n_coarse = n_coarse
        self.seed, self.refine_rounds, self.max_confirm, self.below = seed, refine_rounds, max_confirm, below
        dom = config.domain
        self.vlo, self.vhi = float(dom.v[0]), float(dom.v[1])
        self.v1lo, self.v1hi = float(dom.v1[0]), float(dom.v1[1])
        self.a1s = [float(dom.a1[0]), float(dom.a1[1])]
        self.cm = None if dom.closing_max is None else float(dom.closing_max)
        self.total = 0
        self.seconds = 0.0
        self.worst: list[tuple[float, float, float, float, float]] = []
        self.finished = False
        self._coarse_done = self._grid_done = self._breakpoints_done = False

    @property
    def min_margin(self) -> float:
        return min(self.worst)[0] if self.worst else float("nan")

    def stats(self, search: CounterexampleSearch = CounterexampleSearch.WORST_FOUND) -> FalsifierStats:
        return FalsifierStats(states=self.total, seconds=self.seconds, min_margin=self.min_margin, search=search)

    def _evaluate(self, b, v, v1) -> None:
        if self.cm is not None:
            ok = np.abs(v - v1) <= self.cm
            b, v, v1 = b[ok], v[ok], v1[ok]
        n = v.size
        self.total += n * len(self.a1s)
        if not n:
            return
        # the margin is affine in a1 (eq:app_CBF): rho, the law and sat are evaluated once for
        # both ends, and base - rho_v1 a1 + gamma b is formed with a scalar a1 -- the same float
        # operations as margin_numpy on an a1 array, so the same bits
        base, rv1, gb, h = _blocks(self.config, b, v, v1)
        # a state with h < 0 is not in C ∩ D (exact_margin rejects it): never a candidate, so it
        # takes no place among the least margins kept for confirmation (where rho < 0, the states
        # with b < -rho). Float rounding of h = 0 is left in (-_H_SLACK): confirm decides those.
        outside = h < -_H_SLACK
        if outside.any():
            keep = ~outside
            b, v, v1, base, rv1, gb = b[keep], v[keep], v1[keep], base[keep], rv1[keep], gb[keep]
            n = v.size
            if not n:
                return
        k = min(16, n)
        for a1 in self.a1s:
            m = base - rv1 * a1 + gb
            # boundary rules for the lead at the ends of its speed range: a1 = 0 there
            at_end = (v1 <= self.v1lo) if a1 < 0 else (v1 >= self.v1hi) if a1 > 0 else None
            if at_end is not None and at_end.any():
                m[at_end] = base[at_end] - rv1[at_end] * 0.0 + gb[at_end]
            idx = np.argpartition(m, k - 1)[:k]
            for i in idx.tolist():
                a1i = 0.0 if at_end is not None and at_end[i] else a1
                self.worst.append((float(m[i]), float(b[i]), float(v[i]), float(v1[i]), a1i))

    def quick(self) -> float:
        """Grid and breakpoint states; returns the least float margin seen."""
        self.grid()
        return self.breakpoints()

    def _grid_axes(self):
        """The dense grid's axes ``(b, v, v1)``: ``b = 0`` and a geometric ladder up to ``b_max``
        (the boundary of C, where margins are smallest, sampled densely), uniform speeds."""
        g = np.linspace(0.0, 1.0, self.n_grid)
        bb = np.concatenate([[0.0], np.geomspace(1e-3, 1.0, self.n_grid - 1)]) * self.b_max
        return bb, self.vlo + (self.vhi - self.vlo) * g, self.v1lo + (self.v1hi - self.v1lo) * g

    def _speed_step(self, n_points: int) -> float:
        """Spacing [m/s] of a speed axis of ``n_points`` (the wider of v and v1)."""
        return max(self.vhi - self.vlo, self.v1hi - self.v1lo) / (n_points - 1)

    def _coarse_index(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Indices into the dense grid's ``(b, v, v1)`` axes of the coarse sub-grid."""
        n_grid, k = self.n_grid, self.n_coarse
        speeds = _sub_axis(n_grid, k, self._speed_step(n_grid), self.cm)
        return _sub_axis(n_grid, k, 1.0, None), speeds, speeds

    def _coarse_breakpoint_index(self) -> tuple[np.ndarray, np.ndarray]:
        """Indices into the breakpoint stage's ``(v, v1)`` axes of its coarse part."""
        n_bp = 4 * self.n_grid
        speeds = _sub_axis(n_bp, self.n_coarse, self._speed_step(n_bp), self.cm)
        return speeds, speeds

    def coarse(self) -> float:
        """The coarse stage: a sub-grid of the dense grid (``n_coarse`` points per axis) and of
        the breakpoint states (``n_coarse`` speeds per axis); returns the least float margin seen.

        Its states are states of the dense stages: a later :meth:`grid` and :meth:`breakpoints`
        evaluate only the others, so coarse + grid + breakpoints evaluate the states of
        :meth:`quick` once (in another order).
        """
        if self._coarse_done or self._grid_done or self._breakpoints_done:
            raise RuntimeError("the coarse stage runs first, once")
        t0 = time.perf_counter()
        ib, iv, iw = self._coarse_index()
        bb, vv, ww = self._grid_axes()
        # the speed pairs outside the closing bound are dropped before the b axis multiplies
        # them (the same states, in the same order, as the meshgrid filtered by _evaluate)
        V2, W2 = self._closing_pairs(vv[iv], ww[iw])
        grid = [np.repeat(bb[ib], V2.size), np.tile(V2, ib.size), np.tile(W2, ib.size)]
        jv, jw = self._coarse_breakpoint_index()
        vb, wb = self._breakpoint_axes()
        bps = self._breakpoint_states(*self._closing_pairs(vb[jv], wb[jw]))
        # one evaluation of all coarse states: on a few thousand states the per-call cost of the
        # law and rho dominates (the least margins are kept over the whole stage)
        self._evaluate(*(np.concatenate([g, *(st[k] for st in bps)]) for k, g in enumerate(grid)))
        self._coarse_done = True
        self.seconds += time.perf_counter() - t0
        return self.min_margin

    def grid(self) -> float:
        """The dense grid (the first half of :meth:`quick`; after :meth:`coarse` only the states
        it did not evaluate); returns the least float margin seen."""
        if self._grid_done:
            raise RuntimeError("the dense grid runs once")
        t0 = time.perf_counter()
        B_, V_, W_ = np.meshgrid(*self._grid_axes(), indexing="ij")
        if self._coarse_done:
            rest = np.ones(B_.shape, dtype=bool)
            rest[np.ix_(*self._coarse_index())] = False
            self._evaluate(B_[rest], V_[rest], W_[rest])
        else:
            self._evaluate(B_.ravel(), V_.ravel(), W_.ravel())
        self._grid_done = True
        self.seconds += time.perf_counter() - t0
        return self.min_margin

    def _closing_pairs(self, vs, ws):
        """The pairs of ``vs x ws`` (``v`` outer) within the closing bound, as two flat arrays."""
        V2, W2 = (x.ravel() for x in np.meshgrid(vs, ws, indexing="ij"))
        if self.cm is None:
            return V2, W2
        ok = np.abs(V2 - W2) <= self.cm
        return V2[ok], W2[ok]

    def _breakpoint_axes(self):
        """The breakpoint stage's speed axes: ``4 n_grid`` uniform points each."""
        g = np.linspace(0, 1, 4 * self.n_grid)
        return self.vlo + (self.vhi - self.vlo) * g, self.v1lo + (self.v1hi - self.v1lo) * g

    def _breakpoint_states(self, Vg, Wg) -> list[tuple]:
        """States ``(b, v, v1)`` on the controller breakpoints h = h_st, h_go, h_CC (and just
        above and below the jump) over the speed pairs ``(Vg, Wg)``, one triple per breakpoint."""
        ccc = self.config.ccc
        h_breaks = [float(ccc.h_st), float(ccc.h_go)] + ([float(ccc.h_cc)] if ccc.variant.value == "tapered" else [])
        rho_g = self.config.rho(Vg, Wg)
        out = []
        for hb in h_breaks:
            for eps in (0.0, 1e-6, -1e-6):
                bh = hb + eps - rho_g
                sel = bh >= 0
                out.append((bh[sel], Vg[sel], Wg[sel]))
        return out

    def breakpoints(self) -> float:
        """States on the controller breakpoints (the second half of :meth:`quick`; after
        :meth:`coarse` only the speed pairs it did not evaluate)."""
        if self._breakpoints_done:
            raise RuntimeError("the breakpoint states run once")
        self._breakpoints_done = True
        t0 = time.perf_counter()
        Vg, Wg = np.meshgrid(*self._breakpoint_axes(), indexing="ij")
        if self._coarse_done:
            rest = np.ones(Vg.shape, dtype=bool)
            rest[np.ix_(*self._coarse_breakpoint_index())] = False
            Vg, Wg = Vg[rest], Wg[rest]
        # one evaluation per breakpoint (the least margins kept per breakpoint, as the one-shot
        # falsifier does)
        for st in self._breakpoint_states(Vg.ravel(), Wg.ravel()):
            self._evaluate(*st)
        self.seconds += time.perf_counter() - t0
        return self.min_margin

    def rest(self, *, below: Fraction | None = None, deadline: float | None = None) -> Counterexample | None:
        """Every stage not run yet, confirming between them: the dense grid, then the breakpoint
        states (after each, the worst states are confirmed exactly with margin ``< below`` and
        a confirmed one is returned at once), then :meth:`finish`."""
        for stage, done in ((self.grid, self._grid_done), (self.breakpoints, self._breakpoints_done)):
            if not done and stage() < 0:
                cx = self.confirm_worst(below=below)
                if cx is not None:
                    return cx
        return self.finish(deadline=deadline)

    def finish(self, *, deadline: float | None = None) -> Counterexample | None:
        """Random states, local refinement, exact confirmation of the worst states."""
        if self.finished:
            raise RuntimeError("falsifier search already finished")
        self.finished = True
        t0 = time.perf_counter()
        rng = np.random.default_rng(self.seed)
        b_max, vlo, vhi, v1lo, v1hi = self.b_max, self.vlo, self.vhi, self.v1lo, self.v1hi
        # random states
        n = self.n_random
        self._evaluate(rng.uniform(0, 1, n) ** 2 * b_max, rng.uniform(vlo, vhi, n), rng.uniform(v1lo, v1hi, n))
        # local refinement around the worst states
        for r in range(self.refine_rounds):
            if deadline is not None and time.perf_counter() > deadline:
                break
            self.worst.sort()
            seeds = self.worst[:32]
            self.worst = self.worst[:64]
            if not seeds:  # nothing sampled (no admissible state): nothing to refine
                break
            scale = 0.1 / (3 ** r)
            k = 4000
            S = np.array([s[1:4] for s in seeds])  # (seeds, 3): b, v, v1
            bq = np.clip(np.repeat(S[:, 0], k) + rng.normal(0, scale * b_max + 1e-9, k * len(S)), 0, b_max)
            bq[rng.uniform(0, 1, bq.size) < 0.25] = 0.0  # the boundary of C, where margins are smallest
            vq = np.clip(np.repeat(S[:, 1], k) + rng.normal(0, scale * (vhi - vlo), k * len(S)), vlo, vhi)
            wq = np.clip(np.repeat(S[:, 2], k) + rng.normal(0, scale * (v1hi - v1lo), k * len(S)), v1lo, v1hi)
            self._evaluate(bq, vq, wq)
        self.worst.sort()
        self.seconds += time.perf_counter() - t0
        return self.confirm_worst()

    def confirm_worst(self, *, below: Fraction | None = None) -> Counterexample | None:
        """Exactly confirm the worst states seen so far (at most ``max_confirm`` of them).

        ``below`` (default: the search's own) is the exact margin a counterexample must be
        under; the engine's first-confirmed path asks for ``-eps`` under a tolerance ``eps``.
        """
        below = self.below if below is None else below
        tried = 0
        for m0, b0, v0, w0, a0 in sorted(self.worst):
            if m0 >= float(below) or tried >= self.max_confirm:
                break
            tried += 1
            cx = confirm(self.config, b0, v0, w0, a0, below=below)
            if cx is not None:
                return cx
        return None


def falsify(config, *, b_max: float, n_grid: int = 48, n_random: int = 200_000,
            seed: int = 0, refine_rounds: int = 6, deadline: float | None = None,
            max_confirm: int = 20, below: Fraction = Fraction(0)
            ) -> tuple[Counterexample | None, FalsifierStats]:
    """Search for a state with margin ``< below`` (default 0); return an exactly confirmed one, or None."""
    s = Search(config, b_max=b_max, n_grid=n_grid, n_random=n_random, seed=seed,
               refine_rounds=refine_rounds, max_confirm=max_confirm, below=below)
    s.quick()
    cx = s.finish(deadline=deadline)
    return cx, s.stats()
