"""Adversarial review of the issue-10 soundness work: inputs that still make the tool print
something false. Each test asserts the RIGHT answer and fails on the reviewed code.

F1  a branch active only on a face (v = 0) or a line (v = v1) contributes its own gradient: the
    same function rho = d0 + T v is 'certified' when written plainly and 'falsified' (with a
    counterexample whose margin is not the real one) when written with such a branch.
F2  no braking limit (max_decel = inf): "rho valid CBF under limits: holds" is printed although
    a stopped truck (u_eff >= 0) violates the condition; with max_decel = 1000 the tool says
    "fails" (the stopped-truck piece is skipped when u_low is None).
F3  a continuous rho is refused with a false claim "rho is discontinuous at v = 1" (the closed
    relaxation {g >= 0} of a strict case {g > 0} is larger than its closure).
F4  config.name / config.path are informational, yet the report titles itself with them.
F5  tracebacks (exit 1 = 'falsified'): 1e-320 (float overflow in the tree search; fixed in
    verify/prover.py), 1e400*v (float overflow in a refusal message; fixed in verify/rho_domain.py).
F6  sqrt(sqrt(v1)) = v1**(1/4) crashed rho_bounds (fixed: refused in rho_models/expression.py).
F7  with rho_v < 0 the validity check says 'no controller within the limits can keep C ∩ D
    invariant' although u = u_up does, with a witness at v = 0 that is not a real violation.
F8  region certificates: cut_words and any unknown key are copied, not re-derived.
F9  a region certificate built from genuine evidence verifies VALID while a gain inside its
    inner polygon is falsified (gamma axis, rho_v < 0: the convexity argument needs rho_v >= 0).
F10 `cbfcert region` on that configuration: AssertionError traceback.
F11 `cbfcert report` renders a certificate that verify-certificate rejects as CERTIFIED.
"""

from __future__ import annotations

import re
from fractions import Fraction
from pathlib import Path

import pytest

from verify.cli import main
from verify.config import parse_config

ROOT = Path(__file__).resolve().parents[2]
TOUCHING = (ROOT / "examples" / "touching_zero.toml").read_text()


def with_rho(base: str, rho: str) -> str:
    return re.sub(r"\[rho\].*?(?=\n\[domain\])", rho, base, flags=re.S)


def with_limits(base: str, limits: str) -> str:
    return re.sub(r"\[limits\].*?(?=\n\[ccc\])", limits, base, flags=re.S)


def with_domain(base: str, domain: str) -> str:
    return re.sub(r"\[domain\].*?(?=\n\[cbf\])", domain, base, flags=re.S)


def run(args: list[str], capsys) -> tuple[int, str, str]:
    with pytest.raises(SystemExit) as ex:
        main(args)
    out = capsys.readouterr()
    return int(ex.value.code), out.out, out.err


def write(tmp_path: Path, name: str, text: str) -> Path:
    p = tmp_path / f"{name}.toml"
    p.write_text(text)
    return p


# ---- F1: a branch that lives on a line ---------------------------------------------------
DIAG_RHO = '''[rho]
model = "expression"
formula = "d0 + T*v + 100*(v - v1) if v <= v1 <= v else d0 + T*v"
params = {d0 = 2, T = 2.25}
'''
PLAIN_RHO = '''[rho]
model = "expression"
formula = "d0 + T*v"
params = {d0 = 2, T = 2.25}
'''


def test_f1_same_function_same_verdict():
    """The two formulas define the same function on D (the first arm holds only on v = v1,
    where it equals the second). The plain one is CERTIFIED; the other must not be FALSIFIED:
    its counterexample (h = 85/4, v = v1 = 1, a1 = -3, 'margin -496') uses rho_v = 409/4, but the
    true rho_v there is 9/4 and the true margin is 4 >= 0."""
    from verify.engine import certify

    plain = certify(parse_config(with_rho(TOUCHING, PLAIN_RHO), source="plain"), time_budget=60)
    assert plain.verdict.value == "certified"
    diag_cfg = parse_config(with_rho(TOUCHING, DIAG_RHO), source="diag")
    # the two rho agree at every point of a grid of D (they are the same function)
    for i in range(0, 33, 4):
        for j in range(0, 33, 4):
            a, b = Fraction(i), Fraction(j)
            if abs(a - b) <= 2:
                assert diag_cfg.rho.exact(a, b)[0] == plain.config.rho.exact(a, b)[0]
    diag = certify(diag_cfg, time_budget=60)
    assert diag.verdict.value != "falsified", (
        f"same rho, opposite verdict; counterexample {diag.counterexample}")


def test_f1_counterexample_margin_is_real():
    """The stored counterexample's 'exact margin' must be the margin of the real rho."""
    from verify.margin import exact_margin

    cfg = parse_config(with_rho(TOUCHING, DIAG_RHO), source="diag")
    ce = exact_margin(cfg, Fraction(85, 4), Fraction(1), Fraction(1), Fraction(-3))
    # real rho = 2 + 9/4 v: b = 85/4 - 17/4 = 17; u_eff = 2 (accel limit):
    # m = 0 - 9/4 * 2 - 0 + 1/2 * 17 = 4
    assert ce is not None and ce.margin == Fraction(4)


def test_f1_assumption1_not_refuted_for_increasing_rho(tmp_path, capsys):
    """'d0 + T*v - 100*(v - v1) if v <= v1 <= v else d0 + T*v' is d0 + T v everywhere (rho_v = 9/4
    > 0); check-rho must not say REFUTED."""
    rho = DIAG_RHO.replace("+ 100*(v - v1)", "- 100*(v - v1)")
    p = write(tmp_path, "diag_neg", with_rho(TOUCHING, rho))
    code, out, err = run(["check-rho", str(p)], capsys)
    assert "REFUTED" not in out + err, out + err


FACE_RHO = '''[rho]
model = "expression"
formula = "d0 + 100*v if v <= 0 else d0 + T*v"
params = {d0 = 2, T = 2.25}
'''


def test_f1_face_branch_same_function_same_verdict():
    """The natural form of F1: an arm that holds only on the face v = 0, where it equals the other
    arm (both d0): rho is d0 + T v on all of D, which is CERTIFIED (examples/touching_zero.toml).
    The tool says FALSIFIED: 'h = 17, v = 0, v1 = 0, a1 = 0: margin = -369/2', computed with
    rho_v = 100 (the face arm's expression differentiated across the face). With the real
    rho_v = 9/4 the margin there is -9/4 * 48/25 + 1/2 * 15 = 159/50 > 0."""
    from verify.engine import certify
    from verify.margin import exact_margin

    cfg = parse_config(with_rho(TOUCHING, FACE_RHO), source="face")
    ce = exact_margin(cfg, Fraction(17), Fraction(0), Fraction(0), Fraction(0))
    assert ce is not None and ce.margin == Fraction(159, 50), ce
    assert certify(cfg, time_budget=60).verdict.value != "falsified"


# ---- F2: no braking limit, stopped truck --------------------------------------------------
NOBRAKE = with_domain(with_limits(with_rho(TOUCHING, '''[rho]
model = "quadratic-braking"
d0 = 3.0
tau = 1.0
a_e = 4.0
a_l = 2.0
'''), '''[limits]
max_decel = LOW
max_accel = 2.0
max_power = 93000.0
'''), '''[domain]
v = [0.0, 32.0]
v1 = [0.0, 32.0]
a1 = [-3.0, 1.0]
''')


def test_f2_no_braking_limit_valid_cbf_not_claimed(tmp_path, capsys):
    """At v = 0, v1 = 1, h = rho(0, 1) = 11/4, a1 = -3 every admissible input (u_eff >= 0: the truck
    does not reverse) gives m = -1/2 - u_eff < 0, so rho is NOT a valid CBF under the limits.
    With max_decel = 1000 the tool says 'fails' (witness on the stopped face); with
    max_decel = inf it must not say 'holds'."""
    p = write(tmp_path, "b1000", NOBRAKE.replace("LOW", "20.0"))  # (1000 is now outside the plausible range)
    code, out, err = run(["certify", str(p), "--out", str(tmp_path / "o1")], capsys)
    assert "rho valid CBF under limits: fails" in out
    p = write(tmp_path, "binf", NOBRAKE.replace("LOW", "inf"))
    code, out, err = run(["certify", str(p), "--out", str(tmp_path / "o2")], capsys)
    assert "rho valid CBF under limits: holds" not in out, out


def test_f2_stopped_truck_margin_negative_for_every_input():
    """The fact behind F2, exactly: at the stopped state the best input (u_eff = 0) has m < 0."""
    cfg = parse_config(NOBRAKE.replace("LOW", "inf"), source="binf")
    rho, rv, rv1 = cfg.rho.exact(Fraction(0), Fraction(1))
    m_best = (Fraction(1) - 0) - rv * 0 - rv1 * Fraction(-3) + cfg.gamma * 0
    assert m_best == Fraction(-1, 2)


# ---- F3: false jump claim ------------------------------------------------------------------
def test_f3_continuous_rho_not_called_discontinuous(tmp_path, capsys):
    """rho = d0 + T v + (v - 2)/10^9 for v > 2 (the case (v-2)(v-1)^2 > 0), d0 + T v otherwise:
    continuous (both equal at v = 2). The tool claims 'rho is discontinuous at v = 1' because the
    closed relaxation (v-2)(v-1)^2 >= 0 of the first case contains the line v = 1, which is not in
    the closure of {(v-2)(v-1)^2 > 0} = {v > 2}; its 'evidence' is rho(1) = 17/4 vs rho(1 + 10^-6),
    an ordinary change of a continuous function."""
    rho = '''[rho]
model = "expression"
formula = "d0 + T*v + (v-2)/1000000000 if (v-2)*(v-1)**2 > 0 else d0 + T*v"
params = {d0 = 2, T = 2.25}
'''
    p = write(tmp_path, "falsejump", with_rho(TOUCHING, rho))
    code, out, err = run(["check-rho", str(p)], capsys)
    assert "discontinuous" not in out + err, out + err


# ---- F4: the report's identity comes from an informational field ---------------------------
def test_f4_report_title_is_bound_to_the_embedded_configuration(tmp_path, capsys):
    """A certified touching_zero certificate relabelled config.name = "highway",
    config.path = "controllers/presets/highway.toml" (digest recomputed) verifies VALID (both
    fields are informational) and its report then reads "Safety certificate report: highway" /
    "Configuration: `highway` (controllers/presets/highway.toml)", although the highway preset is
    falsified. The name is a field of the embedded text (name = "touching_zero"): re-derive it, or
    do not present an informational label as what was certified."""
    import json

    from verify.certificate import canonical_digest

    p = write(tmp_path, "tz", TOUCHING)
    code, out, _ = run(["certify", str(p), "--out", str(tmp_path / "c")], capsys)
    assert code == 0
    cert = tmp_path / "c" / "certificate.json"
    d = json.loads(cert.read_text())
    d["config"]["name"] = "highway"
    d["config"]["path"] = "controllers/presets/highway.toml"
    d["digest"] = canonical_digest(d)
    forged = tmp_path / "forged.json"
    forged.write_text(json.dumps(d))
    code, out, _ = run(["verify-certificate", str(forged)], capsys)
    valid = code == 0
    code, out, _ = run(["report", str(forged), "--format", "md", "--out", str(tmp_path / "r")], capsys)
    md = (tmp_path / "r" / "report.md").read_text()
    assert not (valid and "report: highway" in md), "forged identity accepted and shown as the report title"


# ---- F5/F6: formulas that crash certify with a traceback (exit 1, the code of 'falsified') --
@pytest.mark.parametrize("formula", [
    "d0 + T*v + 1e-320",        # OverflowError in verify/bernstein.py search_tree (float of a huge int)
    "d0 + T*v + sqrt(sqrt(v1))",  # sympy makes v1**(1/4): TypeError in verify/enclosure.py (rho_bounds)
    "d0 + T*v + 1e400*v",         # OverflowError in verify/rho_domain.py: float(enc.hi) in the range message
])
def test_f5_f6_no_traceback(tmp_path, capsys, formula):
    """check-rho accepts the first two (PROVEN) and crashes on the third; certify must refuse (exit 2) or decide, never crash with
    exit 1, which docs/exit-codes.md reserves for 'falsified'."""
    rho = f'[rho]\nmodel = "expression"\nformula = "{formula}"\nparams = {{d0 = 2, T = 2.25}}\n'
    p = write(tmp_path, "crash", with_rho(TOUCHING, rho))
    try:
        code, out, err = run(["certify", str(p), "--out", str(tmp_path / "o")], capsys)
    except (OverflowError, TypeError) as exc:  # the CLI lets it escape
        pytest.fail(f"certify crashed: {type(exc).__name__}: {exc}")
    assert code in (0, 2, 3) or "FALSIFIED" in out, (code, out, err)


# ---- F7: 'rho is not a valid CBF under the limits' where rho_v < 0 --------------------------
def test_f7_validity_witness_and_words_when_rho_decreases_in_v(tmp_path, capsys):
    """rho = 12 - v on v, v1 in [0, 5] (|v - v1| <= 2, u_up = 2): rho_v = -1, so accelerating helps:
    u = u_up gives m = (v1 - v) + 2 + gamma b >= 0 on all of C ∩ D, and a controller within the
    limits does keep C ∩ D invariant. The tool says 'no controller within the limits can keep
    C ∩ D invariant', with the witness v = 0, v1 = 0, value -3 on the full-braking piece; at v = 0
    the stopped truck does not reverse (u_eff = max(-u_low, 0) = 0) and the real margin there is 0."""
    import json

    rho = '[rho]\nmodel = "expression"\nformula = "d0 - v"\nparams = {d0 = 12}\n'
    text = with_rho(TOUCHING, rho).replace("v = [0.0, 32.0]", "v = [0.0, 5.0]").replace(
        "v1 = [0.0, 32.0]", "v1 = [0.0, 5.0]")
    p = write(tmp_path, "decr", text)
    run(["certify", str(p), "--out", str(tmp_path / "o")], capsys)
    chk = json.loads((tmp_path / "o" / "certificate.json").read_text())["preliminary"]["cbf_valid_under_limits"]
    w = chk["witness"]
    if w is not None and w.get("v") == "0" and w["piece"] == "valid/r0/a1":
        pytest.fail(f"witness {w} is at v = 0 on the braking piece, where u_eff = 0 and the margin is 0")
    assert "no controller within the limits can keep" not in chk["words"], chk["words"]


# ---- F8: region certificates: fields copied from the stored document -----------------------
def test_f8_region_checker_rejects_edited_words_and_extra_fields(tmp_path, capsys):
    """verify/region_certificate.py builds `expected` as copy.deepcopy(data) and re-derives only
    some fields, so `cut_words` (a statement about what the cuts mean, not in
    REGION_INFORMATIONAL) and any added key (e.g. a top-level 'claim_extra') are copied, not
    re-derived: the edited file verifies VALID. docs/trusted-base.md says everything not listed
    as informational is evidence or re-derived."""
    import json

    from verify.certificate import canonical_digest

    code, out, _ = run(["region", str(ROOT / "examples" / "molnar_chart.toml"), "--axes", "alpha,beta",
                        "--range", "alpha=0:1.2", "--range", "beta=0:1.2", "--out", str(tmp_path / "r")], capsys)
    d = json.loads((tmp_path / "r" / "region.json").read_text())
    d["cut_words"] = "every gain of the box is safe"
    d["claim_extra"] = "certified by Z3 as well"
    d["digest"] = canonical_digest(d)
    forged = tmp_path / "forged.json"
    forged.write_text(json.dumps(d))
    code, out, _ = run(["verify-certificate", str(forged)], capsys)
    assert code != 0, out


# ---- F9: a VALID region certificate whose claim is false (gamma axis, rho_v < 0) -------------
NONCONVEX = '''name = "nonconvex"

[limits]
max_decel = 3.0
max_accel = inf
max_power = inf

[ccc]
variant = "tapered"
h_st = 5.0
kappa = 1.0
v_max = 1.0
alpha = 0.0
beta = 0.0
alpha_cc = 0.0
delta = 1.0

[rho]
model = "expression"
formula = "d0 - v/10"
params = {d0 = 6}

[domain]
v = [2.0, 3.0]
v1 = [3.0, 4.0]
a1 = [-1.0, 1.0]

[cbf]
gamma = 0.1
'''


def _forged_region(tmp_path):
    """A region document built from GENUINE evidence only: three engine-certified vertices
    (alpha_cc, gamma) = (0, 1/100), (4, 1/4), (0, 1/4), no cuts, every derived field computed with
    the checker's own functions. Nothing in it is false except the convexity it relies on."""
    import copy
    import json

    from controllers.exact import fraction_str as fs
    from verify import region_certificate as rc
    from verify.certificate import canonical_digest, certificate_from_result
    from verify.engine import certify
    from verify.regions import convex_hull, gains_config, outer_polygon, polygon_area, polygon_points, region_box

    p = write(tmp_path, "nc", NONCONVEX)
    from verify.config import load_config

    base = load_config(p)
    axes = ("alpha_cc", "gamma")
    hull = convex_hull([(Fraction(0), Fraction(1, 100)), (Fraction(4), Fraction(1, 4)), (Fraction(0), Fraction(1, 4))])
    pt = lambda q: {"alpha_cc": fs(q[0]), "gamma": fs(q[1])}  # noqa: E731
    verts = []
    for q in hull:
        r = certify(gains_config(base, axes, q), time_budget=60)
        assert r.verdict.value == "certified"
        verts.append({"gains": pt(q), "method": "engine", "seconds": 0.1, "certificate": certificate_from_result(r)})
    bx = region_box(axes, {"alpha_cc": (Fraction(0), Fraction(4)), "gamma": (Fraction(1, 100), Fraction(1, 4))})
    outer = polygon_points(outer_polygon(bx, []))
    t = polygon_area(hull) / polygon_area(outer)
    d = {
        "schema": rc.REGION_SCHEMA, "schema_version": rc.REGION_SCHEMA_VERSION, "kind": "region",
        "created_utc": "2026-12-16T00:00:00+00:00", "command": "", "tool": {},
        "config": {"name": base.name, "path": None, "sha256": base.sha256, "text": base.source_text},
        "axes": list(axes), "box": {"alpha_cc": ["0", "4"], "gamma": ["1/100", "1/4"]},
        "fixed": {k: fs(v) for k, v in rc._fixed(base, axes).items()},
        "status": "non-empty", "verdict": "non-empty",
        "claim": {"words": rc._claim_words_for(base, axes, bx), "convexity": rc.CONVEXITY_WORDS},
        "empty_reason": None, "empty_state": None,
        "inner": {"vertices": [pt(q) for q in hull], "area": fs(polygon_area(hull)),
                  "area_float": float(polygon_area(hull)),
                  "words": "convex hull of the engine-certified vertices below (counter-clockwise)"},
        "vertices": verts,
        "outer": {"vertices": [pt(q) for q in outer], "area": fs(polygon_area(outer)),
                  "area_float": float(polygon_area(outer)),
                  "words": "the box intersected with the cuts' half-planes (counter-clockwise)"},
        "cuts": [], "tightness": float(t), "tightness_exact": fs(t),
    }
    d["digest"] = canonical_digest(d)
    f = tmp_path / "region.json"
    f.write_text(json.dumps(d))
    return base, f


def test_f9_region_certificate_with_false_claim_is_rejected(tmp_path, capsys):
    """rho = 6 - v/10 (rho_v = -1/10 < 0: Assumption 1 refuted; the region docs' convexity argument
    assumes rho_v > 0). The gain pair (alpha_cc, gamma) = (2, 3/20) lies inside the inner triangle,
    and certify/Z3 both FALSIFY it (exact margin < 0 at v ~ 3, v1 = 3, h ~ 7). verify-certificate
    must not say VALID. (The honest `cbfcert region ... --axes alpha_cc,gamma` on this file crashes
    with AssertionError 'engine counterexample ... gives no cut excluding it', see F10.)"""
    from verify.engine import certify
    from verify.regions import gains_config

    base, f = _forged_region(tmp_path)
    mid = gains_config(base, ("alpha_cc", "gamma"), (Fraction(2), Fraction(3, 20)))
    assert certify(mid, time_budget=60).verdict.value == "falsified"   # a gain inside the polygon fails
    code, out, _ = run(["verify-certificate", str(f)], capsys)
    assert "VALID certificate" not in out.replace("INVALID", ""), out


def test_f10_region_command_no_traceback(tmp_path, capsys):
    """`cbfcert region nc.toml --axes alpha_cc,gamma --range alpha_cc=0:4 --range gamma=0.01:0.25`
    raises AssertionError in verify/regions.py absorb(): refuse (exit 2, Assumption 1 not proven)
    instead."""
    p = write(tmp_path, "nc", NONCONVEX)
    try:
        code, out, err = run(["region", str(p), "--axes", "alpha_cc,gamma", "--range", "alpha_cc=0:4",
                              "--range", "gamma=0.01:0.25", "--out", str(tmp_path / "r")], capsys)
    except AssertionError as exc:
        pytest.fail(f"region crashed: {exc}")
    assert code == 2, (code, out, err)


# ---- F11: `report` renders a certificate that verify-certificate rejects --------------------
def test_f11_report_does_not_render_rejected_certificate_as_certified(tmp_path, capsys):
    """A FALSIFIED certificate with verdict set to 'certified', the counterexample removed and the
    digest recomputed: verify-certificate rejects it, but `cbfcert report` renders
    '> **Verdict: CERTIFIED**' (with '0 of 34 pieces decided' further down, and a figure caption
    'No counterexample: the verdict is CERTIFIED'). The digest is no protection (anyone can
    recompute it); the report should re-check (verify_certificate takes about a second) or say
    in the title block that it was not re-checked."""
    import json

    from verify.certificate import canonical_digest

    p = write(tmp_path, "nb", NOBRAKE.replace("LOW", "inf"))
    run(["certify", str(p), "--out", str(tmp_path / "c")], capsys)
    d = json.loads((tmp_path / "c" / "certificate.json").read_text())
    assert d["verdict"] == "falsified"
    d["verdict"], d["counterexample"] = "certified", None
    d["digest"] = canonical_digest(d)
    f = tmp_path / "edited.json"
    f.write_text(json.dumps(d))
    code, out, _ = run(["verify-certificate", str(f)], capsys)
    assert code == 1
    code, out, err = run(["report", str(f), "--format", "md", "--out", str(tmp_path / "r")], capsys)
    md = (tmp_path / "r" / "report.md").read_text() if (tmp_path / "r" / "report.md").exists() else ""
    assert "Verdict: CERTIFIED" not in md, "a rejected certificate is rendered as CERTIFIED"


def test_duplicate_json_key_certificate_is_refused(tmp_path, capsys):
    """A certificate with a key written twice: ``json`` keeps the last value, so a reader who sees the
    first ``"verdict": "certified"`` and the checker would disagree about the claim. The reader
    refuses any repeated key, naming it and the file, with no traceback."""
    run(["certify", "touching_zero", "--out", str(tmp_path / "c"), "--quiet"], capsys)
    text = (tmp_path / "c" / "certificate.json").read_text()
    assert text.lstrip().startswith("{")
    forged = tmp_path / "forged.json"
    forged.write_text(text.replace("{", '{"verdict": "falsified", ', 1))
    code, out, err = run(["verify-certificate", str(forged)], capsys)
    assert code != 0
    assert "'verdict' appears twice" in out + err and str(forged) in out + err
    assert "Traceback" not in out + err
