"""``cbfcert envelope`` and ``cbfcert repair`` on settings whose boundary is known in closed form.

* molnar variant (docs: the closed-form gain region; Molnar, Orosz & Ames): no input
  limits, ``rho = d0 + T v``, ``kappa T <= 1``, ``h_st >= d0``: the least certified
  ``alpha`` is ``(1/T - beta) vmax / (kappa (h_st - d0) + (1 - kappa T) vmax)`` for
  ``beta <= 1/T`` (``gamma`` fixed large enough, ``gamma >= alpha kappa T``).
* plain variant, ``beta = 1/T``, no input limits: ``m = T alpha (v - V(h)) + gamma b`` is
  smallest at ``h = h_go``, ``v = 0``, so the least certified ``gamma`` is
  ``alpha kappa T vmax / (kappa (h_st - d0) + vmax)`` (:func:`plain_gamma_boundary`).

Each test runs the command as a user would (``main([...])``) with short budgets.
"""

from __future__ import annotations

import json
from fractions import Fraction as F
from pathlib import Path

import pytest

from verify import exact_margin, load_certificate, parse_config, verify_certificate
from verify.cli import main

ISSUE_ENVELOPE_KEYS = {"axes", "certified", "falsified", "relative_width", "monotone", "seconds"}
ISSUE_REPAIR_KEYS = {"found", "parameters", "distance", "certificate", "reason", "seconds"}


def _q(x: F) -> str:
    x = F(x)
    return str(x.numerator) if x.denominator == 1 else f'"{x}"'


def molnar_text(*, alpha=F(6, 10), beta=F(3, 10), T=F(3, 2), kappa=F(6, 10), hst=F(5), d0=F(1), vmax=F(15),
                gamma=F(5)) -> str:
    return f"""name = "molnar-envelope"
[limits]
max_decel = inf
max_accel = inf
max_power = inf
[ccc]
variant = "molnar"
h_st = {_q(hst)}
kappa = {_q(kappa)}
v_max = {_q(vmax)}
alpha = {_q(alpha)}
beta = {_q(beta)}
[rho]
model = "time-headway"
d0 = {_q(d0)}
T = {_q(T)}
[domain]
v = [0, {_q(vmax)}]
v1 = [0, {_q(vmax)}]
a1 = [-3, 2]
[cbf]
gamma = {_q(gamma)}
"""


def molnar_alpha_boundary(*, beta=F(3, 10), T=F(3, 2), kappa=F(6, 10), hst=F(5), d0=F(1), vmax=F(15)) -> F:
    assert beta <= 1 / T and kappa * T <= 1
    return (1 / T - beta) * vmax / (kappa * (hst - d0) + (1 - kappa * T) * vmax)


def plain_text(*, alpha=F(1, 2), T=F(3, 2), kappa=F(6, 10), hst=F(5), d0=F(1), vmax=F(15), gamma=F(1)) -> str:
    return f"""name = "plain-envelope"
[limits]
max_decel = inf
max_accel = inf
max_power = inf
[ccc]
variant = "plain"
h_st = {_q(hst)}
kappa = {_q(kappa)}
v_max = {_q(vmax)}
alpha = {_q(alpha)}
beta = {_q(1 / F(T))}
alpha_cc = {_q(alpha)}
[rho]
model = "time-headway"
d0 = {_q(d0)}
T = {_q(T)}
[domain]
v = [0, {_q(vmax)}]
v1 = [0, {_q(vmax)}]
a1 = [-3, 2]
[cbf]
gamma = {_q(gamma)}
"""


def plain_gamma_boundary(*, alpha=F(1, 2), T=F(3, 2), kappa=F(6, 10), hst=F(5), d0=F(1), vmax=F(15)) -> F:
    """Least certified gamma of the plain CCC with beta = 1/T, kappa T <= 1, no limits."""
    return alpha * kappa * T * vmax / (kappa * (hst - d0) + vmax)


def run(capsys: pytest.CaptureFixture[str], *args: str) -> tuple[int, str, str]:
    with pytest.raises(SystemExit) as info:
        main([*args])
    out, err = capsys.readouterr()
    return int(info.value.code or 0), out, err


def write(tmp_path: Path, name: str, text: str) -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def _check_ends(doc: dict, key: str, config_text: str) -> tuple[F, F]:
    """The certified end's certificate re-checks; the falsified end's counterexample is exact."""
    c, f = doc["certified"], doc["falsified"]
    assert isinstance(c[key], str) and isinstance(f[key], str)  # exact strings
    rep = verify_certificate(load_certificate(Path(c["certificate"])))
    assert rep.ok, [m for _, ok, m in rep.checks if not ok]
    base = parse_config(config_text)
    from verify.envelope import with_value

    cfg_f = with_value(base, key, F(f[key]))
    cx = {k: F(v) for k, v in f["counterexample"].items()}
    again = exact_margin(cfg_f, cx["h"], cx["v"], cx["v1"], cx["a1"])
    assert again is not None and again.margin < 0 and again.margin == cx["margin"]
    return F(c[key]), F(f[key])


def test_molnar_alpha_lands_on_the_closed_form(capsys, tmp_path):
    text = molnar_text()
    cfg = write(tmp_path, "molnar.toml", text)
    a_b = molnar_alpha_boundary()
    assert a_b.denominator not in (1, 2, 4, 5, 8, 10)  # not a short decimal: the bracket must straddle it
    code, out, err = run(capsys, "envelope", str(cfg), "--over", "ccc.alpha", "--direction", "down",
                         "--range", "0.5:4", "--time-budget", "20", "--out", str(tmp_path / "e"), "--json")
    assert code == 0, err
    doc = json.loads(out)
    assert ISSUE_ENVELOPE_KEYS <= set(doc)
    assert doc["axes"] == ["ccc.alpha"] and doc["monotone"] is False and doc["structure"] == "interval"
    c, f = _check_ends(doc, "ccc.alpha", text)
    assert f < a_b <= c  # the closed-form boundary lies in the bracket
    assert F(doc["relative_width"]) <= F(1, 1000)
    assert F(doc["relative_width"]) == abs(c - f) / max(abs(c), abs(f))
    assert isinstance(doc["seconds"], float)
    assert (tmp_path / "e" / "report.md").is_file() and (tmp_path / "e" / "envelope.json").is_file()


def test_plain_gamma_lands_on_the_closed_form_and_is_monotone(capsys, tmp_path):
    text = plain_text()
    cfg = write(tmp_path, "plain.toml", text)
    g_b = plain_gamma_boundary()
    code, out, err = run(capsys, "envelope", str(cfg), "--over", "cbf.gamma", "--range", "0.1:1",
                         "--time-budget", "20", "--out", str(tmp_path / "e"), "--json")
    assert code == 0, err
    doc = json.loads(out)
    assert doc["monotone"] is True and doc["direction"] == "down"
    c, f = _check_ends(doc, "cbf.gamma", text)
    assert f < g_b <= c


def test_proven_none_on_the_range_exits_1(capsys, tmp_path):
    """Monotone axis: the most favourable end falsified proves no value of the range certifies."""
    cfg = write(tmp_path, "plain.toml", plain_text())
    code, out, err = run(capsys, "envelope", str(cfg), "--over", "cbf.gamma", "--range", "0.05:0.3",
                         "--time-budget", "20", "--out", str(tmp_path / "e"), "--json")
    assert code == 1, err
    doc = json.loads(out)
    assert doc["certified"] is None and doc["falsified"]["cbf.gamma"] == "0.3"
    assert doc["status"] == "none-on-range"


def test_sampled_axis_without_certified_value_is_undecided(capsys, tmp_path):
    """h_st is not known to be monotone: no certified sample is 'none found' (exit 3), not a proof."""
    cfg = write(tmp_path, "molnar.toml", molnar_text())
    code, out, err = run(capsys, "envelope", str(cfg), "--over", "ccc.h_st", "--range", "1.5:3",
                         "--samples", "3", "--time-budget", "20", "--out", str(tmp_path / "e"), "--json")
    assert code == 3, err
    doc = json.loads(out)
    assert doc["certified"] is None and doc["monotone"] is False and doc["status"] == "none-found"


def test_resume_reuses_points_and_refuses_another_config(capsys, tmp_path):
    text = plain_text()
    cfg = write(tmp_path, "plain.toml", text)
    args = ["envelope", str(cfg), "--over", "cbf.gamma", "--range", "0.1:1", "--rel-width", "0.05",
            "--time-budget", "20", "--out", str(tmp_path / "e"), "--json"]
    code, out, err = run(capsys, *args)
    first = json.loads(out)
    assert code == 0 and first["evaluated"] > 0 and first["reused"] == 0
    code, out, err = run(capsys, *args)  # without --resume an existing log is not overwritten
    assert code == 2 and "--resume" in err
    code, out, err = run(capsys, *args, "--resume")
    again = json.loads(out)
    assert code == 0 and again["evaluated"] == 0 and again["reused"] == first["evaluated"]
    assert again["certified"] == first["certified"] and again["falsified"] == first["falsified"]
    other = write(tmp_path, "other.toml", plain_text(alpha=F(6, 10)))
    code, out, err = run(capsys, "envelope", str(other), *args[2:], "--resume")
    assert code == 2 and "refused" in err


def test_two_axes_staircase_h_st_for_each_kappa(capsys, tmp_path):
    """The paper's remark quantified: the least certified h_st for each kappa (molnar closed form)."""
    text = molnar_text(alpha=F(1))
    cfg = write(tmp_path, "molnar.toml", text)
    code, out, err = run(capsys, "envelope", str(cfg), "--over", "ccc.h_st", "--grid", "ccc.kappa=0.5,0.6",
                         "--range", "1.5:20", "--direction", "down", "--samples", "5", "--rel-width", "0.01",
                         "--time-budget", "20", "--out", str(tmp_path / "e"), "--json")
    assert code == 0, err
    doc = json.loads(out)
    assert doc["axes"] == ["ccc.h_st", "ccc.kappa"] and len(doc["rows"]) == 2
    for row in doc["rows"]:
        kappa = F(row["ccc.kappa"])
        # alpha = (1/T - beta) vmax / (kappa (h_st - d0) + (1 - kappa T) vmax) solved for h_st
        T, beta, vmax, d0, alpha = F(3, 2), F(3, 10), F(15), F(1), F(1)
        h_b = d0 + ((1 / T - beta) * vmax / alpha - (1 - kappa * T) * vmax) / kappa
        c, f = F(row["certified"]["ccc.h_st"]), F(row["falsified"]["ccc.h_st"])
        assert f < h_b <= c, (kappa, h_b, c, f)
        assert verify_certificate(load_certificate(Path(row["certified"]["certificate"]))).ok
    assert (tmp_path / "e" / "envelope.png").is_file()


def test_repair_alpha_lands_on_the_closed_form(capsys, tmp_path):
    text = molnar_text()
    cfg = write(tmp_path, "molnar.toml", text)
    a_b = molnar_alpha_boundary()
    code, out, err = run(capsys, "repair", str(cfg), "--vary", "ccc.alpha", "--max-change", "4",
                         "--rel-width", "0.002", "--time-budget", "20", "--out", str(tmp_path / "r"), "--json")
    assert code == 0, err
    doc = json.loads(out)
    assert ISSUE_REPAIR_KEYS <= set(doc)
    assert doc["found"] is True and doc["nearest"] == "proven"
    alpha = F(doc["parameters"]["ccc.alpha"])
    x0 = F(6, 10)
    assert alpha >= a_b and F(doc["distance"]) == (alpha - x0) / x0
    # the proven lower bound: everything closer is falsified, and the boundary is inside
    d_f = F(doc["distance_falsified_below"])
    assert x0 * (1 + d_f) < a_b
    assert F(doc["distance"]) - d_f <= F(2, 1000) * F(doc["distance"])
    assert verify_certificate(load_certificate(Path(doc["certificate"]))).ok


def test_repair_monotone_proves_nearest_and_proves_none(capsys, tmp_path):
    cfg = write(tmp_path, "plain.toml", plain_text(gamma=F(1, 5)))
    g_b = plain_gamma_boundary()
    code, out, err = run(capsys, "repair", str(cfg), "--vary", "cbf.gamma", "--max-change", "4",
                         "--time-budget", "20", "--out", str(tmp_path / "r"), "--json")
    assert code == 0, err
    doc = json.loads(out)
    g = F(doc["parameters"]["cbf.gamma"])
    assert g >= g_b and F(1, 5) * (1 + F(doc["distance_falsified_below"])) < g_b
    code, out, err = run(capsys, "repair", str(cfg), "--vary", "cbf.gamma", "--domain", "cbf.gamma=0.1:0.3",
                         "--time-budget", "20", "--out", str(tmp_path / "r2"), "--json")
    assert code == 1, err
    doc = json.loads(out)
    assert doc["found"] is False and doc["certificate"] is None and "none exists" in doc["reason"]


def test_bad_keys_are_input_errors(capsys, tmp_path):
    cfg = write(tmp_path, "plain.toml", plain_text())
    code, out, err = run(capsys, "envelope", str(cfg), "--over", "ccc.nonsense", "--out", str(tmp_path / "e"))
    assert code == 2 and "ccc.nonsense" in err and "Traceback" not in err
    code, out, err = run(capsys, "envelope", str(cfg), "--over", "rho.tau", "--out", str(tmp_path / "e"))
    assert code == 2 and "rho.T" in err  # names the model's parameters
    code, out, err = run(capsys, "repair", str(cfg), "--vary", "ccc.delta", "--out", str(tmp_path / "r"))
    assert code == 2 and "tapered" in err


def test_axis_structures_are_stated_only_where_proven():
    from verify.envelope import AxisStructure, parse_axis

    cfg = parse_config(plain_text())
    assert parse_axis(cfg, "domain.v.hi").persists == "down"
    assert parse_axis(cfg, "domain.a1.lo").persists == "up"
    assert parse_axis(cfg, "domain.closing_max").structure is AxisStructure.MONOTONE
    assert parse_axis(cfg, "cbf.gamma").persists == "up"
    assert parse_axis(cfg, "ccc.beta").structure is AxisStructure.INTERVAL
    for key in ("ccc.h_st", "ccc.kappa", "rho.T", "rho.d0"):
        assert parse_axis(cfg, key).structure is AxisStructure.UNKNOWN


def test_braking_limit_is_not_monotone_under_an_implementation_with_age():
    # (R) quantifies over e_p in [-A u_up, A u_low]: a larger u_low enlarges E (docs/implementation.md)
    from verify.config import config_with, load_config
    from verify.envelope import AxisStructure, parse_axis

    cfg = load_config("touching_zero")
    assert parse_axis(cfg, "limits.max_decel").structure is AxisStructure.MONOTONE
    for impl in ({"dt_c": 0.1}, {"tau_a": 0.02}):
        robust = config_with(cfg, **impl)
        assert parse_axis(robust, "limits.max_decel").structure is AxisStructure.UNKNOWN
        assert parse_axis(robust, "limits.max_accel").structure is AxisStructure.MONOTONE


def test_tightest_time_headway_of_a_controller(tmp_path):
    """Synthesis: switch a braking rho to the time-headway family and tighten T (molnar law).

    With the molnar law, no limits and beta = 1/T0 the closed form gives the least certified
    alpha for each T; here alpha is fixed and T searched down: the certified end must satisfy
    the closed-form condition and the falsified end must violate it.
    """
    from verify.synthesis import tightest_rho

    beta, kappa, hst, d0, vmax, alpha = F(3, 10), F(6, 10), F(5), F(1), F(15), F(2)
    cfg = parse_config(molnar_text(alpha=alpha, beta=beta).replace('model = "time-headway"\nd0 = 1\nT = "3/2"',
                                                                   'model = "braking"\nd0 = 1\ntau = 1\na_e = 3\na_l = 3'))
    res = tightest_rho(cfg, "time-headway", "T", params={"d0": 1, "T": F(3, 2)}, range_=(F(1, 5), F(5, 3)),
                       out_dir=tmp_path / "s", time_budget=20, rel_width=F(1, 100), samples=5)
    br = res.rows[0].bracket
    assert res.exit_code == 0 and br.certified is not None and br.falsified is not None

    def closed_form_ok(T: F) -> bool:  # kappa T <= 1 on this range, beta <= 1/T
        return alpha >= (1 / T - beta) * vmax / (kappa * (hst - d0) + (1 - kappa * T) * vmax)

    T_c, T_f = br.certified.values["rho.T"], br.falsified.values["rho.T"]
    assert T_f < T_c and closed_form_ok(T_c) and not closed_form_ok(T_f)


def test_repair_two_gains_through_the_region_lands_on_the_closed_form(capsys, tmp_path):
    """(alpha, beta) is convex: the inner/outer polygons bracket the nearest distance, and the
    closed-form nearest distance (moving both gains up by the same relative step onto
    alpha = (1/T - beta) vmax / (kappa (h_st - d0) + (1 - kappa T) vmax)) lies in the bracket."""
    cfg = write(tmp_path, "molnar.toml", molnar_text())
    code, out, err = run(capsys, "repair", str(cfg), "--vary", "ccc.alpha,ccc.beta", "--max-change", "3",
                         "--time-budget", "10", "--out", str(tmp_path / "r"), "--json")
    assert code == 0, err
    doc = json.loads(out)
    T, kappa, hst, d0, vmax, a0, b0 = F(3, 2), F(6, 10), F(5), F(1), F(15), F(6, 10), F(3, 10)
    c = vmax / (kappa * (hst - d0) + (1 - kappa * T) * vmax)
    d_star = (c / T) / (a0 + b0 * c) - 1  # (1 + d) a0 = (1/T - (1 + d) b0) c
    assert F(doc["distance_falsified_below"]) <= d_star <= F(doc["distance"])
    a, b = F(doc["parameters"]["ccc.alpha"]), F(doc["parameters"]["ccc.beta"])
    assert a >= (1 / T - b) * c  # the repaired gains satisfy the closed form
    assert verify_certificate(load_certificate(Path(doc["certificate"]))).ok


def test_inconclusive_answers_are_undecided(capsys, tmp_path):
    """With no time for the provers the certified side is inconclusive: never counted as certified."""
    cfg = write(tmp_path, "plain.toml", plain_text())
    code, out, err = run(capsys, "envelope", str(cfg), "--over", "cbf.gamma", "--range", "0.1:1",
                         "--time-budget", "0.001", "--out", str(tmp_path / "e"), "--json")
    assert code == 3, err
    doc = json.loads(out)
    assert doc["certified"] is None
    assert all(p["verdict"] != "certified" for p in doc["points"])


def test_report_markdown_and_pdf_carry_the_bracket(capsys, tmp_path):
    pypdf = pytest.importorskip("pypdf")
    cfg = write(tmp_path, "plain.toml", plain_text())
    out_dir = tmp_path / "e"
    code, out, err = run(capsys, "envelope", str(cfg), "--over", "cbf.gamma", "--range", "0.1:1", "--rel-width", "0.05",
                         "--time-budget", "20", "--out", str(out_dir), "--pdf", "--json")
    assert code == 0, err
    doc = json.loads(out)
    md = (out_dir / "report.md").read_text()
    assert f"cbf.gamma = {doc['certified']['cbf.gamma']}" in md and "proven monotone" in md
    text = "".join(page.extract_text() for page in pypdf.PdfReader(str(out_dir / "report.pdf")).pages)
    assert "Certified envelope" in text and doc["falsified"]["cbf.gamma"] in text
    saved = json.loads((out_dir / "envelope.json").read_text())
    assert saved["kind"] == "envelope" and saved["config"]["sha256"] == doc["config"]["sha256"]
    from verify.certificate import canonical_digest

    assert saved["digest"] == canonical_digest(saved)


def test_plain_v_lo_staircase_over_gamma_is_a_certified_polygon(capsys, tmp_path):
    """Two monotone axes: for gamma below the least certified gamma the plain law fails at h = h_go
    only at low speed; m(h_go, v) = T alpha (v - vmax) + gamma (h_go - d0 - T v) >= 0 gives the
    least certified v_lo = (T alpha vmax - gamma (h_go - d0)) / (T (alpha - gamma))."""
    cfg = write(tmp_path, "plain.toml", plain_text())
    code, out, err = run(capsys, "envelope", str(cfg), "--over", "domain.v.lo", "--grid", "cbf.gamma=0.2,0.3",
                         "--rel-width", "0.005", "--time-budget", "20", "--out", str(tmp_path / "e"), "--json")
    assert code == 0, err
    doc = json.loads(out)
    assert doc["monotone"] is True and doc["staircase_certified"] is True and doc["direction"] == "down"
    T, alpha, vmax, d0, h_go = F(3, 2), F(1, 2), F(15), F(1), F(5) + F(15) / F(6, 10)
    for row in doc["rows"]:
        g = F(row["cbf.gamma"])
        v_star = (T * alpha * vmax - g * (h_go - d0)) / (T * (alpha - g))
        c, f = F(row["certified"]["domain.v.lo"]), F(row["falsified"]["domain.v.lo"])
        assert f < v_star <= c, (g, v_star, c, f)


def test_monotonicity_by_set_inclusion(tmp_path):
    """The argument behind 'monotone' for domain axes, checked on an envelope's own ends: the falsified
    end's counterexample stays an admissible state with the same negative exact margin in every larger
    domain, and sub-domains of the certified end certify."""
    from verify.engine import certify
    from verify.envelope import certified_envelope, with_value

    base = parse_config(plain_text(gamma=F(3, 10)))
    res = certified_envelope(base, ["domain.v.lo"], rel_width=F(1, 100), time_budget=20, out_dir=tmp_path / "e")
    br = res.rows[0].bracket
    c, f = br.certified.values["domain.v.lo"], br.falsified.values["domain.v.lo"]
    cx = {k: F(v) for k, v in br.falsified.counterexample.items()}
    for lower in (f / 2, F(0)):  # larger domains: v in [lower, vmax] contains v in [f, vmax]
        again = exact_margin(with_value(base, "domain.v.lo", lower), cx["h"], cx["v"], cx["v1"], cx["a1"])
        assert again is not None and again.margin == cx["margin"] < 0
    for higher in ((c + 15) / 2, c + 1):  # smaller domains certify
        assert certify(with_value(base, "domain.v.lo", higher), time_budget=20).verdict.value == "certified"


def test_a_tampered_log_is_not_believed(capsys, tmp_path):
    """Resuming from a log whose falsified end was edited: the end fails its exact re-check and is dropped."""
    cfg = write(tmp_path, "plain.toml", plain_text())
    args = ["envelope", str(cfg), "--over", "cbf.gamma", "--range", "0.1:1", "--rel-width", "0.05",
            "--time-budget", "20", "--out", str(tmp_path / "e"), "--json"]
    code, out, err = run(capsys, *args)
    first = json.loads(out)
    key = f"cbf.gamma={first['falsified']['cbf.gamma']}"
    log = tmp_path / "e" / "envelope.jsonl"
    lines = log.read_text().splitlines()
    for i, line in enumerate(lines[1:], start=1):
        rec = json.loads(line)
        if rec["key"] == key:
            rec["counterexample"]["margin"] = "-1"
            lines[i] = json.dumps(rec)
    log.write_text("\n".join(lines) + "\n")
    code, out, err = run(capsys, *args, "--resume")
    again = json.loads(out)
    assert code == 0 and again["falsified"] is None and again["status"] == "undecided-beyond"
    assert any("dropped" in n for n in again["notes"])
