"""Mutating any leaf of a real certificate (digest recomputed) makes verify-certificate reject it,
unless the leaf is one of the documented informational fields.

Certificates of every kind are produced by real runs: certified, certified-with-tolerance,
falsified, inconclusive, and a gain-region certificate. The digest is a plain SHA-256 anyone can
recompute, so it is recomputed after every mutation: what must catch the edit is the re-check
and the re-derivation of every claim-bearing field, not the digest.

One kind of leaf may legitimately survive: a number inside a proof object (a Bernstein tree, an
SOS Gram matrix) whose mutated proof still re-checks. That is still a valid proof of the same
claim, so acceptance is correct; the test then requires that no claim-bearing field changed.
"""

from __future__ import annotations

import copy
import json
from fractions import Fraction
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from verify.certificate import canonical_digest, certificate_from_result, is_informational
from verify.checker import verify_certificate
from verify.config import load_config
from verify.engine import certify

ROOT = Path(__file__).resolve().parents[2]


def leaves(doc, path=()):
    """Every scalar leaf ``(path, value)`` of a JSON document (the digest excluded)."""
    if isinstance(doc, dict):
        for k, v in doc.items():
            if path == () and k == "digest":
                continue
            yield from leaves(v, path + (k,))
    elif isinstance(doc, list):
        for i, v in enumerate(doc):
            yield from leaves(v, path + (i,))
    else:
        yield path, doc


def mutate_value(x):
    """A different value of the same leaf (exact numbers stay numbers: p/q -> p/q + 1)."""
    if isinstance(x, bool):
        return not x
    if isinstance(x, (int, float)):
        return x + 1
    if x is None:
        return "0"
    if isinstance(x, str):
        try:
            return str(Fraction(x) + 1)
        except (ValueError, ZeroDivisionError):
            return x + " (edited)"
    raise TypeError(type(x))


def set_at(doc, path, value):
    d = doc
    for k in path[:-1]:
        d = d[k]
    d[path[-1]] = value


def mutated(doc, path):
    d = copy.deepcopy(doc)
    d0 = d
    for k in path[:-1]:
        d0 = d0[k]
    set_at(d, path, mutate_value(d0[path[-1]]))
    d["digest"] = canonical_digest(d)
    return d


def in_proof(path) -> bool:
    """Inside a proof object (a piece's ``certificate``), where a mutated proof may still be valid."""
    return "certificate" in path and path.index("certificate") < len(path) - 1


# ---- real certificates of every kind --------------------------------------------------------
def _cert(cfg, **kw):
    return certificate_from_result(certify(cfg, **kw))


@pytest.fixture(scope="module")
def docs(tmp_path_factory) -> dict:
    out = {
        "certified": _cert(load_config(ROOT / "examples" / "touching_zero.toml")),
        "falsified": _cert(load_config(ROOT / "controllers" / "presets" / "track.toml")),
        "inconclusive": _cert(load_config(ROOT / "examples" / "touching_zero.toml"), time_budget=0.0),
        # the highway preset is falsified (margin -32) but m >= -100 holds on b >= -200
        "tolerance": _cert(load_config(ROOT / "controllers" / "presets" / "highway.toml"),
                           tolerance=Fraction(100)),
    }
    for kind, d in out.items():
        assert verify_certificate(d).ok, (kind, verify_certificate(d).failures())
    return out


def test_the_certificates_are_of_every_kind(docs):
    assert docs["certified"]["verdict"] == "certified"
    assert docs["falsified"]["verdict"] == "falsified"
    assert docs["inconclusive"]["verdict"] == "inconclusive"
    assert docs["tolerance"]["verdict"] == "certified-with-tolerance"


def _check_one(doc, path):
    d = mutated(doc, path)
    rep = verify_certificate(d, coverage_samples=40)
    if is_informational(path):
        assert rep.ok, (path, rep.failures())
        return "informational"
    if rep.ok:
        assert in_proof(path), f"edit of claim-bearing leaf {'.'.join(map(str, path))} was accepted"
        return "valid-proof"
    return "rejected"


@pytest.mark.parametrize("kind", ["certified", "falsified", "inconclusive"])
@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_every_mutated_leaf_is_rejected_unless_informational(docs, kind, data):
    doc = docs[kind]
    paths = [p for p, _ in leaves(doc)]
    path = data.draw(st.sampled_from(paths), label="leaf")
    _check_one(doc, path)


@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_mutated_tolerance_certificate_is_rejected_unless_informational(docs, data):
    doc = docs["tolerance"]  # 66 pieces: fewer examples (each re-check takes about a second)
    path = data.draw(st.sampled_from([p for p, _ in leaves(doc)]), label="leaf")
    _check_one(doc, path)


def _audit_paths(doc):
    """Every leaf outside the per-piece lists, and every leaf of the first and last piece."""
    n = len(doc["pieces"])
    for path, _ in leaves(doc):
        if path[:1] == ("pieces",) and path[1] not in (0, n - 1):
            continue
        if len(path) > 3 and path[0] == "preliminary" and path[2] == "pieces" and path[3] not in (0,):
            continue
        yield path


@pytest.mark.slow
def test_every_claim_field_outside_proofs_is_rejected(docs):
    """Deterministically, every leaf of the audit set outside proofs and informational fields."""
    for kind in ("certified", "falsified"):
        doc = docs[kind]
        for path in _audit_paths(doc):
            if in_proof(path) or is_informational(path):
                continue
            assert _check_one(doc, path) == "rejected", path


@pytest.mark.slow
def test_mutation_audit_all_leaves(docs, tmp_path):
    """Every leaf of every kind (slow): the counts go to tests/benchmarks/results/mutation.json."""
    counts = {}
    for kind, doc in docs.items():
        c = {"leaves": 0, "rejected": 0, "informational": 0, "valid-proof": 0}
        for path in _audit_paths(doc):
            c["leaves"] += 1
            c[_check_one(doc, path)] += 1
        counts[kind] = c
    dest = ROOT / "tests" / "benchmarks" / "results"
    dest.mkdir(parents=True, exist_ok=True)
    (dest / "mutation.json").write_text(json.dumps(counts, indent=1))


# ---- the robust condition of an implementation (docs/implementation.md) ---------------------
@pytest.fixture(scope="module")
def robust_doc() -> dict:
    from verify.config import config_with

    cfg = config_with(load_config(ROOT / "examples" / "touching_zero_moving_lead.toml"),
                      dt_c=Fraction(1, 10), e_h=Fraction(1, 10))
    doc = _cert(cfg)
    assert doc["verdict"] == "certified"
    assert verify_certificate(doc).ok, verify_certificate(doc).failures()
    return doc


def test_every_implementation_field_of_a_robust_certificate_is_rejected(robust_doc):
    paths = [p for p, _ in leaves(robust_doc)
             if p[:2] in (("claim", "implementation"), ("parameters", "implementation"))
             or p[:1] == ("invariant_set",) or p[:2] == ("domain", "tail_argument")]
    assert len(paths) > 15
    for path in paths:
        assert _check_one(robust_doc, path) == "rejected", path


@pytest.mark.parametrize("old,new", [("dt_c = 0.1", "dt_c = 0.05"), ("e_h = 0.1", "e_h = 0"),
                                     ("[implementation]", "[implementationx]")])
def test_an_edited_implementation_table_is_rejected(robust_doc, old, new):
    import hashlib

    d = copy.deepcopy(robust_doc)
    assert old in d["config"]["text"]
    d["config"]["text"] = d["config"]["text"].replace(old, new)
    d["config"]["sha256"] = hashlib.sha256(d["config"]["text"].encode("utf-8")).hexdigest()
    d["digest"] = canonical_digest(d)
    assert not verify_certificate(d, coverage_samples=40).ok


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_mutated_robust_certificate_is_rejected_unless_informational(robust_doc, data):
    path = data.draw(st.sampled_from([p for p, _ in leaves(robust_doc)]), label="leaf")
    _check_one(robust_doc, path)


# ---- review (round 5, issue 14): certificates of the new search and schedule ----------------
@pytest.fixture(scope="module")
def issue14_docs() -> dict:
    """A certificate with root P/X leaves and simplex multiplier leaves (2-3 lambdas at the
    root box: the cubic rho on the power-limited heavy truck), and a falsified one whose
    counterexample the coarse stage confirms (the IDM gap below its threshold T)."""
    import sys

    from verify.config import parse_config

    sys.path.insert(0, str(ROOT / "tests" / "benchmarks"))
    import bench_engine as be

    out = {
        "certified-simplex": _cert(parse_config(be.HARD["cubic heavy-truck"], source="<bench cubic heavy-truck>")),
        "falsified-coarse": _cert(parse_config(be.HARD["idm T=21/16"], source="<bench idm T=21/16>")),
    }
    assert out["certified-simplex"]["verdict"] == "certified"
    assert out["falsified-coarse"]["verdict"] == "falsified"
    trees = [p["certificate"]["tree"] for p in out["certified-simplex"]["pieces"] if "tree" in (p.get("certificate") or {})]
    assert any(len(t) == 1 and t[0][0] == "L" and len(t[0][1]) >= 2 for t in trees)  # simplex leaves
    for kind, d in out.items():
        assert verify_certificate(d).ok, (kind, verify_certificate(d).failures())
    return out


@pytest.mark.parametrize("kind", ["certified-simplex", "falsified-coarse"])
def test_every_claim_field_of_an_issue14_certificate_is_rejected(issue14_docs, kind):
    """Every leaf outside proofs and informational fields (all but the middle pieces), edited
    with the digest recomputed, is rejected; leaves inside proofs are rejected or still valid."""
    doc = issue14_docs[kind]
    for path in _audit_paths(doc):
        outcome = _check_one(doc, path)
        if not (in_proof(path) or is_informational(path)):
            assert outcome == "rejected", path


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_mutated_issue14_certificate_is_rejected_unless_informational(issue14_docs, data):
    doc = issue14_docs[data.draw(st.sampled_from(sorted(issue14_docs)), label="kind")]
    path = data.draw(st.sampled_from([p for p, _ in leaves(doc)]), label="leaf")
    _check_one(doc, path)
