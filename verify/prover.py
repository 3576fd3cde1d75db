"""Prove one piece: Bernstein branch-and-bound first, SOS (Putinar) as the second method.

Every returned proof has passed the exact re-check; candidates for counterexamples are
returned as exact rational points for the engine to confirm in exact arithmetic.
"""

from __future__ import annotations

import enum
import time
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Sequence

from controllers.errors import CertificateError

from .bernstein import check_tree, finalize_tree, search_tree, tree_to_json
from .pieces import Piece
from .recheck import recheck_piece_certificate, sympy_of, unit_polys

__all__ = ["PieceStatus", "PieceProof", "prove_piece", "recheck_piece_certificate", "unit_polys"]


class PieceStatus(enum.Enum):
    """Outcome of one piece. Only ``PROVEN`` carries a certificate; in a certificate file every
    other status is written as ``"undecided"`` (with its reason) because none of them is evidence."""

    PROVEN = "proven"
    COUNTEREXAMPLE = "counterexample-candidate"
    UNPROVEN = "unproven"
    NON_POLYNOMIAL = "non-polynomial"


@dataclass
class PieceProof:
    status: PieceStatus
    method: str = ""
    certificate: dict | None = None
    seconds: float = 0.0
    boxes: int = 0
    candidates: list[tuple[Fraction, ...]] = field(default_factory=list)
    reason: str = ""


def _unit_to_point(piece: Piece, s: Sequence[float]) -> tuple[Fraction, ...]:
    out = []
    for (lo, hi), x in zip(piece.box, s):
        out.append(lo + (hi - lo) * Fraction(x))
    return tuple(out)


def prove_piece(piece: Piece, *, deadline: float | None = None, max_boxes: int = 150_000,
                try_sos: bool = True) -> PieceProof:
    """Try to prove ``piece``; the proof returned has been re-checked exactly."""
    t0 = time.perf_counter()
    if not piece.polynomial:
        return PieceProof(PieceStatus.NON_POLYNOMIAL,
                          reason="undecided: the rho branch is not polynomial (sqrt); no exact prover "
                                 "of this tool handles it, so the piece can only be falsified")
    up, ugs = unit_polys(piece)
    reason = ""
    # the LP for several multipliers from the root box on (one LP often decides a piece without
    # any bisection); should its multipliers not survive exact rounding (an LP optimum on the
    # edge of the feasible set), the search is repeated with LPs from level 3 only, on boxes
    # small enough to leave the multipliers slack
    for lp_min_level in (0, 3):
        try:
            res = search_tree(up, ugs, max_boxes=max_boxes, deadline=deadline, lp_min_level=lp_min_level)
        except OverflowError:
            # the float search cannot represent the coefficients (e.g. a constant 1e-320 in rho);
            # no proof and no counterexample: undecided, never a traceback
            return PieceProof(PieceStatus.UNPROVEN, seconds=time.perf_counter() - t0,
                              reason="undecided: the piece's coefficients overflow the float search")
        if res.tree is None:
            reason = res.reason
            break
        try:
            tree = finalize_tree(res.tree, up, ugs)
            check_tree(tree, up, ugs)  # the same check verify-certificate runs
            return PieceProof(PieceStatus.PROVEN, method="bernstein",
                              certificate={"method": "bernstein", "tree": tree_to_json(tree)},
                              seconds=time.perf_counter() - t0, boxes=res.boxes)
        except CertificateError as err:
            reason = f"exact re-check of the float search failed: {err}"
        if not any(isinstance(nd, tuple) and nd[0] == "LM" for nd in res.tree.nodes):
            break  # no LP leaf: the same search would fail the same way
    if res.counterexamples:
        pts = [_unit_to_point(piece, s) for s in res.counterexamples]
        return PieceProof(PieceStatus.COUNTEREXAMPLE, seconds=time.perf_counter() - t0,
                          boxes=res.boxes, candidates=pts, reason="p < 0 at a region point")
    if try_sos:
        sos = _try_sos(piece, deadline)
        if sos is not None:
            return PieceProof(PieceStatus.PROVEN, method="sos", certificate=sos,
                              seconds=time.perf_counter() - t0, boxes=res.boxes)
    return PieceProof(PieceStatus.UNPROVEN, seconds=time.perf_counter() - t0, boxes=res.boxes,
                      reason=reason)


def _try_sos(piece: Piece, deadline: float | None) -> dict | None:
    try:
        from . import sos as sos_mod
    except ImportError:  # pragma: no cover
        return None
    remaining = None if deadline is None else deadline - time.perf_counter()
    if remaining is not None and remaining < 0.5:
        return None
    syms, conv = sympy_of(piece)
    p = conv(piece.p)
    gs = [conv(g) for g in piece.constraints]
    box = {str(s): (lo, hi) for s, (lo, hi) in zip(syms, piece.box)}
    try:
        cert = sos_mod.sos_certify(p, gs, [str(s) for s in syms], box=box,
                                   time_limit=min(5.0, remaining or 5.0))
    except Exception:  # a solver failure is no proof either way
        return None
    if cert is None:
        return None
    try:  # the same exact check verify-certificate runs
        sos_mod.check_sos_certificate(cert, p, gs, [str(s) for s in syms], box=box)
    except CertificateError:
        return None
    return {"method": "sos", "sos": cert.to_json()}


