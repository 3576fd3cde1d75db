"""Exact Bernstein branch-and-bound: prove ``p >= 0`` on a box intersected with ``{g_i >= 0}``.

Method (the LP program of the engine, docs/proof-methods.md#bernstein-branch-and-bound-with-exact-integer-re-check; Garloff 1986, Nataraj & Arounassalame
2007 for Bernstein range enclosure; the multipliers are the S-procedure / a degree-0
Handelman certificate). On the unit cube the Bernstein coefficients of a polynomial bound
it: all coefficients ``>= 0`` imply ``p >= 0`` there, and a coefficient at a vertex *equals*
the value there, so a margin that touches zero at a box vertex (standstill ``h = d0,
v = v1 = 0``) is no numerical dead end. The box is bisected (de Casteljau) until every leaf is

* ``P``: all Bernstein coefficients of ``p`` are ``>= 0``;
* ``X i``: all coefficients of ``g_i`` are ``< 0``: the leaf misses the region;
* ``L``: ``p - sum_i lambda_i g_i`` has coefficients ``>= 0`` with exact ``lambda_i >= 0``, so
  ``p >= sum lambda_i g_i >= 0`` on the region. Multipliers are found exactly (an interval of
  admissible values for one constraint) or by an LP for several (a margin-maximising dense
  simplex, Clarabel for the boxes it leaves unclear), then rounded to rationals; either way the
  exact check below decides.

The search runs in floating point (vectorised numpy); the resulting tree is then re-checked
in exact integer arithmetic (:func:`check_tree`), which is also what ``verify-certificate``
runs. A float decision is never a proof.
"""

from __future__ import annotations

import enum
import math
import time
from dataclasses import dataclass, field
from fractions import Fraction
from functools import lru_cache, reduce
from math import comb
from typing import Sequence

import numpy as np

from controllers.errors import CertificateError
from controllers.exact import fraction_str, parse_fraction

from .polynomial import UnitPolynomial

__all__ = ["BernsteinTree", "MAX_TREE_DEPTH", "search_tree", "check_tree", "tree_to_json", "tree_from_json",
           "Leaf", "simplest_between"]


# ---------------------------------------------------------------------------------------
# exact integer matrices
@lru_cache(maxsize=None)
def _bern_matrix_int(d: int) -> tuple[np.ndarray, int]:
    """Power -> Bernstein on [0, 1], scaled by L = lcm C(d, m): returns (M, L), beta*L = M a."""
    L = reduce(math.lcm, (comb(d, m) for m in range(d + 1)), 1)
    M = np.empty((d + 1, d + 1), dtype=object)
    for j in range(d + 1):
        for m in range(d + 1):
            M[j, m] = comb(j, m) * (L // comb(d, m)) if m <= j else 0
    return M, L


@lru_cache(maxsize=None)
def _halving_int(d: int) -> tuple[np.ndarray, np.ndarray]:
    """de Casteljau halving scaled by 2^d: (left, right) integer matrices."""
    Lm = np.empty((d + 1, d + 1), dtype=object)
    Rm = np.empty((d + 1, d + 1), dtype=object)
    for i in range(d + 1):
        for k in range(d + 1):
            Lm[i, k] = comb(i, k) * 2 ** (d - i) if k <= i else 0
            Rm[i, k] = comb(d - i, k - i) * 2 ** i if k >= i else 0
    return Lm, Rm


@lru_cache(maxsize=None)
def _halving_float(d: int) -> tuple[np.ndarray, np.ndarray]:
    Lm, Rm = _halving_int(d)
    s = float(2 ** d)
    return (Lm.astype(float) / s, Rm.astype(float) / s)


def _apply_axis(M: np.ndarray, T: np.ndarray, axis: int) -> np.ndarray:
    """``M`` applied along ``axis`` of the integer tensor ``T`` (exact: Python-int object arrays;
    ``matmul`` with the axis swapped next-to-last, a third faster than ``tensordot`` here).

    ``ndarray.swapaxes`` (a view, its own inverse) instead of ``np.moveaxis``: the same entries,
    without moveaxis's Python-level axis normalisation, which cost more than the products on
    the small tensors of a piece."""
    if T.ndim == 1:
        return M @ T
    if axis == T.ndim - 2:
        return M @ T
    return (M @ T.swapaxes(axis, -2)).swapaxes(axis, -2)


def bernstein_int(up: UnitPolynomial) -> np.ndarray:
    """Integer tensor proportional (positive factor) to the Bernstein coefficients on [0,1]^n.

    Computed once per :class:`UnitPolynomial` (the float search, the exact finalisation and the
    exact check of one piece all start from it) and returned read-only.
    """
    cached = up.__dict__.get("_bernstein")
    if cached is not None:
        return cached
    T = _bernstein_of(up)
    T.flags.writeable = False
    up.__dict__["_bernstein"] = T  # frozen dataclass: a private memo, not a field
    return T


def _bernstein_of(up: UnitPolynomial) -> np.ndarray:
    T = up.coeffs
    for ax, n in enumerate(T.shape):
        M, _ = _bern_matrix_int(n - 1)
        T = _apply_axis(M, T, ax)
    return T


# ---------------------------------------------------------------------------------------
# tree
@dataclass(frozen=True)
class Leaf:
    """A leaf decision: ``kind`` in {"P", "X", "L"}; ``index`` for X; ``lambdas`` for L."""

    kind: str
    index: int = -1
    lambdas: tuple[tuple[int, Fraction], ...] = ()


@dataclass
class BernsteinTree:
    """Preorder tree: ``("S", axis)`` for a bisection (left half first) or a :class:`Leaf`."""

    nodes: list = field(default_factory=list)

    @property
    def n_leaves(self) -> int:
        return sum(1 for x in self.nodes if isinstance(x, Leaf))


def tree_to_json(tree: BernsteinTree) -> list:
    out: list = []
    for node in tree.nodes:
        if isinstance(node, Leaf):
            if node.kind == "P":
                out.append("P")
            elif node.kind == "X":
                out.append(["X", node.index])
            else:
                out.append(["L", [[i, fraction_str(lam)] for i, lam in node.lambdas]])
        else:
            out.append(["S", node[1]])
    return out


def tree_from_json(data: object, n_vars: int, n_constraints: int) -> BernsteinTree:
    if not isinstance(data, list) or not data:
        raise CertificateError("bernstein tree: must be a non-empty list of nodes")
    nodes: list = []
    for item in data:
        if item == "P":
            nodes.append(Leaf("P"))
        elif isinstance(item, list) and len(item) == 2 and item[0] == "S":
            if not (type(item[1]) is int and 0 <= item[1] < n_vars):
                raise CertificateError(f"bernstein tree node {item!r}: split axis out of range")
            nodes.append(("S", item[1]))
        elif isinstance(item, list) and len(item) == 2 and item[0] == "X":
            if not (type(item[1]) is int and 0 <= item[1] < n_constraints):
                raise CertificateError(f"bernstein tree node {item!r}: constraint index out of range")
            nodes.append(Leaf("X", index=item[1]))
        elif isinstance(item, list) and len(item) == 2 and item[0] == "L" and isinstance(item[1], list):
            lams = []
            for pair in item[1]:
                if not (isinstance(pair, list) and len(pair) == 2 and type(pair[0]) is int
                        and 0 <= pair[0] < n_constraints and isinstance(pair[1], str)):
                    raise CertificateError(f"bernstein tree node {item!r}: bad multiplier {pair!r}")
                lams.append((pair[0], parse_fraction(pair[1], "lambda")))
            nodes.append(Leaf("L", lambdas=tuple(lams)))
        else:
            raise CertificateError(f"bernstein tree node {item!r}: unknown node")
    return BernsteinTree(nodes)


def _gcd_normalise(tensors: list[np.ndarray]) -> list[np.ndarray]:
    g = 0
    for T in tensors:
        for x in T.flat:
            g = math.gcd(g, x)
            if g == 1:
                return tensors
    if g <= 1:
        return tensors
    return [T // g for T in tensors]


#: the deepest tree :func:`check_tree` walks (bisections on one root-to-leaf path); a tree of
#: :func:`search_tree` has at most ``max_level`` (40) per axis, i.e. 280 for the 7 variables of
#: the largest robust pieces
MAX_TREE_DEPTH = 400


def check_tree(tree: BernsteinTree, p: UnitPolynomial, gs: Sequence[UnitPolynomial]) -> None:
    """Exactly re-check a tree for ``p >= 0`` on ``[0,1]^n ∩ {g_i >= 0}``.

    All polynomials must share one degree tuple (the same tensor shape). Raises
    :class:`CertificateError` naming the failing leaf.
    """
    shape = p.coeffs.shape
    for g in gs:
        if g.coeffs.shape != shape:
            raise CertificateError("bernstein check: polynomials must share one degree tuple")
    nodes = tree.nodes
    # which polynomials each subtree needs (0 = p, i + 1 = g_i)
    need: list[set[int]] = [set() for _ in nodes]
    ends: list[int] = [0] * len(nodes)

    def scan(i: int, depth: int) -> int:
        if i >= len(nodes):
            raise CertificateError("bernstein tree: ends early (truncated preorder)")
        if depth > MAX_TREE_DEPTH:
            # a resource bound, not a soundness one: scan and walk recurse once per level, so a
            # forged chain of splits would otherwise end in a RecursionError instead of a rejection
            raise CertificateError(f"bernstein tree: nested deeper than {MAX_TREE_DEPTH} bisections "
                                   "(the checker's limit; a search stops at 40 per axis)")
        node = nodes[i]
        if isinstance(node, Leaf):
            s = {0} if node.kind in ("P", "L") else {node.index + 1}
            s |= {j + 1 for j, _ in node.lambdas}
            need[i] = s
            ends[i] = i + 1
            return i + 1
        j = scan(i + 1, depth + 1)
        k = scan(j, depth + 1)
        need[i] = need[i + 1] | need[j]
        ends[i] = k
        return k

    # recursion depth = tree depth (at most the sum of max_level over axes, and at most
    # MAX_TREE_DEPTH for any tree that gets past scan), well below the interpreter's limit
    if scan(0, 0) != len(nodes):
        raise CertificateError("bernstein tree: extra nodes after the root's subtree")
    scales = [p.scale] + [g.scale for g in gs]
    root = {0: bernstein_int(p)}
    for i, g in enumerate(gs):
        root[i + 1] = bernstein_int(g)

    def walk(i: int, tens: dict[int, np.ndarray], path: str) -> None:
        node = nodes[i]
        if isinstance(node, Leaf):
            _check_leaf(node, tens, scales, path)
            return
        ax = node[1]
        d = shape[ax] - 1
        Lm, Rm = _halving_int(d)
        left_i, right_i = i + 1, ends[i + 1]
        keys_l, keys_r = need[left_i], need[right_i]
        keys = sorted(keys_l | keys_r)
        lt = [_apply_axis(Lm, tens[k], ax) for k in keys]
        rt = [_apply_axis(Rm, tens[k], ax) for k in keys]
        lt = _gcd_normalise(lt)
        rt = _gcd_normalise(rt)
        walk(left_i, {k: t for k, t in zip(keys, lt) if k in keys_l}, path + f"{ax}L")
        walk(right_i, {k: t for k, t in zip(keys, rt) if k in keys_r}, path + f"{ax}R")

    walk(0, {k: root[k] for k in need[0]}, "")


def _check_leaf(leaf: Leaf, tens: dict[int, np.ndarray], scales: list[Fraction], path: str) -> None:
    where = f"leaf at {path or 'root'}"
    if leaf.kind == "P":
        if min(tens[0].flat) < 0:
            raise CertificateError(f"bernstein check: {where}: a coefficient of p is negative")
    elif leaf.kind == "X":
        if max(tens[leaf.index + 1].flat) >= 0:
            raise CertificateError(
                f"bernstein check: {where}: constraint g{leaf.index} is not negative on the box")
    else:
        # p - sum lambda_i g_i  with p = P/S_p, g_i = G_i/S_i  ->  P - sum lambda_i S_p/S_i G_i
        # in integers: mu_j = lambda_j S_p / S_j = num_j / den_j reduced, D = lcm(den_j), and
        # D mu_j = num_j (D // den_j): the same integers as Fraction arithmetic, no Fraction each
        sp_n, sp_d = scales[0].numerator, scales[0].denominator
        mus = []
        for j, lam in leaf.lambdas:
            if lam.numerator < 0:  # the sign of a rational (positive denominator), without cross-multiplying
                raise CertificateError(f"bernstein check: {where}: multiplier of g{j} is negative")
            sj = scales[j + 1]
            num = lam.numerator * sp_n * sj.denominator
            den = lam.denominator * sp_d * sj.numerator
            g = math.gcd(num, den)
            mus.append((j, num // g, den // g))
        D = reduce(math.lcm, (den for _, _, den in mus), 1)
        acc = tens[0] * D
        for j, num, den in mus:
            acc = acc - tens[j + 1] * (num * (D // den))
        if min(acc.flat) < 0:
            raise CertificateError(
                f"bernstein check: {where}: p - sum lambda_i g_i has a negative coefficient")


# ---------------------------------------------------------------------------------------
# float search
def simplest_between(lo: Fraction, hi: Fraction) -> Fraction:
    """The rational with the smallest denominator in ``[lo, hi]`` (Stern-Brocot), ``lo <= hi``.

    The recursion of :func:`simplest_between_reference` on integer pairs (numerator,
    denominator): one ``Fraction`` at the end. The simplest rational of a closed interval is
    unique, and each step is the reference step (``lo = fl + a``, ``hi = fl + b``, recurse on
    ``[1/b, 1/a]``), so the value is the same.
    """
    lo, hi = Fraction(lo), Fraction(hi)
    if lo > hi:
        raise ValueError("empty interval")
    num, den = _simplest_int(lo.numerator, lo.denominator, hi.numerator, hi.denominator)
    return Fraction(num, den)


def _simplest_int(ln: int, ld: int, hn: int, hd: int) -> tuple[int, int]:
    # lo = ln/ld <= hi = hn/hd, ld, hd > 0; returns (num, den) in lowest terms, den > 0
    fl = ln // ld
    if fl * ld == ln:
        return fl, 1
    if (fl + 1) * hd <= hn:
        return fl + 1, 1
    # lo - fl = (ln - fl ld)/ld and hi - fl = (hn - fl hd)/hd lie in (0, 1): recurse on the reciprocals
    n, d = _simplest_int(hd, hn - fl * hd, ld, ln - fl * ld)
    return fl * n + d, n  # fl + d/n; gcd(fl n + d, n) = gcd(d, n) = 1


def simplest_between_reference(lo: Fraction, hi: Fraction) -> Fraction:
    """The ``Fraction`` recursion; :func:`simplest_between` equals it exactly."""
    if lo > hi:
        raise ValueError("empty interval")
    fl = math.floor(lo)
    if Fraction(fl) == lo:
        return Fraction(fl)
    if fl + 1 <= hi:
        return Fraction(fl + 1)
    # lo, hi in (fl, fl + 1): recurse on reciprocals of fractional parts
    a, b = lo - fl, hi - fl
    return fl + 1 / simplest_between_reference(1 / b, 1 / a)


def _exact_single_lambda(Bp: np.ndarray, Bg: np.ndarray) -> Fraction | None:
    """Exact mu >= 0 with Bp - mu Bg >= 0 elementwise, or None.

    The bounds ``a / c`` are kept as integer pairs ``(num, den)``, ``den > 0``, and compared by
    cross-multiplication (no ``Fraction`` per coefficient); one ``Fraction`` per bound at the end.
    """
    lo_n, lo_d = 0, 1
    hi_n, hi_d = None, 1
    for a, c in zip(Bp.flat, Bg.flat):
        if c > 0:
            if hi_n is None or a * hi_d < hi_n * c:
                hi_n, hi_d = a, c
        elif c < 0:
            if -a * lo_d > lo_n * -c:
                lo_n, lo_d = -a, -c
        elif a < 0:
            return None
    lo = Fraction(lo_n, lo_d)
    hi = None if hi_n is None else Fraction(hi_n, hi_d)
    if hi is not None and lo > hi:
        return None
    if hi is None:
        return simplest_between(lo, lo + 1) if lo.denominator > 10**6 else lo
    return simplest_between(lo, hi)


@dataclass
class SearchResult:
    tree: BernsteinTree | None
    boxes: int
    counterexamples: list[tuple[float, ...]]  # unit-cube points where p < 0 and all g >= 0
    reason: str = ""


def _float_bernstein(up: UnitPolynomial) -> tuple[np.ndarray, int]:
    """Float Bernstein coefficients divided by ``m`` = their largest magnitude (returned too).

    Memoised on the :class:`UnitPolynomial` like :func:`bernstein_int` (the pieces of one
    configuration share constraints on the same boxes, and ``to_unit_box`` returns the shared
    object); read-only, as the search only reads it."""
    cached = up.__dict__.get("_bernstein_float")
    if cached is not None:
        return cached
    out = _float_bernstein_of(up)
    out[0].flags.writeable = False
    up.__dict__["_bernstein_float"] = out
    return out


def _float_bernstein_of(up: UnitPolynomial) -> tuple[np.ndarray, int]:
    B = bernstein_int(up)
    m = max((abs(x) for x in B.flat), default=0)
    if m == 0:
        return np.zeros(B.shape), 1
    # int / int is correctly rounded, so x / m is float(Fraction(x, m)) without the Fraction
    return np.array([x / m for x in B.flat]).reshape(B.shape), m


class _Margin(enum.Enum):
    """Outcome of :func:`_margin_simplex` for one box (a float verdict, never a proof)."""

    FOUND = "multipliers with a margin"
    NONE = "no multipliers (float-infeasible by a margin)"
    UNCLEAR = "no margin either way: left to the interior-point LP"


def _margin_simplex(Pn: np.ndarray, Gn: np.ndarray, *, cap: float = 1.0,
                    max_pivots: int = 200) -> tuple[_Margin, np.ndarray | None]:
    """Multipliers ``mu >= 0`` maximising the margin ``t`` in ``Pn - Gn mu >= t`` (one box).

    ``Pn`` (``K``) and ``Gn`` (``K, k``) are Bernstein coefficients of ``p`` and the ``g_i``
    scaled to magnitude <= 1; coefficients that are zero in ``p`` and every ``g_i`` (an exact
    zero stays zero in float) need no margin and are dropped. The LP "maximise ``t``, ``t <=
    cap``" starts feasible at ``mu = 0``, ``t = min Pn``, so a dense primal simplex (Bland's
    rule: no cycling on the many ties of touching-zero pieces) needs no phase one; a few pivots
    on a condensed tableau of ~40 x 10 floats, several times cheaper than an interior-point solve.

    A margin ``t > 1e-9`` leaves the rounding to rationals room (the exact check decides);
    ``t < -1e-7``: the box has no multipliers (a float verdict, so at worst a wasted bisection);
    in between, or when the pivots run out, ``unclear``. Floats only: never a proof.
    """
    k = Gn.shape[1]
    keep = (Pn != 0) | (Gn != 0).any(axis=1)
    Pk, Gk = Pn[keep], Gn[keep]
    R = len(Pk) + 1
    if R == 1:
        return _Margin.UNCLEAR, None
    t0 = float(Pk.min())
    # condensed (Tucker) tableau: a row per basic variable (the slacks at first) and the
    # objective, a column per non-basic variable (mu_1..mu_k, t') and the right-hand side
    T = np.zeros((R + 1, k + 2))
    T[: R - 1, :k] = Gk
    T[: R - 1, k] = 1.0  # the margin t' = t - t0 >= 0 in every kept coefficient
    T[R - 1, k] = 1.0  # t' <= cap - t0 keeps the LP bounded
    T[: R - 1, -1] = Pk - t0
    T[R - 1, -1] = max(cap - t0, 0.0)
    T[R, k] = -1.0  # maximise t'
    nonbasic = np.arange(k + 1)  # variables 0..k: mu, t'; k+1..: the slacks
    basis = np.arange(k + 1, k + 1 + R)
    # (ndarray methods and broadcasting rather than the np.nonzero / np.outer wrappers: on a
    # tableau this small the Python-level overhead is most of a pivot's cost)
    for _ in range(max_pivots):
        enter = (T[R, :-1] < -1e-12).nonzero()[0]
        if not enter.size:
            break
        j = enter[nonbasic[enter].argmin()]  # Bland: the smallest variable index
        col = T[:R, j]
        pos = (col > 1e-12).nonzero()[0]
        if not pos.size:  # unbounded: impossible with the cap, a numerical breakdown
            return _Margin.UNCLEAR, None
        ratio = T[pos, -1] / col[pos]
        rmin = ratio.min()
        ties = pos[ratio <= rmin + 1e-15 * max(1.0, abs(rmin))]
        i = ties[basis[ties].argmin()]  # Bland again among the tied rows
        piv = T[i, j]
        rowi = T[i] / piv
        colj = T[:, j].copy()
        T -= colj[:, None] * rowi
        T[i] = rowi
        T[:, j] = -colj / piv
        T[i, j] = 1.0 / piv
        basis[i], nonbasic[j] = nonbasic[j], basis[i]
    else:
        return _Margin.UNCLEAR, None
    x = np.zeros(k + 1)
    in_x = basis <= k
    x[basis[in_x]] = T[:R, -1][in_x]
    t = t0 + x[k]
    mu = np.maximum(x[:k], 0.0)
    if t > 1e-9:
        return _Margin.FOUND, mu
    if t < -1e-7:
        return _Margin.NONE, None
    return _Margin.UNCLEAR, None


def _multi_lambda(P: np.ndarray, Gs: list[np.ndarray]) -> list[list[float] | None]:
    """:func:`_multi_lambda_lp`'s answer per box: the margin simplex first, the interior-point LP
    for the boxes it leaves unclear (no margin either way: touching-zero coefficients)."""
    M = P.shape[0]
    scale = np.maximum(np.abs(P).max(axis=1, keepdims=True), 1e-300)
    Pn = P / scale
    Gn = np.stack([G / scale for G in Gs], axis=2)  # (M, K, k)
    Gn = Gn / np.maximum(np.abs(Gn).max(axis=1, keepdims=True), 1e-300)
    gsc = np.stack([np.maximum(np.abs(G / scale).max(axis=1), 1e-300) for G in Gs], axis=1)  # (M, k)
    out: list[list[float] | None] = [None] * M
    unclear = []
    for r in range(M):
        verdict, mu = _margin_simplex(Pn[r], Gn[r])
        if verdict is _Margin.FOUND:
            # Gn's column i was divided by gsc[r, i]: mu_i / gsc is the multiplier of G_i / scale
            out[r] = [float(m) for m in mu / gsc[r]]
        elif verdict is _Margin.UNCLEAR:
            unclear.append(r)
    if unclear:
        for r, mus in zip(unclear, _multi_lambda_lp(P[unclear], [G[unclear] for G in Gs])):
            out[r] = mus
    return out


def _multi_lambda_lp(P: np.ndarray, Gs: list[np.ndarray]) -> list[list[float] | None]:
    """For each row (a box): ``mu >= 0`` with ``P - sum_i mu_i G_i >= 0`` (Bernstein coefficients).

    One LP for all boxes, solved by Clarabel (the conic solver cvxpy uses; called directly
    because this LP is rebuilt at every level of the search and cvxpy's compile step cost
    ~20 ms a call): minimise the total slack ``s`` in ``P - sum mu G + s >= 0``; rows whose
    slack vanishes are candidates. Floats only: the multipliers are rounded to rationals and
    re-checked exactly by the caller.
    """
    import warnings

    import clarabel

    M, K = P.shape
    k = len(Gs)
    scale = np.maximum(np.abs(P).max(axis=1, keepdims=True), 1e-300)
    Pn = P / scale
    Gn = np.stack([G / scale for G in Gs], axis=2)  # (M, K, k)
    n_mu = M * k
    A = _lp_matrix(Gn, M, K, k)
    b = np.concatenate([Pn.ravel(), np.zeros(n_mu + M), np.full(n_mu, 1e6)])
    q = np.concatenate([np.full(n_mu, 1e-7), np.ones(M)])
    Pq = _CSC(shape=(n_mu + M, n_mu + M), indptr=np.zeros(n_mu + M + 1, dtype=np.int64),
              indices=np.zeros(0, dtype=np.int64), data=np.zeros(0))
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            cones = [clarabel.NonnegativeConeT(A.shape[0])]
            try:
                solver = clarabel.DefaultSolver(Pq, q, A, b, cones, settings)
            except (AttributeError, TypeError):
                # a Clarabel that insists on scipy matrices: the same arrays, wrapped by scipy
                solver = clarabel.DefaultSolver(Pq.to_scipy(), q, A.to_scipy(), b, cones, settings)
            sol = solver.solve()
    except Exception:  # a solver failure decides nothing
        return [None] * M
    x = np.asarray(sol.x)
    if x.size != n_mu + M or not np.all(np.isfinite(x)):
        return [None] * M
    mu = x[:n_mu].reshape(M, k)
    sl = x[n_mu:]
    return [[float(max(y, 0.0)) for y in mu[r]] if sl[r] < 1e-9 else None for r in range(M)]


@dataclass(frozen=True, kw_only=True)
class _CSC:
    """A matrix in canonical compressed-sparse-column form (sorted row indices per column, no
    stored zeros, no duplicates): the attributes Clarabel reads from a ``scipy.sparse``
    ``csc_matrix``. Built with numpy alone, so that the first LP of a process does not import
    ``scipy.sparse`` (0.28 s, most of a cold ``certify``); the arrays are those of scipy's
    canonical matrix (tests/unit/test_bernstein.py compares them)."""

    shape: tuple[int, int]
    indptr: np.ndarray
    indices: np.ndarray
    data: np.ndarray

    @property
    def nnz(self) -> int:
        return int(self.data.size)

    @property
    def has_canonical_format(self) -> bool:
        return True

    def to_scipy(self):
        """The same arrays as a ``scipy.sparse.csc_matrix``."""
        import scipy.sparse as sp

        return sp.csc_matrix((self.data, self.indices, self.indptr), shape=self.shape)


def _lp_matrix(Gn: np.ndarray, M: int, K: int, k: int) -> _CSC:
    """The constraint matrix of :func:`_multi_lambda_lp`, CSC, in one construction.

    Rows: ``G mu - s <= Pn`` (``M*K`` rows), ``-mu <= 0``, ``-s <= 0``, ``mu <= 1e6``; columns
    ``mu`` (``M*k``) then ``s`` (``M``). The same canonical matrix (sorted indices, no stored
    zeros) as stacking the blocks with ``scipy.sparse.vstack``/``hstack`` (tests/unit/
    test_bernstein.py compares them), without the block machinery's overhead per call. Every
    (row, column) occurs once, so the canonical form is: drop the zeros, sort by (column, row).
    """
    n_mu = M * k
    n = n_mu + M
    r1 = np.repeat(np.arange(M * K), k)
    c1 = (np.arange(M)[:, None, None] * k + np.arange(k)[None, None, :]).repeat(K, axis=1).ravel()
    d1 = Gn.ravel()
    r2 = np.arange(M * K)
    c2 = n_mu + np.repeat(np.arange(M), K)
    r3 = M * K + np.arange(n)
    r4 = M * K + n + np.arange(n_mu)
    rows = np.concatenate([r1, r2, r3, r4])
    cols = np.concatenate([c1, c2, np.arange(n), np.arange(n_mu)])
    data = np.concatenate([d1, -np.ones(M * K), -np.ones(n), np.ones(n_mu)])
    keep = data != 0
    rows, cols, data = rows[keep], cols[keep], data[keep]
    order = np.lexsort((rows, cols))
    indptr = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(np.bincount(cols, minlength=n), out=indptr[1:])
    return _CSC(shape=(M * K + n + n_mu, n), indptr=indptr, indices=rows[order], data=data[order])


def search_tree(p: UnitPolynomial, gs: Sequence[UnitPolynomial], *, max_boxes: int = 200_000,
                max_level: int = 40, deadline: float | None = None,
                stop_on_counterexample: bool = True, use_lp: bool = True,
                lp_min_level: int = 0, lp_max_boxes: int = 400) -> SearchResult:
    """Find a Bernstein tree in floating point; the caller re-checks it exactly."""
    shape = p.coeffs.shape
    n = len(shape)
    k = len(gs)
    if deadline is not None and time.perf_counter() > deadline:
        # the budget holds for the exact root decisions below too: a run out of time proves nothing more
        return SearchResult(None, 0, [], "time budget exhausted")
    # the root box decided in exact integers first (a third of the pieces of a configuration):
    # every coefficient of p >= 0 is a P leaf, every coefficient of some g_i < 0 an X leaf; the
    # same priority as the float tests below, a few integer comparisons instead of the float arrays
    if min(bernstein_int(p).flat) >= 0:
        return SearchResult(BernsteinTree([Leaf("P")]), 1, [])
    for i, g in enumerate(gs):
        if max(bernstein_int(g).flat) < 0:
            return SearchResult(BernsteinTree([Leaf("X", index=i)]), 1, [])
    # then a single multiplier, also in exact integers (the next priority of the float tests):
    # most of the remaining root boxes are decided so, without the float arrays of a level;
    # finalize_tree turns the leaf into its exact multiplier and check_tree re-checks it
    for i, g in enumerate(gs):
        if _exact_single_lambda(bernstein_int(p), bernstein_int(g)) is not None:
            return SearchResult(BernsteinTree([("L1", i)]), 1, [])
    Pf, norm_p = _float_bernstein(p)
    gnorm = [_float_bernstein(g) for g in gs]
    norm_g = [m for _, m in gnorm]
    # every box's float Bernstein tensors of p and the g_i in one array (k + 1, boxes, *shape):
    # A[0] is p, A[i + 1] is g_i, so a bisection is one tensordot for all of them
    A = np.stack([Pf] + [x for x, _ in gnorm])[:, None]
    # per box: level and index per axis (exact position in the unit cube)
    level = np.zeros((1, n), dtype=np.int64)
    index = np.zeros((1, n), dtype=np.int64)
    ids = np.zeros(1, dtype=np.int64)
    decided: dict[int, object] = {}
    children: dict[int, tuple[int, int, int]] = {}
    next_id = 1
    total = 0
    cex: list[tuple[float, ...]] = []
    corner_idx = [tuple((0 if (c >> a) & 1 == 0 else shape[a] - 1) for a in range(n))
                  for c in range(2 ** n)]
    active_axes = [a for a in range(n) if shape[a] > 1]
    # axes permutation taking tensordot's output (new axis first) back to (poly, box, axis 0, ...)
    back_perm = [tuple(list(range(1, a + 3)) + [0] + list(range(a + 3, n + 2))) for a in range(n)]
    # flat positions of the box corners in a (box, -1) reshape
    corner_flat = np.array([np.ravel_multi_index(c, shape) for c in corner_idx], dtype=np.intp)
    while len(ids):
        N = len(ids)
        total += N
        if total > max_boxes:
            return SearchResult(None, total, cex, f"more than {max_boxes} boxes")
        if deadline is not None and time.perf_counter() > deadline:
            return SearchResult(None, total, cex, "time budget exhausted")
        A2 = A.reshape(k + 1, N, -1)
        P2 = A2[0]
        pabs = np.abs(P2).max(axis=1)
        pmin = P2.min(axis=1)
        proven = pmin >= -1e-12 * pabs
        undecided = ~proven
        excl_by = np.full(N, -1)
        lam_by = np.full(N, -1)
        if k:
            # every constraint at once, (k, N, coefficients): the same elementwise float operations
            # as one constraint at a time, and each box takes the first constraint that decides it
            G3 = A2[1:]
            gabs3 = np.abs(G3).max(axis=2)
            exm = (G3.max(axis=2) < -1e-10 * gabs3) & undecided
            excl_by = np.where(exm.any(axis=0), exm.argmax(axis=0), -1)
        undecided &= excl_by < 0
        if k and undecided.any():
            u = np.nonzero(undecided)[0]
            P2u = P2[u]
            G3u = G3[:, u]
            tiny = 1e-13 * np.maximum(np.abs(G3u).max(axis=2, keepdims=True), 1e-300)
            pos = G3u > tiny
            neg = G3u < -tiny
            zer = ~(pos | neg)
            with np.errstate(divide="ignore", invalid="ignore"):
                ratio = P2u[None] / G3u
            U = np.where(pos, ratio, np.inf).min(axis=2)
            L = np.maximum(np.where(neg, ratio, -np.inf).max(axis=2), 0.0)
            ptol = 1e-12 * np.abs(P2u).max(axis=1, keepdims=True)
            zero_ok = np.where(zer, (P2u >= -ptol)[None], True).all(axis=2)
            ok = zero_ok & (L <= U * (1 + 1e-9) + 1e-300)
            has = ok.any(axis=0)
            lam_by[u[has]] = ok.argmax(axis=0)[has]
            undecided &= lam_by < 0
        # counterexample hints at box corners, before the LP: a box with a corner in the region
        # where p < 0 has no certificate (a corner coefficient is the value there), so its LP
        # would be wasted, and a counterexample search stops here without solving any LP
        if undecided.any():
            corners = A2[:, :, corner_flat]  # (k + 1, boxes, corners): the values there
            corners_p = corners[0]
            inside = (corners[1:] >= 0).all(axis=0)
            bad = (corners_p < -1e-9 * pabs[:, None]) & inside & undecided[:, None]
            for bi, ci in zip(*np.nonzero(bad)):
                if len(cex) >= 8:
                    break
                c = corner_idx[ci]
                pt = tuple(float(index[bi, a] + (1 if c[a] else 0)) / 2.0 ** level[bi, a]
                           for a in range(n))
                cex.append(pt)
            if cex and stop_on_counterexample:
                return SearchResult(None, total, cex, "counterexample candidate")
            hopeless = bad.any(axis=1)
        else:
            hopeless = np.zeros(N, dtype=bool)
        # several multipliers at once: one LP (Clarabel) for the boxes still undecided
        lm_by: dict[int, list[float]] = {}
        if k >= 2 and undecided.any() and use_lp:
            cand = np.nonzero(undecided & ~hopeless & (level.sum(axis=1) >= lp_min_level))[0][:lp_max_boxes]
            if len(cand):
                sols = _multi_lambda(P2[cand], [G3[i][cand] for i in range(k)])
                for j, mus in zip(cand, sols):
                    if mus is not None:
                        lm_by[int(j)] = mus
                        undecided[j] = False
        for j in np.nonzero(proven)[0]:
            decided[int(ids[j])] = Leaf("P")
        for j in np.nonzero(excl_by >= 0)[0]:
            decided[int(ids[j])] = Leaf("X", index=int(excl_by[j]))
        for j in np.nonzero(lam_by >= 0)[0]:
            decided[int(ids[j])] = ("L1", int(lam_by[j]))
        for j, mus in lm_by.items():
            # mu in the scale of the exact integer tensors: T_p - sum mu_i (m_p/m_i) T_i >= 0
            decided[int(ids[j])] = ("LM", tuple((i, m * norm_p / norm_g[i]) for i, m in enumerate(mus) if m > 0))
        und = np.nonzero(undecided)[0]
        if not len(und):
            break
        if not active_axes:
            return SearchResult(None, total, cex, "constant polynomial is negative")
        # choose split axis: largest normalised Bernstein variation (p and undecided g's)
        var = np.zeros((len(und), n))
        Au = A[:, und]
        Pu = Au[0]
        scale_p = np.maximum(np.abs(Pu.reshape(len(und), -1)).max(axis=1), 1e-300)
        for a in active_axes:
            var[:, a] = np.abs(np.diff(Pu, axis=a + 1)).reshape(len(und), -1).max(axis=1) / scale_p
        if k:
            # every constraint at once (same elementwise operations); the terms are added to var
            # one constraint after the other, in the order of before
            nu = len(und)
            Gu3 = Au[1:]  # (k, boxes, *shape)
            G2u = Gu3.reshape(k, nu, -1)
            mixed = (G2u.max(axis=2) >= 0) & (G2u.min(axis=2) < 0)
            sg = np.maximum(np.abs(G2u).max(axis=2), 1e-300)
            terms = np.zeros((k, nu, n))
            for a in active_axes:
                terms[:, :, a] = mixed * np.abs(np.diff(Gu3, axis=a + 2)).reshape(k, nu, -1).max(axis=2) / sg
            for i in range(k):
                var[:, active_axes] += terms[i][:, active_axes]
        # never split an axis beyond max_level; prefer coarse axes when variations tie
        lv = level[und]
        var = var * (1.0 + 1e-6 * (max_level - lv))
        var[lv >= max_level] = -1.0
        for a in range(n):
            if a not in active_axes:
                var[:, a] = -2.0
        axis = var.argmax(axis=1)
        if (var.max(axis=1) < 0).any():
            return SearchResult(None, total, cex, f"box side below 2^-{max_level}")
        newA = []
        newL, newI, newIds = [], [], []
        for a in active_axes:
            sel = und[axis == a]
            if not len(sel):
                continue
            Lm, Rm = _halving_float(shape[a] - 1)
            perm = back_perm[a]
            for M, off in ((Lm, 0), (Rm, 1)):
                # tensordot puts the new axis first; transpose(perm) = moveaxis(., 0, a + 2), the
                # same view without moveaxis's Python-level checks
                newA.append(np.tensordot(M, A[:, sel], axes=([1], [a + 2])).transpose(perm))
                lvl = level[sel].copy()
                lvl[:, a] += 1
                ind = index[sel].copy()
                ind[:, a] = 2 * ind[:, a] + off
                newL.append(lvl)
                newI.append(ind)
            cnt = len(sel)
            left_ids = np.arange(next_id, next_id + cnt)
            right_ids = np.arange(next_id + cnt, next_id + 2 * cnt)
            next_id += 2 * cnt
            for pid, lid, rid in zip(ids[sel], left_ids, right_ids):
                children[int(pid)] = (a, int(lid), int(rid))
            newIds.append(left_ids)
            newIds.append(right_ids)
        # keep the same order as newA (left block then right block per axis)
        A = np.concatenate(newA, axis=1)
        level = np.concatenate(newL)
        index = np.concatenate(newI)
        ids = np.concatenate(newIds)
    # build preorder
    nodes: list = []
    stack = [0]
    while stack:
        nid = stack.pop()
        if nid in children:
            a, l, r = children[nid]
            nodes.append(("S", a))
            stack.append(r)
            stack.append(l)
        else:
            nodes.append(decided[nid])
    return SearchResult(BernsteinTree(nodes), total, cex)


def _round_multipliers(mus, tmap, scales, path) -> Leaf:
    """Rational multipliers from an LP's float ones, accepted only if the exact check passes."""
    if not all(math.isfinite(mu) for _, mu in mus):
        # an inf / nan from a float solver has no rational value (Fraction() would raise
        # OverflowError / ValueError, a traceback): no multipliers, the caller may refine
        raise CertificateError(f"LP multipliers at {path or 'root'} are not finite: {list(mus)}")
    last = None
    s0n, s0d = scales[0].numerator, scales[0].denominator
    ratios = [(i, float(mu).as_integer_ratio()) for i, mu in mus]
    for den in (10**3, 10**6, 10**9, None):
        lams = []
        for i, (n, d) in ratios:
            qn, qd = (n, d) if den is None else _limit_denominator(n, d, den)
            if qn > 0:
                # q * S_i / S_p as one Fraction (the same value as the Fraction products)
                si = scales[i + 1]
                lams.append((i, Fraction(qn * si.numerator * s0d, qd * si.denominator * s0n)))
        leaf = Leaf("L", lambdas=tuple(lams))
        try:
            _check_leaf(leaf, tmap, scales, path)
            return leaf
        except CertificateError as err:
            last = err
    raise CertificateError(f"LP multipliers do not survive exact rounding at {path or 'root'}: {last}")


def _limit_denominator(n: int, d: int, max_den: int) -> tuple[int, int]:
    """``Fraction(n, d).limit_denominator(max_den)`` as an integer pair (``d > 0``, ``n/d`` in
    lowest terms): the same continued-fraction steps and the same choice between the two last
    candidates (ties to the convergent), compared by cross-multiplication instead of
    ``Fraction`` differences; the multipliers of a search are rounded thousands of times."""
    if d <= max_den:
        return n, d
    p0, q0, p1, q1 = 0, 1, 1, 0
    nn, dd = n, d
    while True:
        a = nn // dd
        q2 = q0 + a * q1
        if q2 > max_den:
            break
        p0, q0, p1, q1 = p1, q1, p0 + a * p1, q2
        nn, dd = dd, nn - a * dd
    k = (max_den - q0) // q1
    b1n, b1d = p0 + k * p1, q0 + k * q1
    # |p1/q1 - n/d| <= |b1n/b1d - n/d|, both sides times d q1 b1d > 0
    if abs(p1 * d - n * q1) * b1d <= abs(b1n * d - n * b1d) * q1:
        return p1, q1
    return b1n, b1d


def finalize_tree(tree: BernsteinTree, p: UnitPolynomial, gs: Sequence[UnitPolynomial]) -> BernsteinTree:
    """Turn the float multiplier leaves (``("L1", i)``, ``("LM", mus)``) into exact ``L`` leaves
    by an exact walk; each new leaf has passed the exact leaf check.

    The walk carries only the tensors the float leaves below a node need (``p`` and their
    ``g_i``) and skips subtrees without such leaves: ``P`` and ``X`` leaves are already exact and
    left to :func:`check_tree`, which the caller runs on the whole tree. Raises
    :class:`CertificateError` if a multiplier fails exactly (the caller may refine).
    """
    nodes = tree.nodes
    out = list(nodes)
    scales = [p.scale] + [g.scale for g in gs]
    shape = p.coeffs.shape
    need: list[frozenset[int]] = [frozenset()] * len(nodes)
    ends = [0] * len(nodes)

    def scan(i: int) -> int:
        node = nodes[i]
        if isinstance(node, tuple) and node[0] == "S":
            j = scan(i + 1)
            ends[i] = scan(j)
            need[i] = need[i + 1] | need[j]
            return ends[i]
        if isinstance(node, tuple) and node[0] == "L1":
            need[i] = frozenset((0, node[1] + 1))
        elif isinstance(node, tuple) and node[0] == "LM":
            need[i] = frozenset([0] + [j + 1 for j, _ in node[1]])
        ends[i] = i + 1
        return i + 1

    scan(0)

    def walk(i: int, tens: dict[int, np.ndarray], path: str) -> None:
        node = nodes[i]
        if isinstance(node, tuple) and node[0] == "S":
            ax = node[1]
            Lm, Rm = _halving_int(shape[ax] - 1)
            for child, M, side in ((i + 1, Lm, "L"), (ends[i + 1], Rm, "R")):
                keys = sorted(need[child])
                if keys:
                    sub = _gcd_normalise([_apply_axis(M, tens[key], ax) for key in keys])
                    walk(child, dict(zip(keys, sub)), path + f"{ax}{side}")
            return
        if isinstance(node, tuple) and node[0] == "L1":
            gi = node[1]
            mu = _exact_single_lambda(tens[0], tens[gi + 1])
            if mu is None:
                raise CertificateError(f"exact multiplier for g{gi} failed at {path or 'root'}")
            lam = mu * scales[gi + 1] / scales[0]
            leaf = Leaf("L", lambdas=((gi, lam),))
            out[i] = leaf
            _check_leaf(leaf, tens, scales, path)
            return
        if isinstance(node, tuple) and node[0] == "LM":
            out[i] = _round_multipliers(node[1], tens, scales, path)

    if need[0]:
        walk(0, {key: bernstein_int(p) if key == 0 else bernstein_int(gs[key - 1]) for key in need[0]}, "")
    return BernsteinTree(out)
