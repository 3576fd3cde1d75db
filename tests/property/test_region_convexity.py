"""Convexity of the certified gain region (docs/regions.md#convexity), as a property.

Random convex combinations of engine-certified gains are certified by the engine too; and
random gains beyond a cut fail exactly at the cut's state.
"""

from __future__ import annotations

import functools
from fractions import Fraction as F

from hypothesis import given, settings, strategies as st

from verify.config import parse_config
from verify.engine import Verdict, certify
from verify.falsifier import exact_margin
from tests.configs import molnar_text
from verify.regions import compute_region, gains_config

BOX = ((F(0), F(6, 5)), (F(0), F(6, 5)))


@functools.lru_cache(maxsize=None)
def _region(T: str):
    cfg = parse_config(molnar_text(T=T, gamma="2"), source="molnar")
    return compute_region(cfg, ("alpha", "beta"), BOX, time_budget=60, workers=1)


_weights = st.lists(st.integers(0, 20), min_size=3, max_size=3).filter(lambda w: sum(w) > 0)


@settings(max_examples=6, deadline=None)
@given(T=st.sampled_from(['"5/3"', "1"]), w=_weights)
def test_convex_combinations_of_certified_gains_are_certified(T, w):
    r = _region(T)
    verts = [vx.point for vx in r.vertices]
    ws = [F(x) for x in (w + [0] * len(verts))[: len(verts)]]
    if sum(ws) == 0:
        ws[0] = F(1)
    total = sum(ws)
    z = (sum(x * p[0] for x, p in zip(ws, verts)) / total, sum(x * p[1] for x, p in zip(ws, verts)) / total)
    res = certify(gains_config(r.config, r.axes, z), time_budget=30, falsify_first=False)
    assert res.verdict is Verdict.CERTIFIED, (z, res.verdict, res.counterexample)


@settings(max_examples=25, deadline=None)
@given(T=st.sampled_from(['"5/3"', "1"]), i=st.integers(0, 10**6), x=st.integers(0, 600), y=st.integers(0, 600))
def test_gains_beyond_a_cut_fail_at_its_state(T, i, x, y):
    r = _region(T)
    ct = r.cuts[i % len(r.cuts)]
    z = (F(x, 500), F(y, 500))
    if ct.normal[0] * z[0] + ct.normal[1] * z[1] <= ct.bound:
        return
    assert exact_margin(gains_config(r.config, r.axes, z), *ct.state).margin < 0
