"""Check a result document before rendering it; a bad file raises :class:`CertificateError`.

A report must never dress up a malformed or edited result, so every key the renderers
read is checked here first (presence and type), and a document carrying a ``digest``
must match the SHA-256 of its canonical JSON (``json.dumps(body without "digest",
sort_keys=True, separators=(",", ":"), ensure_ascii=False)``). Messages name the key,
the value found, and what was expected.

This module re-implements the few structural rules it needs instead of importing
:mod:`verify` (reports render from files alone).
"""

from __future__ import annotations

import hashlib
import json
import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from controllers.errors import CertificateError

__all__ = ["KINDS", "canonical_digest", "load_result", "validate_document"]

#: Document kinds :func:`reports.render_report` accepts.
KINDS = ("certification", "region", "sweep", "chart", "stress", "simulation", "pcc", "experiment",
         "case")

#: Files without a ``kind`` key that cbfcert commands write, told apart by their keys.
_SIGNATURES = (
    ("chart", ("plant_boundary", "string_boundary", "point")),
    ("pcc", ("route", "feasible", "status")),
    ("simulation", ("min_b", "violated", "active_share")),
)

VERDICTS = ("certified", "certified-with-tolerance", "falsified", "inconclusive")

_RATIONAL = re.compile(r"^-?[0-9]+(/[0-9]+)?$")
_HEX64 = re.compile(r"^[0-9a-f]{64}$")


def canonical_digest(doc: Mapping[str, Any]) -> str:
    """SHA-256 (hex) of the canonical JSON of ``doc`` without its ``digest`` key."""
    body = {k: v for k, v in doc.items() if k != "digest"}
    text = json.dumps(body, sort_keys=True, separators=(",", ":"), ensure_ascii=False)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def load_result(path: str | Path) -> dict[str, Any]:
    """Read and validate a result JSON file.

    Raises
    ------
    CertificateError
        The file cannot be read, is not JSON, or fails :func:`validate_document`.
    """
    from controllers.files import read_json_file

    path = Path(path)
    if path.suffix == ".jsonl":
        return _load_sweep(path)
    if not path.exists():
        raise CertificateError(f"{path}: no such result file; pass the JSON a cbfcert "
                               "command wrote (e.g. out/<name>/certificate.json)")
    # guarded: binary files, huge integers, deep nesting, non-objects -> CertificateError
    doc = read_json_file(path, "result file")
    if isinstance(doc, dict) and "kind" not in doc:
        doc = _with_kind(doc, path)
    try:
        validate_document(doc)
    except CertificateError as err:
        raise err.with_context(str(path)) from None
    return doc


def _with_kind(doc: dict[str, Any], path: Path) -> dict[str, Any]:
    """Name the kind of a result file that does not state it (chart.json, pcc.json,
    *.summary.json), from the keys its command writes."""
    for kind, keys in _SIGNATURES:
        if all(k in doc for k in keys):
            out = {**doc, "kind": kind, "source_file": path.name}
            if isinstance(out.get("config"), str):  # these files name their configuration only
                out["config"] = {"name": out["config"]}
            return out
    raise CertificateError(
        f"{path}: not a cbfcert result file (no 'kind' key, and not the keys of chart.json, "
        "pcc.json or *.summary.json); pass a file a cbfcert command wrote: certificate.json, "
        "region.json, sweep.jsonl, chart.json, stress.json, pcc.json, experiment.json, "
        "<name>.summary.json or case.json")


def _load_sweep(path: Path) -> dict[str, Any]:
    """A sweep's JSON-lines file as one document ``{"kind": "sweep", "records": [...]}``."""
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except FileNotFoundError:
        raise CertificateError(f"{path}: no such result file") from None
    except (OSError, UnicodeDecodeError) as err:
        raise CertificateError(f"{path}: cannot read the result file ({err})") from None
    records = []
    header = None
    for i, line in enumerate(lines, 1):
        if not line.strip():
            continue
        try:
            rec = json.loads(line)
        except json.JSONDecodeError as err:
            raise CertificateError(f"{path}: line {i} is not valid JSON ({err.msg}); the sweep was "
                                   "interrupted mid-line or the file was edited; rerun the sweep "
                                   "with --resume") from None
        if i == 1 and isinstance(rec, dict) and set(rec) == {"header"}:
            header = rec["header"]  # the sweep's configuration hash and grid (verify.sweep)
            continue
        records.append(rec)
    doc = {"kind": "sweep", "source_file": path.name, "records": records}
    if isinstance(header, dict):
        doc["header"] = header
    try:
        validate_document(doc)
    except CertificateError as err:
        raise err.with_context(str(path)) from None
    return doc


def _type_name(x: Any) -> str:
    return "null" if x is None else {dict: "object", list: "array", str: "string",
                                     bool: "boolean", int: "number", float: "number"}.get(
        type(x), type(x).__name__)


class _Checker:
    def __init__(self, doc: Mapping[str, Any]) -> None:
        self.doc = doc

    def get(self, path: str, types: tuple[type, ...] | type, *, optional: bool = False,
            nullable: bool = False) -> Any:
        cur: Any = self.doc
        parts = path.split(".")
        for i, key in enumerate(parts):
            where = ".".join(parts[:i]) or "the document"
            if isinstance(cur, list) and key.isdigit():
                if int(key) >= len(cur):
                    raise CertificateError(f"missing item {path!r}")
                cur = cur[int(key)]
                continue
            if not isinstance(cur, Mapping):
                raise CertificateError(f"{where} = {_short(cur)}: must be an object")
            if key not in cur:
                if optional:
                    return None
                raise CertificateError(f"missing key {path!r}: the result file is incomplete or "
                                       "not a cbfcert result; regenerate it with the cbfcert command")
            cur = cur[key]
        if cur is None and (nullable or optional):
            return None
        types = types if isinstance(types, tuple) else (types,)
        ok = isinstance(cur, types) and not (bool not in types and isinstance(cur, bool))
        if not ok:
            want = " or ".join(sorted({_type_name(t()) if t is not type(None) else "null"
                                       for t in types}))
            raise CertificateError(f"{path} = {_short(cur)}: must be {want}"
                                   + (" or null" if nullable else "") + f", not {_type_name(cur)}")
        return cur

    def rational(self, path: str, *, nullable: bool = False, optional: bool = False) -> str | None:
        x = self.get(path, str, nullable=nullable, optional=optional)
        if x is not None and not _RATIONAL.match(x):
            raise CertificateError(f"{path} = {x!r}: must be an exact rational 'p' or 'p/q'")
        return x

    def rational_range(self, path: str) -> None:
        x = self.get(path, list)
        if len(x) != 2 or not all(isinstance(e, str) and _RATIONAL.match(e) for e in x):
            raise CertificateError(f"{path} = {_short(x)}: must be [lo, hi], two exact rationals")

    def one_of(self, path: str, allowed: tuple[str, ...], *, nullable: bool = False) -> str | None:
        x = self.get(path, str, nullable=nullable)
        if x is not None and x not in allowed:
            raise CertificateError(f"{path} = {x!r}: must be one of {', '.join(allowed)}")
        return x


def _short(x: Any) -> str:
    s = json.dumps(x, ensure_ascii=False) if not isinstance(x, str) else repr(x)
    return s if len(s) <= 60 else s[:57] + "..."


def validate_document(doc: Any) -> None:
    """Check the structure (and digest) of a result document.

    Raises
    ------
    CertificateError
        With the offending key, value and rule.
    """
    if not isinstance(doc, Mapping):
        raise CertificateError(f"a result document must be a JSON object, not {_type_name(doc)}")
    c = _Checker(doc)
    kind = c.get("kind", str)
    if kind not in KINDS:
        raise CertificateError(f"kind = {kind!r}: cannot render this document kind; "
                               f"known kinds: {', '.join(KINDS)}")
    if "digest" in doc or kind == "certification":
        dig = c.get("digest", str)
        if not _HEX64.match(dig):
            raise CertificateError(f"digest = {_short(dig)}: must be 64 lower-case hex digits")
        actual = canonical_digest(doc)
        if actual != dig:
            raise CertificateError(
                f"digest mismatch: the file says {dig[:16]}... but its content hashes to "
                f"{actual[:16]}...: the result was edited after it was written; regenerate it "
                "(or restore the original) instead of editing it")
    if kind == "certification":
        _validate_certification(c)
    else:
        _validate_generic(c)
        _KIND_CHECKS.get(kind, lambda c: None)(c)


def _validate_certification(c: _Checker) -> None:
    if c.get("schema", str) != "cbfcert-certificate":
        raise CertificateError(f"schema = {c.doc['schema']!r}: must be 'cbfcert-certificate'")
    c.get("schema_version", str)
    tool = c.get("tool", dict)
    c.get("tool.cbfcert", str)
    c.get("tool.python", str)
    for k, v in tool.items():
        if not isinstance(v, str):
            raise CertificateError(f"tool.{k} = {_short(v)}: must be a version string")
    c.get("created_utc", str, optional=True)
    c.get("command", str, optional=True)
    c.get("config.name", str)
    sha = c.get("config.sha256", str)
    if not _HEX64.match(sha):
        raise CertificateError(f"config.sha256 = {_short(sha)}: must be 64 lower-case hex digits")
    text = c.get("config.text", str)
    if hashlib.sha256(text.encode("utf-8")).hexdigest() != sha:
        raise CertificateError("config.text does not match config.sha256: the embedded "
                               "configuration was edited; regenerate the certificate")
    # parameters: the tables the report shows and the figures are rebuilt from
    c.get("parameters", dict)
    for sec in ("ccc", "limits", "rho", "domain", "cbf"):
        c.get(f"parameters.{sec}", dict)
    for key in ("variant", "h_st", "kappa", "v_max", "alpha", "beta"):
        c.get(f"parameters.ccc.{key}", str)
    c.get("parameters.rho.model", str)
    c.rational("parameters.cbf.gamma")
    for key in ("max_decel", "max_accel", "max_power"):
        c.rational(f"parameters.limits.{key}", nullable=True, optional=True)
    psha = c.get("parameters.sha256", str, optional=True)
    if psha is not None and psha != sha:
        raise CertificateError("parameters.sha256 differs from config.sha256: the parameter "
                               "tables do not belong to the embedded configuration")
    for key in ("words", "condition", "rho", "gamma"):
        c.get(f"claim.{key}", str)
    c.get("claim.u_eff", str, optional=True)
    for key in ("v", "v1", "a1"):
        c.rational_range(f"domain.{key}")
    c.rational("domain.closing_max", nullable=True)
    for key in ("H_star", "b_max", "h_law"):
        c.rational(f"domain.{key}")
    c.get("domain.tail_argument", str, optional=True)
    rb = c.get("domain.rho_bounds", list, optional=True)
    if rb is not None:
        c.rational_range("domain.rho_bounds")
    c.get("preliminary", dict)
    a1 = c.get("preliminary.assumption1", dict, nullable=True)
    if a1 is not None:
        c.one_of("preliminary.assumption1.verdict", ("proven", "refuted", "unknown"))
        c.get("preliminary.assumption1.method", str)
        c.get("preliminary.assumption1.derivative", str)
        cx = c.get("preliminary.assumption1.counterexample", dict, optional=True)
        if cx is not None:
            for k in ("v", "v1", "value"):
                c.rational(f"preliminary.assumption1.counterexample.{k}")
        c.get("preliminary.assumption1.failing_region", str, optional=True)
    for key in ("cbf_valid_under_limits", "collision_free_set"):
        c.get(f"preliminary.{key}", dict)
        c.get(f"preliminary.{key}.holds", bool, nullable=True)
        c.get(f"preliminary.{key}.words", str)
        c.get(f"preliminary.{key}.witness", dict, optional=True)
        c.get(f"preliminary.{key}.failing_region", str, optional=True)
        pcs = c.get(f"preliminary.{key}.pieces", list, optional=True)
        for i in range(len(pcs or ())):
            _validate_piece(c, f"preliminary.{key}.pieces.{i}", pcs[i])
    pieces = c.get("pieces", list)
    for i, p in enumerate(pieces):
        _validate_piece(c, f"pieces.{i}", p)
    c.get("n_pieces_expected", int, optional=True)
    c.one_of("verdict", VERDICTS)
    c.rational("tolerance", nullable=True)
    c.get("invariant_set", str, optional=True)
    cx = c.get("counterexample", dict, nullable=True)
    if cx is not None:
        for k in ("h", "v", "v1", "a1", "margin"):
            c.rational(f"counterexample.{k}")
        for k in ("b", "rho", "u_ccc", "u_eff", "u_allowed"):
            c.rational(f"counterexample.{k}", nullable=True, optional=True)
    if c.doc["verdict"] == "falsified" and cx is None:
        raise CertificateError("verdict = 'falsified' but counterexample is null: a falsified "
                               "certificate must carry its counterexample")
    c.get("integration.claim", str)
    prem = c.get("integration.premises", list)
    for i in range(len(prem)):
        c.get(f"integration.premises.{i}.name", str)
        c.get(f"integration.premises.{i}.holds", bool, nullable=True)  # null: undecided
        c.get(f"integration.premises.{i}.statement", str, optional=True)
    der = c.get("integration.derivation", list)
    for i in range(len(der)):
        c.get(f"integration.derivation.{i}", str)
    c.get("integration.established", bool, nullable=True)
    timings = c.get("timings", dict)
    for k in timings:
        c.get(f"timings.{k}", (int, float))
    c.get("seconds", (int, float), optional=True)
    fz = c.get("falsifier", dict, optional=True)
    if fz is not None:
        for k in ("states", "seconds", "states_per_second", "min_margin"):
            c.get(f"falsifier.{k}", (int, float))
        search = c.get("falsifier.counterexample_search", str, optional=True)
        if search is not None and search not in ("first-confirmed", "worst-found"):
            raise CertificateError(f"falsifier.counterexample_search = {_short(search)}: must be "
                                   "'first-confirmed' or 'worst-found'")
    notes = c.get("notes", list, optional=True)
    for i in range(len(notes or ())):
        c.get(f"notes.{i}", str)


def _validate_piece(c: _Checker, path: str, p: Any) -> None:
    # Paths with list indices: walk by hand (the checker's dotted paths index dicts only).
    if not isinstance(p, Mapping):
        raise CertificateError(f"{path} = {_short(p)}: a piece must be an object")
    for key, types, opt in (("id", (str,), False), ("meaning", (str,), False),
                            ("status", (str,), False), ("method", (str,), True),
                            ("seconds", (int, float), True), ("boxes", (int,), True)):
        if key not in p:
            if opt:
                continue
            raise CertificateError(f"missing key '{path}.{key}': the result file is incomplete")
        x = p[key]
        if x is None and opt:
            continue
        if not isinstance(x, types) or isinstance(x, bool):
            raise CertificateError(f"{path}.{key} = {_short(x)}: wrong type {_type_name(x)}")


#: Result kinds the tool always writes with a digest and the configuration's hash.
SEALED_KINDS = ("stress", "experiment")


def _validate_generic(c: _Checker) -> None:
    kind = c.doc.get("kind")
    if kind in SEALED_KINDS:
        if "digest" not in c.doc:
            raise CertificateError(f"digest: missing; cbfcert writes every {kind} result with a "
                                   "digest; regenerate the file instead of editing it")
        c.get("config", dict)
        sha = c.get("config.sha256", str)
        text = c.get("config.text", str, optional=True)
        if text is not None and hashlib.sha256(text.encode("utf-8")).hexdigest() != sha:
            raise CertificateError("config.text does not match config.sha256: the embedded "
                                   f"configuration was edited; regenerate the {kind} result")
        if kind == "stress":
            c.get("violated", bool)
            for key in ("trials", "scenarios", "left_domain"):
                c.get(key, int, optional=True)
            _number_or_null(c, "min_b")
        else:
            c.get("ordering_ok", bool)
            _number_or_null(c, "min_b_filter")
    for key in ("title", "name", "verdict", "summary", "created_utc", "command"):
        c.get(key, str, optional=True)
    c.get("tool", dict, optional=True)
    c.get("config", dict, optional=True)
    if isinstance(c.doc.get("config"), Mapping):
        sha = c.get("config.sha256", str, optional=True)
        if sha is not None and not _HEX64.match(sha):
            raise CertificateError(f"config.sha256 = {_short(sha)}: must be 64 lower-case hex digits")
    figs = c.get("figures", list, optional=True)
    for i, f in enumerate(figs or ()):
        path = f.get("path") if isinstance(f, Mapping) else f
        if not isinstance(path, str) or not path.lower().endswith(".png"):
            raise CertificateError(f"figures[{i}] = {_short(f)}: must be the path of a PNG file "
                                   "(or an object with 'path' and 'caption')")
        if isinstance(f, Mapping) and not isinstance(f.get("caption", ""), str):
            raise CertificateError(f"figures[{i}].caption: must be a string")


def _records(c: _Checker, path: str, keys: tuple[tuple[str, Any], ...]) -> list:
    items = c.get(path, list)
    for i, it in enumerate(items):
        if not isinstance(it, Mapping):
            raise CertificateError(f"{path}[{i}] = {_short(it)}: must be an object")
        for k, t in keys:
            if k not in it:
                raise CertificateError(f"missing key '{path}[{i}].{k}': the result file is incomplete")
            if not isinstance(it[k], t) or (isinstance(it[k], bool) and bool not in
                                            (t if isinstance(t, tuple) else (t,))):
                raise CertificateError(f"{path}[{i}].{k} = {_short(it[k])}: wrong type "
                                       f"{_type_name(it[k])}")
    return items


def _check_region(c: _Checker) -> None:
    axes = c.get("axes", list)
    if len(axes) != 2 or not all(isinstance(a, str) for a in axes):
        raise CertificateError(f"axes = {_short(axes)}: must be two gain names")
    c.get("status", str)
    c.get("box", dict)
    for a in axes:
        c.rational_range(f"box.{a}")
    for part in ("inner", "outer"):
        for i, v in enumerate(c.get(f"{part}.vertices", list)):
            for a in axes:
                if not isinstance(v, Mapping) or not isinstance(v.get(a), str) or \
                        not _RATIONAL.match(v[a]):
                    raise CertificateError(f"{part}.vertices[{i}].{a}: must be an exact rational")
    c.get("tightness", (int, float), nullable=True)
    c.get("cuts", list, optional=True)


def _check_sweep(c: _Checker) -> None:
    recs = _records(c, "records", (("point", dict),))
    for i, r in enumerate(recs):
        if not isinstance(r.get("result"), Mapping) and "error" not in r:
            raise CertificateError(f"records[{i}] = {_short(r)}: a sweep point needs a 'result' "
                                   "object (or an 'error')")
    if not recs:
        raise CertificateError("records: the sweep holds no points yet; run cbfcert sweep first")


def _check_chart(c: _Checker) -> None:
    for k in ("alpha", "beta"):
        c.get(f"point.{k}", (int, float))
    c.get("safety_region", dict)
    c.get("plant_boundary", list)
    c.get("string_boundary", list)


def _check_stress(c: _Checker) -> None:
    c.get("verdict", str)
    c.get("violated", bool)
    c.get("options", dict)
    c.get("scenarios", int, optional=True)


def _check_simulation(c: _Checker) -> None:
    c.get("min_b", (int, float))
    c.get("violated", bool)
    c.get("active_share", dict)


def _check_pcc(c: _Checker) -> None:
    c.get("route", dict)
    c.get("status", str)
    c.get("feasible", bool)
    c.get("energy", (int, float), nullable=True)
    c.get("travel_time", (int, float), nullable=True)


def _check_experiment(c: _Checker) -> None:
    _records(c, "rows", (("controller", str),))
    c.get("ordering_ok", bool, optional=True)


def _check_case(c: _Checker) -> None:
    _records(c, "entries", (("name", str), ("verdict", str)))
    c.get("evidence", list)


_KIND_CHECKS = {"region": _check_region, "sweep": _check_sweep, "chart": _check_chart,
                "stress": _check_stress, "simulation": _check_simulation, "pcc": _check_pcc,
                "experiment": _check_experiment, "case": _check_case}


def _number_or_null(c: _Checker, key: str) -> None:
    x = c.doc.get(key)
    if x is not None and (isinstance(x, bool) or not isinstance(x, (int, float))):
        raise CertificateError(f"{key} = {_short(x)}: must be a number or null")
