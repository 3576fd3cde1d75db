"""The robust claim's collision words (verify.robust.collision_words): ``{b >= -eta} ∩ D`` is
said collision-free when ``rho >= eta`` on D. The words must be true, the checker must reject a
certificate whose eta, tolerance, rho or words were edited (digest recomputed), and they must
say "collision-free" exactly when ``min_D rho >= eta``.
"""

from __future__ import annotations

import copy
import functools
import hashlib
from fractions import Fraction as F

import pytest
from hypothesis import given, settings, strategies as st

from verify.certificate import canonical_digest, certificate_from_result
from verify.checker import verify_certificate
from verify.config import config_with, load_config
from verify.engine import Verdict, certify
from verify.pieces import rho_bounds
from verify.robust import collision_words

#: touching_zero_moving_lead with e_h = 1 m fails (R) exactly and holds with a tolerance;
#: rho = 2 + 9/4 v on D (v in [0, 32], v1 in [2, 32], |v - v1| <= 2), so min_D rho = 2 m
#: exactly (v = 0, v1 = 2), gamma = 1/2: eta = eps / gamma = 2 eps
RHO_MIN = F(2)


@functools.lru_cache(maxsize=None)
def _cfg():
    return config_with(load_config("touching_zero_moving_lead"), dt_c=F(1, 10), e_h=F(1))


@functools.lru_cache(maxsize=None)
def _doc(eps: F):
    res = certify(_cfg(), tolerance=eps, time_budget=60)
    assert res.verdict is Verdict.CERTIFIED_WITH_TOLERANCE, res.verdict
    return certificate_from_result(res)


def _words(doc) -> str:
    return doc["invariant_set"] if isinstance(doc["invariant_set"], str) else str(doc["invariant_set"])


@given(rho_min=st.fractions(-10, 10, max_denominator=50), eta=st.fractions(0, 10, max_denominator=50))
def test_the_words_are_the_inequality(rho_min, eta):
    w = collision_words(rho_min, eta)
    assert w.startswith("collision-free") == (rho_min >= eta)
    assert w.startswith("collisions are NOT excluded") == (rho_min < eta)


def test_the_domain_minimum_of_rho_is_the_bound_used():
    lo, _ = rho_bounds(_cfg())
    assert lo == RHO_MIN == _cfg().rho.exact(F(0), F(2))[0]


@pytest.mark.parametrize("eps,free", [(F(1), True), (F(1001, 1000), False), (F(999, 1000), True)])
def test_collision_free_exactly_when_rho_reaches_eta(eps, free):
    # eta = 2 eps: exactly min_D rho at eps = 1 (h = rho + b >= rho - eta >= 0 holds, with
    # equality at v = 0, v1 = 2, b = -eta), just above it at eps = 1001/1000 (then the state
    # v = 0, v1 = 2, b = -eta of the set has h = 2 - 2002/1000 < 0: a collision state)
    doc = _doc(eps)
    eta = eps / _cfg().gamma
    words = _words(doc)
    assert ("collision-free" in words) == free, words
    assert ("collisions are NOT excluded" in words) == (not free), words
    assert (RHO_MIN >= eta) == free
    if not free:  # the words are right: a state of {b >= -eta} ∩ D with h < 0
        assert RHO_MIN - eta < 0
    assert verify_certificate(doc, coverage_samples=40).ok


def _rejected(d) -> bool:
    return not verify_certificate(d, coverage_samples=40).ok


def test_swapped_words_are_rejected():
    a, b = _doc(F(1)), _doc(F(1001, 1000))
    d = copy.deepcopy(b)
    d["invariant_set"] = a["invariant_set"]  # "collision-free" for eta = 2002/1000 > min rho
    d["digest"] = canonical_digest(d)
    assert _rejected(d)
    for path in (("claim", "set"), ("claim", "implementation", "invariant_set")):
        node_a, dst = a, copy.deepcopy(b)
        node_d = dst
        try:
            for k in path[:-1]:
                node_a, node_d = node_a[k], node_d[k]
            node_d[path[-1]] = node_a[path[-1]]
        except (KeyError, TypeError):
            pytest.fail(f"the certificate has no {'.'.join(path)}")
        assert node_a[path[-1]] != b_value(b, path)
        dst["digest"] = canonical_digest(dst)
        assert _rejected(dst), path


def b_value(doc, path):
    for k in path:
        doc = doc[k]
    return doc


@pytest.mark.parametrize("tol", ["1001/1000", "999/1000", "2", "1/2"])
def test_an_edited_tolerance_is_rejected(tol):
    d = copy.deepcopy(_doc(F(1)))
    d["tolerance"] = tol
    for st_ in d["pieces"]:
        if st_.get("tolerance") is not None:
            st_["tolerance"] = tol
    d["digest"] = canonical_digest(d)
    assert _rejected(d)


@pytest.mark.parametrize("old,new", [("d0 = 2\n", "d0 = 1.9\n"), ("d0 = 2\n", "d0 = 2.1\n"), ("v1 = [2, 32]", "v1 = [1, 32]"),
                                     ("gamma = 0.5", "gamma = 0.4")])
def test_an_edited_rho_domain_or_gamma_is_rejected(old, new):
    d = copy.deepcopy(_doc(F(1)))
    assert old in d["config"]["text"], d["config"]["text"]
    d["config"]["text"] = d["config"]["text"].replace(old, new, 1)
    d["config"]["sha256"] = hashlib.sha256(d["config"]["text"].encode("utf-8")).hexdigest()
    d["digest"] = canonical_digest(d)
    assert _rejected(d)


@pytest.mark.xfail(strict=True, reason="finding (low): rho_bounds is one Bernstein enclosure of the whole "
                   "domain box, so for a rho with an interior minimum its lower bound is below min_D rho and "
                   "the words say 'collisions are NOT excluded: rho may be <bound> m < eta' although "
                   "rho >= eta on D")
def test_the_words_use_the_true_minimum_for_an_interior_minimum():
    import rho_models

    rho = rho_models.make_rho_model("expression", {"formula": "d0 + (v - 16)**2/100", "params": {"d0": 2}})
    cfg = config_with(load_config("touching_zero_moving_lead"), rho=rho)
    lo, _ = rho_bounds(cfg)
    # min over D is d0 = 2 (v = 16): eta = 2 makes {b >= -2} ∩ D collision-free
    assert collision_words(lo, F(2)).startswith("collision-free"), (lo, collision_words(lo, F(2)))
