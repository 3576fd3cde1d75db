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

from .bernstein import check_tree, finalize_tree, search_tree, tree_from_json, tree_to_json
from .pieces import Piece
from .polynomial import to_unit_box

__all__ = ["PieceStatus", "PieceProof", "prove_piece", "recheck_piece_certificate", "unit_polys"]


class PieceStatus(enum.Enum):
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


def unit_polys(piece: Piece):
    deg = piece.degrees()
    lo = [a for a, _ in piece.box]
    hi = [b for _, b in piece.box]
    up = to_unit_box(piece.p, lo, hi, deg)
    ugs = [to_unit_box(g, lo, hi, deg) for g in piece.constraints]
    return up, ugs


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
        return PieceProof(PieceStatus.NON_POLYNOMIAL, reason="rho branch is not polynomial")
    up, ugs = unit_polys(piece)
    res = search_tree(up, ugs, max_boxes=max_boxes, deadline=deadline)
    if res.tree is not None:
        try:
            tree = finalize_tree(res.tree, up, ugs)
            check_tree(tree, up, ugs)  # the same check verify-certificate runs
            return PieceProof(PieceStatus.PROVEN, method="bernstein",
                              certificate={"method": "bernstein", "tree": tree_to_json(tree)},
                              seconds=time.perf_counter() - t0, boxes=res.boxes)
        except CertificateError as err:
            reason = f"exact re-check of the float search failed: {err}"
    else:
        reason = res.reason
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


def _sympy_of(piece: Piece):
    import sympy

    syms = sympy.symbols(" ".join(piece.variables), real=True)
    syms = syms if isinstance(syms, tuple) else (syms,)

    def conv(poly):
        return sympy.Add(*[sympy.Rational(c.numerator, c.denominator)
                           * sympy.Mul(*[s ** k for s, k in zip(syms, e)]) for e, c in poly.items()])

    return syms, conv


def _try_sos(piece: Piece, deadline: float | None) -> dict | None:
    try:
        from . import sos as sos_mod
    except ImportError:  # pragma: no cover
        return None
    remaining = None if deadline is None else deadline - time.perf_counter()
    if remaining is not None and remaining < 0.5:
        return None
    syms, conv = _sympy_of(piece)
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


def recheck_piece_certificate(piece: Piece, cert: object) -> None:
    """Exactly re-check a stored piece certificate (no solver). Raises CertificateError."""
    if not isinstance(cert, dict) or cert.get("method") not in ("bernstein", "sos"):
        raise CertificateError(f"piece {piece.id}: certificate must have method 'bernstein' or 'sos'")
    if cert["method"] == "bernstein":
        up, ugs = unit_polys(piece)
        tree = tree_from_json(cert.get("tree"), len(piece.variables), len(piece.constraints))
        try:
            check_tree(tree, up, ugs)
        except CertificateError as err:
            raise CertificateError(f"piece {piece.id}: {err}") from None
        return
    from . import sos as sos_mod

    syms, conv = _sympy_of(piece)
    p = conv(piece.p)
    gs = [conv(g) for g in piece.constraints]
    box = {str(s): (lo, hi) for s, (lo, hi) in zip(syms, piece.box)}
    c = sos_mod.SOSCertificate.from_json(cert.get("sos"))
    try:
        sos_mod.check_sos_certificate(c, p, gs, [str(s) for s in syms], box=box)
    except CertificateError as err:
        raise CertificateError(f"piece {piece.id}: SOS certificate: {err}") from None
