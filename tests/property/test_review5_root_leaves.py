"""Review (round 5, issue 14): the root leaves the new search writes are exactly what they claim.

The Bernstein search now decides the root box in exact integers (``P`` / ``X i`` leaves) and
finds several multipliers at the root with a float simplex (``L`` leaves with 2-3 lambdas). The
exact checker (``check_tree``) is unchanged; these tests judge its root-leaf decisions against an
independent computation of the Bernstein coefficients (the power-to-Bernstein formula in
``Fraction`` arithmetic, no code of verify/bernstein.py), on the certificates of the benchmark
instances where the simplex leaves appear, and edit the multipliers of those leaves: the checker
accepts exactly the edits the independent computation says are valid, and ``verify-certificate``
rejects a forged one with the digest recomputed.
"""

from __future__ import annotations

import copy
import functools
import itertools
import sys
from fractions import Fraction as F
from math import comb
from pathlib import Path

import pytest
from hypothesis import given, settings, strategies as st

from verify.bernstein import check_tree, tree_from_json
from verify.certificate import canonical_digest, certificate_from_result
from verify.checker import verify_certificate
from verify.config import parse_config
from verify.engine import certify
from controllers.errors import CertificateError
from verify.pieces import build_pieces
from verify.recheck import unit_polys

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
import bench_engine as be  # noqa: E402

#: benchmark instances whose certificates hold root leaves with 2 and 3 multipliers
NAMES = ("cubic heavy-truck", "cubic")


@functools.lru_cache(maxsize=None)
def _case(name: str):
    cfg = parse_config(be.HARD[name], source=f"<bench {name}>")
    doc = certificate_from_result(certify(cfg))
    assert doc["verdict"] == "certified"
    pieces = {pc.id: pc for pc in build_pieces(cfg).pieces}
    return doc, pieces


def _bernstein_reference(up) -> dict[tuple[int, ...], F]:
    """Bernstein coefficients of ``coeffs`` (power basis on the unit cube), by the textbook
    formula ``b_I = sum_{J <= I} prod_k C(I_k, J_k) / C(n_k, J_k) a_J``: exact, independent."""
    a = up.coeffs
    shape = a.shape
    out = {}
    for I in itertools.product(*(range(s) for s in shape)):
        tot = F(0)
        for J in itertools.product(*(range(i + 1) for i in I)):
            c = int(a[J])
            if c:
                w = F(1)
                for ik, jk, nk in zip(I, J, shape):
                    w *= F(comb(ik, jk), comb(nk - 1, jk))
                tot += w * c
        out[I] = tot
    return out


def _root_valid(leaf, up, ugs) -> bool:
    """Is the root leaf (certificate JSON) true on the whole box, independently computed?"""
    P = _bernstein_reference(up)
    if leaf == "P":
        return min(P.values()) >= 0
    if leaf[0] == "X":
        return max(_bernstein_reference(ugs[leaf[1]]).values()) < 0
    lams = [(j, F(x)) for j, x in leaf[1]]
    if any(lam < 0 for _, lam in lams):
        return False
    # p - sum lambda_j g_j with p = coeffs_p / S_p, g_j = coeffs_j / S_j
    Gs = {j: _bernstein_reference(ugs[j]) for j, _ in lams}
    return all(P[I] / up.scale - sum(lam * Gs[j][I] / ugs[j].scale for j, lam in lams) >= 0 for I in P)


def _accepts(leaf, piece, up, ugs) -> bool:
    try:
        check_tree(tree_from_json([leaf], len(piece.variables), len(piece.constraints)), up, ugs)
    except CertificateError:
        return False
    return True


def _root_leaves(name, kinds):
    doc, pieces = _case(name)
    out = []
    for i, st_ in enumerate(doc["pieces"]):
        tree = (st_.get("certificate") or {}).get("tree")
        if tree is None or len(tree) != 1:
            continue
        leaf = tree[0]
        kind = "P" if leaf == "P" else leaf[0] + (str(len(leaf[1])) if leaf[0] == "L" else "")
        if kind in kinds:
            out.append((i, leaf, pieces[st_["id"]]))
    return doc, out


@pytest.mark.parametrize("name", NAMES)
def test_every_root_leaf_of_the_new_search_is_independently_true(name):
    doc, leaves = _root_leaves(name, {"P", "X", "L1", "L2", "L3"})
    kinds = {("P" if lf == "P" else lf[0] + (str(len(lf[1])) if lf[0] == "L" else "")) for _, lf, _ in leaves}
    assert {"P", "X"} <= kinds and kinds & {"L2", "L3"}, kinds  # the new leaf kinds are exercised
    for _, leaf, piece in leaves:
        up, ugs = unit_polys(piece)
        assert _root_valid(leaf, up, ugs), (piece.id, leaf)


@pytest.mark.parametrize("name", NAMES)
def test_swapped_root_decisions_are_judged_like_the_reference(name):
    # a P root turned into X j (any j) or an X/L root turned into P: accepted iff true
    doc, leaves = _root_leaves(name, {"P", "X", "L1", "L2", "L3"})
    for _, leaf, piece in leaves:
        up, ugs = unit_polys(piece)
        forged = ["P"] + [["X", j] for j in range(len(piece.constraints))]
        for f in forged:
            assert _accepts(f, piece, up, ugs) == _root_valid(f, up, ugs), (piece.id, leaf, f)


_FACTORS = [F(0), F(1, 2), F(2), F(1) - F(1, 10**6), F(1) + F(1, 10**6), F(-1)]


@settings(max_examples=60, deadline=None)
@given(data=st.data())
def test_edited_simplex_multipliers_are_accepted_exactly_when_valid(data):
    name = data.draw(st.sampled_from(NAMES))
    doc, leaves = _root_leaves(name, {"L2", "L3"})
    i, leaf, piece = data.draw(st.sampled_from(leaves))
    up, ugs = unit_polys(piece)
    lams = [[j, F(x)] for j, x in leaf[1]]
    k = data.draw(st.integers(0, len(lams) - 1))
    how = data.draw(st.sampled_from(["scale", "shift", "move", "drop"]))
    if how == "scale":
        lams[k][1] *= data.draw(st.sampled_from(_FACTORS))
    elif how == "shift":
        lams[k][1] += F(data.draw(st.integers(-3, 3)), 10 ** data.draw(st.integers(0, 12)))
    elif how == "move":  # the multiplier put on another constraint
        lams[k][0] = data.draw(st.integers(0, len(piece.constraints) - 1))
        if len({j for j, _ in lams}) != len(lams):
            return
    else:
        del lams[k]
        if not lams:
            return
    forged = ["L", [[j, str(lam)] for j, lam in lams]]
    assert _accepts(forged, piece, up, ugs) == _root_valid(forged, up, ugs), (piece.id, leaf, forged)


@pytest.mark.parametrize("name", NAMES)
def test_a_forged_simplex_leaf_fails_verify_certificate(name):
    doc, leaves = _root_leaves(name, {"L2", "L3"})
    i, leaf, piece = leaves[0]
    up, ugs = unit_polys(piece)
    # drop the largest multiplier: with several constraints active at the optimum, the rest
    # alone no longer works (the reference decides, so the test cannot pass vacuously)
    lams = sorted(leaf[1], key=lambda jl: F(jl[1]))[:-1]
    forged = ["L", lams] if lams else "P"
    assert not _root_valid(forged, up, ugs)
    d = copy.deepcopy(doc)
    d["pieces"][i]["certificate"]["tree"] = [forged]
    d["digest"] = canonical_digest(d)
    rep = verify_certificate(d)
    assert not rep.ok and "piece-certificates" in {n for n, _ in rep.failures()}
    assert verify_certificate(doc).ok
