"""The report pipeline's pure parts: validation, document model, Markdown, formulas, margins.

Certificates come from the real engine (touching_zero: certified; highway: falsified);
nothing here runs Typst (see tests/integration/test_reports.py).
"""

from __future__ import annotations

import copy
import json
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest
import sympy

from controllers.errors import CertificateError
from controllers.symbols import v as V, v1 as V1

import reports
from reports import model as M
from reports._symbols import num, typst_expr
from reports.figures import margin_grid, worst_margin

ROOT = Path(__file__).resolve().parents[2]


def _certify(path: Path) -> dict:
    from verify.certificate import certificate_from_result
    from verify.config import load_config
    from verify.engine import certify

    res = certify(load_config(path), time_budget=60.0)
    return certificate_from_result(res, command=f"cbfcert certify {path.name}")


@pytest.fixture(scope="module")
def certified() -> dict:
    return _certify(ROOT / "examples" / "touching_zero.toml")


@pytest.fixture(scope="module")
def falsified() -> dict:
    return _certify(ROOT / "controllers" / "presets" / "highway.toml")


def _redigest(doc: dict) -> dict:
    doc["digest"] = reports.canonical_digest(doc)
    return doc


# ---- validation ------------------------------------------------------------------------


def test_digest_is_the_certificate_digest(certified: dict) -> None:
    from verify.certificate import canonical_digest

    assert reports.canonical_digest(certified) == canonical_digest(certified) == certified["digest"]


def test_valid_documents_pass(certified: dict, falsified: dict) -> None:
    reports.validate_document(certified)
    reports.validate_document(falsified)


def test_tampered_digest_is_rejected(falsified: dict) -> None:
    doc = copy.deepcopy(falsified)
    doc["verdict"] = "certified"  # the classic forgery
    with pytest.raises(CertificateError, match="digest mismatch"):
        reports.validate_document(doc)


@pytest.mark.parametrize("path, value, message", [
    ("pieces", None, "missing key 'pieces'"),
    ("pieces", "many", "pieces = 'many': must be array"),
    ("verdict", "safe-ish", "verdict = 'safe-ish': must be one of"),
    ("domain.H_star", 12.5, "domain.H_star = 12.5: must be string"),
    ("domain.b_max", "1.5", "domain.b_max = '1.5': must be an exact rational"),
    ("counterexample.margin", None, "missing key 'counterexample.margin'"),
    ("config.sha256", "abc", "config.sha256 = 'abc'"),
    ("preliminary.collision_free_set.holds", "yes", "holds = 'yes': must be boolean"),
])
def test_malformed_documents_name_the_key(falsified: dict, path: str, value, message: str) -> None:
    doc = copy.deepcopy(falsified)
    *parents, last = path.split(".")
    cur = doc
    for p in parents:
        cur = cur[p]
    if value is None:
        del cur[last]
    else:
        cur[last] = value
    _redigest(doc)  # a consistent digest: the structure check itself must catch it
    with pytest.raises(CertificateError, match=message.replace("(", r"\(").replace("[", r"\[")):
        reports.validate_document(doc)


def test_edited_config_text_is_rejected(certified: dict) -> None:
    doc = copy.deepcopy(certified)
    doc["config"]["text"] = doc["config"]["text"].replace("alpha = 0.4", "alpha = 4")
    _redigest(doc)
    with pytest.raises(CertificateError, match="config.text does not match"):
        reports.validate_document(doc)


def test_unknown_kind_and_non_object() -> None:
    with pytest.raises(CertificateError, match="known kinds"):
        reports.validate_document({"kind": "horoscope"})
    with pytest.raises(CertificateError, match="JSON object"):
        reports.validate_document([1, 2])


def test_load_result_errors(tmp_path: Path) -> None:
    bad = tmp_path / "bad.json"
    bad.write_text('{"kind": "certification", ')
    with pytest.raises(CertificateError, match="not valid JSON"):
        reports.load_result(bad)
    with pytest.raises(CertificateError, match="no such result file"):
        reports.load_result(tmp_path / "missing.json")


def test_unrebuildable_parameters_are_a_certificate_error(certified: dict) -> None:
    doc = copy.deepcopy(certified)
    doc["parameters"]["ccc"]["kappa"] = "-1"
    _redigest(doc)
    with pytest.raises(CertificateError, match="kappa"):
        reports.certification_model(doc)


# ---- model and Markdown --------------------------------------------------------------


def test_model_rejects_ragged_tables_and_bad_styles() -> None:
    with pytest.raises(ValueError, match="row 0"):
        M.table(["a", "b"], [["only one"]])
    with pytest.raises(ValueError, match="style"):
        M.Span(text="x", style="blink")


def test_markdown_escapes_text_from_the_document() -> None:
    rep = M.Report(kind="sweep", head=M.TitleBlock(title="t"), sections=(
        M.Section(title="s", blocks=(
            M.para("a*b <script> 3 < 4"),
            M.table(["k", "v"], [["x|y", M.code("p|q")]]),
        )),))
    md = reports.markdown_from_model(rep)
    assert r"a\*b &lt;script> 3 < 4" in md
    assert r"| x\|y | `p\|q` |" in md


def test_model_json_round_trips(falsified: dict) -> None:
    rep = reports.certification_model(falsified)
    data = json.loads(json.dumps(rep.to_json()))
    assert data["verdict"]["label"] == "FALSIFIED"
    titles = [s["title"] for s in data["sections"]]
    for t in ("Claim", "Assumptions", "Parameters", "Preliminary checks", "Counterexample",
              "Pieces", "Integration claim (min safety filter)", "Reproducibility",
              "Appendix: certificate summary"):
        assert t in titles


def test_certification_markdown_content(certified: dict, falsified: dict) -> None:
    md = reports.certification_markdown(certified)
    assert md.startswith("# Safety certificate report: touching_zero")
    assert "**Verdict: CERTIFIED**" in md
    assert certified["config"]["sha256"] in md and certified["digest"] in md
    assert "Not covered by this certificate" in md and "sampling" in md
    assert "| `kappa` | `κ` | 2/5 (≈ 0.4) | 1/s |" in md
    assert "|v - v1| <= closing_max = 2 m/s" in md
    md = reports.certification_markdown(falsified)
    assert "**Verdict: FALSIFIED**" in md
    cx = falsified["counterexample"]
    assert f"h = {cx['h']} m, v = {cx['v']} m/s, v1 = {cx['v1']} m/s" in md
    assert "## Counterexample" in md


def test_counterexample_explained_with_a_data_driven_suggestion(falsified: dict) -> None:
    cx = falsified["counterexample"]
    h, v1 = float(Fraction(cx["h"])), float(Fraction(cx["v1"]))
    lines = reports.explain_counterexample(falsified)
    text = " ".join(lines)
    assert f"h = {h:.4g} m" in text and f"v1 = {v1:.4g} m/s" in text
    assert f"exact CBF margin is {cx['margin']}" in text
    if Fraction(cx["b"]) == 0:
        assert "on the boundary of the safe set" in text
    if h > 65:  # highway: h_CC = h_go + delta = 45 + 20 m
        # max rho on D = 4177/24 m -> delta >= 4177/24 - 45 = 129.04 m
        assert "h_CC = h_go + delta = 65 m" in text and "ignores the lead vehicle" in text
        assert "Increase delta to at least 129 m" in text
    assert reports.explain_counterexample({"counterexample": None}) == []


def test_generic_model_tables_everything() -> None:
    # the fallback of a later kind without a designed document (sweeps have their own)
    doc = {"kind": "sweep", "title": "Sweep of kappa", "verdict": "certified",
           "summary": "3 of 3 points certified", "n_points": 3, "best_gamma": "1/2",
           "grid": {"kappa": [0.4, 0.6, 0.8], "gamma": {"lo": "1/4", "hi": "1"}},
           "points": [{"kappa": "2/5", "verdict": "certified", "seconds": 0.5},
                      {"kappa": "3/5", "verdict": "certified", "seconds": 0.7}]}
    md = reports.markdown_from_model(reports.generic_model(doc))
    assert "# Sweep of kappa" in md and "**Verdict: CERTIFIED**" in md
    assert "3 of 3 points certified" in md
    assert "| `best_gamma` | 1/2 (≈ 0.5) |" in md
    assert "| `gamma.lo` | 1/4 (≈ 0.25) |" in md
    assert "## points (2)" in md and "| 3/5 (≈ 0.6) | certified | 0.7 |" in md


def test_generic_model_rejects_non_png_figures() -> None:
    with pytest.raises(CertificateError, match="PNG"):
        reports.validate_document({"kind": "sweep", "figures": ["plot.jpg"]})


def test_stress_and_experiment_results_must_be_sealed() -> None:
    """stress/experiment results carry the configuration hash and a digest; an edited
    value (min_b = "x") or a missing digest is refused, not rendered."""
    import hashlib

    text = "name = 'x'\n"
    doc = {"kind": "stress", "violated": False, "min_b": 0.5, "trials": 3, "verdict": "no violation", "options": {},
           "config": {"name": "x", "sha256": hashlib.sha256(text.encode()).hexdigest(), "text": text}}
    with pytest.raises(CertificateError, match="digest: missing"):
        reports.validate_document(doc)
    reports.validate_document(_redigest(doc))
    edited = dict(doc, min_b="x")
    with pytest.raises(CertificateError, match="digest mismatch"):
        reports.validate_document(edited)
    with pytest.raises(CertificateError, match="min_b = .*must be a number or null"):
        reports.validate_document(_redigest(edited))
    with pytest.raises(CertificateError, match="config.text does not match"):
        reports.validate_document(_redigest(dict(doc, config=dict(doc["config"], text="y"))))
    exp = _redigest({"kind": "experiment", "ordering_ok": "yes", "config": doc["config"]})
    with pytest.raises(CertificateError, match="ordering_ok"):
        reports.validate_document(exp)


def test_parse_formats() -> None:
    assert reports.parse_formats("md,pdf") == ("md", "pdf")
    assert reports.parse_formats(["PDF"]) == ("pdf",)
    from controllers.errors import ConfigError

    with pytest.raises(ConfigError, match="html"):
        reports.parse_formats("md,html")


# ---- formulas ------------------------------------------------------------------------


def test_typst_printer() -> None:
    assert typst_expr(sympy.Rational(9, 4) * V + 2) == "(9 v)/(4) + 2"
    assert typst_expr(V ** 2 / 6 - V1 ** 2 / 6) == "(v^2)/(6) - (v_1^2)/(6)"
    assert typst_expr(sympy.sqrt(V + 1)) == "sqrt(v + 1)"
    assert typst_expr(sympy.Max(V - V1, 0)).startswith("max(")
    assert num("63/2") == "63/2 (≈ 31.5)" and num("5") == "5" and num(None).startswith("∞")


# ---- margins (numpy, from the parameters) -----------------------------------------------


def test_margin_reproduces_the_exact_counterexample(falsified: dict) -> None:
    setup = reports.setup_from_parameters(falsified)
    cx = falsified["counterexample"]
    vv, vv1 = np.array([[float(Fraction(cx["v"]))]]), np.array([[float(Fraction(cx["v1"]))]])
    from reports.figures import _a1_ends, _margin

    rho = setup.rho(vv, vv1)
    m = _margin(setup, rho, vv, vv1, rho, setup.rho.rho_v(vv, vv1), setup.rho.rho_v1(vv, vv1),
                _a1_ends(setup, vv1))
    assert m[0, 0] == pytest.approx(float(Fraction(cx["margin"])), abs=1e-9)
    g = margin_grid(setup, n=41)
    assert np.nanmin(g.worst) <= np.nanmin(g.boundary) + 1e-12
    assert np.nanmin(g.boundary) < 0  # the falsified highway violates on the boundary


def test_certified_margins_are_nonnegative(certified: dict) -> None:
    setup = reports.setup_from_parameters(certified)
    g = margin_grid(setup, n=61)
    assert np.nanmin(g.worst) > -1e-9 and np.nanmin(g.boundary) > -1e-9
    # outside the closing-speed band (|v - v1| > 2) nothing is drawn
    Vg, V1g = np.meshgrid(g.v, g.v1)
    assert np.isnan(g.boundary[np.abs(Vg - V1g) > 2.01]).all()


def test_worst_margin_matches_dense_sampling_in_b(falsified: dict) -> None:
    setup = reports.setup_from_parameters(falsified)
    rng = np.random.default_rng(7)
    vv = rng.uniform(0, 32, (1, 60))
    vv1 = rng.uniform(0, 32, (1, 60))
    b_max = float(Fraction(falsified["domain"]["b_max"]))
    w = worst_margin(setup, vv, vv1, b_max)
    from reports.figures import _a1_ends, _margin

    rho, rv, rv1 = setup.rho(vv, vv1), setup.rho.rho_v(vv, vv1), setup.rho.rho_v1(vv, vv1)
    dense = np.full(vv.shape, np.inf)
    for b in np.linspace(0, b_max, 4001):
        dense = np.minimum(dense, _margin(setup, rho + b, vv, vv1, rho, rv, rv1,
                                          _a1_ends(setup, vv1)))
    assert np.all(w <= dense + 1e-9)  # never more optimistic than sampling
    assert np.all(w >= dense - 0.05)  # and sampling converges to it


def test_undecided_checks_render_as_undecided(certified: dict) -> None:
    """Preliminary checks and integration premises may be null (undecided): the report says
    so instead of refusing the document or printing yes/no."""
    import copy

    doc = copy.deepcopy(certified)
    for key in ("cbf_valid_under_limits", "collision_free_set"):
        doc["preliminary"][key]["holds"] = None
    for pr in doc["integration"]["premises"]:
        pr["holds"] = None
    doc["integration"]["established"] = False
    reports.validate_document(_redigest(doc))
    md = reports.certification_markdown(doc)
    assert "rho valid CBF under limits: undecided" in md and ": **undecided**" in md
