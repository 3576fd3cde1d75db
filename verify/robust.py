"""The robust CBF condition of an implementation (docs/implementation.md).

One mechanism: every effect of the implementation (controller period ``dt_c``, actuator lag
``tau_a``, sensor error bounds ``e_h, e_v, e_v1``, V2X data age ``sigma_v2x``) becomes a bounded
difference between the state a command was computed from and the current state, plus, with
lag, a convex combination with the worst admissible acceleration:

* the error box ``E`` (:class:`ErrorBox`, step 1 of docs/implementation.md): measured minus
  true headway ``e_h in [-Dh_minus, Dh_plus]``, lead speed ``e_v1 in [-Dv1_minus, Dv1_plus]``,
  the truck's speed at the sample ``v_p = v + e_p``, ``e_p in [-A u_up, A u_low]`` (also the speed
  the power cap was evaluated at), and its sensor error ``e_v in [-e_v, e_v]``; ``A = dt_c + s0``
  is the largest age of an applied command;
* the lag weight ``eps`` (:func:`lag_weight`, step 2): a rational upper bound of
  ``exp(-s0/tau_a)`` (one over a truncated exponential series);
* the condition (R) (step 3): for every ``x`` in ``{b >= b_lo} ∩ D``, every error in ``E`` and
  both ends of ``a1``::

      (1 - eps) m(x, c, a1) + eps m(x, a_w, a1) >= 0     (times v_p on the power regime)

  with ``c = sat_{v_p}(u(h + e_h, v + e_p + e_v, v1 + e_v1))`` and ``a_w`` the worst admissible
  acceleration, and ``m(x, 0, a1) >= 0`` on the whole face ``v = 0``.

With every perturbation zero the ideal pieces of :mod:`verify.pieces` are used unchanged
(:func:`verify.pieces.build_pieces` dispatches here only for a non-ideal implementation).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from fractions import Fraction

import sympy

from controllers.ccc import CCCVariant
from controllers.ccc_law import LawPiece, ccc_law_pieces
from controllers.errors import ConfigError
from controllers.exact import fraction_str
from controllers.symbols import as_expr, b as B, h as H, rational as rat, v as V, v1 as V1

__all__ = ["ErrorBox", "RobustCondition", "robust_condition", "lag_weight", "measured_law_pieces",
           "build_robust_pieces", "ERROR_SYMBOLS", "WINDOW_FACTORS", "default_lag_window", "with_common_lag_window",
           "robust_claim_json", "robust_margin_exact", "collision_words"]

#: The error variables of the robust pieces, in this order after ``(b, v, v1)``.
E_H, E_V1, E_P, E_V = sympy.symbols("e_h e_v1 e_p e_v", real=True)
ERROR_SYMBOLS = (E_H, E_V1, E_P, E_V)

#: Candidate lag windows ``s0 = k tau_a`` when ``lag_window`` is not given (:func:`default_lag_window`).
WINDOW_FACTORS = (Fraction(1, 2), *(Fraction(k) for k in range(1, 13)))
#: The truncated series stops when its next term is below this fraction of the partial sum.
_SERIES_RELATIVE = Fraction(1, 10**4)
#: The series argument ``s0/tau`` is capped here (:func:`lag_weight`).
_SERIES_CAP = Fraction(40)


@dataclass(frozen=True, kw_only=True)
class ErrorBox:
    """``E``: measured minus true values, each ``[-minus, plus]`` with ``minus, plus >= 0``.

    Attributes
    ----------
    h : tuple of Fraction
        ``(Dh_minus, Dh_plus)`` [m] for ``e_h``.
    v1 : tuple of Fraction
        ``(Dv1_minus, Dv1_plus)`` [m/s] for ``e_v1``.
    p : tuple of Fraction
        ``(A u_up, A u_low)`` [m/s] for ``e_p = v(t_k) - v(t)``, the change of the truck's speed
        since the sample the command was computed at (also the speed the power cap used).
    v : tuple of Fraction
        ``(e_v, e_v)`` [m/s] for the speed sensor error ``e_v``.
    """

    h: tuple[Fraction, Fraction]
    v1: tuple[Fraction, Fraction]
    p: tuple[Fraction, Fraction]
    v: tuple[Fraction, Fraction]

    def __post_init__(self) -> None:
        for name in ("h", "v1", "p", "v"):
            lo, hi = getattr(self, name)
            if lo < 0 or hi < 0:
                raise ValueError(f"ErrorBox.{name} = {getattr(self, name)}: both bounds must be >= 0")

    def intervals(self) -> tuple[tuple[sympy.Symbol, Fraction, Fraction], ...]:
        """``(symbol, lo, hi)`` per error variable of positive width, in :data:`ERROR_SYMBOLS` order."""
        out = []
        for sym, (minus, plus) in zip(ERROR_SYMBOLS, (self.h, self.v1, self.p, self.v)):
            if minus + plus > 0:
                out.append((sym, -minus, plus))
        return tuple(out)

    def to_json(self) -> dict:
        def iv(x):
            return [fraction_str(-x[0]), fraction_str(x[1])]

        return {"e_h": iv(self.h), "e_v1": iv(self.v1), "e_p": iv(self.p), "e_v": iv(self.v)}


@dataclass(frozen=True, kw_only=True)
class RobustCondition:
    """Everything (R) is built from, derived exactly from the configuration.

    Attributes
    ----------
    s0 : Fraction
        Lag window [s] (0 without lag).
    n_terms : int
        Terms ``k = 0..n`` of the exponential series in :attr:`eps`.
    eps : Fraction
        Weight of the worst-case acceleration, ``>= exp(-s0/tau_a)``; 0 without lag.
    age : Fraction
        ``A = dt_c + s0`` [s], the largest age of a command applied at the current time.
    box : ErrorBox
        The error box ``E``.
    """

    s0: Fraction
    n_terms: int
    eps: Fraction
    age: Fraction
    box: ErrorBox

    def to_json(self, config) -> dict:
        impl = config.implementation
        return {
            "parameters": {k: fraction_str(x) for k, x in impl.as_mapping().items()},
            "lag_window_s0": fraction_str(self.s0),
            "series_terms_n": self.n_terms,
            "lag_weight_eps": fraction_str(self.eps),
            "command_age_A": fraction_str(self.age),
            "error_box": self.box.to_json(),
        }


def lag_weight(s0: Fraction, tau: Fraction) -> tuple[Fraction, int]:
    """``(eps, n)``: ``eps = 1 / sum_{k=0}^{n} r^k / k!`` with ``r = min(s0/tau, 40)``, a rational
    ``>= exp(-r) >= exp(-s0/tau)``.

    The partial sum of the exponential series is ``<= exp(s0/tau)`` (all terms are positive), so
    its reciprocal bounds ``exp(-s0/tau)`` from above. ``n`` is the first index whose next term
    is below 1e-4 of the partial sum (deterministic: the checker re-derives it).
    """
    if tau <= 0 or s0 <= 0:
        return Fraction(0), 0
    # beyond 40, exp(-40) < 5e-18 is weight enough, and larger eps stays sound (eps >= exp(-40)
    # >= exp(-s0/tau)); the cap keeps the rationals short for absurd windows
    r = min(s0 / tau, _SERIES_CAP)
    total, term, k = Fraction(1), Fraction(1), 0
    while True:
        nxt = term * r / (k + 1)
        if nxt < _SERIES_RELATIVE * total or k >= 200:
            break
        k += 1
        term = nxt
        total += term
    return 1 / total, k


def default_lag_window(config, tau: Fraction) -> Fraction:
    """The lag window ``s0 = k tau`` (``k`` in :data:`WINDOW_FACTORS`) that minimises an exact
    estimate of what (R) loses to the lag: ``eps(k) (u_up + u_low)`` (the worst-case share) plus
    ``k tau L`` with ``L`` a bound on how fast the command can drift with the age of its data
    (``(A_max + beta) max(u_up, u_low) + beta max|a1| + A_max kappa max|v - v1|``, the law's
    sensitivities times the rates of ``v``, ``v1``, ``h``). Only a choice: (R) is sound for every
    ``s0 > 0``; exact rationals, so ``verify-certificate`` re-derives the same window.
    """
    ccc, lim, dom = config.ccc, config.limits, config.domain
    a_max = max(ccc.alpha, ccc.alpha_cc)
    a1_abs = max(dom.a1[1], -dom.a1[0])
    rel = max(dom.v[1] - dom.v1[0], dom.v1[1] - dom.v[0])
    if dom.closing_max is not None:
        rel = min(rel, dom.closing_max)
    drift = (a_max + ccc.beta) * max(lim.u_up, lim.u_low) + ccc.beta * a1_abs + a_max * ccc.kappa * rel
    swing = lim.u_up + lim.u_low
    best = None
    for k in WINDOW_FACTORS:
        eps, _ = lag_weight(k * tau, tau)
        loss = eps * swing + k * tau * drift
        if best is None or loss < best[0]:
            best = (loss, k)
    return best[1] * tau


def with_common_lag_window(config):
    """``config`` with its lag window stated: ``lag_window = default_lag_window(config, tau_a)``
    when ``tau_a > 0`` and no window is given, else ``config`` unchanged.

    The default window depends on the gains, the limits and ``D``, so the points of a gain
    region, a sweep's region or an envelope would otherwise prove (R) for different
    ``(s0, eps, E)``. Their convexity and monotonicity arguments need ONE condition
    (docs/implementation.md#regions-sweeps-envelopes-the-largest-lag), so these searches choose
    the window once, at the configuration's own values, and every point's certificate states it.
    """
    impl = config.implementation
    if impl.tau_a == 0 or impl.lag_window is not None:
        return config
    from .config import config_with

    return config_with(config, lag_window=default_lag_window(config, impl.tau_a))


def _require(config) -> None:
    lim = config.limits
    if lim.u_low is None or lim.u_up is None:
        missing = "max_decel" if lim.u_low is None else "max_accel"
        raise ConfigError(
            f"[limits] {missing} = inf: the robust condition of [implementation] needs finite "
            "max_decel and max_accel (they bound how fast the speed changes during a command's age, "
            "docs/implementation.md); give the limit or remove [implementation]")


def robust_condition(config) -> RobustCondition:
    """The error box, lag window and weight of ``config.implementation`` (docs/implementation.md).

    Raises
    ------
    ConfigError
        Without finite ``max_decel`` / ``max_accel`` (no bound on the speed's change).
    """
    _require(config)
    impl, dom, lim = config.implementation, config.domain, config.limits
    tau = impl.tau_a
    if tau > 0:
        s0 = impl.lag_window if impl.lag_window is not None else default_lag_window(config, tau)
        eps, n = lag_weight(s0, tau)
    else:
        s0, eps, n = Fraction(0), Fraction(0), 0
    age = impl.dt_c + s0
    sigma = impl.sigma_v2x
    (vlo, vhi), (v1lo, v1hi), (a1lo, a1hi) = dom.v, dom.v1, dom.a1
    cm = dom.closing_max
    # largest closing speed (v - v1)^+ and opening speed (v1 - v)^+ on D
    closing = max(Fraction(0), vhi - v1lo if cm is None else min(vhi - v1lo, cm))
    opening = max(Fraction(0), v1hi - vlo if cm is None else min(v1hi - vlo, cm))
    # h(t_k) - h(t) = int (v - v1) in [-A opening, A closing]; V2X position sigma' <= sigma old:
    # not extrapolated it is short by int v1 in [0, sigma v1_max]; extrapolated with the packet's
    # MEASURED speed v1(t0) + n, |n| <= e_v1 (verify/simulator.py: held_s + held_v (t - held_t)),
    # its error is n sigma' - int (v1(s) - v1(t0)), in
    # [-(e_v1 sigma + a1_max^+ sigma^2/2), e_v1 sigma + a1_min^- sigma^2/2]. E covers both.
    extrap_minus = impl.e_v1 * sigma + max(Fraction(0), a1hi) * sigma * sigma / 2
    extrap_plus = impl.e_v1 * sigma + max(Fraction(0), -a1lo) * sigma * sigma / 2
    dh_minus = impl.e_h + age * opening + max(sigma * v1hi, extrap_minus)
    dh_plus = impl.e_h + age * closing + extrap_plus
    # v1(t_k - sigma') - v1(t) in [-(A + sigma) a1_max, -(A + sigma) a1_min]
    dv1_minus = impl.e_v1 + (age + sigma) * a1hi
    dv1_plus = impl.e_v1 + (age + sigma) * (-a1lo)
    # v(t_k) - v(t) in [-A u_up, A u_low]: the applied acceleration lies in [-u_low, u_up]
    box = ErrorBox(h=(dh_minus, dh_plus), v1=(dv1_minus, dv1_plus),
                   p=(age * lim.u_up, age * lim.u_low), v=(impl.e_v, impl.e_v))
    return RobustCondition(s0=s0, n_terms=n, eps=eps, age=age, box=box)


@functools.lru_cache(maxsize=64)
def measured_law_pieces(params) -> tuple[LawPiece, ...]:
    """The CCC law as pieces on ALL of measured ``(h, v1)``, also ``h < 0`` and ``v1 < 0``.

    A measured headway or lead speed may be negative (a sensor error, an old V2X packet).
    :func:`controllers.ccc_law.ccc_command_exact` evaluates there by the same formulas as on the
    first headway interval (``V = 0`` floored, or ``kappa (h - h_st)`` for molnar; ``A = alpha``,
    ``B = beta``) and ``W(v1) = v1``: the first interval's lower end ``h >= 0`` and the bound
    ``v1 >= 0`` are dropped. When ``h_st = 0`` (plain/tapered) the first interval is ``[0, h_go]``
    with the linear policy, which is not the law below 0, so a piece ``h <= 0`` (``V = 0``) is added.
    """
    pieces = ccc_law_pieces(params)
    first_lo_is_stop = params.variant is not CCCVariant.MOLNAR and params.h_st > 0
    molnar = params.variant is CCCVariant.MOLNAR
    out: list[LawPiece] = []
    for lp in pieces:
        is_first = any(sympy.expand(g - H) == 0 for g in lp.region)
        region = [g for g in lp.region if sympy.expand(g - V1) != 0]
        if is_first and (first_lo_is_stop or molnar):
            region = [g for g in region if sympy.expand(g - H) != 0]
            label = lp.label.replace("h in [0,", "h in (-inf,")
        else:
            label = lp.label
        out.append(LawPiece(expr=lp.expr, region=tuple(region), meaning=lp.meaning, label=label))
    if not (first_lo_is_stop or molnar):
        # h_st = 0: below 0 the range policy is floored at 0, A = alpha, B = beta
        alpha, beta, v_max = rat(params.alpha), rat(params.beta), rat(params.v_max)
        a_term = alpha * (0 - V)
        out.insert(0, LawPiece(expr=sympy.expand(a_term + beta * (V1 - V)), region=(-H, v_max - V1),
                               meaning="measured headway below 0: range policy at 0, full B = beta, W = v1",
                               label="h in (-inf, 0], v1 <= v_max"))
        out.insert(1, LawPiece(expr=sympy.expand(a_term + beta * (v_max - V)), region=(-H, V1 - v_max),
                               meaning="measured headway below 0: range policy at 0, full B = beta, W = v_max",
                               label="h in (-inf, 0], v1 >= v_max"))
    return tuple(out)


def _worst_accelerations(rv, limits) -> list[tuple[str, Fraction]]:
    """The ends of ``[-u_low, u_up]`` that can minimise ``m`` (``-rho_v a``): by the sign of a
    constant ``rho_v``, else both."""
    ends = [("aw-up", limits.u_up), ("aw-low", -limits.u_low)]
    rv = sympy.expand(rv)
    if rv.is_number:
        if rv > 0:
            return ends[:1]
        if rv < 0:
            return ends[1:]
        return ends[:1]  # rho_v = 0: a does not enter m
    return ends


def build_robust_pieces(config, *, b_lo: Fraction = Fraction(0)):
    """The pieces of (R) for ``config`` (non-ideal implementation); see the module docstring.

    Same conventions as :func:`verify.pieces.build_pieces` (branches of rho, law pieces in
    measured coordinates, saturation regimes at the sample speed ``v_p = v + e_p``, ends of
    ``a1``), with the error variables of positive width after ``(b, v, v1)``.
    """
    from .pieces import (Piece, PieceSet, _a1_words, domain_box_constraints, lead_acceleration_ends, make_piece,  # noqa: F401
                         rho_bounds)

    rc = robust_condition(config)
    dom, ccc, limits = config.domain, config.ccc, config.limits
    gamma = rat(config.gamma)
    (vlo, vhi), (v1lo, v1hi) = dom.v, dom.v1
    a1lo, a1hi = dom.a1
    polynomial = all(br.is_polynomial for br in config.rho.branches())
    rho_min, rho_max = rho_bounds(config)
    notes = [f"robust condition of the implementation (docs/implementation.md): eps = {fraction_str(rc.eps)}, "
             f"s0 = {fraction_str(rc.s0)} s, A = {fraction_str(rc.age)} s"]
    if not polynomial:
        notes.append("rho has a non-polynomial branch (sqrt): its pieces are undecided unless falsified; "
                     "no prover of this tool accepts them")
    h_law = ccc.h_law_constant
    dh_minus = rc.box.h[0]
    # tail: beyond h_law + Dh_minus every measured headway is past h_law (docs/implementation.md)
    b_max = max(h_law + dh_minus - rho_min, Fraction(0))
    if b_max == 0:
        b_max = Fraction(1)
    h_star = max(h_law + dh_minus, rho_max)
    errs = rc.box.intervals()
    evars = tuple(s for s, _, _ in errs)
    ebox = [[lo, hi] for _, lo, hi in errs]
    present = set(evars)
    eh = E_H if E_H in present else 0
    ev1 = E_V1 if E_V1 in present else 0
    ep = E_P if E_P in present else 0
    evs = E_V if E_V in present else 0
    variables = (B, V, V1) + evars
    closing = domain_box_constraints(config)
    law = measured_law_pieces(ccc)
    eps = rat(rc.eps)
    u_low, u_up = rat(limits.u_low), rat(limits.u_up)
    pm = limits.power_per_mass
    vp = V + ep
    extra_region = [] if ep == 0 else [(vp, "sample speed v_p = v + e_p >= 0")]
    pieces: list = []
    branches = config.rho.branches()
    for ri, br in enumerate(branches):
        rho = br.expr
        rv, rv1 = sympy.diff(rho, V), sympy.diff(rho, V1)
        a1_ends = lead_acceleration_ends(rv1, a1lo, a1hi)
        rho_nonneg = rho_min + b_lo >= 0
        worst = _worst_accelerations(rv, limits) if eps > 0 else [("", None)]
        meas = {H: rho + B + eh, V: V + ep + evs, V1: V1 + ev1}
        for li, lp in enumerate(law):
            u = sympy.expand(lp.expr.subs(meas, simultaneous=True))
            law_g = [(sympy.expand(g.subs(meas, simultaneous=True)), f"law region {lp.label} (measured)")
                     for g in lp.region]
            for reg_name, c_mult, reg_g, mult, words in _robust_regimes(u, vp, u_low, u_up, pm):
                region = ([(g, f"rho branch: {br.meaning}") for g in br.region] + law_g + reg_g
                          + closing + extra_region)
                if not rho_nonneg:
                    region.append((sympy.expand(rho + B), "h = rho + b >= 0"))
                for aw_name, aw in worst:
                    for a1 in a1_ends:
                        a1v = rat(a1) if a1 is not None else 0
                        k_part = mult * ((V1 - V) - rv1 * a1v + gamma * B)
                        if aw is None:
                            p = sympy.expand(k_part - rv * c_mult)
                        else:
                            p = sympy.expand(k_part - rv * ((1 - eps) * c_mult + eps * rat(aw) * mult))
                        pw = (f"robust: {lp.meaning} (measured state); {words}; "
                              + (f"lag: weight {fraction_str(rc.eps)} on a = {fraction_str(aw)} m/s^2; "
                                 if aw is not None else "")
                              + (_a1_words(a1) if a1 is not None else "any lead acceleration (rho_v1 = 0)"))
                        if len(branches) > 1:
                            pw = f"rho branch '{br.meaning}'; " + pw
                        pid = (f"robust/r{ri}/l{li}/{reg_name}/" + (f"{aw_name}/" if aw_name else "")
                               + ("a1" if a1 is None else ("a1min" if a1 == a1lo else "a1max")))
                        pc = make_piece(pid, pw, variables, [[b_lo, b_max], [vlo, vhi], [v1lo, v1hi], *ebox],
                                        p, as_expr(mult), region, a1, br.is_polynomial and polynomial)
                        if pc is not None:
                            pieces.append(pc)
        # face v = 0: a stopped truck whose applied acceleration is <= 0 holds still (v' = 0),
        # whatever was measured: m(x, 0, a1) on the whole face (docs/implementation.md, step 3)
        if vlo == 0:
            rho0 = rho.subs(V, 0)
            rv1_0 = rv1.subs(V, 0)
            region = ([(sympy.expand(g.subs(V, 0)), f"rho branch: {br.meaning}") for g in br.region]
                      + [(sympy.expand(g.subs(V, 0)), w) for g, w in closing])
            if not rho_nonneg:
                region.append((sympy.expand(rho0 + B), "h = rho + b >= 0"))
            from .pieces import VARS_FACE

            for a1 in a1_ends:
                a1v = rat(a1) if a1 is not None else 0
                m0 = V1 - rv1_0 * a1v + gamma * B
                words = ("robust: truck stopped (v = 0) with applied acceleration <= 0, so it holds still "
                         "(v' = 0) whatever was measured; "
                         + (_a1_words(a1) if a1 is not None else "any lead acceleration"))
                pid = f"robust/r{ri}/stopped/" + ("a1" if a1 is None else ("a1min" if a1 == a1lo else "a1max"))
                pc = make_piece(pid, words, VARS_FACE, [[b_lo, b_max], [v1lo, v1hi]], sympy.expand(m0),
                                sympy.Integer(1), region, a1, br.is_polynomial and polynomial)
                if pc is not None:
                    pieces.append(pc)
    extra = tuple((str(s), lo, hi) for s, lo, hi in errs)
    return PieceSet(pieces=tuple(pieces), b_max=b_max, h_law=h_law, h_star=h_star, rho_min=rho_min,
                    rho_max=rho_max, b_lo=b_lo, notes=tuple(notes), error_box=extra)


def _robust_regimes(u, vp, u_low, u_up, pm):
    """Saturation at the sample speed ``v_p`` (eq:adeslimits): ``(name, c * multiplier, region,
    multiplier, words)``; the power-limited command ``P/(m_eff v_p)`` is multiplied by ``v_p``,
    which is ``>= v_P > 0`` on that regime."""
    regs = [("brake-limit", -u_low, [(-u_low - u, "u(measured) <= -u_low")], sympy.Integer(1),
             f"command at the braking limit -{u_low} m/s^2")]
    lower = [(u + u_low, "u(measured) >= -u_low")]
    if pm is None:
        regs.append(("linear", u, lower + [(u_up - u, "u(measured) <= u_up")], sympy.Integer(1),
                     "command unsaturated"))
        regs.append(("accel-limit", u_up, [(u - u_up, "u(measured) >= u_up")], sympy.Integer(1),
                     f"command at the acceleration limit {u_up} m/s^2"))
        return regs
    ppm = rat(pm)
    v_pw = ppm / u_up  # v_P = P/(m_eff u_up)
    below = [(v_pw - vp, "sample speed v_p <= v_P = P/(m_eff u_up)")]
    above = [(vp - v_pw, "sample speed v_p >= v_P = P/(m_eff u_up)")]
    regs.append(("linear", u, lower + [(u_up - u, "u(measured) <= u_up")] + below, sympy.Integer(1),
                 "command unsaturated (sample speed below the power-limit speed)"))
    regs.append(("accel-limit", u_up, [(u - u_up, "u(measured) >= u_up")] + below, sympy.Integer(1),
                 f"command at the acceleration limit {u_up} m/s^2"))
    regs.append(("linear-power", u, lower + [(ppm - sympy.expand(vp * u), "u(measured) <= P/(m_eff v_p)")] + above,
                 sympy.Integer(1), "command unsaturated (sample speed above the power-limit speed)"))
    regs.append(("power-limit", ppm, [(sympy.expand(vp * u) - ppm, "u(measured) >= P/(m_eff v_p)")] + above,
                 sympy.expand(vp), "command at the power limit P/(m_eff v_p)"))
    return regs


def collision_words(rho_min: Fraction, eta: Fraction) -> str:
    """Whether ``{b >= -eta} ∩ D`` excludes collision, in words: it does when ``rho >= eta`` on D
    (``rho_min`` [m] its least value), since then ``h = rho + b >= rho - eta >= 0``."""
    if rho_min >= eta:
        return (f"collision-free: rho >= {fraction_str(rho_min)} m >= eta = {fraction_str(eta)} m on D, so "
                "h = rho + b >= 0 on the set")
    return (f"collisions are NOT excluded: rho may be {fraction_str(rho_min)} m < eta = {fraction_str(eta)} m on D, "
            "so the set may contain states with h < 0")


def robust_claim_json(config, tolerance: Fraction | None) -> dict:
    """The claim's ``implementation`` block: what (R) assumes and shows (docs/implementation.md)."""
    from .pieces import rho_bounds

    rc = robust_condition(config)
    impl = config.implementation
    eta = Fraction(0) if tolerance is None else tolerance / config.gamma
    box = rc.box
    lag = impl.tau_a > 0
    words = (
        f"Implementation: controller period dt_c = {fraction_str(impl.dt_c)} s (zero-order hold), first-order "
        f"actuator lag tau_a = {fraction_str(impl.tau_a)} s, measurement errors |e_h| <= {fraction_str(impl.e_h)} m, "
        f"|e_v| <= {fraction_str(impl.e_v)} m/s, |e_v1| <= {fraction_str(impl.e_v1)} m/s, V2X data at most "
        f"sigma_v2x = {fraction_str(impl.sigma_v2x)} s old. Every applied command was computed at most "
        f"A = dt_c + s0 = {fraction_str(rc.age)} s ago (lag window s0 = {fraction_str(rc.s0)} s) from a measured "
        f"state within the error box E of the current state: e_h in [{fraction_str(-box.h[0])}, "
        f"{fraction_str(box.h[1])}] m, e_v1 in [{fraction_str(-box.v1[0])}, {fraction_str(box.v1[1])}] m/s, "
        f"sample speed v + e_p with e_p in [{fraction_str(-box.p[0])}, {fraction_str(box.p[1])}] m/s (the power cap "
        f"is evaluated there), speed sensor error e_v in [{fraction_str(-box.v[0])}, {fraction_str(box.v[1])}] m/s. "
        + (f"With lag the applied acceleration is at least a (1 - eps) share of such commands and an eps share of "
           f"any admissible acceleration, eps = {fraction_str(rc.eps)} >= exp(-s0/tau_a) (n = {rc.n_terms} series "
           "terms); this holds for trajectories whose actuator starts at the first applied command. "
           if lag else "")
        + f"Claim: the robust condition (R) holds on {{b >= {fraction_str(-eta)}}} ∩ D for every error in E, so "
        f"b' + gamma b >= {fraction_str(-eta * config.gamma)} there and {{b >= {fraction_str(-eta)}}} ∩ D is invariant "
        "relative to D along the implemented closed loop, under these assumptions: the errors stay within their "
        "bounds, the V2X data is never older than sigma_v2x, and the state stays in D (also during the last "
        "A + sigma_v2x seconds). (R) is sufficient, not necessary: a violation of (R) need not be a violation along "
        "a trajectory."
    )
    return {
        "words": words,
        "condition": ("(1 - eps) m(x, c, a1) + eps m(x, a_w, a1) >= " + fraction_str(-eta * config.gamma)
                      + " for every e in E, a_w in {-u_low, u_up}, with c = sat_{v + e_p}(u_CCC(h + e_h, "
                      "v + e_p + e_v, v1 + e_v1)); m(x, 0, a1) >= the same on the face v = 0"),
        **rc.to_json(config),
        "invariant_set": (f"{{b >= {fraction_str(-eta)}}} ∩ D" + (", for trajectories whose actuator starts at the "
                                                                "first applied command" if lag else "")
                          + "; " + collision_words(rho_bounds(config)[0], eta)),
        "assumptions": ["measurement errors within e_h, e_v, e_v1", "V2X data age <= sigma_v2x",
                        "the state stays in D, also over the last A + sigma_v2x seconds",
                        "first-order actuator a' = (c - a)/tau_a with a(0) = c(0)" if lag else
                        "the command is applied at once (no lag)"],
    }


def robust_margin_exact(config, *, b: Fraction, v: Fraction, v1: Fraction, e_h: Fraction = Fraction(0),
                        e_v1: Fraction = Fraction(0), e_p: Fraction = Fraction(0), e_v: Fraction = Fraction(0),
                        a1: Fraction = Fraction(0), a_w: Fraction | None = None) -> Fraction:
    """The left side of (R) at one point, exactly, from the pointwise law (not the pieces).

    ``(1 - eps) m(x, c, a1) + eps m(x, a_w, a1)`` with ``c = sat_{v + e_p}(u_CCC(h + e_h, v + e_p + e_v,
    v1 + e_v1))``, ``h = rho(v, v1) + b`` (a polynomial branch of rho), ``m`` of eq:app_CBF. ``a_w``
    defaults to ``u_up``. Used by the tests as the independent definition the pieces must match.
    """
    from controllers.ccc_law import ccc_command_exact
    from controllers.saturation import saturate_exact

    rc = robust_condition(config)
    rho, rv, rv1 = config.rho.exact(v, v1)
    h = rho + b
    u = ccc_command_exact(config.ccc, h + e_h, v + e_p + e_v, v1 + e_v1)
    c = saturate_exact(u, v + e_p, config.limits)
    aw = config.limits.u_up if a_w is None else a_w

    def m(a: Fraction) -> Fraction:
        return (v1 - v) - rv * a - rv1 * a1 + config.gamma * b

    return (1 - rc.eps) * m(c) + rc.eps * m(aw)



def robust_violation_note(config, outcomes, *, below: Fraction = Fraction(0)) -> str | None:
    """A note when (R) fails exactly at a prover's candidate point (informational).

    The point's left side of (R) is re-evaluated from the pointwise law
    (:func:`robust_margin_exact`); below ``below`` (``-tolerance``) it is an exact violation of
    (R), i.e. "not certified under this implementation". (R) is sufficient, not necessary: this
    is no trajectory of the implemented loop, so the verdict stays ``inconclusive``.
    """
    for out in outcomes:
        pc, pr = out.piece, out.proof
        if pc.variables[:3] != ("b", "v", "v1") or not pr.candidates:
            continue
        for pt in pr.candidates[:4]:
            from .polynomial import poly_eval

            vals = dict(zip(pc.variables, pt))
            # a point of the set: in the piece's box and region (D, E, h >= 0, v + e_p >= 0)
            if not (all(lo <= x <= hi for x, (lo, hi) in zip(pt, pc.box))
                    and all(poly_eval(g, pt) >= 0 for g in pc.constraints)):
                continue
            a_w = -config.limits.u_low if "/aw-low/" in pc.id else None
            try:
                r = robust_margin_exact(config, b=vals["b"], v=vals["v"], v1=vals["v1"],
                                        e_h=vals.get("e_h", Fraction(0)), e_v1=vals.get("e_v1", Fraction(0)),
                                        e_p=vals.get("e_p", Fraction(0)), e_v=vals.get("e_v", Fraction(0)),
                                        a1=pc.a1 if pc.a1 is not None else Fraction(0), a_w=a_w)
            except (ConfigError, ValueError):
                continue
            if r < below:
                where = ", ".join(f"{k} = {fraction_str(x)}" for k, x in vals.items())
                return (f"the robust condition (R) fails exactly at {where}"
                        + (f", a1 = {fraction_str(pc.a1)}" if pc.a1 is not None else "")
                        + f" (left side {fraction_str(r)} < {fraction_str(below)}, piece {pc.id}): not certified "
                        "under this implementation; (R) is sufficient, not necessary, so this need not be a "
                        "violation along a trajectory of the implemented loop (docs/implementation.md)")
    return None
