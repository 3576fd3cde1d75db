"""Markdown rendering of certificate documents (the JSON ``cbfcert certify`` writes).

Renders only from the document (no import of ``verify``), so a report can be made from a
file on any machine.
"""

from __future__ import annotations

from fractions import Fraction

__all__ = ["certification_markdown", "explain_counterexample"]

_UNITS = {
    "mass": "kg", "effective_mass": "kg", "tire_radius": "m", "rolling_resistance": "-",
    "air_drag": "kg/m", "gravity": "m/s^2", "max_decel": "m/s^2", "max_accel": "m/s^2",
    "max_power": "W", "h_st": "m", "kappa": "1/s", "v_max": "m/s", "alpha": "1/s", "beta": "1/s",
    "alpha_cc": "1/s", "delta": "m", "gamma": "1/s", "d0": "m", "T": "s", "tau": "s",
    "a_e": "m/s^2", "a_l": "m/s^2", "r": "s", "a_acc": "m/s^2", "b_min": "m/s^2",
    "b_max": "m/s^2", "b": "m/s^2", "B": "m/s^2", "A": "m/s^2", "eps": "s", "v": "m/s",
    "v1": "m/s", "a1": "m/s^2", "closing_max": "m/s", "v_min": "m/s", "u_dr_max": "m/s^2",
    "u_br_max": "m/s^2",
}

_SYMBOL = {"max_decel": "u_low", "max_accel": "u_up", "max_power": "P", "effective_mass": "m_eff",
           "mass": "m", "tire_radius": "R", "rolling_resistance": "gamma_r", "air_drag": "k_air",
           "gravity": "g"}


def _num(x) -> str:
    if x is None:
        return "inf"
    if isinstance(x, str):
        try:
            f = Fraction(x)
        except ValueError:
            return x
        return x if f.denominator == 1 else f"{x} (≈ {float(f):.6g})"
    return str(x)


def _f(x) -> float:
    return float(Fraction(x))


def explain_counterexample(doc: dict) -> list[str]:
    """The counterexample in physical words, with a suggestion drawn from the data."""
    cx = doc.get("counterexample")
    if not cx:
        return []
    p = doc.get("parameters", {})
    ccc = p.get("ccc", {})
    h, v, v1, a1 = (_f(cx[k]) for k in ("h", "v", "v1", "a1"))
    lines = [
        f"At headway **h = {h:.4g} m** with the truck at **v = {v:.4g} m/s** and the lead at "
        f"**v1 = {v1:.4g} m/s** {'braking' if a1 < 0 else 'accelerating' if a1 > 0 else 'at constant speed'} "
        f"(a1 = {a1:.4g} m/s^2), the state is {_f(cx['b']):.4g} m inside the safe set "
        f"(critical distance rho = {_f(cx['rho']):.4g} m).",
        f"The CCC commands u = {_f(cx['u_ccc']):.4g} m/s^2, applied after saturation as "
        f"u_eff = {_f(cx['u_eff']):.4g} m/s^2"
        + (f", but the CBF condition allows at most u = {_f(cx['u_allowed']):.4g} m/s^2 there."
           if cx.get("u_allowed") is not None else "."),
        f"The CBF margin is exactly {cx['margin']} (≈ {_f(cx['margin']):.4g} m/s) < 0: the state leaves "
        "the safe set's boundary region faster than alpha_c allows.",
    ]
    try:
        h_st, kappa, vmax = _f(ccc["h_st"]), _f(ccc["kappa"]), _f(ccc["v_max"])
        h_go = h_st + vmax / kappa
        variant = ccc.get("variant", "tapered")
        if variant == "tapered":
            h_cc = h_go + _f(ccc.get("delta", "0"))
            if h >= h_cc:
                lines.append(
                    f"Suggestion: beyond h_CC = {h_cc:.4g} m the tapered CCC is a cruise controller "
                    "that ignores the lead (B = 0), so a slow or stopped lead is approached at cruise "
                    "speed; increase delta or kappa, lower v_max, or use a critical distance that "
                    "stays below h_CC at high speed.")
            elif h >= h_go:
                lines.append(f"Suggestion: in the taper h in [{h_go:.4g}, {h_cc:.4g}] m the relative-speed "
                             "gain fades; increase beta or delta.")
        if v > v1 and h < h_go:
            lines.append("Suggestion: the truck is closing in; larger alpha or beta brakes earlier, a larger "
                         "h_st or smaller kappa asks for more distance.")
        if cx.get("u_allowed") is not None and _f(cx["u_allowed"]) < -_f(p.get("limits", {}).get("max_decel") or "1e9"):
            lines.append("Note: the condition asks for more braking than u_low allows: the critical "
                         "distance itself is not a valid CBF under the limits there.")
    except (KeyError, ValueError, ZeroDivisionError):
        pass
    return lines


def _param_table(doc: dict) -> list[str]:
    out = ["| section | parameter | symbol | value | unit |", "|---|---|---|---|---|"]
    for sec, table in doc.get("parameters", {}).items():
        if not isinstance(table, dict):
            continue
        for k, val in table.items():
            if isinstance(val, dict):
                for k2, v2 in val.items():
                    out.append(f"| {sec} | {k}.{k2} | {k2} | {_num(v2)} | {_UNITS.get(k2, '')} |")
                continue
            if isinstance(val, list):
                val = "[" + ", ".join(_num(x) for x in val) + "]"
            out.append(f"| {sec} | {k} | {_SYMBOL.get(k, k)} | {_num(val)} | {_UNITS.get(k, '')} |")
    return out


def certification_markdown(doc: dict) -> str:
    """A Markdown safety report of a certificate document."""
    verdict = doc["verdict"]
    cfg = doc["config"]
    L: list[str] = []
    L.append(f"# Safety certificate report: {cfg['name']}")
    L.append("")
    L.append(f"- Configuration SHA-256: `{cfg['sha256']}`")
    L.append(f"- Tool: cbfcert {doc['tool'].get('cbfcert')} (Python {doc['tool'].get('python')})")
    L.append(f"- Created: {doc.get('created_utc', '')}")
    L.append("")
    box = {"certified": "CERTIFIED", "certified-with-tolerance": "CERTIFIED WITH TOLERANCE",
           "falsified": "FALSIFIED", "inconclusive": "INCONCLUSIVE"}[verdict]
    L.append(f"> **Verdict: {box}**" + (f" (tolerance {doc['tolerance']}; invariant set "
                                        f"{doc.get('invariant_set')})" if doc.get("tolerance") else ""))
    L.append("")
    L.append("## Claim")
    L.append("")
    L.append(doc["claim"]["words"])
    L.append("")
    L.append("```")
    L.append(doc["claim"]["condition"])
    L.append(f"rho(v, v1) = {doc['claim']['rho']}")
    L.append(f"u_eff = {doc['claim'].get('u_eff', '')}")
    L.append(f"gamma = {doc['claim']['gamma']}")
    L.append("```")
    L.append("")
    L.append("## Assumptions")
    L.append("")
    d = doc["domain"]
    L.append("- Continuous-time car-following model hdot = v1 - v, vdot = u, v1dot = a1 (eq:carfollowingmodel), "
             "with the CCC law applied instantaneously.")
    L.append(f"- The lead's acceleration stays in a1 ∈ [{d['a1'][0]}, {d['a1'][1]}] m/s^2 and its speed in "
             f"v1 ∈ [{d['v1'][0]}, {d['v1'][1]}] m/s; the truck's speed in v ∈ [{d['v'][0]}, {d['v'][1]}] m/s.")
    L.append("- " + (f"The closing speed is bounded: |v - v1| <= {d['closing_max']} m/s." if d.get("closing_max")
                     else "No bound on the closing speed |v - v1|."))
    L.append(f"- All headways h >= 0 are covered: {d.get('tail_argument', '')} (H* = {_num(d['H_star'])} m).")
    L.append("- Not covered: controller sampling, actuator and powertrain lag, sensor noise and delay, "
             "V2X packet loss, road grade and drag not compensated by the low-level controller.")
    L.append("")
    L.append("## Parameters")
    L.append("")
    L.extend(_param_table(doc))
    L.append("")
    L.append("## Preliminary checks")
    L.append("")
    pre = doc["preliminary"]
    a1 = pre.get("assumption1")
    if a1:
        L.append(f"- **Assumption 1** (d rho/dv > 0 on D): **{a1['verdict']}** — {a1['method']}. "
                 f"d rho/dv = `{a1['derivative']}`"
                 + (f"; counterexample v = {a1['counterexample']['v']}, v1 = {a1['counterexample']['v1']}, "
                    f"d rho/dv = {a1['counterexample']['value']}" if a1.get("counterexample") else "")
                 + (f"; fails {a1['failing_region']}" if a1.get("failing_region") else ""))
    for key, title in (("cbf_valid_under_limits", "rho is a valid CBF under the input limits"),
                       ("collision_free_set", "C ∩ D excludes collision")):
        c = pre[key]
        mark = {True: "yes", False: "NO", None: "undecided"}[c["holds"]]
        extra = ""
        if c.get("witness"):
            extra = " Witness: " + ", ".join(f"{k} = {v}" for k, v in c["witness"].items()) + "."
        if c.get("failing_region"):
            extra += f" Fails where {c['failing_region']}."
        L.append(f"- **{title}**: **{mark}** — {c['words']}.{extra}")
    L.append("")
    if doc.get("counterexample"):
        L.append("## Counterexample")
        L.append("")
        cx = doc["counterexample"]
        L.append(f"Exact state: h = {cx['h']} m, v = {cx['v']} m/s, v1 = {cx['v1']} m/s, a1 = {cx['a1']} m/s^2; "
                 f"margin = {cx['margin']}.")
        L.append("")
        for line in explain_counterexample(doc):
            L.append(f"- {line}")
        L.append("")
    L.append("## Pieces")
    L.append("")
    pieces = doc["pieces"]
    L.append(f"{len(pieces)} of {doc.get('n_pieces_expected', len(pieces))} pieces decided "
             "(each: a polynomial inequality on a box and region; proofs re-checked exactly).")
    L.append("")
    L.append("| id | meaning | status | method | boxes | time [s] |")
    L.append("|---|---|---|---|---|---|")
    for p in pieces:
        L.append(f"| `{p['id']}` | {p['meaning']} | {p['status']} | {p.get('method') or '-'} | "
                 f"{p.get('boxes', '')} | {p.get('seconds', 0):.3f} |")
    L.append("")
    L.append("## Integration claim (min safety filter)")
    L.append("")
    integ = doc["integration"]
    L.append(integ["claim"] + (" **Established.**" if integ["established"] else " **Not established.**"))
    L.append("")
    for prem in integ["premises"]:
        L.append(f"- premise `{prem['name']}`: {'holds' if prem['holds'] else 'does not hold'} — {prem.get('statement', '')}")
    for step in integ["derivation"]:
        L.append(f"  - {step}")
    L.append("")
    L.append("## Reproducibility")
    L.append("")
    if doc.get("command"):
        L.append(f"- Command: `{doc['command']}`")
    L.append("- Re-check: `cbfcert verify-certificate certificate.json` (no solver needed)")
    L.append("- Versions: " + ", ".join(f"{k} {v}" for k, v in doc["tool"].items()))
    if doc.get("timings"):
        L.append("- Timings [s]: " + ", ".join(f"{k} {v:.3f}" for k, v in doc["timings"].items())
                 + f"; total {doc.get('seconds', 0):.3f}")
    if doc.get("falsifier"):
        fz = doc["falsifier"]
        L.append(f"- Falsifier: {fz['states']} states in {fz['seconds']:.3f} s "
                 f"({fz['states_per_second']:.3g} states/s), min float margin {fz['min_margin']:.4g}")
    L.append("")
    L.append("## Appendix: certificate summary")
    L.append("")
    L.append(f"- Schema {doc['schema']} v{doc['schema_version']}, digest `{doc['digest']}`")
    n_b = sum(1 for p in pieces if p.get("method") == "bernstein")
    n_s = sum(1 for p in pieces if p.get("method") == "sos")
    L.append(f"- Proof methods: {n_b} Bernstein branch-and-bound trees, {n_s} SOS (Putinar) certificates")
    L.append(f"- Domain: b_max = {_num(d['b_max'])} m, h_law = {_num(d['h_law'])} m, H* = {_num(d['H_star'])} m")
    L.append("")
    return "\n".join(L)
