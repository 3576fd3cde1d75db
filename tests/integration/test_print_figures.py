"""Figures drawn outside ``reports/`` are drawn at print size (issue 17, figures).

The stress/simulate/replay run plot, the experiment traces and energy figures, and the
figures of ``cbfcert region`` and ``cbfcert pcc`` are as wide as the report's text
(6.69 in), so their tick labels (8.5 pt) print at >= 8 pt; the u axis of the run plots
covers the applied input at its real values; the region figure uses the chart's axes.
"""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np
import pytest

import reports
from reports import TEXT_WIDTH_IN, TICK_PT

ROOT = Path(__file__).resolve().parents[2]


def _png_size_in(path: Path, dpi: float = 200.0) -> tuple[float, float]:
    with open(path, "rb") as fh:
        head = fh.read(24)
    assert head[:8] == b"\x89PNG\r\n\x1a\n"
    w, h = struct.unpack(">II", head[16:24])
    return w / dpi, h / dpi


def test_tick_labels_print_at_8_pt_or_more() -> None:
    assert TICK_PT >= 8.0
    assert TEXT_WIDTH_IN == pytest.approx(6.69, abs=0.01)


def test_run_plot_is_print_size_and_u_axis_holds_the_real_input(tmp_path: Path) -> None:
    from verify.config import load_config
    from verify.scenario import InitialState, LeadProfile, LeadSegment, Scenario
    from verify.simulator import simulate
    from verify.stress import _input_range, plot_run

    cfg = load_config(str(ROOT / "controllers" / "presets" / "highway.toml"))
    sc = Scenario(name="brake", initial=InitialState(h=60.0, v=26.0, v1=26.0),
                  lead=LeadProfile(segments=(LeadSegment(duration=4.0, a1=-3.0),)),
                  duration=12.0, dt=0.05)
    res = simulate(cfg, [sc], record=True)
    png = plot_run(cfg, sc, tmp_path / "run.png", result=res)
    w, h = _png_size_in(png)
    assert w == pytest.approx(TEXT_WIDTH_IN, rel=0.01)
    assert h < 11.0  # fits an A4 page
    tr = res.trace.row(0)
    lo, hi = _input_range(cfg, tr)
    u = tr["u"][np.isfinite(tr["u"])]
    assert lo < float(u.min()) and float(u.max()) < hi  # never cut at the axis
    assert lo < -float(cfg.limits.u_low) and hi > float(cfg.limits.u_up)


def test_region_figure_uses_the_charts_axes_and_marks_the_gains(tmp_path: Path,
                                                                  monkeypatch) -> None:
    from verify.commands.region import region_figure

    doc = {"axes": ["alpha", "beta"], "status": "non-empty", "tightness": 1.0,
           "inner": {"vertices": [{"alpha": "0", "beta": "1/2"}, {"alpha": "1", "beta": "1/2"},
                                  {"alpha": "1", "beta": "1"}]},
           "outer": {"vertices": [{"alpha": "0", "beta": "1/2"}, {"alpha": "1", "beta": "1/2"},
                                  {"alpha": "1", "beta": "1"}]},
           "box": {"alpha": ["0", "2"], "beta": ["0", "2"]},
           "config": {"name": "x", "text": "[ccc]\nalpha = 0.4\nbeta = 0.7\n"}}
    seen = {}
    real = reports.draw_region

    def spy(d, stem, *, point=None, **kw):
        seen["point"] = point
        return real(d, stem, point=point, **kw)

    monkeypatch.setattr(reports, "draw_region", spy)
    png, svg = region_figure(doc, tmp_path / "region")
    assert seen["point"] == (0.7, 0.4)  # (beta, alpha): beta on x, as cbfcert chart
    assert png.name == "region.png" and svg.is_file()
    assert _png_size_in(png)[0] == pytest.approx(0.78 * TEXT_WIDTH_IN, rel=0.02)


def test_pcc_figure_is_the_reports_figure(tmp_path: Path) -> None:
    from controllers.route import Route
    from verify.commands.pcc import _plot

    s = np.linspace(0.0, 1000.0, 11)
    route = Route(name="r", s=s, elevation=np.zeros(11), v_max=np.full(11, 20.0),
                  v_min=np.full(11, 5.0))

    class Sol:  # the fields _plot reads from a PCCSolution
        v = np.full(11, 15.0)
        u_dr = np.full(10, 0.3)
        u_br = np.concatenate([np.zeros(9), [-2.5]])

    Sol.s = s
    _plot(route, Sol(), 8.0, tmp_path / "pcc.png")
    assert (tmp_path / "pcc.svg").is_file()
    assert _png_size_in(tmp_path / "pcc.png")[0] == pytest.approx(TEXT_WIDTH_IN, rel=0.01)


def test_pcc_report_skips_a_route_that_changed_since_the_run(tmp_path: Path) -> None:
    """A pcc.json of an older bundled route (another length) is drawn without the route's
    elevation and limits: they would not match the profile."""
    from reports import load_result, markdown_from_model
    from reports.render import build_model
    from verify.cli import main

    out = tmp_path / "pcc"
    with pytest.raises(SystemExit) as exc:
        main(["pcc", "track", "--config", "track", "--out", str(out)])
    assert exc.value.code == 0
    doc = load_result(out / "pcc.json")
    (tmp_path / "w1").mkdir()
    (tmp_path / "w2").mkdir()
    fresh = markdown_from_model(build_model(doc, tmp_path / "w1", base_dir=out))
    assert "elevation, speed v_PCC" in fresh
    doc["route"]["length"] = 19000.0  # as written by an earlier version of the route
    stale = markdown_from_model(build_model(doc, tmp_path / "w2", base_dir=out))
    assert "elevation, speed v_PCC" not in stale and "speed v_PCC" in stale
