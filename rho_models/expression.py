"""User-defined critical distance ``rho`` from a whitelisted formula (MATH.md section 3).

The formula comes from files written by other people, so it is parsed by the whitelist
parser :func:`rho_models._parser.parse_formula` (never ``eval``/``sympify``) into a sympy
expression in ``v, v1`` with the parameter values substituted exactly. ``min``,
``max`` and conditionals are split recursively into branches whose regions are
intersections of ``g >= 0`` (polynomial where the formula is); a branch containing
``sqrt`` is kept but is not polynomial (the verifier can only falsify over it).

Numpy evaluation walks the sympy tree with numpy ufuncs (no ``lambdify``, which would
generate and ``exec`` code).
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Callable, ClassVar

import numpy as np
import sympy

from controllers.errors import ConfigError, FormulaError
from controllers.exact import fraction_str, to_fraction
from controllers.symbols import v as V, v1 as V1

from ._parser import check_parameter_name, parse_formula
from .base import AbstractRhoModel, ParamSpec, RhoBranch, _as_arrays, register_rho_model

__all__ = ["Expression", "FrozenParams", "split_branches", "check_continuity", "MAX_BRANCHES"]

MAX_BRANCHES = 256
_SPLIT_TYPES = (sympy.Min, sympy.Max, sympy.Piecewise, sympy.Abs)


class FrozenParams(Mapping[str, Fraction]):
    """An immutable, hashable ``{name: Fraction}`` mapping (the ``params`` field).

    Iterates in declaration order; equal to any mapping with the same items.
    """

    __slots__ = ("_data",)

    def __init__(self, items: Mapping[str, Fraction] | Iterable[tuple[str, Fraction]] = ()) -> None:
        object.__setattr__(self, "_data", dict(items))

    def __getitem__(self, key: str) -> Fraction:
        return self._data[key]

    def __iter__(self) -> Iterator[str]:
        return iter(self._data)

    def __len__(self) -> int:
        return len(self._data)

    def __hash__(self) -> int:
        return hash(frozenset(self._data.items()))

    def __eq__(self, other: object) -> bool:
        if isinstance(other, Mapping):
            return dict(self._data) == dict(other.items())
        return NotImplemented

    def __setattr__(self, name: str, value: object) -> None:
        raise AttributeError("FrozenParams is immutable")

    def __repr__(self) -> str:
        inner = ", ".join(f"{k!r}: Fraction({fraction_str(x)!r})" for k, x in self._data.items())
        return f"FrozenParams({{{inner}}})"

    def __reduce__(self):
        return (FrozenParams, (tuple(self._data.items()),))


@register_rho_model
@dataclass(frozen=True, kw_only=True)
class Expression(AbstractRhoModel):
    """A critical distance given by a user formula in ``v``, ``v1`` and named parameters.

    Parameters
    ----------
    formula : str
        ``rho`` [m] in ``v`` [m/s], ``v1`` [m/s] and the names in ``params``, e.g.
        ``"d0 + T*v - 0.01*v**2"`` (grammar: :mod:`rho_models._parser`).
    params : mapping of str to number
        Parameter values, kept exact (``0.1`` is ``1/10``); stored as a hashable
        :class:`FrozenParams`. A parameter ``d0`` (standstill gap, m) must be ``>= 0``.

    Examples
    --------
    >>> rho = Expression(formula="d0 + T*max(v - v1, 0)", params={"d0": 5, "T": 2})
    >>> len(rho.branches())
    2
    """

    name: ClassVar[str] = "expression"
    parameters: ClassVar[tuple[ParamSpec, ...]] = (
        ParamSpec(
            "formula", "m", "rho as a formula in v, v1 [m/s] and the named parameters",
            "numbers, v, v1, parameters, + - * / **, sqrt, min, max, 'a if cond else b', "
            "Piecewise",
        ),
        ParamSpec(
            "params", "-", "named parameter values, e.g. {d0 = 5, T = 1.5}",
            "names of letters, digits, '_'; not v, v1 or a function name; d0 >= 0",
        ),
    )
    source: ClassVar[str] = "custom (user formula, whitelist-parsed)"
    listing_formula: ClassVar[str] = "a user formula in v, v1 and named parameters"

    formula: str = field()
    params: Mapping[str, Fraction] = field(default_factory=FrozenParams)

    def __post_init__(self) -> None:
        where = f"rho model {self.name!r}"
        if not isinstance(self.formula, str):
            raise FormulaError(
                f"{where}: formula = {self.formula!r}: must be a string such as 'd0 + T*v'"
            )
        if not isinstance(self.params, Mapping):
            raise ConfigError(
                f"{where}: params = {self.params!r}: must be a mapping of names to numbers, "
                "e.g. {d0 = 5, T = 1.5}"
            )
        values: dict[str, Fraction] = {}
        for key, raw in self.params.items():
            try:
                check_parameter_name(key)
            except FormulaError as err:
                raise FormulaError(f"{where}: {err}") from None
            x = to_fraction(raw, f"{where}: params.{key}")
            if key == "d0" and x < 0:
                raise ConfigError(
                    f"{where}: params.d0 = {raw!r}: must be >= 0 (standstill gap, m)"
                )
            values[key] = x
        object.__setattr__(self, "params", FrozenParams(values))
        try:
            expr = parse_formula(self.formula, values)
        except FormulaError as err:
            raise FormulaError(f"{where}: {err}") from None
        _check_no_state_denominator(expr, self.formula, where)
        branches = tuple(split_branches(expr))
        try:
            # also against the formula itself: its value on a quadrant edge (e.g.
            # "0 if 0 < v else 1" at v = 0) must be that of a branch active there
            check_continuity(branches, expr=expr)
        except FormulaError as err:
            raise FormulaError(f"{where}: formula = {self.formula!r}: {err}") from None
        # every node must be one the numpy evaluator knows (checked once, here)
        probe = np.array([0.5, 7.0])
        with np.errstate(all="ignore"):
            _np_eval(expr, probe, probe, {})
            for br in branches:
                for e in (br.expr, *br.region, br.rho_v(), br.rho_v1()):
                    _np_eval(e, probe, probe, {})
        derivs = tuple((br.rho_v(), br.rho_v1()) for br in branches)
        object.__setattr__(self, "_expr", expr)
        object.__setattr__(self, "_branches", branches)
        object.__setattr__(self, "_derivs", derivs)

    # ---- exact form -------------------------------------------------------------------
    def branches(self) -> list[RhoBranch]:
        return list(self._branches)  # type: ignore[attr-defined]

    def expression(self) -> sympy.Expr:
        """The parsed formula itself (with ``Min``/``Max``/``Piecewise`` as written)."""
        return self._expr  # type: ignore[attr-defined]

    # ---- numpy ------------------------------------------------------------------------
    def __call__(self, v: np.ndarray, v1: np.ndarray) -> np.ndarray:
        v, v1 = _as_arrays(v, v1)
        with np.errstate(all="ignore"):
            out = _np_eval(self._expr, v, v1, {})  # type: ignore[attr-defined]
        return np.broadcast_to(np.asarray(out, dtype=float), v.shape).copy()

    def _branch_index(self, v: np.ndarray, v1: np.ndarray) -> np.ndarray:
        """Per point: the first branch whose region holds (float), else the least violated."""
        brs = self._branches  # type: ignore[attr-defined]
        margins = np.empty((len(brs),) + v.shape)
        with np.errstate(all="ignore"):
            for i, br in enumerate(brs):
                m = np.full(v.shape, np.inf)
                for g in br.region:
                    m = np.fmin(m, np.broadcast_to(_np_eval(g, v, v1, {}), v.shape))
                margins[i] = np.where(np.isnan(m), -np.inf, m)
        inside = margins >= 0
        return np.where(inside.any(axis=0), inside.argmax(axis=0), margins.argmax(axis=0))

    def _partial(self, which: int, v: np.ndarray, v1: np.ndarray) -> np.ndarray:
        v, v1 = _as_arrays(v, v1)
        idx = self._branch_index(v, v1)
        out = np.full(v.shape, np.nan)
        with np.errstate(all="ignore"):
            for i, d in enumerate(self._derivs):  # type: ignore[attr-defined]
                sel = idx == i
                if sel.any():
                    val = np.broadcast_to(_np_eval(d[which], v, v1, {}), v.shape)
                    out = np.where(sel, val, out)
        return out

    def rho_v(self, v: np.ndarray, v1: np.ndarray) -> np.ndarray:
        return self._partial(0, v, v1)

    def rho_v1(self, v: np.ndarray, v1: np.ndarray) -> np.ndarray:
        return self._partial(1, v, v1)


# The class attribute ``formula`` is the listing text (as on every model); the dataclass
# field of the same name (required, no default) holds each instance's own formula.
Expression.formula = Expression.listing_formula  # type: ignore[misc]


# ---- branch splitting ----------------------------------------------------------------
def _short(e: sympy.Basic, n: int = 60) -> str:
    s = sympy.sstr(e)
    return s if len(s) <= n else s[: n - 3] + "..."


Conj = tuple  # a conjunction of closed constraints g >= 0


def _product(parts: list[list[Conj]]) -> list[Conj]:
    out: list[Conj] = [()]
    for alternatives in parts:
        out = [a + b for a in out for b in alternatives]
        if len(out) > MAX_BRANCHES:
            raise FormulaError(f"formula splits into more than {MAX_BRANCHES} branches (limit)")
    return out


def _pos(c: sympy.Basic) -> list[Conj]:
    """Closure of the set where ``c`` holds, as a disjunction of conjunctions of ``g >= 0``."""
    if c is sympy.true:
        return [()]
    if c is sympy.false:
        return []
    if isinstance(c, sympy.And):
        return _product([_pos(a) for a in c.args])
    if isinstance(c, sympy.Or):
        return [x for a in c.args for x in _pos(a)]
    if isinstance(c, sympy.Not):
        return _neg(c.args[0])
    if isinstance(c, (sympy.StrictLessThan, sympy.LessThan)):
        return [(c.rhs - c.lhs,)]
    if isinstance(c, (sympy.StrictGreaterThan, sympy.GreaterThan)):
        return [(c.lhs - c.rhs,)]
    if isinstance(c, sympy.Eq):
        return [(c.lhs - c.rhs, c.rhs - c.lhs)]
    if isinstance(c, sympy.Ne):
        return [()]
    raise FormulaError(f"condition {_short(c)} cannot be split into branches")


def _neg(c: sympy.Basic) -> list[Conj]:
    """Closure of the set where ``c`` fails."""
    if c is sympy.true:
        return []
    if c is sympy.false:
        return [()]
    if isinstance(c, sympy.And):
        return [x for a in c.args for x in _neg(a)]
    if isinstance(c, sympy.Or):
        return _product([_neg(a) for a in c.args])
    if isinstance(c, sympy.Not):
        return _pos(c.args[0])
    if isinstance(c, (sympy.StrictLessThan, sympy.LessThan)):
        return [(c.lhs - c.rhs,)]
    if isinstance(c, (sympy.StrictGreaterThan, sympy.GreaterThan)):
        return [(c.rhs - c.lhs,)]
    if isinstance(c, sympy.Eq):
        return [()]
    if isinstance(c, sympy.Ne):
        return [(c.lhs - c.rhs, c.rhs - c.lhs)]
    raise FormulaError(f"condition {_short(c)} cannot be split into branches")


def _cases(node: sympy.Basic) -> list[tuple[sympy.Expr, Conj, str]]:
    """The ways a Min/Max/Abs/Piecewise node resolves: (replacement, constraints, words)."""
    if isinstance(node, (sympy.Max, sympy.Min)):
        word = "max" if isinstance(node, sympy.Max) else "min"
        args = node.args
        out = []
        for i, a in enumerate(args):
            gs = tuple((a - b) if word == "max" else (b - a) for j, b in enumerate(args) if j != i)
            out.append((a, gs, f"{_short(node, 40)} = {_short(a, 40)}"))
        return out
    if isinstance(node, sympy.Abs):
        a = node.args[0]
        return [(a, (a,), f"{_short(a, 40)} >= 0"), (-a, (-a,), f"{_short(a, 40)} <= 0")]
    # Piecewise: arm i holds where c_i holds and no earlier c_j does (closures)
    out = []
    n = len(node.args)
    earlier: list[sympy.Basic] = []
    for i, pair in enumerate(node.args):
        e, c = pair.expr, pair.cond
        parts = [_pos(c)] + [_neg(cj) for cj in earlier]
        words = f"arm {i + 1} of {n} ({'otherwise' if c is sympy.true else _short(c, 40)})"
        for conj in _product(parts):
            out.append((e, conj, words))
        earlier.append(c)
    return out


def _clean(region: Conj) -> Conj | None:
    """Drop constant-true constraints and duplicates; ``None`` if a constant one fails."""
    out: list[sympy.Expr] = []
    for g in region:
        if g.is_number:
            try:
                ok = bool(g >= 0)
            except TypeError:
                ok = True  # not decidable: keep the branch, drop the constraint
            if not ok:
                return None
            continue
        if g not in out:
            out.append(g)
    return tuple(out)


def _first_split_node(exprs: Iterable[sympy.Basic]) -> sympy.Basic | None:
    for e in exprs:
        for node in sympy.preorder_traversal(e):
            if isinstance(node, _SPLIT_TYPES):
                return node
    return None


def split_branches(expr: sympy.Expr) -> list[RhoBranch]:
    """Split ``min``/``max``/``abs``/``Piecewise`` in ``expr`` into branches (recursively).

    Each returned branch has no such node left in its expression or region; its region
    is the closure of where the chosen cases hold. Branches appear in formula order
    (for ``Piecewise``, earlier arms first).

    Raises
    ------
    FormulaError
        If there would be more than :data:`MAX_BRANCHES` branches.
    """
    done: list[RhoBranch] = []

    def rec(e: sympy.Expr, region: Conj, words: tuple[str, ...]) -> None:
        node = _first_split_node((e,) + tuple(region))
        if node is None:
            meaning = "; ".join(words) if words else "everywhere"
            done.append(RhoBranch(expr=e, region=region, meaning=f"{meaning}: rho = {_short(e)}"))
            if len(done) > MAX_BRANCHES:
                raise FormulaError(f"formula splits into more than {MAX_BRANCHES} branches (limit)")
            return
        for repl, gs, w in _cases(node):
            sub = {node: repl}
            new_e = e.xreplace(sub)
            new_region = _clean(tuple(g.xreplace(sub) for g in region) + tuple(gs))
            if new_region is None:
                continue
            rec(new_e, new_region, words + (w,))

    rec(expr, (), ())
    kept = [br for br in done if not _outside_open_quadrant(br.region)]
    if not kept:
        raise FormulaError(f"formula {_short(expr)}: no branch is active for v, v1 >= 0")
    return kept


def _outside_open_quadrant(region: Conj) -> bool:
    """True if some ``g >= 0`` of ``region`` fails on all of ``v > 0, v1 > 0``.

    A nonzero polynomial whose coefficients are all ``<= 0`` is ``< 0`` on the open
    quadrant, so such a branch (e.g. the ``v <= 0`` side of a ``0 <= v < 20`` test) only
    touches the quadrant on a set with empty interior, which the other (closed) branches
    cover: dropping it keeps the cover and removes a spurious boundary value.
    """
    for g in region:
        if not g.is_polynomial(V, V1):
            continue
        coeffs = sympy.Poly(g, V, V1).coeffs()
        if coeffs and all(c <= 0 for c in coeffs) and any(c != 0 for c in coeffs):
            return True
    return False


# ---- continuity -------------------------------------------------------------------------
def _boundary_samples(branches, hi: float, n: int, max_constraints: int = 200) -> np.ndarray:
    """Float points on the polynomial region boundaries ``g = 0`` inside ``[0, hi]^2``."""
    grid = np.linspace(0.0, hi, n)
    pts: list[tuple[float, float]] = []
    seen: set = set()
    for br in branches:
        for g in br.region:
            if g in seen or not g.is_polynomial(V, V1):
                continue
            seen.add(g)
            if len(seen) > max_constraints:
                break
            for var, other in ((V1, V), (V, V1)):
                if not g.has(var):
                    continue
                coeffs = sympy.Poly(g, var).all_coeffs()
                with np.errstate(all="ignore"):
                    vals = [np.broadcast_to(_np_eval(c, grid, grid, {}), grid.shape) for c in coeffs]
                for k, x in enumerate(grid):
                    cs = np.array([c[k] for c in vals], dtype=float)
                    if not np.all(np.isfinite(cs)) or not np.any(cs[:-1]):
                        continue
                    for r in np.roots(cs):
                        if abs(r.imag) < 1e-9 and -1e-9 <= r.real <= hi:
                            y = max(float(r.real), 0.0)
                            pts.append((y, float(x)) if var == V else (float(x), y))
    return np.array(pts, dtype=float).reshape(-1, 2)


def check_continuity(branches, hi: float = 100.0, n: int = 41, *, expr: sympy.Expr | None = None) -> None:
    """Check (by sampling) that branches agree where their regions meet.

    A critical distance must be continuous: where ``rho`` jumps up, the safe set's
    boundary jumps and a branch-wise CBF condition no longer implies invariance. This
    samples points on every polynomial region boundary in ``[0, hi]^2`` (roots of
    ``g = 0`` along a grid of the other speed) and compares every branch active there.

    Raises
    ------
    FormulaError
        Naming a point where two active branches give different values.
    """
    if len(branches) < 2 and expr is None:
        return
    pts = _boundary_samples(branches, hi, n)
    if len(pts) == 0:
        return
    v, v1 = pts[:, 0], pts[:, 1]
    tol = 1e-9 * (1.0 + v + v1) ** 2
    vals, act = [], []
    with np.errstate(all="ignore"):
        for br in branches:
            m = np.full(v.shape, np.inf)
            for g in br.region:
                m = np.fmin(m, np.broadcast_to(_np_eval(g, v, v1, {}), v.shape))
            act.append(m >= -tol)
            vals.append(np.broadcast_to(np.asarray(_np_eval(br.expr, v, v1, {}), float), v.shape))
    vals_a, act_a = np.array(vals), np.array(act) & np.isfinite(np.array(vals))
    if expr is not None:  # the formula read literally must equal some active branch
        with np.errstate(all="ignore"):
            lit = np.broadcast_to(np.asarray(_np_eval(expr, v, v1, {}), float), v.shape)
        close = np.abs(vals_a - lit[None, :]) <= 1e-6 * (1.0 + np.abs(lit[None, :]))
        orphan = np.isfinite(lit) & act_a.any(axis=0) & ~(close & act_a).any(axis=0)
        if np.any(orphan):
            k = int(np.argmax(orphan))
            i = int(np.argmax(act_a[:, k]))
            raise FormulaError(
                f"is discontinuous at v = {v[k]:.6g}, v1 = {v1[k]:.6g}: the formula gives "
                f"{lit[k]:.6g} m there but its branch '{branches[i].meaning}' tends to "
                f"{vals_a[i, k]:.6g} m; a critical distance must be continuous")
    hi_v = np.where(act_a, vals_a, -np.inf).max(axis=0)
    lo_v = np.where(act_a, vals_a, np.inf).min(axis=0)
    gap = np.where(act_a.sum(axis=0) >= 2, hi_v - lo_v, 0.0)
    bad = gap > 1e-6 * (1.0 + np.abs(hi_v))
    if np.any(bad):
        k = int(np.argmax(np.where(bad, gap, -np.inf)))
        i = int(np.argmax(np.where(act_a[:, k], vals_a[:, k], -np.inf)))
        j = int(np.argmin(np.where(act_a[:, k], vals_a[:, k], np.inf)))
        raise FormulaError(
            f"is discontinuous near v = {v[k]:.6g}, v1 = {v1[k]:.6g}: branch "
            f"'{branches[i].meaning}' gives {vals_a[i, k]:.6g} m and branch "
            f"'{branches[j].meaning}' gives {vals_a[j, k]:.6g} m; a critical distance must be "
            "continuous (make the arms agree where the condition switches)"
        )


# ---- numpy evaluation of a sympy tree --------------------------------------------------
_REL: dict[type, Callable] = {
    sympy.StrictLessThan: np.less,
    sympy.LessThan: np.less_equal,
    sympy.StrictGreaterThan: np.greater,
    sympy.GreaterThan: np.greater_equal,
    sympy.Eq: np.equal,
    sympy.Ne: np.not_equal,
}


def _np_eval(e: sympy.Basic, v: np.ndarray, v1: np.ndarray, memo: dict) -> np.ndarray:
    """Evaluate a sympy expression or condition of ``v, v1`` with numpy (floats)."""
    if e in memo:
        return memo[e]
    if e == V:
        out = v
    elif e == V1:
        out = v1
    elif e is sympy.true or e is sympy.false:
        out = np.full(np.broadcast(v, v1).shape, e is sympy.true)
    elif e.is_Number:
        out = np.asarray(float(e))
    elif isinstance(e, sympy.Add):
        out = sum((_np_eval(a, v, v1, memo) for a in e.args), np.asarray(0.0))
    elif isinstance(e, sympy.Mul):
        out = np.asarray(1.0)
        for a in e.args:
            out = out * _np_eval(a, v, v1, memo)
    elif isinstance(e, sympy.Pow):
        base = _np_eval(e.base, v, v1, memo)
        ex = e.exp
        if ex.is_Integer:
            out = np.power(np.asarray(base, dtype=float), float(int(ex)))
        elif ex.is_Rational:
            out = np.power(np.asarray(base, dtype=float), float(ex))
        else:
            raise FormulaError(f"cannot evaluate {_short(e)} with numpy (exponent not rational)")
    elif isinstance(e, (sympy.Min, sympy.Max)):
        vals = np.broadcast_arrays(*[_np_eval(a, v, v1, memo) for a in e.args])
        f = np.minimum if isinstance(e, sympy.Min) else np.maximum
        out = f.reduce(np.stack(vals), axis=0)
    elif isinstance(e, sympy.Abs):
        out = np.abs(_np_eval(e.args[0], v, v1, memo))
    elif isinstance(e, sympy.sign):
        out = np.sign(_np_eval(e.args[0], v, v1, memo))
    elif isinstance(e, sympy.Piecewise):
        shape = np.broadcast(v, v1).shape
        conds = [np.broadcast_to(_np_eval(p.cond, v, v1, memo), shape) for p in e.args]
        vals = [np.broadcast_to(_np_eval(p.expr, v, v1, memo), shape) for p in e.args]
        out = np.select(conds, vals, default=np.nan)
    elif type(e) in _REL:
        out = _REL[type(e)](_np_eval(e.lhs, v, v1, memo), _np_eval(e.rhs, v, v1, memo))
    elif isinstance(e, sympy.And):
        out = np.logical_and.reduce(np.broadcast_arrays(*[_np_eval(a, v, v1, memo) for a in e.args]))
    elif isinstance(e, sympy.Or):
        out = np.logical_or.reduce(np.broadcast_arrays(*[_np_eval(a, v, v1, memo) for a in e.args]))
    elif isinstance(e, sympy.Not):
        out = np.logical_not(_np_eval(e.args[0], v, v1, memo))
    else:
        raise FormulaError(f"cannot evaluate {_short(e)} with numpy ({type(e).__name__})")
    memo[e] = out
    return out


def _check_no_state_denominator(expr: sympy.Expr, formula: str, where: str) -> None:
    """Refuse ``1/f(v, v1)`` (and negative powers of it).

    A critical distance must be defined and continuous on the whole domain (``v, v1 >= 0``);
    a denominator in ``v`` or ``v1`` may vanish there (``1/v`` at standstill), which makes
    ``rho`` unbounded and every exact evaluation undefined. Division by a number or a
    parameter is fine.
    """
    state = {V, V1}
    for node in sympy.preorder_traversal(expr):
        if isinstance(node, sympy.Pow) and node.exp.is_negative and node.base.free_symbols & state:
            raise FormulaError(
                f"{where}: formula = {formula!r}: divides by {node.base}, an expression in v, v1; "
                "rho must be defined on the whole domain v, v1 >= 0, where a denominator can vanish "
                "(write a polynomial, or bound it with min/max/Piecewise)")
