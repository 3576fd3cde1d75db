"""Certificate files: write the claim with its evidence; re-check it from the file alone.

A certificate (``certificate.json``, schema ``verify/schemas/certificate-v1.json``) holds the
configuration verbatim with its SHA-256, tool and dependency versions, the claim in words and
formulas, the domain and ``H*``, the preliminary checks, every piece with its exact
certificate (rationals as strings), the verdict, the counterexample if any, the integration
claim for the min safety filter, timings, and a SHA-256 ``digest`` of its own canonical JSON.

:func:`verify_certificate` uses no solver: it re-parses the embedded configuration,
rebuilds the pieces, compares them with the file's, checks coverage, re-runs every exact
check (Bernstein trees, SOS Gram matrices, the counterexample's margin, Assumption 1) and
reports each check with what failed.
"""

from __future__ import annotations

import datetime as _dt
import hashlib
import json
import platform
import random
from dataclasses import dataclass, field
from fractions import Fraction
from importlib import resources
from pathlib import Path

from controllers.errors import CbfcertError, CertificateError
from controllers.exact import fraction_str, parse_fraction

__all__ = ["SCHEMA_VERSION", "document_header", "certificate_from_result", "write_certificate", "load_certificate",
           "verify_certificate", "VerificationReport", "canonical_digest", "tool_versions",
           "certificate_schema"]

SCHEMA_VERSION = "1.0"
SCHEMA_ID = "cbfcert-certificate"


def tool_versions() -> dict:
    from importlib.metadata import PackageNotFoundError, version

    out = {"python": platform.python_version()}
    for name in ("cbfcert", "numpy", "sympy", "cvxpy", "clarabel", "hypothesis"):
        try:
            out[name] = version(name)
        except PackageNotFoundError:
            out[name] = "not installed" if name != "cbfcert" else "0.1.0+checkout"
    return out


def canonical_digest(data: dict) -> str:
    body = {k: v for k, v in data.items() if k != "digest"}
    text = json.dumps(body, sort_keys=True, separators=(",", ":"), ensure_ascii=False)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def certificate_schema() -> dict:
    return json.loads(resources.files("verify.schemas").joinpath("certificate-v1.json").read_text())


def _assumption1_json(a1res) -> dict | None:
    if a1res is None:
        return None
    cx = a1res.counterexample
    return {
        "verdict": a1res.verdict.value,
        "method": a1res.method,
        "derivative": a1res.derivative,
        "counterexample": None if cx is None else
        {"v": fraction_str(cx[0]), "v1": fraction_str(cx[1]), "value": fraction_str(cx[2])},
        "failing_region": a1res.failing_region,
    }


def _check_json(chk) -> dict:
    return {
        "holds": chk.holds,
        "words": chk.words,
        "witness": chk.witness,
        "failing_region": chk.failing_region,
        "pieces": [{**pc.describe(), "status": pr.status.value, "method": pr.method,
                    "certificate": pr.certificate} for pc, pr in chk.pieces],
    }


def _claim(config) -> dict:
    rho_txt = str(config.rho.expression())
    dom = config.domain
    cm = "" if dom.closing_max is None else f", |v - v1| <= {fraction_str(dom.closing_max)}"
    return {
        "words": (
            f"For every state with h >= rho(v, v1) (the safe set C) and v in [{fraction_str(dom.v[0])}, "
            f"{fraction_str(dom.v[1])}] m/s, v1 in [{fraction_str(dom.v1[0])}, {fraction_str(dom.v1[1])}] m/s"
            f"{cm} (the domain D), and every lead acceleration a1 in [{fraction_str(dom.a1[0])}, "
            f"{fraction_str(dom.a1[1])}] m/s^2, the saturated {config.ccc.variant.value} CCC satisfies the "
            f"CBF condition with alpha_c(b) = {fraction_str(config.gamma)} b. By Nagumo's theorem "
            "(Ames et al. 2017) C ∩ D is then forward invariant while the lead stays in D."
        ),
        "condition": "m(h, v, v1, a1) = (v1 - v) - rho_v(v, v1) * u_eff - rho_v1(v, v1) * a1 + gamma * (h - rho(v, v1)) >= 0",
        "rho": rho_txt,
        "u_eff": "sat(u_CCC(h, v, v1)) with -u_low <= sat <= min(u_up, P/(m_eff v)); at v = 0: max(sat(u_CCC), 0)",
        "gamma": fraction_str(config.gamma),
        "set": "C ∩ D = {(h, v, v1): h >= rho(v, v1), h >= 0, (v, v1) in D}",
    }


def _integration(result) -> dict:
    a1_ok = result.assumption1 is not None and result.assumption1.verdict.value == "proven"
    cert_ok = result.verdict.value in ("certified", "certified-with-tolerance")
    return {
        "claim": ("For every nominal input u_nom (e.g. the PCC), the min safety filter "
                  "u = sat(min(u_nom, u_CCC, u_ACC)) (eq:safetyfilter) satisfies the CBF condition "
                  "w.r.t. the vehicle the CCC measures; likewise w.r.t. the vehicle ACC measures "
                  "(the same law fed by radar)."),
        "premises": [
            {"name": "assumption1", "holds": a1_ok,
             "statement": "rho_v > 0 on D (Assumption 1, ass:rho), proven exactly"},
            {"name": "ccc_condition", "holds": cert_ok,
             "statement": "sat(u_CCC) satisfies the CBF condition on C ∩ D (this certificate's pieces)"},
        ],
        "derivation": [
            "sat is monotone, so sat(min(u_nom, u_CCC, ...)) = min(sat(u_nom), sat(u_CCC), ...) <= sat(u_CCC); "
            "at v = 0 also max(., 0) is monotone.",
            "m is affine in u_eff with slope -rho_v < 0 (premise 1), so a smaller input gives a larger margin.",
            "Hence m(u_filter) >= m(sat(u_CCC)) >= 0 (premise 2) for every u_nom; the same argument holds for "
            "ACC with (h_r, v1_r) in place of (h_c, v1_c), since the law and the certificate are the same.",
        ],
        "established": bool(a1_ok and cert_ok),
    }


def document_header(schema: str, version: str, kind: str, cfg, command: str) -> dict:
    """The opening keys every result document shares: schema, kind, date, tool, configuration."""
    return {
        "schema": schema,
        "schema_version": version,
        "kind": kind,
        "created_utc": _dt.datetime.now(_dt.timezone.utc).replace(microsecond=0).isoformat(),
        "command": command,
        "tool": tool_versions(),
        "config": {"name": cfg.name, "path": None if cfg.path is None else str(cfg.path),
                   "sha256": cfg.sha256, "text": cfg.source_text},
    }


def certificate_from_result(result, *, command: str = "") -> dict:
    """The JSON document for a :class:`verify.engine.CertificationResult`."""
    from .config import config_to_dict

    cfg = result.config
    pset = result.piece_set
    pieces = []
    for o in result.outcomes:
        pieces.append({
            **o.piece.describe(),
            "status": o.proof.status.value,
            "method": o.proof.method,
            "tolerance": None if o.tolerance is None else fraction_str(o.tolerance),
            "seconds": round(o.proof.seconds, 6),
            "boxes": o.proof.boxes,
            "reason": o.proof.reason,
            "certificate": o.proof.certificate,
        })
    cx = result.counterexample
    doc = {
        **document_header(SCHEMA_ID, SCHEMA_VERSION, "certification", cfg, command),
        "parameters": config_to_dict(cfg),
        "claim": _claim(cfg),
        "domain": {
            "v": [fraction_str(x) for x in cfg.domain.v],
            "v1": [fraction_str(x) for x in cfg.domain.v1],
            "a1": [fraction_str(x) for x in cfg.domain.a1],
            "closing_max": None if cfg.domain.closing_max is None else fraction_str(cfg.domain.closing_max),
            "h": ">= 0 (all of it, by the tail argument)",
            "H_star": fraction_str(pset.h_star),
            "h_law": fraction_str(pset.h_law),
            "b_max": fraction_str(pset.b_max),
            "rho_bounds": [fraction_str(pset.rho_min), fraction_str(pset.rho_max)],
            "tail_argument": (
                f"For h >= h_law = {fraction_str(pset.h_law)} m the CCC law does not depend on h and gamma*b grows "
                f"with h, so the margin at any state with b > b_max = {fraction_str(pset.b_max)} m is at least "
                "the margin at (max(h_law, rho), v, v1), which the pieces cover (b in [0, b_max])."),
        },
        "preliminary": {
            "assumption1": _assumption1_json(result.assumption1),
            "cbf_valid_under_limits": _check_json(result.cbf_valid),
            "collision_free_set": _check_json(result.collision_free),
        },
        "coverage": ("pieces = rho branches x CCC law pieces x saturation regimes x a1 ends, plus the face "
                     "v = 0 where the stopped truck holds still; each family covers its space, so the pieces "
                     "cover C ∩ D ∩ {b <= b_max}; verify-certificate rebuilds them from the configuration."),
        "pieces": pieces,
        "n_pieces_expected": len(pset.pieces),
        "verdict": result.verdict.value,
        "tolerance": None if result.tolerance is None else fraction_str(result.tolerance),
        "invariant_set": ("C ∩ D" if result.tolerance is None else
                          f"{{b >= -{fraction_str(result.tolerance / cfg.gamma)}}} ∩ D (inflated by eps/gamma)"),
        "counterexample": None if cx is None else cx.to_json(),
        "integration": _integration(result),
        "falsifier": None if result.falsifier is None else {
            "states": result.falsifier.states, "seconds": round(result.falsifier.seconds, 6),
            "states_per_second": result.falsifier.states_per_second,
            "min_margin": result.falsifier.min_margin},
        "timings": {k: round(v, 6) for k, v in result.timings.items()},
        "seconds": round(result.seconds, 6),
        "notes": list(result.notes),
    }
    doc["digest"] = canonical_digest(doc)
    return doc


def write_certificate(doc: dict, path: Path) -> None:
    """Write atomically (temp file + rename) so a failure never leaves half a file."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(json.dumps(doc, indent=1, ensure_ascii=False))
    tmp.replace(path)


def load_certificate(path: Path) -> dict:
    try:
        text = Path(path).read_text(encoding="utf-8")
    except OSError as err:
        raise CertificateError(f"{path}: cannot read the certificate ({err.strerror})") from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as err:
        raise CertificateError(f"{path}: not valid JSON (line {err.lineno}, column {err.colno}: {err.msg})") from None
    if not isinstance(data, dict):
        raise CertificateError(f"{path}: a certificate must be a JSON object")
    return data


@dataclass
class VerificationReport:
    checks: list[tuple[str, bool, str]] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return bool(self.checks) and all(ok for _, ok, _ in self.checks)

    def add(self, name: str, ok: bool, message: str) -> None:
        self.checks.append((name, ok, message))

    def failures(self) -> list[tuple[str, str]]:
        return [(n, m) for n, ok, m in self.checks if not ok]


def verify_certificate(data: dict, *, coverage_samples: int = 300) -> VerificationReport:
    """Re-check a certificate document exactly; no solver is called."""
    from .assumption1 import check_assumption1
    from .engine import preliminary_pieces
    from .falsifier import exact_margin
    from .pieces import build_pieces
    from .prover import recheck_piece_certificate
    from .config import parse_config

    rep = VerificationReport()
    # 1. structure
    try:
        import jsonschema

        jsonschema.validate(data, certificate_schema())
        rep.add("schema", True, f"matches {SCHEMA_ID} v{SCHEMA_VERSION}")
    except Exception as err:  # jsonschema.ValidationError
        msg = getattr(err, "message", str(err))
        rep.add("schema", False, f"does not match the certificate schema: {msg}")
        return rep
    # 2. digest
    dig = canonical_digest(data)
    rep.add("digest", dig == data.get("digest"),
            "file unchanged since it was written" if dig == data.get("digest") else
            f"the file was edited after it was written (digest {data.get('digest')!r} != {dig!r})")
    # 3. configuration
    text = data["config"]["text"]
    sha = hashlib.sha256(text.encode("utf-8")).hexdigest()
    rep.add("config-sha256", sha == data["config"]["sha256"],
            "embedded configuration matches its SHA-256" if sha == data["config"]["sha256"] else
            "embedded configuration text does not match its SHA-256 (a parameter was edited)")
    try:
        config = parse_config(text, source=f"{data['config'].get('name', 'certificate')} (embedded)")
    except CbfcertError as err:
        rep.add("config-parse", False, f"embedded configuration does not load: {err}")
        return rep
    # 4. pieces rebuilt from the configuration
    pset = build_pieces(config)
    stored = data["pieces"]
    by_id = {p["id"]: p for p in stored}
    expected_ids = [pc.id for pc in pset.pieces]
    verdict = data["verdict"]
    missing = [i for i in expected_ids if i not in by_id]
    extra = [p["id"] for p in stored if p["id"] not in set(expected_ids)]
    dom = data["domain"]
    tail_ok = (dom["b_max"] == fraction_str(pset.b_max) and dom["H_star"] == fraction_str(pset.h_star))
    rep.add("tail", tail_ok, "H* and b_max recomputed equal" if tail_ok else
            f"H*/b_max differ from the recomputed {fraction_str(pset.h_star)}, {fraction_str(pset.b_max)}")
    if verdict in ("certified", "certified-with-tolerance"):
        ok = not missing and not extra and data.get("n_pieces_expected") == len(expected_ids)
        rep.add("pieces-complete", ok, f"all {len(expected_ids)} pieces present" if ok else
                f"pieces missing {missing[:5]} / unexpected {extra[:5]} (a piece was removed or added)")
    # descriptions must match exactly
    mism = []
    for pc in pset.pieces:
        st = by_id.get(pc.id)
        if st is None:
            continue
        desc = pc.describe()
        for key in ("variables", "box", "polynomial", "multiplier", "constraints", "a1"):
            if st.get(key) != desc[key]:
                mism.append(f"{pc.id}.{key}")
    rep.add("pieces-match", not mism, "stored pieces equal the rebuilt ones" if not mism else
            f"stored pieces differ from the rebuilt ones: {', '.join(mism[:5])}")
    # 5. coverage: random exact points of C ∩ D lie in some piece region
    rep.add(*_coverage_check(config, pset, coverage_samples))
    # 6. the evidence for the verdict
    tol = None if data.get("tolerance") is None else parse_fraction(data["tolerance"], "tolerance")
    if verdict in ("certified", "certified-with-tolerance"):
        if verdict == "certified-with-tolerance" and tol is None:
            rep.add("tolerance", False, "verdict certified-with-tolerance needs a tolerance")
        bad = []
        for pc in pset.pieces:
            st = by_id.get(pc.id)
            if st is None:
                continue
            if st.get("status") != "proven" or st.get("certificate") is None:
                bad.append(f"{pc.id}: not proven")
                continue
            ptol = st.get("tolerance")
            if ptol is not None:
                if verdict != "certified-with-tolerance" or parse_fraction(ptol, "tolerance") != tol:
                    bad.append(f"{pc.id}: tolerance {ptol} not allowed by the verdict")
                    continue
                target = pc.with_tolerance(tol)
            else:
                target = pc
            try:
                recheck_piece_certificate(target, st["certificate"])
            except CertificateError as err:
                bad.append(str(err))
        rep.add("piece-certificates", not bad,
                f"{len(pset.pieces)} piece certificates re-checked exactly" if not bad else
                "; ".join(bad[:3]))
    elif verdict == "falsified":
        cx = data.get("counterexample")
        if not cx:
            rep.add("counterexample", False, "verdict falsified without a counterexample")
        else:
            try:
                vals = {k: parse_fraction(cx[k], k) for k in ("h", "v", "v1", "a1", "margin")}
                ce = exact_margin(config, vals["h"], vals["v"], vals["v1"], vals["a1"])
                ok = ce is not None and ce.margin < 0 and ce.margin == vals["margin"]
                rep.add("counterexample", ok, f"exact margin {fraction_str(ce.margin)} < 0 at the stored state"
                        if ok else "the stored counterexample does not have the stored negative exact margin")
            except (CbfcertError, KeyError) as err:
                rep.add("counterexample", False, f"counterexample unreadable: {err}")
    else:
        rep.add("verdict", verdict == "inconclusive", f"verdict {verdict!r}")
    # 7. preliminary checks and the integration premises
    a1res = check_assumption1(config.rho, config.domain)
    stored_a1 = (data.get("preliminary") or {}).get("assumption1") or {}
    rep.add("assumption1", stored_a1.get("verdict") == a1res.verdict.value,
            f"Assumption 1 recomputed: {a1res.verdict.value}" if stored_a1.get("verdict") == a1res.verdict.value
            else f"Assumption 1 stored as {stored_a1.get('verdict')!r} but recomputed {a1res.verdict.value!r}")
    valid_pcs, coll_pcs = preliminary_pieces(config)
    for key, pcs in (("cbf_valid_under_limits", valid_pcs), ("collision_free_set", coll_pcs)):
        st = data["preliminary"][key]
        if st.get("holds") is True and st.get("pieces"):
            sp = {p["id"]: p for p in st["pieces"]}
            errs = []
            for pc in pcs:
                s = sp.get(pc.id)
                if s is None or s.get("certificate") is None:
                    errs.append(f"{pc.id} missing")
                    continue
                try:
                    recheck_piece_certificate(pc, s["certificate"])
                except CertificateError as err:
                    errs.append(str(err))
            rep.add(key, not errs, "re-checked exactly" if not errs else "; ".join(errs[:3]))
    integ = data["integration"]
    premises_ok = (a1res.verdict.value == "proven") and verdict in ("certified", "certified-with-tolerance")
    ok = integ.get("established") == premises_ok and all(
        p["holds"] == {"assumption1": a1res.verdict.value == "proven",
                       "ccc_condition": verdict in ("certified", "certified-with-tolerance")}[p["name"]]
        for p in integ.get("premises", []))
    rep.add("integration", ok, ("integration claim " + ("established" if premises_ok else "not established")
                                + ": premises re-checked") if ok else
            "the integration claim's premises do not match the re-checked facts")
    return rep


def _coverage_check(config, pset, n: int) -> tuple[str, bool, str]:
    """Exact spot check that random rational states of C ∩ D lie in some piece region."""
    from .polynomial import poly_eval

    rng = random.Random(12345)
    dom = config.domain
    bad = 0
    tried = 0

    def frac(lo, hi):
        return lo + (hi - lo) * Fraction(rng.randint(0, 1000), 1000)

    for _ in range(n):
        v = frac(*dom.v)
        v1 = frac(*dom.v1)
        if dom.closing_max is not None and abs(v - v1) > dom.closing_max:
            continue
        b = frac(Fraction(0), pset.b_max)
        tried += 1
        found = False
        for pc in pset.pieces:
            if pc.variables != ("b", "v", "v1"):
                continue
            pt = (b, v, v1)
            if all(lo <= x <= hi for x, (lo, hi) in zip(pt, pc.box)) and all(
                    poly_eval(g, pt) >= 0 for g in pc.constraints):
                found = True
                break
        if not found:
            bad += 1
    ok = bad == 0 and tried > 0
    return ("coverage", ok, f"{tried} random exact states of C ∩ D each lie in a piece region" if ok else
            f"{bad} of {tried} random states lie in no piece region: the pieces do not cover C ∩ D")
