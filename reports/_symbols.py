"""Paper symbols, units and meanings of the parameters; numbers and formulas as text.

Every parameter a report shows gets the same symbol in both outputs: a plain form for
Markdown (``h_st``, ``κ``) and Typst math for the PDF (``h_"st"``, ``kappa``).
:func:`typst_expr` prints a sympy expression (``v``, ``v1`` and rational numbers only:
critical-distance branches rebuilt by :mod:`rho_models`) as Typst math.
"""

from __future__ import annotations

import re
from fractions import Fraction

import sympy

from controllers.symbols import v as V_SYM, v1 as V1_SYM

__all__ = ["PARAM_INFO", "param_info", "num", "num_float", "typst_expr", "plain_expr",
           "typst_number", "unit_text"]

# key -> (plain symbol, typst math symbol, unit, meaning)
PARAM_INFO: dict[str, tuple[str, str, str, str]] = {
    # vehicle (tab:truckparameters)
    "mass": ("m", "m", "kg", "vehicle mass"),
    "effective_mass": ("m_eff", 'm_"eff"', "kg", "effective mass (rotating inertia included)"),
    "tire_radius": ("R", "R", "m", "tire radius"),
    "rolling_resistance": ("γ_r", "gamma_r", "-", "rolling-resistance coefficient"),
    "air_drag": ("k_air", 'k_"air"', "kg/m", "air-drag coefficient"),
    "gravity": ("g", "g", "m/s²", "gravitational acceleration"),
    # limits (eq:adeslimits)
    "max_decel": ("u_low", 'u_"low"', "m/s²", "braking limit (greatest deceleration)"),
    "max_accel": ("u_up", 'u_"up"', "m/s²", "acceleration limit"),
    "max_power": ("P", "P", "W", "powertrain power (bound P/(m_eff v))"),
    # CCC (eq:safecontroller, eq:rangepolicy, eq:A(s,h1), eq:B(s,h1))
    "variant": ("-", '"-"', "-", "CCC law variant"),
    "h_st": ("h_st", 'h_"st"', "m", "stopping distance of the range policy"),
    "kappa": ("κ", "kappa", "1/s", "range-policy gradient"),
    "v_max": ("v̄", "overline(v)", "m/s", "speed limit of the range and speed policies"),
    "alpha": ("α", "alpha", "1/s", "gain on the range-policy speed error"),
    "beta": ("β", "beta", "1/s", "gain on the relative-speed error"),
    "alpha_cc": ("α_CC", 'alpha_"CC"', "1/s", "cruise gain beyond h_CC"),
    "delta": ("δ", "delta", "m", "taper length h_CC - h_go"),
    "h_go": ("h_go", 'h_"go"', "m", "h_st + v̄/κ: the range policy is v̄ beyond it (derived)"),
    "h_cc": ("h_CC", 'h_"CC"', "m", "h_go + δ: cruise control beyond it (derived)"),
    # domain D (docs/verification.md#the-domain-d)
    "v": ("v", "v", "m/s", "truck speed range"),
    "v1": ("v1", "v_1", "m/s", "lead-vehicle speed range"),
    "a1": ("a1", "a_1", "m/s²", "lead-vehicle acceleration range (disturbance)"),
    "closing_max": ("|v - v1|max", "|v - v_1|_max", "m/s", "bound on the closing speed"),
    # CBF
    "gamma": ("γ", "gamma", "1/s", "class-K function alpha_c(b) = γ b"),
    # PCC (eq:PCCoptimization)
    "v_min": ("v_min", 'v_"min"', "m/s", "lower speed limit of the PCC"),
    "u_dr_max": ("u_dr,max", 'u_("dr",max)', "m/s²", "greatest scaled drive torque"),
    "u_br_max": ("u_br,max", 'u_("br",max)', "m/s²", "greatest scaled brake torque"),
    # critical-distance parameters (docs/rho-models.md)
    "model": ("-", '"-"', "-", "critical-distance model"),
    "d0": ("d_0", "d_0", "m", "standstill gap"),
    "T": ("T", "T", "s", "time headway"),
    "tau": ("τ", "tau", "s", "reaction time headway"),
    "a_e": ("a_e", "a_e", "m/s²", "truck (ego) braking deceleration"),
    "a_l": ("a_l", "a_l", "m/s²", "lead-vehicle braking deceleration"),
    "r": ("r", "r", "s", "response time"),
    "a_acc": ("a_acc", 'a_"acc"', "m/s²", "worst truck acceleration during the response time"),
    "b_min": ("b_min", 'b_"min"', "m/s²", "least braking deceleration of the truck"),
    "b_max": ("b_max", 'b_"max"', "m/s²", "greatest braking deceleration of the lead"),
    "b": ("b", "b", "m/s²", "least braking deceleration of the truck"),
    "B": ("B", "B", "m/s²", "greatest braking deceleration of the lead"),
    "A": ("A", "A", "m/s²", "greatest truck acceleration during one sampling period"),
    "eps": ("ε", "epsilon", "s", "sampling period"),
    "formula": ("ρ", "rho", "m", "user formula in v, v1"),
}

_SAFE_IDENT = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")


def param_info(key: str) -> tuple[str, str, str, str]:
    """``(plain symbol, typst symbol, unit, meaning)`` of a parameter key (generic if unknown)."""
    if key in PARAM_INFO:
        return PARAM_INFO[key]
    if "." in key:  # a sweep axis table.key (rho.T) or a range end (domain.v.lo)
        parts = key.split(".")
        if len(parts) >= 3 and parts[-1] in ("lo", "hi") and parts[-2] in PARAM_INFO:
            sym, _, unit, meaning = PARAM_INFO[parts[-2]]
            text = f"{sym} {parts[-1]}"
            return text, typst_text(text), unit, f"{'lower' if parts[-1] == 'lo' else 'upper'} end: {meaning}"
        if parts[-1] in PARAM_INFO:
            return PARAM_INFO[parts[-1]]
    # unknown keys: show the key itself, quoted as Typst text (never as markup)
    return key, typst_text(key), "", ""


def typst_text(s: str) -> str:
    """A Typst math string literal showing ``s`` verbatim."""
    return '"' + s.replace("\\", "\\\\").replace('"', '\\"') + '"'


def unit_text(unit: str) -> str:
    return unit.replace("^2", "²").replace("^3", "³")


def _frac(x: object) -> Fraction | None:
    if isinstance(x, bool):
        return None
    if isinstance(x, (int, Fraction)):
        return Fraction(x)
    if isinstance(x, str):
        try:
            return Fraction(x)
        except (ValueError, ZeroDivisionError):
            return None
    return None


def num(x: object, *, digits: int = 6) -> str:
    """An exact number as text: ``"63/2 (≈ 31.5)"``, ``"5"``; ``None`` is ``∞`` (no limit)."""
    if x is None:
        return "∞ (no limit)"
    if isinstance(x, float):
        return f"{x:.{digits}g}"
    f = _frac(x)
    if f is None:
        return str(x)
    s = str(x) if isinstance(x, str) else str(f)
    return s if f.denominator == 1 else f"{s} (≈ {float(f):.{digits}g})"


def num_float(x: object, digits: int = 4) -> str:
    """A number rounded for prose: ``"141.4"``."""
    f = _frac(x) if not isinstance(x, float) else None
    val = float(f) if f is not None else float(x)  # type: ignore[arg-type]
    return f"{val:.{digits}g}"


def typst_number(x: object) -> str:
    """An exact rational as Typst math (``3/2`` typesets as a fraction)."""
    f = _frac(x)
    if f is None:
        raise ValueError(f"not a rational: {x!r}")
    if f.denominator == 1:
        return str(f.numerator)
    sign = "-" if f < 0 else ""
    return f"{sign}{abs(f.numerator)}/{f.denominator}"


# ---------------------------------------------------------------------------------------
# sympy -> Typst math (for rho branches: v, v1 and rationals; Min/Max/sqrt/Piecewise)
# ---------------------------------------------------------------------------------------

_SYM_TYPST = {V_SYM: "v", V1_SYM: "v_1"}


def typst_expr(e: sympy.Basic) -> str:
    """Typst math source of ``e`` (raises ValueError for anything unexpected)."""
    return _TypstPrinter().p(e)


def plain_expr(e: sympy.Basic) -> str:
    """Plain text of ``e`` (sympy's ``str`` with ``**`` as ``^``)."""
    return str(e).replace("**", "^")


class _TypstPrinter:
    def p(self, e: sympy.Basic) -> str:
        if isinstance(e, sympy.Symbol):
            if e in _SYM_TYPST:
                return _SYM_TYPST[e]
            name = str(e)
            if not _SAFE_IDENT.match(name):
                raise ValueError(f"symbol {name!r}")
            return typst_text(name)
        if isinstance(e, sympy.Integer):
            return str(int(e))
        if isinstance(e, sympy.Rational):
            return typst_number(Fraction(int(e.p), int(e.q)))
        if isinstance(e, sympy.Float):
            return f"{float(e):.6g}"
        if isinstance(e, sympy.Add):
            terms = e.as_ordered_terms()
            out = self.p(terms[0])
            for t in terms[1:]:
                if t.could_extract_minus_sign():
                    out += " - " + self._factor(-t, in_sum=True)
                else:
                    out += " + " + self.p(t)
            return out
        if isinstance(e, sympy.Mul):
            return self._mul(e)
        if isinstance(e, sympy.Pow):
            base, ex = e.args
            if ex == sympy.Rational(1, 2):
                return f"sqrt({self.p(base)})"
            if ex.is_Rational and ex < 0:
                return f"1/({self.p(base ** -ex)})"
            return f"{self._atom(base)}^({self.p(ex)})" if not ex.is_Integer else \
                f"{self._atom(base)}^{int(ex)}"
        if isinstance(e, (sympy.Max, sympy.Min)):
            name = "max" if isinstance(e, sympy.Max) else "min"
            return f"{name}(" + ", ".join(self.p(a) for a in e.args) + ")"
        if isinstance(e, sympy.Abs):
            return f"abs({self.p(e.args[0])})"
        if isinstance(e, sympy.Piecewise):
            rows = []
            for expr, cond in e.args:
                c = '"otherwise"' if cond is sympy.true else '"if" ' + self.cond(cond)
                rows.append(f"{self.p(expr)} & {c}")
            return "cases(" + ", ".join(rows) + ")"
        raise ValueError(f"cannot typeset {type(e).__name__}")

    def cond(self, c: sympy.Basic) -> str:
        ops = {sympy.GreaterThan: ">=", sympy.StrictGreaterThan: ">",
               sympy.LessThan: "<=", sympy.StrictLessThan: "<", sympy.Equality: "="}
        for cls, op in ops.items():
            if isinstance(c, cls):
                return f"{self.p(c.lhs)} {op} {self.p(c.rhs)}"
        if isinstance(c, sympy.And):
            return ' "and" '.join(self.cond(a) for a in c.args)
        if isinstance(c, sympy.Or):
            return ' "or" '.join(f"({self.cond(a)})" for a in c.args)
        if c is sympy.true:
            return '"always"'
        raise ValueError(f"cannot typeset condition {type(c).__name__}")

    def _atom(self, e: sympy.Basic) -> str:
        s = self.p(e)
        if isinstance(e, (sympy.Add, sympy.Mul)) or (isinstance(e, sympy.Rational) and not e.is_Integer) \
                or (e.is_Number and e < 0):
            return f"({s})"
        return s

    def _factor(self, e: sympy.Basic, *, in_sum: bool = False) -> str:
        s = self.p(e)
        return f"({s})" if isinstance(e, sympy.Add) else s

    def _mul(self, e: sympy.Mul) -> str:
        coeff, rest = e.as_coeff_Mul()
        if coeff < 0:
            return "-" + self._factor(-e)
        num_f, den_f = [], []
        for f in sympy.Mul.make_args(rest):
            if isinstance(f, sympy.Pow) and f.exp.is_Rational and f.exp < 0:
                den_f.append(f.base ** -f.exp)
            else:
                num_f.append(f)
        c = Fraction(int(sympy.Rational(coeff).p), int(sympy.Rational(coeff).q))
        n_parts = ([] if c.numerator == 1 and num_f else [str(c.numerator)]) + \
            [self._factor(f) if not isinstance(f, sympy.Pow) else self.p(f) for f in num_f]
        d_parts = ([] if c.denominator == 1 else [str(c.denominator)]) + \
            [self._factor(f) for f in den_f]
        numer = " ".join(n_parts) if n_parts else "1"
        if not d_parts:
            return numer
        return f"({numer})/({' '.join(d_parts)})"
