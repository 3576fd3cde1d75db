"""Soundness regressions: each input that once made the tool print something false.

Every case was reproduced on an earlier version (formulas that fooled Assumption 1 and the
engine, a forged certificate that verified, claim fields not bound to the evidence, a
tolerance claim stated too strongly, an empty domain). Each test asserts the right answer:
refused (exit 2), refuted, falsified, or rejected by ``verify-certificate``.
"""

from __future__ import annotations

import copy
import json
import re
from fractions import Fraction
from pathlib import Path

import pytest

from verify.certificate import canonical_digest, certificate_from_result
from verify.checker import verify_certificate
from verify.cli import main
from verify.config import load_config, parse_config
from verify.engine import certify

ROOT = Path(__file__).resolve().parents[2]
TOUCHING = (ROOT / "examples" / "touching_zero.toml").read_text()
HIGHWAY = (ROOT / "controllers" / "presets" / "highway.toml").read_text()


def with_rho(base: str, rho: str, domain: str | None = None) -> str:
    text = re.sub(r"\[rho\].*?(?=\n\[domain\]|\n# The verification domain)", rho, base, flags=re.S)
    if domain is not None:
        text = re.sub(r"\[domain\].*?(?=\n\[cbf\]|\n# )", domain, text, flags=re.S)
    return text


def run(args: list[str], capsys) -> tuple[int, str, str]:
    with pytest.raises(SystemExit) as ex:
        main(args)
    out = capsys.readouterr()
    return int(ex.value.code), out.out, out.err


def write(tmp_path: Path, name: str, text: str) -> Path:
    p = tmp_path / f"{name}.toml"
    p.write_text(text)
    return p


# ---- A. formulas that fooled Assumption 1 and the engine -----------------------------------
FACE = with_rho(TOUCHING, '[rho]\nmodel = "expression"\n'
                'formula = "d0 + T*v if v1 > 0 else d0 + T*v - c*max(0, min(v, 2.5 - v))"\n'
                'params = {d0 = 2, T = 2.25, c = 3.375}\n')
JUMP = with_rho(TOUCHING, '[rho]\nmodel = "expression"\n'
                'formula = "d0 + T*v + c*max(0, min(v1 - 2.5, 5 - v1)) if v > 1 else d0 + T*v"\n'
                'params = {d0 = 2, T = 2.25, c = 3.375}\n')


@pytest.mark.parametrize("cmd", ["check-rho", "certify"])
def test_branch_active_only_on_a_face_is_not_dropped(tmp_path, capsys, cmd):
    # at v1 = 0, v = 1 the formula gives rho = 7/8 while the v1 > 0 arm tends to 17/4: a jump
    code, out, err = run([cmd, str(write(tmp_path, "face", FACE)), "--out" if cmd == "certify" else "--json",
                          *([str(tmp_path / "o")] if cmd == "certify" else [])], capsys)
    assert code == 2, out + err
    assert "discontinuous at v = 1 m/s, v1 = 0 m/s" in err
    # the formula's own value there, and the limit along a segment where the v1 > 0 arm holds
    assert "the formula gives rho = 7/8 m there" in err and "tends to 17/4 m" in err
    assert "Traceback" not in err
    assert not (tmp_path / "o" / "certificate.json").exists()


def test_jump_between_sampled_points_is_refused_with_exact_point_and_size(tmp_path, capsys):
    code, out, err = run(["check-rho", str(write(tmp_path, "jump", JUMP))], capsys)
    assert code == 2, out + err
    m = re.search(r"discontinuous at v = 1 m/s, v1 = (\S+) m/s .*gives rho = (\S+) m there.*tends to (\S+) m", err)
    assert m, err
    v1, here, limit = Fraction(m.group(1)), Fraction(m.group(2)), Fraction(m.group(3))
    assert Fraction(5, 2) < v1 < 5
    assert limit - here == Fraction(27, 8) * min(v1 - Fraction(5, 2), 5 - v1)  # the exact jump there


def test_continuous_piecewise_rho_is_accepted_and_evaluations_agree():
    # the same shape, but the arms agree where the condition switches: accepted
    text = with_rho(TOUCHING, '[rho]\nmodel = "expression"\n'
                    'formula = "d0 + T*v + c*max(0, v - 1) if v > 1 else d0 + T*v"\n'
                    'params = {d0 = 2, T = 2.25, c = 0.5}\n')
    cfg = parse_config(text)
    import numpy as np

    for v, v1 in [(Fraction(1), Fraction(0)), (Fraction(1), Fraction(3)), (Fraction(5, 2), Fraction(2))]:
        exact = cfg.rho.exact(v, v1)[0]
        assert float(exact) == pytest.approx(float(cfg.rho(np.array([float(v)]), np.array([float(v1)]))[0]))


def test_irrational_constant_is_refused_not_a_traceback(tmp_path, capsys):
    text = with_rho(TOUCHING, '[rho]\nmodel = "expression"\nformula = "d0 + sqrt(5)*v"\nparams = {d0 = 2}\n')
    code, out, err = run(["certify", str(write(tmp_path, "sqrt5", text)), "--out", str(tmp_path / "o")], capsys)
    assert code == 2
    assert "the constant sqrt(5) is not rational" in err and "Traceback" not in err


def test_sqrt_of_negative_on_the_domain_is_refused(tmp_path, capsys):
    text = with_rho(TOUCHING, '[rho]\nmodel = "expression"\nformula = "d0 + T*v + sqrt(v - 10)"\n'
                    'params = {d0 = 2, T = 2}\n')
    code, out, err = run(["check-rho", str(write(tmp_path, "neg", text))], capsys)
    assert code == 2
    assert "rho is not defined at v = 0 m/s" in err


# ---- B. non-polynomial rho ---------------------------------------------------------------
SQRT_HIGHWAY = with_rho(HIGHWAY, '[rho]\nmodel = "expression"\nformula = "d0 + v**2/6 + sqrt(v + 4) - 2"\n'
                        'params = {d0 = 3}\n')


def test_forged_certificate_for_sqrt_rho_is_rejected():
    """Rebuild the pieces of a (truly falsified) sqrt rho, give each a trivial Bernstein tree,
    claim 'certified' and recompute the digest: verify-certificate must reject it."""
    first = certify(parse_config(SQRT_HIGHWAY), time_budget=20)  # stops at the first confirmed one
    assert first.verdict.value == "falsified" and first.counterexample.margin < 0
    res = certify(parse_config(SQRT_HIGHWAY), time_budget=20, worst_counterexample=True)
    assert res.verdict.value == "falsified"
    assert res.counterexample.margin == -32  # the worst state: full speed, lead stopped
    doc = certificate_from_result(res)
    forged = copy.deepcopy(doc)
    from verify.pieces import build_pieces

    pset = build_pieces(parse_config(SQRT_HIGHWAY))
    assert pset.pieces and not any(pc.polynomial for pc in pset.pieces)
    forged["pieces"] = [{**pc.describe(), "status": "proven", "tolerance": None, "method": "bernstein",
                         "seconds": 0.0, "boxes": 1, "reason": "",
                         "certificate": {"method": "bernstein", "tree": ["P"]}} for pc in pset.pieces]
    forged["verdict"], forged["counterexample"] = "certified", None
    forged["digest"] = canonical_digest(forged)
    rep = verify_certificate(forged)
    assert not rep.ok
    failed = dict(rep.failures())
    assert "non-polynomial piece" in failed["piece-certificates"]
    assert "verdict" in failed


def test_preliminary_checks_are_never_vacuously_true_for_sqrt_rho():
    # rho(0, 0) = -1 < 0 and full braking has margin about -25 at v = 32, v1 = 0
    text = with_rho(TOUCHING, '[rho]\nmodel = "expression"\nformula = "T*v - 1 + (sqrt(v + 1) - 1)/1000"\n'
                    'params = {T = 2.25}\n', '[domain]\nv = [0.0, 32.0]\nv1 = [0.0, 32.0]\na1 = [-3.0, 2.0]\n')
    res = certify(parse_config(text), time_budget=20)
    assert res.collision_free.holds is False
    assert res.collision_free.witness["value_upper_bound"] == "-1"
    assert res.cbf_valid.holds is False
    # the counterexample is irrational there and confirmed by rigorous enclosure
    assert res.verdict.value == "falsified"
    assert res.counterexample.margin < -25
    doc = certificate_from_result(res)
    assert verify_certificate(doc).ok


def test_undecided_preliminary_checks_are_null_not_false(tmp_path, capsys):
    cfg = write(tmp_path, "sqrthw", SQRT_HIGHWAY)
    code, out, err = run(["certify", str(cfg), "--json", "--out", str(tmp_path / "o"), "--time-budget", "5"], capsys)
    data = json.loads(out)
    for key in ("cbf_valid_under_limits", "collision_free_set"):
        assert data[key] in (True, False, None)
    doc = json.loads((tmp_path / "o" / "certificate.json").read_text())
    assert doc["preliminary"]["collision_free_set"]["holds"] in (True, None)  # rho > 0 here
    assert "None" not in out


# ---- C. certificate fields bound to the evidence -------------------------------------------
@pytest.fixture(scope="module")
def touching_doc() -> dict:
    return certificate_from_result(certify(load_config(ROOT / "examples" / "touching_zero.toml")))


def _edit(doc: dict, fn) -> dict:
    d = copy.deepcopy(doc)
    fn(d)
    d["digest"] = canonical_digest(d)
    return d


@pytest.mark.parametrize("name,fn", [
    ("claim words", lambda d: d["claim"].__setitem__("words", d["claim"]["words"] + " for all speed pairs")),
    ("closing_max removed", lambda d: d["domain"].__setitem__("closing_max", None)),
    ("alpha in the parameter table", lambda d: d["parameters"]["ccc"].__setitem__("alpha", "1/2")),
    ("invariant set", lambda d: d.__setitem__("invariant_set", "C")),
    ("holds true without pieces", lambda d: d["preliminary"]["collision_free_set"].update(holds=True, pieces=[])),
    ("integration established", lambda d: d["integration"]["premises"][0].__setitem__("statement", "x")),
    ("tolerance added", lambda d: d.__setitem__("tolerance", "1/100")),
])
def test_claim_bearing_edits_are_rejected_even_with_the_digest_recomputed(touching_doc, name, fn):
    assert verify_certificate(touching_doc).ok
    rep = verify_certificate(_edit(touching_doc, fn))
    assert not rep.ok, name


def test_informational_edits_are_accepted(touching_doc):
    d = _edit(touching_doc, lambda d: d.update(created_utc="2000-01-01T00:00:00+00:00", command="x",
                                                timings={}, seconds=0.0))
    assert verify_certificate(d).ok


def test_tolerance_claim_is_the_weaker_correct_statement():
    res = certify(load_config(ROOT / "controllers" / "presets" / "highway.toml"), tolerance=Fraction(100))
    doc = certificate_from_result(res)
    assert doc["verdict"] == "certified-with-tolerance"
    assert doc["integration"]["established"] is False
    assert doc["integration"]["established_with_tolerance"] is True
    assert "m(u_filter) >= m(sat(u_CCC)) >= 0" not in json.dumps(doc["integration"])
    assert "inflated" in doc["invariant_set"] and "NOT" in doc["invariant_set"]
    assert doc["domain"]["b_lo"] == "-200"  # the pieces cover the inflated set b >= -eps/gamma
    lows = [Fraction(p["box"][0][0]) for p in doc["pieces"]]
    assert min(lows) == -200  # (law regions and h >= 0 tighten b on some pieces)
    assert verify_certificate(doc).ok


def test_falsified_certificate_verifies_by_its_counterexample_alone():
    res = certify(load_config(ROOT / "controllers" / "presets" / "highway.toml"))
    assert res.verdict.value == "falsified"
    rep = verify_certificate(certificate_from_result(res))
    assert rep.ok, rep.failures()
    assert "coverage" not in dict((n, m) for n, _, m in rep.checks)


def test_certified_with_negative_rho_somewhere_verifies():
    # quadratic-braking rho < 0 on part of D: coverage samples must lie in C ∩ D (h >= 0)
    text = """name = "negrho"
[limits]
max_decel = inf
max_accel = inf
max_power = inf
[ccc]
variant = "plain"
h_st = 5
kappa = 0.5
v_max = 10
alpha = 1
beta = 0.5
[rho]
model = "quadratic-braking"
d0 = 3
tau = 1
a_e = 4
a_l = 4
[domain]
v = [0, 10]
v1 = [0, 10]
a1 = [-1, 1]
[cbf]
gamma = 2
"""
    res = certify(parse_config(text), time_budget=60)
    assert res.verdict.value == "certified"
    assert res.piece_set.rho_min < 0
    rep = verify_certificate(certificate_from_result(res))
    assert rep.ok, rep.failures()


def test_empty_domain_is_refused_naming_the_bounds(tmp_path, capsys):
    text = with_rho(TOUCHING, '[rho]\nmodel = "time-headway"\nd0 = 2.0\nT = 2.25\n',
                    '[domain]\nv = [0.0, 1.0]\nv1 = [5.0, 10.0]\na1 = [-3.0, 2.0]\nclosing_max = 1.0\n')
    code, out, err = run(["certify", str(write(tmp_path, "empty", text)), "--out", str(tmp_path / "o")], capsys)
    assert code == 2
    assert "domain is empty" in err and "closing_max = 1.0" in err and "Traceback" not in err


# ---- D. the claim says exactly what is proven ----------------------------------------------
def test_claim_states_relative_invariance_and_which_bounds_are_assumed(touching_doc):
    claim = touching_doc["claim"]
    assert "relative" in claim["words"] and "stays in D" in claim["words"]
    kinds = {b["bound"]: b["kind"] for b in claim["domain_bounds"]}
    assert kinds["v >= 0 m/s"] == "kept by the controller"
    assert kinds["v <= 32 m/s"] == "kept by the controller"  # v_max = 32: u_CCC <= 0 for v >= 32
    assert kinds["|v - v1| <= 2 m/s"] == "assumed"
    assert kinds["a1 in [-3, 2] m/s^2"] == "traffic assumption"


def test_implausibly_large_rho_is_refused_not_an_overflow(tmp_path, capsys):
    text = with_rho(TOUCHING, '[rho]\nmodel = "expression"\nformula = "1e308*v + 1e308"\nparams = {}\n')
    code, out, err = run(["certify", str(write(tmp_path, "huge", text)), "--out", str(tmp_path / "o")], capsys)
    assert code == 2
    assert "plausible range" in err and "Traceback" not in err


def test_sqrt_rho_preliminary_checks_proven_by_interval_bounds_and_forgery_rejected():
    # rho = d0 + v^2/6 + sqrt(v + 4) - 2 > 0: collision-free proven by exact interval bounds,
    # which verify-certificate re-runs; the same "proof" claimed where rho(0, 0) = -1 is rejected
    res = certify(parse_config(SQRT_HIGHWAY), time_budget=20)
    assert res.collision_free.holds is True
    assert verify_certificate(certificate_from_result(res)).ok
    text = with_rho(TOUCHING, '[rho]\nmodel = "expression"\nformula = "T*v - 1 + (sqrt(v + 1) - 1)/1000"\n'
                    'params = {T = 2.25}\n', '[domain]\nv = [0.0, 32.0]\nv1 = [0.0, 32.0]\na1 = [-3.0, 2.0]\n')
    doc = certificate_from_result(certify(parse_config(text), time_budget=20))
    from verify.preliminary import INTERVAL_CERTIFICATE

    def forge(d):
        c = d["preliminary"]["collision_free_set"]
        c.update(holds=True, witness=None, words="rho >= 0 on D, so every state of C ∩ D has h >= 0 "
                                                  "(C ∩ D excludes collision)")
        for p in c["pieces"]:
            p.update(status="proven", certificate=dict(INTERVAL_CERTIFICATE))

    rep = verify_certificate(_edit(doc, forge))
    assert not rep.ok
    assert "non-polynomial piece not proven" in dict(rep.failures())["collision_free_set"]


def test_domain_view_of_rho_regains_its_branches_when_the_domain_grows():
    """The Config verifies over the branches that matter on its D (a branch with no point in D is
    set aside). Changing the domain must re-analyse the full formula: a branch set aside on
    v <= 10 applies on v <= 32 and must be back, or its states would never be checked."""
    from verify.config import config_with

    text = with_rho(TOUCHING, '[rho]\nmodel = "expression"\n'
                    'formula = "d0 + T*v + c*(v - 20) if v > 20 else d0 + T*v"\n'
                    'params = {d0 = 2, T = 2.25, c = 1}\n',
                    '[domain]\nv = [0.0, 10.0]\nv1 = [0.0, 10.0]\na1 = [-3.0, 2.0]\nclosing_max = 2.0\n')
    small = parse_config(text)
    assert len(small.rho.branches()) == 1  # v > 20 never holds on v <= 10
    big = config_with(small, v=[0, 32], v1=[0, 32])
    assert len(big.rho.branches()) == 2
    assert any("v > 20" in br.meaning for br in big.rho.branches())
    # and at a state only the regained branch covers, rho and rho_v are that branch's
    rho, rv, _ = big.rho.exact(Fraction(30), Fraction(29))
    assert rho == 2 + Fraction(9, 4) * 30 + 10 and rv == Fraction(13, 4)
