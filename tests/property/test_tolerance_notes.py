"""What ``certify --tolerance eps`` says about the tolerance claim is never false.

For any eps the result is exactly one of: certified-with-tolerance (no note), a note
"refuted" whose stated margin is an exact margin below -eps (re-evaluated here from the
stated state), or a note "undecided" (then no piece set of the inflated set was proven).
molnar_tolerance's least margin is -1/10 at b = 0, so eps on both sides of 1/10 and of the
value where the inflated set is certified are drawn.
"""

from __future__ import annotations

import re
from fractions import Fraction as F

from hypothesis import given, settings, strategies as st

from verify.config import load_config
from verify.engine import Verdict, certify
from verify.margin import exact_margin

CFG = load_config("molnar_tolerance")
_REFUTED = re.compile(r"refuted, (?:the counterexample's )?exact margin (-?\d+(?:/\d+)?) < -(\S+?)(?: at h = (\S+), "
                      r"v = (\S+), v1 = (\S+),|$)")


@settings(max_examples=min(25, settings.default.max_examples), deadline=None)
@given(eps=st.fractions(F(1, 1000), F(2)).map(lambda x: x.limit_denominator(1000)))
def test_tolerance_words_are_true(eps):
    res = certify(CFG, tolerance=eps, time_budget=30)
    notes = [n for n in res.notes if n.startswith("the claim under tolerance ")]
    if res.verdict is Verdict.CERTIFIED_WITH_TOLERANCE:
        assert not notes and res.tolerance == eps
        return
    assert res.verdict is Verdict.FALSIFIED and res.counterexample is not None
    assert res.counterexample.margin < 0  # the exact claim fails
    assert len(notes) == 1, res.notes
    note = notes[0]
    assert note.startswith(f"the claim under tolerance {eps}: ")
    if ": undecided" in note:
        return
    m = _REFUTED.search(note)
    assert m, note
    margin = F(m.group(1))
    assert margin < -eps and F(m.group(2)) == eps
    if m.group(3) is None:  # the counterexample itself
        assert margin == res.counterexample.margin
    else:  # a state of the inflated set: re-evaluate its margin exactly at both a1 ends
        h, v, v1 = (F(m.group(i)) for i in (3, 4, 5))
        cxs = [exact_margin(CFG, h, v, v1, a1) for a1 in CFG.domain.a1]
        assert margin in [cx.margin for cx in cxs if cx is not None], (note, cxs)
