"""The document model of a certification report (a ``cbfcert certify`` certificate).

:func:`certification_model` turns a validated certificate document into a
:class:`~reports.model.Report`: title block, verdict box, the claim in words and in
mathematics, assumptions, parameter tables (paper symbols and units), preliminary checks,
the counterexample explained physically with a suggestion drawn from its numbers, pieces,
the integration claim, reproducibility and an appendix summarising the certificate.
Figures are optional (:mod:`reports.figures` draws them; the model only references them).
"""

from __future__ import annotations

from collections.abc import Mapping
from fractions import Fraction
from typing import Any

from controllers import CCCVariant

from . import model as M
from ._params import Setup, setup_from_parameters
from ._symbols import (num, param_info, plain_expr, typst_expr, typst_number,
                       unit_text)
from .model import Span, bold, code, math

__all__ = ["certification_model", "explain_counterexample", "VERDICT_LABELS",
           "CERT_FIGURES", "humanize", "plain_value"]

VERDICT_LABELS = {"certified": "CERTIFIED", "certified-with-tolerance": "CERTIFIED WITH TOLERANCE",
                  "falsified": "FALSIFIED", "inconclusive": "INCONCLUSIVE"}

#: Figure stems of a certification report and their captions.
CERT_FIGURES = {
    "controller": ("The CCC of this configuration (the paper's fig:controllerFigures): (a) range "
                   "policy V(h) (eq:rangepolicy), (b) speed policy W(v1) (eq:speedpolicy), (c) gain "
                   "A(h) (eq:A(s,h1)) with its jump at h_CC, (d) gain B(h) (eq:B(s,h1))."),
    "cbf_margin": ("CBF margin m = (v1 - v) - rho_v u_eff - rho_v1 a1 + gamma b over (v, v1), the "
                   "minimum over the two ends of the a1 range; left on the boundary b = 0 of the "
                   "safe set, right at the worst b >= 0 (the law's breakpoints and saturation kinks). "
                   "Hatched: m < 0 (the CBF condition fails). Float64 illustration; the proof is "
                   "the exact pieces."),
    "cbf_validity": ("Is rho a valid CBF under the input limits? Margin with full braking "
                     "u = -u_low at b = 0 (the worst b for a fixed input), minimum over a1. Hatched: "
                     "even full braking cannot keep h >= rho there."),
}

_SECTION_TITLES = {"vehicle": "Truck (tab:truckparameters)", "limits": "Input limits (eq:adeslimits)",
                   "ccc": "Connected cruise controller (eq:safecontroller)",
                   "rho": "Critical distance rho (eq:safetytask)", "domain": "Domain D",
                   "cbf": "CBF condition", "pcc": "Predictive cruise controller (eq:PCCoptimization)"}


def _F(x: Any) -> Fraction:
    return Fraction(str(x))


def _f(x: Any) -> float:
    return float(_F(x))


def _sym(key: str) -> Span:
    plain, typ, _, _ = param_info(key)
    return math(plain, typ)


def _value_cell(key: str, val: Any) -> list[Span | str]:
    if isinstance(val, list):
        inner = ", ".join(num(x) for x in val)
        return [f"[{inner}]"]
    if isinstance(val, Mapping):
        return [", ".join(f"{k} = {num(x)}" for k, x in val.items())]
    if isinstance(val, bool):
        return [str(val).lower()]
    if val is None:
        return ["∞ (no limit)" if key in ("max_decel", "max_accel", "max_power") else "none"]
    if key in ("variant", "model", "formula"):
        return [code(str(val))]
    return [num(val)]


# ---------------------------------------------------------------------------------------
# counterexample in words
# ---------------------------------------------------------------------------------------


def _motion(a1: float) -> str:
    if a1 < 0:
        return f"braking at a1 = {a1:.4g} m/s²"
    if a1 > 0:
        return f"accelerating at a1 = {a1:.4g} m/s²"
    return "at constant speed (a1 = 0)"


def explain_counterexample(doc: Mapping[str, Any]) -> list[str]:
    """The counterexample in physical words, then suggestions drawn from its numbers.

    Returns an empty list when the document has no counterexample.
    """
    cx = doc.get("counterexample")
    if not cx:
        return []
    h, v, v1, a1 = (_f(cx[k]) for k in ("h", "v", "v1", "a1"))
    b = _f(cx["b"]) if cx.get("b") is not None else None
    rho = _f(cx["rho"]) if cx.get("rho") is not None else None
    margin = _f(cx["margin"])
    lines: list[str] = []
    where = ("on the boundary of the safe set (h = rho)" if b == 0 else
             f"{b:.4g} m inside the safe set" if b is not None else "in the safe set")
    lead = (f"the lead vehicle stands still (v1 = {v1:.4g} m/s, a1 = {a1:.4g} m/s²)"
            if v1 == 0 and a1 <= 0 else
            f"the lead vehicle, at v1 = {v1:.4g} m/s, is {_motion(a1)}")
    lines.append(
        f"At headway h = {h:.4g} m the truck drives at v = {v:.4g} m/s while {lead}. "
        f"The state lies {where}"
        + (f"; the critical distance there is rho = {rho:.4g} m." if rho is not None else "."))
    if cx.get("u_ccc") is not None and cx.get("u_eff") is not None:
        s = (f"The CCC commands u = {_f(cx['u_ccc']):.4g} m/s², applied after saturation as "
             f"u_eff = {_f(cx['u_eff']):.4g} m/s²")
        if cx.get("u_allowed") is not None:
            s += f", but the CBF condition at this state allows at most u = {_f(cx['u_allowed']):.4g} m/s²."
        else:
            s += "."
        lines.append(s)
    if b == 0:
        lines.append(
            f"The exact CBF margin is {cx['margin']} (≈ {margin:.4g} m/s) < 0: here the margin is "
            f"the rate of change of b = h - rho, so the state leaves the safe set at once "
            f"(b falls at {-margin:.4g} m/s).")
    else:
        lines.append(
            f"The exact CBF margin is {cx['margin']} (≈ {margin:.4g} m/s) < 0: b = h - rho shrinks "
            "faster than the class-K rate gamma b allows, so the condition fails there.")
    lines.extend(_suggestions(doc, h, v, v1, a1))
    return lines


def _suggestions(doc: Mapping[str, Any], h: float, v: float, v1: float, a1: float) -> list[str]:
    p = doc.get("parameters") or {}
    ccc = p.get("ccc") or {}
    lim = p.get("limits") or {}
    cx = doc["counterexample"]
    out: list[str] = []
    try:
        h_st, kappa, vmax = _f(ccc["h_st"]), _f(ccc["kappa"]), _f(ccc["v_max"])
    except (KeyError, ValueError, ZeroDivisionError):
        return out
    h_go = h_st + vmax / kappa
    variant = ccc.get("variant", "tapered")
    rb = (doc.get("domain") or {}).get("rho_bounds")
    rho_max = _f(rb[1]) if rb else None
    if variant == "tapered":
        delta = _f(ccc.get("delta") or "0")
        h_cc = h_go + delta
        if h > h_cc or (h == h_cc and _f(ccc.get("alpha_cc") or 0) != _f(ccc.get("alpha") or 0)):
            s = (f"Suggestion: beyond h_CC = h_go + delta = {h_cc:.4g} m the tapered CCC is a cruise "
                 f"controller (A = alpha_cc, B = 0) that ignores the lead vehicle, so a slow or stopped "
                 f"lead is approached at up to v_max = {vmax:.4g} m/s, and the critical distance "
                 f"rho = {h:.4g} m lies in that cruise band.")
            if rho_max is not None and rho_max > h_go:
                s += (f" Increase delta to at least {rho_max - h_go:.4g} m (then h_CC >= the largest "
                      f"critical distance on D, {rho_max:.4g} m), or raise kappa / lower v_max so that "
                      f"h_go = h_st + v_max/kappa moves out, or use a critical distance that stays below "
                      f"h_CC = {h_cc:.4g} m on the certified speeds (e.g. a smaller speed range).")
            else:
                s += " Increase delta (or kappa), or lower v_max."
            out.append(s)
        elif h > h_go:
            frac = (h_cc - h) / delta if delta > 0 else 0.0
            out.append(
                f"Suggestion: at h = {h:.4g} m, in the taper h_go = {h_go:.4g} m < h < h_CC = {h_cc:.4g} m, "
                f"the relative-speed gain has faded to B = {frac:.3g} beta; increase beta or delta so the "
                "truck still reacts to the lead's speed there.")
    if h <= h_go and v > v1:
        out.append(
            f"Suggestion: the truck closes in at v - v1 = {v - v1:.4g} m/s inside the range-policy band "
            f"(h <= h_go = {h_go:.4g} m); a larger alpha or beta brakes earlier, a larger h_st or a "
            "smaller kappa asks for more distance.")
    u_low = lim.get("max_decel")
    if cx.get("u_allowed") is not None and u_low is not None and _f(cx["u_allowed"]) < -_f(u_low):
        out.append(
            f"Note: the condition asks for u <= {_f(cx['u_allowed']):.4g} m/s², more braking than "
            f"u_low = {_f(u_low):.4g} m/s² allows: rho itself is not a valid CBF under the limits "
            "there; enlarge rho (longer reaction time, gentler assumed truck braking) or narrow the "
            "lead's acceleration range a1.")
    elif cx.get("u_allowed") is not None and cx.get("u_eff") is not None and \
            _f(cx["u_eff"]) > _f(cx["u_allowed"]):
        out.append(
            f"Note: braking at {_f(cx['u_allowed']):.4g} m/s² or harder would satisfy the condition "
            f"here (within the limits); the CCC's own command {_f(cx['u_eff']):.4g} m/s² is not "
            "enough, so this is a tuning problem of the controller, not of rho.")
    return out


# ---------------------------------------------------------------------------------------
# the model
# ---------------------------------------------------------------------------------------


def _domain_typst(dom: Mapping[str, Any]) -> str:
    parts = [f"v in [{typst_number(dom['v'][0])}, {typst_number(dom['v'][1])}]",
             f"v_1 in [{typst_number(dom['v1'][0])}, {typst_number(dom['v1'][1])}]"]
    if dom.get("closing_max") is not None:
        parts.append(f"|v - v_1| <= {typst_number(dom['closing_max'])}")
    return "D = {(v, v_1) : " + ", ".join(parts) + "}"


def _domain_text(dom: Mapping[str, Any]) -> str:
    parts = [f"v in [{dom['v'][0]}, {dom['v'][1]}] m/s", f"v1 in [{dom['v1'][0]}, {dom['v1'][1]}] m/s"]
    if dom.get("closing_max") is not None:
        parts.append(f"|v - v1| <= {dom['closing_max']} m/s")
    return "D = {(v, v1): " + ", ".join(parts) + "}"


def _claim_section(doc: Mapping[str, Any], setup: Setup) -> M.Section:
    cl, dom = doc["claim"], doc["domain"]
    g = cl["gamma"]
    a1 = dom["a1"]
    s = M.SectionBuilder("Claim")
    s.add(M.para(cl["words"]))
    s.add(M.para("In mathematics (eq:app_CBF, docs/verification.md#the-margin), with b = h - rho(v, v1):"))
    s.add(M.MathBlock(
        text=(f"{cl['condition']}\nfor all (h, v, v1) in C ∩ D and a1 in [{a1[0]}, {a1[1]}] m/s^2, "
              f"gamma = {g} 1/s"),
        typst=("m(h, v, v_1, a_1) = (v_1 - v) - rho_v (v, v_1) u_\"eff\" - rho_(v_1) (v, v_1) a_1 "
               "+ gamma (h - rho(v, v_1)) >= 0 \\ forall (h, v, v_1) in C inter D, "
               f"a_1 in [{typst_number(a1[0])}, {typst_number(a1[1])}], quad gamma = {typst_number(g)}")))
    s.add(M.MathBlock(
        text=cl.get("set", "C ∩ D = {(h, v, v1): h >= rho(v, v1), h >= 0, (v, v1) in D}") + "\n"
        + _domain_text(dom),
        typst=("C inter D = {(h, v, v_1) : h >= rho(v, v_1), h >= 0, (v, v_1) in D}, \\ "
               + _domain_typst(dom))))
    s.add(M.MathBlock(
        text="u_eff = " + cl.get("u_eff", "sat(u_CCC(h, v, v1))"),
        typst=("u_\"eff\" = \"sat\"(u_\"CCC\"(h, v, v_1)), quad -u_\"low\" <= \"sat\"(u) <= "
               "min(u_\"up\", P/(m_\"eff\" v)), quad u_\"eff\" = max(\"sat\"(u_\"CCC\"), 0) \"at\" v = 0")))
    # rho, branch by branch (rebuilt by rho_models from the parameters)
    brs = setup.rho.branches()
    s.add(M.para("The critical distance ", code(f"{setup.rho.name}"),
                 f" has {len(brs)} branch{'es' if len(brs) != 1 else ''} (each on the closure of its "
                 "region):"))
    rows = []
    shown = brs[:16]
    for i, br in enumerate(shown, 1):
        try:
            expr_t = typst_expr(br.expr)
            reg_t = ", ".join(typst_expr(r) + " >= 0" for r in br.region) or '"everywhere"'
            e_span: Span | str = math(plain_expr(br.expr), "rho = " + expr_t)
            r_span: Span | str = math(", ".join(plain_expr(r) + " >= 0" for r in br.region) or
                                      "everywhere", reg_t)
        except ValueError:
            e_span = code(plain_expr(br.expr))
            r_span = code(", ".join(plain_expr(r) + " >= 0" for r in br.region) or "everywhere")
        rows.append([str(i), br.meaning or "-", [e_span], [r_span]])
    s.add(M.table(["#", "meaning", "rho(v, v1) [m]", "region"], rows, align="rlll",
                  widths=(0.04, 0.40, 0.30, 0.26), small=True))
    if len(brs) > len(shown):
        s.add(M.para(f"({len(brs) - len(shown)} further branches not shown.)"))
    s.add(M.para("As one expression: ", code(cl["rho"])))
    extra = [(k, v) for k, v in cl.items() if k not in _CLAIM_KEYS]
    if extra:
        s.add(M.Heading(text="Further statements of the claim", level=2))
        s.add(M.bullets([[bold(humanize(k) + ": ")] + plain_value(v) for k, v in extra]))
    return s.build()


#: Claim fields the section above typesets; any other field is listed in words.
_CLAIM_KEYS = {"words", "condition", "rho", "gamma", "u_eff", "set"}


def humanize(key: str) -> str:
    """A field name as words: ``traffic_assumptions`` -> ``Traffic assumptions``."""
    text = str(key).replace("_", " ").replace(".", " ").strip()
    return text[:1].upper() + text[1:] if text else "-"


def plain_value(x: Any) -> list[M.Inline]:
    """Any JSON value as readable text (no JSON syntax): lists joined, objects as 'k: v'."""
    if x is None:
        return ["none"]
    if isinstance(x, bool):
        return ["yes" if x else "no"]
    if isinstance(x, (int, float)):
        return [f"{x:.6g}" if isinstance(x, float) else str(x)]
    if isinstance(x, str):
        return [num(x) if _is_rational(x) else x]
    if isinstance(x, Mapping):
        out: list[M.Inline] = []
        for i, (k, v) in enumerate(x.items()):
            name = k if k in _SYMBOL_KEYS else humanize(k)  # paper symbols keep their case
            out += (["; "] if i else []) + [f"{name}: "] + plain_value(v)
        return out or ["none"]
    if isinstance(x, (list, tuple)):
        out = []
        for i, v in enumerate(x):
            out += ([", "] if i else []) + plain_value(v)
        return out or ["none"]
    return [str(x)]


_SYMBOL_KEYS = {"h", "v", "v1", "a1", "b", "rho", "gamma", "alpha", "beta", "kappa", "delta",
                "alpha_cc", "h_st", "v_max", "u_low", "u_up", "closing_max"}


def _is_rational(x: str) -> bool:
    try:
        Fraction(x)
    except (ValueError, ZeroDivisionError):
        return False
    return True


def _assumptions_section(doc: Mapping[str, Any]) -> M.Section:
    d = doc["domain"]
    lim = doc["parameters"]["limits"]
    items: list[M.Inline] = [
        "Continuous-time car-following model hdot = v1 - v, vdot = u, v1dot = a1 "
        "(eq:carfollowingmodel); the CCC law acts instantaneously on exact measurements.",
        f"The lead vehicle's acceleration stays in a1 ∈ [{d['a1'][0]}, {d['a1'][1]}] m/s² and its "
        f"speed in v1 ∈ [{d['v1'][0]}, {d['v1'][1]}] m/s; the truck's speed stays in "
        f"v ∈ [{d['v'][0]}, {d['v'][1]}] m/s (the domain D).",
        (f"The closing speed is bounded: |v - v1| <= closing_max = {d['closing_max']} m/s."
         if d.get("closing_max") is not None else
         "No bound on the closing speed |v - v1| (closing_max not set): all speed pairs of D."),
        "The input is saturated as eq:adeslimits: u_low = " + num(lim.get("max_decel"))
        + " m/s², u_up = " + num(lim.get("max_accel")) + " m/s², P = " + num(lim.get("max_power"))
        + " W; a stopped truck does not reverse.",
        f"All headways h >= 0 are covered: {d.get('tail_argument', 'tail argument')} "
        f"(H* = {num(d['H_star'])} m).",
    ]
    imp = (doc.get("claim") or {}).get("implementation")
    if isinstance(imp, Mapping):
        # the robust condition of an [implementation] (docs/implementation.md) replaces the first item
        items[0] = ("Implemented loop: the command is sampled and held, passes a first-order actuator lag and "
                    "uses measurements with bounded errors and V2X data of bounded age, as the claim's "
                    "implementation block states; " + "; ".join(str(a) for a in imp.get("assumptions") or []) + ".")
    s = M.SectionBuilder("Assumptions")
    s.add(M.bullets(items))
    if isinstance(imp, Mapping):
        s.add(M.para(bold("Not covered by this certificate: "),
                     "errors beyond the stated bounds, V2X data older than sigma_v2x (e.g. after packet loss), "
                     "actuator dynamics other than first-order lag, road grade and drag not compensated by the "
                     "low-level controller, and lead vehicles outside D."))
        return s.build()
    s.add(M.para(bold("Not covered by this certificate: "),
                 "controller sampling and zero-order hold, actuator and powertrain lag, sensor noise, "
                 "bias and delay, V2X packet loss and latency, road grade and drag not compensated by "
                 "the low-level controller, and lead vehicles outside D. A sampled or delayed "
                 "implementation needs its own margin (e.g. a sampled-braking critical distance)."))
    return s.build()


def _parameter_section(doc: Mapping[str, Any], setup: Setup,
                       figures: Mapping[str, tuple[str, str | None]]) -> M.Section:
    p = doc["parameters"]
    s = M.SectionBuilder("Parameters")
    s.add(M.para("Exact values as read from the configuration (decimal approximations in "
                 "parentheses); symbols as in the paper."))
    rho_units = {sp.name: (unit_text(sp.unit), sp.meaning) for sp in type(setup.rho).parameters}
    for sec in ("vehicle", "limits", "ccc", "rho", "domain", "cbf", "pcc"):
        tab = p.get(sec)
        if not isinstance(tab, Mapping):
            continue
        rows = []
        for k, val in tab.items():
            plain, typ, unit, meaning = param_info(k)
            if sec == "rho" and k in rho_units:
                unit, meaning = rho_units[k][0] or unit, rho_units[k][1] or meaning
            if sec == "ccc" and k == "v_max":
                meaning = "speed limit v̄ of the range and speed policies"
            rows.append([code(k), [_sym(k)], _value_cell(k, val), unit_text(unit), meaning])
        if sec == "ccc":
            derived = [("h_go", setup.ccc.h_go)]
            if setup.ccc.variant is CCCVariant.TAPERED:
                derived.append(("h_cc", setup.ccc.h_cc))
            for k, val in derived:
                plain, typ, unit, meaning = param_info(k)
                rows.append([code(k), [_sym(k)], [num(str(val))], unit, meaning])
        if sec == "rho":
            rows.append([code("formula"), [math("ρ", "rho")], [code(getattr(setup.rho, "formula", "")
                                                                   or "-")], "m",
                         f"source: {type(setup.rho).source or '-'}"])
        s.add(M.Heading(text=_SECTION_TITLES.get(sec, sec), level=2))
        s.add(M.table(["parameter", "symbol", "value", "unit", "meaning"], rows, align="lllll",
                      widths=(0.17, 0.10, 0.26, 0.08, 0.39), small=True))
        if sec == "ccc" and "controller" in figures:
            png, svg = figures["controller"]
            s.add(M.Figure(png=png, svg=svg, caption=CERT_FIGURES["controller"]))
    return s.build()


def _check_row(title: str, c: Mapping[str, Any]) -> list[M.Inline]:
    mark = {True: "yes", False: "NO"}.get(c["holds"], "undecided")
    extra = c["words"]
    if c.get("witness"):
        extra += ". Witness: " + ", ".join(f"{k} = {num(v)}" for k, v in c["witness"].items())
    if c.get("failing_region"):
        extra += f". Fails where {c['failing_region']}"
    n = len(c.get("pieces") or [])
    if n:
        extra += f" ({n} piece{'s' if n != 1 else ''})"
    return [title, [bold(mark)], extra]


def _preliminary_section(doc: Mapping[str, Any],
                         figures: Mapping[str, tuple[str, str | None]]) -> M.Section:
    pre = doc["preliminary"]
    rows = []
    a1 = pre.get("assumption1")
    if a1:
        det = f"{a1['method']}. d rho/dv = {a1['derivative']}"
        if a1.get("counterexample"):
            ce = a1["counterexample"]
            det += f"; counterexample v = {ce['v']}, v1 = {ce['v1']}, d rho/dv = {ce['value']}"
        if a1.get("failing_region"):
            det += f"; fails {a1['failing_region']}"
        rows.append(["Assumption 1 (ass:rho): d rho/dv > 0 on D", [bold(a1["verdict"])], det])
    else:
        rows.append(["Assumption 1 (ass:rho): d rho/dv > 0 on D", [bold("not checked")], "-"])
    rows.append(_check_row("rho is a valid CBF under the input limits (u = -u_low satisfies the "
                           "condition on C ∩ D)", pre["cbf_valid_under_limits"]))
    rows.append(_check_row("C ∩ D excludes collision (rho >= 0 on D)", pre["collision_free_set"]))
    for key, c in pre.items():  # checks a later certificate adds: shown in words
        if key not in ("assumption1", "cbf_valid_under_limits", "collision_free_set") and \
                isinstance(c, Mapping) and "holds" in c and isinstance(c.get("words", ""), str):
            rows.append(_check_row(humanize(key), {"words": c.get("words", ""), **c}))
    s = M.SectionBuilder("Preliminary checks")
    s.add(M.table(["check", "result", "details"], rows, widths=(0.30, 0.11, 0.59), small=True))
    if "cbf_validity" in figures:
        png, svg = figures["cbf_validity"]
        from .figures import VALIDITY_WIDTH

        s.add(M.Figure(png=png, svg=svg, caption=CERT_FIGURES["cbf_validity"], width=VALIDITY_WIDTH))
    elif doc["parameters"]["limits"].get("max_decel") is None:
        s.add(M.para("No braking limit (u_low = ∞): any state satisfies the condition with hard "
                     "enough braking where rho_v > 0, so no validity map is drawn."))
    return s.build()


def _counterexample_section(doc: Mapping[str, Any]) -> M.Section | None:
    cx = doc.get("counterexample")
    if not cx:
        return None
    s = M.SectionBuilder("Counterexample")
    names = [("h", "headway", "m"), ("v", "truck speed", "m/s"), ("v1", "lead speed", "m/s"),
             ("a1", "lead acceleration", "m/s²"), ("b", "h - rho", "m"),
             ("rho", "critical distance", "m"), ("u_ccc", "CCC command", "m/s²"),
             ("u_eff", "applied input (saturated)", "m/s²"),
             ("u_allowed", "largest input the condition allows", "m/s²"),
             ("margin", "CBF margin m", "m/s")]
    syms = {"h": ("h", "h"), "v": ("v", "v"), "v1": ("v1", "v_1"), "a1": ("a1", "a_1"),
            "b": ("b", "b"), "rho": ("ρ", "rho"), "u_ccc": ("u_CCC", 'u_"CCC"'),
            "u_eff": ("u_eff", 'u_"eff"'), "u_allowed": ("u_allowed", 'u_"allowed"'),
            "margin": ("m", "m")}
    rows = []
    for k, meaning, unit in names:
        if cx.get(k) is None:
            continue
        rows.append([code(k), [math(*syms[k])], str(cx[k]), f"{_f(cx[k]):.6g}", unit, meaning])
    search = (doc.get("falsifier") or {}).get("counterexample_search")
    which = {"first-confirmed": "The first exactly confirmed counterexample: the search stopped there "
                                "(the worst one: certify --worst-counterexample). ",
             "worst-found": "The worst counterexample found over the grid, breakpoint, random and refinement "
                            "states (certify --worst-counterexample). "}.get(search, "")
    s.add(M.para(which + "The exact state (rational arithmetic, re-checked by ",
                 code("cbfcert verify-certificate"), "):"))
    s.add(M.table(["quantity", "symbol", "exact", "≈", "unit", "meaning"], rows, align="llrrll",
                  widths=(0.13, 0.10, 0.17, 0.12, 0.08, 0.40), small=True))
    s.add(M.bullets(explain_counterexample(doc)))
    return s.build()


def _margin_section(doc: Mapping[str, Any],
                    figures: Mapping[str, tuple[str, str | None]]) -> M.Section | None:
    if "cbf_margin" not in figures:
        return None
    png, svg = figures["cbf_margin"]
    cx = doc.get("counterexample")
    extra = (f" Star: the counterexample (v = {cx['v']}, v1 = {cx['v1']} m/s)." if cx else
             " No counterexample: the verdict is " + VERDICT_LABELS[doc["verdict"]] + ".")
    return M.Section(title="CBF margin over the domain", blocks=(
        M.Figure(png=png, svg=svg, caption=CERT_FIGURES["cbf_margin"] + extra),))


def _pieces_section(doc: Mapping[str, Any]) -> M.Section:
    pieces = doc["pieces"]
    n_exp = doc.get("n_pieces_expected", len(pieces))
    s = M.SectionBuilder("Pieces")
    by_status: dict[str, int] = {}
    for p in pieces:
        by_status[p["status"]] = by_status.get(p["status"], 0) + 1
    summary = ", ".join(f"{n} {st}" for st, n in sorted(by_status.items())) or "none"
    text = (f"{len(pieces)} of {n_exp} pieces decided ({summary}). Each piece is one polynomial "
            "inequality on a box and region of (b, v, v1): one rho branch x one CCC law piece x one "
            "saturation regime x one end of the a1 range; proofs are re-checked exactly.")
    if doc["verdict"] == "falsified" and len(pieces) < n_exp:
        text += " The falsifier found an exactly confirmed counterexample first, so the provers stopped."
    s.add(M.para(text))
    if pieces:
        rows = []
        for p in pieces:
            rows.append([code(p["id"]), p["meaning"], p["status"], p.get("method") or "-",
                         str(p.get("boxes") if p.get("boxes") is not None else "-"),
                         f"{float(p.get('seconds') or 0):.3f}"])
        s.add(M.table(["id", "meaning", "status", "method", "boxes", "time [s]"], rows,
                      align="llllrr", widths=(0.17, 0.51, 0.10, 0.09, 0.06, 0.07), small=True))
    return s.build()


def _integration_section(doc: Mapping[str, Any]) -> M.Section:
    integ = doc["integration"]
    s = M.SectionBuilder("Integration claim (min safety filter)")
    s.add(M.para(integ["claim"], " ", bold({True: "Established.", False: "Not established."}.get(
        integ["established"], "Undecided."))))
    s.add(M.bullets([["premise ", code(pr["name"]), ": ",
                      bold({True: "holds", False: "does not hold"}.get(pr["holds"], "undecided")),
                      f" — {pr.get('statement', '')}"] for pr in integ["premises"]]))
    s.add(M.para("Derivation:"))
    s.add(M.bullets(integ["derivation"]))
    return s.build()


def _repro_section(doc: Mapping[str, Any], render_versions: Mapping[str, str]) -> M.Section:
    s = M.SectionBuilder("Reproducibility")
    cfg = doc["config"]
    items: list[M.Inline] = []
    if doc.get("command"):
        items.append(["Command: ", code(doc["command"])])
    items.append(["Re-check without solvers: ", code("cbfcert verify-certificate certificate.json")])
    items.append(["This report: ", code("cbfcert report certificate.json --format md,pdf")])
    items.append(["Configuration: ", code(cfg.get("path") or cfg["name"]), ", SHA-256 ",
                  code(cfg["sha256"])])
    s.add(M.bullets(items))
    rows = [[k, code(v)] for k, v in doc["tool"].items()]
    rows += [[f"{k} (report)", code(v)] for k, v in render_versions.items()]
    s.add(M.table(["component", "version"], rows, widths=(0.4, 0.6), small=True))
    if doc.get("timings"):
        t = ", ".join(f"{k} {float(v):.3f}" for k, v in doc["timings"].items())
        s.add(M.para(f"Timings [s]: {t}; total {float(doc.get('seconds') or 0):.3f}."))
    fz = doc.get("falsifier")
    if fz:
        s.add(M.para(f"Falsifier: {int(fz['states'])} states in {float(fz['seconds']):.3f} s "
                     f"({float(fz['states_per_second']):.3g} states/s), least float margin "
                     f"{float(fz['min_margin']):.4g} m/s"
                     + {"first-confirmed": "; stopped at the first exactly confirmed counterexample.",
                        "worst-found": "; searched for the worst counterexample (all stages)."}.get(
                         fz.get("counterexample_search"), ".")))
    return s.build()


def _appendix_section(doc: Mapping[str, Any]) -> M.Section:
    d = doc["domain"]
    pieces = doc["pieces"]
    pre = doc["preliminary"]
    methods: dict[str, int] = {}
    for p in pieces:
        m = p.get("method") or "none"
        methods[m] = methods.get(m, 0) + 1
    n_pre = sum(len(pre[k].get("pieces") or []) for k in ("cbf_valid_under_limits",
                                                            "collision_free_set"))
    rows: list[list[M.Inline]] = [
        ["schema", f"{doc['schema']} v{doc['schema_version']}"],
        ["digest (SHA-256 of the canonical JSON)", [code(doc["digest"])]],
        ["verdict", VERDICT_LABELS[doc["verdict"]]
         + (f" (tolerance {doc['tolerance']})" if doc.get("tolerance") else "")],
        ["invariant set", doc.get("invariant_set") or "C ∩ D"],
        ["pieces", f"{len(pieces)} of {doc.get('n_pieces_expected', len(pieces))}; methods: "
         + (", ".join(f"{k} {v}" for k, v in sorted(methods.items())) or "none")],
        ["preliminary-check pieces", str(n_pre)],
        ["H* (tail bound)", f"{num(d['H_star'])} m"],
        ["h_law (law constant beyond)", f"{num(d['h_law'])} m"],
        [f"b range of the pieces (b in [{d.get('b_lo', '0')}, b_max])", f"{num(d.get('b_lo', '0'))} to "
         f"{num(d['b_max'])} m"],
    ]
    if d.get("rho_bounds"):
        rows.append(["rho on D", f"[{num(d['rho_bounds'][0])}, {num(d['rho_bounds'][1])}] m"])
    if doc.get("coverage"):
        rows.append(["coverage", doc["coverage"]])
    for n in doc.get("notes") or []:
        # notes are informational (not re-checked by verify-certificate): labelled as such
        rows.append(["run note (informational, not evidence)", n])
    s = M.SectionBuilder("Appendix: certificate summary")
    s.add(M.table(["item", "value"], rows, widths=(0.3, 0.7), small=True))
    s.add(M.para("The configuration as certified (verbatim; its SHA-256 is in the title block):"))
    s.add(M.CodeBlock(text=doc["config"]["text"], lang="toml", small=True))
    return s.build()


def _verdict_box(doc: Mapping[str, Any]) -> M.VerdictBox:
    v = doc["verdict"]
    pieces = doc["pieces"]
    n_exp = doc.get("n_pieces_expected", len(pieces))
    lines: list[tuple[Span, ...]] = []
    if v == "certified":
        lines.append(M.spans(f"All {n_exp} pieces proven exactly: the saturated "
                             f"{doc['parameters']['ccc']['variant']} CCC satisfies the CBF condition "
                             "on C ∩ D, so the safe set h >= rho(v, v1) is forward invariant while "
                             "the lead stays in D."))
    elif v == "certified-with-tolerance":
        lines.append(M.spans(f"All {n_exp} pieces proven with tolerance {doc['tolerance']} "
                             f"(m >= -{doc['tolerance']}): the invariant set is "
                             f"{doc.get('invariant_set', '')}, not C ∩ D itself."))
    elif v == "falsified":
        cx = doc["counterexample"]
        lines.append(M.spans(f"Counterexample (exact): h = {cx['h']} m, v = {cx['v']} m/s, "
                             f"v1 = {cx['v1']} m/s, a1 = {cx['a1']} m/s², margin = {cx['margin']} "
                             f"(≈ {_f(cx['margin']):.4g} m/s) < 0."))
    else:
        und = sum(1 for p in pieces if p["status"] != "proven")
        lines.append(M.spans(f"{und + max(n_exp - len(pieces), 0)} of {n_exp} pieces undecided "
                             "within the budget; no counterexample found. Neither safe nor unsafe "
                             "is established."))
    pre = doc["preliminary"]
    a1 = pre.get("assumption1")
    mark = {True: "yes", False: "NO", None: "undecided"}
    lines.append(M.spans(
        f"Assumption 1: {a1['verdict'] if a1 else 'not checked'} · rho valid CBF under limits: "
        f"{mark[pre['cbf_valid_under_limits']['holds']]} · C ∩ D excludes collision: "
        f"{mark[pre['collision_free_set']['holds']]} · min safety filter claim: "
        + {True: "established", False: "not established"}.get(doc["integration"]["established"],
                                                               "undecided")))
    return M.VerdictBox(verdict=v, label=VERDICT_LABELS[v], lines=tuple(lines))


def _certified_name(cfg: Mapping[str, Any]) -> str:
    """The configuration's name as the certified text states it (``name = ...`` in the embedded
    TOML): ``config.name`` and ``config.path`` are informational labels anyone can edit."""
    import tomllib

    try:
        name = tomllib.loads(cfg.get("text", "")).get("name")
    except (tomllib.TOMLDecodeError, TypeError):
        name = None
    return name if isinstance(name, str) and name else "(unnamed configuration, SHA-256 " + \
        str(cfg.get("sha256", ""))[:12] + "...)"


def certification_model(doc: Mapping[str, Any], *,
                        figures: Mapping[str, tuple[str, str | None]] | None = None,
                        render_versions: Mapping[str, str] | None = None,
                        setup: Setup | None = None) -> M.Report:
    """The :class:`~reports.model.Report` of a validated certificate document.

    Parameters
    ----------
    doc : mapping
        A certificate document (validated by :func:`reports.validate_document`).
    figures : mapping, optional
        ``{stem: (png name, svg name)}`` of drawn figures (keys of :data:`CERT_FIGURES`).
    render_versions : mapping, optional
        Versions of the rendering tools (shown under reproducibility).
    setup : Setup, optional
        The rebuilt parameters (rebuilt from ``doc`` when omitted).
    """
    figures = dict(figures or {})
    setup = setup or setup_from_parameters(doc)
    cfg = doc["config"]
    created = doc.get("created_utc") or ""
    head = M.TitleBlock(
        title=f"Safety certificate report: {_certified_name(cfg)}",
        subtitle=(f"CBF condition for the saturated {doc['parameters']['ccc']['variant']} CCC with "
                  f"the {setup.rho.name} critical distance (cbfcert)"),
        facts=(
            ("Configuration", M.spans([code(_certified_name(cfg))]
                                      + ([f" (label {cfg['name']!r}, file {cfg['path']})"] if cfg.get("path") else []))),
            ("Date", M.spans(created.replace("T", " ").replace("+00:00", " UTC") or "unknown")),
            ("Tool", M.spans(f"cbfcert {doc['tool'].get('cbfcert')} (Python {doc['tool'].get('python')})")),
            ("Configuration SHA-256", M.spans(code(cfg["sha256"]))),
        ))
    sections = [
        _claim_section(doc, setup),
        _assumptions_section(doc),
        _parameter_section(doc, setup, figures),
        _preliminary_section(doc, figures),
    ]
    for extra in (_counterexample_section(doc), _margin_section(doc, figures)):
        if extra is not None:
            sections.append(extra)
    sections += [_pieces_section(doc), _integration_section(doc),
                 _repro_section(doc, render_versions or {}), _appendix_section(doc)]
    figs = tuple(n for pair in figures.values() for n in pair if n)
    return M.Report(kind="certification", head=head, verdict=_verdict_box(doc),
                    sections=tuple(sections), figures=figs, created=created)
