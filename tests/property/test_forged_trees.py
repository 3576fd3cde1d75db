"""Forged Bernstein trees (verify/bernstein.py ``check_tree``, integer multiplier leaves) are
rejected by ``verify_certificate``, the digest recomputed so that only the proof is wrong.

A tree is a preorder of bisections ``["S", axis]`` (left half first) and leaves: its boxes are
implied by the splits, so a child box outside its parent, overlapping children or a missing
child cannot be written; what can be written is a truncated preorder (a missing child), extra
nodes, a leaf decision that is false on its box (a multiplier that works only in floats, a
negative or huge one, an ``X`` on a constraint that is not negative), and a degenerate tree
(far deeper than any search makes, which must be a clear rejection, not a crash).
"""

from __future__ import annotations

import copy
import functools
from fractions import Fraction as F

import pytest
from hypothesis import given, settings, strategies as st

from verify.bernstein import bernstein_int, check_tree, tree_from_json
from verify.certificate import canonical_digest, certificate_from_result
from verify.checker import verify_certificate
from verify.config import load_config
from verify.engine import certify
from verify.pieces import build_pieces
from verify.recheck import unit_polys


@functools.lru_cache(maxsize=None)
def _doc(name: str, tolerance: str | None = None):
    res = certify(load_config(name), tolerance=None if tolerance is None else F(tolerance))
    return certificate_from_result(res)


def _forge(doc, i, tree):
    d = copy.deepcopy(doc)
    d["pieces"][i]["certificate"]["tree"] = tree
    d["digest"] = canonical_digest(d)
    return d


def _rejected(d) -> bool:
    rep = verify_certificate(d)
    names = {n for n, _ in rep.failures()}
    # the proof is what fails (or the file's structure, for a tree the schema already refuses)
    return not rep.ok and bool(names & {"piece-certificates", "schema"})


def _pieces(name):
    return {pc.id: pc for pc in build_pieces(load_config(name)).pieces}


def test_the_base_certificate_is_valid():
    doc = _doc("touching_zero")
    assert doc["verdict"] == "certified"
    assert verify_certificate(doc).ok


def _single_multiplier_leaves(name):
    doc = _doc(name)
    pcs = _pieces(name)
    out = []
    for i, st_ in enumerate(doc["pieces"]):
        tree = st_["certificate"]["tree"]
        if len(tree) == 1 and isinstance(tree[0], list) and tree[0][0] == "L" and len(tree[0][1]) == 1:
            out.append((i, pcs[st_["id"]], tree[0][1][0][0]))
    return doc, out


def _lambda_max(piece, j) -> F:
    """The largest exact lambda with P - lambda S_p/S_j G_j >= 0 coefficientwise at the root."""
    up, ugs = unit_polys(piece)
    P, G = bernstein_int(up), bernstein_int(ugs[j])
    mu = min(F(int(pk), int(gk)) for pk, gk in zip(P.flat, G.flat) if gk > 0)
    return mu * ugs[j].scale / up.scale, P, G, up.scale / ugs[j].scale


def test_a_multiplier_that_works_only_in_floats_is_rejected():
    doc, leaves = _single_multiplier_leaves("touching_zero")
    assert leaves
    float_only = 0
    for i, pc, j in leaves:
        lam, P, G, ratio = _lambda_max(pc, j)
        assert lam >= 0
        # the exact supremum itself is a valid leaf ...
        assert not _rejected(_forge(doc, i, [["L", [[j, f"{lam.numerator}/{lam.denominator}"]]]]))
        # ... a hair above it is not, although the float check of the same leaf passes
        bad = lam + max(lam, F(1)) / 10**30
        mu = float(bad * ratio)
        if min(float(int(pk)) - mu * float(int(gk)) for pk, gk in zip(P.flat, G.flat)) >= 0:
            float_only += 1
        assert _rejected(_forge(doc, i, [["L", [[j, f"{bad.numerator}/{bad.denominator}"]]]])), pc.id
    assert float_only, "no leaf whose forged multiplier passes in floats: the test is not adversarial"


@pytest.mark.parametrize("text", ["-1/2", "-0", "-1e-30", "1" + "0" * 400, "1/" + "9" * 400])
def test_negative_or_huge_multipliers(text):
    doc, leaves = _single_multiplier_leaves("touching_zero")
    i, pc, j = leaves[0]
    d = _forge(doc, i, [["L", [[j, text]]]])
    if text == "-0":  # minus zero is zero: the leaf is then "p >= 0 coefficientwise"
        up, _ = unit_polys(pc)
        assert _rejected(d) == (min(bernstein_int(up).flat) < 0)
        return
    if text.startswith("1/"):  # a tiny multiplier is valid exactly when p alone is
        up, _ = unit_polys(pc)
        assert _rejected(d) == (min(bernstein_int(up).flat) < 0)
        return
    assert _rejected(d)


@pytest.mark.parametrize("tree", [
    ["P"],                                  # p itself has a negative coefficient somewhere
    [["S", 0], "P"],                        # truncated preorder: a child missing
    [["S", 0], "P", "P", "P"],              # extra nodes after the root's subtree
    [["S", 3], "P", "P"],                   # split axis out of range
    [["S", -1], "P", "P"],
    [["X", 99]],                            # constraint index out of range
    [["L", [[99, "1"]]]],
    [["L", [[0, 1]]]],                      # a multiplier that is not an exact string
    [["L", [[0, "nan"]]]],
    [["L", [[0, "inf"]]]],
    [["L", [[0, "1/0"]]]],
    [],
    "P",
    [["Q", 0]],
])
def test_malformed_or_false_trees_are_rejected(tree):
    doc = _doc("touching_zero")
    pcs = _pieces("touching_zero")
    # a piece whose p is not coefficientwise >= 0 on its box (so "P" is false there)
    for i, st_ in enumerate(doc["pieces"]):
        up, _ = unit_polys(pcs[st_["id"]])
        if min(bernstein_int(up).flat) < 0 and len(pcs[st_["id"]].variables) == 3:
            break
    else:
        pytest.fail("no piece with a negative Bernstein coefficient")
    assert _rejected(_forge(doc, i, tree))


def test_x_on_a_constraint_that_is_not_negative_is_rejected():
    doc = _doc("touching_zero")
    pcs = _pieces("touching_zero")
    n = 0
    for i, st_ in enumerate(doc["pieces"]):
        pc = pcs[st_["id"]]
        _, ugs = unit_polys(pc)
        for k, g in enumerate(ugs):
            if max(bernstein_int(g).flat) >= 0:
                # g may still be negative on the whole box (a loose enclosure); only the exact
                # check decides, and it must say no when the enclosure does not show g < 0
                assert _rejected(_forge(doc, i, [["X", k]])), (pc.id, k)
                n += 1
    assert n


@settings(max_examples=40, deadline=None)
@given(data=st.data())
def test_swapped_or_relabelled_subtrees_are_rejected_unless_exactly_valid(data):
    # a random edit of a split tree: swap two subtrees' leaves, change a split axis, or scale a
    # multiplier; the checker's answer must be exactly the answer of check_tree (which is the
    # independent definition: every leaf decision re-derived on its implied box)
    doc = _doc("touching_zero")
    pcs = _pieces("touching_zero")
    split = [i for i, s in enumerate(doc["pieces"]) if len(s["certificate"]["tree"]) > 1]
    assert split
    i = data.draw(st.sampled_from(split))
    pc = pcs[doc["pieces"][i]["id"]]
    tree = copy.deepcopy(doc["pieces"][i]["certificate"]["tree"])
    kind = data.draw(st.sampled_from(["swap", "axis", "scale"]))
    leaves = [k for k, x in enumerate(tree) if not (isinstance(x, list) and x[0] == "S")]
    splits = [k for k, x in enumerate(tree) if isinstance(x, list) and x[0] == "S"]
    if kind == "swap" and len(leaves) >= 2:
        a, b = data.draw(st.sampled_from(leaves)), data.draw(st.sampled_from(leaves))
        tree[a], tree[b] = tree[b], tree[a]
    elif kind == "axis":
        k = data.draw(st.sampled_from(splits))
        tree[k] = ["S", data.draw(st.integers(0, len(pc.variables) - 1))]
    else:
        ls = [k for k in leaves if isinstance(tree[k], list) and tree[k][0] == "L" and tree[k][1]]
        if not ls:
            return
        k = data.draw(st.sampled_from(ls))
        m = data.draw(st.integers(0, len(tree[k][1]) - 1))
        lam = F(tree[k][1][m][1]) * F(data.draw(st.integers(0, 40)), 20)
        tree[k][1][m][1] = f"{lam.numerator}/{lam.denominator}"
    up, ugs = unit_polys(pc)
    try:
        check_tree(tree_from_json(tree, len(pc.variables), len(pc.constraints)), up, ugs)
        valid = True
    except Exception:  # noqa: BLE001 - any rejection
        valid = False
    d = _forge(doc, i, tree)
    assert _rejected(d) == (not valid)
    if not valid:
        assert not verify_certificate(d).ok


def test_an_edited_piece_box_is_rejected():
    # the boxes are re-derived from the configuration, never read from the file: a zero-width
    # or shifted box in the file is a claim-field difference
    doc = _doc("touching_zero")
    for box in ([["0", "0"], None], [["-1", "3"], None]):
        d = copy.deepcopy(doc)
        st_ = d["pieces"][0]
        if "box" not in st_:
            pytest.skip("the piece entries do not list their box")
        st_["box"][0] = box[0]
        d["digest"] = canonical_digest(d)
        assert not verify_certificate(d).ok


def test_a_degenerate_deep_tree_is_a_clear_rejection():
    doc = _doc("touching_zero")
    n = 3000
    d = _forge(doc, 1, [["S", 0]] * n + ["P"] * (n + 1))
    rep = verify_certificate(d)  # must not raise
    assert not rep.ok
    assert any("deep" in m for _, m in rep.failures())


# JSON true/false pass isinstance(x, int): they were read as indices 1/0 (a VALID file no tool writes)
@pytest.mark.parametrize("tree", [[["S", True], "P", "P"], [["X", False]], [["L", [[True, "1/2"]]]]])
def test_booleans_are_not_indices(tree):
    with pytest.raises(Exception) as err:
        tree_from_json(tree, 3, 6)
    assert "bernstein tree node" in str(err.value)
