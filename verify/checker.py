"""The trusted checker: re-check a certification certificate from the file alone (docs/trusted-base.md).

``verify-certificate`` runs this and nothing else (plus :mod:`verify.region_certificate` for
region certificates). It calls no solver, no optimiser and no sampler: it re-parses the
embedded configuration (whose SHA-256 it checks), rebuilds the pieces, re-checks every proof
exactly (integer Bernstein arithmetic, rational LDL^T), re-evaluates the counterexample and the
witnesses exactly (rigorous rational enclosures where rho is irrational), re-runs the exact
Assumption 1 decision, derives the verdict from that evidence, and then **re-derives every
claim-bearing field** of the document with the same function the writer used
(:func:`verify.certificate.assemble_certificate`). Any difference outside the documented
informational fields (:data:`verify.certificate.INFORMATIONAL`) is a failed check naming the
field: an edited claim, domain, parameter table, invariant set, preliminary check or
integration claim cannot pass, whatever its digest.
"""

from __future__ import annotations

import functools
import hashlib
import random
from dataclasses import dataclass, field
from fractions import Fraction

from controllers.errors import CbfcertError, CertificateError
from controllers.exact import fraction_str, parse_fraction

from .certificate import (
    INFORMATIONAL,
    SCHEMA_ID,
    SCHEMA_VERSION,
    assemble_certificate,
    assumption1_json,
    canonical_digest,
    certificate_schema,
    check_entry,
    is_informational,
    piece_entry,
)
from .claims import CHECK_NAMES, check_words, derive_verdict

__all__ = ["VerificationReport", "verify_certificate", "INFORMATIONAL", "differences"]


@dataclass
class VerificationReport:
    """The checks run on a certificate, each ``(name, ok, message)``; ``ok`` only if all pass."""

    checks: list[tuple[str, bool, str]] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return bool(self.checks) and all(ok for _, ok, _ in self.checks)

    def add(self, name: str, ok: bool, message: str) -> None:
        self.checks.append((name, ok, message))

    def failures(self) -> list[tuple[str, str]]:
        return [(n, m) for n, ok, m in self.checks if not ok]


def differences(stored: object, expected: object, path: tuple = ()) -> list[str]:
    """Dot paths where ``stored`` and ``expected`` differ, informational leaves excluded."""
    if is_informational(path):
        return []
    if isinstance(expected, dict) and isinstance(stored, dict):
        out: list[str] = []
        for k in sorted(set(stored) | set(expected), key=str):
            if k not in expected:
                if not is_informational(path + (k,)):
                    out.append(".".join(map(str, path + (k,))) + " (not a field of this certificate)")
                continue
            if k not in stored:
                if not is_informational(path + (k,)):
                    out.append(".".join(map(str, path + (k,))) + " (missing)")
                continue
            out += differences(stored[k], expected[k], path + (k,))
        return out
    if isinstance(expected, list) and isinstance(stored, list):
        if len(expected) != len(stored):
            return [".".join(map(str, path)) + f" (length {len(stored)}, re-derived {len(expected)})"]
        out = []
        for i, (a, b) in enumerate(zip(stored, expected)):
            out += differences(a, b, path + (i,))
        return out
    same = stored == expected and type(stored) is type(expected)
    return [] if same else [".".join(map(str, path)) or "<document>"]


@functools.lru_cache(maxsize=1)
def _schema_validator():
    import jsonschema

    schema = certificate_schema()
    jsonschema.Draft202012Validator.check_schema(schema)
    return jsonschema.Draft202012Validator(schema)


def _informational(data: dict, keys: tuple[str, ...]) -> dict:
    return {k: data[k] for k in keys if k in data}


def verify_certificate(data: dict, *, coverage_samples: int = 300) -> VerificationReport:
    """Re-check a certification certificate exactly; no solver is called.

    Parameters
    ----------
    data : dict
        The parsed JSON document.
    coverage_samples : int
        Random exact states of ``C ∩ D`` spot-checked to lie in a piece (certified verdicts).

    Returns
    -------
    VerificationReport
        One entry per check; ``ok`` only if every check passed.
    """
    from .assumption1 import check_assumption1
    from .config import parse_config
    from .margin import exact_margin
    from .pieces import build_pieces
    from .preliminary import preliminary_pieces, recheck_witness
    from .recheck import recheck_piece_certificate

    rep = VerificationReport()
    # 1. structure
    try:
        _schema_validator().validate(data)
        rep.add("schema", True, f"matches {SCHEMA_ID} v{SCHEMA_VERSION}")
    except Exception as err:  # jsonschema.ValidationError, or a value jsonschema cannot handle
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
    # 4. pieces rebuilt from the configuration (on the inflated set for a tolerance claim)
    tol = None
    if data.get("tolerance") is not None:
        try:
            tol = parse_fraction(data["tolerance"], "tolerance")
        except (CbfcertError, TypeError, ValueError) as err:
            rep.add("tolerance", False, f"tolerance unreadable: {err}")
            return rep
        if tol <= 0:
            rep.add("tolerance", False, f"tolerance {data['tolerance']} must be > 0")
            return rep
    pset = build_pieces(config, b_lo=Fraction(0) if tol is None else -tol / config.gamma)
    rebuilt = list(pset.pieces)
    stored = data["pieces"]
    ids = [p.get("id") for p in stored]
    prefix_ok = ids == [pc.id for pc in rebuilt[:len(stored)]]
    rep.add("pieces-rebuilt", prefix_ok,
            f"{len(stored)} of {len(rebuilt)} pieces listed, each equal to the rebuilt piece of that position"
            if prefix_ok else "the listed pieces are not the rebuilt pieces (in order): a piece was removed, "
            "added, reordered or renamed")
    if not prefix_ok:
        return rep
    entries, proof_errors, n_proven = [], [], 0
    for pc, st in zip(rebuilt, stored):
        status = st.get("status")
        ptol = st.get("tolerance")
        proven = status == "proven"
        if status not in ("proven", "undecided"):
            proof_errors.append(f"{pc.id}: status {status!r} (must be 'proven' or 'undecided')")
        if proven:
            try:
                if ptol is not None and (tol is None or parse_fraction(ptol, "tolerance") != tol):
                    raise CertificateError(f"piece {pc.id}: tolerance {ptol} is not the certificate's")
                target = pc if ptol is None else pc.with_tolerance(tol)
                recheck_piece_certificate(target, st.get("certificate"))
                n_proven += 1
            except (CertificateError, TypeError, ValueError, KeyError) as err:
                proof_errors.append(str(err))
        entries.append(piece_entry(pc, proven=proven, tolerance=None if ptol is None else tol,
                                   certificate=st.get("certificate"),
                                   info=_informational(st, ("method", "seconds", "boxes", "reason"))))
    rep.add("piece-certificates", not proof_errors,
            f"{n_proven} piece certificates re-checked exactly" if not proof_errors else "; ".join(proof_errors[:3]))
    all_proven = (not proof_errors and len(stored) == len(rebuilt) and n_proven == len(rebuilt)
                  and all(p.polynomial for p in rebuilt))
    any_tol = tol is not None and all(st.get("tolerance") is not None for st in stored) and bool(stored)
    # 5. the counterexample, re-evaluated exactly
    cx = data.get("counterexample")
    cx_json, cx_ok = None, False
    if cx is not None:
        try:
            vals = {k: parse_fraction(cx[k], k) for k in ("h", "v", "v1", "a1")}
            ce = exact_margin(config, vals["h"], vals["v"], vals["v1"], vals["a1"])
        except (CbfcertError, KeyError, TypeError, ValueError) as err:
            ce = None
            rep.add("counterexample", False, f"counterexample unreadable: {err}")
        else:
            cx_ok = ce is not None and ce.margin < 0
            rep.add("counterexample", cx_ok,
                    (f"exact margin {fraction_str(ce.margin)} < 0 at the stored state" if ce.exact else
                     f"margin <= {fraction_str(ce.margin)} < 0 at the stored state (rigorous enclosure: rho is "
                     "irrational there)") if cx_ok else
                    "the stored state is not admissible or its exact margin is not negative")
        if ce is not None:
            cx_json = ce.to_json()
        else:
            cx_json = cx  # nothing to re-derive; the failed check above rejects the file
    # 6. the verdict the evidence supports
    verdict = derive_verdict(counterexample_ok=cx_ok, all_proven=all_proven and cx is None,
                             any_tolerance=any_tol)
    if verdict == "certified" and tol is not None:
        verdict = "inconclusive"  # a tolerance claim whose pieces carry no tolerance: not a valid form
    if verdict == "certified-with-tolerance" and tol is None:
        verdict = "inconclusive"
    rep.add("verdict", data.get("verdict") == verdict,
            f"verdict {verdict!r} re-derived from the evidence" if data.get("verdict") == verdict else
            f"the evidence supports the verdict {verdict!r}, not {data.get('verdict')!r}")
    # 7. coverage spot check (a certified claim needs every state of C ∩ D in some piece)
    if verdict in ("certified", "certified-with-tolerance"):
        rep.add(*_coverage_check(config, pset, coverage_samples))
    # 8. preliminary checks: Assumption 1 re-run; the two checks from their evidence
    a1res = check_assumption1(config.rho, config.domain)
    valid_pcs, coll_pcs = preliminary_pieces(config)
    checks = {}
    for name, pcs in (("cbf_valid_under_limits", valid_pcs), ("collision_free_set", coll_pcs)):
        checks[name] = _rederive_check(rep, config, name, pcs, (data.get("preliminary") or {}).get(name),
                                       a1res, recheck_witness, recheck_piece_certificate)
    # 9. every claim-bearing field, re-derived and compared
    header = {"schema": SCHEMA_ID, "schema_version": SCHEMA_VERSION, "kind": "certification",
              **_informational(data, ("created_utc", "command", "tool")),
              "config": {**_informational(data["config"], ("name", "path")), "sha256": sha, "text": text}}
    expected = assemble_certificate(
        config=config, pset=pset, assumption1=assumption1_json(a1res), checks=checks, pieces=entries,
        verdict=verdict, tolerance=tol if verdict == "certified-with-tolerance" else None,
        counterexample=cx_json, assumption1_proven=a1res.verdict.value == "proven", header=header,
        informational=_informational(data, ("falsifier", "timings", "seconds", "notes")))
    expected["digest"] = data.get("digest")
    diffs = differences(data, expected)
    rep.add("claim-fields", not diffs,
            "claim, domain, parameters, invariant set, preliminary checks and integration claim equal their "
            "re-derivation" if not diffs else
            f"{len(diffs)} field(s) differ from their re-derivation from the configuration and the evidence: "
            + ", ".join(diffs[:6]))
    integ = expected["integration"]
    rep.add("integration", True, "integration claim " + (
        "established" if integ["established"] else
        "established only with tolerance (for the inflated set)" if integ["established_with_tolerance"] else
        "not established") + ": premises re-derived")
    return rep


def _rederive_check(rep, config, name, pcs, stored, a1res, recheck_witness, recheck_piece_certificate) -> dict:
    """The preliminary check's record as its evidence supports it (three-valued)."""
    stored = stored if isinstance(stored, dict) else {}
    spieces = stored.get("pieces") if isinstance(stored.get("pieces"), list) else []
    info = _informational(stored, ("failing_region", "reason"))
    ids = [p.get("id") if isinstance(p, dict) else None for p in spieces]
    ok_prefix = ids == [pc.id for pc in pcs[:len(spieces)]]
    entries, errs, n_proven = [], [], 0
    if ok_prefix:
        for pc, st in zip(pcs, spieces):
            proven = st.get("status") == "proven"
            if st.get("status") not in ("proven", "undecided"):
                errs.append(f"{pc.id}: status {st.get('status')!r}")
            if proven and not pc.polynomial:
                # a sqrt piece: its only admissible proof is the exact interval branch-and-bound,
                # re-run here (deterministic); nothing in the file is trusted for it
                from .preliminary import INTERVAL_CERTIFICATE, interval_proof

                if st.get("certificate") == INTERVAL_CERTIFICATE and interval_proof(config, pc.id):
                    n_proven += 1
                else:
                    errs.append(f"{pc.id}: non-polynomial piece not proven by the exact interval bounds")
            elif proven:
                try:
                    recheck_piece_certificate(pc, st.get("certificate"))
                    n_proven += 1
                except (CertificateError, TypeError, ValueError, KeyError) as err:
                    errs.append(str(err))
            entries.append({**piece_entry(pc, proven=proven, tolerance=None, certificate=st.get("certificate")),
                            **_informational(st, ("method",))})
    else:
        errs.append("its pieces are not the rebuilt pieces (in order)")
    witness = stored.get("witness")
    w_reason = None if witness is None else recheck_witness(config, name, witness, pcs)
    if witness is not None and w_reason is not None:
        errs.append(f"witness: {w_reason}")
    if witness is not None and w_reason is None:
        holds = False
    elif not errs and len(spieces) == len(pcs) and n_proven == len(pcs):
        holds = True
    else:
        holds = None
    if name == "cbf_valid_under_limits" and config.limits.u_low is None:
        from .claims import combine_no_brake_limit

        holds = combine_no_brake_limit(a1res.verdict.value, holds)  # with Assumption 1, re-decided
    rep.add(name, not errs, f"{'holds' if holds else 'fails' if holds is False else 'undecided'}: evidence "
            "re-checked exactly" if not errs else "; ".join(errs[:3]))
    return check_entry(holds=holds, words=check_words(name, holds, config),
                       witness=witness,
                       pieces=entries, info=info)


def _coverage_check(config, pset, n: int) -> tuple[str, bool, str]:
    """Exact spot check that random rational states of the certified set lie in some piece region.

    Only states that belong to the set are drawn: ``(v, v1)`` in D, ``b`` in ``[b_lo, b_max]`` and
    ``h = rho + b >= 0`` (rho evaluated exactly); under a non-ideal implementation also an error
    in the box ``E`` (``PieceSet.error_box``) with ``v + e_p >= 0``.
    """
    from .polynomial import sign_oracle

    rng = random.Random(12345)
    dom = config.domain
    bad = tried = 0
    # the pieces over this set's variables with their exact region tests, compiled once: each
    # distinct constraint is evaluated at most once per state (same decisions as poly_eval per piece)
    names = ("b", "v", "v1") + tuple(n for n, _, _ in pset.error_box)
    unique: dict[tuple, int] = {}
    regions = []
    for pc in pset.pieces:
        if pc.variables == names:
            ks = tuple(unique.setdefault(tuple(sorted(g.items())), len(unique)) for g in pc.constraints)
            regions.append((tuple((lo.numerator, lo.denominator, hi.numerator, hi.denominator)
                                  for lo, hi in pc.box), ks))
    signs_at = sign_oracle([dict(k) for k in unique], len(names))

    def in_box(pt, box) -> bool:
        # lo <= n/d <= hi in integers (d > 0): the same decision as Fraction comparisons
        return all(ln * d <= n * ld and n * hd <= hn * d for (n, d), (ln, ld, hn, hd) in zip(pt, box))

    def frac(lo, hi):
        return lo + (hi - lo) * Fraction(rng.randint(0, 1000), 1000)

    for _ in range(n):
        v, v1 = frac(*dom.v), frac(*dom.v1)
        if dom.closing_max is not None:  # draw v1 in the closing band around v
            v1 = min(max(v + frac(-dom.closing_max, dom.closing_max), dom.v1[0]), dom.v1[1])
            if abs(v - v1) > dom.closing_max:
                continue
        b = frac(pset.b_lo, pset.b_max)
        try:
            rho = config.rho.exact(v, v1)[0]
        except CbfcertError:
            continue
        if rho + b < 0:
            continue  # h < 0: not a state of the set
        # the robust condition (docs/implementation.md): an error drawn from E as well; the
        # speed at the sample v + e_p is a speed, >= 0
        errs = tuple(frac(lo, hi) for _, lo, hi in pset.error_box)
        if "e_p" in names and v + errs[names.index("e_p") - 3] < 0:
            continue
        tried += 1
        pt = (b, v, v1) + errs
        nd = tuple((x.numerator, x.denominator) for x in pt)
        nonneg = signs_at(pt)
        if not any(in_box(nd, box) and all(map(nonneg, ks)) for box, ks in regions):
            bad += 1
    ok = bad == 0 and tried > 0
    return ("coverage", ok, f"{tried} random exact states of the set each lie in a piece region" if ok else
            f"{bad} of {tried} random states lie in no piece region: the pieces do not cover the set")
