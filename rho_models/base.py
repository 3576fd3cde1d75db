"""Base class and registry of critical-distance models ``rho(v, v1)`` (docs/rho-models.md).

A model is a frozen, keyword-only dataclass whose fields are its parameters (exact
``Fraction`` values), registered by name::

    @register_rho_model
    @dataclass(frozen=True, kw_only=True)
    class TimeHeadway(AbstractRhoModel):
        name: ClassVar[str] = "time-headway"
        parameters: ClassVar[tuple[ParamSpec, ...]] = (
            ParamSpec("d0", "m", "standstill gap", ">= 0"),
            ParamSpec("T", "s", "time headway", "> 0"),
        )
        d0: Fraction
        T: Fraction

Every model provides, and the conformance tests check they agree:

* :meth:`branches` -- the exact form: a list of :class:`RhoBranch`, each a sympy
  expression in ``v, v1`` (from :mod:`controllers.symbols`) with rational coefficients,
  valid on the closure of its region (a tuple of sympy expressions ``g >= 0``). The
  branches' regions cover the quadrant ``v >= 0, v1 >= 0``; where they overlap the
  branches agree in value. Polynomial branches are what the verifier can prove over;
  a non-polynomial branch (``sqrt``) is still evaluated exactly but only falsified.
* :meth:`expression` -- one sympy expression (``Piecewise`` where needed).
* :meth:`__call__`, :meth:`rho_v`, :meth:`rho_v1` -- vectorised numpy evaluation [m],
  [s], [s] (branch-wise partials; at a kink either one-sided value may be returned).
* :meth:`exact` -- exact evaluation at rational ``(v, v1)``: ``(rho, rho_v, rho_v1)``
  as Fractions, using the branch active there.
"""

from __future__ import annotations

import difflib
import math
from dataclasses import dataclass, fields
from fractions import Fraction
from typing import ClassVar, Iterator

import numpy as np
import sympy

from controllers.errors import ConfigError, UnknownNameError
from controllers.exact import fraction_str, to_fraction
from controllers.symbols import rational, v as V_SYM, v1 as V1_SYM

__all__ = [
    "ParamSpec",
    "RhoBranch",
    "AbstractRhoModel",
    "register_rho_model",
    "get_rho_model",
    "rho_model_names",
    "iter_rho_models",
]


@dataclass(frozen=True)
class ParamSpec:
    """Documentation of one model parameter: name, unit, meaning and rule (for listings)."""

    name: str
    unit: str
    meaning: str
    rule: str = ""


@dataclass(frozen=True, kw_only=True)
class RhoBranch:
    """One branch of a piecewise critical distance.

    Attributes
    ----------
    expr : sympy.Expr
        ``rho`` on this branch [m], in ``v, v1`` with rational coefficients.
    region : tuple of sympy.Expr
        The branch holds on the closure of ``{g >= 0 for g in region}`` (in ``v, v1``).
    strict : tuple of bool
        Per constraint of ``region``: the formula's case is ``g > 0`` (True) or ``g >= 0``. The
        branch is *active* where its case holds; it is checked on the closure. Empty means all
        ``>= 0`` (the built-in models).
    meaning : str
        The branch in words, e.g. ``"lead brakes harder than needed: rho = d0 + tau v"``.
    """

    expr: sympy.Expr
    region: tuple[sympy.Expr, ...] = ()
    meaning: str = ""
    strict: tuple[bool, ...] = ()

    @property
    def is_polynomial(self) -> bool:
        return bool(self.expr.is_polynomial(V_SYM, V1_SYM)) and all(
            g.is_polynomial(V_SYM, V1_SYM) for g in self.region
        )

    def rho_v(self) -> sympy.Expr:
        return sympy.diff(self.expr, V_SYM)

    def rho_v1(self) -> sympy.Expr:
        return sympy.diff(self.expr, V1_SYM)

    def contains(self, v: Fraction, v1: Fraction) -> bool:
        """Exactly: is ``(v, v1)`` in the closure region of this branch?"""
        subs = {V_SYM: sympy.Rational(v.numerator, v.denominator),
                V1_SYM: sympy.Rational(v1.numerator, v1.denominator)}
        # no nsimplify here: it turns exact rationals into approximate radicals
        # (nsimplify(-1217/288) is a product of irrational powers), flipping signs near 0
        return all(bool(g.subs(subs) >= 0) for g in self.region)


@dataclass(frozen=True, kw_only=True)
class AbstractRhoModel:
    """A critical-distance model. Subclasses are frozen kw-only dataclasses (fields = parameters)."""

    name: ClassVar[str] = ""
    parameters: ClassVar[tuple[ParamSpec, ...]] = ()
    source: ClassVar[str] = ""
    formula: ClassVar[str] = ""  #: human-readable formula for listings
    #: True for user formulas: which branches are active on the domain, and that rho is
    #: defined and continuous there, is then decided exactly by ``verify.rho_domain`` (the
    #: built-in models are continuous by construction, which their conformance tests check)
    user_formula: ClassVar[bool] = False

    # ---- exact form -------------------------------------------------------------------
    def branches(self) -> list[RhoBranch]:  # pragma: no cover - abstract
        raise NotImplementedError

    def expression(self) -> sympy.Expr:
        """One sympy expression in ``v, v1`` (``Piecewise`` over the branches)."""
        brs = self.branches()
        if len(brs) == 1:
            return brs[0].expr
        pieces = []
        for br in brs:
            cond = sympy.And(*[g >= 0 for g in br.region]) if br.region else sympy.true
            pieces.append((br.expr, cond))
        return sympy.Piecewise(*pieces)

    def exact(self, v: Fraction, v1: Fraction) -> tuple[Fraction, Fraction, Fraction]:
        """``(rho, rho_v, rho_v1)`` at rational ``(v, v1)``, from the first branch containing it."""
        v, v1 = Fraction(v), Fraction(v1)
        for br, compiled in self._exact_table():
            if compiled is not None:  # polynomial branch: Fraction arithmetic, no sympy
                expr, rv, rv1, region = compiled
                if all(_peval(g, v, v1) >= 0 for g in region):
                    return _peval(expr, v, v1), _peval(rv, v, v1), _peval(rv1, v, v1)
                continue
            if br.contains(v, v1):
                subs = {V_SYM: sympy.Rational(v.numerator, v.denominator),
                        V1_SYM: sympy.Rational(v1.numerator, v1.denominator)}
                vals = [e.subs(subs) for e in (br.expr, br.rho_v(), br.rho_v1())]
                if all(x.is_Rational for x in vals):
                    return tuple(Fraction(int(x.p), int(x.q)) for x in vals)  # type: ignore
                raise ConfigError(
                    f"rho model {self.name!r}: not rational at v={v}, v1={v1}; exact evaluation "
                    "needs a polynomial branch"
                )
        raise ConfigError(f"rho model {self.name!r}: no branch contains v={v}, v1={v1}")

    def _exact_table(self) -> list:
        """Per branch: exact coefficient maps of rho, rho_v, rho_v1 and the region (cached)."""
        table = self.__dict__.get("_exact_cache")
        if table is None:
            table = []
            for br in self.branches():
                if br.is_polynomial:
                    table.append((br, (_pdict(br.expr), _pdict(br.rho_v()), _pdict(br.rho_v1()),
                                       tuple(_pdict(g) for g in br.region))))
                else:
                    table.append((br, None))
            object.__setattr__(self, "_exact_cache", table)
        return table

    # ---- numpy ------------------------------------------------------------------------
    def __call__(self, v: np.ndarray, v1: np.ndarray) -> np.ndarray:  # pragma: no cover
        raise NotImplementedError

    def rho_v(self, v: np.ndarray, v1: np.ndarray) -> np.ndarray:  # pragma: no cover
        raise NotImplementedError

    def rho_v1(self, v: np.ndarray, v1: np.ndarray) -> np.ndarray:  # pragma: no cover
        raise NotImplementedError

    def rho_and_partials(self, v: np.ndarray, v1: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(rho, rho_v, rho_v1)`` [m, s, s] as float arrays: the same values as the three
        methods; a model may share work between them (the falsifier evaluates all three)."""
        return self(v, v1), self.rho_v(v, v1), self.rho_v1(v, v1)

    # ---- helpers ----------------------------------------------------------------------
    def parameter_values(self) -> dict[str, object]:
        """The model's parameters by name (the dataclass fields)."""
        return {f.name: getattr(self, f.name) for f in fields(self)}

    # ``params()`` is kept for the built-in models; the ``expression`` model has a field of
    # that name (its formula's parameters), so generic code calls ``parameter_values()``.
    params = parameter_values

    def _validate_parameters(self) -> None:
        """Convert every field named in :attr:`parameters` to a Fraction and check its rule.

        Rules understood here: ``"> 0"`` and ``">= 0"`` (other rule texts are only
        documentation; the subclass checks them). Call from ``__post_init__``.

        Raises
        ------
        ConfigError
            ``rho model 'braking': a_e = 0: must be > 0 (truck braking deceleration, m/s^2)``.
        """
        for spec in self.parameters:
            raw = getattr(self, spec.name)
            where = f"rho model {self.name!r}: {spec.name}"
            try:
                x = to_fraction(raw, where)
            except ConfigError as err:
                raise ConfigError(f"{err} ({spec.meaning}, {spec.unit})") from None
            rule = spec.rule.replace(" ", "")
            bad = (rule == ">0" and x <= 0) or (rule == ">=0" and x < 0)
            if bad:
                shown = fraction_str(raw) if isinstance(raw, Fraction) else repr(raw)
                raise ConfigError(
                    f"{where} = {shown}: must be {spec.rule} ({spec.meaning}, {spec.unit})"
                )
            object.__setattr__(self, spec.name, x)


_rat = rational  # Fraction -> sympy.Rational, exactly (used by every model module)


def _as_arrays(v: object, v1: object) -> tuple[np.ndarray, np.ndarray]:
    """Float arrays of ``v`` and ``v1`` broadcast to a common shape."""
    a, b = np.broadcast_arrays(np.asarray(v, dtype=float), np.asarray(v1, dtype=float))
    return a, b


_REGISTRY: dict[str, type[AbstractRhoModel]] = {}


def register_rho_model(cls: type[AbstractRhoModel]) -> type[AbstractRhoModel]:
    """Class decorator: add a model to the registry under ``cls.name``."""
    if not cls.name:
        raise TypeError(f"{cls.__name__} needs a non-empty class attribute 'name'")
    if cls.name in _REGISTRY and _REGISTRY[cls.name] is not cls:
        raise TypeError(f"rho model name {cls.name!r} is already registered")
    _REGISTRY[cls.name] = cls
    return cls


def _load_entry_points() -> None:
    from importlib.metadata import entry_points

    for ep in entry_points(group="cbfcert.rho_models"):
        ep.load()


def get_rho_model(name: str) -> type[AbstractRhoModel]:
    """Look a model up by name; an unknown name raises with close-match suggestions."""
    if name not in _REGISTRY:
        _load_entry_points()
    try:
        return _REGISTRY[name]
    except KeyError:
        close = difflib.get_close_matches(name, list(_REGISTRY), n=3, cutoff=0.5)
        hint = f"; did you mean {', '.join(repr(c) for c in close)}?" if close else ""
        raise UnknownNameError(
            f"model = {name!r}: no such critical-distance model{hint} "
            f"(known: {', '.join(sorted(_REGISTRY))}; `cbfcert models` lists them)"
        ) from None


def rho_model_names() -> list[str]:
    return sorted(_REGISTRY)


def iter_rho_models() -> Iterator[type[AbstractRhoModel]]:
    for n in rho_model_names():
        yield _REGISTRY[n]


def _pdict(expr: sympy.Expr) -> dict[tuple[int, int], Fraction]:
    P = sympy.Poly(sympy.expand(expr), V_SYM, V1_SYM, domain=sympy.QQ)
    return {(int(i), int(j)): Fraction(int(c.numerator), int(c.denominator)) for (i, j), c in P.terms()}


def _peval(p: dict[tuple[int, int], Fraction], v: Fraction, v1: Fraction) -> Fraction:
    """``p(v, v1)`` exactly, in integers: with ``v = a/c``, ``v1 = b/d`` and degrees ``I, J``,
    ``p = sum c_ij a^i c^(I-i) b^j d^(J-j) / (c^I d^J)`` (one ``Fraction`` at the end; the same
    value as term-by-term ``Fraction`` sums, faster: the checker's coverage test calls this
    thousands of times)."""
    if not p:
        return Fraction(0)
    a, c, b, d = v.numerator, v.denominator, v1.numerator, v1.denominator
    I = max(i for i, _ in p)
    J = max(j for _, j in p)
    L = 1
    for k in p.values():
        L = L * k.denominator // math.gcd(L, k.denominator)
    pv = [a ** i * c ** (I - i) for i in range(I + 1)]
    pw = [b ** j * d ** (J - j) for j in range(J + 1)]
    num = 0
    for (i, j), k in p.items():
        num += k.numerator * (L // k.denominator) * pv[i] * pw[j]
    return Fraction(num, L * c ** I * d ** J)