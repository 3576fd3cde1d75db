"""Exact facts about a piecewise critical distance on the domain ``D`` (docs/verification.md).

A formula such as ``"a if v1 > 0 else b"`` is split into branches, each an expression on the
closure of the region where its case holds (:func:`rho_models.expression.split_branches`).
Before anything is proven over those branches, three facts must hold on ``D`` (box
``v in [v_lo, v_hi]``, ``v1 in [v1_lo, v1_hi]``, optional ``|v - v1| <= closing_max``), and each is
**decided exactly**, never by sampling:

1. *Which branches are active*: a branch is set aside only if its closed region provably
   misses ``D`` (faces such as ``v1 = 0`` and the domain bounds included), by exact rational
   interval branch-and-bound. Anything not proven empty stays.
2. *rho is defined*: every ``sqrt`` argument is ``>= 0`` on its branch's region within ``D``
   (exact interval bounds), or an exact point of ``D`` where it is negative refuses the file.
3. *rho is continuous*: for every two active branches whose regions meet inside ``D``, the
   difference of their expressions vanishes on the common part. Proven by reducing the
   difference modulo the equalities that hold there (Groebner basis over Q: the boundary
   ``g = 0`` where one case ends and the other begins, a face such as ``v1 = v1_lo``); refuted by an
   exact rational point of ``D`` on the common part where the difference is not 0 (its size
   is the jump). A jump up across a boundary that trajectories cross breaks invariance however
   the branches look, so a discontinuous rho is refused, and so is one whose continuity could
   not be decided.

With continuity proven, every branch active at a point of ``D`` gives the same value there,
so the exact evaluation (first branch containing the point), the numpy evaluation (the
formula read literally) and the pieces all describe one function.
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction
from typing import Sequence

import sympy

from controllers.errors import FormulaError
from controllers.exact import fraction_str
from controllers.symbols import v as V, v1 as V1

from ._interval import Interval, tighten_linear
from .enclosure import Undefined, decide_sign, enclose

__all__ = ["RhoOnDomain", "analyse_rho_on_domain", "positive_on"]

#: branch-and-bound effort for one emptiness / sign question (boxes), and its depth
MAX_BOXES = 4000
MAX_DEPTH = 24
GRID = 24  # rational grid along a boundary for witness search
#: plausible range of a critical distance [m]: |rho| <= RHO_MAX at every point of D checked
RHO_MAX = Fraction(10 ** 6)


@dataclass(frozen=True, kw_only=True)
class RhoOnDomain:
    """What :func:`analyse_rho_on_domain` established.

    Attributes
    ----------
    active : tuple of int
        Indices of the branches whose closed region meets ``D`` (or is not proven not to).
    inactive : tuple of int
        Branches proven to miss ``D``.
    notes : tuple of str
        One line per decision, in words (for reports).
    """

    active: tuple[int, ...]
    inactive: tuple[int, ...]
    notes: tuple[str, ...] = ()
    #: the branches to verify over: active ones whose region has interior points in D. A branch
    #: active only on a face or a curve (``v <= 0``, ``v1 = v``) is dropped once continuity is
    #: proven: rho there equals the full-dimensional branches' closures, whose gradients are the
    #: function's (its own gradient is not: ``d0 + 100 v if v <= 0 else d0 + T v`` is ``d0 + T v``)
    keep: tuple = ()


# ---- the domain as constraints ---------------------------------------------------------
def _domain_constraints(domain) -> list[sympy.Expr]:
    (vlo, vhi), (wlo, whi) = domain.v, domain.v1
    r = lambda x: sympy.Rational(x.numerator, x.denominator)  # noqa: E731
    out = [V - r(vlo), r(vhi) - V, V1 - r(wlo), r(whi) - V1]
    if domain.closing_max is not None:
        c = r(domain.closing_max)
        out += [c - V + V1, c + V - V1]
    return out


def _box_of(domain) -> tuple[tuple[Fraction, Fraction], tuple[Fraction, Fraction]]:
    return (tuple(domain.v), tuple(domain.v1))  # type: ignore[return-value]


def _is_poly(g: sympy.Expr) -> bool:
    return bool(g.is_polynomial(V, V1))


def _tighten(box, cons: Sequence[sympy.Expr]):
    """Shrink the box with one-variable linear constraints; ``None`` if it becomes empty."""

    def linear():
        for g in cons:
            if not _is_poly(g):
                continue
            P = sympy.Poly(g, V, V1)
            if P.total_degree() > 1:
                continue
            yield tuple(Fraction(int(x.p), int(x.q)) for x in
                        (P.coeff_monomial(V), P.coeff_monomial(V1), P.coeff_monomial(1)))

    return tighten_linear(box[0], box[1], linear())


def _holds(g: sympy.Expr, pv: Fraction, pw: Fraction) -> bool | None:
    """Exactly: ``g(pv, pw) >= 0``? ``None`` if undecided (algebraic zero) or undefined."""
    try:
        s, _ = decide_sign(g, pv, pw)
    except (Undefined, TypeError):
        return None
    return None if s is None else s >= 0


def _in_set(cons: Sequence[sympy.Expr], pv: Fraction, pw: Fraction,
            strict: Sequence[bool] | None = None) -> bool:
    if strict is None:
        return all(_holds(g, pv, pw) is True for g in cons)
    for g, st in zip(cons, strict):
        try:
            s, _ = decide_sign(g, pv, pw)
        except (Undefined, TypeError):
            return False
        if s is None or s < 0 or (st and s == 0):
            return False
    return True


def _encl_box(g: sympy.Expr, box) -> Interval | None:
    (vlo, vhi), (wlo, whi) = box
    try:
        return enclose(g, {V: Interval(vlo, vhi), V1: Interval(wlo, whi)})
    except (Undefined, TypeError):
        return None


def _split(box):
    (vlo, vhi), (wlo, whi) = box
    if (vhi - vlo) >= (whi - wlo):
        m = (vlo + vhi) / 2
        return [((vlo, m), (wlo, whi)), ((m, vhi), (wlo, whi))]
    m = (wlo + whi) / 2
    return [((vlo, vhi), (wlo, m)), ((vlo, vhi), (m, whi))]


def _empty(cons: Sequence[sympy.Expr], box, strict: Sequence[bool] | None = None) -> bool | None:
    """``True``: proven empty; ``False``: a rational point of it found; ``None``: undecided.

    The set is ``{g > 0 (strict) or g >= 0} ∩ box``."""
    strict = list(strict) if strict is not None else [False] * len(cons)
    box = _tighten(box, [g for g, st in zip(cons, strict) if not st])
    if box is None:
        return True
    stack = [(box, 0)]
    examined = 0
    undecided = False
    while stack:
        cur, depth = stack.pop()
        examined += 1
        if examined > MAX_BOXES:
            return None
        encl = [_encl_box(g, cur) for g in cons]
        if any(e is not None and (e.hi < 0 or (st and e.hi <= 0)) for e, st in zip(encl, strict)):
            continue
        (vlo, vhi), (wlo, whi) = cur
        for pv, pw in (((vlo + vhi) / 2, (wlo + whi) / 2), (vlo, wlo), (vlo, whi), (vhi, wlo), (vhi, whi)):
            if _in_set(cons, pv, pw, strict):
                return False
        if depth >= MAX_DEPTH:
            undecided = True
            continue
        for sub in _split(cur):
            stack.append((sub, depth + 1))
    return None if undecided else True


# ---- equalities and reduction ------------------------------------------------------------
def _normal(g: sympy.Expr) -> sympy.Poly | None:
    if not _is_poly(g):
        return None
    P = sympy.Poly(sympy.expand(g), V, V1, domain=sympy.QQ)
    if P.is_zero:
        return None
    return P.mul_ground(1 / abs(P.LC()))


def _equalities(cons: Sequence[sympy.Expr], box) -> list[sympy.Expr]:
    """Polynomials that vanish on the set ``{g >= 0 for g in cons}`` ∩ box: pairs ``g, -c g``
    among the constraints and the box bounds, and box sides pinned by the constraints."""
    tb = _tighten(box, cons)
    eqs: list[sympy.Expr] = []
    if tb is not None:
        (vlo, vhi), (wlo, whi) = tb
        if vlo == vhi:
            eqs.append(V - sympy.Rational(vlo.numerator, vlo.denominator))
        if wlo == whi:
            eqs.append(V1 - sympy.Rational(wlo.numerator, wlo.denominator))
    normals = [(g, _normal(g)) for g in cons]
    for i, (g, P) in enumerate(normals):
        if P is None:
            continue
        for h, Q in normals[i + 1:]:
            if Q is not None and (P + Q).is_zero:
                eqs.append(P.as_expr())
    return list(dict.fromkeys(sympy.expand(e) for e in eqs))


def _vanishes_modulo(d: sympy.Expr, eqs: list[sympy.Expr]) -> bool:
    if not eqs or not _is_poly(d):
        return False
    G = sympy.groebner(eqs, V, V1, order="lex", domain=sympy.QQ)
    if list(G.exprs) == [1]:
        return True  # no complex point satisfies the equalities: the set is empty
    _, r = G.reduce(sympy.expand(d))
    return sympy.expand(r) == 0


# ---- witnesses -----------------------------------------------------------------------
def _grid(lo: Fraction, hi: Fraction, n: int = GRID) -> list[Fraction]:
    if lo == hi:
        return [lo]
    pts = [lo + (hi - lo) * Fraction(k, n) for k in range(n + 1)]
    # and the integers and halves inside (readable witnesses)
    import math as _m
    k0, k1 = _m.ceil(lo * 2), _m.floor(hi * 2)
    if k1 - k0 <= 4 * n:
        pts += [Fraction(k, 2) for k in range(k0, k1 + 1)]
    return pts


def _candidates(cons: Sequence[sympy.Expr], eqs: list[sympy.Expr], box) -> list[tuple[Fraction, Fraction]]:
    """Exact rational points that may lie in the set: on its equalities where one variable is
    solvable rationally, else on a grid of the (tightened) box."""
    tb = _tighten(box, cons) or box
    (vlo, vhi), (wlo, whi) = tb
    pts: list[tuple[Fraction, Fraction]] = []
    for e in eqs:
        P = sympy.Poly(e, V, V1, domain=sympy.QQ)
        for x, y, (ylo, yhi) in ((V, V1, (wlo, whi)), (V1, V, (vlo, vhi))):
            for yv in _grid(ylo, yhi):
                q = sympy.Poly(P.as_expr().subs(y, sympy.Rational(yv.numerator, yv.denominator)), x,
                               domain=sympy.QQ)
                if q.is_zero or q.degree() < 1:
                    continue
                for root in q.ground_roots():
                    xr = Fraction(int(root.p), int(root.q))
                    pts.append((xr, yv) if x == V else (yv, xr))
    if not eqs:
        pts = [(a, c) for a in _grid(vlo, vhi) for c in _grid(wlo, whi)]
    # simplest rationals first: the point a message names should be easy to re-check by hand
    return sorted(dict.fromkeys(pts), key=lambda p: (p[0].denominator + p[1].denominator, p))


def _show_pt(pv: Fraction, pw: Fraction) -> str:
    return f"v = {fraction_str(pv)} m/s, v1 = {fraction_str(pw)} m/s"


# ---- the analysis ------------------------------------------------------------------------
def analyse_rho_on_domain(rho, domain) -> RhoOnDomain:
    """Decide, exactly, which branches of ``rho`` are active on ``D``, that ``rho`` is defined
    and that it is continuous there.

    Parameters
    ----------
    rho : AbstractRhoModel
        The critical distance [m] (its :meth:`branches`).
    domain : Domain
        The speed ranges [m/s] (and ``closing_max``).

    Returns
    -------
    RhoOnDomain

    Raises
    ------
    FormulaError
        rho is undefined or discontinuous at an exact point of ``D`` (named, with the size of
        the jump), or one of the three facts could not be decided.
    """
    brs = rho.branches()
    box = _box_of(domain)
    dcons = _domain_constraints(domain)
    notes: list[str] = []
    active: list[int] = []
    inactive: list[int] = []
    for i, br in enumerate(brs):
        st = list(br.strict) if br.strict else [False] * len(br.region)
        e = _empty(list(br.region) + dcons, box, st + [False] * len(dcons))
        if e is True:
            inactive.append(i)
            notes.append(f"branch {i + 1} ({br.meaning}) is not active on D (its region misses D, proven)")
        else:
            active.append(i)
    if not active:
        raise FormulaError(
            "no branch of rho is active on the domain D (every branch's region provably misses D)")
    # 1b. plausible size: a critical distance beyond 1000 km is a typo (and overflows floats)
    (vlo, vhi), (wlo, whi) = box
    for pv in _grid(vlo, vhi, 4):
        for pw in _grid(wlo, whi, 4):
            if not _in_set(dcons, pv, pw):
                continue
            for i in active:
                br = brs[i]
                if not _in_set(list(br.region), pv, pw):
                    continue
                try:
                    enc = enclose(br.expr, {V: Interval.point(pv), V1: Interval.point(pw)})
                except (Undefined, TypeError):
                    continue
                if max(abs(enc.lo), abs(enc.hi)) > RHO_MAX:
                    raise FormulaError(
                        f"rho = {_g(enc.hi, 4)} m at {_show_pt(pv, pw)} (branch '{br.meaning}'): outside the "
                        f"plausible range |rho| <= {fraction_str(RHO_MAX)} m of a critical distance; check the "
                        "formula's constants and units (rho is in metres, speeds in m/s)")
    # 2. defined: sqrt arguments >= 0 on the branch's region within D
    for i in active:
        br = brs[i]
        for node in sympy.preorder_traversal(br.expr):
            if isinstance(node, sympy.Pow) and node.exp.is_Rational and node.exp.q == 2:
                arg = sympy.expand(node.base)
                witness = _negative_point(arg, list(br.region) + dcons, box)
                if witness is not None:
                    pv, pw, val = witness
                    raise FormulaError(
                        f"rho is not defined at {_show_pt(pv, pw)} (in D): sqrt({sympy.sstr(arg)}) of "
                        f"{val} < 0 on branch '{br.meaning}'; keep sqrt arguments >= 0 on the domain "
                        "(e.g. max(0, ...)) or narrow [domain]")
                proof = _nonneg_proof(arg, list(br.region) + dcons, box)
                if not proof:
                    raise FormulaError(
                        f"could not decide exactly that sqrt({sympy.sstr(arg)}) has a nonnegative argument "
                        f"on branch '{br.meaning}' within D; write it so that it is clearly >= 0 "
                        "(e.g. sqrt(max(0, ...))) or narrow [domain]")
    # 3. continuity across every common part of two active branches
    for a_i, i in enumerate(active):
        for j in active[a_i + 1:]:
            bi, bj = brs[i], brs[j]
            cons = list(bi.region) + list(bj.region) + dcons
            d = sympy.expand(bi.expr - bj.expr)
            if d == 0:
                continue
            eqs = _equalities(cons, box)
            if _vanishes_modulo(d, eqs):
                continue
            jump = _jump_witness(d, cons, eqs, box)
            if jump is not None:
                pv, pw, size = jump
                seen = _literal_jump(rho, (bi, bj), pv, pw, size, domain)
                if seen is not None:
                    (qv, qw), lp, limit, w = seen
                    raise FormulaError(
                        f"rho is discontinuous at {_show_pt(pv, pw)} (in D): the formula gives rho = {_fs(lp)} m "
                        f"there, but along the segment (v, v1) + t*({w[0]}, {w[1]}), t > 0 small, the case "
                        f"'{bi.meaning if _literal_value(bi.expr, pv, pw) == limit else bj.meaning}' holds and rho "
                        f"tends to {_fs(limit)} m (a jump of {float(abs(limit - lp)):.6g} m; e.g. at "
                        f"{_show_pt(qv, qw)}); a critical distance must be continuous: make the cases agree where "
                        "the condition switches")
                raise FormulaError(
                    f"could not show that rho is continuous at {_show_pt(pv, pw)} (in D): the closed conditions "
                    f"of the branches '{bi.meaning}' and '{bj.meaning}' meet there and the branches differ by "
                    f"{_fs(size)} m; make the cases agree where the condition switches")
            empty = _empty(cons, box)
            if empty is True:
                continue
            raise FormulaError(
                f"could not decide exactly that rho is continuous where the branches '{bi.meaning}' and "
                f"'{bj.meaning}' meet inside D (their difference {sympy.sstr(d)[:80]} is not proven to "
                "vanish there, and no point where it does not was found); write the formula so that the "
                "cases agree visibly (e.g. min/max of polynomials) or narrow [domain]")
    # 4. full-dimensional branches: {all constraints > 0} ∩ interior(D) nonempty (a nonzero
    # polynomial cannot vanish on an open set, so a region with interior has such points)
    keep = []
    for i in active:
        br = brs[i]
        strict_all = [True] * (len(br.region) + len(dcons))
        # a pair g >= 0, -g >= 0 (or a pinned box side) puts the region inside {g = 0}: no interior
        e = True if _equalities(list(br.region) + dcons, box) else _empty(list(br.region) + dcons, box, strict_all)
        if e is True:
            notes.append(f"branch {i + 1} ({br.meaning}) has no interior in D (a face or curve): rho there is "
                         "the neighbouring branches' value (continuity proven), so it is not verified separately")
        else:
            keep.append(br)
    if not keep:  # cannot happen for a domain with interior; keep everything rather than nothing
        keep = [brs[i] for i in active]
    return RhoOnDomain(active=tuple(active), inactive=tuple(inactive), notes=tuple(notes), keep=tuple(keep))


def _g(x: Fraction, digits: int) -> str:
    """``x`` in ``%g`` style; a rational too large for a float is formatted with ``Decimal``."""
    try:
        return f"{float(x):.{digits}g}"
    except OverflowError:
        from decimal import Decimal

        return f"{Decimal(x.numerator) / Decimal(x.denominator):.{digits}g}"


def _fs(x) -> str:
    return fraction_str(x) if isinstance(x, Fraction) else str(x)


def _literal(rho, pv: Fraction, pw: Fraction) -> Fraction | None:
    """The formula read literally (its conditions decided exactly) at a rational point."""
    try:
        val = rho.expression().subs({V: sympy.Rational(pv.numerator, pv.denominator),
                                     V1: sympy.Rational(pw.numerator, pw.denominator)})
    except Exception:  # noqa: BLE001 - no literal value: no confirmation
        return None
    return Fraction(int(val.p), int(val.q)) if getattr(val, "is_Rational", False) else None


def _holds_near(g: sympy.Expr, strict: bool, pv: Fraction, pw: Fraction, w: tuple[int, int]) -> bool:
    """Exactly: ``g(P + t w) > 0`` (``>= 0`` if not strict) for all small ``t > 0``: the lowest-order
    nonzero coefficient of the polynomial in ``t`` is positive (or it is identically 0, non-strict)."""
    t = sympy.Symbol("t")
    q = sympy.Poly(sympy.expand(g.subs({V: sympy.Rational(pv.numerator, pv.denominator) + w[0] * t,
                                        V1: sympy.Rational(pw.numerator, pw.denominator) + w[1] * t})), t)
    if q.is_zero:
        return not strict
    for (k,), c in sorted(q.terms()):
        if c != 0:
            return c > 0
    return not strict


_DIRECTIONS = ((1, 0), (-1, 0), (0, 1), (0, -1), (1, 1), (1, -1), (-1, 1), (-1, -1))


def _literal_jump(rho, pair, pv, pw, size, domain):
    """Prove a jump at ``P`` exactly: the formula's literal value ``rho(P)`` differs from the value at
    ``P`` of a branch whose case provably holds on a segment ``P + t w``, ``0 < t < t0`` (inside D).
    Then rho along that segment tends to that branch's value, not to ``rho(P)``: a discontinuity.

    Returns ``((qv, qw), rho(P), limit, w)`` with ``Q = P + 10^-6 w`` a point of the segment, or ``None``.
    """
    lp = _literal(rho, pv, pw)
    if lp is None:
        return None
    dcons = _domain_constraints(domain)
    for br in pair:
        if not all(_is_poly(g) for g in br.region) or not _is_poly(br.expr):
            continue
        limit = _literal_value(br.expr, pv, pw)
        if limit is None or limit == lp:
            continue
        st = list(br.strict) if br.strict else [False] * len(br.region)
        for w in _DIRECTIONS:
            if all(_holds_near(g, s_, pv, pw, w) for g, s_ in zip(br.region, st)) and all(
                    _holds_near(g, False, pv, pw, w) for g in dcons):
                q = (pv + w[0] * Fraction(1, 10 ** 6), pw + w[1] * Fraction(1, 10 ** 6))
                return q, lp, limit, w
    return None


def _literal_value(expr, pv, pw) -> Fraction | None:
    val = expr.subs({V: sympy.Rational(pv.numerator, pv.denominator), V1: sympy.Rational(pw.numerator, pw.denominator)})
    return Fraction(int(val.p), int(val.q)) if getattr(val, "is_Rational", False) else None


def _jump_witness(d, cons, eqs, box):
    for pv, pw in _candidates(cons, eqs, box):
        if not (box[0][0] <= pv <= box[0][1] and box[1][0] <= pw <= box[1][1]):
            continue
        if not _in_set(cons, pv, pw):
            continue
        try:
            s, enc = decide_sign(d, pv, pw)
        except (Undefined, TypeError):
            continue
        if s is not None and s != 0:
            size = abs(enc.lo) if enc.lo == enc.hi else None
            shown = fraction_str(size) if size is not None else (
                f"between {fraction_str(min(abs(enc.lo), abs(enc.hi)))} and "
                f"{fraction_str(max(abs(enc.lo), abs(enc.hi)))}")
            return pv, pw, shown if size is None else size
    return None


def _negative_point(arg, cons, box):
    eqs = _equalities(cons, box)
    for pv, pw in _candidates(cons, eqs, box):
        if _in_set(cons, pv, pw):
            try:
                s, enc = decide_sign(arg, pv, pw)
            except (Undefined, TypeError):
                continue
            if s == -1:
                return pv, pw, fraction_str(enc.hi) if enc.lo == enc.hi else f"at most {fraction_str(enc.hi)}"
    return None


def positive_on(expr: sympy.Expr, cons: Sequence[sympy.Expr], box, *, strict: bool = True) -> bool:
    """Exact interval branch-and-bound: ``expr > 0`` (``strict``) or ``>= 0`` on ``{g >= 0} ∩ box``.

    ``True`` is a proof (rigorous rational interval bounds on every sub-box); ``False`` means
    not proven within the effort bound (never a refutation).
    """
    return _nonneg_proof(expr, cons, box, strict=strict)


def _nonneg_proof(arg, cons, box, *, strict: bool = False) -> bool:
    """Exact interval branch-and-bound: ``arg >= 0`` on ``{g >= 0} ∩ box``."""
    tb = _tighten(box, cons)
    if tb is None:
        return True
    stack = [(tb, 0)]
    examined = 0
    while stack:
        cur, depth = stack.pop()
        examined += 1
        if examined > MAX_BOXES:
            return False
        encl = [_encl_box(g, cur) for g in cons]
        if any(e is not None and e.hi < 0 for e in encl):
            continue
        a = _encl_box(arg, cur)
        if a is not None and (a.lo > 0 or (a.lo >= 0 and not strict)):
            continue
        if depth >= MAX_DEPTH:
            return False
        for sub in _split(cur):
            stack.append((sub, depth + 1))
    return True
