"""What a certificate claims, derived from the configuration and the evidence alone.

Every claim-bearing field of a certificate (the claim in words, the domain block, the
invariant set, the words of the preliminary checks, the integration claim for the min safety
filter, the verdict itself) is a pure function of the embedded configuration and of the
evidence (proofs, witnesses, counterexample). The certificate writer and
``verify-certificate`` call the same functions, so a reviewer's re-check re-derives each of
these fields and any edit of one of them is a difference (docs/certificate.md).

Nothing here runs a solver or samples; it is part of the trusted base (docs/trusted-base.md).
"""

from __future__ import annotations

from fractions import Fraction

from controllers.exact import fraction_str

__all__ = ["combine_no_brake_limit", "domain_bounds", "claim_json", "domain_json", "invariant_set", "check_words",
           "integration_json", "derive_verdict", "COVERAGE_TEXT", "CHECK_NAMES"]

COVERAGE_TEXT = ("pieces = rho branches x CCC law pieces x saturation regimes x a1 ends, plus the face "
                 "v = 0 where the stopped truck holds still; each family covers its space, so the pieces "
                 "cover C ∩ D ∩ {b <= b_max}; verify-certificate rebuilds them from the configuration.")

CHECK_NAMES = ("cbf_valid_under_limits", "collision_free_set")


def _f(x: Fraction) -> str:
    return fraction_str(x)


def domain_bounds(config) -> list[dict]:
    """Each bound of ``D``: an assumption about the traffic, or kept by the controller itself.

    Returns
    -------
    list of dict
        ``{"bound", "kind": "traffic assumption" | "kept by the controller" | "assumed",
        "reason"}``. "kept by the controller" is stated only with the exact reason that makes it
        true for every nominal input of the min filter (which only lowers the CCC's input).
    """
    dom, ccc = config.domain, config.ccc
    (vlo, vhi), (wlo, whi), (alo, ahi) = dom.v, dom.v1, dom.a1
    out = [
        {"bound": f"v1 in [{_f(wlo)}, {_f(whi)}] m/s", "kind": "traffic assumption",
         "reason": "the preceding vehicle's speed is not controlled by the truck"},
        {"bound": f"a1 in [{_f(alo)}, {_f(ahi)}] m/s^2", "kind": "traffic assumption",
         "reason": "the preceding vehicle's acceleration is a disturbance"},
    ]
    if vlo == 0:
        out.append({"bound": "v >= 0 m/s", "kind": "kept by the controller",
                    "reason": "a stopped truck does not reverse (u_eff = max(sat(u), 0) at v = 0)"})
    else:
        out.append({"bound": f"v >= {_f(vlo)} m/s", "kind": "assumed",
                    "reason": "the controller may brake the truck below this speed; the claim holds only "
                              "while it does not"})
    gains_ok = ccc.alpha >= 0 and ccc.beta >= 0 and ccc.alpha_cc >= 0
    if vhi >= ccc.v_max and gains_ok:
        out.append({"bound": f"v <= {_f(vhi)} m/s", "kind": "kept by the controller",
                    "reason": (f"V(h) <= v_max = {_f(ccc.v_max)} and W(v1) <= v_max with nonnegative gains, so "
                               f"u_CCC <= 0 for v >= v_max; sat and the min filter keep u <= 0 there, so v "
                               f"never rises above max(v(0), v_max) <= {_f(vhi)}")})
    else:
        out.append({"bound": f"v <= {_f(vhi)} m/s", "kind": "assumed",
                    "reason": (f"the CCC may accelerate the truck up to v_max = {_f(ccc.v_max)} m/s, beyond "
                               "this bound; the claim holds only while it does not")})
    if dom.closing_max is not None:
        out.append({"bound": f"|v - v1| <= {_f(dom.closing_max)} m/s", "kind": "assumed",
                    "reason": "the relative speed depends on both vehicles; the controller does not keep it"})
    return out


def claim_json(config, tolerance: Fraction | None = None) -> dict:
    """The claim, in words and formulas (a function of the configuration and, for a
    ``certified-with-tolerance`` certificate, of its tolerance ``eps``)."""
    dom = config.domain
    cm = "" if dom.closing_max is None else f", |v - v1| <= {_f(dom.closing_max)} m/s"
    bounds = domain_bounds(config)
    kept = [b["bound"] for b in bounds if b["kind"] == "kept by the controller"]
    assumed = [b["bound"] for b in bounds if b["kind"] != "kept by the controller"]
    words = (
        f"For every state with h >= rho(v, v1) (the safe set C) and (v, v1) in the domain D "
        f"(v in [{_f(dom.v[0])}, {_f(dom.v[1])}] m/s, v1 in [{_f(dom.v1[0])}, {_f(dom.v1[1])}] m/s{cm}), "
        f"and every lead acceleration a1 in [{_f(dom.a1[0])}, {_f(dom.a1[1])}] m/s^2, the saturated "
        f"{config.ccc.variant.value} CCC satisfies the CBF condition with alpha_c(b) = {_f(config.gamma)} b. "
        "By Nagumo's theorem (Ames et al. 2017) this gives relative invariance: along every trajectory "
        "that stays in D, h >= rho(v, v1) keeps holding. Of D's bounds, "
        if tolerance is None else
        f"For every state with h >= rho(v, v1) - eps/gamma, eps/gamma = {_f(tolerance / config.gamma)} m (the safe "
        f"set C inflated by eps/gamma), h >= 0, and (v, v1) in the domain D (v in [{_f(dom.v[0])}, {_f(dom.v[1])}] "
        f"m/s, v1 in [{_f(dom.v1[0])}, {_f(dom.v1[1])}] m/s{cm}), and every lead acceleration a1 in "
        f"[{_f(dom.a1[0])}, {_f(dom.a1[1])}] m/s^2, the saturated {config.ccc.variant.value} CCC satisfies the "
        f"relaxed CBF condition m >= -eps, eps = {_f(tolerance)} m/s, with alpha_c(b) = {_f(config.gamma)} b. "
        "This gives relative invariance of the inflated set only: along every trajectory that stays in D "
        "(and does not collide), h >= rho(v, v1) - eps/gamma keeps holding; h >= rho itself is NOT claimed. "
        "Of D's bounds, "
        + ("; ".join(kept) + " are kept by the controller itself" if kept else "none is kept by the controller")
        + "; " + "; ".join(assumed) + " are assumptions (the claim says nothing once they fail)."
    )
    if not config.implementation.is_ideal:
        return _robust_claim(config, tolerance, words, bounds)
    return {
        "words": words,
        "condition": ("m(h, v, v1, a1) = (v1 - v) - rho_v(v, v1) * u_eff - rho_v1(v, v1) * a1 "
                      "+ gamma * (h - rho(v, v1)) >= " + ("0" if tolerance is None else f"-{_f(tolerance)}")),
        "rho": str(config.rho.expression()),
        "u_eff": "sat(u_CCC(h, v, v1)) with -u_low <= sat <= min(u_up, P/(m_eff v)); at v = 0: max(sat(u_CCC), 0)",
        "gamma": _f(config.gamma),
        "set": "C ∩ D = {(h, v, v1): h >= rho(v, v1), h >= 0, (v, v1) in D}",
        "invariance": "relative to D: as long as the state stays in D, h >= rho(v, v1) holds",
        "domain_bounds": bounds,
    }


def _robust_claim(config, tolerance: Fraction | None, ideal_words: str, bounds: list) -> dict:
    """The claim under a non-ideal ``[implementation]``: the robust condition (R) of
    docs/implementation.md (the ideal words describe the domain and its bounds)."""
    from .robust import robust_claim_json

    rob = robust_claim_json(config, tolerance)
    return {
        "words": rob["words"] + " (R) with e = 0 implies the ideal claim: " + ideal_words,
        "condition": rob["condition"],
        "rho": str(config.rho.expression()),
        "u_eff": ("c = sat(u_CCC(measured state)) computed at the sample speed v + e_p; applied through the "
                  "zero-order hold and the actuator lag"),
        "gamma": _f(config.gamma),
        "set": rob["invariant_set"],
        "invariance": "relative to D, along the implemented closed loop, under the implementation's assumptions",
        "domain_bounds": bounds,
        "implementation": {k: x for k, x in rob.items() if k not in ("words", "condition")},
    }


def domain_json(config, pset) -> dict:
    """The domain block (ranges, ``H*``, ``b_max``, the tail argument)."""
    dom = config.domain
    tail = (
            f"For h >= h_law = {_f(pset.h_law)} m the CCC law does not depend on h and gamma*b grows "
            f"with h, so the margin at any state with b > b_max = {_f(pset.b_max)} m is at least "
            "the margin at (max(h_law, rho), v, v1), which the pieces cover (b in "
            f"[{_f(pset.b_lo)}, b_max]).")
    if not config.implementation.is_ideal:
        tail = (f"Beyond h = h_law + Dh_minus (h_law = {_f(pset.h_law)} m, Dh_minus the largest underestimate of "
                "h in the error box E) every measured headway is past h_law, where the law does not depend on h, "
                f"and gamma*b grows with h: a state with b > b_max = {_f(pset.b_max)} m has a robust margin at least "
                f"that of the state with b = b_max and the same (v, v1, e), which the pieces cover (b in "
                f"[{_f(pset.b_lo)}, b_max]).")
    return {
        "v": [_f(x) for x in dom.v],
        "v1": [_f(x) for x in dom.v1],
        "a1": [_f(x) for x in dom.a1],
        "closing_max": None if dom.closing_max is None else _f(dom.closing_max),
        "h": ">= 0 (all of it, by the tail argument)",
        "H_star": _f(pset.h_star),
        "h_law": _f(pset.h_law),
        "b_max": _f(pset.b_max),
        "b_lo": _f(pset.b_lo),
        "rho_bounds": [_f(pset.rho_min), _f(pset.rho_max)],
        "tail_argument": tail,
    }


def invariant_set(config, verdict: str, tolerance: Fraction | None, rho_min: Fraction) -> str:
    """The set the certificate shows invariant (relative to D), in words."""
    if not config.implementation.is_ideal and verdict in ("certified", "certified-with-tolerance"):
        eta = Fraction(0) if tolerance is None or verdict == "certified" else tolerance / config.gamma
        lag = config.implementation.tau_a > 0
        from .robust import collision_words

        return (f"{{b >= {_f(-eta)}}} ∩ D with b = h - rho(v, v1), relative to D, along the IMPLEMENTED closed loop "
                "(sampling, lag, measurement errors and V2X age of the claim's implementation block)"
                + ("; for trajectories whose actuator starts at the first applied command" if lag else "")
                + "; " + collision_words(rho_min, eta))
    if verdict == "certified":
        return "C ∩ D, relative to D (h >= rho(v, v1) holds while the state stays in D)"
    if verdict == "certified-with-tolerance" and tolerance is not None:
        inflate = tolerance / config.gamma
        coll = ("it excludes collision, since rho >= eps/gamma on D" if rho_min >= inflate else
                f"collisions are NOT excluded: rho may be below eps/gamma = {_f(inflate)} m on D, so the inflated "
                "set may contain states with h < 0")
        return (f"{{b >= -{_f(inflate)}}} ∩ D with b = h - rho(v, v1): the safe set C inflated by eps/gamma = "
                f"{_f(inflate)} m, relative to D; {coll}. C itself is NOT shown invariant.")
    return "none (the verdict is not certified)"


def combine_no_brake_limit(assumption1: str, stopped_holds: bool | None) -> bool | None:
    """Validity without a braking limit: Assumption 1 proven and the stopped-truck pieces hold.

    ``False`` only from a stopped-truck witness (every input fails there); a refuted Assumption 1
    alone is not a failure of validity (where rho_v < 0 a larger input may satisfy the condition).
    """
    if stopped_holds is False:
        return False
    if assumption1 == "proven" and stopped_holds is True:
        return True
    return None


def check_words(name: str, holds: bool | None, config) -> str:
    """The words of a preliminary check, from its three-valued outcome."""
    if name == "cbf_valid_under_limits":
        if config.limits.u_low is None:
            return {True: ("no braking limit (u_low = inf): valid where rho_v > 0 (Assumption 1 proven), and a "
                           "stopped truck holding still (v = 0) satisfies the condition"),
                    None: ("undecided: no braking limit (u_low = inf), but Assumption 1 is not proven or the stopped "
                           "truck (v = 0) was not decided"),
                    False: ("not valid: at v = 0 a stopped truck holding still (it cannot brake) violates the "
                            "condition, so no input can satisfy it there")}[holds]
        u_low = _f(config.limits.u_low)
        return {
            True: (f"full braking u = -u_low = -{u_low} m/s^2 satisfies the CBF condition everywhere on C ∩ D: "
                   "rho is a valid CBF under the input limits"),
            False: ("full braking does NOT satisfy the CBF condition everywhere, at a point where rho_v > 0 (so "
                    "every admissible input does worse there): no controller within the limits can keep C ∩ D "
                    "invariant (rho is not a valid CBF under the limits)"),
            None: ("undecided: neither an exact proof that full braking satisfies the condition nor an exact "
                   "witness that it does not was found"),
        }[holds]
    return {
        True: "rho >= 0 on D, so every state of C ∩ D has h >= 0 (C ∩ D excludes collision)",
        False: "rho < 0 somewhere on D: C ∩ D contains states with h < 0 (collision); the set does not exclude it",
        None: "undecided: neither an exact proof that rho >= 0 on D nor an exact witness of rho < 0 was found",
    }[holds]


def derive_verdict(*, counterexample_ok: bool, all_proven: bool, any_tolerance: bool) -> str:
    """The verdict the evidence supports (falsified > certified(-with-tolerance) > inconclusive)."""
    if counterexample_ok:
        return "falsified"
    if all_proven:
        return "certified-with-tolerance" if any_tolerance else "certified"
    return "inconclusive"


def integration_json(*, assumption1_proven: bool, verdict: str, tolerance: Fraction | None, config) -> dict:
    """The min-safety-filter claim (eq:safetyfilter): established only on an exact ``certified``."""
    exact = verdict == "certified"
    tol = verdict == "certified-with-tolerance" and tolerance is not None
    if tol:
        eps = _f(tolerance)
        inflate = _f(tolerance / config.gamma)
        conclusion = (f"Hence m(u_filter) >= m(sat(u_CCC)) >= -{eps} (premise 2, with tolerance) for every u_nom: "
                      f"the filter keeps the inflated set {{b >= -{inflate}}} ∩ D relative invariant, like the CCC; "
                      "it does NOT establish invariance of C itself.")
    else:
        conclusion = ("Hence m(u_filter) >= m(sat(u_CCC)) >= 0 (premise 2) for every u_nom; the same argument holds "
                      "for ACC with (h_r, v1_r) in place of (h_c, v1_c), since the law and the certificate are the "
                      "same.")
    return {
        "claim": ("For every nominal input u_nom (e.g. the PCC), the min safety filter "
                  "u = sat(min(u_nom, u_CCC, u_ACC)) (eq:safetyfilter) satisfies the CBF condition "
                  "w.r.t. the vehicle the CCC measures; likewise w.r.t. the vehicle ACC measures "
                  "(the same law fed by radar)."),
        "premises": [
            {"name": "assumption1", "holds": assumption1_proven,
             "statement": "rho_v > 0 on D (Assumption 1, ass:rho), proven exactly"},
            {"name": "ccc_condition", "holds": exact or tol,
             "statement": ("sat(u_CCC) satisfies the CBF condition on C ∩ D (this certificate's pieces)" if not tol
                           else f"sat(u_CCC) satisfies m >= -{_f(tolerance)} on the inflated set (with tolerance)")},
        ],
        "derivation": [
            "sat is monotone, so sat(min(u_nom, u_CCC, ...)) = min(sat(u_nom), sat(u_CCC), ...) <= sat(u_CCC); "
            "at v = 0 also max(., 0) is monotone.",
            "m is affine in u_eff with slope -rho_v < 0 (premise 1), so a smaller input gives a larger margin.",
            conclusion,
        ],
        "established": bool(assumption1_proven and exact),
        "established_with_tolerance": bool(assumption1_proven and tol),
    }
