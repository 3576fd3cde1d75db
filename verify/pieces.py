"""From a configuration to a finite list of polynomial pieces (docs/verification.md#the-pieces).

The claim: ``m(x, a1) = (v1 - v) - rho_v u_eff - rho_v1 a1 + gamma b >= 0`` on ``C ∩ D`` for
admissible ``a1``. With the substitution ``h = rho(v, v1) + b`` (``b >= 0``) the safe set
becomes a box in ``(b, v, v1)``. The margin is split into pieces, each "``p >= 0`` on a box
∩ ``{g_i >= 0}``" with ``p`` a polynomial, along:

* the branches of ``rho`` (each on the closure of its region);
* the pieces of the CCC law (``controllers.ccc_law.ccc_law_pieces``; at the jump
  ``h = h_CC`` both laws are pieces that include the boundary);
* the regimes of ``sat`` (eq:adeslimits): braking at ``-u_low`` where ``u <= -u_low``;
  linear where ``-u_low <= u <= min(u_up, P/(m_eff v))``; accelerating at ``u_up`` for
  ``v <= v_P = P/(m_eff u_up)``; power-limited ``u_eff = P/(m_eff v)`` for ``v >= v_P``, whose
  margin is multiplied by ``v > 0`` so that it is polynomial. The regions are the closed
  regimes, so no assumption on the sign of ``rho_v`` is needed;
* the ends of ``a1`` (the margin is affine in ``a1``: checking both ends is exact; one
  piece when ``rho_v1 = 0``);
* the faces ``v1 = v1_min`` / ``v1 = v1_max``, where the lead cannot keep braking /
  accelerating (``a1 >= 0`` / ``a1 <= 0``): the pieces check both ``a1`` ends on the closed box
  anyway. That is no stronger than the claim: the margin is continuous in ``v1``, so a negative
  margin on such a face with the excluded ``a1`` is also negative at nearby interior ``v1``,
  where that ``a1`` is admissible (the falsifier reports such an interior state);
* the face ``v = 0`` (when the domain contains it): a stopped truck does not reverse,
  ``u_eff = max(sat(u), 0)``, which adds the pieces "``u <= 0`` at ``v = 0``: ``m`` with
  ``u_eff = 0``". Where ``u >= 0`` the face is the closure of the ``v > 0`` pieces.

Coverage: rho branches cover the quadrant, law pieces cover ``h >= 0, v1 >= 0``, the
saturation regimes cover every ``u`` and both ``a1`` ends are enumerated, so the pieces'
regions cover ``C ∩ D ∩ {b <= b_max}``. Box constraints that are axis-aligned (``v1 <= v_max``,
``v <= v_P``, ``v <= a_e tau`` ...) shrink the box; a piece whose box has zero width along
an axis is dropped because a neighbouring piece, which agrees with it by continuity of
``rho``, ``W`` and ``min(u_up, P/(m_eff v))``, contains that face. (The one discontinuity,
``h = h_CC``, is not axis-aligned in ``(b, v, v1)`` and is never dropped.)

Tail (unbounded ``h``): beyond ``h_law`` (``h_CC`` tapered, ``h_go`` plain/molnar) the law does
not depend on ``h`` and ``gamma b`` grows with ``h``; so every state with
``b > b_max = h_law - min_D rho`` has ``h > h_law`` and a margin at least that of the state
``(max(h_law, rho), v, v1)``, which has ``b <= b_max`` and is covered. The certificate thus
covers every ``h >= 0``. ``H* = max(h_law, max_D rho)`` is reported as in docs/verification.md#the-tail-argument.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache
from fractions import Fraction
from typing import Sequence

import sympy

from controllers.ccc_law import ccc_law_pieces
from controllers.exact import fraction_str
from controllers.symbols import as_expr, b as B, h as H, rational, v as V, v1 as V1

from .polynomial import (Poly, poly_add, poly_degrees, poly_diff, poly_drop_variable, poly_from_sympy, poly_mul,
                         poly_substitute, poly_to_str, to_unit_box)
from .bernstein import bernstein_int

__all__ = ["Piece", "PieceSet", "build_pieces", "lead_acceleration_ends", "make_piece", "rho_bounds", "VARS3", "VARS_FACE",
           "rat", "domain_box_constraints", "identically_zero"]

VARS3 = (B, V, V1)
VARS_FACE = (B, V1)


rat = rational  # Fraction -> sympy.Rational, exactly


@dataclass(frozen=True, kw_only=True)
class Piece:
    """``p >= 0`` on ``box ∩ {g >= 0 for g in constraints}``, exact.

    Attributes
    ----------
    id : str
        Stable identifier, e.g. ``"r0/l2/linear-accel/a1max"``.
    meaning : str
        The piece in words.
    variables : tuple of str
        ``("b", "v", "v1")`` or ``("b", "v1")`` on the face ``v = 0``.
    box : tuple of (Fraction, Fraction)
        Bounds per variable [m, m/s, m/s].
    p : Poly
        The polynomial to prove nonnegative (the margin times ``multiplier``).
    multiplier : Poly
        Positive factor on the region (``1`` or ``v`` for the power limit): ``p = multiplier * m``.
    constraints : tuple of Poly
        Region ``g >= 0``.
    constraint_meanings : tuple of str
    a1 : Fraction or None
        The ``a1`` end of this piece [m/s^2] (``None`` when ``rho_v1 = 0``).
    polynomial : bool
        False when a branch of ``rho`` is not polynomial (``sqrt``): there is then no polynomial
        to prove (``p`` and ``constraints`` are empty and ``margin_text`` states the margin); such
        a piece is *undecided* unless falsified: no prover accepts it and ``verify-certificate``
        rejects any certificate that claims it proven.
    margin_text : str
        The margin (times ``multiplier``) as sympy text, for non-polynomial pieces.
    """

    id: str
    meaning: str
    variables: tuple[str, ...]
    box: tuple[tuple[Fraction, Fraction], ...]
    p: Poly
    multiplier: Poly
    constraints: tuple[Poly, ...]
    constraint_meanings: tuple[str, ...]
    a1: Fraction | None
    polynomial: bool = True
    margin_text: str = ""

    def degrees(self) -> tuple[int, ...]:
        n = len(self.variables)
        ds = [poly_degrees(q, n) for q in (self.p, self.multiplier, *self.constraints)]
        return tuple(max(d[i] for d in ds) for i in range(n))

    def with_tolerance(self, eps: Fraction) -> "Piece":
        """``p + eps * multiplier`` (proves ``m >= -eps``)."""
        if not self.polynomial:
            return self
        p = dict(self.p)
        for e, c in self.multiplier.items():
            p[e] = p.get(e, Fraction(0)) + eps * c
        return Piece(**{**self.__dict__, "p": {e: c for e, c in p.items() if c}})

    def describe(self) -> dict:
        """JSON-able description (exact strings) used in certificates and for comparison."""
        return {
            "id": self.id,
            "meaning": self.meaning,
            "variables": list(self.variables),
            "box": [[fraction_str(lo), fraction_str(hi)] for lo, hi in self.box],
            "polynomial": (poly_to_str(self.p, self.variables) if self.polynomial
                           else f"non-polynomial: {self.margin_text}"),
            "multiplier": poly_to_str(self.multiplier, self.variables),
            "constraints": [poly_to_str(g, self.variables) for g in self.constraints],
            "constraint_meanings": list(self.constraint_meanings),
            "a1": None if self.a1 is None else fraction_str(self.a1),
        }


@dataclass(frozen=True, kw_only=True)
class PieceSet:
    """All pieces of a configuration plus the tail data."""

    pieces: tuple[Piece, ...]
    b_max: Fraction
    h_law: Fraction
    h_star: Fraction
    rho_min: Fraction
    rho_max: Fraction
    b_lo: Fraction = Fraction(0)
    notes: tuple[str, ...] = field(default_factory=tuple)
    #: the robust condition's error variables ``(name, lo, hi)`` after ``(b, v, v1)``
    #: (docs/implementation.md); empty for the ideal loop
    error_box: tuple[tuple[str, Fraction, Fraction], ...] = ()


def rho_bounds(config) -> tuple[Fraction, Fraction]:
    """Exact lower/upper bounds of ``rho`` on the domain box (Bernstein enclosure per branch).

    A non-polynomial branch (``sqrt``) is bounded by exact rational interval arithmetic on a
    16 x 16 grid of sub-boxes (rigorous, if cruder): never by float sampling.
    """
    (vlo, vhi), (v1lo, v1hi) = config.domain.v, config.domain.v1
    lo, hi = None, None
    for br in config.rho.branches():
        if not br.is_polynomial:
            blo, bhi = _enclosure_bounds(br.expr, (vlo, vhi), (v1lo, v1hi))
            lo = blo if lo is None else min(lo, blo)
            hi = bhi if hi is None else max(hi, bhi)
            continue
        P = poly_from_sympy(br.expr, (V, V1))
        up = to_unit_box(P, [vlo, v1lo], [vhi, v1hi], poly_degrees(P, 2))
        Bc = bernstein_int(up)
        # Bernstein coefficients (scaled by positive factors per index) -> exact values:
        # recompute exactly with the true scaling: min/max of true coefficients
        from .bernstein import _bern_matrix_int

        L = 1
        for n in Bc.shape:
            L *= _bern_matrix_int(n - 1)[1]
        vals = [Fraction(x) / (L * up.scale) for x in Bc.flat]
        lo = min(vals) if lo is None else min(lo, min(vals))
        hi = max(vals) if hi is None else max(hi, max(vals))
    return lo, hi


def _enclosure_bounds(expr, vr, wr, n: int = 16) -> tuple[Fraction, Fraction]:
    """Bounds of ``expr`` at the points of ``vr x wr`` where it is defined, from rational
    enclosures of an ``n x n`` grid of sub-boxes.

    A sub-box where a ``sqrt`` argument reaches below 0 is bounded on its defined points (the
    argument cut to ``[0, hi]``), not skipped: the least value may lie there (next to where the
    argument is least). Only a sub-box where the expression is defined nowhere is left out; a
    sub-box with a division by a range through 0 is split (:data:`_SPLIT_DEPTH` times at most).
    """
    from ._interval import Interval
    from .enclosure import NowhereDefined, Undefined, enclose

    lo = hi = None
    todo = []
    for i in range(n):
        for j in range(n):
            todo.append((Interval(vr[0] + (vr[1] - vr[0]) * Fraction(i, n), vr[0] + (vr[1] - vr[0]) * Fraction(i + 1, n)),
                         Interval(wr[0] + (wr[1] - wr[0]) * Fraction(j, n), wr[0] + (wr[1] - wr[0]) * Fraction(j + 1, n)),
                         0))
    while todo:
        iv, iw, depth = todo.pop()
        try:
            e = enclose(expr, {V: iv, V1: iw}, defined_only=True)
        except NowhereDefined:
            continue  # no point of the sub-box has a value of this branch
        except Undefined:
            if depth >= _SPLIT_DEPTH:
                from controllers.errors import FormulaError

                raise FormulaError(f"rho branch {sympy.sstr(expr)[:60]}: no exact bound on the domain near "
                                   f"v = {fraction_str(iv.lo)}, v1 = {fraction_str(iw.lo)} (a division by a range "
                                   "through 0)") from None
            vm, wm = (iv.lo + iv.hi) / 2, (iw.lo + iw.hi) / 2
            todo.extend((a, b, depth + 1) for a in (Interval(iv.lo, vm), Interval(vm, iv.hi))
                        for b in (Interval(iw.lo, wm), Interval(wm, iw.hi)))
            continue
        lo = e.lo if lo is None else min(lo, e.lo)
        hi = e.hi if hi is None else max(hi, e.hi)
    if lo is None or hi is None:
        from controllers.errors import FormulaError

        raise FormulaError(f"rho branch {sympy.sstr(expr)[:60]}: no exact bound on the domain "
                           "(its sqrt argument is negative there)")
    return lo, hi


#: how often a sub-box of :func:`_enclosure_bounds` with a division by a range through 0 is split
_SPLIT_DEPTH = 6


def _axis_bound(g: sympy.Expr, variables: Sequence[sympy.Symbol]):
    """If ``g >= 0`` is ``c x + d >= 0`` in a single variable, return (index, 'lo'|'hi', value)."""
    free = g.free_symbols
    if len(free) != 1:
        return None
    (x,) = free
    if x not in variables:
        return None
    P = sympy.Poly(g, x)
    if P.degree() != 1:
        return None
    c, d = P.all_coeffs()
    c, d = Fraction(int(c.p), int(c.q)), Fraction(int(d.p), int(d.q))
    val = -d / c
    return variables.index(x), ("lo" if c > 0 else "hi"), val


def domain_box_constraints(config):
    """Region constraints from ``closing_max`` (``|v - v1| <= c``) in ``(v, v1)``."""
    cm = config.domain.closing_max
    if cm is None:
        return []
    c = rat(cm)
    return [(c - V + V1, f"closing speed v - v1 <= {fraction_str(cm)}"),
            (c + V - V1, f"opening speed v1 - v <= {fraction_str(cm)}")]


def _a1_words(a1: Fraction) -> str:
    if a1 < 0:
        return f"lead braking at a1 = {fraction_str(a1)} m/s^2"
    if a1 > 0:
        return f"lead accelerating at a1 = {fraction_str(a1)} m/s^2"
    return "lead at constant speed (a1 = 0)"


def _sat_regimes(limits, vlo: Fraction, vhi: Fraction, *, rat=rat, V=V):
    """Saturation regimes: (name, u_eff*multiplier builder, region builder, multiplier, v-range, words).

    The builders are written in ``+ - *`` only, so they serve the sympy pieces (``rat`` makes a
    sympy rational, ``V`` the symbol) and the exact ones (:class:`_ExactPoly` constants and
    ``v``) with the same formulas.
    """
    u_low, u_up = limits.u_low, limits.u_up
    pm = limits.power_per_mass
    v_p = limits.v_power
    regs = []
    if u_low is not None:
        regs.append(("brake-limit", lambda u: -rat(u_low), lambda u: [(-rat(u_low) - u, "u <= -u_low")],
                     1, (vlo, vhi), f"CCC braking at the limit u_eff = -u_low = -{fraction_str(u_low)} m/s^2"))

    def lower(u):
        return [] if u_low is None else [(u + rat(u_low), "u >= -u_low")]

    if pm is None:
        upper_lin = (lambda u: [] if u_up is None else [(rat(u_up) - u, "u <= u_up")])
        regs.append(("linear", lambda u: u, lambda u: lower(u) + upper_lin(u), 1, (vlo, vhi),
                     "CCC unsaturated"))
        if u_up is not None:
            regs.append(("accel-limit", lambda u: rat(u_up), lambda u: [(u - rat(u_up), "u >= u_up")],
                         1, (vlo, vhi), f"CCC at the acceleration limit u_up = {fraction_str(u_up)} m/s^2"))
    else:
        if u_up is not None and v_p > vlo:
            top = min(v_p, vhi)
            regs.append(("linear", lambda u: u,
                         lambda u: lower(u) + [(rat(u_up) - u, "u <= u_up")], 1, (vlo, top),
                         "CCC unsaturated (below the power-limit speed)"))
            regs.append(("accel-limit", lambda u: rat(u_up), lambda u: [(u - rat(u_up), "u >= u_up")],
                         1, (vlo, top), f"CCC at the acceleration limit u_up = {fraction_str(u_up)} m/s^2"))
        if v_p < vhi:
            bot = max(v_p, vlo)
            regs.append(("linear-power", lambda u: u,
                         lambda u: lower(u) + [(rat(pm) - V * u, "u <= P/(m_eff v)")], 1, (bot, vhi),
                         "CCC unsaturated (above the power-limit speed)"))
            # u_eff * v = P/m_eff: the margin is multiplied by v > 0 (v >= v_P > 0 on this piece)
            regs.append(("power-limit", lambda u: rat(pm),
                         lambda u: [(V * u - rat(pm), "u >= P/(m_eff v)")], V, (bot, vhi),
                         "CCC at the power limit u_eff = P/(m_eff v)"))
    return regs


def identically_zero(expr: sympy.Expr) -> bool:
    """Is ``expr`` (in ``v``, ``v1``) identically zero?

    A polynomial with rational coefficients is zero exactly when its coefficient map
    (:func:`verify.polynomial.poly_from_sympy`) is empty; anything else (a ``sqrt`` branch)
    asks ``sympy.simplify`` as before. The same answer for polynomials, without simplify's
    first call importing ``sympy.physics`` (0.2 s of every ``certify``).
    """
    try:
        return not poly_from_sympy(as_expr(expr), (V, V1))
    except Exception:  # noqa: BLE001 - not a plain polynomial: sympy decides, as before
        return sympy.simplify(expr) == 0


def lead_acceleration_ends(rv1: sympy.Expr, a1lo: Fraction, a1hi: Fraction) -> list[Fraction | None]:
    """The ends of ``a1`` a piece is checked at: the margin is affine in ``a1`` (both ends are
    exact); ``[None]`` when ``rho_v1 = 0`` (``a1`` does not enter), one end when the range is a point."""
    if a1lo == a1hi:
        return [a1lo]
    return [None] if identically_zero(rv1) else [a1lo, a1hi]


def build_pieces(config, *, b_lo: Fraction = Fraction(0)) -> PieceSet:
    """All pieces of the CBF condition for ``config`` (a :class:`verify.config.Config`).

    Parameters
    ----------
    b_lo : Fraction
        Lower end of ``b = h - rho`` [m], ``<= 0``. ``0`` (the claim on ``C ∩ D``); a tolerance
        claim ``m >= -eps`` is proven on ``b >= -eps/gamma`` so that the inflated set
        ``{b >= -eps/gamma}`` is the one that is invariant (its boundary is inside the pieces).

    A configuration whose ``[implementation]`` is not ideal gets the pieces of the robust
    condition instead (:func:`verify.robust.build_robust_pieces`, docs/implementation.md).
    """
    if b_lo > 0:
        raise ValueError("b_lo must be <= 0")
    if not config.implementation.is_ideal:
        # the robust condition of the implementation (docs/implementation.md)
        from .robust import build_robust_pieces

        return build_robust_pieces(config, b_lo=b_lo)
    dom, ccc, limits = config.domain, config.ccc, config.limits
    gamma = rat(config.gamma)
    (vlo, vhi), (v1lo, v1hi) = dom.v, dom.v1
    a1lo, a1hi = dom.a1
    notes: list[str] = []
    polynomial = all(br.is_polynomial for br in config.rho.branches())
    rho_min, rho_max = rho_bounds(config)
    if not polynomial:
        notes.append("rho has a non-polynomial branch (sqrt): its pieces are undecided unless falsified; "
                     "no prover of this tool accepts them")
    h_law = ccc.h_law_constant
    b_max = max(h_law - rho_min, Fraction(0))
    if b_max == 0:
        b_max = Fraction(1)
    h_star = max(h_law, rho_max)
    closing = domain_box_constraints(config)
    law = ccc_law_pieces(ccc)
    pieces: list[Piece] = []
    branches = config.rho.branches()
    compiled = [_compiled_branch(br, law, closing) for br in branches] if polynomial else []
    for ri, br in enumerate(branches):
        if compiled and compiled[ri] is not None:
            # exact coefficient maps composed once per branch (no sympy per piece)
            pieces += _exact_branch_pieces(ri, br, compiled[ri], law, limits, Fraction(config.gamma), a1lo, a1hi,
                                           b_lo, b_max, rho_min + b_lo >= 0, dom, len(branches))
            continue
        rho = br.expr
        rv, rv1 = sympy.diff(rho, V), sympy.diff(rho, V1)
        a1_ends = lead_acceleration_ends(rv1, a1lo, a1hi)
        rho_nonneg = rho_min + b_lo >= 0
        for li, lp in enumerate(law):
            u = sympy.expand(lp.expr.subs(H, rho + B))
            law_g = [(sympy.expand(g.subs(H, rho + B)), f"law region {lp.label}") for g in lp.region]
            for reg_name, ueff_of, region_of, mult, (rvlo, rvhi), reg_words in _sat_regimes(limits, vlo, vhi):
                ueff = ueff_of(u)
                region = ([(g, f"rho branch: {br.meaning}") for g in br.region] + law_g
                          + region_of(u) + closing)
                if not rho_nonneg:
                    region.append((sympy.expand(rho + B), "h = rho + b >= 0"))
                for a1 in a1_ends:
                    a1v = rat(a1) if a1 is not None else 0
                    # p = multiplier * m, with u_eff * multiplier given by the regime (no division)
                    p = sympy.expand(mult * ((V1 - V) - rv1 * a1v + gamma * B) - rv * ueff)
                    words = f"{lp.meaning}; {reg_words}; " + (
                        _a1_words(a1) if a1 is not None else "any lead acceleration (rho_v1 = 0)")
                    if len(branches) > 1:
                        words = f"rho branch '{br.meaning}'; " + words
                    pid = f"r{ri}/l{li}/{reg_name}/" + ("a1" if a1 is None else ("a1min" if a1 == a1lo else "a1max"))
                    pc = make_piece(pid, words, VARS3, [[b_lo, b_max], [rvlo, rvhi], [v1lo, v1hi]],
                                     p, as_expr(mult), region, a1, br.is_polynomial and polynomial)
                    if pc is not None:
                        pieces.append(pc)
        # face v = 0: the stopped truck does not reverse (u_eff = max(sat(u), 0))
        if vlo == 0:
            rho0 = rho.subs(V, 0)
            rv1_0 = rv1.subs(V, 0)
            for li, lp in enumerate(law):
                u0 = sympy.expand(lp.expr.subs(H, rho + B).subs(V, 0))
                region = ([(sympy.expand(g.subs(V, 0)), f"rho branch: {br.meaning}") for g in br.region]
                          + [(sympy.expand(g.subs(H, rho + B).subs(V, 0)), f"law region {lp.label}")
                             for g in lp.region]
                          + [(-u0, "u <= 0 (stopped truck holds still)")]
                          + [(sympy.expand(g.subs(V, 0)), w) for g, w in closing])
                if not rho_nonneg:
                    region.append((sympy.expand(rho0 + B), "h = rho + b >= 0"))
                for a1 in a1_ends:
                    a1v = rat(a1) if a1 is not None else 0
                    m0 = V1 - rv1_0 * a1v + gamma * B
                    words = (f"truck stopped (v = 0), CCC asks to brake so u_eff = 0; {lp.meaning}; "
                             + (_a1_words(a1) if a1 is not None else "any lead acceleration"))
                    pid = f"r{ri}/l{li}/stopped/" + ("a1" if a1 is None else ("a1min" if a1 == a1lo else "a1max"))
                    pc = make_piece(pid, words, VARS_FACE, [[b_lo, b_max], [v1lo, v1hi]],
                                     sympy.expand(m0), sympy.Integer(1), region, a1,
                                     br.is_polynomial and polynomial)
                    if pc is not None:
                        pieces.append(pc)
    return PieceSet(pieces=tuple(pieces), b_max=b_max, h_law=h_law, h_star=h_star,
                    rho_min=rho_min, rho_max=rho_max, b_lo=b_lo, notes=tuple(notes))


class _ExactPoly:
    """An exact polynomial (:data:`~verify.polynomial.Poly`) with ``+ - *`` (numbers are
    constants), so that the saturation regimes and the margin formula of
    :func:`build_pieces` are evaluated on coefficient maps instead of sympy expressions."""

    __slots__ = ("terms", "n")

    def __init__(self, terms: Poly, n: int):
        self.terms, self.n = terms, n

    def _lift(self, other) -> "_ExactPoly":
        if isinstance(other, _ExactPoly):
            return other
        c = other if type(other) is Fraction else Fraction(other)
        return _ExactPoly({(0,) * self.n: c} if c else {}, self.n)

    def __add__(self, other):
        return _ExactPoly(poly_add(self.terms, self._lift(other).terms), self.n)

    __radd__ = __add__

    def __neg__(self):
        return _ExactPoly({e: -c for e, c in self.terms.items()}, self.n)

    def __sub__(self, other):
        return _ExactPoly(_psub(self.terms, self._lift(other).terms), self.n)

    def __rsub__(self, other):
        return _ExactPoly(_psub(self._lift(other).terms, self.terms), self.n)

    def __mul__(self, other):
        return _ExactPoly(poly_mul(self.terms, self._lift(other).terms), self.n)

    __rmul__ = __mul__


def _psub(a: Poly, b: Poly) -> Poly:
    """``a - b``: the map of ``poly_add(a, -b)`` (same values, same term order) without
    negating the terms of ``b`` that cancel or merge."""
    out = dict(a)
    for e, c in b.items():
        o = out.get(e)
        if o is None:
            if c:
                out[e] = -c
            continue
        s = o - c
        if s:
            out[e] = s
        else:
            del out[e]
    return out


def _compiled_branch(br, law, closing):
    """The fixed polynomials of one ``rho`` branch, converted once (eq:cbf_condition's margin is
    composed from them): ``rho``, ``rho_v``, ``rho_v1`` in ``(b, v, v1)``, each law piece and its
    region with ``h = rho + b`` substituted, the branch region and the closing constraints.
    ``None`` when something is not a plain rational polynomial (the sympy path decides then)."""
    try:
        rho2 = poly_from_sympy(as_expr(br.expr), (V, V1))
        lift = {(0, *e): c for e, c in rho2.items()}
        h_sub = poly_add(lift, {(1, 0, 0): Fraction(1)})  # h = rho + b (b = h - rho)
        laws = []
        subst: dict = {}  # law pieces share region constraints (h >= h_go, ...): substituted once

        def at_h(g):
            hit = subst.get(g)
            if hit is None:
                hit = subst[g] = poly_substitute(poly_from_sympy(as_expr(g), (H, V, V1)), 0, h_sub)
            return hit

        for lp in law:
            laws.append((at_h(lp.expr), [at_h(g) for g in lp.region]))
        region = [{(0, *e): c for e, c in poly_from_sympy(as_expr(g), (V, V1)).items()} for g in br.region]
        cl = [(poly_from_sympy(as_expr(g), VARS3), w) for g, w in closing]
    except Exception:  # noqa: BLE001 - not a plain rational polynomial: the sympy path, as before
        return None
    return {"rho": h_sub, "rv": poly_diff(lift, 1), "rv1": poly_diff(lift, 2), "laws": laws,
            "region": region, "closing": cl}


def _exact_branch_pieces(ri, br, cb, law, limits, gamma, a1lo, a1hi, b_lo, b_max, rho_nonneg,
                         dom, n_branches) -> list[Piece]:
    """The pieces of one polynomial ``rho`` branch from its compiled polynomials: the same ids,
    boxes, polynomials, constraints and words as the sympy loop of :func:`build_pieces` (the
    polynomial identity is unique, so exact arithmetic on coefficient maps gives the same maps).

    eq:cbf_condition's margin times the multiplier is composed from parts shared by many
    pieces, each computed once per branch (issue 14): ``p = [mult ((v1 - v) + gamma b) -
    rho_v (u_eff mult)] - mult rho_v1 a1``; the bracket depends only on the multiplier and on
    ``u_eff`` (the law piece where ``u_eff = u``, else the saturation constant), the last term
    only on ``(mult, a1)``. The operations are those of the direct formula, in its order, so
    the maps are the same, term order included.
    """
    (vlo, vhi), (v1lo, v1hi) = dom.v, dom.v1
    P = lambda t: _ExactPoly(t, 3)  # noqa: E731
    one = P({(0, 0, 0): Fraction(1)})
    Bv, Vv, V1v = P({(1, 0, 0): Fraction(1)}), P({(0, 1, 0): Fraction(1)}), P({(0, 0, 1): Fraction(1)})
    rho, rv, rv1 = cb["rho"], P(cb["rv"]), P(cb["rv1"])
    a1_ends = [a1lo] if a1lo == a1hi else ([None] if not cb["rv1"] else [a1lo, a1hi])
    branch_region = [(g, f"rho branch: {br.meaning}") for g in cb["region"]]
    def const(q):
        return P({(0, 0, 0): q if type(q) is Fraction else Fraction(q)} if q else {})

    regimes = _sat_regimes(limits, vlo, vhi, rat=const, V=Vv)
    out: list[Piece] = []
    axis_memo: dict = {}  # constraint maps shared by many pieces are classified once
    x0 = (V1v - Vv) + Bv * gamma
    base_memo: dict = {}  # (multiplier, u_eff) -> mult ((v1 - v) + gamma b) - rho_v (u_eff mult)
    a1_memo: dict = {}  # (multiplier, a1) -> mult rho_v1 a1

    def margin(mkey, mult, ukey, ueff, a1):
        # p = [mult ((v1 - v) + gamma b) - rho_v u_eff] - mult rho_v1 a1, the formula of the
        # sympy loop with the same operations in the same order (same map, same term order)
        base = base_memo.get((mkey, ukey))
        if base is None:
            base = base_memo[(mkey, ukey)] = _psub((mult * x0).terms, (rv * ueff).terms)
        if a1 is None or not a1:
            return base
        t = a1_memo.get((mkey, a1))
        if t is None:
            t = a1_memo[(mkey, a1)] = ((mult * rv1) * a1).terms
        return _psub(base, t)

    # the region of a piece is [branch, law piece] + [regime] + [closing, h >= 0]: the first and
    # last parts are classified once per law piece (same bounds and constraints, see
    # _classify_region)
    tail = _classify_region(cb["closing"] + ([] if rho_nonneg else [(rho, "h = rho + b >= 0")]), 3, axis_memo)
    for li, (lp, (u_t, law_gs)) in enumerate(zip(law, cb["laws"])):
        u = P(u_t)
        head = _classify_region(branch_region + [(g, f"law region {lp.label}") for g in law_gs], 3, axis_memo)
        for reg_name, ueff_of, region_of, mult, (rvlo, rvhi), reg_words in regimes:
            ueff = ueff_of(u)
            mid = _classify_region([(g.terms, w) for g, w in region_of(u)], 3, axis_memo)
            mkey = "1" if mult == 1 else "v"
            mult = one if mult == 1 else mult
            # u_eff = u (law dependent) or a constant of the regime (law independent)
            ukey = li if ueff is u else tuple(sorted(ueff.terms.items()))
            reg = _combine_region([[b_lo, b_max], [rvlo, rvhi], [v1lo, v1hi]], [head, mid, tail])
            if reg is None:
                continue
            for a1 in a1_ends:
                p = margin(mkey, mult, ukey, ueff, a1)
                words = f"{lp.meaning}; {reg_words}; " + (
                    _a1_words(a1) if a1 is not None else "any lead acceleration (rho_v1 = 0)")
                if n_branches > 1:
                    words = f"rho branch '{br.meaning}'; " + words
                pid = f"r{ri}/l{li}/{reg_name}/" + ("a1" if a1 is None else ("a1min" if a1 == a1lo else "a1max"))
                out.append(_polys_piece(pid, words, VARS3, reg, p, mult.terms, a1))
    if vlo == 0:
        # face v = 0: the stopped truck does not reverse (u_eff = max(sat(u), 0))
        at0 = lambda t: poly_drop_variable(t, 1)  # noqa: E731 - v = 0, (b, v, v1) -> (b, v1)
        rv1_0 = at0(cb["rv1"])
        closing0 = [(at0(g), w) for g, w in cb["closing"]]
        region0 = [(at0(g), f"rho branch: {br.meaning}") for g in cb["region"]]
        rho0 = at0(rho)
        m0_memo: dict = {}
        for li, (lp, (u_t, law_gs)) in enumerate(zip(law, cb["laws"])):
            u0 = at0(u_t)
            region = (region0
                      + [(at0(g), f"law region {lp.label}") for g in law_gs]
                      + [({e: -c for e, c in u0.items()}, "u <= 0 (stopped truck holds still)")]
                      + closing0)
            if not rho_nonneg:
                region.append((rho0, "h = rho + b >= 0"))
            reg = _region_from_polys([[b_lo, b_max], [v1lo, v1hi]], region, 2, memo=axis_memo)
            if reg is None:
                continue
            for a1 in a1_ends:
                m0 = m0_memo.get(a1)
                if m0 is None:
                    a1v = a1 if a1 is not None else 0
                    m0 = m0_memo[a1] = poly_add(
                        poly_add({(0, 1): Fraction(1)}, {e: -c * a1v for e, c in rv1_0.items() if c * a1v}),
                        {(1, 0): Fraction(gamma)} if gamma else {})
                words = (f"truck stopped (v = 0), CCC asks to brake so u_eff = 0; {lp.meaning}; "
                         + (_a1_words(a1) if a1 is not None else "any lead acceleration"))
                pid = f"r{ri}/l{li}/stopped/" + ("a1" if a1 is None else ("a1min" if a1 == a1lo else "a1max"))
                out.append(_polys_piece(pid, words, VARS_FACE, reg, m0, {(0, 0): Fraction(1)}, a1))
    return out


def piece_from_polys(pid, words, variables, box, p: Poly, mult: Poly, region, a1, *,
                     memo: dict | None = None) -> Piece | None:
    """:func:`make_piece` for a polynomial piece whose data are already exact coefficient maps
    (``region`` a list of ``(Poly, words)``): the same constant / axis-aligned / duplicate
    handling of the constraints, without sympy.

    ``memo`` (optional, keyed by the constraint object, which must stay alive and unchanged
    while the memo is used) keeps the classification of constraints shared by many pieces.
    """
    reg = _region_from_polys(box, region, len(variables), memo=memo)
    return None if reg is None else _polys_piece(pid, words, variables, reg, p, mult, a1)


def _polys_piece(pid, words, variables, reg, p: Poly, mult: Poly, a1) -> Piece:
    box, constraints, meanings = reg
    return Piece(id=pid, meaning=words, variables=_names(variables), box=box, p=dict(p),
                 multiplier=dict(mult), constraints=constraints, constraint_meanings=meanings,
                 a1=a1, polynomial=True)


def _region_from_polys(box, region, n: int, *, memo: dict | None = None):
    """The region part of :func:`piece_from_polys`: ``(box, constraints, meanings)`` after the
    constant / axis-aligned / duplicate handling, or ``None`` when the region is empty or a
    face a neighbour covers. Pieces that differ only in ``a1`` share one region (issue 14)."""
    return _combine_region(box, [_classify_region(region, n, memo)])


def _classify_region(region, n: int, memo: dict | None):
    """Classify the constraints of one part of a region: ``None`` if one is a negative constant
    (the region is empty), else ``(lo, hi, kept)`` with the per-axis bounds of its axis-aligned
    constraints (``None``: no bound) and the other constraints ``(g, words, key)`` in order.

    A region split into parts is classified part by part: every constraint is classified on
    its own, bounds combine by ``max``/``min`` and duplicates are dropped after concatenation
    (:func:`_combine_region`), so the parts' result is that of the whole list."""
    lo: list = [None] * n
    hi: list = [None] * n
    zero = (0,) * n
    kept: list[tuple[Poly, str, object]] = []
    for gp, w in region:
        hit = None if memo is None else memo.get(id(gp))
        if hit is None or hit[0] is not gp:
            const = all(not any(e) for e in gp)
            ab = None if const else _axis_bound_poly(gp)
            # equal maps have equal keys (exponents with normalised numerators and denominators:
            # hashing those integers is cheaper than hashing Fractions)
            key = None if const or ab is not None else tuple(sorted(
                (e, c.numerator, c.denominator) for e, c in gp.items()))
            hit = (gp, const, gp.get(zero, 0) < 0 if const else None, ab, key)
            if memo is not None:
                memo[id(gp)] = hit
        _, const, negative, ab, key = hit
        if const:  # a constant
            if negative:
                return None  # empty region
            continue
        if ab is not None:
            i, side, val = ab
            if side == "lo":
                lo[i] = val if lo[i] is None or val > lo[i] else lo[i]
            else:
                hi[i] = val if hi[i] is None or val < hi[i] else hi[i]
            continue
        kept.append((gp, w, key))
    return lo, hi, kept


def _combine_region(box, parts):
    """``(box, constraints, meanings)`` of a region from its classified parts (in order), or
    ``None`` when it is empty or has zero width along an axis (see the module docstring)."""
    lo = [b[0] for b in box]
    hi = [b[1] for b in box]
    for part in parts:
        if part is None:
            return None
        plo, phi, _ = part
        for i, x in enumerate(plo):
            if x is not None and x > lo[i]:
                lo[i] = x
        for i, x in enumerate(phi):
            if x is not None and x < hi[i]:
                hi[i] = x
    for a, b in zip(lo, hi):
        if a >= b:  # empty, or a face covered by a neighbour (see module docstring)
            return None
    seen, cons, words = set(), [], []
    for part in parts:
        for gp, w, key in part[2]:
            if key not in seen:
                seen.add(key)
                cons.append(gp)
                words.append(w)
    return tuple(zip(lo, hi)), tuple(cons), tuple(words)


@lru_cache(maxsize=64)
def _names(variables: tuple) -> tuple[str, ...]:
    """The variables' names (printing sympy symbols is slow; the same few tuples recur)."""
    return tuple(str(x) for x in variables)


def _tighten_box(box: list[list[Fraction]], ab: tuple[int, str, Fraction]) -> None:
    """Apply an axis-aligned constraint ``(axis, "lo" | "hi", value)`` to ``box`` in place."""
    i, side, val = ab
    if side == "lo":
        box[i][0] = max(box[i][0], val)
    else:
        box[i][1] = min(box[i][1], val)


def make_piece(pid, words, variables, box, p, mult, region, a1, polynomial) -> Piece | None:
    """One piece ``p >= 0`` on ``box ∩ {g >= 0}`` from sympy data (``None`` if its region is empty
    or a face a neighbour covers); axis-aligned linear constraints become box bounds.

    Every polynomial is converted once to exact coefficients (:func:`poly_from_sympy`, memoised)
    and the constant / axis-aligned tests read those coefficients; a constraint that is not a
    polynomial in ``variables`` (a ``sqrt`` branch region) keeps the sympy tests.
    """
    box = [list(x) for x in box]
    cons: list[tuple[sympy.Expr, Poly | None, str]] = []
    n = len(variables)
    for g, w in region:
        gp = _poly_or_none(g, variables)
        if gp is None:
            g = sympy.expand(g)
            if g.is_number:
                if g < 0:
                    return None  # empty region
                continue
            ab = _axis_bound(g, variables)
        else:
            if all(not any(e) for e in gp):  # a constant
                if gp.get((0,) * n, 0) < 0:
                    return None  # empty region
                continue
            ab = _axis_bound_poly(gp)
        if ab is not None:
            _tighten_box(box, ab)
            continue
        cons.append((g, gp, w))
    for lo, hi in box:
        if lo >= hi:  # empty, or a face covered by a neighbour (see module docstring)
            return None
    if not polynomial:
        # no polynomial to prove: the piece states its margin and is undecided unless falsified
        return Piece(id=pid, meaning=words, variables=tuple(str(x) for x in variables),
                     box=tuple((lo, hi) for lo, hi in box), p={}, multiplier={(0,) * len(variables): Fraction(1)},
                     constraints=(), constraint_meanings=tuple(w for _, _, w in cons), a1=a1, polynomial=False,
                     margin_text=sympy.sstr(sympy.expand(p)) + (
                         "  on  " + ", ".join(f"{sympy.sstr(sympy.expand(g))} >= 0" for g, _, _ in cons)
                         if cons else ""))
    # drop duplicate constraints (compared as exact coefficient maps)
    seen, uniq = set(), []
    for g, gp, w in cons:
        if gp is None:
            gp = poly_from_sympy(g, variables)  # not a polynomial: raises as before
        key = tuple(sorted(gp.items()))
        if key not in seen:
            seen.add(key)
            uniq.append((gp, w))
    return Piece(id=pid, meaning=words, variables=tuple(str(x) for x in variables),
                 box=tuple((lo, hi) for lo, hi in box),
                 p=poly_from_sympy(p, variables), multiplier=poly_from_sympy(mult, variables),
                 constraints=tuple(g for g, _ in uniq),
                 constraint_meanings=tuple(w for _, w in uniq), a1=a1, polynomial=True)


def _poly_or_none(g, variables) -> Poly | None:
    """Exact coefficients of ``g`` if it is a polynomial in ``variables`` with rational
    coefficients, else ``None`` (the caller then uses the sympy tests)."""
    try:
        return poly_from_sympy(as_expr(g), variables)
    except Exception:  # noqa: BLE001 - any failure means "not a plain polynomial": the sympy path decides
        return None


def _axis_bound_poly(gp: Poly):
    """:func:`_axis_bound` on exact coefficients: ``c x_i + d`` with ``c != 0`` -> (i, side, -d/c)."""
    if len(gp) > 2:  # c x_i + d has at most two terms
        return None
    axis = None
    for e in gp:
        nz = [i for i, k in enumerate(e) if k]
        if not nz:
            continue
        if len(nz) != 1:
            return None
        if axis is None:
            axis = nz[0]
        elif axis != nz[0]:
            return None
    if axis is None:
        return None
    one = tuple(1 if i == axis else 0 for i in range(len(next(iter(gp)))))
    if any(e[axis] > 1 for e in gp) or one not in gp:
        return None
    c = gp[one]
    d = gp.get((0,) * len(one), Fraction(0))
    return axis, ("lo" if c > 0 else "hi"), -d / c
