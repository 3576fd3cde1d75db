"""The safety-oriented connected cruise controller ``eq:safecontroller``.

    u(h, v, v1) = A(h) (V(h) - v) + B(h) (W(v1) - v)

with the range policy ``V`` (``eq:rangepolicy``), speed policy ``W`` (``eq:speedpolicy``)
and gains ``A``, ``B`` (``eq:A(s,h1)``, ``eq:B(s,h1)``). The paper uses the same law twice:
fed by V2X data ``(h^c, v1^c)`` it is the CCC, fed by radar ``(h^r, v1^r)`` the ACC
(:data:`acc_command` is :func:`ccc_command`).

Three forms, which the tests check agree:

* :func:`ccc_command` -- numpy float64, vectorised and broadcasting (simulation);
* :func:`ccc_command_exact` -- exact :class:`~fractions.Fraction` at one rational state;
* :func:`ccc_law_pieces` -- the law as polynomial pieces (sympy, rational coefficients)
  on closed regions, for the verifier.

The jump at ``h = h_CC`` (tapered only): ``A`` jumps from ``alpha`` to ``alpha_cc``. The
pointwise law uses the paper's convention ``A(h_CC) = alpha``; the pieces of BOTH sides
include the boundary ``h = h_CC`` (closed regions), so a verifier that proves every piece
on its closed region checks both laws there, as docs/verification.md#the-pieces requires.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from fractions import Fraction

import numpy as np
import sympy

from .ccc import CCCParams, CCCVariant
from .errors import ConfigError
from .exact import to_fraction
from .gains import gain_A, gain_A_exact, gain_B, gain_B_exact
from .range_policy import (
    _arr,
    range_policy,
    range_policy_exact,
    speed_policy,
    speed_policy_exact,
)
from .symbols import as_expr, h as H, rational, v as V, v1 as V1

__all__ = [
    "ccc_command",
    "acc_command",
    "ccc_command_exact",
    "acc_command_exact",
    "LawPiece",
    "ccc_law_pieces",
]


def ccc_command(params: CCCParams, h: np.ndarray, v: np.ndarray, v1: np.ndarray) -> np.ndarray:
    """Commanded acceleration of the CCC (``eq:safecontroller``), numpy.

    Parameters
    ----------
    params : CCCParams
        Controller parameters (any variant).
    h : array_like
        Headway [m].
    v : array_like
        Truck speed [m/s].
    v1 : array_like
        Preceding-vehicle speed [m/s].

    Returns
    -------
    numpy.ndarray
        ``u = A(h) (V(h) - v) + B(h) (W(v1) - v)`` [m/s^2], float64, the broadcast shape of
        the inputs. Not saturated (see :func:`controllers.saturation.saturate`).
    """
    h, v, v1 = _arr(h), _arr(v), _arr(v1)
    u = gain_A(h, params) * (range_policy(h, params) - v) + gain_B(h, params) * (
        speed_policy(v1, params) - v
    )
    return np.asarray(u, dtype=np.float64)


#: The ACC is the same law fed by radar ``(h^r, v1^r)`` (paper, ``eq:safetyfilter``).
acc_command = ccc_command


def ccc_command_exact(params: CCCParams, h: object, v: object, v1: object) -> Fraction:
    """Exact commanded acceleration [m/s^2] at a rational state ``(h, v, v1)`` ([m], [m/s], [m/s]).

    Same conventions as :func:`ccc_command`; at ``h == h_CC`` exactly ``A = alpha``.
    """
    h, v, v1 = to_fraction(h, "h"), to_fraction(v, "v"), to_fraction(v1, "v1")
    return gain_A_exact(h, params) * (range_policy_exact(h, params) - v) + gain_B_exact(
        h, params
    ) * (speed_policy_exact(v1, params) - v)


acc_command_exact = ccc_command_exact


# --------------------------------------------------------------------------------------
# polynomial pieces
# --------------------------------------------------------------------------------------
_ALLOWED = {H, V, V1}


_rat = rational  # Fraction -> sympy.Rational, exactly
_REGION_VARS = frozenset({H, V1})


def _plain_degree(expr: sympy.Expr, allowed) -> int | None:
    """Total degree of ``expr`` if it is built from rational numbers, symbols of ``allowed``,
    ``+``, ``*`` and powers with natural exponents only, else ``None`` (undecided here).

    Such a tree is a polynomial in ``allowed`` with rational coefficients; its total degree is
    at most the returned bound (``Add``: max, ``Mul``: sum, ``Pow``: times the exponent),
    which is exact for the expanded expressions of :func:`ccc_law_pieces` (a bound above 1 for
    a region only sends it to the sympy test, which decides).
    """
    if expr.is_Symbol:
        return 1 if expr in allowed else None
    if expr.is_Rational:
        return 0
    if expr.is_Add:
        out = 0
        for a in expr.args:
            d = _plain_degree(a, allowed)
            if d is None:
                return None
            out = max(out, d)
        return out
    if expr.is_Mul:
        out = 0
        for a in expr.args:
            d = _plain_degree(a, allowed)
            if d is None:
                return None
            out += d
        return out
    if expr.is_Pow:
        base, ex = expr.args
        if not (ex.is_Integer and ex >= 0):
            return None
        d = _plain_degree(base, allowed)
        return None if d is None else d * int(ex)
    return None


@dataclass(frozen=True, kw_only=True)
class LawPiece:
    """One polynomial piece of the CCC law.

    Attributes
    ----------
    expr : sympy.Expr
        ``u`` [m/s^2] on this piece: a polynomial in ``h, v, v1``
        (:mod:`controllers.symbols`) with rational coefficients.
    region : tuple of sympy.Expr
        The piece holds on the CLOSED region ``{g >= 0 for every g in region}``; every
        ``g`` is affine in ``h`` and ``v1`` (``v`` is unconstrained).
    meaning : str
        The piece in words, e.g. ``"range policy saturated at v_max, taper of B, lead
        slower than v_max"``.
    label : str
        Short id, e.g. ``"h in [h_go, h_CC], v1 <= v_max"``.
    """

    expr: sympy.Expr
    region: tuple[sympy.Expr, ...]
    meaning: str
    label: str

    def __post_init__(self) -> None:
        expr = as_expr(self.expr)
        object.__setattr__(self, "expr", expr)
        object.__setattr__(self, "region", tuple(as_expr(g) for g in self.region))
        # fast path (issue 14): a plain tree of rationals, allowed symbols, + * and natural
        # powers is a polynomial with rational coefficients, which the sympy tests below accept
        # too; anything else goes to those tests, which decide (and word the error) as before
        if _plain_degree(expr, _ALLOWED) is not None and all(
                (d := _plain_degree(g, _REGION_VARS)) is not None and d <= 1 for g in self.region):
            return
        if not expr.free_symbols <= _ALLOWED or not expr.is_polynomial(H, V, V1):
            raise ConfigError(
                f"LawPiece {self.label!r}: expr = {expr}: must be a polynomial in h, v, v1 "
                "(controllers.symbols)"
            )
        if not all(c.is_Rational for c in sympy.Poly(expr, H, V, V1).coeffs()):
            raise ConfigError(f"LawPiece {self.label!r}: expr = {expr}: coefficients must be rational")
        for g in self.region:
            if (
                not g.free_symbols <= {H, V1}
                or not g.is_polynomial(H, V1)
                or sympy.Poly(g, H, V1).total_degree() > 1
                or not all(c.is_Rational for c in sympy.Poly(g, H, V1).coeffs())
            ):
                raise ConfigError(
                    f"LawPiece {self.label!r}: region g = {g}: must be affine in h and v1 "
                    "with rational coefficients"
                )

    @functools.cached_property
    def _terms(self) -> tuple[tuple[tuple[int, int, int], Fraction], ...]:
        return tuple(
            (m, Fraction(int(c.p), int(c.q))) for m, c in sympy.Poly(self.expr, H, V, V1).terms()
        )

    @functools.cached_property
    def _region_terms(self) -> tuple[tuple[Fraction, Fraction, Fraction], ...]:
        out = []
        for g in self.region:
            p = sympy.Poly(g, H, V1)
            c = {m: Fraction(int(x.p), int(x.q)) for m, x in p.terms()}
            out.append((c.get((0, 0), Fraction(0)), c.get((1, 0), Fraction(0)), c.get((0, 1), Fraction(0))))
        return tuple(out)

    def contains(self, h: object, v1: object) -> bool:
        """Exactly: is ``(h, v1)`` ([m], [m/s]) in the closed region of this piece?"""
        h, v1 = to_fraction(h, "h"), to_fraction(v1, "v1")
        return all(c0 + ch * h + cv1 * v1 >= 0 for c0, ch, cv1 in self._region_terms)

    def evaluate_exact(self, h: object, v: object, v1: object) -> Fraction:
        """Exact value [m/s^2] of :attr:`expr` at a rational point (whether or not it is in the region)."""
        x = (to_fraction(h, "h"), to_fraction(v, "v"), to_fraction(v1, "v1"))
        total = Fraction(0)
        for (i, j, k), c in self._terms:
            total += c * x[0] ** i * x[1] ** j * x[2] ** k
        return total


def ccc_law_pieces(params: CCCParams) -> list[LawPiece]:
    """The CCC law as polynomial pieces on closed regions of ``(h, v1)``.

    The headway axis ``h >= 0`` is cut into intervals on which ``V``, ``A`` and ``B`` are
    polynomial:

    * tapered: ``[0, h_st], [h_st, h_go], [h_go, h_CC], [h_CC, inf)``;
    * plain: ``[0, h_st], [h_st, h_go], [h_go, inf)``;
    * molnar (``V`` not floored): ``[0, h_go], [h_go, inf)``;

    (an empty interval ``[0, 0]`` when ``h_st = 0`` is left out), each times the ``W``
    split ``v1 <= v_max`` (``W = v1``, region also ``v1 >= 0``) / ``v1 >= v_max``
    (``W = v_max``). Where ``B = 0`` on an interval (``h >= h_CC``, or ``beta = 0``) the
    law does not depend on ``v1`` and the ``W`` split is omitted (region ``v1 >= 0``).

    Guarantees (tested): the regions cover ``h >= 0, v1 >= 0``; a piece whose region
    contains a point evaluates to :func:`ccc_command_exact` there, and overlapping pieces
    agree, EXCEPT on the jump ``h = h_CC`` (tapered): the pieces of both sides include
    ``h = h_CC``; the ``[h_go, h_CC]`` pieces give ``alpha (v_max - v)`` (the pointwise
    convention ``A(h_CC) = alpha``) and the ``[h_CC, inf)`` piece gives
    ``alpha_cc (v_max - v)``. A verifier proving each piece on its closed region therefore
    checks both laws at ``h = h_CC`` (docs/verification.md#the-pieces).

    Parameters
    ----------
    params : CCCParams
        Controller parameters.

    Returns
    -------
    list of LawPiece
        In order of increasing ``h``, ``v1 <= v_max`` before ``v1 >= v_max``.
    """
    h_st, kappa, v_max = _rat(params.h_st), _rat(params.kappa), _rat(params.v_max)
    alpha, beta, alpha_cc = _rat(params.alpha), _rat(params.beta), _rat(params.alpha_cc)
    h_go, h_cc, delta = _rat(params.h_go), _rat(params.h_cc), _rat(params.delta)
    zero = sympy.Integer(0)
    v_lin = kappa * (H - h_st)

    # (lo, hi or None, lo name, hi name, V, A, B, words for V/A/B)
    intervals: list[tuple] = []
    if params.variant is CCCVariant.MOLNAR:
        intervals += [
            (zero, h_go, "0", "h_go", v_lin, alpha, beta,
             "linear range policy kappa (h - h_st), not floored at 0, full B = beta"),
            (h_go, None, "h_go", "inf", v_max, alpha, beta,
             "range policy saturated at v_max, full B = beta"),
        ]
    else:
        intervals += [
            (zero, h_st, "0", "h_st", zero, alpha, beta,
             "range policy at 0 (stopping band), full B = beta"),
            (h_st, h_go, "h_st", "h_go", v_lin, alpha, beta,
             "linear range policy kappa (h - h_st), full B = beta"),
        ]
        if params.variant is CCCVariant.TAPERED:
            intervals += [
                (h_go, h_cc, "h_go", "h_CC", v_max, alpha, beta * (h_cc - H) / delta,
                 "range policy saturated at v_max, taper of B, A = alpha "
                 "(includes the jump h = h_CC with the convention A(h_CC) = alpha)"),
                (h_cc, None, "h_CC", "inf", v_max, alpha_cc, zero,
                 "cruise control alpha_cc (v_max - v), B = 0 "
                 "(includes the jump h = h_CC with A = alpha_cc)"),
            ]
        else:
            intervals += [
                (h_go, None, "h_go", "inf", v_max, alpha, beta,
                 "range policy saturated at v_max, full B = beta"),
            ]

    pieces: list[LawPiece] = []
    for lo, hi, lo_name, hi_name, v_pol, a_gain, b_gain, words in intervals:
        if hi is not None and hi <= lo:  # [0, 0] when h_st = 0: covered by the next interval
            continue
        h_region: tuple[sympy.Expr, ...] = (H - lo,) if hi is None else (H - lo, hi - H)
        interval = f"h in [{lo_name}, {hi_name}]" if hi is not None else f"h in [{lo_name}, inf)"
        a_term = a_gain * (v_pol - V)
        if sympy.expand(b_gain) == 0:
            pieces.append(LawPiece(
                expr=sympy.expand(a_term),
                region=h_region + (V1,),
                meaning=words + ", law independent of the lead speed",
                label=interval,
            ))
            continue
        pieces.append(LawPiece(
            expr=sympy.expand(a_term + b_gain * (V1 - V)),
            region=h_region + (V1, v_max - V1),
            meaning=words + ", lead slower than v_max (W = v1)",
            label=f"{interval}, v1 <= v_max",
        ))
        pieces.append(LawPiece(
            expr=sympy.expand(a_term + b_gain * (v_max - V)),
            region=h_region + (V1 - v_max,),
            meaning=words + ", lead at or above v_max (W = v_max)",
            label=f"{interval}, v1 >= v_max",
        ))
    return pieces
