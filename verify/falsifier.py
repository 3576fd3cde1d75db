"""Sampling falsifier of the CBF condition, with exact confirmation of every counterexample.

The margin ``m = (v1 - v) - rho_v u_eff - rho_v1 a1 + gamma b`` (eq:app_CBF,
docs/verification.md#the-margin) is evaluated in vectorised numpy over ``C ∩ D`` with ``h = rho + b``: a dense
grid, uniform random states, states on the breakpoints ``h in {h_st, h_go, h_CC}`` (both
sides of the jump), both ends of ``a1``, then local refinement around the worst states. A
float result is only a candidate: :func:`exact_margin` re-evaluates it in rational
arithmetic and only a negative exact margin is reported.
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
    exact margin is negative -- among the least float margins of the dense grid, else of the
    grid and breakpoint states, else a prover's candidate -- so a falsified answer costs one
    stage. ``WORST_FOUND``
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
    """``((v1 - v) - rho_v u_eff, rho_v1, gamma b)``: the a1-free parts of :func:`margin_numpy`."""
    rho, rho_v, rho_v1 = config.rho.rho_and_partials(v, v1)
    h = rho + b
    u = ccc_command(config.ccc, h, v, v1)
    ueff = effective_input(u, v, config.limits)
    return (v1 - v) - rho_v * ueff, rho_v1, float(config.gamma) * b


def margins_at_ends(config, b, v, v1, a1s: list) -> list:
    """:func:`margin_numpy` for each array in ``a1s`` (same shape as ``v``), bit for bit.

    The margin is affine in ``a1`` (eq:app_CBF): ``rho``, the law and ``sat`` are evaluated once
    per state and ``base - rho_v1 a1 + gamma b`` is formed with the same float operations, in
    the same order, as :func:`margin_numpy`. Cache-sized blocks, on two threads for large inputs.
    """
    n = v.size
    outs = [np.empty(n) for _ in a1s]

    def job(i: int) -> None:
        s = slice(i, i + _CHUNK)
        base, rv1, gb = _margin_base(config, b[s], v[s], v1[s])
        for out, a1 in zip(outs, a1s):
            out[s] = base - rv1 * a1[s] + gb

    starts = range(0, n, _CHUNK)
    if n <= 2 * _CHUNK:
        for i in starts:
            job(i)
    else:
        list(_pool().map(job, starts))
    return outs


_POOL: list = []


def _pool():
    """One small thread pool for the process (numpy releases the GIL; starting threads per call
    cost more than the work on small batches)."""
    if not _POOL:
        from concurrent.futures import ThreadPoolExecutor

        _POOL.append(ThreadPoolExecutor(2))
    return _POOL[0]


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


class Search:
    """The falsifier's sample sequence in two stages, so the engine can stop after the first.

    ``quick()`` evaluates the dense grid and the controller breakpoints (no random numbers;
    ``grid()`` then ``breakpoints()``, so the engine can confirm a grid state before the rest);
    ``finish()`` then runs the random states and the local refinement and confirms the worst
    states exactly. ``quick()`` followed by ``finish()`` evaluates exactly the states, in
    exactly the order, of the one-shot :func:`falsify` (same seed, same float margins), so it
    returns the same counterexample. The engine calls ``finish()`` only when the provers did not
    prove every piece or the quick stage already saw a negative float margin (issue 14: the
    sample budget is spent where the proofs fail).
    """

    def __init__(self, config, *, b_max: float, n_grid: int = 48, n_random: int = 200_000,
                 seed: int = 0, refine_rounds: int = 6, max_confirm: int = 20,
                 below: Fraction = Fraction(0)) -> None:
        self.config, self.b_max, self.n_grid, self.n_random = config, b_max, n_grid, n_random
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

    @property
    def min_margin(self) -> float:
        return min(self.worst)[0] if self.worst else float("nan")

    def stats(self, search: CounterexampleSearch = CounterexampleSearch.WORST_FOUND) -> FalsifierStats:
        return FalsifierStats(states=self.total, seconds=self.seconds, min_margin=self.min_margin, search=search)

    def _evaluate(self, b, v, v1) -> None:
        ok = np.ones_like(v, dtype=bool)
        if self.cm is not None:
            ok &= np.abs(v - v1) <= self.cm
        b, v, v1 = b[ok], v[ok], v1[ok]
        ends = []
        for a1 in self.a1s:
            a1v = np.full_like(v, a1)
            # boundary rules for the lead at the ends of its speed range
            if a1 < 0:
                a1v = np.where(v1 <= self.v1lo, 0.0, a1v)
            if a1 > 0:
                a1v = np.where(v1 >= self.v1hi, 0.0, a1v)
            ends.append(a1v)
        # the margin is affine in a1: the law, rho and sat are evaluated once for both ends
        for a1v, m in zip(ends, margins_at_ends(self.config, b, v, v1, ends)):
            self.total += m.size
            if m.size:
                k = min(16, m.size)
                idx = np.argpartition(m, k - 1)[:k]
                for i in idx:
                    self.worst.append((float(m[i]), float(b[i]), float(v[i]), float(v1[i]), float(a1v[i])))

    def quick(self) -> float:
        """Grid and breakpoint states; returns the least float margin seen."""
        self.grid()
        return self.breakpoints()

    def grid(self) -> float:
        """The dense grid (the first half of :meth:`quick`); returns the least float margin seen."""
        t0 = time.perf_counter()
        n_grid, b_max = self.n_grid, self.b_max
        vlo, vhi, v1lo, v1hi = self.vlo, self.vhi, self.v1lo, self.v1hi
        # dense grid (b = 0 plane densely: the boundary of C)
        g = np.linspace(0.0, 1.0, n_grid)
        bb = np.concatenate([[0.0], np.geomspace(1e-3, 1.0, n_grid - 1)]) * b_max
        B_, V_, W_ = np.meshgrid(bb, vlo + (vhi - vlo) * g, v1lo + (v1hi - v1lo) * g, indexing="ij")
        self._evaluate(B_.ravel(), V_.ravel(), W_.ravel())
        self.seconds += time.perf_counter() - t0
        return self.min_margin

    def breakpoints(self) -> float:
        """States on the controller breakpoints (the second half of :meth:`quick`)."""
        t0 = time.perf_counter()
        n_grid = self.n_grid
        vlo, vhi, v1lo, v1hi = self.vlo, self.vhi, self.v1lo, self.v1hi
        ccc = self.config.ccc
        h_breaks = [float(ccc.h_st), float(ccc.h_go)] + ([float(ccc.h_cc)] if ccc.variant.value == "tapered" else [])
        # states on the controller breakpoints h = h_st, h_go, h_CC (and just above the jump)
        Vg, Wg = np.meshgrid(vlo + (vhi - vlo) * np.linspace(0, 1, 4 * n_grid),
                             v1lo + (v1hi - v1lo) * np.linspace(0, 1, 4 * n_grid), indexing="ij")
        Vg, Wg = Vg.ravel(), Wg.ravel()
        rho_g = self.config.rho(Vg, Wg)
        for hb in h_breaks:
            for eps in (0.0, 1e-6, -1e-6):
                bh = hb + eps - rho_g
                sel = bh >= 0
                self._evaluate(bh[sel], Vg[sel], Wg[sel])
        self.seconds += time.perf_counter() - t0
        return self.min_margin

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
