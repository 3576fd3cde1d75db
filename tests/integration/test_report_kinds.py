"""Every result kind as a designed report, rendered from a real (small, fast) run.

The tests of real runs are marked slow (the commands take about a minute together).
One module fixture runs the commands once on ``examples/touching_zero.toml`` (certify,
region, chart, a 1-D sweep, a stress campaign with lag and sampling that finds a violation,
simulate of that scenario) and on the ``track`` preset (pcc, experiment with one
repetition). Each result file is rendered through ``cbfcert report``; its PDF text
(pypdf) must hold the verdict words and the configuration hash, its layout must be clean
(:func:`reports.layout_problems`: no glyph outside the text area, no two text runs
overlapping, no Typst warning since warnings are errors), the figures the report draws
must be drawn at print size (so their 8.5 pt tick labels are 8.5 pt on paper), and one
in-process render must take under 3 s of CPU time (CPU, not wall clock: the machine is
shared). ``cbfcert case`` is checked on the same configuration (slow).
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import struct
import subprocess
import sys
import time
from pathlib import Path

import pytest

pypdf = pytest.importorskip("pypdf")
pytest.importorskip("typst")

import reports  # noqa: E402
from reports import model as M  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
TZ = ROOT / "examples" / "touching_zero.toml"
TRACK = ROOT / "controllers" / "presets" / "track.toml"
BUDGET_CPU_S = 3.0


def cbfcert(*args: object, ok: tuple[int, ...] = (0,)) -> subprocess.CompletedProcess[str]:
    env = dict(os.environ, PYTHONPATH=str(ROOT), COLUMNS="120")
    res = subprocess.run([sys.executable, "-m", "verify.cli", *map(str, args)], cwd=ROOT, env=env,
                         capture_output=True, text=True, timeout=300)
    assert res.returncode in ok, (args, res.returncode, res.stdout[-2000:], res.stderr[-2000:])
    return res


def _squash(text: str) -> str:
    return re.sub(r"[\s\u200b]+", "", text)


def _sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _derived_sha(path: Path, **implementation) -> str:
    from verify.config import config_with, load_config

    return config_with(load_config(path), **implementation).sha256


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, dict]:
    d = tmp_path_factory.mktemp("kinds")
    cbfcert("certify", TZ, "--out", d / "cert", "--time-budget", "60")
    cbfcert("region", TZ, "--out", d / "region", "--time-budget", "20", "--workers", "1",
            "--tightness", "0.9")
    cbfcert("chart", TZ, "--out", d / "chart", "--time-budget", "20", "--workers", "1",
            "--tightness", "0.9")
    cbfcert("sweep", TZ, "--over", "gamma=0.2:1.5:3", "--workers", "1", "--time-budget", "20",
            "--out", d / "sweep")
    cbfcert("stress", TZ, "--trials", "20", "--duration", "10", "--lag", "0.5", "--dt-c", "0.2", "--lag-start", "zero",
            "--out", d / "stress", ok=(1,))
    cbfcert("simulate", d / "stress" / "scenario.json", "--config", TZ, "--out", d / "sim", ok=(1,))
    cbfcert("pcc", "track", "--config", "track", "--out", d / "pcc")
    cbfcert("experiment", "track", "--runs", "1", "--out", d / "exp")
    tz_sha = _sha(TZ)
    sweep = [r for ln in (d / "sweep" / "sweep.jsonl").read_text().splitlines() if ln
             for r in [json.loads(ln)] if "key" in r]  # the first line is the sweep's header
    n_cert = sum(1 for r in sweep if r["result"]["verdict"] == "certified")
    exp = json.loads((d / "exp" / "experiment.json").read_text())
    sweep_label = (f"CERTIFIED AT ALL {len(sweep)} POINTS" if n_cert == len(sweep) else
                   f"CERTIFIED AT {n_cert} OF {len(sweep)} POINTS")
    return {
        "certification": {"file": d / "cert" / "certificate.json", "words": ["Verdict: CERTIFIED"],
                          "sha": tz_sha},
        "region": {"file": d / "region" / "region.json",
                   "words": ["Verdict: NON-EMPTY REGION CERTIFIED", "inside the certified polygon"],
                   "sha": tz_sha},
        "chart": {"file": d / "chart" / "chart.json",
                  "words": ["STABLE, STRING STABLE AND CERTIFIED SAFE"], "sha": tz_sha},
        "sweep": {"file": d / "sweep" / "sweep.jsonl", "words": [sweep_label], "sha": tz_sha,
                  "config": TZ},
        # with implementation options the run is about the derived configuration (the file's
        # [implementation] table overridden: docs/implementation.md), whose canonical text is hashed
        "stress": {"file": d / "stress" / "stress.json", "words": ["Verdict: VIOLATED"],
                   "sha": _derived_sha(TZ, tau_a=0.5, dt_c=0.2)},
        "simulation": {"file": d / "sim" / "scenario.summary.json", "words": ["Verdict: VIOLATED"],
                       "sha": tz_sha, "config": TZ},
        "pcc": {"file": d / "pcc" / "pcc.json", "words": ["Verdict: OPTIMAL PROFILE"],
                "sha": _sha(TRACK), "config": TRACK},
        "experiment": {"file": d / "exp" / "experiment.json",
                       "words": ["PAPER'S ORDERING REPRODUCED" if exp["ordering_ok"] else
                                 "ORDERING NOT REPRODUCED"], "sha": exp["config"]["sha256"]},
    }


KINDS = ("certification", "region", "chart", "sweep", "stress", "simulation", "pcc", "experiment")


def _png_width_in(path: Path, dpi: float) -> float:
    with open(path, "rb") as fh:
        head = fh.read(24)
    return struct.unpack(">I", head[16:20])[0] / dpi


@pytest.mark.slow
@pytest.mark.parametrize("kind", KINDS)
def test_report_of_each_kind(runs: dict, kind: str, tmp_path: Path) -> None:
    case = runs[kind]
    out = tmp_path / "rep"
    args = ["report", case["file"], "--out", out]
    if case.get("config"):
        args += ["--config", case["config"]]
    cbfcert(*args)
    pdf = out / "report.pdf"
    text = _squash("\n".join(p.extract_text() for p in pypdf.PdfReader(str(pdf)).pages))
    md = (out / "report.md").read_text(encoding="utf-8")
    for w in case["words"]:
        assert _squash(w) in text, (kind, w)
        assert w.replace("Verdict: ", "") in md, (kind, w)
    assert case["sha"] in text and case["sha"] in md
    problems = reports.layout_problems(pdf)
    assert problems == [], [p.words for p in problems]
    # no raw JSON in the document
    assert '{"' not in md and "null" not in md.split("## Appendix")[0]
    # figures the reports draw are drawn at their print size (type sizes are real sizes)
    doc = reports.load_result(case["file"])
    rep = reports.build_model(doc, out, base_dir=case["file"].parent, config_path=case.get("config"))
    from reports.documents._plot import TEXT_WIDTH_IN

    for b in rep.iter_blocks():
        if isinstance(b, M.Figure) and b.png.startswith("fig_") and kind != "certification" and \
                not b.png.startswith(("fig_scenario", "fig_1_", "fig_2_", "fig_run")):
            assert _png_width_in(out / b.png, 200) == pytest.approx(b.width * TEXT_WIDTH_IN, rel=0.02)


@pytest.mark.slow
@pytest.mark.parametrize("kind", KINDS)
def test_report_time_under_budget(runs: dict, kind: str, tmp_path: Path) -> None:
    case = runs[kind]
    doc = reports.load_result(case["file"])
    reports.render_report(doc, tmp_path / "warm", base_dir=case["file"].parent,
                          config_path=case.get("config"))
    c0, t0 = time.process_time(), time.perf_counter()
    reports.render_report(doc, tmp_path / "timed", base_dir=case["file"].parent,
                          config_path=case.get("config"))
    cpu, wall = time.process_time() - c0, time.perf_counter() - t0
    assert cpu < BUDGET_CPU_S, f"{kind}: {cpu:.2f} s CPU ({wall:.2f} s wall)"


def test_layout_check_fails_on_overflow(tmp_path: Path) -> None:
    """The layout check is not vacuous: an unbreakable cell and a too-wide formula are caught."""
    from reports.pdf import pdf_from_model

    word = "x" * 90
    rep = M.Report(kind="region", head=M.TitleBlock(title="overflow"), sections=(
        M.Section(title="table", blocks=(M.table(["a", "b"], [[M.code(word), "next column"]],
                                                 widths=(0.2, 0.8)),)),))
    pdf_from_model(rep, tmp_path, name="t.pdf")
    kinds = {p.kind for p in reports.layout_problems(tmp_path / "t.pdf")}
    assert "overlap" in kinds or "outside" in kinds
    rep2 = M.Report(kind="region", head=M.TitleBlock(title="formula"), sections=(
        M.Section(title="math", blocks=(M.MathBlock(text="long", typst=" + ".join(
            f"alpha_{i} beta_{i}" for i in range(40))),)),))
    pdf_from_model(rep2, tmp_path, name="f.pdf")
    assert any(p.kind == "outside" for p in reports.layout_problems(tmp_path / "f.pdf"))
    # and a clean document is clean
    rep3 = M.Report(kind="region", head=M.TitleBlock(title="fine"), sections=(
        M.Section(title="table", blocks=(M.table(["a", "b"], [["short", "also short"]]),)),))
    pdf_from_model(rep3, tmp_path, name="ok.pdf")
    assert reports.layout_problems(tmp_path / "ok.pdf") == []


def test_typst_warning_is_an_error(tmp_path: Path) -> None:
    from reports.pdf import pdf_from_model

    rep = M.Report(kind="region", head=M.TitleBlock(title="w"), sections=(
        M.Section(title="m", blocks=(M.para(M.math("x", '#text(font: "NoSuchFont")[x]')),)),))
    with pytest.raises(RuntimeError, match="warned"):
        pdf_from_model(rep, tmp_path, name="w.pdf")
    assert not (tmp_path / "w.pdf").exists()


def test_report_refuses_foreign_json(tmp_path: Path) -> None:
    p = tmp_path / "other.json"
    p.write_text('{"hello": 1}')
    res = cbfcert("report", p, ok=(2,))
    assert "not a cbfcert result file" in res.stderr and "Traceback" not in res.stderr
    bad = tmp_path / "sweep.jsonl"
    bad.write_text('{"key": "a", "point": {"alpha": "1"}, "result": {"verdict": "certified"}}\n{"key"')
    res = cbfcert("report", bad, ok=(2,))
    assert "line 2" in res.stderr and "Traceback" not in res.stderr
    res = cbfcert("report", bad, "--config", tmp_path / "missing.toml", ok=(2,))
    assert "--config" in res.stderr


def test_undecided_preliminary_renders_amber() -> None:
    """A certificate whose preliminary checks are undecided (holds: null) says so, in amber,
    and extra claim fields (which bounds are traffic assumptions) are shown in words."""
    from verify.certificate import certificate_from_result
    from verify.config import load_config
    from verify.engine import certify

    doc = json.loads(json.dumps(certificate_from_result(certify(load_config(TZ), time_budget=60.0))))
    doc["preliminary"]["cbf_valid_under_limits"]["holds"] = None
    doc["verdict"] = "inconclusive"
    doc["claim"]["traffic_assumptions"] = ["v1 in [0, 32] m/s", "a1 in [-3, 2] m/s^2"]
    doc["claim"]["controller_keeps"] = {"v": "[0, 32] m/s"}
    doc["digest"] = reports.canonical_digest(doc)
    rep = reports.build_model(doc, figures=False)
    assert rep.verdict.tone == "undecided"
    md = reports.markdown_from_model(rep)
    assert "undecided" in md and "Traffic assumptions" in md and "**Controller keeps:** v: [0, 32] m/s" in md
    assert "{" not in md.split("Further statements")[1].split("##")[0]


@pytest.mark.slow
def test_safety_case(tmp_path: Path) -> None:
    out = tmp_path / "case"
    res = cbfcert("case", TZ, "--out", out, "--pdf", "--time-budget", "20", "--trials", "10",
                  "--duration", "10")
    assert "safety case OK" in res.stdout
    doc = json.loads((out / "case.json").read_text())
    assert doc["config"]["sha256"] == _sha(TZ)
    steps = [e["step"] for e in doc["entries"]]
    assert steps == ["assumption1", "certificate", "chart", "stress"]
    pdf = out / "case.pdf"
    text = _squash("\n".join(p.extract_text() for p in pypdf.PdfReader(str(pdf)).pages))
    assert "Verdict:ALLCHECKSPASS" in text and _sha(TZ) in text
    for e in doc["evidence"]:
        assert e["sha256"] == _sha(out / e["file"]) and e["sha256"] in text
    assert _squash("NOT covered") in text or "Notcovered" in text
    assert _squash("V2X packet loss and latency") in text
    assert reports.layout_problems(pdf) == []
    # a rerun reuses every step (same configuration hash, unchanged files)
    t0 = time.perf_counter()
    res = cbfcert("case", TZ, "--out", out, "--time-budget", "20", "--trials", "10",
                  "--duration", "10")
    assert res.stdout.count("reused") >= 3, res.stdout
    assert time.perf_counter() - t0 < 30
    # an edited evidence file is refused by the report
    st = out / "stress" / "stress.json"
    st.write_text(st.read_text().replace('"seed": 0', '"seed": 1'))
    res = cbfcert("report", out / "case.json", "--out", tmp_path / "again", ok=(2,))
    assert "changed after the case was written" in res.stderr
