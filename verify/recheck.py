"""Exact re-check of one piece certificate (Bernstein tree or SOS Gram matrices); no solver.

Part of the trusted base of ``verify-certificate`` (docs/trusted-base.md): the Bernstein
check is exact integer arithmetic (``verify.bernstein.check_tree``), the SOS check exact
rational LDL^T (``verify.sos.check_sos_certificate``); neither calls an optimiser.
"""

from __future__ import annotations

from controllers.errors import CertificateError

from .bernstein import check_tree, tree_from_json
from .pieces import Piece
from .polynomial import to_unit_box

__all__ = ["unit_polys", "recheck_piece_certificate", "sympy_of"]


def unit_polys(piece: Piece):
    deg = piece.degrees()
    lo = [a for a, _ in piece.box]
    hi = [b for _, b in piece.box]
    up = to_unit_box(piece.p, lo, hi, deg)
    ugs = [to_unit_box(g, lo, hi, deg) for g in piece.constraints]
    return up, ugs


def sympy_of(piece: Piece):
    import sympy

    syms = sympy.symbols(" ".join(piece.variables), real=True)
    syms = syms if isinstance(syms, tuple) else (syms,)

    def conv(poly):
        return sympy.Add(*[sympy.Rational(c.numerator, c.denominator)
                           * sympy.Mul(*[s ** k for s, k in zip(syms, e)]) for e, c in poly.items()])

    return syms, conv


def recheck_piece_certificate(piece: Piece, cert: object) -> None:
    """Exactly re-check a stored piece certificate (no solver). Raises CertificateError."""
    if not piece.polynomial:
        # there is no polynomial to prove: any "proof" of such a piece is a forgery
        raise CertificateError(f"piece {piece.id}: non-polynomial piece (sqrt in rho): no certificate "
                               "can prove it")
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

    syms, conv = sympy_of(piece)
    p = conv(piece.p)
    gs = [conv(g) for g in piece.constraints]
    box = {str(s): (lo, hi) for s, (lo, hi) in zip(syms, piece.box)}
    c = sos_mod.SOSCertificate.from_json(cert.get("sos"))
    try:
        sos_mod.check_sos_certificate(c, p, gs, [str(s) for s in syms], box=box)
    except CertificateError as err:
        raise CertificateError(f"piece {piece.id}: SOS certificate: {err}") from None
