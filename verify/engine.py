"""The certification engine: configuration -> pieces -> proofs or counterexample -> verdict.

Verdict rules (MATH.md section 4): ``certified`` only when every piece is proven by a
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

import sympy

from controllers.exact import fraction_str
from controllers.symbols import v as V, v1 as V1

from .falsifier import Counterexample, FalsifierStats, confirm, falsify
from .pieces import Piece, PieceSet, build_pieces, domain_box_constraints, rat, _make_piece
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


def _poly_piece(pid, words, variables, box, p, region) -> Piece | None:
    syms = tuple(sympy.Symbol(n, real=True) for n in variables)
    # reuse the shared symbols so sympy expressions match
    from controllers import symbols as S

    syms = tuple(getattr(S, n) for n in variables)
    return _make_piece(pid, words, syms, box, p, sympy.Integer(1), region, None, True)


def preliminary_pieces(config) -> tuple[list[Piece], list[Piece]]:
    """Pieces of the two preliminary checks.

    (a) ``rho`` is a valid CBF under the input limits: ``u = -u_low`` satisfies the condition
    on ``C ∩ D``. The margin grows with ``b``, so ``b = 0`` suffices: polynomials in ``(v, v1)``,
    and on the face ``v = 0`` (no reversing, ``u_eff = 0``) in ``v1``.
    (b) ``C ∩ D`` excludes collision: ``rho >= 0`` on ``D``.
    """
    dom, lim = config.domain, config.limits
    (vlo, vhi), (v1lo, v1hi) = dom.v, dom.v1
    closing = domain_box_constraints(config)
    valid, coll = [], []
    for ri, br in enumerate(config.rho.branches()):
        if not br.is_polynomial:
            continue
        rho = br.expr
        rv, rv1 = sympy.diff(rho, V), sympy.diff(rho, V1)
        region = [(g, f"rho branch: {br.meaning}") for g in br.region] + closing
        ends = [None] if sympy.simplify(rv1) == 0 else [dom.a1[0], dom.a1[1]]
        for a1 in ends:
            a1v = 0 if a1 is None else rat(a1)
            tag = "a1" if a1 is None else ("a1min" if a1 == dom.a1[0] else "a1max")
            if lim.u_low is not None:
                p = (V1 - V) + rv * rat(lim.u_low) - rv1 * a1v
                pc = _poly_piece(f"valid/r{ri}/{tag}", f"full braking u = -u_low on the boundary b = 0 ({br.meaning})",
                                 ("v", "v1"), [[vlo, vhi], [v1lo, v1hi]], p, region)
                if pc is not None:
                    valid.append(pc)
            if vlo == 0:
                p0 = (V1 - rv1 * a1v).subs(V, 0)
                reg0 = [(sympy.expand(g.subs(V, 0)), w) for g, w in region]
                from controllers import symbols as S

                pc = _make_piece(f"valid/r{ri}/stopped/{tag}", "stopped truck holds still (u_eff = 0) at b = 0",
                                 (S.v1,), [[v1lo, v1hi]], sympy.expand(p0), sympy.Integer(1), reg0, None, True)
                if pc is not None:
                    valid.append(pc)
        pc = _poly_piece(f"collision/r{ri}", f"rho >= 0 ({br.meaning})", ("v", "v1"),
                         [[vlo, vhi], [v1lo, v1hi]], rho, region)
        if pc is not None:
            coll.append(pc)
    return valid, coll


def _run_check(name: str, pieces: list[Piece], deadline: float, config, words_ok: str,
               words_bad: str, grid_fn) -> CheckResult:
    res = CheckResult(name=name, holds=True, words=words_ok)
    for pc in pieces:
        pr = prove_piece(pc, deadline=deadline, max_boxes=60_000, try_sos=False)
        res.pieces.append((pc, pr))
        if pr.status is PieceStatus.PROVEN:
            continue
        # exact witness: a candidate point where the polynomial is negative on the region
        from .polynomial import poly_eval

        witness = None
        for pt in pr.candidates:
            if poly_eval(pc.p, pt) < 0 and all(poly_eval(g, pt) >= 0 for g in pc.constraints) and all(
                    lo <= x <= hi for x, (lo, hi) in zip(pt, pc.box)):
                witness = {n: fraction_str(x) for n, x in zip(pc.variables, pt)}
                witness["value"] = fraction_str(poly_eval(pc.p, pt))
                break
        if witness is not None:
            res.holds = False
            res.witness = witness
            res.words = words_bad
            res.failing_region = grid_fn(pc)
            return res
        res.holds = None
        res.words = f"undecided ({pr.reason})"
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
            falsify_first: bool = True) -> CertificationResult:
    """Decide the CBF condition for ``config``'s CCC under its input limits.

    Parameters
    ----------
    config : verify.config.Config
    tolerance : Fraction, optional
        ``eps`` [m/s] allowing ``certified-with-tolerance`` (proves ``m >= -eps``; then
        ``{b >= -eps/gamma}`` is invariant).
    time_budget : float
        Wall-clock budget [s] for the provers; pieces left undecided make the verdict
        ``inconclusive``.
    """
    t_start = time.perf_counter()
    deadline = t_start + time_budget
    timings: dict[str, float] = {}
    notes: list[str] = []

    def tick(phase, t0):
        timings[phase] = timings.get(phase, 0.0) + time.perf_counter() - t0

    # Assumption 1 (exact)
    t0 = time.perf_counter()
    try:
        from .assumption1 import check_assumption1

        a1res = check_assumption1(config.rho, config.domain)
    except ImportError:  # pragma: no cover
        a1res = None
    tick("assumption1", t0)

    t0 = time.perf_counter()
    pset = build_pieces(config)
    notes.extend(pset.notes)
    tick("pieces", t0)

    t0 = time.perf_counter()
    valid_pcs, coll_pcs = preliminary_pieces(config)
    if config.limits.u_low is None:
        cbf_valid = CheckResult("cbf_valid_under_limits", None if a1res is None else
                                (a1res.verdict.value == "proven") or None,
                                "no braking limit (u_low = inf): valid wherever rho_v > 0 (Assumption 1)")
        if cbf_valid.holds is not True:
            cbf_valid.holds = None
    else:
        cbf_valid = _run_check(
            "cbf_valid_under_limits", valid_pcs, deadline, config,
            f"full braking u = -u_low = -{fraction_str(config.limits.u_low)} m/s^2 satisfies the CBF "
            "condition everywhere on C ∩ D: rho is a valid CBF under the input limits",
            "full braking does NOT satisfy the CBF condition everywhere: no controller within the "
            "limits can keep C ∩ D invariant (rho is not a valid CBF under the limits)",
            _failing_region_words)
    collision = _run_check(
        "collision_free_set", coll_pcs, deadline, config,
        "rho >= 0 on D, so every state of C ∩ D has h >= 0 (C ∩ D excludes collision)",
        "rho < 0 somewhere on D: C ∩ D contains states with h < 0 (collision); the set does not exclude it",
        _failing_region_words)
    tick("preliminary", t0)

    counterexample: Counterexample | None = None
    fstats = None
    if falsify_first:
        t0 = time.perf_counter()
        if progress:
            progress("falsifier", 0, 1)
        # under a tolerance eps only a margin < -eps refutes the claim m >= -eps
        below = Fraction(0) if tolerance is None else -tolerance
        counterexample, fstats = falsify(config, b_max=float(pset.b_max), seed=seed, below=below,
                                         deadline=min(deadline, time.perf_counter() + 10))
        tick("falsifier", t0)

    outcomes: list[PieceOutcome] = []
    if counterexample is None:
        t0 = time.perf_counter()
        n = len(pset.pieces)
        for i, pc in enumerate(pset.pieces):
            if progress:
                progress("provers", i, n)
            pr = prove_piece(pc, deadline=deadline)
            out = PieceOutcome(pc, pr)
            if pr.status is PieceStatus.COUNTEREXAMPLE:
                cx = _confirm_candidates(config, pc, pr.candidates,
                                         below=Fraction(0) if tolerance is None else -tolerance)
                if cx is not None:
                    counterexample = cx
                    outcomes.append(out)
                    break
            if pr.status is not PieceStatus.PROVEN and tolerance is not None and pc.polynomial:
                pr2 = prove_piece(pc.with_tolerance(tolerance), deadline=deadline)
                if pr2.status is PieceStatus.PROVEN:
                    out = PieceOutcome(pc, pr2, tolerance=tolerance)
            outcomes.append(out)
        if progress:
            progress("provers", n, n)
        tick("provers", t0)

    if tolerance is not None and fstats is not None and fstats.min_margin < 0:
        notes.append(f"the exact condition m >= 0 fails (sampled margin down to {fstats.min_margin:.4g} m/s); "
                     f"the claim under tolerance is m >= -{fraction_str(tolerance)}")
    if counterexample is not None:
        verdict = Verdict.FALSIFIED
    elif outcomes and all(o.proof.status is PieceStatus.PROVEN for o in outcomes) and len(outcomes) == len(pset.pieces):
        verdict = (Verdict.CERTIFIED_WITH_TOLERANCE if any(o.tolerance is not None for o in outcomes)
                   else Verdict.CERTIFIED)
    else:
        verdict = Verdict.INCONCLUSIVE
        if not pset.pieces:
            notes.append("no pieces were generated")
    return CertificationResult(
        config=config, verdict=verdict,
        tolerance=tolerance if verdict is Verdict.CERTIFIED_WITH_TOLERANCE else None,
        piece_set=pset, outcomes=outcomes, counterexample=counterexample, assumption1=a1res,
        cbf_valid=cbf_valid, collision_free=collision, falsifier=fstats, timings=timings,
        seconds=time.perf_counter() - t_start, notes=notes)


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
    return None
