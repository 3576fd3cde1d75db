"""User-defined critical distance ``rho`` from a whitelisted formula (docs/rho-models.md#user-formulas).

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

__all__ = ["Expression", "FrozenParams", "split_branches", "MAX_BRANCHES"]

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
    #: continuity and branch activity are decided on the domain (verify.rho_domain)
    user_formula: ClassVar[bool] = True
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
        _check_rational_constants(expr, self.formula, where)
        _check_half_integer_exponents(expr, self.formula, where)
        branches = tuple(split_branches(expr))
        # Which branches are active on the verification domain, and that rho is defined and
        # continuous there, is decided exactly by verify.rho_domain once the domain is known
        # (a Config runs it); nothing here is decided by sampling.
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

    def on_domain(self, keep) -> "Expression":
        """The same formula with only the branches in ``keep`` (a domain's view, made by
        ``verify.config.Config`` after the exact analysis on its domain). Equal to ``self`` as a
        value; :meth:`full_model` returns the model with every branch."""
        import copy

        keep = tuple(keep)
        full = self.full_model()
        view = copy.copy(full)
        kept = tuple(br for br in full._branches if br in keep)  # type: ignore[attr-defined]
        object.__setattr__(view, "_branches", kept)
        object.__setattr__(view, "_derivs", tuple((br.rho_v(), br.rho_v1()) for br in kept))
        object.__setattr__(view, "_full", full)
        view.__dict__.pop("_exact_cache", None)
        return view

    def full_model(self) -> "Expression":
        """The model with every branch of the formula (itself unless it is a domain's view)."""
        return self.__dict__.get("_full", self)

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


Conj = tuple  # a conjunction of constraints (g, strict): g > 0 if strict else g >= 0


def _product(parts: list[list[Conj]]) -> list[Conj]:
    out: list[Conj] = [()]
    for alternatives in parts:
        out = [a + b for a in out for b in alternatives]
        if len(out) > MAX_BRANCHES:
            raise FormulaError(f"formula splits into more than {MAX_BRANCHES} branches (limit)")
    return out


def _pos(c: sympy.Basic) -> list[Conj]:
    """The set where ``c`` holds, as a disjunction of conjunctions of ``g > 0`` / ``g >= 0``."""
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
    if isinstance(c, sympy.StrictLessThan):
        return [((c.rhs - c.lhs, True),)]
    if isinstance(c, sympy.LessThan):
        return [((c.rhs - c.lhs, False),)]
    if isinstance(c, sympy.StrictGreaterThan):
        return [((c.lhs - c.rhs, True),)]
    if isinstance(c, sympy.GreaterThan):
        return [((c.lhs - c.rhs, False),)]
    if isinstance(c, sympy.Eq):
        return [((c.lhs - c.rhs, False), (c.rhs - c.lhs, False))]
    if isinstance(c, sympy.Ne):
        return [((c.lhs - c.rhs, True),), ((c.rhs - c.lhs, True),)]
    raise FormulaError(f"condition {_short(c)} cannot be split into branches")


def _neg(c: sympy.Basic) -> list[Conj]:
    """The set where ``c`` fails (same form as :func:`_pos`)."""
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
    if isinstance(c, sympy.StrictLessThan):  # not (l < r): l >= r
        return [((c.lhs - c.rhs, False),)]
    if isinstance(c, sympy.LessThan):  # not (l <= r): l > r
        return [((c.lhs - c.rhs, True),)]
    if isinstance(c, sympy.StrictGreaterThan):
        return [((c.rhs - c.lhs, False),)]
    if isinstance(c, sympy.GreaterThan):
        return [((c.rhs - c.lhs, True),)]
    if isinstance(c, sympy.Eq):
        return [((c.lhs - c.rhs, True),), ((c.rhs - c.lhs, True),)]
    if isinstance(c, sympy.Ne):
        return [((c.lhs - c.rhs, False), (c.rhs - c.lhs, False))]
    raise FormulaError(f"condition {_short(c)} cannot be split into branches")


def _cases(node: sympy.Basic) -> list[tuple[sympy.Expr, Conj, str]]:
    """The ways a Min/Max/Abs/Piecewise node resolves: (replacement, constraints, words)."""
    if isinstance(node, (sympy.Max, sympy.Min)):
        word = "max" if isinstance(node, sympy.Max) else "min"
        args = node.args
        out = []
        for i, a in enumerate(args):
            gs = tuple(((a - b) if word == "max" else (b - a), False) for j, b in enumerate(args) if j != i)
            out.append((a, gs, f"{_short(node, 40)} = {_short(a, 40)}"))
        return out
    if isinstance(node, sympy.Abs):
        a = node.args[0]
        return [(a, ((a, False),), f"{_short(a, 40)} >= 0"), (-a, ((-a, False),), f"{_short(a, 40)} <= 0")]
    # Piecewise: arm i holds where c_i holds and no earlier c_j does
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
    """Drop constant-true constraints and duplicates (strict wins); ``None`` if a constant one fails."""
    out: dict[sympy.Expr, bool] = {}
    for g, strict in region:
        if g.is_number:
            try:
                ok = bool(g > 0) if strict else bool(g >= 0)
            except TypeError:
                ok = True  # not decidable: keep the branch, drop the constraint
            if not ok:
                return None
            continue
        out[g] = out.get(g, False) or strict
    return tuple(out.items())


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
        node = _first_split_node((e,) + tuple(g for g, _ in region))
        if node is None:
            meaning = "; ".join(words) if words else "everywhere"
            done.append(RhoBranch(expr=e, region=tuple(g for g, _ in region),
                                  strict=tuple(st for _, st in region), meaning=f"{meaning}: rho = {_short(e)}"))
            if len(done) > MAX_BRANCHES:
                raise FormulaError(f"formula splits into more than {MAX_BRANCHES} branches (limit)")
            return
        for repl, gs, w in _cases(node):
            sub = {node: repl}
            new_e = e.xreplace(sub)
            new_region = _clean(tuple((g.xreplace(sub), st) for g, st in region) + tuple(gs))
            if new_region is None:
                continue
            rec(new_e, new_region, words + (w,))

    rec(expr, (), ())
    kept = [br for br in done if not _outside_closed_quadrant(br)]
    if not kept:
        raise FormulaError(f"formula {_short(expr)}: no branch is active for v, v1 >= 0")
    return kept


def _outside_closed_quadrant(br: RhoBranch) -> bool:
    """True if the branch's case provably never holds on the closed quadrant ``v, v1 >= 0``.

    Exact and conservative: a polynomial whose coefficients are all ``<= 0`` is at most its
    constant term at every point with ``v, v1 >= 0``; so ``g >= 0`` fails everywhere when that
    term is ``< 0``, and ``g > 0`` when it is ``<= 0`` (the arm ``v < 0`` of ``0 <= v < v1``). A
    branch whose case holds only on a face (``v1 <= 0``, i.e. on ``v1 = 0``) is NOT dropped:
    the face belongs to the domain. (Exactly on the domain: :mod:`verify.rho_domain`.)
    """
    strict = br.strict or (False,) * len(br.region)
    for g, st in zip(br.region, strict):
        if not g.is_polynomial(V, V1):
            continue
        P = sympy.Poly(g, V, V1)
        coeffs = P.coeffs()
        const = P.coeff_monomial(1)
        if coeffs and all(c <= 0 for c in coeffs) and (const <= 0 if st else const < 0):
            return True
    return False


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


def _check_rational_constants(expr: sympy.Expr, formula: str, where: str) -> None:
    """Refuse constants that are not rational (``sqrt(5)``, ``sqrt(d0)`` with ``d0 = 2``).

    Every proof and every counterexample of the toolkit is exact rational arithmetic; an
    irrational constant would have to be rounded somewhere, silently. The user rounds it
    instead, visibly, and the tool then verifies exactly the rho that was written.
    """
    for node in sympy.preorder_traversal(expr):
        if isinstance(node, sympy.Basic) and not isinstance(node, sympy.logic.boolalg.Boolean) \
                and getattr(node, "is_number", False) and not node.is_Rational \
                and not isinstance(node, sympy.logic.boolalg.BooleanAtom):
            approx = sympy.N(node, 12)
            raise FormulaError(
                f"{where}: formula = {formula!r}: the constant {sympy.sstr(node)} is not rational; exact "
                f"verification needs rational constants: write a decimal such as {approx} (rho is then "
                "verified exactly as written)")


def _check_half_integer_exponents(expr: sympy.Expr, formula: str, where: str) -> None:
    """Refuse powers other than integers and half-integers (``sqrt(sqrt(v1))`` is ``v1**(1/4)``).

    The exact enclosures (:mod:`verify.enclosure`) handle integer powers and ``sqrt`` only; any
    other exponent is refused here, with a message, instead of failing later with a traceback.
    """
    for node in sympy.preorder_traversal(expr):
        if isinstance(node, sympy.Pow) and node.exp.is_Rational and not node.exp.is_Integer \
                and node.exp.q != 2:
            raise FormulaError(
                f"{where}: formula = {formula!r}: the power {sympy.sstr(node)} (exponent "
                f"{sympy.sstr(node.exp)}, e.g. from a nested sqrt) is not supported; only integer powers "
                "and sqrt can be verified exactly")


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
