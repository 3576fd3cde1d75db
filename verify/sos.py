"""Sum-of-squares (Putinar) certificates with exact rational re-checking.

Claim: ``p(x) >= 0`` for every ``x`` in ``K = {x : g_i(x) >= 0 for all i}``. A certificate
is a Putinar representation (Putinar 1993, "Positive polynomials on compact
semi-algebraic sets", Indiana Univ. Math. J. 42(3))::

    p(x) + slack = s_0(x) + sum_i s_i(x) g_i(x),     s_j(x) = z_j(x)^T Q_j z_j(x),

with monomial vectors ``z_j``, rational symmetric positive semidefinite Gram matrices
``Q_j`` and an exact constant ``slack >= 0``. Every ``s_j`` is then a sum of squares, so
the right-hand side is ``>= 0`` on ``K`` and ``p >= -slack`` there. ``slack = 0`` is an exact
certificate (verdict ``certified``); ``0 < slack <= tolerance`` proves ``p >= -tolerance``
(verdict ``certified-with-tolerance``, docs/verdicts.md#certified-with-tolerance).

How a certificate is found (:func:`sos_certify`), following Peyrl & Parrilo 2008
("Computing sum of squares decompositions with rational coefficients", Theor. Comput.
Sci. 409(2)):

1. Boxed variables are mapped affinely, ``x = c + w y`` (``w`` a power of two, ``c`` the
   point of the box nearest to 0, so ``c = 0`` when the box contains 0) and ``p``, ``g_i``
   divided by powers of
   two, so the floating-point problem is well conditioned. The map is undone exactly at the
   end: a Gram matrix ``Q_y`` becomes the congruence ``T^T Q_y T`` (PSD again) where
   ``z_y(y) = T z_x(x)``.
2. cvxpy + Clarabel solve the SDP "coefficients match, ``Q_j - t I >= 0``, maximise
   ``t``": the Gram matrices are pushed into the interior of the PSD cone, because exact
   rounding needs strict feasibility.
3. The Gram matrices are rounded to a dyadic grid and projected EXACTLY (rational
   arithmetic) onto the affine space of coefficient matching, so the identity holds with
   zero residual: Peyrl & Parrilo's orthogonal projection for ``Q_0`` (each entry of a
   class ``alpha + beta = gamma`` absorbs ``1/n_gamma`` of the residual at ``gamma``), and
   an exact minimum-norm correction of the other multipliers for monomials ``Q_0`` cannot
   reach.
4. Every projected matrix is checked PSD by exact ``L D L^T``, and the whole certificate is
   re-checked by the solver-independent :func:`check_sos_certificate` before it is
   returned. A float solver status is never a proof: if any exact step fails the result is
   ``None``.

Polynomials that touch zero on ``K``. If ``p(x*) = 0`` at some ``x*`` in ``K`` every Gram
matrix with ``z_j(x*) != 0`` (times ``g_j(x*) > 0``) is singular, so no certificate lies in
the interior and rounding plus projection generically leaves the PSD cone. Two remedies
are built in. (i) Facial reduction at the origin of the scaled coordinates: monomials
whose diagonal Gram entries the solver drives to zero are removed from the bases (and
multipliers that must vanish are dropped), and the SDP is solved again in the smaller face;
this handles a zero at the origin ``y = 0`` (e.g. the corner ``b = v = v1 = 0`` of a box with
``lo = 0``) and zeros on faces through it (``b (1 + v)`` on ``b = 0``). (ii) If the margin
says ``p`` touches zero, the pseudo-moments of the SDP (duals of coefficient matching)
estimate the zero; if a simple rational point nearby (denominator <= 1000, snapped to the
box faces) is an exact zero of ``p`` on ``K``, the coordinates are centred there and (i) is
tried again (e.g. ``(v - 1/2)^2`` on ``[0, 1]`` or a zero at the far corner). Anything else
-- several isolated zeros, irrational zeros, zero curves not through the centre, double
roots in awkward places -- usually makes :func:`sos_certify` return ``None``; the
certification engine then uses its exact Bernstein branch-and-bound prover for that
piece, or allows a tolerance (``tolerance > 0`` adds ``slack = tolerance``, which restores
strict feasibility).

Constraint numbering. With ``box = {name: (lo, hi)}`` the constraint list of the claim is
``list(constraints)`` followed, for every boxed variable in ``variables`` order, by
``x - lo``, ``hi - x`` and ``(x - lo)(hi - x)``, then by the pairwise products of the
half-spaces of different boxed variables (see :func:`box_constraints`).
:attr:`SOSTerm.constraint` indexes that combined list (``None`` for ``s_0``); the box is
recorded in the certificate and the checker must be given the same box. Each product is
just one more constraint ``g >= 0`` of the list, so the certificate stays of Putinar form
over that list (over the box alone it is a truncated Schmuedgen/Handelman one). Soundness
never needs Putinar's Archimedean assumption; only the existence of a certificate does
(a box makes ``K`` Archimedean).
"""

from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass, field
from fractions import Fraction
from itertools import combinations_with_replacement
from typing import Any, Mapping, Sequence

import numpy as np
import sympy

from controllers.errors import CertificateError, ConfigError
from controllers.exact import fraction_str, to_fraction
from controllers.symbols import as_expr

from ._exact_linalg import psd_violation, solve_consistent, symmetry_violation

__all__ = [
    "Poly",
    "SOSTerm",
    "SOSCertificate",
    "polynomial_from_sympy",
    "box_constraints",
    "sos_certify",
    "check_sos_certificate",
]

Poly = dict[tuple[int, ...], Fraction]
"""Exact polynomial: exponent tuple (one entry per variable) -> nonzero Fraction."""

BoxSpec = Mapping[str, tuple[Any, Any]]

JSON_FORMAT = "cbfcert-sos-putinar"
JSON_VERSION = 1

# Numerical knobs of the search (never on the proof path).
_T_CAP = 1.0  # upper bound on the interior margin t (keeps the SDP bounded)
_TRACE_CAP = 1e4  # bound on sum of traces (normalised problem), keeps the SDP bounded
_T_POSITIVE = 1e-10  # margin above which rounding is attempted
_T_INFEASIBLE = -1e-6  # margin below which the degree is given up (p not SOS-representable)
_T_TOUCHING = 1e-8  # t in [_T_INFEASIBLE, this]: p seems to touch zero (centre there)
_DROP_DIAGONAL = 1e-6  # facial reduction: diagonal entries below this are removed
_FACIAL_ROUNDS = 4
_MAX_MONOMIALS = 4000  # refuse relaxations with more coefficient monomials than this
_PRODUCT_HALF_DEGREE = 1  # largest half-degree of a box-product multiplier


# --------------------------------------------------------------------------- certificate


@dataclass(frozen=True, kw_only=True)
class SOSTerm:
    """One sum-of-squares multiplier ``s = z^T Q z`` of a Putinar certificate.

    Attributes
    ----------
    constraint
        Index into the claim's constraint list (user constraints, then box constraints),
        or ``None`` for the free term ``s_0``. ``-1`` is accepted and stored as ``None``.
    basis
        Monomial vector ``z``: distinct exponent tuples, one entry per variable.
    gram
        Rational Gram matrix ``Q`` (``len(basis)`` square; symmetric PSD in a valid
        certificate, which :func:`check_sos_certificate` decides exactly).
    """

    constraint: int | None
    basis: tuple[tuple[int, ...], ...]
    gram: tuple[tuple[Fraction, ...], ...]

    def __post_init__(self) -> None:
        c = self.constraint
        if c is not None:
            if isinstance(c, bool) or not isinstance(c, int) or c < -1:
                raise CertificateError(
                    f"SOS term constraint = {c!r}: must be a constraint index >= 0, "
                    "or None (or -1) for the free term s0"
                )
            if c == -1:
                c = None
        basis = _normalise_basis(self.basis)
        gram = _normalise_gram(self.gram, len(basis))
        object.__setattr__(self, "constraint", c)
        object.__setattr__(self, "basis", basis)
        object.__setattr__(self, "gram", gram)

    @property
    def half_degree(self) -> int:
        """Largest total degree of a basis monomial (``deg s = 2 * half_degree``)."""
        return max(sum(e) for e in self.basis)

    def polynomial(self) -> Poly:
        """The exact polynomial ``z^T Q z``."""
        return _gram_polynomial(self.basis, self.gram)


@dataclass(frozen=True, kw_only=True)
class SOSCertificate:
    """A Putinar certificate ``p + slack = s_0 + sum_i s_i g_i`` with exact rationals.

    Attributes
    ----------
    variables
        Variable names, in the order of the exponent tuples (e.g. ``("b", "v", "v1")``).
    degree
        Relaxation order: every ``s_i g_i`` (and ``s_0``) has total degree ``<= degree``.
    multipliers
        The SOS multipliers, one :class:`SOSTerm` per used constraint (``None`` for
        ``s_0``).
    slack
        Exact constant ``>= 0``; ``0`` for an exact certificate, else it proves
        ``p >= -slack`` (at most the tolerance the claim allows).
    box
        ``(name, lo, hi)`` per boxed variable in ``variables`` order; the box constraints
        are appended to the user constraints (see :func:`box_constraints`). Empty if none.
    """

    variables: tuple[str, ...]
    degree: int
    multipliers: tuple[SOSTerm, ...]
    slack: Fraction = Fraction(0)
    box: tuple[tuple[str, Fraction, Fraction], ...] = field(default=())

    def __post_init__(self) -> None:
        variables = self.variables
        if isinstance(variables, str) or not isinstance(variables, (tuple, list)):
            raise CertificateError(
                f"SOS certificate variables = {variables!r}: must be a sequence of names"
            )
        variables = tuple(variables)
        if not all(isinstance(x, str) and x for x in variables) or len(set(variables)) != len(
            variables
        ):
            raise CertificateError(
                f"SOS certificate variables = {variables!r}: must be distinct non-empty names"
            )
        d = self.degree
        if isinstance(d, bool) or not isinstance(d, int) or d < 0:
            raise CertificateError(f"SOS certificate degree = {d!r}: must be an integer >= 0")
        terms = self.multipliers
        if not isinstance(terms, (tuple, list)) or not all(isinstance(t, SOSTerm) for t in terms):
            raise CertificateError(
                "SOS certificate multipliers: must be a sequence of SOSTerm"
            )
        terms = tuple(terms)
        n = len(variables)
        for k, term in enumerate(terms):
            if len(term.basis[0]) != n:
                raise CertificateError(
                    f"SOS certificate multiplier {k}: basis exponents have "
                    f"{len(term.basis[0])} entries, expected {n} (one per variable {variables})"
                )
        slack = _exact_number(self.slack, "SOS certificate slack")
        if slack < 0:
            raise CertificateError(
                f"SOS certificate slack = {fraction_str(slack)}: must be >= 0"
            )
        box = _normalise_box_tuple(self.box, variables)
        object.__setattr__(self, "variables", variables)
        object.__setattr__(self, "multipliers", terms)
        object.__setattr__(self, "slack", slack)
        object.__setattr__(self, "box", box)

    @property
    def exact(self) -> bool:
        """True when ``slack == 0`` (proves ``p >= 0``, not only ``p >= -slack``)."""
        return self.slack == 0

    def to_json(self) -> dict:
        """JSON-ready dict: rationals as ``"p/q"`` strings, bases as exponent lists."""
        return {
            "format": JSON_FORMAT,
            "version": JSON_VERSION,
            "variables": list(self.variables),
            "degree": self.degree,
            "slack": fraction_str(self.slack),
            "box": [[name, fraction_str(lo), fraction_str(hi)] for name, lo, hi in self.box],
            "multipliers": [
                {
                    "constraint": term.constraint,
                    "basis": [list(e) for e in term.basis],
                    "gram": [[fraction_str(x) for x in row] for row in term.gram],
                }
                for term in self.multipliers
            ],
        }

    @classmethod
    def from_json(cls, data: object) -> "SOSCertificate":
        """Rebuild a certificate from :meth:`to_json` output, validating its shape.

        Raises
        ------
        CertificateError
            On anything malformed: wrong format tag, missing or unknown keys, wrong types,
            non-exact numbers (JSON floats are refused), ragged matrices.
        """
        where = "SOS certificate JSON"
        if not isinstance(data, Mapping):
            raise CertificateError(f"{where}: must be an object, got {type(data).__name__}")
        keys = {"format", "version", "variables", "degree", "slack", "box", "multipliers"}
        missing = keys - set(data)
        unknown = set(data) - keys
        if missing or unknown:
            raise CertificateError(
                f"{where}: keys must be exactly {sorted(keys)}; missing={sorted(missing)}, "
                f"unknown={sorted(map(str, unknown))}"
            )
        if data["format"] != JSON_FORMAT or data["version"] != JSON_VERSION:
            raise CertificateError(
                f"{where}: format={data['format']!r} version={data['version']!r}: expected "
                f"format={JSON_FORMAT!r} version={JSON_VERSION}"
            )
        variables = data["variables"]
        if not isinstance(variables, list):
            raise CertificateError(f"{where}: variables must be a list of names")
        box_raw = data["box"]
        if not isinstance(box_raw, list) or not all(
            isinstance(e, list) and len(e) == 3 and isinstance(e[0], str) for e in box_raw
        ):
            raise CertificateError(f"{where}: box must be a list of [name, lo, hi]")
        box = tuple(
            (e[0], _json_rational(e[1], f"{where}: box {e[0]} lo"),
             _json_rational(e[2], f"{where}: box {e[0]} hi"))
            for e in box_raw
        )
        raw_terms = data["multipliers"]
        if not isinstance(raw_terms, list):
            raise CertificateError(f"{where}: multipliers must be a list")
        terms = []
        for k, raw in enumerate(raw_terms):
            at = f"{where}: multiplier {k}"
            if not isinstance(raw, Mapping) or set(raw) != {"constraint", "basis", "gram"}:
                raise CertificateError(
                    f"{at}: must be an object with keys ['basis', 'constraint', 'gram']"
                )
            gram = raw["gram"]
            if not isinstance(gram, list) or not all(isinstance(row, list) for row in gram):
                raise CertificateError(f"{at}: gram must be a list of rows")
            gram_q = tuple(
                tuple(_json_rational(x, f"{at}: gram[{i}][{j}]") for j, x in enumerate(row))
                for i, row in enumerate(gram)
            )
            basis = raw["basis"]
            if not isinstance(basis, list) or not all(isinstance(e, list) for e in basis):
                raise CertificateError(f"{at}: basis must be a list of exponent lists")
            try:
                terms.append(
                    SOSTerm(
                        constraint=raw["constraint"], basis=tuple(map(tuple, basis)), gram=gram_q
                    )
                )
            except CertificateError as err:
                raise err.with_context(at) from None
        return cls(
            variables=tuple(variables),
            degree=data["degree"],
            multipliers=tuple(terms),
            slack=_json_rational(data["slack"], f"{where}: slack"),
            box=box,
        )


def _normalise_basis(basis: object) -> tuple[tuple[int, ...], ...]:
    if not isinstance(basis, (tuple, list)) or not basis:
        raise CertificateError(
            f"SOS term basis = {basis!r}: must be a non-empty sequence of exponent tuples"
        )
    out = []
    for e in basis:
        if not isinstance(e, (tuple, list)) or not all(
            isinstance(k, int) and not isinstance(k, bool) and k >= 0 for k in e
        ):
            raise CertificateError(
                f"SOS term basis monomial {e!r}: must be a tuple of integers >= 0"
            )
        out.append(tuple(int(k) for k in e))
    if len({len(e) for e in out}) != 1:
        raise CertificateError("SOS term basis: all exponent tuples must have the same length")
    if len(set(out)) != len(out):
        raise CertificateError(f"SOS term basis: monomials must be distinct, got {out}")
    return tuple(out)


def _normalise_gram(gram: object, m: int) -> tuple[tuple[Fraction, ...], ...]:
    if not isinstance(gram, (tuple, list)) or len(gram) != m:
        raise CertificateError(
            f"SOS term gram: must have {m} rows (one per basis monomial), "
            f"got {len(gram) if isinstance(gram, (tuple, list)) else type(gram).__name__}"
        )
    rows = []
    for i, row in enumerate(gram):
        if not isinstance(row, (tuple, list)) or len(row) != m:
            raise CertificateError(f"SOS term gram row {i}: must have {m} entries")
        rows.append(tuple(_exact_number(x, f"SOS term gram[{i}][{j}]") for j, x in enumerate(row)))
    return tuple(rows)


def _exact_number(x: object, name: str) -> Fraction:
    if isinstance(x, Fraction):
        return x
    if isinstance(x, int) and not isinstance(x, bool):
        return Fraction(x)
    raise CertificateError(f"{name} = {x!r}: must be an exact rational (Fraction or int)")


def _json_rational(x: object, name: str) -> Fraction:
    if isinstance(x, int) and not isinstance(x, bool):
        return Fraction(x)
    if not isinstance(x, str):
        raise CertificateError(
            f"{name} = {x!r}: must be an exact rational string such as '-3/8' "
            "(JSON floats are not exact)"
        )
    try:
        return Fraction(x.strip())
    except (ValueError, ZeroDivisionError):
        raise CertificateError(f"{name} = {x!r}: not a rational such as '-3/8'") from None


def _normalise_box_tuple(box: object, variables: tuple[str, ...]) -> tuple:
    if not isinstance(box, (tuple, list)):
        raise CertificateError(f"SOS certificate box = {box!r}: must be a sequence")
    out = []
    for e in box:
        if not isinstance(e, (tuple, list)) or len(e) != 3 or e[0] not in variables:
            raise CertificateError(
                f"SOS certificate box entry {e!r}: must be (name, lo, hi) with name in {variables}"
            )
        lo = _exact_number(e[1], f"SOS certificate box {e[0]} lo")
        hi = _exact_number(e[2], f"SOS certificate box {e[0]} hi")
        if lo > hi:
            raise CertificateError(f"SOS certificate box {e[0]} = [{lo}, {hi}]: need lo <= hi")
        out.append((e[0], lo, hi))
    order = [variables.index(e[0]) for e in out]
    if order != sorted(set(order)):
        raise CertificateError(
            "SOS certificate box: entries must be distinct and in the order of the variables"
        )
    return tuple(out)


# --------------------------------------------------------------------------- polynomials


def polynomial_from_sympy(expr: object, variables: Sequence[str]) -> Poly:
    """Exact coefficients of a polynomial sympy expression with rational coefficients.

    Parameters
    ----------
    expr
        sympy expression (or int / Fraction) in symbols whose names are in ``variables``
        (use :mod:`controllers.symbols`). Floats are refused: their binary value is not the
        decimal the user meant; write ``sympy.Rational("0.3")``.
    variables
        Variable names; exponent tuples follow this order.

    Returns
    -------
    Poly
        ``{exponent tuple: Fraction}`` without zero coefficients.

    Raises
    ------
    ConfigError
        If ``expr`` is not a polynomial in ``variables`` with rational coefficients.
    """
    names = tuple(variables)
    try:
        e = as_expr(expr)
    except (sympy.SympifyError, TypeError):
        raise ConfigError(f"polynomial {expr!r}: not a sympy expression") from None
    if e.has(sympy.Float):
        raise ConfigError(
            f"polynomial {e}: has floating-point coefficients; use exact ones "
            "(sympy.Rational('0.3'), not 0.3)"
        )
    by_name: dict[str, sympy.Symbol] = {}
    for s in e.free_symbols:
        if s.name not in names:
            raise ConfigError(
                f"polynomial {e}: symbol {s.name!r} is not one of the variables {names}"
            )
        if s.name in by_name:
            raise ConfigError(
                f"polynomial {e}: two different symbols are named {s.name!r} "
                "(use the symbols of controllers.symbols)"
            )
        by_name[s.name] = s
    gens = [by_name.get(name, sympy.Symbol(f"_sos_unused_{name}")) for name in names]
    if not gens:
        if not e.is_Rational:
            raise ConfigError(f"polynomial {e}: must be a rational constant (no variables)")
        c = Fraction(int(e.p), int(e.q))
        return {(): c} if c else {}
    try:
        P = sympy.Poly(e, *gens, domain=sympy.QQ)
    except (sympy.PolynomialError, sympy.polys.polyerrors.BasePolynomialError):
        raise ConfigError(
            f"polynomial {e}: must be a polynomial in {names} with rational coefficients"
        ) from None
    out: Poly = {}
    for monom, coeff in P.terms():
        c = Fraction(int(coeff.numerator), int(coeff.denominator))
        if c:
            out[tuple(int(k) for k in monom)] = c
    return out


def _as_poly(obj: object, variables: tuple[str, ...], what: str) -> Poly:
    """sympy expression, number or ``{exponent: coefficient}`` mapping -> exact Poly."""
    n = len(variables)
    if isinstance(obj, Mapping):
        out: Poly = {}
        for e, c in obj.items():
            if not isinstance(e, tuple) or len(e) != n or not all(
                isinstance(k, int) and not isinstance(k, bool) and k >= 0 for k in e
            ):
                raise ConfigError(f"{what}: exponent {e!r} must be a tuple of {n} integers >= 0")
            if isinstance(c, float):
                raise ConfigError(f"{what}: coefficient {c!r} is a float; use a Fraction")
            q = to_fraction(c, f"{what} coefficient of {e}")
            if q:
                out[e] = out.get(e, Fraction(0)) + q
        return {e: c for e, c in out.items() if c}
    try:
        return polynomial_from_sympy(obj, variables)
    except ConfigError as err:
        raise err.with_context(what) from None


def _degree(p: Poly) -> int:
    return max((sum(e) for e in p), default=0)


def _add_into(acc: Poly, p: Poly, scale: Fraction = Fraction(1)) -> None:
    for e, c in p.items():
        acc[e] = acc.get(e, Fraction(0)) + scale * c


def _mul(p: Poly, q: Poly) -> Poly:
    out: Poly = {}
    for e1, c1 in p.items():
        for e2, c2 in q.items():
            e = tuple(a + b for a, b in zip(e1, e2))
            out[e] = out.get(e, Fraction(0)) + c1 * c2
    return out


def _gram_polynomial(basis: Sequence[tuple[int, ...]], gram: Sequence[Sequence[Fraction]]) -> Poly:
    out: Poly = {}
    m = len(basis)
    for a in range(m):
        ea = basis[a]
        row = gram[a]
        for b in range(m):
            c = row[b]
            if c:
                e = tuple(x + y for x, y in zip(ea, basis[b]))
                out[e] = out.get(e, Fraction(0)) + c
    return out


def _normalise_box(box: BoxSpec | None, variables: tuple[str, ...]) -> tuple:
    """``{name: (lo, hi)}`` -> ``((name, lo, hi), ...)`` in variables order (ConfigError)."""
    if box is None:
        return ()
    if not isinstance(box, Mapping):
        raise ConfigError(f"box = {box!r}: must be a mapping {{name: (lo, hi)}}")
    for name in box:
        if name not in variables:
            raise ConfigError(f"box variable {name!r}: must be one of the variables {variables}")
    out = []
    for name in variables:
        if name not in box:
            continue
        rng = box[name]
        if not isinstance(rng, (tuple, list)) or len(rng) != 2:
            raise ConfigError(f"box {name} = {rng!r}: must be a pair (lo, hi)")
        lo = to_fraction(rng[0], f"box {name} lo")
        hi = to_fraction(rng[1], f"box {name} hi")
        if lo > hi:
            raise ConfigError(f"box {name} = [{lo}, {hi}]: must have lo <= hi; swap the bounds")
        out.append((name, lo, hi))
    return tuple(out)


def box_constraints(box: BoxSpec | Sequence | None, variables: Sequence[str]) -> list[Poly]:
    """The constraints a box adds, in the documented order.

    First, for every boxed variable ``x`` (in ``variables`` order): ``x - lo``, ``hi - x``
    and ``(x - lo)(hi - x)``. Then, for every pair of boxed variables ``x_j, x_k`` (``j < k``)
    the four products ``(x_j - lo_j)(x_k - lo_k)``, ``(x_j - lo_j)(hi_k - x_k)``,
    ``(hi_j - x_j)(x_k - lo_k)``, ``(hi_j - x_j)(hi_k - x_k)``. All are ``>= 0`` on the box.
    The quadratic ones let low-degree relaxations use the box with constant multipliers
    (Schmuedgen-type products of the box's half-spaces, as in Handelman certificates),
    which proves multilinear margins that vanish on a face, e.g. ``b (1 + v)``.

    Parameters
    ----------
    box
        ``{name: (lo, hi)}`` or the normalised ``((name, lo, hi), ...)`` of a certificate.
    variables
        Variable names (exponent order).
    """
    names = tuple(variables)
    entries = box if isinstance(box, (tuple, list)) else _normalise_box(box, names)
    n = len(names)
    out: list[Poly] = []
    sides: list[tuple[Poly, Poly]] = []
    for name, lo, hi in entries:
        j = names.index(name)
        unit = tuple(int(k == j) for k in range(n))
        zero = (0,) * n
        lower = {e: c for e, c in {unit: Fraction(1), zero: -lo}.items() if c}
        upper = {e: c for e, c in {unit: Fraction(-1), zero: hi}.items() if c}
        sides.append((lower, upper))
        out += [lower, upper, _clean(_mul(lower, upper))]
    for j in range(len(sides)):
        for k in range(j + 1, len(sides)):
            for sj in sides[j]:
                for sk in sides[k]:
                    out.append(_clean(_mul(sj, sk)))
    return out


def _clean(p: Poly) -> Poly:
    return {e: c for e, c in p.items() if c}


# --------------------------------------------------------------------------- checker


def check_sos_certificate(
    cert: SOSCertificate,
    p: object,
    constraints: Sequence[object],
    variables: Sequence[str],
    *,
    box: BoxSpec | None = None,
    tolerance: object = Fraction(0),
) -> None:
    """Re-check a Putinar certificate in exact rational arithmetic (no solver, no floats).

    Checks: the variables and box match the claim; ``0 <= slack <= tolerance``; every
    constraint index is valid; every basis has distinct monomials of the right length and
    respects ``cert.degree``; every Gram matrix is symmetric and PSD (exact ``L D L^T``);
    and ``s_0 + sum_i s_i g_i - (p + slack)`` is the zero polynomial, coefficient by
    coefficient.

    Parameters
    ----------
    cert
        The certificate.
    p, constraints
        The claim ``p >= 0`` on ``{g >= 0 for g in constraints}`` (sympy expressions with
        rational coefficients, or exact ``{exponent: coefficient}`` mappings).
    variables
        Variable names of the claim.
    box
        ``{name: (lo, hi)}``: must be the box :func:`sos_certify` was given.
    tolerance
        Largest slack accepted (``0``: only exact certificates).

    Raises
    ------
    CertificateError
        Saying what failed, if anything does.
    """
    where = "SOS certificate"
    constraints = list(constraints)
    if not isinstance(cert, SOSCertificate):
        raise CertificateError(f"{where}: got {type(cert).__name__}, expected SOSCertificate")
    names = tuple(variables)
    if cert.variables != names:
        raise CertificateError(
            f"{where}: variables {cert.variables} differ from the claim's {names}"
        )
    try:
        tol = to_fraction(tolerance, "tolerance")
        claim_box = _normalise_box(box, names)
        p_poly = _as_poly(p, names, "p")
        g_polys = [_as_poly(g, names, f"constraint {i}") for i, g in enumerate(constraints)]
    except ConfigError as err:
        raise CertificateError(f"{where}: the claim is malformed: {err}") from None
    if tol < 0:
        raise CertificateError(f"{where}: tolerance = {fraction_str(tol)}: must be >= 0")
    if cert.slack > tol:
        raise CertificateError(
            f"{where}: slack = {fraction_str(cert.slack)} exceeds tolerance = "
            f"{fraction_str(tol)} (it proves only p >= -{fraction_str(cert.slack)})"
        )
    if cert.box != claim_box:
        raise CertificateError(
            f"{where}: certificate box {_show_box(cert.box)} differs from the claim's box "
            f"{_show_box(claim_box)}; pass box= to the checker exactly as to sos_certify"
        )
    g_polys += box_constraints(claim_box, names)

    total: Poly = {}
    for k, term in enumerate(cert.multipliers):
        which = "s0" if term.constraint is None else f"constraint {term.constraint}"
        label = f"{where}: multiplier {k} ({which})"
        if len(term.basis[0]) != len(names):
            raise CertificateError(f"{label}: basis exponents must have {len(names)} entries")
        if term.constraint is None:
            g: Poly = {(0,) * len(names): Fraction(1)}
        else:
            if term.constraint >= len(g_polys):
                raise CertificateError(
                    f"{label}: constraint index {term.constraint} out of range; the claim has "
                    f"{len(g_polys)} constraints ({len(constraints)} given + "
                    f"{len(g_polys) - len(constraints)} from the box)"
                )
            g = g_polys[term.constraint]
        term_degree = 2 * term.half_degree + _degree(g)
        if term_degree > cert.degree:
            raise CertificateError(
                f"{label}: degree of s*g is {term_degree} > certificate degree {cert.degree}"
            )
        why = symmetry_violation(term.gram)
        if why is not None:
            raise CertificateError(f"{label}: Gram matrix is not symmetric: {why}")
        why = psd_violation(term.gram)
        if why is not None:
            raise CertificateError(f"{label}: Gram matrix is not PSD (exact LDL^T): {why}")
        _add_into(total, _mul(term.polynomial(), g))
    _add_into(total, p_poly, Fraction(-1))
    zero = (0,) * len(names)
    total[zero] = total.get(zero, Fraction(0)) - cert.slack
    bad = sorted((e for e, c in total.items() if c), key=lambda e: (sum(e), e))
    if bad:
        shown = ", ".join(
            f"{_show_monomial(e, names)}: {fraction_str(total[e])}" for e in bad[:5]
        )
        raise CertificateError(
            f"{where}: identity p + slack = s0 + sum s_i g_i fails at {len(bad)} monomial(s); "
            f"residual s0 + sum s_i g_i - p - slack has {shown}"
            + (" ..." if len(bad) > 5 else "")
        )


def _show_monomial(e: tuple[int, ...], names: Sequence[str]) -> str:
    parts = [n if k == 1 else f"{n}^{k}" for n, k in zip(names, e) if k]
    return "*".join(parts) or "1"


def _show_box(box: tuple) -> str:
    parts = (f"{n}: [{fraction_str(lo)}, {fraction_str(hi)}]" for n, lo, hi in box)
    return "{" + ", ".join(parts) + "}"


# --------------------------------------------------------------------------- search


def sos_certify(
    p: object,
    constraints: Sequence[object],
    variables: Sequence[str],
    *,
    degree: int | None = None,
    box: BoxSpec | None = None,
    time_limit: float = 10.0,
    tolerance: object = Fraction(0),
) -> SOSCertificate | None:
    """Search a Putinar certificate of ``p >= 0`` on ``K``; exact, or ``None``.

    Parameters
    ----------
    p
        Polynomial to prove nonnegative (sympy expression with rational coefficients, or
        an exact ``{exponent: coefficient}`` mapping).
    constraints
        Polynomials ``g_i`` with ``K = {x : g_i(x) >= 0}`` (same forms as ``p``).
    variables
        Variable names (e.g. ``("b", "v", "v1")``); exponent tuples follow this order.
    degree
        Relaxation order (even total degree bound of every ``s_i g_i``). ``None``: the
        smallest even number ``>= deg p``, then that plus 2 if the first fails.
    box
        ``{name: (lo, hi)}``: appends :func:`box_constraints` (``x - lo``, ``hi - x``,
        ``(x - lo)(hi - x)``, pairwise products) to ``constraints`` and maps the variables
        affinely for the numerical solve.
    time_limit
        Wall-clock budget for the whole search [s]; on expiry the result is ``None``.
    tolerance
        Largest slack allowed. An exact certificate (``slack = 0``) is tried first; if it
        fails and ``tolerance > 0``, one with ``slack = tolerance`` (proving
        ``p >= -tolerance``).

    Returns
    -------
    SOSCertificate or None
        A certificate that passed :func:`check_sos_certificate`, or ``None`` (not proven:
        ``p`` may be negative on ``K``, touch zero, or need a higher degree).

    Raises
    ------
    ConfigError
        If the inputs are malformed (non-polynomial, float coefficients, bad box).
    """
    start = time.monotonic()
    names = tuple(variables)
    if len(set(names)) != len(names) or not all(isinstance(x, str) and x for x in names):
        raise ConfigError(f"variables = {names!r}: must be distinct non-empty names")
    n = len(names)
    if n == 0:
        raise ConfigError("variables = (): give at least one variable name")
    tol = to_fraction(tolerance, "tolerance")
    if tol < 0:
        raise ConfigError(f"tolerance = {tolerance}: must be >= 0")
    if not (isinstance(time_limit, (int, float)) and time_limit > 0):
        raise ConfigError(f"time_limit = {time_limit!r}: must be > 0 (seconds)")
    if degree is not None and (
        isinstance(degree, bool) or not isinstance(degree, int) or degree < 0
    ):
        raise ConfigError(f"degree = {degree!r}: must be an integer >= 0 or None (automatic)")
    box_t = _normalise_box(box, names)
    p_poly = _as_poly(p, names, "p")
    user_g = [_as_poly(g, names, f"constraint {i}") for i, g in enumerate(constraints)]
    g_polys = user_g + box_constraints(box_t, names)

    # Box products (Handelman-type) get low-degree multipliers only: they matter for
    # low-degree relaxations and would dominate the SDP size of high-degree ones.
    n_single = len(user_g) + 3 * len(box_t)
    caps: list[int | None] = [None] * n_single + [_PRODUCT_HALF_DEGREE] * (
        len(g_polys) - n_single
    )
    if degree is not None:
        degrees = [degree]
    else:
        d0 = max(2, _degree(p_poly) + (_degree(p_poly) % 2))
        degrees = [d0, d0 + 2]
    slacks = [Fraction(0)] + ([tol] if tol > 0 else [])
    # Origin of the scaled coordinates: 0 when the box contains it, else the nearest corner.
    origin = [Fraction(0)] * n
    for name, lo, hi in box_t:
        origin[names.index(name)] = min(max(Fraction(0), lo), hi)

    deadline = start + float(time_limit)
    for d in degrees:
        for slack in slacks:
            centres = [origin]
            tried: list[list[Fraction]] = []
            while centres:
                centre = centres.pop()
                tried.append(centre)
                if time.monotonic() >= deadline:
                    return None
                cert, zero_estimate = _search(
                    p_poly, g_polys, caps, names, box_t, centre, d, slack, deadline
                )
                if cert is not None:
                    try:  # the only gate: nothing is returned that the exact checker rejects
                        check_sos_certificate(cert, p_poly, user_g, names, box=box, tolerance=tol)
                    except CertificateError:
                        cert = None
                    else:
                        return cert
                if slack == 0 and zero_estimate is not None and len(tried) == 1:
                    # p seems to touch 0 at one point: if that is an exact rational zero on K,
                    # centre the coordinates there, where facial reduction can remove it.
                    zero = _exact_zero(zero_estimate, p_poly, g_polys, box_t, names)
                    if zero is not None and zero not in tried:
                        centres.append(zero)
    return None


def _search(
    p_poly: Poly,
    g_polys: list[Poly],
    caps: list[int | None],
    names: tuple[str, ...],
    box_t: tuple,
    centre: list[Fraction],
    d: int,
    slack: Fraction,
    deadline: float,
) -> tuple[SOSCertificate | None, list[float] | None]:
    """One relaxation in coordinates ``x = centre + w * y``: (candidate, estimated zero).

    The candidate is NOT yet checked; the estimated zero (x coordinates, floats) is the
    pseudo-moment point of the SDP when ``p`` seems to touch zero, else ``None``.
    """
    n = len(names)
    # Exact affine change x = c + w * y (w a power of two covering the box around c), p and
    # g divided by powers of two.
    c = list(centre)
    w = [Fraction(1)] * n
    for name, lo, hi in box_t:
        j = names.index(name)
        r = max(abs(lo - c[j]), abs(hi - c[j]))
        if r > 0:
            w[j] = _pow2_at_least(r)
    p_y, c_p = _normalised(_substitute(p_poly, c, w))
    gs_y = [_normalised(_substitute(g, c, w)) for g in g_polys]
    back_c = [-cj / wj for cj, wj in zip(c, w)]  # y = back_c + x / w
    back_w = [1 / wj for wj in w]
    target = dict(p_y)
    zero_e = (0,) * n
    if slack:
        target[zero_e] = target.get(zero_e, Fraction(0)) + slack / c_p
    target = {e: x for e, x in target.items() if x}
    found, zero_y = _attempt(target, gs_y, caps, n, d, deadline)
    zero_x = None
    if zero_y is not None:
        zero_x = [float(cj) + float(wj) * yj for cj, wj, yj in zip(c, w, zero_y)]
    if found is None:
        return None, zero_x
    terms = []
    for idx, basis, Qy in found:
        scale = c_p / (Fraction(1) if idx is None else gs_y[idx][1])
        x_basis, Qx = _gram_to_x(basis, Qy, back_c, back_w, scale)
        terms.append(SOSTerm(constraint=idx, basis=x_basis, gram=Qx))
    cert = SOSCertificate(
        variables=names, degree=d, multipliers=tuple(terms), slack=slack, box=box_t
    )
    return cert, zero_x


def _evaluate(p: Poly, x: Sequence[Fraction]) -> Fraction:
    total = Fraction(0)
    for e, coef in p.items():
        term = coef
        for xj, k in zip(x, e):
            if k:
                term *= xj**k
        total += term
    return total


def _exact_zero(
    estimate: Sequence[float], p_poly: Poly, g_polys: list[Poly], box_t: tuple, names: tuple
) -> list[Fraction] | None:
    """A simple rational point near ``estimate`` on K with ``p = 0`` exactly, or None."""
    if len(estimate) != len(names) or not all(math.isfinite(x) for x in estimate):
        return None
    point = [Fraction(x).limit_denominator(1000) for x in estimate]
    for name, lo, hi in box_t:  # snap to the box faces
        j = names.index(name)
        width = float(hi - lo) or 1.0
        for bound in (lo, hi):
            if abs(estimate[j] - float(bound)) <= 1e-4 * width:
                point[j] = bound
    if _evaluate(p_poly, point) != 0:
        return None
    if any(_evaluate(g, point) < 0 for g in g_polys):
        return None
    return point


def _log2_floor(r: Fraction) -> int:
    """About log2(r) for r > 0, without float overflow (exactness is restored by callers)."""
    return r.numerator.bit_length() - r.denominator.bit_length()


def _pow2_at_least(r: Fraction) -> Fraction:
    """The least power of two ``>= r`` (``r > 0``)."""
    k = _log2_floor(r) if r > 0 else 0
    while Fraction(2) ** k < r:
        k += 1
    while k > -1000 and Fraction(2) ** (k - 1) >= r:
        k -= 1
    return Fraction(2) ** k


def _substitute(p: Poly, c: Sequence[Fraction], w: Sequence[Fraction]) -> Poly:
    """Exact ``p(c + w * y)`` (componentwise affine substitution)."""
    n = len(c)
    powers: dict[tuple[int, int], list[Fraction]] = {}

    def expansion(j: int, k: int) -> list[Fraction]:
        # coefficients of (c_j + w_j y)^k in y^0..y^k
        key = (j, k)
        if key not in powers:
            powers[key] = [
                Fraction(math.comb(k, i)) * c[j] ** (k - i) * w[j] ** i for i in range(k + 1)
            ]
        return powers[key]

    out: Poly = {}
    for e, coef in p.items():
        partial: dict[tuple[int, ...], Fraction] = {(): coef}
        for j in range(n):
            ex = expansion(j, e[j])
            partial = {
                head + (i,): val * ci
                for head, val in partial.items()
                for i, ci in enumerate(ex)
                if ci
            }
        _add_into(out, partial)
    return {e: x for e, x in out.items() if x}


def _normalised(p: Poly) -> tuple[Poly, Fraction]:
    """``(p / c, c)`` with ``c`` the power of two nearest to the largest coefficient."""
    big = max((abs(x) for x in p.values()), default=Fraction(0))
    c = Fraction(2) ** _log2_floor(big) if big else Fraction(1)
    return {e: x / c for e, x in p.items()}, c


def _gram_to_x(
    basis: Sequence[tuple[int, ...]],
    Qy: Sequence[Sequence[Fraction]],
    back_c: Sequence[Fraction],
    back_w: Sequence[Fraction],
    scale: Fraction,
) -> tuple[tuple[tuple[int, ...], ...], tuple[tuple[Fraction, ...], ...]]:
    """Gram matrix in x of ``scale * z_y(y)^T Qy z_y(y)`` with ``y = back_c + back_w * x``.

    ``z_y = T z_x`` for the x-monomials ``z_x`` of the expanded basis, so the Gram matrix is
    the congruence ``scale * T^T Qy T``: PSD whenever ``Qy`` is, and exact.
    """
    rows = [_substitute({e: Fraction(1)}, back_c, back_w) for e in basis]
    x_basis = sorted({e for r in rows for e in r}, key=lambda e: (sum(e), tuple(-k for k in e)))
    col = {e: i for i, e in enumerate(x_basis)}
    mx, my = len(x_basis), len(basis)
    T = [[Fraction(0)] * mx for _ in range(my)]
    for a, r in enumerate(rows):
        for e, val in r.items():
            T[a][col[e]] = val
    QT = [
        [sum((Qy[a][k] * T[k][j] for k in range(my) if T[k][j]), Fraction(0)) for j in range(mx)]
        for a in range(my)
    ]
    Qx = tuple(
        tuple(
            scale * sum((T[k][i] * QT[k][j] for k in range(my) if T[k][i]), Fraction(0))
            for j in range(mx)
        )
        for i in range(mx)
    )
    return tuple(x_basis), Qx


def _monomials(n: int, k: int) -> list[tuple[int, ...]]:
    """All exponent tuples of total degree <= k, graded order."""
    out = []
    for deg in range(k + 1):
        for combo in combinations_with_replacement(range(n), deg):
            e = [0] * n
            for j in combo:
                e[j] += 1
            out.append(tuple(e))
    return out


_Found = tuple[int | None, list[tuple[int, ...]], list[list[Fraction]]]
"""An exact y-space multiplier: (constraint index or None, basis, Gram matrix)."""


class _Multiplier:
    """One block of the SDP: constraint index (None = s0), polynomial g (y-space), basis."""

    def __init__(self, idx: int | None, g: Poly, basis: list[tuple[int, ...]]):
        self.idx = idx
        self.g = g
        self.basis = basis


def _attempt(
    target: Poly,
    gs_y: list[tuple[Poly, Fraction]],
    caps: list[int | None],
    n: int,
    d: int,
    deadline: float,
) -> tuple[list[_Found] | None, list[float] | None]:
    """Search + round + project at relaxation degree ``d``.

    Returns the exact y-space Grams (or None) and, when the first solve says ``p`` touches
    zero (margin ``t`` about 0), the pseudo-moment estimate of the zero in y coordinates.

    ``caps[i]`` bounds the half-degree of constraint ``i``'s multiplier (``None``: only
    the relaxation degree bounds it).
    """
    if _degree(target) > d:
        return None, None
    if not target:  # p + slack is the zero polynomial: the empty certificate proves it
        return [], None
    one: Poly = {(0,) * n: Fraction(1)}
    blocks = [_Multiplier(None, one, _monomials(n, d // 2))]
    for i, (g, _c) in enumerate(gs_y):
        if not g:
            continue
        dg = _degree(g)
        if dg > d:
            continue
        half = (d - dg) // 2 if caps[i] is None else min((d - dg) // 2, caps[i])
        blocks.append(_Multiplier(i, g, _monomials(n, half)))
    if len(_monomials(n, d)) > _MAX_MONOMIALS:
        return None, None
    zero_y: list[float] | None = None
    for round_ in range(_FACIAL_ROUNDS):
        blocks = [blk for blk in blocks if blk.basis]
        if not blocks or time.monotonic() >= deadline:
            return None, zero_y
        sol = _solve_sdp(target, blocks, n, d, deadline)
        if sol is None:
            return None, zero_y
        t, Qs, point = sol
        if round_ == 0 and _T_INFEASIBLE <= t <= _T_TOUCHING:
            zero_y = point
        if t > _T_POSITIVE:
            exact = _round_and_project(target, blocks, Qs, t)
            if exact is not None:
                return [(blk.idx, blk.basis, Q) for blk, Q in zip(blocks, exact)], zero_y
        if t < _T_INFEASIBLE:
            return None, zero_y
        # Facial reduction: monomials whose diagonal entries are (numerically) forced to 0.
        changed = False
        for blk, Q in zip(blocks, Qs):
            keep = [a for a in range(len(blk.basis)) if Q[a, a] > _DROP_DIAGONAL]
            if len(keep) < len(blk.basis):
                blk.basis = [blk.basis[a] for a in keep]
                changed = True
        if not changed:
            return None, zero_y
    return None, zero_y


def _codes(E: np.ndarray, d: int) -> np.ndarray:
    n = E.shape[-1]
    radix = (d + 1) ** np.arange(n, dtype=np.int64)
    return E.astype(np.int64) @ radix


def _solve_sdp(
    target: Poly, blocks: list[_Multiplier], n: int, d: int, deadline: float
) -> tuple[float, list[np.ndarray], list[float] | None] | None:
    """max t s.t. coefficients match, Q_j - t I PSD (cvxpy + Clarabel). Floats; advisory.

    Returns ``t``, the Gram matrices and the pseudo-moment point (or None).
    """
    import cvxpy as cp
    import scipy.sparse as sp

    if (d + 1) ** max(n, 1) > 2**62:
        return None
    monos = np.array(_monomials(n, d), dtype=np.int64).reshape(-1, n)
    mcodes = _codes(monos, d)
    order = np.argsort(mcodes)
    sorted_codes = mcodes[order]
    N = len(monos)

    def rows_of(E: np.ndarray) -> np.ndarray:
        c = _codes(E, d)
        pos = np.searchsorted(sorted_codes, c)
        return order[pos]

    mats = []
    for blk in blocks:
        B = np.array(blk.basis, dtype=np.int64).reshape(-1, n)
        m = len(B)
        pair = (B[:, None, :] + B[None, :, :]).reshape(m * m, n)
        rows, cols, vals = [], [], []
        for e, c in blk.g.items():
            rows.append(rows_of(pair + np.array(e, dtype=np.int64)))
            cols.append(np.arange(m * m))
            vals.append(np.full(m * m, float(c)))
        A = sp.csr_matrix(
            (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(N, m * m)
        )
        mats.append(A)
    bvec = np.zeros(N)
    tcodes = rows_of(np.array(list(target), dtype=np.int64).reshape(-1, n)) if target else []
    for r, c in zip(tcodes, target.values()):
        bvec[r] = float(c)
    # Rows no block reaches must have a zero target, else the degree cannot match p.
    reach = np.zeros(N, dtype=bool)
    for A in mats:
        reach |= np.asarray(abs(A).sum(axis=1)).ravel() > 0
    if np.any(bvec[~reach] != 0):
        return None
    keep = np.flatnonzero(reach)

    t = cp.Variable()
    Qv = [cp.Variable((len(blk.basis), len(blk.basis)), symmetric=True) for blk in blocks]
    lhs = sum(A[keep] @ cp.vec(Q, order="C") for A, Q in zip(mats, Qv))
    cons = [lhs == bvec[keep], t <= _T_CAP, sum(cp.trace(Q) for Q in Qv) <= _TRACE_CAP]
    for Q in Qv:
        m = Q.shape[0]
        if m == 1:
            cons.append(Q[0, 0] >= t)
        else:
            cons.append(Q - t * np.eye(m) >> 0)
    prob = cp.Problem(cp.Maximize(t), cons)
    remaining = deadline - time.monotonic()
    if remaining <= 0:
        return None
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            prob.solve(
                solver=cp.CLARABEL,
                tol_gap_abs=1e-10,
                tol_gap_rel=1e-10,
                tol_feas=1e-10,
                time_limit=max(remaining, 0.05),
            )
    except (cp.error.SolverError, ValueError, ArithmeticError):
        return None
    if t.value is None or any(Q.value is None for Q in Qv):
        return None
    if prob.status not in ("optimal", "optimal_inaccurate"):
        return None
    Qs = [np.asarray(Q.value, dtype=float) for Q in Qv]
    # Pseudo-moments (duals of coefficient matching): y_{e_j} / y_0 estimates a zero of p.
    point = None
    dual = cons[0].dual_value
    if dual is not None:
        dual = np.atleast_1d(np.asarray(dual, dtype=float))
        pos = {int(r): k for k, r in enumerate(keep)}
        r0 = pos.get(int(rows_of(np.zeros((1, n), dtype=np.int64))[0]))
        unit_rows = [pos.get(int(r)) for r in rows_of(np.eye(n, dtype=np.int64))] if d >= 1 else []
        if (d >= 1 and r0 is not None and abs(dual[r0]) > 1e-12
                and all(r is not None for r in unit_rows)):
            point = [float(dual[r] / dual[r0]) for r in unit_rows]
    return float(t.value), [0.5 * (Q + Q.T) for Q in Qs], point


def _round_and_project(
    target: Poly, blocks: list[_Multiplier], Qs: list[np.ndarray], t: float
) -> list[list[list[Fraction]]] | None:
    """Round to a dyadic grid, project exactly onto coefficient matching, check PSD exactly."""
    k0 = min(60, max(16, math.ceil(-math.log2(t)) + 14))
    for k in (k0, min(k0 + 16, 80)):
        scale = 2**k
        rounded = []
        if not all(np.all(np.isfinite(Q)) for Q in Qs):
            return None
        for Q in Qs:
            m = Q.shape[0]
            ints = np.rint(Q * float(scale))
            R = [[Fraction(int(ints[a, b]), scale) for b in range(m)] for a in range(m)]
            for a in range(m):  # exact symmetry
                for b in range(a + 1, m):
                    R[b][a] = R[a][b]
            rounded.append(R)
        projected = _project(target, blocks, rounded)
        if projected is None:
            return None
        if all(psd_violation(Q) is None for Q in projected):
            return projected
    return None


def _project(
    target: Poly, blocks: list[_Multiplier], Qs: list[list[list[Fraction]]]
) -> list[list[list[Fraction]]] | None:
    """Exact correction of rational Grams so that sum_j s_j g_j == target identically.

    Peyrl & Parrilo 2008: for ``s_0`` (g = 1) the coefficient map sends entry ``(a, b)`` to
    monomial ``alpha_a + alpha_b`` only, so the orthogonal projection adds
    ``residual_gamma / n_gamma`` to each of the ``n_gamma`` entries of class ``gamma``.
    Monomials outside ``s_0``'s reach (after facial reduction) are first fixed by an exact
    minimum-norm correction of the other multipliers (normal equations, solved exactly).
    """
    Qs = [[row[:] for row in Q] for Q in Qs]

    def residual() -> Poly:
        acc = dict(target)
        for blk, Q in zip(blocks, Qs):
            _add_into(acc, _mul(_gram_polynomial(blk.basis, Q), blk.g), Fraction(-1))
        return {e: c for e, c in acc.items() if c}

    s0 = next((j for j, blk in enumerate(blocks) if blk.idx is None), None)
    classes: dict[tuple[int, ...], list[tuple[int, int]]] = {}
    if s0 is not None:
        B0 = blocks[s0].basis
        for a in range(len(B0)):
            for b in range(len(B0)):
                e = tuple(x + y for x, y in zip(B0[a], B0[b]))
                classes.setdefault(e, []).append((a, b))
    R = residual()
    # Every monomial s0 cannot reach must stay matched, also those now exactly matched:
    # the correction of the other blocks must not disturb them.
    support = set(R)
    for j, blk in enumerate(blocks):
        if j != s0:
            for ea in blk.basis:
                for eb in blk.basis:
                    for e in blk.g:
                        support.add(tuple(x + y + z for x, y, z in zip(ea, eb, e)))
    unreached = sorted(e for e in support if e not in classes)
    if any(R.get(e) for e in unreached):
        # Unknowns: upper-triangular entries of the non-s0 blocks; rows: unreached monomials.
        row_of = {e: i for i, e in enumerate(unreached)}
        cols: list[tuple[int, int, int]] = []
        col_vecs: list[dict[int, Fraction]] = []
        for j, blk in enumerate(blocks):
            if j == s0:
                continue
            m = len(blk.basis)
            for a in range(m):
                for b in range(a, m):
                    mult = Fraction(1 if a == b else 2)
                    base = tuple(x + y for x, y in zip(blk.basis[a], blk.basis[b]))
                    vec: dict[int, Fraction] = {}
                    for e, c in blk.g.items():
                        r = row_of.get(tuple(x + y for x, y in zip(base, e)))
                        if r is not None:
                            vec[r] = vec.get(r, Fraction(0)) + mult * c
                    if vec:
                        cols.append((j, a, b))
                        col_vecs.append(vec)
        rows = len(unreached)
        if not cols:
            return None
        M = [[Fraction(0)] * rows for _ in range(rows)]
        for vec in col_vecs:
            items = list(vec.items())
            for r1, c1 in items:
                for r2, c2 in items:
                    M[r1][r2] += c1 * c2
        y = solve_consistent(M, [R.get(e, Fraction(0)) for e in unreached])
        if y is None:
            return None
        for (j, a, b), vec in zip(cols, col_vecs):
            delta = sum((c * y[r] for r, c in vec.items()), Fraction(0))
            if delta:
                Qs[j][a][b] += delta
                if a != b:
                    Qs[j][b][a] += delta
        R = residual()
        if any(e not in classes for e in R):
            return None
    if R:
        Q0 = Qs[s0]
        for e, c in R.items():
            cls = classes[e]
            share = c / len(cls)
            for a, b in cls:
                Q0[a][b] += share
    return Qs
