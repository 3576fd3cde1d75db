"""A Z3 second opinion on the certification engine (nonlinear real arithmetic).

Two uses:

* :func:`decide_piece_z3` decides one engine piece: "is there ``x`` in the box with every
  ``g_i(x) >= 0`` and ``p(x) < 0``?" with exact rational coefficients (``z3.RealVal("p/q")``).
  ``unsat`` means the piece holds (``proven``); ``sat`` gives a point that is re-checked
  exactly with :class:`~fractions.Fraction` on the piece polynomial (``counterexample``);
  anything else is ``unknown`` (no opinion). :func:`cross_check` compares these verdicts
  with an engine :class:`~verify.engine.CertificationResult` piece by piece and raises
  :class:`Z3DisagreementError` naming the piece when the two disagree.
* :func:`decide_config_z3` is the whole problem as a user would write it directly in Z3
  (variables ``h, v, v1, a1``, the CCC law and ``sat`` written with ``If``): a baseline for
  the benchmarks, independent of the engine's piece construction.

A Z3 ``unsat`` is an exact decision procedure's answer (nlsat, cylindrical algebraic
decomposition), but it is not a checkable certificate: the engine's certificates remain the
proof; Z3 is only a second opinion.
"""

from __future__ import annotations

import time
from fractions import Fraction
from typing import Any

import sympy

from controllers.ccc import CCCVariant
from controllers.errors import CbfcertError
from controllers.exact import fraction_str
from controllers.symbols import v as V, v1 as V1

from .polynomial import Poly, poly_eval

__all__ = ["Z3DisagreementError", "decide_piece_z3", "cross_check", "decide_config_z3",
           "z3_available"]


class Z3DisagreementError(CbfcertError):
    """The engine and Z3 disagree on a piece (one of them, or the piece construction, is wrong)."""


def z3_available() -> bool:
    try:
        import z3  # noqa: F401
    except ImportError:
        return False
    return True


def _z3():
    try:
        import z3
    except ImportError as err:  # pragma: no cover - z3-solver is a declared dependency
        raise CbfcertError("--cross-check z3 needs the z3-solver package: pip install z3-solver") from err
    return z3


def _q(z3, x: Fraction | int, ctx=None):
    x = Fraction(x)
    return z3.RealVal(f"{x.numerator}/{x.denominator}", ctx)


def _poly_z3(z3, p: Poly, xs):
    terms = []
    for e, c in p.items():
        t = _q(z3, c)
        for x, k in zip(xs, e):
            for _ in range(k):
                t = t * x
        terms.append(t)
    return z3.Sum(terms) if terms else z3.RealVal(0)


def _value_candidates(z3, val) -> list[Fraction]:
    """Exact rationals for a model value: itself if rational, else decimal approximations."""
    if z3.is_rational_value(val):
        return [Fraction(val.numerator_as_long(), val.denominator_as_long())]
    out = []
    for digits in (12, 24, 48):
        s = val.approx(digits).as_decimal(digits).rstrip("?")
        out.append(Fraction(s))
    return out


def _solver(z3, timeout_s: float, ctx=None):
    s = z3.SolverFor("QF_NRA", ctx=ctx)
    s.set("timeout", max(1, int(timeout_s * 1000)))
    return s


def decide_piece_z3(piece, timeout_s: float = 30) -> tuple[str, dict | None, float]:
    """Decide one piece with Z3.

    Parameters
    ----------
    piece : verify.pieces.Piece
    timeout_s : float
        Z3 time limit [s].

    Returns
    -------
    (status, model, seconds)
        ``status`` is ``"proven"`` (Z3 ``unsat``: no region point with ``p < 0``),
        ``"counterexample"`` (``sat``) or ``"unknown"`` (timeout, ``unknown``, or a
        non-polynomial piece). ``model`` (for ``sat``) maps variable names to exact strings,
        with ``"p"`` the exact value of the piece polynomial there and ``"confirmed"`` True
        when the exact re-check (box, constraints, ``p < 0`` in Fractions) passed.
    """
    t0 = time.perf_counter()
    if not piece.polynomial:
        return "unknown", None, 0.0
    z3 = _z3()
    xs = [z3.Real(n) for n in piece.variables]
    gs = [_poly_z3(z3, g, xs) for g in piece.constraints]
    pz = _poly_z3(z3, piece.p, xs)

    def solver(strict: bool, fixed=()):
        s = _solver(z3, max(0.001, timeout_s - (time.perf_counter() - t0)))
        for x, (lo, hi) in zip(xs, piece.box):
            s.add(x >= _q(z3, lo), x <= _q(z3, hi))
        s.add(*[(g > 0) if strict else (g >= 0) for g in gs])
        s.add(pz < 0)
        for x, val in fixed:
            s.add(x == _q(z3, val))
        return s

    s = solver(False)
    r = s.check()
    seconds = time.perf_counter() - t0
    if r == z3.unsat:
        return "proven", None, seconds
    if r != z3.sat:
        return "unknown", {"reason": s.reason_unknown()}, seconds

    def confirm(m):
        cands = [_value_candidates(z3, m.eval(x, model_completion=True)) for x in xs]
        best = None
        for k in range(max(len(c) for c in cands)):
            pt = tuple(c[min(k, len(c) - 1)] for c in cands)
            ok = (all(lo <= x <= hi for x, (lo, hi) in zip(pt, piece.box))
                  and all(poly_eval(g, pt) >= 0 for g in piece.constraints))
            val = poly_eval(piece.p, pt)
            best = (pt, val, ok and val < 0)
            if best[2]:
                break
        return best

    pt, val, confirmed = confirm(s.model())
    if not confirmed:
        # the model may be an algebraic point on the region's boundary: look for an interior
        # point (strict constraints), then fix coordinates to short rationals one at a time
        s2 = solver(True)
        if s2.check() == z3.sat:
            m2 = s2.model()
            got = confirm(m2)
            if got[2]:
                pt, val, confirmed = got
            else:
                fixed: list = []
                for x in xs:
                    c = _value_candidates(z3, m2.eval(x, model_completion=True))[0]
                    c = c.limit_denominator(10**6) if c.denominator > 10**6 else c
                    s3 = solver(True, fixed + [(x, c)])
                    if s3.check() == z3.sat:
                        fixed.append((x, c))
                        m2 = s3.model()
                got = confirm(m2)
                if got[2]:
                    pt, val, confirmed = got
    seconds = time.perf_counter() - t0
    model = {n: fraction_str(x) for n, x in zip(piece.variables, pt)}
    model["p"] = fraction_str(val)
    model["confirmed"] = confirmed
    return "counterexample", model, seconds


def _engine_status(outcome) -> str:
    st = outcome.proof.status.value
    if st == "proven":
        return "proven"
    if st == "counterexample-candidate":
        return "counterexample-candidate"
    return st


def _exact_candidate(piece, candidates) -> tuple | None:
    """A candidate point that is exactly in the piece's region with ``p < 0``, if any."""
    for pt in candidates:
        pt = tuple(Fraction(x) for x in pt)
        if (all(lo <= x <= hi for x, (lo, hi) in zip(pt, piece.box))
                and all(poly_eval(g, pt) >= 0 for g in piece.constraints)
                and poly_eval(piece.p, pt) < 0):
            return pt
    return None


def _contains(piece, b: Fraction, v: Fraction, v1: Fraction) -> bool:
    if piece.variables == ("b", "v1"):
        if v != 0:
            return False
        pt = (b, v1)
    else:
        pt = (b, v, v1)
    if not all(lo <= x <= hi for x, (lo, hi) in zip(pt, piece.box)):
        return False
    return all(poly_eval(g, pt) >= 0 for g in piece.constraints)


def cross_check(result, timeout_s: float = 30, *, budget_s: float | None = None) -> dict[str, Any]:
    """Compare an engine result with Z3, piece by piece.

    Every piece of ``result.piece_set`` is decided by :func:`decide_piece_z3` (until
    ``budget_s`` is spent; the rest count as ``skipped``). A disagreement is

    * the engine proved a piece and Z3 found an exactly confirmed point with ``p < 0``;
    * the engine reported a candidate that is exactly in the region with ``p < 0`` and Z3
      says ``unsat``;
    * a ``falsified`` verdict whose counterexample's exact margin is not negative, or whose
      state lies only in pieces Z3 proves.

    Z3 ``unknown`` is no opinion.

    Returns
    -------
    dict
        JSON-able summary: ``{"solver", "agree", "proven", "counterexample", "unknown",
        "skipped", "compared", "seconds", "pieces": [{"id", "engine", "z3", "seconds"}],
        "counterexample_margin"}``.

    Raises
    ------
    Z3DisagreementError
        Naming the piece (or the counterexample) on which engine and Z3 disagree.
    """
    from .falsifier import exact_margin

    z3 = _z3()
    t0 = time.perf_counter()
    engine = {o.piece.id: o for o in result.outcomes}
    rows = []
    counts = {"proven": 0, "counterexample": 0, "unknown": 0, "skipped": 0}
    compared = 0
    z3_status: dict[str, str] = {}
    for pc in result.piece_set.pieces:
        if budget_s is not None and time.perf_counter() - t0 > budget_s:
            counts["skipped"] += 1
            rows.append({"id": pc.id, "engine": _engine_status(engine[pc.id]) if pc.id in engine else "not run",
                         "z3": "skipped", "seconds": 0.0})
            continue
        st, model, sec = decide_piece_z3(pc, timeout_s)
        z3_status[pc.id] = st
        counts[st] += 1
        row = {"id": pc.id, "engine": "not run", "z3": st, "seconds": round(sec, 4)}
        if model is not None and st == "counterexample":
            row["z3_point"] = model
        if pc.id in engine:
            out = engine[pc.id]
            es = _engine_status(out)
            row["engine"] = es
            if st != "unknown":
                compared += 1
            if es == "proven" and out.tolerance is None and st == "counterexample" and model.get("confirmed"):
                raise Z3DisagreementError(
                    f"piece {pc.id} ({pc.meaning}): the engine proved p >= 0 but Z3 found a point with "
                    f"p < 0 (exactly re-checked): {model}. One of the provers is wrong; please report it.")
            if es == "counterexample-candidate" and st == "proven":
                pt = _exact_candidate(pc, out.proof.candidates)
                if pt is not None:
                    raise Z3DisagreementError(
                        f"piece {pc.id} ({pc.meaning}): the engine found p < 0 at "
                        f"{dict(zip(pc.variables, map(fraction_str, pt)))} (exact) but Z3 says unsat. "
                        "Z3 or the exact evaluation is wrong; please report it.")
        rows.append(row)
    summary: dict[str, Any] = {"solver": f"z3 {z3.get_version_string()}", "timeout_s": timeout_s,
                               **counts, "compared": compared, "pieces": rows,
                               "counterexample_margin": None}
    cx = result.counterexample
    if cx is not None:
        again = exact_margin(result.config, cx.h, cx.v, cx.v1, cx.a1)
        if again is None or again.margin >= 0:
            raise Z3DisagreementError(
                f"counterexample h = {fraction_str(cx.h)}, v = {fraction_str(cx.v)}, v1 = {fraction_str(cx.v1)}, "
                f"a1 = {fraction_str(cx.a1)}: the exact re-evaluation gives "
                f"{'an inadmissible state' if again is None else 'margin ' + fraction_str(again.margin)} >= 0")
        summary["counterexample_margin"] = fraction_str(again.margin)
        holding = [pc for pc in result.piece_set.pieces if _contains(pc, cx.b, cx.v, cx.v1)]
        if holding and all(z3_status.get(pc.id) == "proven" for pc in holding):
            raise Z3DisagreementError(
                f"the counterexample (h = {fraction_str(cx.h)}, v = {fraction_str(cx.v)}, v1 = "
                f"{fraction_str(cx.v1)}, margin {fraction_str(cx.margin)} < 0) lies in pieces "
                f"{', '.join(pc.id for pc in holding)}, which Z3 proves: the piece construction "
                "misses part of the problem; please report it.")
        summary["counterexample_pieces"] = [pc.id for pc in holding]
    summary["agree"] = True
    summary["seconds"] = round(time.perf_counter() - t0, 4)
    return summary


# --------------------------------------------------------------------------------------
# the whole problem written directly in Z3 (baseline)
# --------------------------------------------------------------------------------------
def _sympy_poly_z3(z3, expr: sympy.Expr, zv, zv1):
    """A polynomial in ``v, v1`` with rational coefficients -> Z3 term."""
    P = sympy.Poly(sympy.expand(expr), V, V1)
    ctx = zv.ctx
    terms = []
    for (i, j), c in P.terms():
        if not c.is_Rational:
            raise ValueError(f"coefficient {c} is not rational")
        t = _q(z3, Fraction(int(c.p), int(c.q)), ctx)
        for _ in range(i):
            t = t * zv
        for _ in range(j):
            t = t * zv1
        terms.append(t)
    return z3.Sum(terms) if terms else z3.RealVal(0, ctx)


def _law_z3(z3, ccc, h, v, v1, A):
    """``eq:safecontroller`` with ``If``; ``A`` is a variable (both values allowed at ``h_CC``)."""
    ctx = h.ctx
    q = lambda x: _q(z3, x, ctx)  # noqa: E731
    h_st, kappa, v_max = q(ccc.h_st), q(ccc.kappa), q(ccc.v_max)
    alpha, beta = q(ccc.alpha), q(ccc.beta)
    lin = kappa * (h - h_st)
    if ccc.variant is CCCVariant.MOLNAR:
        Vh = z3.If(lin <= v_max, lin, v_max)
    else:
        Vh = z3.If(h <= h_st, z3.RealVal(0, ctx), z3.If(lin <= v_max, lin, v_max))
    W = z3.If(v1 <= v_max, v1, v_max)
    cons = []
    if ccc.variant is CCCVariant.TAPERED:
        h_go, h_cc, delta, alpha_cc = q(ccc.h_go), q(ccc.h_cc), q(ccc.delta), q(ccc.alpha_cc)
        Bh = z3.If(h <= h_go, beta, z3.If(h <= h_cc, beta * (h_cc - h) / delta, z3.RealVal(0, ctx)))
        # the jump of A at h_CC: both laws are checked there (docs/verification.md#the-pieces)
        cons += [z3.Implies(h < h_cc, A == alpha), z3.Implies(h > h_cc, A == alpha_cc),
                 z3.Or(A == alpha, A == alpha_cc)]
    else:
        Bh = beta
        cons.append(A == alpha)
    return A * (Vh - v) + Bh * (W - v), cons


def _sat_z3(z3, limits, u, v, s):
    """Constraints making ``s = sat(u)`` (eq:adeslimits), closed cases, no division."""
    q = lambda x: _q(z3, x, v.ctx)  # noqa: E731
    lo = None if limits.u_low is None else -q(limits.u_low)
    up = None if limits.u_up is None else q(limits.u_up)
    pm = None if limits.power_per_mass is None else q(limits.power_per_mass)

    def below_power(x):  # x <= P/(m_eff v), absent at v = 0
        return True if pm is None else z3.Or(v <= 0, x * v <= pm)

    cases = []
    above_lo = True if lo is None else u >= lo
    if lo is not None:
        cases.append(z3.And(u <= lo, s == lo))
    lin = [above_lo, below_power(u), s == u]
    if up is not None:
        lin.append(u <= up)
        cases.append(z3.And(u >= up, below_power(up), s == up))
    cases.append(z3.And(*lin))
    if pm is not None:
        # power-limited: s = P/(m_eff v) <= u_up, written s v = P/m_eff (v > 0)
        pw = [v > 0, u * v >= pm, s * v == pm]
        if up is not None:
            pw.append(up * v >= pm)
        cases.append(z3.And(*pw))
    return z3.Or(*cases)


def decide_config_z3(config, timeout_s: float = 30) -> tuple[str, float]:
    """The whole CBF condition of ``config`` as one Z3 query (no engine pieces).

    Variables ``h, v, v1, a1`` with the domain ``D`` (incl. ``closing_max`` and the boundary
    rules for ``a1``), ``h >= max(rho, 0)``; the CCC law written with ``If`` on ``h``
    (``A`` may take both values at ``h = h_CC``), ``sat`` as closed cases (the power limit as
    ``u v <= P/m_eff``), ``u_eff = max(sat(u), 0)`` at ``v = 0``. ``rho`` is the
    disjunction of its branches, each on the closure of its region with its own
    derivatives: the value is that of the if-then-else of the branches (they agree where
    regions meet) and at a kink both one-sided conditions are checked, as docs/verification.md#the-pieces requires.
    The query "margin < 0" is ``sat`` -> ``falsified``, ``unsat`` -> ``certified``. Each call
    builds its query in a fresh Z3 context, so its answer and time do not depend on earlier calls.

    Only the ideal loop is written: a config with a non-ideal ``[implementation]`` (sampling,
    actuator lag, sensor errors, V2X age) asks for the robust condition (R) of
    docs/implementation.md, which this baseline does not encode, so it answers ``"unknown"``
    (no opinion) rather than decide the ideal condition (a different question).

    Returns
    -------
    (verdict, seconds)
        ``verdict`` in ``"certified"``, ``"falsified"``, ``"unknown"`` (timeout, a
        non-polynomial ``rho`` branch, or a non-ideal implementation).
    """
    if not config.implementation.is_ideal:
        return "unknown", 0.0
    z3 = _z3()
    dom = config.domain
    # a fresh context per query: in the shared default context Z3's time on a hard query
    # depended on the queries made before it (0.04 s or 10 s for the same query on the
    # benchmark's hard instances); a fresh one makes each call as a fresh process sees it.
    # Creating it (about 10 ms) is not part of the decision time: the clock starts after it,
    # as it would for the second query of a shared context.
    ctx = z3.Context()
    t0 = time.perf_counter()
    h, v, v1, a1, A, s = (z3.Real(n, ctx) for n in ("h", "v", "v1", "a1", "A", "s"))
    q = lambda x: _q(z3, x, ctx)  # noqa: E731
    try:
        branches = []
        for br in config.rho.branches():
            if not br.is_polynomial:
                raise ValueError(br.meaning)
            rho = br.expr
            branches.append((
                [_sympy_poly_z3(z3, g, v, v1) >= 0 for g in br.region],
                _sympy_poly_z3(z3, rho, v, v1),
                _sympy_poly_z3(z3, sympy.diff(rho, V), v, v1),
                _sympy_poly_z3(z3, sympy.diff(rho, V1), v, v1)))
    except ValueError:
        return "unknown", time.perf_counter() - t0
    sol = _solver(z3, timeout_s, ctx)
    sol.add(v >= q(dom.v[0]), v <= q(dom.v[1]), v1 >= q(dom.v1[0]), v1 <= q(dom.v1[1]),
            a1 >= q(dom.a1[0]), a1 <= q(dom.a1[1]), h >= 0)
    sol.add(z3.Implies(v1 == q(dom.v1[0]), a1 >= 0), z3.Implies(v1 == q(dom.v1[1]), a1 <= 0))
    if dom.closing_max is not None:
        sol.add(v - v1 <= q(dom.closing_max), v1 - v <= q(dom.closing_max))
    u, law_cons = _law_z3(z3, config.ccc, h, v, v1, A)
    sol.add(*law_cons)
    sol.add(_sat_z3(z3, config.limits, u, v, s))
    ueff = z3.If(v <= 0, z3.If(s >= 0, s, z3.RealVal(0, ctx)), s)
    gamma = q(config.gamma)
    cases = []
    for region, rho, rv, rv1 in branches:
        m = (v1 - v) - rv * ueff - rv1 * a1 + gamma * (h - rho)
        cases.append(z3.And(*region, h >= rho, m < 0))
    sol.add(z3.Or(*cases))
    r = sol.check()
    seconds = time.perf_counter() - t0
    if r == z3.unsat:
        return "certified", seconds
    if r == z3.sat:
        return "falsified", seconds
    return "unknown", seconds
