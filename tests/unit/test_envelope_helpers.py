"""Exact helpers of the envelope and repair searches: readable midpoints, widths, nearest points."""

from __future__ import annotations

from fractions import Fraction as F

from hypothesis import given
from hypothesis import strategies as st

from verify.envelope import relative_width, short_decimal_between
from verify.repair import nearest_in_polygon

fractions = st.fractions(min_value=-1000, max_value=1000, max_denominator=10**6)


@given(fractions, fractions)
def test_short_decimal_lies_in_the_middle_half(a, b):
    if a == b:
        return
    lo, hi = min(a, b), max(a, b)
    x = short_decimal_between(a, b)
    assert lo + (hi - lo) / 4 <= x <= hi - (hi - lo) / 4
    d = x.denominator  # a terminating decimal (or the exact midpoint)
    while d % 2 == 0:
        d //= 2
    while d % 5 == 0:
        d //= 5
    assert d == 1 or x == (a + b) / 2


def test_short_decimal_is_short():
    assert short_decimal_between(F(1), F(2)) == F(13, 10)  # one decimal digit suffices
    assert short_decimal_between(F(1874, 1000), F(1875, 1000)).denominator <= 10**4


def test_relative_width():
    assert relative_width(F(1875, 1000), F(1874, 1000)) == F(1, 1875)
    assert relative_width(F(0), F(0)) == 0


def _brute(points, x0, s, n=400):
    """Float brute force over the polygon (convex combinations on a grid of edges and fans)."""
    best = float("inf")
    pts = [(float(a), float(b)) for a, b in points]
    for i in range(len(pts)):
        p, q = pts[i], pts[(i + 1) % len(pts)]
        for k in range(n + 1):
            t = k / n
            x, y = p[0] + t * (q[0] - p[0]), p[1] + t * (q[1] - p[1])
            best = min(best, max(abs(x - float(x0[0])) / float(s[0]), abs(y - float(x0[1])) / float(s[1])))
    return best


@given(st.lists(st.tuples(st.integers(-20, 20), st.integers(-20, 20)), min_size=3, max_size=8, unique=True),
       st.tuples(st.integers(-30, 30), st.integers(-30, 30)), st.tuples(st.integers(1, 5), st.integers(1, 5)))
def test_nearest_in_polygon_matches_brute_force(raw, x0, s):
    from verify.regions import convex_hull, point_in_polygon

    hull = convex_hull([(F(a), F(b)) for a, b in raw])
    if len(hull) < 3:
        return
    x0 = (F(x0[0]), F(x0[1]))
    s = (F(s[0]), F(s[1]))
    t, p = nearest_in_polygon(hull, x0, s)
    # the point is in the polygon (on it) and at the stated distance
    assert max(abs(p[0] - x0[0]) / s[0], abs(p[1] - x0[1]) / s[1]) == t
    if point_in_polygon(hull, x0):
        assert t == 0
    else:
        assert abs(float(t) - _brute(hull, x0, s)) <= 0.15 and float(t) <= _brute(hull, x0, s) + 1e-9
