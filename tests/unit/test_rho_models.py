"""Conformance tests of every registered critical-distance model (docs/rho-models.md).

Every model in the registry runs through the same checks at representative parameters:
numpy == sympy (``expression()``) == exact branches (``exact()``), numpy partials are the
partials of a branch active there and match finite differences away from kinks, the
branches cover the quadrant ``v, v1 >= 0`` and agree where they overlap (exactly, at
rational boundary points, and in floats near irrational ones), and bad parameters are
rejected with messages naming ``name = value``, the rule and the meaning.
"""

from __future__ import annotations

import math
from dataclasses import FrozenInstanceError, fields
from fractions import Fraction

import numpy as np
import pytest
import sympy

import rho_models
from controllers.errors import ConfigError, FormulaError, UnknownNameError
from controllers.symbols import v as V, v1 as V1
from rho_models import (
    Braking,
    Expression,
    describe_models,
    get_rho_model,
    make_rho_model,
    rho_model_names,
)

F = Fraction

#: representative valid parameters per registered model (every model must appear)
REPRESENTATIVE: dict[str, list[tuple[str, dict]]] = {
    "time-headway": [("paper", dict(d0=5, T=1.5))],
    "braking": [
        # a_e <= a_l with a_l/a_e a perfect square: the sqrt boundary has rational points
        ("ae<al", dict(d0=3, tau=0.5, a_e=4, a_l=9)),
        ("ae<al-irrational", dict(d0=3, tau=0.6, a_e=3, a_l=6)),
        ("ae=al", dict(d0=2, tau=1, a_e=5, a_l=5)),
        ("ae>al", dict(d0=3, tau=0.5, a_e=6, a_l=4)),
        ("tau=0,ae>al", dict(d0=0, tau=0, a_e=8, a_l=3)),
        ("tau=0,ae<al", dict(d0=1, tau=0, a_e=2, a_l=7)),
    ],
    "quadratic-braking": [("default", dict(d0=3, tau=0.5, a_e=4, a_l=6))],
    "rss": [
        ("default", dict(d0=2, r=0.5, a_acc=2, b_min=4, b_max=8)),
        ("r=0", dict(d0=0, r=0, a_acc=0, b_min=3, b_max=3)),
    ],
    "sampled-braking": [
        ("default", dict(d0=2, b=4, B=8, A=2, eps=0.1)),
        ("eps=0", dict(d0=0, b=3, B=3, A=0, eps=0)),
    ],
    "ttc": [("default", dict(d0=5, T=3))],
    "expression": [
        ("poly", dict(formula="d0 + T*v - 0.01*v**2", params=dict(d0=5, T=1.5))),
        ("max", dict(formula="d0 + max(0, T*(v - v1))", params=dict(d0=5, T=3))),
        ("piecewise", dict(
            formula="d0 + (T*v if v < 20 else 20*T + 2*T*(v - 20))", params=dict(d0=5, T=1))),
        ("Piecewise-chained", dict(
            formula="Piecewise((d0, 0 <= v < v1), (d0 + T*(v - v1)**2/10, True))",
            params=dict(d0=1, T=2))),
        ("nested", dict(formula="min(max(v, v1), 30) + d0", params=dict(d0=1))),
        ("braking-like", dict(
            formula="d0 + T*v + max(0, v**2/(2*a_e) - v1**2/(2*a_l))",
            params=dict(d0=3, T=0.5, a_e=4, a_l=6))),
        ("sqrt", dict(formula="d0 + T*sqrt(v**2 + v1 + 1)", params=dict(d0=2, T=1))),
    ],
}

CASES = [
    pytest.param(name, params, id=f"{name}[{cid}]")
    for name in sorted(REPRESENTATIVE)
    for cid, params in REPRESENTATIVE[name]
]

HI = 40.0


def _model(name, params):
    return make_rho_model(name, params)


def test_every_registered_model_has_representative_parameters():
    assert set(rho_model_names()) == set(REPRESENTATIVE)
    assert {"time-headway", "braking", "quadratic-braking", "rss", "sampled-braking", "ttc",
            "expression"} <= set(rho_model_names())


# ---- helpers ---------------------------------------------------------------------------
def _lamb(e):
    return sympy.lambdify((V, V1), e, modules="numpy")


def _branch_funcs(model):
    """Per branch: (value, rho_v, rho_v1, [region g]) as float functions (test-side)."""
    out = []
    for br in model.branches():
        out.append((_lamb(br.expr), _lamb(br.rho_v()), _lamb(br.rho_v1()),
                    [_lamb(g) for g in br.region]))
    return out


def _eval(f, v, v1):
    with np.errstate(all="ignore"):
        return np.broadcast_to(np.asarray(f(v, v1), dtype=float), np.shape(v))


def _margins(funcs, v, v1):
    """(n_branches, n_points) least region slack of each branch (inf without region)."""
    rows = []
    for _, _, _, gs in funcs:
        m = np.full(np.shape(v), np.inf)
        for g in gs:
            m = np.minimum(m, _eval(g, v, v1))
        rows.append(m)
    return np.array(rows)


def _random_points(rng, n=120):
    """Dyadic points in [0, 40]^2 (identical as floats and Fractions), edges included."""
    k = rng.integers(0, 40 * 64 + 1, size=(n, 2))
    pts = k / 64.0
    edges = np.array([[0, 0], [0, HI], [HI, 0], [HI, HI], [0, 7], [7, 0], [13, 13]])
    return np.vstack([pts, edges])


def _boundary_points(model, rng, per=4):
    """Float points on each region boundary ``g = 0`` inside [0, 40]^2 (roots of g)."""
    pts = []
    for br in model.branches():
        for g in br.region:
            if not g.is_polynomial(V, V1):
                continue
            for var, other in ((V1, V), (V, V1)):
                if not g.has(var):
                    continue
                for x in rng.uniform(0, HI, size=per):
                    poly = sympy.Poly(g.subs(other, sympy.Float(x, 30)), var)
                    for r in np.roots([float(c) for c in poly.all_coeffs()]):
                        if abs(r.imag) < 1e-9 and -1e-12 <= r.real <= HI:
                            y = max(r.real, 0.0)
                            pts.append((y, x) if var == V else (x, y))
    return np.array(pts).reshape(-1, 2)


def _exact_boundary_points(model, values=(F(0), F(3, 2), F(7), F(41, 3), F(25), F(40))):
    """Rational points on boundaries ``g = 0`` (where g has a rational root)."""
    pts = set()
    for br in model.branches():
        for g in br.region:
            if not g.is_polynomial(V, V1):
                continue
            for var, other in ((V1, V), (V, V1)):
                if not g.has(var):
                    continue
                for x in values:
                    gx = sympy.expand(g.subs(other, sympy.Rational(x.numerator, x.denominator)))
                    if gx == 0 or not gx.has(var):
                        continue
                    for r in sympy.Poly(gx, var).ground_roots():
                        if r.is_Rational and 0 <= r <= 40:
                            y = F(int(r.p), int(r.q))
                            pts.add((y, x) if var == V else (x, y))
    return sorted(pts)


def _all_points(model, seed=0, n=120, n_boundary=60):
    rng = np.random.default_rng(seed)
    bnd = _boundary_points(model, rng)
    if len(bnd) > n_boundary:
        bnd = bnd[rng.choice(len(bnd), n_boundary, replace=False)]
    return np.vstack([_random_points(rng, n), bnd])


# ---- conformance -----------------------------------------------------------------------
@pytest.mark.parametrize("name, params", CASES)
def test_numpy_matches_sympy_expression(name, params):
    model = _model(name, params)
    pts = _all_points(model)
    got = model(pts[:, 0], pts[:, 1])
    assert got.shape == (len(pts),)
    expr = model.expression()
    # the sympy expression evaluated by sympy's own printer-to-numpy at every point ...
    with np.errstate(all="ignore"):
        want = np.broadcast_to(_lamb(expr)(pts[:, 0], pts[:, 1]), got.shape)
    np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-9)
    # ... and substituted exactly at a few of them (boundary points included)
    for (v, v1), g in zip(pts[-12:], got[-12:]):
        exact = expr.subs({V: sympy.Rational(F(v)), V1: sympy.Rational(F(v1))})
        assert math.isclose(g, float(sympy.N(exact, 30)), rel_tol=1e-9, abs_tol=1e-9), (v, v1)


@pytest.mark.parametrize("name, params", CASES)
def test_exact_matches_numpy(name, params):
    model = _model(name, params)
    poly = all(br.is_polynomial for br in model.branches())
    rng = np.random.default_rng(1)
    pts = _random_points(rng, n=40)
    vals = model(pts[:, 0], pts[:, 1])
    dv, dv1 = model.rho_v(pts[:, 0], pts[:, 1]), model.rho_v1(pts[:, 0], pts[:, 1])
    for (v, v1), r, a, b in zip(pts, vals, dv, dv1):
        if not poly:  # exact only where the sqrt happens to be rational
            try:
                er, _, _ = model.exact(F(v), F(v1))
            except ConfigError as err:
                assert "polynomial" in str(err)
            else:
                assert math.isclose(float(er), r, rel_tol=1e-12, abs_tol=1e-12)
            continue
        er, ev, ev1 = model.exact(F(v), F(v1))
        assert all(isinstance(x, Fraction) for x in (er, ev, ev1))
        assert math.isclose(float(er), r, rel_tol=1e-12, abs_tol=1e-12)
        # the exact partials belong to the first branch containing the point; numpy may
        # pick another branch at a kink, so compare partials only where the point is
        # inside a single branch
        inside = [br for br in model.branches() if br.contains(F(v), F(v1))]
        if len(inside) == 1:
            assert math.isclose(float(ev), a, rel_tol=1e-9, abs_tol=1e-12)
            assert math.isclose(float(ev1), b, rel_tol=1e-9, abs_tol=1e-12)


@pytest.mark.parametrize("name, params", CASES)
def test_numpy_partials_belong_to_an_active_branch(name, params):
    model = _model(name, params)
    funcs = _branch_funcs(model)
    pts = _all_points(model, seed=2)
    v, v1 = pts[:, 0], pts[:, 1]
    rv, rv1 = model.rho_v(v, v1), model.rho_v1(v, v1)
    margins = _margins(funcs, v, v1)
    tol = 1e-7 * (1 + np.abs(v) + np.abs(v1)) ** 2
    for i in range(len(v)):
        ok = False
        for j, (_, fv, fv1, _) in enumerate(funcs):
            if margins[j, i] < -tol[i]:
                continue
            a, b = _eval(fv, v[i:i + 1], v1[i:i + 1])[0], _eval(fv1, v[i:i + 1], v1[i:i + 1])[0]
            if math.isclose(a, rv[i], rel_tol=1e-9, abs_tol=1e-9) and \
                    math.isclose(b, rv1[i], rel_tol=1e-9, abs_tol=1e-9):
                ok = True
                break
        assert ok, f"rho_v/rho_v1 at {(v[i], v1[i])} = {(rv[i], rv1[i])} match no active branch"


@pytest.mark.parametrize("name, params", CASES)
def test_partials_match_finite_differences_away_from_kinks(name, params):
    model = _model(name, params)
    rng = np.random.default_rng(3)
    v, v1 = rng.uniform(0.5, HI, 200), rng.uniform(0.5, HI, 200)
    for k, (d, shift) in enumerate(((model.rho_v, (1, 0)), (model.rho_v1, (0, 1)))):
        h = 1e-5
        dv, dv1 = shift[0] * h, shift[1] * h
        f0 = model(v, v1)
        fp, fm = model(v + dv, v1 + dv1), model(v - dv, v1 - dv1)
        fwd, bwd, cen = (fp - f0) / h, (f0 - fm) / h, (fp - fm) / (2 * h)
        smooth = np.abs(fwd - bwd) < 1e-3 * (1 + np.abs(cen))
        assert smooth.mean() > 0.5, "too few smooth points to test"
        np.testing.assert_allclose(d(v, v1)[smooth], cen[smooth], rtol=1e-5, atol=1e-5)


@pytest.mark.parametrize("name, params", CASES)
def test_branches_cover_the_quadrant(name, params):
    model = _model(name, params)
    branches = model.branches()
    assert branches
    for br in branches:
        assert br.meaning and len(br.meaning) > 5
        assert br.expr.free_symbols <= {V, V1}
        for g in br.region:
            assert g.free_symbols <= {V, V1}
    rng = np.random.default_rng(4)
    pts = [(F(int(a), 64), F(int(b), 64)) for a, b in rng.integers(0, 40 * 64 + 1, (40, 2))]
    pts += [(F(0), F(0)), (F(0), F(40)), (F(40), F(0)), (F(7), F(7))]
    pts += _exact_boundary_points(model)
    for v, v1 in pts:
        assert any(br.contains(v, v1) for br in branches), (v, v1)
    # floats: every point of [0, 40]^2 lies in some branch (up to rounding)
    funcs = _branch_funcs(model)
    fpts = _all_points(model, seed=5)
    margins = _margins(funcs, fpts[:, 0], fpts[:, 1])
    tol = 1e-7 * (1 + fpts.sum(axis=1)) ** 2
    assert np.all(margins.max(axis=0) >= -tol)


@pytest.mark.parametrize("name, params", CASES)
def test_branches_agree_where_they_overlap(name, params):
    model = _model(name, params)
    branches = model.branches()
    # exactly, at rational boundary points
    for v, v1 in _exact_boundary_points(model):
        subs = {V: sympy.Rational(v), V1: sympy.Rational(v1)}
        vals = {br.expr.subs(subs) for br in branches if br.contains(v, v1)}
        assert len(vals) == 1, (v, v1, vals)
    # in floats near irrational boundary points
    funcs = _branch_funcs(model)
    rng = np.random.default_rng(6)
    pts = _boundary_points(model, rng, per=8)
    if len(pts) == 0:
        assert len(branches) == 1 or all(not g.is_polynomial(V, V1) for br in branches for g in br.region)
        return
    v, v1 = pts[:, 0], pts[:, 1]
    margins = _margins(funcs, v, v1)
    tol = 1e-7 * (1 + np.abs(v) + np.abs(v1)) ** 2
    for i in range(len(v)):
        active = [j for j in range(len(funcs)) if margins[j, i] >= -tol[i]]
        assert active
        vals = [_eval(funcs[j][0], v[i:i + 1], v1[i:i + 1])[0] for j in active]
        assert max(vals) - min(vals) <= 1e-6 * (1 + abs(max(vals))), (v[i], v1[i], vals)


@pytest.mark.parametrize("name, params", CASES)
def test_numpy_broadcasts(name, params):
    model = _model(name, params)
    v = np.linspace(0, 30, 5)[:, None]
    v1 = np.linspace(0, 30, 4)[None, :]
    for f in (model, model.rho_v, model.rho_v1):
        out = f(v, v1)
        assert out.shape == (5, 4)
        assert np.all(np.isfinite(out))
        np.testing.assert_allclose(out[2, 3], f(v[2, 0], v1[0, 3]))
    assert np.shape(model(3.0, 4.0)) == ()


@pytest.mark.parametrize("name, params", CASES)
def test_models_are_frozen_hashable_and_exact(name, params):
    model = _model(name, params)
    assert model == _model(name, params)
    assert hash(model) == hash(_model(name, params))
    f0 = fields(model)[0].name
    with pytest.raises(FrozenInstanceError):
        setattr(model, f0, 1)
    if name != "expression":
        for f in fields(model):
            assert isinstance(getattr(model, f.name), Fraction)
    for br in model.branches():
        assert not br.expr.atoms(sympy.Float)
        for g in br.region:
            assert not g.atoms(sympy.Float)


# ---- validation ------------------------------------------------------------------------
def _param_cases():
    for name in sorted(REPRESENTATIVE):
        if name == "expression":
            continue
        params = REPRESENTATIVE[name][0][1]
        for spec in get_rho_model(name).parameters:
            yield pytest.param(name, params, spec, id=f"{name}.{spec.name}")


@pytest.mark.parametrize("name, params, spec", list(_param_cases()))
def test_rule_violations_are_rejected_with_rule_and_meaning(name, params, spec):
    bad = 0 if spec.rule == "> 0" else -1
    assert spec.rule in ("> 0", ">= 0")
    with pytest.raises(ConfigError) as err:
        make_rho_model(name, {**params, spec.name: bad})
    msg = str(err.value)
    assert f"{spec.name} = {bad}" in msg
    assert spec.rule in msg and spec.meaning in msg and name in msg
    with pytest.raises(ConfigError, match=spec.name):
        make_rho_model(name, {**params, spec.name: "fast"})
    with pytest.raises(ConfigError, match="boolean"):
        make_rho_model(name, {**params, spec.name: True})


@pytest.mark.parametrize("name", sorted(REPRESENTATIVE))
def test_unknown_and_missing_parameters_list_the_expected_names(name):
    params = REPRESENTATIVE[name][0][1]
    expected = [f.name for f in fields(get_rho_model(name))]
    with pytest.raises(ConfigError) as err:
        make_rho_model(name, {**params, "bogus": 1})
    assert "'bogus'" in str(err.value)
    assert all(n in str(err.value) for n in expected)
    # a near miss gets a suggestion
    first = expected[0]
    typo = first[:-1] + ("X" if first[-1] != "X" else "Y") if len(first) > 2 else first + "x"
    with pytest.raises(ConfigError, match="did you mean"):
        make_rho_model(name, {**{k: x for k, x in params.items() if k != first}, typo: 1})
    with pytest.raises(ConfigError) as err:
        make_rho_model(name, {k: x for k, x in params.items() if k != first})
    assert "missing" in str(err.value) and repr(first) in str(err.value)


def test_specific_validation_messages():
    with pytest.raises(ConfigError, match=r"d0 = -1: must be >= 0 \(standstill gap, m\)"):
        make_rho_model("time-headway", dict(d0=-1, T=1))
    with pytest.raises(ConfigError, match=r"a_e = 0: must be > 0 \(truck \(ego\) braking"):
        make_rho_model("braking", dict(d0=1, tau=1, a_e=0, a_l=1))
    with pytest.raises(ConfigError, match=r"a_e = 0: must be > 0"):
        Braking(d0=1, tau=1, a_e=0, a_l=1)
    with pytest.raises(ConfigError, match=r"params.d0 = -2: must be >= 0"):
        make_rho_model("expression", dict(formula="d0 + v", params=dict(d0=-2)))
    with pytest.raises(ConfigError, match="mapping"):
        make_rho_model("ttc", [("d0", 1)])  # type: ignore[arg-type]
    with pytest.raises(UnknownNameError, match="did you mean 'braking'"):
        make_rho_model("brakng", {})
    # tau = 0 is allowed (Assumption 1 then fails where the lead is fast)
    m = make_rho_model("braking", dict(d0=0, tau=0, a_e=3, a_l=4))
    assert m.rho_v(np.array([10.0]), np.array([30.0]))[0] == 0.0


def test_parameters_are_exact_from_decimal_text():
    m = make_rho_model("braking", dict(d0=0.1, tau="0.6", a_e="3/2", a_l=6))
    assert (m.d0, m.tau, m.a_e, m.a_l) == (F(1, 10), F(3, 5), F(3, 2), F(6))
    e = make_rho_model("expression", dict(formula="d0 + T*v", params=dict(d0=0.1, T="3/5")))
    assert e.params == {"d0": F(1, 10), "T": F(3, 5)}
    assert e.expression() == sympy.Rational(1, 10) + sympy.Rational(3, 5) * V


def test_describe_models_lists_every_model():
    rows = describe_models()
    assert [r["name"] for r in rows] == rho_model_names()
    for r in rows:
        assert r["formula"] and r["source"]
        cls = get_rho_model(r["name"])
        assert [p["name"] for p in r["parameters"]] == [f.name for f in fields(cls)]
        for p in r["parameters"]:
            assert p["unit"] and p["meaning"] and p["rule"]
    assert rho_models.from_mapping is make_rho_model


# ---- braking specifics -----------------------------------------------------------------
def _b_hat_math(v, v1, tau, a_e, a_l):
    """b_hat written literally as in docs/rho-models.md#the-braking-distance-of-he-and-orosz (with sqrt), floats."""
    w = max(v - a_e * tau, 0.0)
    if a_e <= a_l:
        if v1 >= math.sqrt(a_l / a_e) * w:
            return tau * v
        return tau * v + w**2 / (2 * a_e) - v1**2 / (2 * a_l)
    if v1 >= w:
        return tau * v
    if (a_l / a_e) * w < v1 < w:
        return tau * v + (w - v1) ** 2 / (2 * (a_e - a_l))
    return tau * v + w**2 / (2 * a_e) - v1**2 / (2 * a_l)


@pytest.mark.parametrize("cid, params", REPRESENTATIVE["braking"], ids=[c for c, _ in REPRESENTATIVE["braking"]])
def test_braking_equals_the_math_md_formula(cid, params):
    m = make_rho_model("braking", params)
    tau, a_e, a_l = float(m.tau), float(m.a_e), float(m.a_l)
    rng = np.random.default_rng(7)
    pts = np.vstack([rng.uniform(0, HI, (300, 2)), _boundary_points(m, rng)])
    got = m(pts[:, 0], pts[:, 1])
    want = [float(m.d0) + _b_hat_math(a, b, tau, a_e, a_l) for a, b in pts]
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-9)


@pytest.mark.parametrize("cid, params", REPRESENTATIVE["braking"], ids=[c for c, _ in REPRESENTATIVE["braking"]])
def test_braking_branches_are_polynomial_and_agree_symbolically(cid, params):
    m = make_rho_model("braking", params)
    brs = m.branches()
    assert all(br.is_polynomial for br in brs)
    tau, a_e, a_l = (sympy.Rational(x) for x in (m.tau, m.a_e, m.a_l))
    w = V - a_e * tau
    if m.tau > 0:
        assert brs[0].region == (a_e * tau - V,)
        # at v = a_e tau (w = 0) every branch reduces to d0 + tau v at v1 = 0
        vals = {sympy.simplify(br.expr.subs({V: a_e * tau, V1: 0})) for br in brs}
        assert len(vals) == 1
        brs = brs[1:]
    if m.a_e <= m.a_l:
        lin, full = brs
        # boundary v1 = sqrt(a_l/a_e) w, exactly (irrational in general)
        diff = (lin.expr - full.expr).subs(V1, sympy.sqrt(a_l / a_e) * w)
        assert sympy.simplify(diff) == 0
    else:
        lin, mid, full = brs
        assert sympy.expand((lin.expr - mid.expr).subs(V1, w)) == 0
        assert sympy.expand((mid.expr - full.expr).subs(V1, a_l / a_e * w)) == 0


def test_braking_rho_v_at_least_tau_and_nonincreasing_in_v1():
    for params in (dict(d0=0, tau=0.7, a_e=3, a_l=5), dict(d0=0, tau=0.7, a_e=5, a_l=3)):
        m = make_rho_model("braking", params)
        v, v1 = np.meshgrid(np.linspace(0, 40, 81), np.linspace(0, 40, 81))
        assert np.all(m.rho_v(v, v1) >= 0.7 - 1e-12)
        assert np.all(m.rho_v1(v, v1) <= 0)
        assert np.all(np.diff(m(v, v1), axis=0) <= 1e-12)  # along v1
        assert np.all(np.diff(m(v, v1), axis=1) > 0)  # along v


# ---- other model specifics --------------------------------------------------------------
def test_ttc_and_rss_branches():
    ttc = make_rho_model("ttc", dict(d0=5, T=3))
    assert [br.expr for br in ttc.branches()] == [5 + 3 * (V - V1), sympy.Integer(5)]
    assert "lead" in ttc.branches()[1].meaning
    assert ttc(10.0, 20.0) == 5.0 and ttc(20.0, 10.0) == 35.0
    rss = make_rho_model("rss", dict(d0=2, r=0.5, a_acc=2, b_min=4, b_max=8))
    br_pos, br_zero = rss.branches()
    assert br_zero.expr == 2 and "clipped at 0" in br_zero.meaning
    assert br_pos.region == (rss.bracket(),) and br_zero.region == (-rss.bracket(),)
    # r = 0.5, a_acc = 2: bracket(0, 0) = a_acc r^2/2 + (r a_acc)^2/(2 b_min) = 1/4 + 1/8
    assert rss.exact(F(0), F(0))[0] == 2 + F(1, 4) + F(1, 8)
    assert rss(0.0, 40.0) == 2.0


def test_quadratic_and_sampled_braking_values():
    q = make_rho_model("quadratic-braking", dict(d0=3, tau=0.5, a_e=4, a_l=6))
    assert q.exact(F(10), F(20)) == (3 + 5 + F(100, 8) - F(400, 12), F(1, 2) + F(10, 4), -F(20, 6))
    assert q(10.0, 40.0) < 0  # may be negative
    s = make_rho_model("sampled-braking", dict(d0=2, b=4, B=8, A=2, eps=0.1))
    # d0 + v^2/(2b) - v1^2/(2B) + (A/b + 1)(A eps^2/2 + eps v) at v = 10, v1 = 4
    want = 2 + F(100, 8) - F(16, 16) + (F(2, 4) + 1) * (2 * F(1, 100) / 2 + F(1, 10) * 10)
    assert s.exact(F(10), F(4))[0] == want
    assert math.isclose(s(10.0, 4.0), float(want))


# ---- expression specifics -------------------------------------------------------------
def test_expression_branches_from_max_and_conditionals():
    e = Expression(formula="d0 + max(0, T*(v - v1))", params={"d0": 5, "T": 3})
    brs = e.branches()
    assert len(brs) == 2 and all(br.is_polynomial for br in brs)
    exprs = {br.expr for br in brs}
    assert exprs == {sympy.Integer(5), 5 + 3 * V - 3 * V1}

    p = Expression(formula="d0 + (T*v if 0 <= v < 20 else 20*T)", params={"d0": 1, "T": 2})
    brs = p.branches()
    # arm 1 on 0 <= v <= 20; the else arm where v >= 20 (closure of the negation; its
    # v <= 0 part meets the quadrant only on the line v = 0 and is dropped)
    assert [br.expr for br in brs] == [1 + 2 * V, sympy.Integer(41)]
    assert brs[0].region == (V, 20 - V)
    assert brs[1].region == (V - 20,)
    assert "arm 1 of 2" in brs[0].meaning and "otherwise" in brs[1].meaning

    n = Expression(formula="min(max(v, v1), 30)", params={})
    assert len(n.branches()) >= 3
    assert n.exact(F(35), F(1))[0] == 30 and n.exact(F(3), F(10))[0] == 10


def test_expression_sqrt_branch_is_not_polynomial():
    e = Expression(formula="d0 + sqrt(v**2 + 1)", params={"d0": 1})
    (br,) = e.branches()
    assert not br.is_polynomial
    assert math.isclose(e(3.0, 0.0), 1 + math.sqrt(10))
    assert math.isclose(e.rho_v(3.0, 0.0), 3 / math.sqrt(10))
    with pytest.raises(ConfigError, match="polynomial"):
        e.exact(F(3), F(0))
    # sqrt of a negative value is nan (no warning), not a crash
    neg = Expression(formula="sqrt(v - 10)", params={})
    assert np.isnan(neg(1.0, 0.0))


def test_expression_abs_from_sqrt_of_square_is_split():
    e = Expression(formula="sqrt((v - v1)**2)", params={})
    brs = e.branches()
    assert len(brs) == 2 and all(br.is_polynomial for br in brs)
    assert e.exact(F(3), F(5))[0] == 2


def test_expression_params_are_immutable_and_hashable():
    a = Expression(formula="d0 + T*v", params={"T": 0.1, "d0": 1})
    b = Expression(formula="d0 + T*v", params={"d0": F(1), "T": F(1, 10)})
    assert a == b and hash(a) == hash(b)
    with pytest.raises(TypeError):
        a.params["T"] = 2  # type: ignore[index]
    assert dict(a.params) == {"T": F(1, 10), "d0": F(1)}
    assert a != Expression(formula="d0 + T*v", params={"d0": 1, "T": 0.2})


def test_expression_must_be_continuous():
    # rho jumping up at v = 20 would let the state leave C while each branch's CBF
    # condition holds: refused (exactly, on the domain), naming the place and the jump
    from verify.domain import Domain
    from verify.rho_domain import analyse_rho_on_domain

    D = Domain(v=(0, 100), v1=(0, 100), a1=(-1, 1))

    def check(formula, **params):
        return analyse_rho_on_domain(Expression(formula=formula, params=params), D)

    with pytest.raises(FormulaError, match=r"discontinuous at v = 20 m/s.*gives rho = 101 m there.*tends to 1 m"):
        check("d0 if v < 20 else d0 + 100", d0=1)
    with pytest.raises(FormulaError, match="discontinuous"):
        check("v if v*v1 < 100 else 10")
    with pytest.raises(FormulaError, match="discontinuous"):
        check("Piecewise((v, v < v1), (v1 + 1, True))")
    # a jump exactly on the quadrant's edge (found by the random-formula property test)
    with pytest.raises(FormulaError, match="discontinuous at v = 0 m/s"):
        check("0 if 0 < v else 1")
    # continuous arms are accepted, also along a curved switch v*v1 = 100
    check("v*v1 if v*v1 < 100 else 100")
    check("d0 + (T*v if v < 20 else 20*T + 2*T*(v - 20))", d0=1, T=2)
    # a jump outside D does not matter: D = [0, 10]^2 never reaches v = 20
    analyse_rho_on_domain(Expression(formula="d0 if v < 20 else d0 + 100", params={"d0": 1}),
                          Domain(v=(0, 10), v1=(0, 10), a1=(-1, 1)))


def test_expression_rejections():
    with pytest.raises(FormulaError, match="name 'x'"):
        Expression(formula="v + x", params={})
    with pytest.raises(FormulaError, match="state variable"):
        Expression(formula="v", params={"v1": 1})
    with pytest.raises(FormulaError, match="function name"):
        Expression(formula="v", params={"sqrt": 1})
    with pytest.raises(FormulaError, match="must be a string"):
        Expression(formula=3, params={})  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="params.T"):
        Expression(formula="T*v", params={"T": "fast"})
    many = " + ".join(f"max(v, {k})" for k in range(1, 10))  # 2^9 = 512 branches
    with pytest.raises(FormulaError, match="branches"):
        Expression(formula=many, params={})
    assert issubclass(FormulaError, ConfigError)
