"""Assumption 1 (``ass:rho``): ``d rho / dv > 0`` strictly on the domain.

For every branch of the critical distance (``rho.branches()``, each a polynomial on the
closure of its region), in this order:

1. **symbolic** -- the branch is rebuilt with the model's parameters as sympy symbols
   carrying the signs of their values (``tau > 0``), ``v = v_lo + t``, ``v1 = v1_lo + s``
   with ``t, s >= 0``, and sympy's assumption system must decide ``rho_v > 0``: then the
   claim holds for every parameter value of those signs.
2. **exact** -- the same with the numbers of the file, on the box tightened by the
   branch's one-variable linear region constraints (``v >= a_e tau``) from each corner:
   all coefficients of ``rho_v(corner +- t, corner +- s)`` ``>= 0`` and the constant ``> 0``.
3. **refutation** -- exact rational points (box vertices, a grid, the branch boundaries)
   inside the domain and the branch's region where ``rho_v <= 0``, confirmed with
   ``rho.exact``.
4. **branch-and-bound** -- exact rational interval bounds (centred and corner forms of
   the polynomial) on sub-boxes; boxes outside the region (some constraint's upper bound
   ``< 0``) are skipped; every remaining box needs lower bound ``> 0``. Candidate points of
   undecided boxes are tried as counterexamples. Bounded effort: UNKNOWN when exhausted.

Floating point is never used as proof. A non-polynomial branch (``sqrt``) can only be
refuted by exact evaluation at rational points; otherwise it is UNKNOWN.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, fields
from fractions import Fraction
from math import lcm
from typing import Callable

import sympy

from controllers.errors import CbfcertError
from controllers.exact import fraction_str
from controllers.symbols import as_expr, rational, v as V_SYM, v1 as V1_SYM
from rho_models.base import AbstractRhoModel, RhoBranch

from ._interval import (
    Box,
    IPoly,
    Interval,
    ipoly_bounder,
    ipoly_from_sympy,
    ipoly_is_exact,
    ipoly_shift_exact,
    tighten_linear,
)
from .domain import Domain
from .polynomial import sign_values

__all__ = ["Assumption1Verdict", "Assumption1Result", "check_assumption1"]

#: branch-and-bound effort per branch (boxes examined), and the depth limit per box
MAX_BOXES = 20000
MAX_DEPTH = 40
GRID = 16  # refutation grid: (GRID + 1)^2 points per branch


class Assumption1Verdict(enum.Enum):
    """Outcome of the Assumption 1 check."""

    PROVEN = "proven"  #: rho_v > 0 on the whole domain, by an exact argument
    REFUTED = "refuted"  #: an exact rational point in the domain with rho_v <= 0
    UNKNOWN = "unknown"  #: neither within the effort bound (or a non-polynomial branch)


@dataclass(frozen=True, kw_only=True)
class Assumption1Result:
    """Result of :func:`check_assumption1`.

    Attributes
    ----------
    verdict : Assumption1Verdict
    method : str
        How the verdict was reached, per branch.
    derivative : str
        sympy text of ``d rho / dv`` (``Piecewise`` over the branches) [s].
    counterexample : tuple of Fraction or None
        ``(v, v1, rho_v)`` [m/s, m/s, s] with ``rho_v <= 0``, for REFUTED.
    failing_region : str or None
        The branch and speed region of the counterexample in words, for REFUTED.
    """

    verdict: Assumption1Verdict
    method: str
    derivative: str
    counterexample: tuple[Fraction, Fraction, Fraction] | None = None
    failing_region: str | None = None

    def to_dict(self) -> dict[str, object]:
        """JSON-able form, exact numbers as strings (``"63/2"``)."""
        ce = None
        if self.counterexample is not None:
            cv, cv1, val = self.counterexample
            ce = {"v": fraction_str(cv), "v1": fraction_str(cv1), "value": fraction_str(val)}
        return {"verdict": self.verdict.value, "method": self.method,
                "derivative": self.derivative, "counterexample": ce,
                "failing_region": self.failing_region}


# ---------------------------------------------------------------------------------------
_rat = rational  # Fraction -> sympy.Rational, exactly


def _derivative_text(brs: list[RhoBranch]) -> str:
    if len(brs) == 1:
        return sympy.sstr(sympy.simplify(brs[0].rho_v()))
    pieces = []
    for br in brs:
        cond = sympy.And(*[g >= 0 for g in br.region]) if br.region else sympy.true
        pieces.append((sympy.expand(br.rho_v()), cond))
    return sympy.sstr(sympy.Piecewise(*pieces, evaluate=False))


def _symbolic_branches(rho: AbstractRhoModel) -> tuple[list[RhoBranch], dict, list[str]] | None:
    """The model's branches with its rational parameters as signed symbols, or ``None``.

    Built on a bare instance (no ``__post_init__``) so nothing numeric is cached; any
    failure (a branch that compares parameters, say) just means "not easy" -> ``None``.
    """
    cls = type(rho)
    obj = object.__new__(cls)
    values: dict[sympy.Symbol, sympy.Rational] = {}
    signs: list[str] = []
    for f in fields(rho):
        val = getattr(rho, f.name)
        if isinstance(val, Fraction) and f.name not in ("v", "v1", "t", "s"):
            if val > 0:
                sym = sympy.Symbol(f.name, positive=True)
                signs.append(f"{f.name} > 0")
            elif val < 0:
                sym = sympy.Symbol(f.name, negative=True)
                signs.append(f"{f.name} < 0")
            else:
                sym = sympy.Integer(0)
            if isinstance(sym, sympy.Symbol):
                values[sym] = _rat(val)
            object.__setattr__(obj, f.name, sym)
        else:
            object.__setattr__(obj, f.name, val)
    if not values:
        return None
    try:
        brs = obj.branches()
        numeric = rho.branches()
        if len(brs) != len(numeric):
            return None
        for bs, bn in zip(brs, numeric):
            if sympy.expand(as_expr(bs.expr).subs(values) - bn.expr) != 0:
                return None
    except Exception:  # noqa: BLE001 - "where that is easy": anything else falls back
        return None
    return brs, values, signs


def _signed_corner_proof(d: IPoly, box: Box) -> str | None:
    """Exact: from some corner of ``box``, ``d(corner +- t, corner +- s)`` has constant > 0
    and all coefficients >= 0 for ``t, s >= 0`` (so ``d > 0`` on the quadrant containing the box)."""
    if not ipoly_is_exact(d):
        return None
    for cx, sx in ((box.v[0], 1), (box.v[1], -1)):
        for cy, sy in ((box.v1[0], 1), (box.v1[1], -1)):
            q = ipoly_shift_exact(d, cx, cy, sx, sy)
            const = q.get((0, 0), Interval.point(0)).lo
            if const > 0 and all(c.lo >= 0 for k, c in q.items()):
                return (f"v {'>=' if sx > 0 else '<='} {fraction_str(cx)}, "
                        f"v1 {'>=' if sy > 0 else '<='} {fraction_str(cy)}")
    return None


def _tightened(box: Box, cons: list[IPoly]) -> Box | None:
    """Shrink the box with one-variable linear constraints ``c x + k >= 0``; ``None`` if empty."""
    zero = Interval.point(0)
    linear = ((g.get((1, 0), zero).lo, g.get((0, 1), zero).lo, g.get((0, 0), zero).lo)
              for g in cons if ipoly_is_exact(g) and not any(i + j > 1 for (i, j) in g))
    out = tighten_linear(box.v, box.v1, linear)
    return None if out is None else Box(*out)


def _sign_region(cv: Fraction, cv1: Fraction) -> str:
    if cv < cv1:
        words = "where the lead is faster than the truck (v < v1)"
    elif cv > cv1:
        words = "where the truck is faster than the lead (v > v1)"
    else:
        words = "where both drive at the same speed (v = v1)"
    if cv == 0:
        words += ", with the truck at standstill (v = 0)"
    return words


@dataclass
class _Branch:
    index: int
    br: RhoBranch
    d_expr: sympy.Expr
    d: IPoly | None  # derivative polynomial (None: not polynomial)
    cons: list[IPoly]  # polynomial region + domain constraints g >= 0
    other_cons: list[sympy.Expr]  # non-polynomial region constraints (membership only)

    def label(self) -> str:
        return self.br.meaning or f"branch {self.index + 1}: rho = {sympy.sstr(self.br.expr)}"


class _Refuted(Exception):
    def __init__(self, point: tuple[Fraction, Fraction, Fraction]) -> None:
        self.point = point


def check_assumption1(rho: AbstractRhoModel, domain: Domain) -> Assumption1Result:
    """Decide Assumption 1, ``d rho/dv > 0`` on ``v in domain.v``, ``v1 in domain.v1``.

    With ``domain.closing_max`` set, only ``|v - v1| <= closing_max`` is considered.

    Parameters
    ----------
    rho : AbstractRhoModel
        The critical distance [m].
    domain : Domain
        Speed ranges [m/s].

    Returns
    -------
    Assumption1Result
        PROVEN with an exact argument, REFUTED with an exact counterexample (re-checked
        with ``rho.exact``), or UNKNOWN.
    """
    brs = rho.branches()
    derivative = _derivative_text(brs)
    box = Box(domain.v, domain.v1)
    dom_cons: list[IPoly] = []
    if domain.closing_max is not None:
        c = domain.closing_max
        dom_cons = [ipoly_from_sympy(_rat(c) - V_SYM + V1_SYM),
                    ipoly_from_sympy(_rat(c) + V_SYM - V1_SYM)]  # type: ignore[list-item]

    branches: list[_Branch] = []
    for i, br in enumerate(brs):
        d_expr = sympy.expand(br.rho_v())
        cons, other = list(dom_cons), []
        for g in br.region:
            gp = ipoly_from_sympy(g)
            if gp is None:
                other.append(g)
            else:
                cons.append(gp)
        branches.append(_Branch(i, br, d_expr, ipoly_from_sympy(d_expr), cons, other))

    # exact signs in integer arithmetic (verify.polynomial.sign_values), each polynomial scaled
    # once, each point's signs computed once per branch: the same decisions as
    # ipoly_eval_exact(...) >= 0 / > 0 (issue 14). Per branch: the exact constraints, then rho_v.
    exact_region = {b.index: not b.other_cons and all(ipoly_is_exact(g) for g in b.cons) for b in branches}
    exact_cons = {b.index: [_exact_poly(g) for g in b.cons if ipoly_is_exact(g)] for b in branches}
    d_exact = {b.index: b.d is not None and ipoly_is_exact(b.d) for b in branches}
    oracles = {b.index: sign_values(exact_cons[b.index] + ([_exact_poly(b.d)] if d_exact[b.index] else []), 2)
               for b in branches}
    point_signs: dict = {b.index: {} for b in branches}

    def signs_at(b: _Branch, pv: Fraction, pv1: Fraction):
        memo = point_signs[b.index]
        key = _pair_key(pv, pv1)
        hit = memo.get(key)
        if hit is None:
            hit = memo[key] = oracles[b.index]((pv, pv1))
        return hit

    def in_region(b: _Branch, pv: Fraction, pv1: Fraction) -> bool:
        if not domain.contains(pv, pv1):
            return False
        if not exact_region[b.index]:
            return b.br.contains(pv, pv1)  # sympy: exact for algebraic constants
        sign = signs_at(b, pv, pv1)
        return all(sign(k) >= 0 for k in range(len(b.cons)))

    cleared: set[tuple[int, int, int, int, int]] = set()

    def try_point(b: _Branch, pv: Fraction, pv1: Fraction) -> None:
        """Raise _Refuted if (pv, pv1) is a confirmed counterexample on branch b.

        A point that did not refute is remembered (``cleared``): the branch-and-bound tries the
        centre and the vertices of every undecided box, and neighbouring boxes share vertices.
        The test is deterministic, so skipping a repeat changes nothing but the time.
        """
        key = (b.index, *_pair_key(pv, pv1))
        if key in cleared:
            return
        _try_point(b, pv, pv1)
        cleared.add(key)

    def _try_point(b: _Branch, pv: Fraction, pv1: Fraction) -> None:
        if not in_region(b, pv, pv1):
            return
        if d_exact[b.index]:
            if signs_at(b, pv, pv1)(len(exact_cons[b.index])) > 0:
                return
        else:
            # non-polynomial (sqrt): the sign of rho_v decided exactly by rigorous enclosure
            from .enclosure import Undefined, decide_sign

            try:
                sign, enc = decide_sign(b.d_expr, pv, pv1)
            except (Undefined, TypeError):
                return
            if sign is None or sign > 0:
                return
            raise _Refuted((pv, pv1, enc.hi))
        try:  # confirm with the model's own exact evaluation (first branch containing it)
            _, rv, _ = rho.exact(pv, pv1)
        except CbfcertError:
            return
        if rv <= 0:
            raise _Refuted((pv, pv1, rv))

    def candidates(b: _Branch) -> list[tuple[Fraction, Fraction]]:
        (vlo, vhi), (wlo, whi) = domain.v, domain.v1
        pts = [(a, c) for a in (vlo, vhi) for c in (wlo, whi)]
        # the grid values are the same for every row and column: computed once
        gv = [vlo + (vhi - vlo) * k / GRID for k in range(GRID + 1)]
        gw = [wlo + (whi - wlo) * m / GRID for m in range(GRID + 1)]
        for x in gv:
            for w in gw:
                pts.append((x, w))
        # on branch boundaries: linear constraints solved for one variable on the grid
        for g in b.cons:
            if not ipoly_is_exact(g) or any(i + j > 1 for (i, j) in g):
                continue
            c_v = g.get((1, 0), Interval.point(0)).lo
            c_w = g.get((0, 1), Interval.point(0)).lo
            k0 = g.get((0, 0), Interval.point(0)).lo
            for k in range(GRID + 1):
                if c_v != 0:
                    w = gw[k]
                    pts.append((-(k0 + c_w * w) / c_v, w))
                if c_w != 0:
                    x = gv[k]
                    pts.append((x, -(k0 + c_v * x) / c_w))
        # points strictly inside the region first: a kink point may belong to a neighbour
        n_exact = len(exact_cons[b.index])

        def strictly_inside(p: tuple[Fraction, Fraction]) -> bool:
            sign = signs_at(b, *p)
            return all(sign(k) > 0 for k in range(n_exact))

        # first occurrences of equal points, as dict.fromkeys keeps them (keyed by the
        # normalised numerators and denominators: no Fraction hashing)
        seen: set = set()
        uniq = []
        for p in pts:
            key = _pair_key(*p)
            if key not in seen:
                seen.add(key)
                uniq.append(p)
        return sorted(uniq, key=lambda p: not strictly_inside(p))

    sym = _symbolic_branches(rho)
    notes: list[str] = []
    undecided = False
    try:
        for b in branches:
            name = f"branch {b.index + 1}" + (f" ({b.br.meaning})" if b.br.meaning else "")
            # 1. symbolic, all parameter values of the same signs
            if sym is not None:
                sbrs, _values, signs = sym
                t, s = sympy.symbols("t s", nonnegative=True)
                ds = sympy.diff(as_expr(sbrs[b.index].expr), V_SYM)
                shifted = sympy.expand(ds.subs({V_SYM: _rat(domain.v[0]) + t,
                                                V1_SYM: _rat(domain.v1[0]) + s}))
                if shifted.is_positive:
                    cond = ", ".join(signs + [f"v >= {fraction_str(domain.v[0])}",
                                              f"v1 >= {fraction_str(domain.v1[0])}"])
                    notes.append(f"{name}: symbolic: rho_v = {sympy.sstr(ds)} > 0 for {cond}")
                    continue
            if b.d is None:
                for pv, pv1 in candidates(b):
                    try_point(b, pv, pv1)
                from .rho_domain import positive_on

                cons = list(b.br.region) + [g for g in _domain_exprs(domain)]
                if positive_on(b.d_expr, cons, (tuple(domain.v), tuple(domain.v1)), strict=True):
                    notes.append(f"{name}: interval branch-and-bound: exact rational interval bounds (with "
                                 f"rigorous sqrt enclosures) give rho_v = {sympy.sstr(b.d_expr)} > 0 on the "
                                 "branch region within D")
                    continue
                notes.append(f"{name}: unknown: rho_v = {sympy.sstr(b.d_expr)} is not a polynomial; exact "
                             "interval bounds did not decide its sign within the effort bound, and exact "
                             "sampling found no counterexample")
                undecided = True
                continue
            # 2. exact corner proof on the tightened box
            tbox = _tightened(box, b.cons)
            if tbox is None:
                notes.append(f"{name}: not active on the domain")
                continue
            corner = _signed_corner_proof(b.d, tbox)
            if corner is not None:
                notes.append(f"{name}: exact: rho_v = {sympy.sstr(b.d_expr)} > 0 for "
                             f"{corner} (positive constant, nonnegative coefficients)")
                continue
            # 3. refutation by exact points
            for pv, pv1 in candidates(b):
                try_point(b, pv, pv1)
            # 4. branch-and-bound
            outcome = _branch_and_bound(b, tbox, try_point)
            notes.append(f"{name}: {outcome[1]}")
            undecided = undecided or not outcome[0]
    except _Refuted as ref:
        cv, cv1, val = ref.point
        # the branch actually used at the point (the model's first branch containing it)
        used = next((x for x in branches if x.br.contains(cv, cv1)), None)
        label = used.label() if used is not None else "rho"
        region = f"{label}, {_sign_region(cv, cv1)}"
        method = (f"exact evaluation: rho_v(v={fraction_str(cv)}, v1={fraction_str(cv1)}) = "
                  f"{fraction_str(val)} <= 0" + ("; " + "; ".join(notes) if notes else ""))
        return Assumption1Result(verdict=Assumption1Verdict.REFUTED, method=method,
                                 derivative=derivative, counterexample=ref.point,
                                 failing_region=region)
    verdict = Assumption1Verdict.UNKNOWN if undecided else Assumption1Verdict.PROVEN
    return Assumption1Result(verdict=verdict, method="; ".join(notes), derivative=derivative)


def _exact_poly(g: IPoly) -> dict[tuple[int, int], Fraction]:
    """The rational coefficients of an exact interval polynomial (:func:`ipoly_is_exact`)."""
    return {e: c.lo for e, c in g.items()}


def _pair_key(pv, pv1) -> tuple[int, int, int, int]:
    """Equal rationals give equal keys (``Fraction`` and ``int`` are normalised)."""
    return pv.numerator, pv.denominator, pv1.numerator, pv1.denominator


def _domain_exprs(domain) -> list[sympy.Expr]:
    (vlo, vhi), (wlo, whi) = domain.v, domain.v1
    out = [V_SYM - _rat(vlo), _rat(vhi) - V_SYM, V1_SYM - _rat(wlo), _rat(whi) - V1_SYM]
    if domain.closing_max is not None:
        c = _rat(domain.closing_max)
        out += [c - V_SYM + V1_SYM, c + V_SYM - V1_SYM]
    return out


def _upper_below_zero(g: IPoly) -> Callable[[Box], bool]:
    """``box -> ipoly_bounder(g)(box).hi < 0`` (the box is outside ``g >= 0``).

    For an affine ``g = c00 + c10 v + c01 v1`` with rational coefficients the bound is its
    exact maximum (verify/_interval.py ``ipoly_bounder``), taken at the corner the signs of
    ``c10``, ``c01`` pick; only its sign matters, decided in integers (no ``Fraction``)."""
    if all(i + j <= 1 for i, j in g) and ipoly_is_exact(g):
        zero = Fraction(0)
        c00 = g[(0, 0)].lo if (0, 0) in g else zero
        c10 = g[(1, 0)].lo if (1, 0) in g else zero
        c01 = g[(0, 1)].lo if (0, 1) in g else zero
        iv = 1 if c10 > 0 else 0
        iw = 1 if c01 > 0 else 0
        # in integers: times L (the coefficients' common denominator) and the corner's positive
        # denominators, the sign of c00 + c10 x + c01 y is that of an integer sum
        L = lcm(c00.denominator, c10.denominator, c01.denominator)
        n00, n10, n01 = (c.numerator * (L // c.denominator) for c in (c00, c10, c01))

        def affine(box: Box) -> bool:
            x, y = box.v[iv], box.v1[iw]
            xd, yd = x.denominator, y.denominator
            return n00 * xd * yd + n10 * x.numerator * yd + n01 * y.numerator * xd < 0

        return affine
    bound = ipoly_bounder(g)
    return lambda box: bound(box).hi < 0


def _branch_and_bound(b: _Branch, box: Box,
                      try_point: Callable[[_Branch, Fraction, Fraction], None]
                      ) -> tuple[bool, str]:
    """Prove ``rho_v > 0`` on the branch region within ``box`` by exact interval bounds."""
    assert b.d is not None
    scale = (max(box.v[1] - box.v[0], Fraction(1, 10 ** 9)),
             max(box.v1[1] - box.v1[0], Fraction(1, 10 ** 9)))
    stack: list[tuple[Box, int]] = [(box, 0)]
    proved = skipped = examined = 0
    # each polynomial specialised once (same bounds as ipoly_bounds, verify/_interval.py)
    outside = [_upper_below_zero(g) for g in b.cons]
    d_bounds = ipoly_bounder(b.d)
    min_lb: Fraction | None = None
    while stack:
        cur, depth = stack.pop()
        examined += 1
        if examined > MAX_BOXES:
            return False, (f"unknown: branch-and-bound stopped after {MAX_BOXES} boxes "
                           f"({proved} proven, {skipped} outside the region)")
        if any(out(cur) for out in outside):
            skipped += 1
            continue
        bound = d_bounds(cur)
        if bound.lo > 0:
            proved += 1
            min_lb = bound.lo if min_lb is None else min(min_lb, bound.lo)
            continue
        for pv, pv1 in [cur.center(), *cur.vertices()]:
            try_point(b, pv, pv1)
        if depth >= MAX_DEPTH:
            return False, (f"unknown: branch-and-bound reached depth {MAX_DEPTH} near "
                           f"v={float(cur.center()[0]):.6g}, v1={float(cur.center()[1]):.6g} "
                           "without a sign")
        left, right = cur.split(scale)
        stack.append((right, depth + 1))
        stack.append((left, depth + 1))
    lb = "" if min_lb is None else f", smallest lower bound {float(min_lb):.4g}"
    if proved == 0:
        return True, "not active on the domain (every box outside the region)"
    return True, (f"branch-and-bound: exact rational interval bounds give rho_v > 0 on "
                  f"{proved} boxes ({skipped} outside the region{lb})")
