"""The certification engine: configuration -> pieces -> proofs or counterexample -> verdict.

Verdict rules (docs/verdicts.md): ``certified`` only when every piece is proven by a
certificate that passed the exact re-check; ``certified-with-tolerance`` when some piece
needed ``m >= -eps``; ``falsified`` only with a counterexample whose margin is negative
in exact rational arithmetic; otherwise ``inconclusive``.
"""

from __future__ import annotations

import enum
import time
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Callable

from controllers.exact import fraction_str

from .claims import check_words, combine_no_brake_limit
from .falsifier import Counterexample, CounterexampleSearch, FalsifierStats, Search, confirm
from .pieces import Piece, PieceSet, build_pieces
from .polynomial import poly_eval
from .preliminary import (INTERVAL_CERTIFICATE, interval_proof, nonpolynomial_witness, preliminary_pieces,
                          preliminary_specs, witness_is_conclusive)
from .prover import PieceProof, PieceStatus, prove_piece

__all__ = ["Verdict", "CheckResult", "PieceOutcome", "CertificationResult", "certify",
           "preliminary_pieces"]


class Verdict(enum.Enum):
    CERTIFIED = "certified"
    CERTIFIED_WITH_TOLERANCE = "certified-with-tolerance"
    FALSIFIED = "falsified"
    INCONCLUSIVE = "inconclusive"

    @property
    def exit_code(self) -> int:
        return {"certified": 0, "certified-with-tolerance": 0, "falsified": 1, "inconclusive": 3}[self.value]


@dataclass
class CheckResult:
    """A preliminary check: ``holds`` True/False/None (undecided), with evidence."""

    name: str
    holds: bool | None
    words: str
    pieces: list[tuple[Piece, PieceProof]] = field(default_factory=list)
    witness: dict | None = None
    failing_region: str | None = None
    reason: str = ""  #: why undecided (informational)


@dataclass
class PieceOutcome:
    piece: Piece
    proof: PieceProof
    tolerance: Fraction | None = None  # eps used for this piece (None = exact)


@dataclass
class CertificationResult:
    config: object
    verdict: Verdict
    tolerance: Fraction | None
    piece_set: PieceSet
    outcomes: list[PieceOutcome]
    counterexample: Counterexample | None
    assumption1: object | None
    cbf_valid: CheckResult
    collision_free: CheckResult
    falsifier: FalsifierStats | None
    timings: dict[str, float]
    seconds: float
    notes: list[str] = field(default_factory=list)


def _run_check(name: str, pieces: list[Piece], deadline: float, config, grid_fn) -> CheckResult:
    res = CheckResult(name=name, holds=True, words="")
    undecided_reason = ""
    for pc in pieces:
        pr = prove_piece(pc, deadline=deadline, max_boxes=60_000, try_sos=False)
        res.pieces.append((pc, pr))
        if pr.status is PieceStatus.PROVEN:
            continue
        # exact witness: a candidate point where the polynomial is negative on the region
        witness = None
        spec = next((sp for sp in preliminary_specs(config) if sp.id == pc.id), None)
        for pt0 in pr.candidates:
            # a full-braking witness at v = 0 is moved to v > 0 (a stopped truck cannot brake)
            shifts = [pt0] if "v" not in pc.variables or pt0[pc.variables.index("v")] > 0 else [
                tuple(Fraction(1, 10 ** k) if n == "v" else x for n, x in zip(pc.variables, pt0)) for k in (3, 6, 9)]
            for pt in shifts:
                if poly_eval(pc.p, pt) < 0 and all(poly_eval(g, pt) >= 0 for g in pc.constraints) and all(
                        lo <= x <= hi for x, (lo, hi) in zip(pt, pc.box)) and spec is not None and \
                        witness_is_conclusive(config, spec, dict(zip(pc.variables, pt))):
                    witness = {n: fraction_str(x) for n, x in zip(pc.variables, pt)}
                    witness["value"] = fraction_str(poly_eval(pc.p, pt))
                    break
            if witness is not None:
                break
        if witness is not None:
            witness["piece"] = pc.id
            res.holds = False
            res.witness = witness
            res.failing_region = grid_fn(pc)
            break
        res.holds = None
        undecided_reason = undecided_reason or pr.reason
    if res.holds is not False and any(not pc.polynomial for pc, _ in res.pieces):
        w = nonpolynomial_witness(config, name)
        if w is not None:
            res.holds, res.witness = False, w
            res.failing_region = "near the witness point (non-polynomial rho: no region estimate)"
        else:
            # no polynomial to prove: exact interval branch-and-bound, re-run by the checker
            for k, (pc, pr) in enumerate(res.pieces):
                if not pc.polynomial and interval_proof(config, pc.id):
                    res.pieces[k] = (pc, PieceProof(PieceStatus.PROVEN, method="interval",
                                                    certificate=dict(INTERVAL_CERTIFICATE)))
            if all(pr.status is PieceStatus.PROVEN for _, pr in res.pieces):
                res.holds, undecided_reason = True, ""
            else:
                res.holds = None
                undecided_reason = undecided_reason or "a rho branch is not polynomial (sqrt) and exact interval " \
                    "bounds did not decide it"
    res.words = check_words(name, res.holds, config)
    res.reason = undecided_reason if res.holds is None else ""
    return res


def _failing_region_words(piece: Piece) -> str:
    """Bounding box, in words, of a dense float grid where the piece's polynomial is negative."""
    import numpy as np

    axes = [np.linspace(float(lo), float(hi), 161) for lo, hi in piece.box]
    grids = np.meshgrid(*axes, indexing="ij")
    pts = [g.ravel() for g in grids]

    def ev(poly):
        out = np.zeros_like(pts[0])
        for e, c in poly.items():
            term = np.full_like(pts[0], float(c))
            for x, k in zip(pts, e):
                if k:
                    term = term * x ** k
            out += term
        return out

    bad = ev(piece.p) < 0
    for g in piece.constraints:
        bad &= ev(g) >= 0
    if not bad.any():
        return "a small region near the witness point"
    parts = []
    for name, x in zip(piece.variables, pts):
        parts.append(f"{name} in [{x[bad].min():.3g}, {x[bad].max():.3g}]")
    frac = bad.mean()
    return ", ".join(parts) + f" (about {100 * frac:.1f}% of the sampled (" + ", ".join(piece.variables) + ") box)"


def certify(config, *, tolerance: Fraction | None = None, time_budget: float = 120.0,
            progress: Callable[[str, int, int], None] | None = None, seed: int = 0,
            falsify_first: bool = True, worst_counterexample: bool = False) -> CertificationResult:
    """Decide the CBF condition for ``config``'s CCC under its input limits.

    Parameters
    ----------
    config : verify.config.Config
    tolerance : Fraction, optional
        ``eps`` [m/s] allowing ``certified-with-tolerance``: when the exact claim is not proven,
        ``m >= -eps`` is proven on the inflated set ``b >= -eps/gamma`` (pieces rebuilt with
        ``b_lo = -eps/gamma``), which is then the set shown invariant relative to D.
    time_budget : float
        Wall-clock budget [s] for the provers; pieces left undecided make the verdict
        ``inconclusive``.
    worst_counterexample : bool
        ``False`` (default, :attr:`CounterexampleSearch.FIRST_CONFIRMED`): stop at the first
        exactly confirmed counterexample -- the least float margin of the coarse stage, else of the
        dense stages (run from the first piece the provers do not prove), else a prover's
        candidate.
        ``True`` (:attr:`CounterexampleSearch.WORST_FOUND`):
        run the random and refinement stages too and report the worst exactly confirmed state.
        Both verdicts rest on an exact margin ``< 0``; only which counterexample differs.
    """
    t_start = time.perf_counter()
    deadline = t_start + time_budget
    timings: dict[str, float] = {}
    notes: list[str] = []

    def tick(phase, t0):
        _tick(timings, phase, t0)

    t0 = time.perf_counter()
    from .assumption1 import check_assumption1

    a1res = check_assumption1(config.rho, config.domain)
    tick("assumption1", t0)

    t0 = time.perf_counter()
    pset = build_pieces(config)
    notes.extend(pset.notes)
    tick("pieces", t0)

    t0 = time.perf_counter()
    valid_pcs, coll_pcs = preliminary_pieces(config)
    if config.limits.u_low is None:
        # no braking limit: valid where rho_v > 0 (Assumption 1); at v = 0 the stopped truck
        # cannot brake, so its pieces (u_eff = 0) must hold too
        cbf_valid = _run_check("cbf_valid_under_limits", valid_pcs, deadline, config, _failing_region_words)
        cbf_valid.holds = combine_no_brake_limit(a1res.verdict.value, cbf_valid.holds)
        cbf_valid.words = check_words("cbf_valid_under_limits", cbf_valid.holds, config)
    else:
        cbf_valid = _run_check("cbf_valid_under_limits", valid_pcs, deadline, config, _failing_region_words)
    collision = _run_check("collision_free_set", coll_pcs, deadline, config, _failing_region_words)
    tick("preliminary", t0)

    counterexample: Counterexample | None = None
    fstats = None
    outcomes: list[PieceOutcome] = []
    if falsify_first:
        t0 = time.perf_counter()
        if progress:
            progress("falsifier", 0, 1)
        search = Search(config, b_max=float(pset.b_max), seed=seed)
        below = Fraction(0) if tolerance is None else -tolerance
        if worst_counterexample:
            # worst-found: the full search is the state sequence of the one-shot falsifier and its
            # counterexample wins over anything the provers found, so verdicts and counterexamples
            # are those of the one-shot falsifier
            quick_min = search.quick()
            tick("falsifier", t0)
            counterexample, outcomes = _search_then_prove(config, pset, search, quick_min, deadline, progress,
                                                          tolerance, timings)
        else:
            counterexample, outcomes = _first_confirmed(config, pset, search, below, deadline, progress,
                                                        tolerance, timings, t0)
        fstats = search.stats(CounterexampleSearch.WORST_FOUND if worst_counterexample
                              else CounterexampleSearch.FIRST_CONFIRMED)
    if counterexample is None and not outcomes:
        t0 = time.perf_counter()
        outcomes, counterexample = _prove_all(config, pset, deadline, progress, tolerance=None)
        tick("provers", t0)
    exact_proven = (counterexample is None and len(outcomes) == len(pset.pieces)
                    and all(o.proof.status is PieceStatus.PROVEN for o in outcomes))
    verdict = Verdict.CERTIFIED if exact_proven else (
        Verdict.FALSIFIED if counterexample is not None else Verdict.INCONCLUSIVE)
    used_tolerance: Fraction | None = None
    if tolerance is not None and not exact_proven and not (
            counterexample is not None and counterexample.margin < -tolerance):
        # the weaker claim m >= -eps, proven where it makes a set invariant: b >= -eps/gamma
        t0 = time.perf_counter()
        tset = build_pieces(config, b_lo=-tolerance / config.gamma)
        touts, tcx = _prove_all(config, tset, deadline, progress, tolerance=tolerance)
        tick("provers (tolerance)", t0)
        if tcx is None and len(touts) == len(tset.pieces) and all(
                o.proof.status is PieceStatus.PROVEN for o in touts):
            if counterexample is not None:
                notes.append(f"the exact condition m >= 0 fails (exact margin {fraction_str(counterexample.margin)} "
                             f"at h = {fraction_str(counterexample.h)}, v = {fraction_str(counterexample.v)}, "
                             f"v1 = {fraction_str(counterexample.v1)}); the claim under tolerance is "
                             f"m >= -{fraction_str(tolerance)} on b >= -{fraction_str(tolerance / config.gamma)}")
            verdict, pset, outcomes, counterexample = Verdict.CERTIFIED_WITH_TOLERANCE, tset, touts, None
            used_tolerance = tolerance
        elif tcx is not None:
            # an exact state of the inflated set with m < -eps: the tolerance claim is refuted
            notes.append(f"{_TOLERANCE_NOTE} {fraction_str(tolerance)}: refuted, {_margin_words(tcx)} "
                         f"< -{fraction_str(tolerance)} at h = {fraction_str(tcx.h)}, v = {fraction_str(tcx.v)}, "
                         f"v1 = {fraction_str(tcx.v1)}, inside the inflated set b >= "
                         f"-{fraction_str(tolerance / config.gamma)}")
            if counterexample is None:
                counterexample, verdict = tcx, Verdict.FALSIFIED
        else:
            notes.append(f"{_TOLERANCE_NOTE} {fraction_str(tolerance)}: undecided, m >= -{fraction_str(tolerance)} on "
                         f"b >= -{fraction_str(tolerance / config.gamma)} is neither proven nor refuted exactly "
                         "(a piece of the inflated set is not proven and no state below the tolerance was confirmed)")
    elif tolerance is not None and counterexample is not None and counterexample.margin < -tolerance:
        # the counterexample (b >= 0) lies in the inflated set too and is below -eps there
        notes.append(f"{_TOLERANCE_NOTE} {fraction_str(tolerance)}: refuted, the counterexample's "
                     f"{_margin_words(counterexample)} < -{fraction_str(tolerance)}")
    if verdict is Verdict.INCONCLUSIVE and not pset.pieces:
        notes.append("no pieces were generated")
    if verdict is Verdict.FALSIFIED and not config.implementation.is_ideal:
        notes.append("the counterexample violates the ideal condition (every error 0); (R) at e = 0 implies the "
                     "ideal condition, so (R) fails there too (docs/implementation.md)")
    if verdict is Verdict.INCONCLUSIVE and not config.implementation.is_ideal:
        from .robust import robust_violation_note  # an exact violation of (R), in words

        note = robust_violation_note(config, outcomes, below=Fraction(0) if tolerance is None else -tolerance)
        if note:
            notes.append(note)
    return CertificationResult(
        config=config, verdict=verdict, tolerance=used_tolerance,
        piece_set=pset, outcomes=outcomes, counterexample=counterexample, assumption1=a1res,
        cbf_valid=cbf_valid, collision_free=collision, falsifier=fstats, timings=timings,
        seconds=time.perf_counter() - t_start, notes=notes)


def _tick(timings: dict[str, float], phase: str, t0: float) -> None:
    timings[phase] = timings.get(phase, 0.0) + time.perf_counter() - t0


def _first_confirmed(config, pset: PieceSet, search: Search, below: Fraction, deadline: float, progress,
                     tolerance: Fraction | None, timings: dict[str, float], t0: float
                     ) -> tuple[Counterexample | None, list[PieceOutcome]]:
    """The default schedule (first-confirmed, issue 14's adaptive sample budget).

    The coarse stage (:meth:`Search.coarse`: a sub-grid of the dense grid and of the breakpoint
    states, about a millisecond) answers almost every falsified instance: its negative float
    margins are confirmed exactly and the first confirmed one (margin ``< below``) is the
    answer. When it shows no negative float margin the provers run at once, so a certified
    instance pays the coarse stage only, not the dense grid and the breakpoint states. The
    dense stages (rest of the grid and breakpoints, random states, refinement; each confirmed)
    run at the first piece that is not proven, and a counterexample they confirm ends the
    proofs; or after the proofs when a prover's counterexample is not below the tolerance.

    The trade-off: a falsified instance that only the dense stages reveal pays the provers up
    to the first piece they do not prove (usually the prover itself turns the negative region
    into an exactly confirmed candidate). Measured on the benchmark set and random
    configurations, the coarse stage answers as many falsified instances as the whole grid
    and breakpoint stage (docs/proof-methods.md#sampling-falsifier). When the coarse stage has
    negative float margins of which none confirms (margins within rounding of 0, or under a
    tolerance none below ``-eps``), or no admissible state, the dense stages run before the
    provers, as in the one-shot search.
    """
    counterexample: Counterexample | None = None
    outcomes: list[PieceOutcome] = []
    coarse_min = search.coarse()
    if coarse_min < 0:
        counterexample = search.confirm_worst(below=below)
    _tick(timings, "falsifier", t0)
    if counterexample is not None or not coarse_min >= 0:
        if counterexample is None:
            t0 = time.perf_counter()
            counterexample = search.rest(below=below, deadline=min(deadline, time.perf_counter() + 10))
            _tick(timings, "falsifier", t0)
        return counterexample, outcomes
    dense: list[Counterexample | None] = []  # the dense stages' answer, once they ran
    dense_seconds = [0.0]

    def run_dense() -> bool:
        t1 = time.perf_counter()
        dense.append(search.rest(below=below, deadline=min(deadline, time.perf_counter() + 10)))
        dense_seconds[0] = time.perf_counter() - t1
        _tick(timings, "falsifier", t1)
        return dense[0] is not None

    t0 = time.perf_counter()
    # the dense stages run as soon as a piece is not proven (certified is then out of reach): a
    # counterexample they confirm ends the proofs of the remaining pieces
    outcomes, prover_cx = _prove_all(config, pset, deadline, progress, tolerance=None, on_unproven=run_dense)
    timings["provers"] = timings.get("provers", 0.0) + time.perf_counter() - t0 - dense_seconds[0]
    if dense and dense[0] is not None:
        return dense[0], []  # as when the falsifier runs first: the counterexample decides
    if prover_cx is not None and (tolerance is None or prover_cx.margin < -tolerance):
        return prover_cx, outcomes
    if pset.pieces and _all_proven(outcomes, pset) and prover_cx is None:
        return None, outcomes
    if not dense and run_dense():
        return dense[0], []
    return prover_cx, outcomes


def _search_then_prove(config, pset: PieceSet, search: Search, quick_min: float, deadline: float, progress,
                       tolerance: Fraction | None, timings: dict[str, float]
                       ) -> tuple[Counterexample | None, list[PieceOutcome]]:
    """The worst-found schedule after the grid and breakpoint states: a negative float margin
    (or nothing sampled) runs the random and refinement stages at once; otherwise the provers go
    next and those stages run only if some piece is not proven. Its counterexample is the one of
    the one-shot falsifier (:func:`verify.falsifier.falsify`, same states, same seed)."""
    outcomes: list[PieceOutcome] = []
    if not quick_min >= 0:
        t0 = time.perf_counter()
        counterexample = search.finish(deadline=min(deadline, time.perf_counter() + 10))
        _tick(timings, "falsifier", t0)
        return counterexample, outcomes
    t0 = time.perf_counter()
    outcomes, prover_cx = _prove_all(config, pset, deadline, progress, tolerance=None)
    _tick(timings, "provers", t0)
    if not pset.pieces or not _all_proven(outcomes, pset) or prover_cx is not None:
        t0 = time.perf_counter()
        counterexample = search.finish(deadline=min(deadline, time.perf_counter() + 10))
        _tick(timings, "falsifier", t0)
        if counterexample is not None:
            return counterexample, []  # as when the falsifier runs first: the counterexample decides
        return prover_cx, outcomes
    return None, outcomes


#: how the note on a tolerance claim that was asked for and not established starts
_TOLERANCE_NOTE = "the claim under tolerance"


def _margin_words(cx: Counterexample) -> str:
    """``exact margin m``, or ``margin <= m`` where rho is irrational there (a rigorous upper bound)."""
    return (f"exact margin {fraction_str(cx.margin)}" if cx.exact
            else f"margin <= {fraction_str(cx.margin)} (rigorous bound)")


def _all_proven(outcomes: list[PieceOutcome], pset: PieceSet) -> bool:
    return len(outcomes) == len(pset.pieces) and all(o.proof.status is PieceStatus.PROVEN for o in outcomes)


def _prove_all(config, pset: PieceSet, deadline: float, progress, *, tolerance: Fraction | None,
               on_unproven: Callable[[], bool] | None = None) -> tuple[list[PieceOutcome], Counterexample | None]:
    """Prove every piece (``m >= -tolerance``); stop at the first exactly confirmed counterexample.

    A counterexample found under a tolerance is one of the exact claim too (its ``b >= 0`` and its
    margin is ``< -eps < 0``); candidates with ``b < 0`` are not states of C and are not reported.
    ``on_unproven`` is called once, at the first piece that is neither proven nor refuted by a
    confirmed candidate (the claim can then no longer be certified); if it returns True the
    remaining pieces are not tried.
    """
    outcomes: list[PieceOutcome] = []
    below = Fraction(0) if tolerance is None else -tolerance
    n = len(pset.pieces)
    for i, pc in enumerate(pset.pieces):
        if progress:
            progress("provers", i, n)
        target = pc if tolerance is None else pc.with_tolerance(tolerance)
        pr = prove_piece(target, deadline=deadline)
        out = PieceOutcome(pc, pr, tolerance=tolerance if pr.status is PieceStatus.PROVEN else None)
        outcomes.append(out)
        if pr.status is PieceStatus.COUNTEREXAMPLE:
            cx = _confirm_candidates(config, pc, pr.candidates, below=below)
            if cx is not None:
                return outcomes, cx
        if pr.status is not PieceStatus.PROVEN and on_unproven is not None:
            stop, on_unproven = on_unproven(), None
            if stop:
                return outcomes, None
    if progress:
        progress("provers", n, n)
    return outcomes, None


def _confirm_candidates(config, piece: Piece, candidates, *, below: Fraction = Fraction(0)) -> Counterexample | None:
    for pt in candidates:
        vals = dict(zip(piece.variables, pt))
        b = float(vals["b"])
        v = float(vals.get("v", 0))
        v1 = float(vals["v1"])
        a1 = piece.a1 if piece.a1 is not None else Fraction(0)
        for db in (0.0, 1e-9, 1e-6, 1e-4, 1e-2):
            cx = confirm(config, b + db, v, v1, float(a1), below=below)
            if cx is not None:
                return cx
        cx = _confirm_off_the_face(config, vals, a1, below=below)
        if cx is not None:
            return cx
    return None


def _confirm_off_the_face(config, vals: dict, a1: Fraction, *, below: Fraction) -> Counterexample | None:
    """A candidate on a face ``v1 = v1_lo`` with ``a1 < 0`` (or ``v1 = v1_hi`` with ``a1 > 0``)
    is not a state of D: the lead cannot slow below (speed up beyond) its range there
    (docs/verification.md#the-domain-d). The piece's ``a1`` end still holds next to the face, and
    the margin is continuous in ``v1`` there, so the states just inside are tried, exactly (in
    rationals, no float rounding that would put them back on the face): the least negative
    margins next to a face may be of the order of the offset (about -5e-9 m/s at 1e-9 m/s on
    the near-threshold IDM instance of the benchmark)."""
    from .margin import exact_margin, rho_upper

    dom = config.domain
    v1 = vals["v1"]
    if v1 == dom.v1[0] and a1 < 0:
        sign = 1
    elif v1 == dom.v1[1] and a1 > 0:
        sign = -1
    else:
        return None
    b, v = vals["b"], vals.get("v", Fraction(0))
    for k in (12, 9, 6, 3):
        v1n = v1 + sign * Fraction(1, 10 ** k)
        rho = rho_upper(config, v, v1n)
        if rho is None:
            continue
        cx = exact_margin(config, rho + b, v, v1n, a1)
        if cx is not None and cx.margin < below:
            return cx
    return None
