"""Certified gain regions end to end: Molnar's closed form, cuts, certificates, CLI."""

from __future__ import annotations

import copy
import functools
import json
import random
from fractions import Fraction as F
from pathlib import Path

import pytest
from click.testing import CliRunner

from verify.certificate import canonical_digest
from verify.cli import cli
from verify.config import config_with, load_config, parse_config
from verify.falsifier import exact_margin
from verify.region_certificate import region_certificate, verify_region_certificate
from tests.configs import molnar_text
from verify.regions import (
    RegionStatus,
    compute_region,
    convex_hull,
    gains_config,
    molnar_chart_region,
    molnar_closed_form_region,
    point_in_polygon,
    polygon_area,
    state_cuts,
)

ROOT = Path(__file__).resolve().parents[2]
TOUCHING_ZERO = ROOT / "examples" / "touching_zero.toml"
TRACK = ROOT / "controllers" / "presets" / "track.toml"
BOX = ((F(0), F(6, 5)), (F(0), F(6, 5)))




@functools.lru_cache(maxsize=None)
def molnar_region(T: str = '"5/3"', gamma: str = "5"):
    cfg = parse_config(molnar_text(T, gamma), source="molnar")
    return compute_region(cfg, ("alpha", "beta"), BOX, time_budget=60, workers=1)


@pytest.mark.parametrize("T", ['"5/3"', "1"], ids=["kappaT=1", "kappaT=0.6"])
def test_molnar_closed_form_region(T):
    """docs/regions.md#the-closed-form-chart: the inner polygon covers >= 98 % of the closed-form region and no
    vertex lies outside it; every vertex is engine-certified; inner lies in outer."""
    r = molnar_region(T)
    assert r.status is RegionStatus.NONEMPTY
    exact = molnar_closed_form_region(r.config, BOX)
    assert polygon_area(r.inner) >= F(98, 100) * polygon_area(exact)
    for p in r.inner:
        assert point_in_polygon(exact, p), f"certified vertex {p} outside the closed-form region"
    for vx in r.vertices:
        assert vx.certificate["verdict"] == "certified" and vx.method == "engine"
    for ct in r.cuts:
        assert all(ct.normal[0] * p[0] + ct.normal[1] * p[1] <= ct.bound for p in r.inner)
    assert r.tightness >= F(98, 100)


def test_exact_region_exceeds_molnar_chart_when_kappa_T_below_one():
    """kappa T = 0.6 < 1: the certified region strictly contains the sufficient chart
    alpha >= |1/T - beta| vmax / (kappa (h_st - d_sf)); exact areas 0.5184 vs 0.2304 (x 2.25)."""
    r = molnar_region("1")
    chart = molnar_chart_region(r.config, BOX)
    exact = molnar_closed_form_region(r.config, BOX)
    assert polygon_area(exact) / polygon_area(chart) == F(9, 4)
    assert all(point_in_polygon(list(r.inner), p) for p in chart)
    assert polygon_area(r.inner) / polygon_area(chart) >= F(22, 10)


def test_large_fixed_gamma_recovers_the_exists_gamma_region():
    """The margin grows with gamma (b >= 0), so the fixed-gamma regions grow with gamma;
    gamma = 2 >= alpha kappa T on the box already gives the closed-form region, gamma = 1/2 less."""
    big, small = molnar_region('"5/3"', "2"), molnar_region('"5/3"', "0.5")
    exact = molnar_closed_form_region(big.config, BOX)
    assert polygon_area(big.inner) == polygon_area(exact)
    assert polygon_area(small.outer) < polygon_area(exact)
    assert all(point_in_polygon(list(big.inner), p) for p in small.inner)


@functools.lru_cache(maxsize=None)
def touching_zero_region():
    return compute_region(load_config(TOUCHING_ZERO), ("alpha", "beta"), None, time_budget=14,
                          workers=1, tightness=0.9)


def test_outer_polygon_excludes_only_falsified_gains():
    """Saturated tapered CCC: every cut's witness has an exact negative margin at the cut's
    state, and random gains outside the outer polygon fail exactly at some cut's state."""
    r = touching_zero_region()
    assert r.status is RegionStatus.NONEMPTY and r.cuts
    base = r.config
    for ct in r.cuts:
        assert (ct.kind, ct.line) in state_cuts(base, r.axes, *ct.state).forms
        cx = exact_margin(gains_config(base, r.axes, ct.witness), *ct.state)
        assert cx is not None and cx.margin == ct.witness_margin < 0
    rng = random.Random(7)
    checked = 0
    (x0, x1), (y0, y1) = r.box
    while checked < 12:
        z = (x0 + (x1 - x0) * F(rng.randint(0, 400), 400), y0 + (y1 - y0) * F(rng.randint(0, 400), 400))
        if point_in_polygon(list(r.outer), z):
            continue
        ct = next(c for c in r.cuts if c.normal[0] * z[0] + c.normal[1] * z[1] > c.bound)
        assert exact_margin(gains_config(base, r.axes, z), *ct.state).margin < 0
        checked += 1
    for p in r.falsified:
        assert not point_in_polygon(list(r.outer), p)


def test_region_certificate_verifies_and_tampering_fails():
    r = molnar_region()
    doc = region_certificate(r)
    rep = verify_region_certificate(doc)
    assert rep.ok, rep.failures()

    def resealed(d):
        d["digest"] = canonical_digest(d)
        return d

    # move a vertex (its certificate no longer matches; the polygon is no longer the hull)
    bad = copy.deepcopy(doc)
    bad["vertices"][0]["gains"]["alpha"] = "1/10"
    bad["inner"]["vertices"][0]["alpha"] = "1/10"
    rep = verify_region_certificate(resealed(bad))
    assert not rep.ok and any(n == "vertex-certificates" for n, _ in rep.failures())
    # add an uncertified vertex to the polygon
    bad = copy.deepcopy(doc)
    bad["inner"]["vertices"].append({"alpha": "6/5", "beta": "6/5"})
    rep = verify_region_certificate(resealed(bad))
    assert not rep.ok and any(n == "inner-polygon" for n, _ in rep.failures())
    # weaken a cut
    bad = copy.deepcopy(doc)
    bad["cuts"][0]["bound"] = "100"
    rep = verify_region_certificate(resealed(bad))
    assert not rep.ok and any(n == "cuts" for n, _ in rep.failures())
    # an edit without resealing breaks the digest
    bad = copy.deepcopy(doc)
    bad["tightness_exact"] = "1/2"
    assert any(n == "digest" for n, _ in verify_region_certificate(bad).failures())


def test_empty_region_has_a_reason_and_verifies(tmp_path):
    """The track preset's tapered CCC cruises (alpha_cc) beyond h_CC toward a stopped lead:
    no (alpha, beta) helps there, found and proven exactly."""
    out = tmp_path / "track"
    res = CliRunner().invoke(cli, ["region", str(TRACK), "--out", str(out), "--json", "--workers", "1"],
                             standalone_mode=False)
    assert res.exception is None, res.output
    assert res.return_value == 1
    data = json.loads(res.output)
    assert data["empty"] is True and data["inner"] == []
    doc = json.loads((out / "region.json").read_text())
    assert "no gains" in doc["empty_reason"]
    assert verify_region_certificate(doc).ok
    assert (out / "region.png").exists() and (out / "region.svg").exists()


def test_region_cli_json_and_verify_certificate(tmp_path):
    cfg = tmp_path / "molnar.toml"
    cfg.write_text(molnar_text())
    out = tmp_path / "r"
    res = CliRunner().invoke(cli, ["region", str(cfg), "--axes", "alpha,beta", "--range", "alpha=0:1.2",
                                   "--range", "beta=0:1.2", "--workers", "1", "--out", str(out), "--json"],
                             standalone_mode=False)
    assert res.exception is None, res.output
    assert res.return_value == 0
    data = json.loads(res.output)
    assert set(data) == {"empty", "inner", "outer", "tightness", "seconds", "certificate", "files"}
    assert data["files"] == [str(out / n) for n in ("region.json", "region.png", "region.svg")]
    assert data["empty"] is False and len(data["inner"]) >= 3 and data["tightness"] >= 0.98
    res = CliRunner().invoke(cli, ["verify-certificate", data["certificate"]], standalone_mode=False)
    assert res.return_value == 0, res.output
    assert "VALID" in res.output


@pytest.mark.parametrize("args", [["--axes", "alpha,kappa"], ["--axes", "alpha"], ["--range", "alpha=2:1"],
                                  ["--range", "gamma=0:1"], ["--axes", "alpha,gamma"]])
def test_region_bad_input_exit_2(args):
    """Bad axes/ranges; and gamma as an axis with upper input limits (not convex)."""
    from verify.cli import main

    with pytest.raises(SystemExit) as exc:
        main(["region", str(TOUCHING_ZERO), *args, "--json"])
    assert exc.value.code == 2


def test_gamma_axis_without_upper_limits(tmp_path):
    """With no upper input limit the region may use gamma as an axis (two half-planes per state)."""
    cfg = parse_config(molnar_text(), source="molnar")
    r = compute_region(cfg, ("alpha", "gamma"), ((F(0), F(6, 5)), (F(1, 20), F(2))), time_budget=30, workers=1)
    assert r.status is RegionStatus.NONEMPTY and len(r.vertices) >= 3
    assert verify_region_certificate(region_certificate(r)).ok


def test_sweep_cli_verdicts(tmp_path):
    cfg = tmp_path / "molnar.toml"
    cfg.write_text(molnar_text())
    out = tmp_path / "sw"
    res = CliRunner().invoke(cli, ["sweep", str(cfg), "--over", "kappa=0.3,0.9", "--over", "h_st=3,9",
                                   "--workers", "2", "--out", str(out)], standalone_mode=False)
    assert res.exception is None, res.output
    assert res.return_value == 0
    from verify.sweep import read_sweep_header, read_sweep_records

    lines = read_sweep_records(out / "sweep.jsonl")  # the first line is the sweep's header
    assert len(lines) == 4
    assert read_sweep_header(out / "sweep.jsonl")["grid"] == [["ccc.kappa", ["0.3", "0.9"]],
                                                               ["ccc.h_st", ["3", "9"]]]
    verdicts = {x["key"]: x["result"]["verdict"] for x in lines}
    assert verdicts["ccc.h_st=9,ccc.kappa=0.3"] == "certified" and verdicts["ccc.h_st=3,ccc.kappa=0.9"] == "falsified"
    assert (out / "sweep.png").exists()
    # resume: nothing left to do, same results
    res = CliRunner().invoke(cli, ["sweep", str(cfg), "--over", "kappa=0.3,0.9", "--over", "h_st=3,9",
                                   "--out", str(out), "--resume"], standalone_mode=False)
    assert res.return_value == 0
    assert len((out / "sweep.jsonl").read_text().splitlines()) == 1 + 4


def test_chart_cli(tmp_path):
    cfg = tmp_path / "molnar.toml"
    cfg.write_text(molnar_text())
    out = tmp_path / "ch"
    res = CliRunner().invoke(cli, ["chart", str(cfg), "--delay", "0.6", "--workers", "1", "--out", str(out),
                                   "--range", "alpha=0:1.2", "--range", "beta=0:1.2"], standalone_mode=False)
    assert res.exception is None, res.output
    assert res.return_value == 0
    data = json.loads((out / "chart.json").read_text())
    assert data["plant_boundary"] and data["safety_region"]["status"] == "non-empty"
    assert data["point"]["plant_stable"] is True
    assert data["point"]["safety"].startswith("certified safe")
    assert (out / "chart.png").exists() and (out / "region.json").exists()


def test_vertex_configs_are_config_with_of_the_base():
    r = molnar_region()
    for vx in r.vertices:
        want = config_with(r.config, alpha=vx.point[0], beta=vx.point[1])
        assert vx.certificate["config"]["text"] == want.source_text
    assert convex_hull(r.inner) == list(r.inner)


@pytest.mark.slow
def test_touching_zero_region_tight_within_a_minute():
    """Saturated tapered CCC: tightness >= 0.98 within 60 s (2 engine processes), and the
    region certificate (every vertex certificate) re-verifies."""
    r = compute_region(load_config(TOUCHING_ZERO), ("alpha", "beta"), None, time_budget=60, workers=2)
    assert r.status is RegionStatus.NONEMPTY
    assert r.tightness >= F(98, 100) and r.seconds < 60
    rep = verify_region_certificate(region_certificate(r))
    assert rep.ok, rep.failures()


@functools.lru_cache(maxsize=None)
def lag_region():
    """A region under lag (tau_a = 0.02 s) without lag_window: the search fixes one window."""
    cfg = config_with(load_config("touching_zero_moving_lead"), tau_a=0.02)
    return compute_region(cfg, ("alpha", "beta"), None, time_budget=10, workers=1, call_budget=10)


def test_region_under_lag_proves_one_condition_for_every_vertex():
    from controllers.errors import ConfigError
    from verify.regions import check_convexity
    from verify.robust import default_lag_window, robust_condition

    r = lag_region()
    assert r.status is RegionStatus.NONEMPTY and len(r.vertices) >= 3
    base = load_config("touching_zero_moving_lead")
    s0 = default_lag_window(config_with(base, tau_a=0.02), F(1, 50))  # at the configured gains
    assert r.config.implementation.lag_window == s0
    want = robust_condition(r.config).to_json(r.config)
    for vx in r.vertices:
        assert vx.certificate["claim"]["implementation"]["lag_window_s0"] == want["lag_window_s0"]
        assert vx.certificate["claim"]["implementation"]["error_box"] == want["error_box"]
    doc = region_certificate(r)
    rep = verify_region_certificate(doc)
    assert rep.ok, rep.failures()
    assert any(n == "one-condition" for n, _ok, _m in rep.checks)

    def resealed(d):
        d["digest"] = canonical_digest(d)
        return d

    # a vertex stating another window is refused (also without re-checking the vertices)
    bad = copy.deepcopy(doc)
    bad["vertices"][0]["certificate"]["claim"]["implementation"]["lag_window_s0"] = "1/10"
    rep = verify_region_certificate(resealed(bad), recheck_vertices=False)
    assert not rep.ok and any(n == "one-condition" for n, _ in rep.failures())
    # a base configuration without the window (each vertex its own default) is refused
    with pytest.raises(ConfigError, match="lag_window"):
        check_convexity(config_with(r.config, lag_window=None), r.axes)
