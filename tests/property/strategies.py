"""Shared Hypothesis strategies (one module for every property test; sections per package)."""

# ---------------------------------------------------------------------------------------
# controllers: exact rationals, CCCParams, InputLimits, states (h, v, v1)
# ---------------------------------------------------------------------------------------
import math as _math
from fractions import Fraction as _Fraction

from hypothesis import strategies as _st

from controllers.ccc import CCCParams as _CCCParams, CCCVariant as _CCCVariant
from controllers.limits import InputLimits as _InputLimits


def rationals(lo, hi, denominator: int = 100):
    """Fractions ``k/denominator`` in ``[lo, hi]`` (exact, so numpy/exact comparisons are fair)."""
    lo_k = _math.ceil(_Fraction(lo) * denominator)
    hi_k = _math.floor(_Fraction(hi) * denominator)
    return _st.integers(lo_k, hi_k).map(lambda k: _Fraction(k, denominator))


def ccc_variants():
    return _st.sampled_from(list(_CCCVariant))


@_st.composite
def ccc_params(draw, variant=None):
    """CCCParams over a wide but realistic range (h_st may be 0; gains may be 0)."""
    if variant is None:
        variant = draw(ccc_variants())
    return _CCCParams(
        variant=variant,
        h_st=draw(rationals(0, 20, 2)),
        kappa=draw(rationals(_Fraction(1, 10), 2, 20)),
        v_max=draw(rationals(1, 40, 2)),
        alpha=draw(rationals(0, 2, 20)),
        beta=draw(rationals(0, 2, 20)),
        alpha_cc=draw(rationals(0, 2, 20)),
        delta=draw(rationals(1, 40, 2)),
    )


@_st.composite
def input_limits(draw, allow_none: bool = True):
    """InputLimits; each limit may be absent (None = TOML inf) when ``allow_none``."""

    def maybe(strategy):
        return _st.one_of(_st.none(), strategy) if allow_none else strategy

    return _InputLimits(
        u_low=draw(maybe(rationals(_Fraction(1, 10), 10, 10))),
        u_up=draw(maybe(rationals(_Fraction(1, 10), 5, 10))),
        max_power=draw(maybe(rationals(1000, 400000, 1))),
        effective_mass=draw(_st.one_of(_st.just(_Fraction(9157)), rationals(500, 40000, 1))),
    )


@_st.composite
def headways(draw, params):
    """Exact headways [m]: the law's breakpoints, points 1/100 m around them, or anywhere."""
    marks = [_Fraction(0), params.h_st, params.h_go, params.h_cc]
    special = draw(_st.sampled_from(marks))
    near = special + _Fraction(draw(_st.integers(-300, 300)), 100)
    anywhere = draw(rationals(0, params.h_cc * 2 + 10, 100))
    h = draw(_st.sampled_from([special, near, anywhere]))
    return max(h, _Fraction(0))


@_st.composite
def speeds(draw, v_max):
    """Exact speeds [m/s] in ``[0, 1.5 v_max]``, with 0 and v_max themselves likely."""
    v_max = _Fraction(v_max)
    return draw(_st.one_of(
        _st.sampled_from([_Fraction(0), v_max]),
        rationals(0, v_max * _Fraction(3, 2), 100),
    ))


@_st.composite
def ccc_states(draw, params):
    """An exact state ``(h, v, v1)`` for ``params``."""
    return draw(headways(params)), draw(speeds(params.v_max)), draw(speeds(params.v_max))


# ---------------------------------------------------------------------------------------
# rho_models: critical-distance model parameters, models, formula texts and syntax trees
# ---------------------------------------------------------------------------------------
import ast as _ast

from rho_models import make_rho_model as _make_rho_model

_RHO_PARAMS = {
    "time-headway": dict(d0=rationals(0, 10, 10), T=rationals(_Fraction(1, 10), 3, 10)),
    "braking": dict(
        d0=rationals(0, 10, 10), tau=rationals(0, 2, 10),
        a_e=rationals(_Fraction(1, 2), 10, 10), a_l=rationals(_Fraction(1, 2), 10, 10),
    ),
    "quadratic-braking": dict(
        d0=rationals(0, 10, 10), tau=rationals(0, 2, 10),
        a_e=rationals(_Fraction(1, 2), 10, 10), a_l=rationals(_Fraction(1, 2), 10, 10),
    ),
    "rss": dict(
        d0=rationals(0, 10, 10), r=rationals(0, 2, 10), a_acc=rationals(0, 3, 10),
        b_min=rationals(_Fraction(1, 2), 8, 10), b_max=rationals(_Fraction(1, 2), 10, 10),
    ),
    "sampled-braking": dict(
        d0=rationals(0, 10, 10), b=rationals(_Fraction(1, 2), 8, 10),
        B=rationals(_Fraction(1, 2), 10, 10), A=rationals(0, 3, 10), eps=rationals(0, 1, 20),
    ),
    "ttc": dict(d0=rationals(0, 10, 10), T=rationals(_Fraction(1, 10), 5, 10)),
}

#: formulas (in d0, T, c) for random ``expression`` models; continuous in (v, v1)
RHO_EXPRESSION_FORMULAS = (
    "d0 + T*v",
    "d0 + T*v - c*v**2/100",
    "d0 + max(0, T*(v - v1))",
    "d0 + min(T*v, 30) + c*v/10",
    "d0 + (T*v if v < 20 else 20*T + 2*T*(v - 20))",
    "Piecewise((d0 + T*v, v <= v1), (d0 + T*v + c*(v - v1)**2/10, True))",
    "d0 + T*v + max(0, v**2/(2*4) - v1**2/(2*(c + 1)))",
    "d0 + T*sqrt(v**2 + v1**2 + 1)",
)


def rho_model_params(name: str):
    """Valid parameter mappings for the registered model ``name`` (exact Fractions)."""
    if name == "expression":
        return _st.builds(
            lambda f, d0, T, c: {"formula": f, "params": {"d0": d0, "T": T, "c": c}},
            _st.sampled_from(RHO_EXPRESSION_FORMULAS),
            rationals(0, 10, 10), rationals(_Fraction(1, 10), 3, 10), rationals(0, 5, 10),
        )
    return _st.fixed_dictionaries(_RHO_PARAMS[name])


def rho_model_instances(names=None):
    """Random valid critical-distance models (every registered model unless ``names``)."""
    import rho_models as _rm

    names = list(names) if names is not None else _rm.rho_model_names()
    return _st.sampled_from(names).flatmap(
        lambda n: rho_model_params(n).map(lambda p: _make_rho_model(n, p))
    )


def speed_pairs(hi=40, denominator: int = 64):
    """Exact ``(v, v1)`` in ``[0, hi]^2`` (dyadic: identical as floats), edges likely."""
    one = _st.one_of(_st.sampled_from([_Fraction(0), _Fraction(hi)]), rationals(0, hi, denominator))
    return _st.tuples(one, one)


# ---- Python source for the formula parser ------------------------------------------------
FORMULA_NAME_POOL = (
    "v", "v1", "d0", "T", "sqrt", "min", "max", "Piecewise", "x", "__import__", "open",
    "eval", "exec", "print", "globals", "os", "__builtins__", "cbfcert_canary", "True",
)
FORMULA_TOKENS = (
    "v", "v1", "d0", "T", "0.1", "2", "1e3", "+", "-", "*", "/", "**", "(", ")", ",", " ",
    "<", "<=", ">", ">=", "==", "if", "else", "sqrt", "min", "max", "Piecewise", "True",
    "lambda", ":", ".", "__class__", "[", "]", "'a'", "__import__", "cbfcert_canary()",
    "and", "not", "for", "in", "*", "=", ":=", "@", "//", "%", "j",
)


def formula_texts():
    """Random text: arbitrary unicode, and sequences of formula-ish tokens."""
    return _st.one_of(
        _st.text(max_size=60),
        _st.lists(_st.sampled_from(FORMULA_TOKENS), max_size=25).map("".join),
    )


def _load(name):
    return _ast.Name(id=name, ctx=_ast.Load())


_AST_BINOPS = [_ast.Add, _ast.Sub, _ast.Mult, _ast.Div, _ast.Pow, _ast.FloorDiv, _ast.Mod,
               _ast.MatMult, _ast.LShift, _ast.RShift, _ast.BitOr, _ast.BitXor, _ast.BitAnd]
_AST_UNARY = [_ast.UAdd, _ast.USub, _ast.Not, _ast.Invert]
_AST_CMP = [_ast.Lt, _ast.LtE, _ast.Gt, _ast.GtE, _ast.Eq, _ast.NotEq, _ast.Is, _ast.IsNot,
            _ast.In, _ast.NotIn]


def _no_args():
    return _ast.arguments(posonlyargs=[], args=[], vararg=None, kwonlyargs=[], kw_defaults=[],
                          kwarg=None, defaults=[])


def _ast_leaves():
    return _st.one_of(
        _st.integers(-10**6, 10**6).map(lambda n: _ast.Constant(n)),
        _st.floats(allow_nan=False, allow_infinity=False).map(lambda x: _ast.Constant(x)),
        _st.sampled_from([0, 1, 2, 8, 9, 99999]).map(lambda n: _ast.Constant(n)),
        _st.sampled_from(["a", "os", ""]).map(lambda s: _ast.Constant(s)),
        _st.sampled_from([b"x", True, False, None, 1j, ...]).map(lambda c: _ast.Constant(c)),
        _st.sampled_from(FORMULA_NAME_POOL).map(_load),
    )


def _ast_extend(children):
    small = _st.lists(children, min_size=1, max_size=3)
    return _st.one_of(
        _st.builds(lambda a, op, b: _ast.BinOp(a, op(), b), children, _st.sampled_from(_AST_BINOPS), children),
        _st.builds(lambda op, a: _ast.UnaryOp(op(), a), _st.sampled_from(_AST_UNARY), children),
        _st.builds(
            lambda a, pairs: _ast.Compare(a, [op() for op, _ in pairs], [c for _, c in pairs]),
            children, _st.lists(_st.tuples(_st.sampled_from(_AST_CMP), children), min_size=1, max_size=2),
        ),
        _st.builds(lambda op, xs: _ast.BoolOp(op(), xs), _st.sampled_from([_ast.And, _ast.Or]),
                   _st.lists(children, min_size=2, max_size=3)),
        _st.builds(lambda f, xs: _ast.Call(_load(f), xs, []),
                   _st.sampled_from(FORMULA_NAME_POOL), small),
        _st.builds(lambda f, xs: _ast.Call(f, xs, []), children, small),
        _st.builds(lambda f, x: _ast.Call(_load(f), [], [_ast.keyword(arg="k", value=x)]),
                   _st.sampled_from(["min", "max", "sqrt", "open"]), children),
        _st.builds(lambda f, x: _ast.Call(_load(f), [_ast.Starred(x, _ast.Load())], []),
                   _st.sampled_from(["min", "max", "print"]), children),
        _st.builds(lambda a, c, b, last: _ast.Call(_load("Piecewise"), [
            _ast.Tuple([a, c], _ast.Load()), _ast.Tuple([b, last], _ast.Load())], []),
            children, children, children, _st.one_of(_st.just(_ast.Constant(True)), children)),
        _st.builds(lambda x, attr: _ast.Attribute(x, attr, _ast.Load()), children,
                   _st.sampled_from(["__class__", "real", "system", "__globals__"])),
        _st.builds(lambda x, i: _ast.Subscript(x, i, _ast.Load()), children, children),
        _st.builds(lambda t, a, b: _ast.IfExp(t, a, b), children, children, children),
        _st.builds(lambda xs: _ast.Tuple(xs, _ast.Load()), small),
        _st.builds(lambda xs: _ast.List(xs, _ast.Load()), small),
        _st.builds(lambda xs: _ast.Set(xs), small),
        _st.builds(lambda k, x: _ast.Dict([k], [x]), children, children),
        _st.builds(lambda x: _ast.Lambda(_no_args(), x), children),
        _st.builds(lambda x: _ast.NamedExpr(_ast.Name("z", _ast.Store()), x), children),
        _st.builds(lambda e, it: _ast.ListComp(e, [_ast.comprehension(
            _ast.Name("z", _ast.Store()), it, [], 0)]), children, children),
    )


def _unparse(node):
    try:
        return _ast.unparse(node)
    except Exception:  # a combination unparse cannot print: drop it
        return None


def python_syntax_trees(max_leaves: int = 25):
    """Source text of random Python expression trees (any construct, mostly not allowed)."""
    tree = _st.recursive(_ast_leaves(), _ast_extend, max_leaves=max_leaves)
    return tree.map(_unparse).filter(lambda s: s is not None)


# ---- trees of the allowed grammar (for differential tests against a reference) -------------
def _allowed_leaves():
    return _st.one_of(
        _st.integers(0, 20).map(lambda n: _ast.Constant(n)),
        _st.sampled_from([0.1, 0.25, 1.5, 2.0, 1e-3, 12.75]).map(lambda x: _ast.Constant(x)),
        _st.sampled_from(["v", "v1", "d0", "T"]).map(_load),
    )


def _allowed_extend(children):
    arith = [_ast.Add, _ast.Sub, _ast.Mult, _ast.Div]
    return _st.one_of(
        _st.builds(lambda a, op, b: _ast.BinOp(a, op(), b), children, _st.sampled_from(arith), children),
        _st.builds(lambda a, n: _ast.BinOp(a, _ast.Pow(), _ast.Constant(n)), children, _st.integers(0, 3)),
        _st.builds(lambda a: _ast.UnaryOp(_ast.USub(), a), children),
        _st.builds(lambda f, xs: _ast.Call(_load(f), xs, []), _st.sampled_from(["min", "max"]),
                   _st.lists(children, min_size=2, max_size=3)),
        _st.builds(
            lambda a, op, b, x, y: _ast.IfExp(_ast.Compare(a, [op()], [b]), x, y),
            children, _st.sampled_from([_ast.Lt, _ast.LtE, _ast.Gt, _ast.GtE]), children,
            children, children,
        ),
    )


def allowed_formula_trees(max_leaves: int = 12):
    """``(source text, tree)`` of random formulas in the allowed grammar (no sqrt)."""
    tree = _st.recursive(_allowed_leaves(), _allowed_extend, max_leaves=max_leaves)
    return tree.map(lambda t: (_unparse(t), t)).filter(lambda p: p[0] is not None)


# ---------------------------------------------------------------------------------------
# verify.simulator / cbfcert stress: closed-loop scenarios (defined in verify/strategies.py,
# shared with the falsifier CLI)
# ---------------------------------------------------------------------------------------
from verify.strategies import (  # noqa: E402
    cut_ins as cut_ins,
    default_tol as default_tol,
    full_throttle as full_throttle,
    hard_braking_lead as hard_braking_lead,
    ideal_implementation as ideal_implementation,
    ideal_radar as ideal_radar,
    ideal_v2x as ideal_v2x,
    implementations as implementations,
    initial_states as initial_states,
    lead_profiles as lead_profiles,
    nominal_controllers as nominal_controllers,
    piecewise_lead as piecewise_lead,
    radar_specs as radar_specs,
    scenario_batches as scenario_batches,
    scenarios as scenarios,
    stop_and_go_lead as stop_and_go_lead,
    v2x_specs as v2x_specs,
)
