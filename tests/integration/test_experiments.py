"""``cbfcert experiment``: the paper's experiments in simulation (verify.experiments).

Fast settings (2 noisy repetitions, dt = 0.1 s) check the paper's ordering on both
experiments (PCC and the safety filter use less energy than CCC; the ideal filter run keeps
b >= 0), the CV profile's construction, determinism, the CLI's JSON and files. The full
default run (8 repetitions, dt = 0.05 s) is marked slow.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from controllers.errors import ConfigError
from controllers.presets import preset_path
from controllers.routes import load_bundled_route
from verify.cli import main
from verify.config import load_config
from verify.experiments import (
    B_TOL,
    CONTROLLERS,
    EXPERIMENT_NAMES,
    CVDesign,
    SpeedEvent,
    cv_profile,
    equilibrium_headway,
    get_experiment,
    run_experiment,
)

FAST = {"runs": 2, "dt": 0.1}
JSON_KEYS = {"experiment", "rows", "ordering_ok", "min_b_filter", "seconds", "result", "files"}


@pytest.fixture(scope="module", params=EXPERIMENT_NAMES)
def fast(request: pytest.FixtureRequest):
    return run_experiment(request.param, **FAST)


def _mean(result, ctrl: str) -> float:
    return next(r for r in result.rows if r["controller"] == ctrl)["energy"]["mean"]


def test_ordering_holds_fast(fast) -> None:
    assert fast.ordering_ok
    assert _mean(fast, "PCC") < _mean(fast, "CCC")
    assert _mean(fast, "filter") < _mean(fast, "CCC")
    # every repetition, not only the means, and the ideal run too
    by = {(m.controller, m.repetition): m for m in fast.metrics}
    for rep in (-1, 0, 1):
        assert by[("PCC", rep)].energy < by[("CCC", rep)].energy
        assert by[("filter", rep)].energy < by[("CCC", rep)].energy


def test_energies_positive_finite_and_runs_finish(fast) -> None:
    assert len(fast.metrics) == 3 * (FAST["runs"] + 1)
    for m in fast.metrics:
        assert m.finished, m
        assert math.isfinite(m.energy) and m.energy > 0
        assert math.isfinite(m.finish_time) and m.finish_time > 0
    # the PCC run tracks its optimal profile: energy and time close to the optimum's
    ideal_pcc = next(m for m in fast.metrics if m.controller == "PCC" and m.repetition < 0)
    assert ideal_pcc.energy == pytest.approx(fast.pcc_energy, rel=0.1)
    assert ideal_pcc.finish_time == pytest.approx(fast.pcc_travel_time, rel=0.02)


def test_filter_keeps_b_nonnegative_in_the_ideal_run(fast) -> None:
    assert fast.min_b_filter >= -B_TOL
    tr = fast.traces["filter"]
    assert np.min(tr["b"]) >= -B_TOL
    assert np.min(tr["h"]) > 0
    # the filter did switch: PCC most of the time, a safety controller at some point
    active = tr["active"]
    assert np.mean(active == 2) > 0.5
    assert np.any(active != 2)


def test_finish_times_similar_to_the_pcc_run(fast) -> None:
    ideal = {r["controller"]: r["ideal"] for r in fast.rows}
    assert ideal["CCC"]["finish_time"] == pytest.approx(ideal["PCC"]["finish_time"], rel=0.03)
    # the PCC budget is the CCC run's expected finish, raised to 1.01 x the least feasible
    # time where that is later (on the 15.6 km highway the least time is 572.4 s)
    assert fast.t_max >= fast.t_ccc_estimate
    assert fast.t_max == pytest.approx(fast.t_ccc_estimate, rel=0.01)
    assert ("1.01 x the least" in fast.t_max_rule) == (fast.t_max > fast.t_ccc_estimate)
    if fast.spec.name == "highway":  # the paper's finish times (tab:Kentucky_results)
        for ctrl, paper in (("PCC", 579.0), ("CCC", 577.0), ("filter", 583.0)):
            assert ideal[ctrl]["finish_time"] == pytest.approx(paper, abs=6.0), ctrl


def test_rows_carry_the_papers_values(fast) -> None:
    rows = {r["controller"]: r for r in fast.rows}
    assert list(rows) == list(CONTROLLERS)
    assert rows["CCC"]["saving"] is None
    assert rows["PCC"]["min_b"] is None and rows["PCC"]["min_h"] is None
    if fast.spec.name == "track":
        assert rows["PCC"]["paper"]["saving"] == [23.0, 4.0]
        assert rows["filter"]["paper"]["saving"] == [18.0, 3.0]
    else:
        assert rows["PCC"]["paper"] == {"energy": 6396.0, "saving": 3.6, "finish_time": 579.0}
        assert rows["CCC"]["paper"] == {"energy": 6635.0, "finish_time": 577.0}
        assert rows["filter"]["paper"] == {"energy": 6350.0, "saving": 4.3, "finish_time": 583.0}
        assert rows["CCC"]["label"] == "ACC/CCC"
        # nCVs cut in: the radar headway jumps below the V2X headway somewhere
        tr = fast.traces["filter"]
        assert np.nanmax(tr["h_c"] - tr["h_r"]) > 20


@pytest.mark.parametrize("name", EXPERIMENT_NAMES)
def test_cv_profile_is_exact_and_respects_the_road(name: str) -> None:
    spec = get_experiment(name)
    cfg = load_config(preset_path(spec.preset))
    route = load_bundled_route(spec.route)
    s_f = float(route.s[-1])
    h0 = float(equilibrium_headway(cfg, spec.v0))
    prof = cv_profile(spec.cv, route, s_start=h0, v_start=spec.v0, s_stop=s_f + 400,
                      s_end_from=s_f + 30, v1_max=float(cfg.domain.v1[1]))
    segs = prof.lead.segments
    assert sum(g.duration for g in segs) == pytest.approx(prof.t[-1])
    # exact kinematics: integrating the constant accelerations reproduces the trajectory
    v, s = spec.v0, h0
    for g in segs:
        s += v * g.duration + 0.5 * g.a1 * g.duration ** 2
        v += g.a1 * g.duration
    assert v == pytest.approx(prof.v1[-1], abs=1e-6)
    assert s == pytest.approx(prof.s1[-1], abs=1e-6)
    assert float(prof.position_at(prof.t[-1])[0]) == pytest.approx(prof.s1[-1])
    # accelerations inside the domain and the design's limits
    a = np.array([g.a1 for g in segs])
    assert a.max() <= spec.cv.a_acc + 1e-9 and a.min() >= -spec.cv.a_dec - 1e-9
    assert float(cfg.domain.a1[0]) <= a.min() and a.max() <= float(cfg.domain.a1[1])
    # below the road's limit and through every event
    on_road = prof.s1 <= s_f
    v_max = np.interp(prof.s1[on_road], route.s, route.v_max)
    assert np.all(prof.v1[on_road] <= v_max - spec.cv.road_margin + 1e-9)
    for ev in spec.cv.events:
        assert np.min(np.interp(ev.s + np.array([-5.0, 0.0, 5.0]), prof.s1, prof.v1)) <= ev.v + 1.0
        if ev.dwell:
            stopped = (prof.v1[:-1] == 0) & (prof.v1[1:] == 0)
            assert np.any(np.isclose(np.diff(prof.t)[stopped], ev.dwell))


def test_cv_design_errors() -> None:
    with pytest.raises(ConfigError, match="needs v = 0"):
        SpeedEvent(s=100.0, v=3.0, dwell=2.0)
    with pytest.raises(ConfigError, match="must start"):
        CVDesign(cruise=((10.0, 5.0),))
    route = load_bundled_route("track")
    design = CVDesign(cruise=((0.0, 10.0),), events=(SpeedEvent(s=5000.0, v=0.0, dwell=1.0),))
    with pytest.raises(ConfigError, match="inside the CV's path"):
        cv_profile(design, route, s_start=10.0, v_start=2.5, s_stop=3100.0)


def test_same_seed_same_result() -> None:
    a = run_experiment("track", runs=1, dt=0.1, seed=7)
    b = run_experiment("track", runs=1, dt=0.1, seed=7)
    assert [m.to_json() for m in a.metrics] == [m.to_json() for m in b.metrics]
    c = run_experiment("track", runs=1, dt=0.1, seed=8)
    assert [m.energy for m in c.metrics if m.repetition == 0] != \
        [m.energy for m in a.metrics if m.repetition == 0]


def run(capsys: pytest.CaptureFixture[str], *args: str) -> tuple[int, str, str]:
    with pytest.raises(SystemExit) as info:
        main(["experiment", *args])
    out, err = capsys.readouterr()
    return int(info.value.code or 0), out, err


def test_cli_json_files_and_report(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    out_dir = tmp_path / "exp"
    code, out, err = run(capsys, "track", "--runs", "1", "--dt", "0.1", "--seed", "3",
                         "--out", str(out_dir), "--json", "--pdf")
    assert code == 0, err
    doc = json.loads(out)  # exactly one JSON object on stdout
    assert set(doc) == JSON_KEYS
    assert doc["experiment"] == "track" and doc["ordering_ok"] is True
    assert doc["min_b_filter"] >= -B_TOL
    assert [r["controller"] for r in doc["rows"]] == list(CONTROLLERS)
    for r in doc["rows"]:
        assert r["energy"]["mean"] > 0 and r["energy"]["n"] == 1
    full = json.loads(Path(doc["result"]).read_text())
    assert Path(doc["result"]) == out_dir / "experiment.json"
    assert set(doc["files"]) >= {str(out_dir / n) for n in ("experiment.json", "traces.png", "energy.png",
                                                             "report.md", "report.pdf")}
    assert full["kind"] == "experiment" and full["name"] == "track"
    assert full["rows"] == doc["rows"]
    assert full["figures"] == ["traces.png", "energy.png"]
    from reports import TEXT_WIDTH_IN

    for f in full["figures"]:
        assert (out_dir / f).stat().st_size > 10_000
        assert (out_dir / f).with_suffix(".svg").is_file()
        # drawn at print size: as wide as the report's text (200 dpi), so ticks print at 8.5 pt
        head = (out_dir / f).read_bytes()[:24]
        assert int.from_bytes(head[16:20], "big") / 200 == pytest.approx(TEXT_WIDTH_IN, rel=0.01)
    assert full["table"][0]["paper saving [%]"] == "23 ± 4"
    assert "--seed 3" in full["command"]
    from reports import validate_document

    validate_document(full)
    assert (out_dir / "report.md").is_file() and (out_dir / "report.pdf").stat().st_size > 1000
    # the measured explanations of the gap to the paper travel with the document and the report
    assert full["differences"] == list(get_experiment("track").findings)
    md = (out_dir / "report.md").read_text(encoding="utf-8")
    assert "Measured by re-running the experiment" in md and "travel-time budget" in md


def test_cli_unknown_experiment_and_bad_runs(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    code, _, err = run(capsys, "trak", "--out", str(tmp_path))
    assert code == 2 and "did you mean 'track'" in err
    code, _, err = run(capsys, "track", "--runs", "0", "--out", str(tmp_path))
    assert code == 2 and "runs = 0" in err
    code, _, err = run(capsys, "track", "--dt", "0.03", "--out", str(tmp_path))
    assert code == 2 and "must divide" in err


def test_pcc_budget_and_route_variations() -> None:
    from dataclasses import replace

    base = get_experiment("track")
    tight = run_experiment(replace(base, t_max=290.0), runs=1, dt=0.1)
    assert tight.t_max == 290.0 and "given" in tight.t_max_rule
    ideal = {r["controller"]: r["ideal"] for r in tight.rows}
    assert ideal["PCC"]["finish_time"] == pytest.approx(290.0, rel=0.02)
    # a budget near the least time (262.7 s) leaves PCC far less to save than the CCC run's
    # finish (about 379 s, saving about 52 %): docs/experiments.md, measured
    assert 10.0 < ideal["PCC"]["saving"] < 35.0
    with pytest.raises(ConfigError, match="t_max"):
        replace(base, t_max=0.0)
    with pytest.raises(ConfigError, match="route"):
        replace(base, route=3)
    with pytest.raises(ConfigError, match="t_max = 100"):
        run_experiment(replace(base, t_max=100.0), runs=1, dt=0.1)  # below the least time
    # a Route object instead of a bundled name: the flattened track
    from controllers.route import Route

    tr = load_bundled_route("track")
    flat = Route(name="flat", s=tr.s, elevation=np.full(tr.s.size, 250.0), v_max=tr.v_max,
                 v_min=tr.v_min)
    res = run_experiment(replace(base, route=flat), runs=1, dt=0.1)
    assert res.route.name == "flat" and res.ordering_ok


def test_findings_are_present_for_both_experiments() -> None:
    for name in EXPERIMENT_NAMES:
        f = get_experiment(name).findings
        assert f and all(isinstance(x, str) and len(x) > 40 for x in f)


@pytest.mark.slow
@pytest.mark.parametrize("name", EXPERIMENT_NAMES)
def test_full_default_run(name: str) -> None:
    result = run_experiment(name)  # 8 repetitions, dt = 0.05 s
    assert result.ordering_ok
    by = {(m.controller, m.repetition): m for m in result.metrics}
    for rep in range(result.runs):
        assert by[("PCC", rep)].energy < by[("CCC", rep)].energy
        assert by[("filter", rep)].energy < by[("CCC", rep)].energy
    assert result.min_b_filter >= -B_TOL
