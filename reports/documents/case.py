"""The safety case of one configuration (``cbfcert case``, ``case.json``).

Question: *what does the evidence establish about this configuration, and what not?*
Page 1: the case verdict (green: every check passed and was re-checked where it can be;
red: a check failed; amber: something is undecided), one line per check, then the summary
table of all verdicts. Then what the evidence covers and what it does not, the gain
region with the configuration's gains marked and the chart, the details of each check,
and the evidence files with their SHA-256 digests, each re-hashed when the report is made
(a changed file is an error, not a footnote).
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from controllers.errors import CertificateError

from .. import model as M
from ..certification import explain_counterexample, humanize, plain_value
from ..model import bold, code, tone_of
from . import _common as C
from .region import configured_gains, draw_region

__all__ = ["case_model", "case_verdict"]

_WORDS = {"proven": "proven", "refuted": "REFUTED", "unknown": "undecided",
          "certified": "certified", "certified-with-tolerance": "certified with tolerance",
          "falsified": "FALSIFIED", "inconclusive": "inconclusive", "non-empty": "non-empty region",
          "empty": "EMPTY region", "undecided": "undecided", "no violation found": "no violation found",
          "violated": "VIOLATED", "optimal": "optimal", "infeasible": "INFEASIBLE"}
_QUESTIONS = {
    "assumption1": "Is the critical distance increasing in the truck's speed on D (ass:rho)?",
    "certificate": "Does the saturated CCC keep the CBF condition on C ∩ D (forward invariance)?",
    "chart": "Which gains are certified safe, and are the configured gains stable, string stable, safe?",
    "stress": "Does a search find a closed-loop violation with implementation effects?",
    "pcc": "Is there an optimal-in-energy speed profile on the route?",
}


def _entry_tone(e: Mapping[str, Any]) -> str:
    t = tone_of(e["verdict"])
    if e["step"] == "chart" and t == "good":
        safety = str((e.get("gains") or {}).get("safety") or "")
        if not safety.startswith("certified"):
            t = "bad" if safety.startswith("not safe") else "undecided"
    if t == "good" and e.get("rechecked") is False:
        t = "undecided"  # a claim that did not survive the exact re-check is not established
    return t


def case_verdict(doc: Mapping[str, Any]) -> tuple[str, str]:
    """``(verdict word, label)`` of a case: bad if any check fails, undecided if any is open."""
    tones = [_entry_tone(e) for e in doc["entries"]]
    if "bad" in tones:
        return "fails", "A CHECK FAILS"
    if "undecided" in tones:
        return "undecided", "UNDECIDED CHECKS REMAIN"
    return "ok", "ALL CHECKS PASS"


def _check_evidence(doc: Mapping[str, Any], ctx: C.Context) -> list[list[M.Inline]]:
    rows: list[list[M.Inline]] = []
    for e in doc["evidence"]:
        f, want = str(e.get("file")), str(e.get("sha256"))
        p = C.resolve(ctx, f)
        if p is None or not p.is_file():
            raise CertificateError(f"evidence file {f!r} is missing (looked in {ctx.base_dir}): the "
                                   "case no longer holds its evidence; rerun cbfcert case")
        got = C.file_digest(p)
        if got != want:
            raise CertificateError(f"evidence file {f!r}: SHA-256 {got[:16]}... differs from the "
                                   f"case's {want[:16]}...: the file changed after the case was "
                                   "written; rerun cbfcert case")
        rows.append([C.breakable(f, 24), code(C.breakable(want, 32)), str(e.get("bytes", "-")),
                     "matches"])
    return rows


def _load(ctx: C.Context, rel: str) -> dict | None:
    from .._validate import load_result

    p = C.resolve(ctx, rel)
    return load_result(p) if p is not None and p.is_file() else None


def case_model(doc: Mapping[str, Any], ctx: C.Context) -> M.Report:
    """The :class:`~reports.model.Report` of a ``case.json``."""
    ev_rows = _check_evidence(doc, ctx)
    entries = list(doc["entries"])
    by = {e["step"]: e for e in entries}
    cert = _load(ctx, "certificate/certificate.json") if "certificate" in by else None
    region = _load(ctx, "chart/region.json") if "chart" in by else None
    chart = _load(ctx, "chart/chart.json") if "chart" in by else None
    stress = _load(ctx, "stress/stress.json") if "stress" in by else None
    verdict, label = case_verdict(doc)
    lines: list[M.Inline] = []
    for e in entries:
        w = _WORDS.get(e["verdict"], e["verdict"])
        extra = ""
        if e["step"] == "chart":
            g = e.get("gains") or {}
            extra = (f"; configured gains (β = {C.dec(g.get('beta'))}, α = {C.dec(g.get('alpha'))}): "
                     f"{g.get('safety', '?')}, plant {'stable' if g.get('plant_stable') else 'UNSTABLE'}, "
                     f"string {'stable' if g.get('string_stable') else 'UNSTABLE'}")
        if e.get("rechecked") is not None and e["step"] in ("certificate", "chart"):
            extra += ("; re-checked exactly by cbfcert verify-certificate" if e["rechecked"] else
                      "; the exact re-check FAILED")
        lines.append([bold(f"{e['name']}: "), w + extra + "."])
    lines.append("Not covered by any check: " + ", ".join(
        x.split(":")[0].split(" (")[0] for x in doc.get("not_covered") or []) + ".")
    box = M.VerdictBox(verdict=verdict, label=label, lines=tuple(M.spans(x) for x in lines),
                       tone={"ok": "good", "fails": "bad"}.get(verdict, "undecided"))
    cfg = doc.get("config") or {}
    head = C.title_block(doc, ctx, title=f"Safety case: {cfg.get('name', '')}",
                         question=("What does the evidence establish about this configuration, and "
                                   "what not? (cbfcert case)"),
                         digest_label="Case digest")
    sections: list[M.Section | None] = []
    s = M.SectionBuilder("Summary of verdicts")
    rows = []
    for e in entries:
        rc = e.get("rechecked")
        rows.append([e["name"], _QUESTIONS.get(e["step"], "-"),
                     [bold(_WORDS.get(e["verdict"], e["verdict"]))],
                     "with the certificate file" if e["step"] == "assumption1" else
                     "yes" if rc else ("FAILED" if rc is False else "not applicable (simulation)"
                                       if e["step"] in ("stress", "pcc") else "-"),
                     ("reused" if e.get("reused") else f"{float(e['seconds']):.1f} s"
                      if e.get("seconds") is not None else "with the certificate")])
    s.add(M.table(["check", "question", "verdict", "exact re-check", "time"], rows,
                  widths=(0.2, 0.38, 0.15, 0.15, 0.12), small=True))
    sections.append(s.build())
    # coverage
    s = M.SectionBuilder("What is covered and what is not")
    est: list[M.Inline] = []   # established by an exact, re-checked certificate
    open_: list[M.Inline] = []  # checked, not established
    if cert is not None:
        d = cert["domain"]
        dom = (f"Domain D: v ∈ [{C.dec(d['v'][0])}, {C.dec(d['v'][1])}] m/s, v1 ∈ "
               f"[{C.dec(d['v1'][0])}, {C.dec(d['v1'][1])}] m/s, a1 ∈ [{C.dec(d['a1'][0])}, "
               f"{C.dec(d['a1'][1])}] m/s²"
               + (f", |v − v1| ≤ {C.dec(d['closing_max'])} m/s" if d.get("closing_max") else "")
               + ".")
        extra = [[bold(humanize(k) + ": ")] + plain_value(v) for k, v in cert["claim"].items()
                 if k not in ("words", "condition", "rho", "gamma", "u_eff", "set")]
        if cert["verdict"] == "certified" and by["certificate"].get("rechecked"):
            est += [["CBF certificate (exact, re-checked): ", cert["claim"]["words"]], dom] + extra
        else:
            open_ += [[bold(f"CBF certificate: {_WORDS.get(cert['verdict'], cert['verdict'])}"),
                       " — the claim checked, NOT established: ", cert["claim"]["words"]], dom]
    if region is not None:
        words = str((region.get("claim") or {}).get("words", ""))
        if region.get("status") == "non-empty" and by["chart"].get("rechecked"):
            est.append(["Gain region (exact, re-checked): ", words])
        else:
            open_.append([bold(f"Gain region: {_WORDS.get(str(region.get('status')), '?')}"),
                          " — " + str(region.get("empty_reason") or "no certified gain pair")])
    if stress is not None:
        from .stress import implementation_rows

        open_.append([bold(f"Stress campaign: {_WORDS.get(stress['verdict'], stress['verdict'])}"),
                      " (a simulation search, never a proof) with "
                      + "; ".join(f"{a}: {b}" for a, b in
                                  implementation_rows(stress.get("options") or {})[:5])])
    s.add(M.Heading(text="Established", level=2))
    s.add(M.bullets(est) if est else M.para("Nothing is established by an exact certificate."))
    s.add(M.Heading(text="Checked, not established", level=2))
    s.add(M.bullets(open_) if open_ else M.para("-"))
    s.add(M.Heading(text="Not covered", level=2))
    s.add(M.bullets(list(doc.get("not_covered") or [])))
    sections.append(s.build())
    # figures
    s = M.SectionBuilder("Gains: region and chart")
    if region is not None:
        g = configured_gains(region)
        pt = (float(g["beta"]), float(g["alpha"])) if "alpha" in g and "beta" in g else None
        fig = C.draw_figure(ctx, "case_region", lambda p: draw_region(region, p, point=pt, width=0.7),
                            width=0.7, caption=(
                                "The certified gain region in the chart's axes (β on x, α on y); "
                                "star: the configuration's gains."))
        if fig is not None:
            s.add(fig)
    if chart is not None:
        from .chart import draw_chart

        fig = C.draw_figure(ctx, "case_chart", lambda p: draw_chart(chart, p), width=0.75, caption=(
            "Safety and stability chart: plant stable (blue), string stable (green), certified "
            "safe (orange hatched), outer bound (dashed), configured gains (star)."))
        if fig is not None:
            s.add(fig)
    sections.append(s.build())
    # details
    s = M.SectionBuilder("Details of the checks")
    if cert is not None:
        s.add(M.Heading(text="CBF certificate", level=2))
        pre = cert["preliminary"]
        mark = {True: "yes", False: "NO", None: "undecided"}
        s.add(M.bullets([
            f"Verdict {_WORDS.get(cert['verdict'], cert['verdict'])}; "
            f"{len(cert['pieces'])} of {cert.get('n_pieces_expected', len(cert['pieces']))} pieces decided.",
            f"ρ is a valid CBF under the input limits: {mark.get(pre['cbf_valid_under_limits']['holds'])}; "
            f"C ∩ D excludes collision: {mark.get(pre['collision_free_set']['holds'])}.",
        ] + explain_counterexample(cert)))
    if stress is not None:
        s.add(M.Heading(text="Stress campaign", level=2))
        words = list(stress.get("scenario_in_words") or [])
        s.add(M.para(f"{stress.get('scenarios', '?')} scenarios, smallest checked b = "
                     f"{C.dec(stress.get('min_b'))} m; {stress.get('left_domain', 0)} scenarios left D "
                     "(not checked after leaving it)."))
        if words:
            s.add(M.bullets(words))
    pcc = by.get("pcc")
    if pcc is not None:
        p = _load(ctx, "pcc/pcc.json")
        if p is not None:
            s.add(M.Heading(text="PCC profile", level=2))
            s.add(M.para(str(p.get("message") or p.get("status"))))
    sections.append(s.build())
    s = M.SectionBuilder("Evidence")
    s.add(M.para("Every file the verdicts rest on, with its SHA-256 digest, re-hashed when this "
                 "report was made. Re-check the certificates without solvers with "
                 "cbfcert verify-certificate FILE; render any of them with cbfcert report FILE."))
    s.add(M.table(["file", "SHA-256", "bytes", "now"], ev_rows, widths=(0.3, 0.46, 0.1, 0.14),
                  small=True))
    sections.append(s.build())
    b = doc.get("budgets") or {}
    sections.append(C.repro_section(doc, ctx, report_cmd="cbfcert report case.json",
                                    files=[("Budgets", ", ".join(f"{C.plain_key(k)} {v}"
                                                                 for k, v in b.items()) or "-")]))
    sections.append(C.config_section(doc))
    return C.report("case", head, box, sections, ctx, str(doc.get("created_utc") or ""))


def evidence_paths(doc: Mapping[str, Any], base: Path) -> list[Path]:
    """The evidence files of a case, as paths under ``base``."""
    return [base / str(e["file"]) for e in doc.get("evidence") or []]
