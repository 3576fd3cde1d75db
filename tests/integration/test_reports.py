"""``cbfcert report``: Markdown and PDF (Typst, offline) with figures, from result JSON.

Two real certificates (touching_zero: certified; highway: falsified) are rendered through
the CLI (``python -m verify.cli report``, ``PYTHONPATH`` = the repo root). Checks: the PDFs
build, their text (pypdf) carries the verdict, the configuration hash and the parameter
values, every figure is embedded (image count) and saved as PNG + SVG, Markdown and PDF
carry the same facts, and a malformed or tampered result exits 2 with no traceback and
no file written.
"""

from __future__ import annotations

import copy
import json
import os
import re
import subprocess
import sys
import xml.etree.ElementTree as ET
from fractions import Fraction
from pathlib import Path

import pytest

pypdf = pytest.importorskip("pypdf")
pytest.importorskip("typst")

import reports  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
FIGURES = ("fig_controller", "fig_cbf_margin", "fig_cbf_validity")


def cbfcert(*args: str, cwd: Path = ROOT) -> subprocess.CompletedProcess[str]:
    env = dict(os.environ, PYTHONPATH=str(ROOT), COLUMNS="120")
    return subprocess.run([sys.executable, "-m", "verify.cli", *args], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=180)


def _certificate(config: Path, out: Path) -> Path:
    from verify.certificate import certificate_from_result, write_certificate
    from verify.config import load_config
    from verify.engine import certify

    doc = certificate_from_result(certify(load_config(config), time_budget=60.0),
                                  command=f"cbfcert certify {config.name}")
    path = out / "certificate.json"
    write_certificate(doc, path)
    return path


@pytest.fixture(scope="module")
def rendered(tmp_path_factory: pytest.TempPathFactory) -> dict[str, dict]:
    """Certify both configurations and render each through the CLI."""
    out: dict[str, dict] = {}
    for name, cfg in (("certified", ROOT / "examples" / "touching_zero.toml"),
                      ("falsified", ROOT / "controllers" / "presets" / "highway.toml")):
        d = tmp_path_factory.mktemp(name)
        cert = _certificate(cfg, d)
        rep = d / "report"
        res = cbfcert("report", str(cert), "--format", "md,pdf", "--out", str(rep))
        assert res.returncode == 0, res.stderr
        doc = json.loads(cert.read_text())
        pdf = pypdf.PdfReader(str(rep / "report.pdf"))
        out[name] = {"doc": doc, "dir": rep, "cert": cert, "stdout": res.stdout,
                     "md": (rep / "report.md").read_text(encoding="utf-8"),
                     "pdf": pdf, "pdf_text": "\n".join(p.extract_text() for p in pdf.pages)}
    return out


def _squash(text: str) -> str:
    """Text without whitespace (PDF extraction breaks lines and spaces freely)."""
    return re.sub(r"\s+", "", text)


def _facts(doc: dict) -> list[str]:
    """Facts both outputs must state: verdict, hashes, key parameters, counterexample."""
    label = reports.certification.VERDICT_LABELS[doc["verdict"]]
    p = doc["parameters"]
    facts = [f"Verdict: {label}", doc["config"]["sha256"], doc["digest"], doc["config"]["name"]]
    for sec, keys in (("ccc", ("h_st", "kappa", "v_max", "alpha", "beta", "alpha_cc", "delta")),
                      ("limits", ("max_decel", "max_accel", "max_power")),
                      ("cbf", ("gamma",))):
        for k in keys:
            val = p[sec][k]
            f = Fraction(val)
            facts.append(val if f.denominator == 1 else f"{val} (≈ {float(f):.6g})")
    for k, val in p["rho"].items():
        if k != "model":
            facts.append(str(val))
    cx = doc.get("counterexample")
    if cx:
        facts.append(f"h = {cx['h']} m, v = {cx['v']} m/s, v1 = {cx['v1']} m/s, "
                     f"a1 = {cx['a1']} m/s², margin = {cx['margin']}")
        facts.append(f"The exact CBF margin is {cx['margin']}")
    return facts


# ---- the reports -------------------------------------------------------------------------


@pytest.mark.parametrize("name", ["certified", "falsified"])
def test_pdf_text_has_verdict_hash_and_parameters(rendered: dict, name: str) -> None:
    r = rendered[name]
    doc, text = r["doc"], _squash(r["pdf_text"])
    label = {"certified": "CERTIFIED", "falsified": "FALSIFIED"}[name]
    assert _squash(f"Verdict: {label}") in text
    assert doc["config"]["sha256"] in text
    for k in ("h_st", "kappa", "alpha", "beta"):
        assert _squash(doc["parameters"]["ccc"][k]) in text
    assert r["pdf_text"].count("Figure") >= 3
    assert len(r["pdf"].pages) >= 3


@pytest.mark.parametrize("name", ["certified", "falsified"])
def test_every_figure_is_embedded_and_saved(rendered: dict, name: str) -> None:
    r = rendered[name]
    n_images = sum(len(p.images) for p in r["pdf"].pages)
    assert n_images == len(FIGURES)
    for stem in FIGURES:
        png, svg = r["dir"] / f"{stem}.png", r["dir"] / f"{stem}.svg"
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert ET.parse(svg).getroot().tag.endswith("svg")
        assert f"]({stem}.png)" in r["md"] and f"({stem}.svg)" in r["md"]
    assert "figures: 6 files" in r["stdout"]


@pytest.mark.parametrize("name", ["certified", "falsified"])
def test_markdown_and_pdf_carry_the_same_facts(rendered: dict, name: str) -> None:
    r = rendered[name]
    md, pdf = _squash(r["md"].replace("**", "").replace("`", "")), _squash(r["pdf_text"])
    for fact in _facts(r["doc"]):
        assert _squash(fact) in md, f"Markdown lacks {fact!r}"
        assert _squash(fact) in pdf, f"PDF lacks {fact!r}"


def test_falsified_report_explains_the_counterexample(rendered: dict) -> None:
    r = rendered["falsified"]
    for line in reports.explain_counterexample(r["doc"]):
        assert _squash(line) in _squash(r["pdf_text"])
    assert "Suggestion:" in r["md"] and "## Counterexample" in r["md"]


def test_no_scratch_files_left(rendered: dict) -> None:
    for r in rendered.values():
        names = sorted(p.name for p in r["dir"].iterdir())
        assert names == sorted(["report.md", "report.pdf"]
                               + [f"{s}.{e}" for s in FIGURES for e in ("png", "svg")])


def test_report_into_the_certificate_directory(rendered: dict, tmp_path: Path) -> None:
    """Default --out is the result's directory; existing files there are kept."""
    cert = tmp_path / "certificate.json"
    cert.write_text(rendered["certified"]["cert"].read_text())
    res = cbfcert("report", str(cert), "--format", "md")
    assert res.returncode == 0, res.stderr
    names = {p.name for p in tmp_path.iterdir()}
    assert {"certificate.json", "report.md", "fig_controller.png"} <= names
    assert "report.pdf" not in names and not any(n.startswith(".cbfcert") for n in names)


# ---- bad input: exit 2, a message, no traceback, nothing written -------------------------


def _bad_cases(doc: dict) -> dict[str, tuple[str, str]]:
    tampered = copy.deepcopy(doc)
    tampered["verdict"] = "certified"
    tampered["counterexample"] = None
    missing = copy.deepcopy(doc)
    del missing["preliminary"]
    missing["digest"] = reports.canonical_digest(missing)
    wrong = copy.deepcopy(doc)
    wrong["pieces"] = "all of them"
    wrong["digest"] = reports.canonical_digest(wrong)
    return {
        "tampered": (json.dumps(tampered), "digest mismatch"),
        "missing": (json.dumps(missing), "missing key 'preliminary'"),
        "wrong-type": (json.dumps(wrong), "pieces = 'all of them': must be array"),
        "truncated": (json.dumps(doc)[:500], "not valid JSON"),
    }


@pytest.mark.parametrize("case", ["tampered", "missing", "wrong-type", "truncated"])
def test_bad_result_exits_2_and_writes_nothing(rendered: dict, tmp_path: Path, case: str) -> None:
    text, message = _bad_cases(rendered["falsified"]["doc"])[case]
    bad = tmp_path / "in" / "certificate.json"
    bad.parent.mkdir()
    bad.write_text(text)
    out = tmp_path / "out"
    res = cbfcert("report", str(bad), "--out", str(out))
    assert res.returncode == 2, (res.stdout, res.stderr)
    assert message in res.stderr
    assert "Traceback" not in res.stderr and res.stderr.startswith("error: ")
    assert not out.exists()
    assert sorted(p.name for p in bad.parent.iterdir()) == ["certificate.json"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["in"]


def test_unknown_format_exits_2(rendered: dict, tmp_path: Path) -> None:
    res = cbfcert("report", str(rendered["certified"]["cert"]), "--format", "html",
                  "--out", str(tmp_path / "o"))
    assert res.returncode == 2 and "unknown report format" in res.stderr
    assert not (tmp_path / "o").exists()


def test_failure_while_rendering_leaves_nothing(rendered: dict, tmp_path: Path,
                                               monkeypatch: pytest.MonkeyPatch) -> None:
    """A crash after the figures were drawn (here: in Typst) must not leave half a report."""
    import reports.pdf

    def boom(*a, **k):
        raise RuntimeError("typst exploded")

    monkeypatch.setattr(reports.pdf, "pdf_from_model", boom)
    out = tmp_path / "existing"
    out.mkdir()
    (out / "keep.txt").write_text("x")
    with pytest.raises(RuntimeError, match="exploded"):
        reports.render_report(rendered["certified"]["doc"], out)
    assert sorted(p.name for p in out.iterdir()) == ["keep.txt"]


# ---- other document kinds ---------------------------------------------------------------


def test_result_document_with_figures(rendered: dict, tmp_path: Path) -> None:
    src = rendered["falsified"]["dir"]
    res_dir = tmp_path / "stress"
    res_dir.mkdir()
    (res_dir / "chart.png").write_bytes((src / "fig_cbf_margin.png").read_bytes())
    (res_dir / "chart.svg").write_bytes((src / "fig_cbf_margin.svg").read_bytes())
    doc = {"kind": "stress", "title": "Stress of highway", "verdict": "violated", "violated": True,
           "min_b": -0.5, "options": {"dt": 0.05, "trials": 3}, "scenarios": 3, "trials": 3,
           "scenario_in_words": ["VIOLATION: smallest checked b = -7/2 m"],
           "created_utc": "2026-01-02T03:04:05+00:00",
           "config": {"name": "highway", "sha256": "a" * 64},
           "tool": {"cbfcert": "0.1.0", "python": "3.11"},
           "figures": [{"path": "chart.png", "caption": "margin map of the first point"}]}
    doc["digest"] = reports.canonical_digest(doc)
    (res_dir / "stress.json").write_text(json.dumps(doc))
    res = cbfcert("report", str(res_dir / "stress.json"), "--out", str(tmp_path / "rep"))
    assert res.returncode == 0, res.stderr
    pdf = pypdf.PdfReader(str(tmp_path / "rep" / "report.pdf"))
    text = _squash("\n".join(p.extract_text() for p in pdf.pages))
    md = (tmp_path / "rep" / "report.md").read_text()
    for fact in ("Verdict: VIOLATED", "margin map of the first point", "a" * 64, "-7/2"):
        assert _squash(fact) in text and fact in md
    assert sum(len(p.images) for p in pdf.pages) == 1
    assert (tmp_path / "rep" / "fig_scenario_1.svg").exists()
    # a figure that is not there is an error, before anything is written
    doc["figures"] = ["missing.png"]
    doc["digest"] = reports.canonical_digest(doc)
    (res_dir / "stress.json").write_text(json.dumps(doc))
    res = cbfcert("report", str(res_dir / "stress.json"), "--out", str(tmp_path / "rep2"))
    assert res.returncode == 2 and "no such PNG" in res.stderr
    assert not (tmp_path / "rep2").exists()
