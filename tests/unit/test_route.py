"""Routes: CSV loading and its error messages, slope estimation, the bundled synthetic routes."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from controllers.errors import RouteError, UnknownNameError
from controllers.route import MAX_GRADE, Route, load_route, write_route
from controllers.routes import ROUTE_NAMES, _generate, load_bundled_route, route_path


def write(tmp_path: Path, text: str, name: str = "r.csv") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


GOOD = """# a comment
s,elevation,v_max,v_min
0,100,20,2.5
10,100.5,20,2.5
# comments may appear between rows
20,101,15,2.5
"""


# ---------------------------------------------------------------------------- loading
def test_load_good_file(tmp_path: Path) -> None:
    r = load_route(write(tmp_path, GOOD))
    assert r.name == "r" and r.n_points == 3 and r.length == 20.0
    np.testing.assert_array_equal(r.s, [0, 10, 20])
    np.testing.assert_array_equal(r.v_max, [20, 20, 15])
    np.testing.assert_array_equal(r.v_min, [2.5, 2.5, 2.5])
    assert not r.s.flags.writeable  # frozen


def test_columns_any_order_and_v_min_optional(tmp_path: Path) -> None:
    r = load_route(write(tmp_path, " v_max , s ,elevation\n20, 0, 5\n18, 4, 6\n"))
    np.testing.assert_array_equal(r.s, [0, 4])
    np.testing.assert_array_equal(r.elevation, [5, 6])
    np.testing.assert_array_equal(r.v_min, [0, 0])  # no lower limit from the route


def test_write_route_round_trip(tmp_path: Path) -> None:
    r = load_bundled_route("track").sub_route(100, 200)
    back = load_route(write_route(r, tmp_path / "sub.csv", comments=("sub-route",)))
    for key in ("s", "elevation", "v_max", "v_min"):
        np.testing.assert_array_equal(getattr(back, key), getattr(r, key))
    assert back.s[0] == 0.0 and back.length == 100.0


BAD = [
    # (file text, substrings the message must contain)
    ("s,elevation\n0,1\n1,2\n", ["line 1", "missing required column", "v_max"]),
    ("s,elevation,v_max,vmin\n0,1,2,1\n1,2,3,1\n", ["line 1", "unknown column 'vmin'", "v_min"]),
    ("s,elevation,v_max,s\n0,1,2,1\n1,2,3,1\n", ["'s' appears twice"]),
    ("0,1,2\n1,2,3\n", ["line 1", "header"]),
    ("s,elevation,v_max\n0,1,20\n1,x,20\n", ["line 3", "elevation = 'x'", "must be a number"]),
    ("s,elevation,v_max\n0,1,20\n1,nan,20\n", ["line 3", "elevation = nan", "finite"]),
    ("s,elevation,v_max\n0,1,20\n1,2,inf\n", ["line 3", "v_max = inf", "finite"]),
    ("s,elevation,v_max\n0,1,20\n5,2,20\n5,3,20\n",
     ["line 4", "s = 5.0", "strictly increasing", "line 3"]),
    ("s,elevation,v_max\n0,1,20\n5,2,20\n4,3,20\n", ["line 4", "strictly increasing"]),
    ("s,elevation,v_max\n0,1,20\n1,2,0\n", ["line 3", "v_max = 0.0", "must be > 0"]),
    ("s,elevation,v_max,v_min\n0,1,20,-1\n1,2,20,1\n", ["line 2", "v_min = -1.0", ">= 0"]),
    ("s,elevation,v_max,v_min\n0,1,20,1\n1,2,20,25\n",
     ["line 3", "v_min = 25.0", "must be <= v_max = 20.0"]),
    ("s,elevation,v_max\n0,1,20\n1,2\n", ["line 3", "2 field(s)", "names 3"]),
    ("s,elevation,v_max\n0,1,20\n", ["1 data row(s)", "at least 2"]),
    ("# only a comment\n\n", ["empty route file", "header"]),
]


@pytest.mark.parametrize("text, needles", BAD)
def test_bad_files_name_file_line_column_value_rule(tmp_path: Path, text: str,
                                                    needles: list[str]) -> None:
    path = write(tmp_path, text, "bad.csv")
    with pytest.raises(RouteError) as info:
        load_route(path)
    msg = str(info.value)
    assert str(path) in msg, msg
    for needle in needles:
        assert needle in msg, f"{needle!r} not in {msg!r}"


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(RouteError, match="no such route file.*track, highway"):
        load_route(tmp_path / "nope.csv")


def test_route_error_is_a_value_error() -> None:
    assert issubclass(RouteError, ValueError)


@pytest.mark.parametrize("kw, needle", [
    (dict(s=[0, 1], elevation=[0], v_max=[1, 1]), "elevation has 1 points"),
    (dict(s=[0], elevation=[0], v_max=[1]), "at least 2"),
    (dict(s=[0, 0], elevation=[0, 0], v_max=[1, 1]), "strictly increasing"),
    (dict(s=[0, 1], elevation=[0, math.nan], v_max=[1, 1]), "finite"),
    (dict(s=[0, 1], elevation=[0, 0], v_max=[1, -1]), "v_max[1] = -1.0"),
    (dict(s=[0, 1], elevation=[0, 0], v_max=[1, 1], v_min=[2, 0]), "must be <= v_max"),
])
def test_route_constructor_validates(kw: dict, needle: str) -> None:
    with pytest.raises(RouteError) as info:
        Route(**kw)
    assert needle in str(info.value)


# ---------------------------------------------------------------------------- slope
def test_grade_of_a_line_is_exact() -> None:
    s = np.cumsum(np.r_[0, np.random.default_rng(1).uniform(1, 3, 60)])  # uneven spacing
    r = Route(s=s, elevation=7 + 0.03 * s, v_max=np.full(s.size, 10.0))
    for window in (0.0, 5.0, 20.0, 1e4):
        np.testing.assert_allclose(r.grade(window), 0.03, rtol=0, atol=1e-12)
    np.testing.assert_allclose(r.slope(), math.asin(0.03), atol=1e-12)


def test_grade_window_zero_is_central_differences() -> None:
    s = np.arange(0.0, 50.0, 2.5)
    e = np.sin(s / 7.0)
    g = Route(s=s, elevation=e, v_max=np.ones(s.size)).grade(0.0)
    np.testing.assert_allclose(g[1:-1], (e[2:] - e[:-2]) / 5.0, atol=1e-12)
    assert g[0] == pytest.approx((e[1] - e[0]) / 2.5)


def test_smoothing_removes_short_wavelength_noise() -> None:
    s = np.arange(0.0, 1000.0, 2.5)
    slope = 0.01 * np.sin(2 * np.pi * s / 400)  # the road
    e = np.cumsum(np.r_[0, slope[:-1]]) * 2.5 + 0.02 * np.sin(2 * np.pi * s / 10.0 + 0.3)
    r = Route(s=s, elevation=e, v_max=np.ones(s.size))
    err_raw = np.abs(r.grade(0.0) - slope)[10:-10].max()
    err_smooth = np.abs(r.grade(20.0) - slope)[10:-10].max()
    assert err_raw > 0.005 and err_smooth < 0.002


def test_too_steep_route_is_rejected() -> None:
    s = np.array([0.0, 10.0, 20.0])
    r = Route(s=s, elevation=[0.0, 4.0, 8.0], v_max=np.ones(3), name="steep")
    with pytest.raises(RouteError, match=r"grade dE/ds = 0.4 .*\|dE/ds\| <= 0.3.*metres"):
        r.slope()
    assert MAX_GRADE == 0.3


# ---------------------------------------------------------------------------- bundled routes
def test_bundled_names_and_unknown_name() -> None:
    assert ROUTE_NAMES == ("track", "highway")
    for name in ROUTE_NAMES:
        assert route_path(name).is_file()
    with pytest.raises(UnknownNameError, match="did you mean 'track'"):
        route_path("trak")


def test_track_shape() -> None:
    r = load_bundled_route("track")
    assert r.n_points == 1201 and r.length == 3000.0
    np.testing.assert_allclose(np.diff(r.s), 2.5)
    assert r.elevation[0] == r.elevation[-1]  # closed loop
    assert 5.0 < np.ptp(r.elevation) < 15.0  # modest elevation changes
    assert np.abs(r.grade()).max() < 0.04
    crest = r.s[np.argmax(r.elevation)]
    assert 1500 < crest < 2000  # climb first, then roll back down (fig:NPG_PCC)
    v_straight = r.v_max.max()
    for turn in (420.0, 1010.0, 2180.0, 2690.0):  # sharp turns: lower v_max
        assert r.v_max[np.searchsorted(r.s, turn)] < 0.7 * v_straight
    assert r.v_max[np.searchsorted(r.s, 1500.0)] < v_straight  # rough middle section
    np.testing.assert_array_equal(r.v_min, 2.5)


def test_highway_shape() -> None:
    r = load_bundled_route("highway")
    assert r.length == 15600.0  # the paper's finish times are drivable (controllers/routes/_generate.py)
    np.testing.assert_allclose(np.diff(r.s), 10.0)
    np.testing.assert_array_equal(r.v_max, 32.0)
    np.testing.assert_array_equal(r.v_min, 25.0)
    # two significant hills: local maxima of the (km-smoothed) elevation rising > 10 m
    k = 101
    e = np.convolve(r.elevation, np.ones(k) / k, mode="same")[k:-k]
    peaks = [i for i in range(1, e.size - 1) if e[i] >= e[i - 1] and e[i] > e[i + 1]]
    big = [i for i in peaks if e[i] - min(e[max(0, i - 300):i + 300]) > 10.0]
    assert len(big) == 2
    assert np.abs(r.grade()).max() < 0.03


def test_generator_is_deterministic(tmp_path: Path) -> None:
    for name, make in (("track", _generate.track), ("highway", _generate.highway)):
        fresh = _generate.write(name, make(), directory=tmp_path)
        assert fresh.read_bytes() == route_path(name).read_bytes(), name
        assert "SYNTHETIC" in fresh.read_text().splitlines()[0]
