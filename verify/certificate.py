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
from fractions import Fraction
from importlib import resources
from pathlib import Path

from controllers.errors import CertificateError
from controllers.exact import fraction_str

from .claims import COVERAGE_TEXT, claim_json, domain_json, integration_json, invariant_set

__all__ = ["SCHEMA_VERSION", "document_header", "certificate_from_result", "write_certificate", "load_certificate",
           "canonical_digest", "tool_versions",
           "certificate_schema", "INFORMATIONAL", "is_informational", "assemble_certificate",
           "assumption1_json", "piece_entry", "check_entry"]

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


def assumption1_json(a1res) -> dict:
    """The Assumption 1 record (re-derived by the checker: ``check_assumption1`` is deterministic)."""
    cx = a1res.counterexample
    return {
        "verdict": a1res.verdict.value,
        "method": a1res.method,
        "derivative": a1res.derivative,
        "counterexample": None if cx is None else
        {"v": fraction_str(cx[0]), "v1": fraction_str(cx[1]), "value": fraction_str(cx[2])},
        "failing_region": a1res.failing_region,
    }


#: Fields that are NOT evidence: they may differ between the file and its re-derivation, and
#: reports never present them as evidence. Paths are dot-separated; ``*`` matches one list index.
INFORMATIONAL = (
    "created_utc", "command", "tool", "config.name", "config.path", "parameters.path", "falsifier", "timings", "seconds", "notes",
    "pieces.*.seconds", "pieces.*.boxes", "pieces.*.method", "pieces.*.reason",
    "preliminary.cbf_valid_under_limits.failing_region", "preliminary.cbf_valid_under_limits.reason",
    "preliminary.cbf_valid_under_limits.pieces.*.method",
    "preliminary.collision_free_set.failing_region", "preliminary.collision_free_set.reason",
    "preliminary.collision_free_set.pieces.*.method",
)


def is_informational(path: tuple) -> bool:
    """Is the leaf at ``path`` (keys and list indices) informational (see :data:`INFORMATIONAL`)?"""
    parts = tuple("*" if isinstance(x, int) else str(x) for x in path)
    for pp in _INFORMATIONAL_PATTERNS:
        if parts[:len(pp)] == pp:
            return True
    return False


_INFORMATIONAL_PATTERNS = tuple(tuple(pat.split(".")) for pat in INFORMATIONAL)


def piece_entry(piece, *, proven: bool, tolerance, certificate, info: dict | None = None) -> dict:
    """A piece as the certificate lists it: its rebuilt description, status and evidence."""
    return {
        **piece.describe(),
        "status": "proven" if proven else "undecided",
        "tolerance": None if tolerance is None else fraction_str(tolerance),
        "certificate": certificate if proven else None,
        **(info or {}),
    }


def check_entry(*, holds, words: str, witness, pieces: list[dict], info: dict | None = None) -> dict:
    """A preliminary check as the certificate lists it."""
    return {"holds": holds, "words": words, "witness": witness, "pieces": pieces, **(info or {})}


def assemble_certificate(*, config, pset, assumption1: dict, checks: dict, pieces: list[dict], verdict: str,
                         tolerance, counterexample: dict | None, assumption1_proven: bool,
                         header: dict, informational: dict) -> dict:
    """The certificate document from the configuration, the piece set and the evidence.

    The writer and ``verify-certificate`` both call this: every field not in
    :data:`INFORMATIONAL` is a function of its arguments, so the checker re-derives it.
    """
    from .config import config_to_dict

    doc = {
        **header,
        "parameters": config_to_dict(config),
        "claim": claim_json(config, tolerance if verdict == "certified-with-tolerance" else None),
        "domain": domain_json(config, pset),
        "preliminary": {"assumption1": assumption1, **checks},
        "coverage": COVERAGE_TEXT,
        "pieces": pieces,
        "n_pieces_expected": len(pset.pieces),
        "verdict": verdict,
        "tolerance": None if tolerance is None else fraction_str(tolerance),
        "invariant_set": invariant_set(config, verdict, tolerance, pset.rho_min),
        "counterexample": counterexample,
        "integration": integration_json(assumption1_proven=assumption1_proven, verdict=verdict,
                                        tolerance=tolerance, config=config),
        **informational,
    }
    return doc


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
    from .engine import Verdict
    from .prover import PieceStatus

    cfg = result.config
    pset = result.piece_set
    pieces = [piece_entry(o.piece, proven=o.proof.status is PieceStatus.PROVEN, tolerance=o.tolerance,
                          certificate=o.proof.certificate,
                          info={"method": o.proof.method, "seconds": round(o.proof.seconds, 6),
                                "boxes": o.proof.boxes, "reason": o.proof.reason})
              for o in result.outcomes]
    checks = {}
    for name, chk in (("cbf_valid_under_limits", result.cbf_valid), ("collision_free_set", result.collision_free)):
        checks[name] = check_entry(
            holds=chk.holds, words=chk.words, witness=chk.witness,
            pieces=[{**piece_entry(pc, proven=pr.status is PieceStatus.PROVEN, tolerance=None,
                                   certificate=pr.certificate), "method": pr.method}
                    for pc, pr in chk.pieces],
            info={"failing_region": chk.failing_region, "reason": getattr(chk, "reason", "")})
    cx = result.counterexample
    header = document_header(SCHEMA_ID, SCHEMA_VERSION, "certification", cfg, command)
    info = {
        "falsifier": None if result.falsifier is None else {
            "states": result.falsifier.states, "seconds": round(result.falsifier.seconds, 6),
            "states_per_second": result.falsifier.states_per_second,
            "min_margin": result.falsifier.min_margin,
            # which counterexample a falsified verdict carries: first-confirmed or worst-found
            "counterexample_search": result.falsifier.search.value},
        "timings": {k: round(v, 6) for k, v in result.timings.items()},
        "seconds": round(result.seconds, 6),
        "notes": list(result.notes),
    }
    doc = assemble_certificate(
        config=cfg, pset=pset, assumption1=assumption1_json(result.assumption1), checks=checks, pieces=pieces,
        verdict=result.verdict.value,
        tolerance=result.tolerance if result.verdict is Verdict.CERTIFIED_WITH_TOLERANCE else None,
        counterexample=None if cx is None else cx.to_json(),
        assumption1_proven=result.assumption1.verdict.value == "proven", header=header, informational=info)
    doc["digest"] = canonical_digest(doc)
    return doc


def write_certificate(doc: dict, path: Path) -> None:
    """Write atomically (temporary file in the same directory + rename): a failure or an
    interrupt never leaves half a certificate."""
    from controllers.files import atomic_write_text

    atomic_write_text(Path(path), json.dumps(doc, indent=1, ensure_ascii=False))


def load_certificate(path: Path) -> dict:
    """Read a certificate file: a JSON object (guarded against binary files, huge integers and
    deep nesting by :func:`controllers.files.read_json_file`)."""
    from controllers.files import read_json_file

    return read_json_file(Path(path), "certificate", error=CertificateError)


