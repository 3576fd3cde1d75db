"""The two preliminary checks, as pieces, and their exact witnesses (docs/verification.md).

(a) ``rho`` is a valid CBF under the input limits: full braking ``u = -u_low`` satisfies the
CBF condition on ``C ∩ D``. The margin grows with ``b``, so ``b = 0`` suffices: polynomials in
``(v, v1)``, and on the face ``v = 0`` (no reversing, ``u_eff = 0``) in ``v1``.
(b) ``C ∩ D`` excludes collision: ``rho >= 0`` on ``D``.

Each check is three-valued: it holds (every piece proven, re-checked exactly), it fails (an
exact witness: a point of a piece's region where the quantity is negative, re-checked
exactly, by rigorous enclosure where rho is irrational there), or it is undecided. A
non-polynomial branch (``sqrt``) has no polynomial to prove: the check is then undecided unless
a witness is found, never vacuously true. Part of the trusted base (docs/trusted-base.md).
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction

import sympy

from controllers.exact import fraction_str, parse_fraction
from controllers.symbols import as_expr, v as V, v1 as V1

from .pieces import Piece, domain_box_constraints, identically_zero, make_piece, piece_from_polys, rat
from .polynomial import poly_add, poly_diff, poly_drop_variable, poly_eval, poly_from_sympy

__all__ = ["preliminary_pieces", "nonpolynomial_witness", "recheck_witness", "PrelimSpec", "preliminary_specs",
           "witness_is_conclusive",
           "interval_proof", "INTERVAL_CERTIFICATE"]

#: the certificate of a non-polynomial preliminary piece proven by exact interval bounds: the
#: proof is the (deterministic) branch-and-bound itself, which verify-certificate re-runs
INTERVAL_CERTIFICATE = {"method": "interval",
                        "note": "exact rational interval branch-and-bound with rigorous sqrt enclosures; "
                                "re-run by verify-certificate"}


@dataclass(frozen=True, kw_only=True)
class PrelimSpec:
    """One preliminary piece as sympy data: ``expr >= 0`` on ``box ∩ region`` (``a1`` fixed)."""

    check: str
    id: str
    words: str
    variables: tuple[sympy.Symbol, ...]
    box: tuple[tuple[Fraction, Fraction], ...]
    expr: sympy.Expr
    region: tuple[tuple[sympy.Expr, str], ...]
    a1: Fraction | None
    polynomial: bool


def preliminary_specs(config) -> list[PrelimSpec]:
    """Every preliminary piece of ``config``, in a fixed order (validity pieces, then collision)."""
    dom, lim = config.domain, config.limits
    (vlo, vhi), (v1lo, v1hi) = dom.v, dom.v1
    closing = domain_box_constraints(config)
    valid: list[PrelimSpec] = []
    coll: list[PrelimSpec] = []
    box2 = ((vlo, vhi), (v1lo, v1hi))
    for ri, br in enumerate(config.rho.branches()):
        poly = br.is_polynomial
        rho = br.expr
        rv, rv1 = sympy.diff(rho, V), sympy.diff(rho, V1)
        region = tuple([(g, f"rho branch: {br.meaning}") for g in br.region] + closing)
        ends = [None] if identically_zero(rv1) else [dom.a1[0], dom.a1[1]]
        for a1 in ends:
            a1v = 0 if a1 is None else rat(a1)
            tag = "a1" if a1 is None else ("a1min" if a1 == dom.a1[0] else "a1max")
            if lim.u_low is not None:
                valid.append(PrelimSpec(
                    check="cbf_valid_under_limits", id=f"valid/r{ri}/{tag}",
                    words=f"full braking u = -u_low on the boundary b = 0 ({br.meaning})",
                    variables=(V, V1), box=box2, expr=(V1 - V) + rv * rat(lim.u_low) - rv1 * a1v,
                    region=region, a1=a1, polynomial=poly))
            if vlo == 0:
                reg0 = tuple((sympy.expand(g.subs(V, 0)), w) for g, w in region)
                valid.append(PrelimSpec(
                    check="cbf_valid_under_limits", id=f"valid/r{ri}/stopped/{tag}",
                    words="stopped truck holds still (u_eff = 0) at b = 0", variables=(V1,),
                    box=((v1lo, v1hi),), expr=sympy.expand((V1 - rv1 * a1v).subs(V, 0)),
                    region=reg0, a1=a1, polynomial=poly))
        coll.append(PrelimSpec(check="collision_free_set", id=f"collision/r{ri}",
                               words=f"rho >= 0 ({br.meaning})", variables=(V, V1), box=box2, expr=rho,
                               region=region, a1=None, polynomial=poly))
    return valid + coll


def preliminary_pieces(config) -> tuple[list[Piece], list[Piece]]:
    """The pieces of the two checks: ``(validity pieces, collision pieces)``.

    When every branch of ``rho``, its region and the closing constraints are plain rational
    polynomials, the pieces are composed on exact coefficient maps (:func:`_exact_pieces`,
    issue 14); otherwise from the sympy data of :func:`preliminary_specs`. Both give the same
    pieces (tests/property/test_exact_backends.py).
    """
    exact = _exact_pieces(config)
    if exact is not None:
        return exact
    valid, coll = [], []
    for sp in preliminary_specs(config):
        pc = make_piece(sp.id, sp.words, sp.variables, [list(b) for b in sp.box], sp.expr, sympy.Integer(1),
                        list(sp.region), None, sp.polynomial)
        if pc is not None:
            (valid if sp.check == "cbf_valid_under_limits" else coll).append(pc)
    return valid, coll


def _exact_pieces(config) -> tuple[list[Piece], list[Piece]] | None:
    """:func:`preliminary_specs` followed by :func:`~verify.pieces.make_piece`, on coefficient
    maps in ``(v, v1)``: the same ids, words, boxes, polynomials and constraints (equal maps;
    the order of the terms within a map may differ, as it does between the exact backends), the
    pieces in the same order. ``None`` when something is not a plain rational polynomial (the
    sympy path decides)."""
    dom, lim = config.domain, config.limits
    (vlo, vhi), (v1lo, v1hi) = dom.v, dom.v1
    vs = (V, V1)
    try:
        closing = [(poly_from_sympy(as_expr(g), vs), w) for g, w in domain_box_constraints(config)]
        compiled = []
        for br in config.rho.branches():
            if not br.is_polynomial:
                return None
            rho = poly_from_sympy(as_expr(br.expr), vs)
            region = [(poly_from_sympy(as_expr(g), vs), f"rho branch: {br.meaning}") for g in br.region]
            compiled.append((br, rho, region))
    except Exception:  # noqa: BLE001 - not a plain rational polynomial: the sympy path, as before
        return None
    at0 = lambda t: poly_drop_variable(t, 0)  # noqa: E731 - v = 0, (v, v1) -> (v1,)
    box2 = [[vlo, vhi], [v1lo, v1hi]]
    one2, one1 = {(0, 0): Fraction(1)}, {(0,): Fraction(1)}
    valid: list[Piece] = []
    coll: list[Piece] = []
    memo: dict = {}
    u_low = None if lim.u_low is None else Fraction(lim.u_low)
    for ri, (br, rho, region) in enumerate(compiled):
        rv, rv1 = poly_diff(rho, 0), poly_diff(rho, 1)
        region = region + closing
        ends = [None] if not rv1 else [dom.a1[0], dom.a1[1]]
        region0 = [(at0(g), w) for g, w in region]
        for a1 in ends:
            a1v = Fraction(0) if a1 is None else Fraction(a1)
            tag = "a1" if a1 is None else ("a1min" if a1 == dom.a1[0] else "a1max")
            rv1a = {e: c * a1v for e, c in rv1.items() if c * a1v}
            if u_low is not None:
                # (v1 - v) + rho_v u_low - rho_v1 a1 (full braking, b = 0)
                expr = poly_add(poly_add({(0, 1): Fraction(1), (1, 0): Fraction(-1)},
                                         {e: c * u_low for e, c in rv.items() if c * u_low}),
                                {e: -c for e, c in rv1a.items()})
                pc = piece_from_polys(f"valid/r{ri}/{tag}",
                                      f"full braking u = -u_low on the boundary b = 0 ({br.meaning})",
                                      (V, V1), box2, expr, one2, region, None, memo=memo)
                if pc is not None:
                    valid.append(pc)
            if vlo == 0:
                expr0 = at0(poly_add({(0, 1): Fraction(1)}, {e: -c for e, c in rv1a.items()}))
                pc = piece_from_polys(f"valid/r{ri}/stopped/{tag}", "stopped truck holds still (u_eff = 0) at b = 0",
                                      (V1,), [[v1lo, v1hi]], expr0, one1, region0, None, memo=memo)
                if pc is not None:
                    valid.append(pc)
        pc = piece_from_polys(f"collision/r{ri}", f"rho >= 0 ({br.meaning})", (V, V1), box2, rho, one2,
                              region, None, memo=memo)
        if pc is not None:
            coll.append(pc)
    return valid, coll


def witness_is_conclusive(config, sp: PrelimSpec, point: dict[str, Fraction]) -> bool:
    """Does a negative value at ``point`` prove the check fails?

    Collision: always (rho < 0 there). Validity: only if no admissible input does better than the
    checked one there: ``rho_v > 0`` at the point (the margin falls as the input rises) and, for
    full braking, ``v > 0`` (a stopped truck cannot brake: at ``v = 0`` the stopped-truck piece,
    ``u_eff = 0``, is the one that decides).
    """
    from .enclosure import Undefined, decide_sign

    if sp.check == "collision_free_set":
        return True
    pv = point.get("v", Fraction(0))
    pw = point["v1"]
    if sp.variables != (V1,) and pv <= 0:
        return False
    ri = int(sp.id.split("/")[1][1:])
    br = config.rho.branches()[ri]
    try:
        s, _ = decide_sign(sympy.diff(br.expr, V), pv, pw)
    except (Undefined, TypeError):
        return False
    return s == 1


def _spec_witness(config, sp: PrelimSpec, point: dict[str, Fraction]) -> dict | None:
    """The witness record if ``point`` is in the spec's region and its quantity is < 0 there."""
    from .enclosure import Undefined, decide_sign

    dom = config.domain
    pv = point.get("v", Fraction(0))
    pw = point["v1"]
    if "v" not in point and sp.variables != (V1,):
        return None
    if not all(lo <= x <= hi for x, (lo, hi) in zip([point[str(s)] for s in sp.variables], sp.box)):
        return None
    if not dom.contains(pv, pw):
        return None
    try:
        for g, _ in sp.region:
            s, _enc = decide_sign(g, pv, pw)
            if s is None or s < 0:
                return None
        sign, enc = decide_sign(sp.expr, pv, pw)
    except (Undefined, TypeError):
        return None
    if sign != -1 or not witness_is_conclusive(config, sp, point):
        return None
    w = {str(s): fraction_str(point[str(s)]) for s in sp.variables}
    w["value"] = fraction_str(enc.hi) if enc.lo == enc.hi else None
    w["value_upper_bound"] = fraction_str(enc.hi)
    w["piece"] = sp.id
    return w


def interval_proof(config, piece_id: str) -> bool:
    """Prove a non-polynomial preliminary piece ``expr >= 0`` on its region within D by exact
    interval branch-and-bound (``verify.rho_domain.positive_on``); ``False``: not proven."""
    from .rho_domain import positive_on

    spec = next((sp for sp in preliminary_specs(config) if sp.id == piece_id), None)
    if spec is None:
        return False
    dom = config.domain
    cons = [g for g, _ in spec.region]
    if spec.variables == (V1,):  # the face v = 0
        expr = spec.expr
        box = ((Fraction(0), Fraction(0)), spec.box[0])
    else:
        expr = spec.expr
        box = spec.box
        if dom.closing_max is not None:
            pass  # the closing constraints are part of spec.region already
    return positive_on(expr, cons, box, strict=False)


def nonpolynomial_witness(config, check: str) -> dict | None:
    """Search rational points of D for an exact witness that ``check`` fails on a non-polynomial
    branch (a 17 x 17 grid; signs decided by rigorous enclosure)."""
    dom = config.domain
    (vlo, vhi), (wlo, whi) = dom.v, dom.v1
    n = 16
    pts = [(vlo + (vhi - vlo) * Fraction(i, n), wlo + (whi - wlo) * Fraction(j, n))
           for i in range(n + 1) for j in range(n + 1)]
    for sp in preliminary_specs(config):
        if sp.check != check or sp.polynomial:
            continue
        for pv, pw in pts:
            point = {"v1": pw} if sp.variables == (V1,) else {"v": pv, "v1": pw}
            if sp.variables == (V1,) and pv != vlo:
                continue
            w = _spec_witness(config, sp, point)
            if w is not None:
                return w
    return None


def recheck_witness(config, check: str, witness: object, pieces: list[Piece]) -> str | None:
    """Re-check a stored witness exactly; ``None`` if it proves the check fails, else the reason."""
    if not isinstance(witness, dict):
        return "the witness is not an object"
    pid = witness.get("piece")
    spec = next((sp for sp in preliminary_specs(config) if sp.id == pid and sp.check == check), None)
    if spec is None:
        return f"the witness names no piece of this check ({pid!r})"
    try:
        point = {str(s): parse_fraction(witness[str(s)], str(s)) for s in spec.variables}
    except (KeyError, TypeError, ValueError) as err:
        return f"the witness point is unreadable ({err})"
    if spec.polynomial:
        pc = next((p for p in pieces if p.id == pid), None)
        if pc is None:
            return f"piece {pid} is not a piece of this configuration"
        pt = tuple(point[n] for n in pc.variables)
        if not all(lo <= x <= hi for x, (lo, hi) in zip(pt, pc.box)):
            return "the witness point is outside its piece's box"
        if not all(poly_eval(g, pt) >= 0 for g in pc.constraints):
            return "the witness point is outside its piece's region"
        val = poly_eval(pc.p, pt)
        expected = {**{n: fraction_str(x) for n, x in zip(pc.variables, pt)}, "value": fraction_str(val),
                    "piece": pid}
        if val >= 0:
            return f"the quantity is {fraction_str(val)} >= 0 at the witness point"
        if not witness_is_conclusive(config, spec, point):
            return ("a negative value there does not show the check fails (rho_v <= 0 there, or a stopped "
                    "truck that cannot brake)")
        return None if witness == expected else "the witness record differs from the re-derived one"
    w = _spec_witness(config, spec, point)
    if w is None:
        return "the quantity is not proven negative at the witness point (rigorous enclosure)"
    return None if w == witness else "the witness record differs from the re-derived one"
