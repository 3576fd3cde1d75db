"""Z3 as a second opinion on the certification engine (verify.z3_check, certify --cross-check z3)."""

from __future__ import annotations

import dataclasses
import json
from fractions import Fraction as F
from pathlib import Path

import pytest

pytest.importorskip("z3")

from verify.config import load_config, parse_config  # noqa: E402
from verify.engine import PieceOutcome, Verdict, certify  # noqa: E402
from verify.prover import PieceProof, PieceStatus  # noqa: E402
from verify.z3_check import (  # noqa: E402
    Z3DisagreementError,
    cross_check,
    decide_config_z3,
    decide_piece_z3,
)

ROOT = Path(__file__).resolve().parents[2]
TOUCHING_ZERO = ROOT / "examples" / "touching_zero.toml"
TRACK = ROOT / "controllers" / "presets" / "track.toml"
HIGHWAY = ROOT / "controllers" / "presets" / "highway.toml"


@pytest.fixture(scope="module")
def touching_zero_result():
    return certify(load_config(TOUCHING_ZERO))


def test_touching_zero_all_pieces_proven_by_both(touching_zero_result):
    r = touching_zero_result
    assert r.verdict is Verdict.CERTIFIED
    s = cross_check(r, timeout_s=30)
    assert s["agree"] is True
    assert s["proven"] == len(r.piece_set.pieces) == s["compared"]
    assert s["counterexample"] == s["unknown"] == 0
    assert all(row["engine"] == "proven" and row["z3"] == "proven" for row in s["pieces"])
    json.dumps(s)  # JSON-able
    assert decide_config_z3(r.config, 30)[0] == "certified"


def test_falsified_preset_agrees():
    """Track preset: falsified by the engine; Z3 finds p < 0 on the pieces holding the counterexample."""
    cfg = load_config(TRACK)
    r = certify(cfg, falsify_first=False)  # run the provers, so per-piece outcomes exist
    assert r.verdict is Verdict.FALSIFIED
    s = cross_check(r, timeout_s=30)
    assert s["agree"] is True and s["compared"] >= 1
    assert F(s["counterexample_margin"]) < 0
    assert any(row["z3"] == "counterexample" for row in s["pieces"] if row["id"] in s["counterexample_pieces"])
    for row in s["pieces"]:
        if row["z3"] == "counterexample":
            assert row["z3_point"]["confirmed"] is True and F(row["z3_point"]["p"]) < 0
    assert decide_config_z3(cfg, 30)[0] == "falsified"


def _lowered(pc, by=10**4):
    """The piece with ``p - by``: negative wherever the region is not empty."""
    zero = (0,) * len(pc.variables)
    return dataclasses.replace(pc, p={**pc.p, zero: pc.p.get(zero, F(0)) - by})


def _nonempty_index(result) -> int:
    for i, o in enumerate(result.outcomes):
        if decide_piece_z3(_lowered(o.piece), 30)[0] == "counterexample":
            return i
    raise AssertionError("every piece region is empty")


def test_decide_piece_counterexample_is_exact(touching_zero_result):
    r = touching_zero_result
    pc = r.outcomes[_nonempty_index(r)].piece
    st, model, sec = decide_piece_z3(_lowered(pc), 30)
    assert st == "counterexample" and model["confirmed"] is True and F(model["p"]) < 0
    assert sec >= 0
    assert decide_piece_z3(pc, 30)[0] == "proven"


def test_disagreement_raises_naming_the_piece(touching_zero_result):
    r = touching_zero_result
    i = _nonempty_index(r)
    bad_piece = _lowered(r.outcomes[i].piece)
    outcomes = list(r.outcomes)
    outcomes[i] = PieceOutcome(bad_piece, PieceProof(PieceStatus.PROVEN, method="bernstein"))
    pset = dataclasses.replace(r.piece_set, pieces=tuple(oc.piece for oc in outcomes))
    fake = dataclasses.replace(r, outcomes=outcomes, piece_set=pset)
    with pytest.raises(Z3DisagreementError, match=bad_piece.id):
        cross_check(fake, timeout_s=30)


def test_cli_cross_check_json_and_disagreement_exit_code(tmp_path, monkeypatch, capsys):
    from verify import cli, z3_check

    with pytest.raises(SystemExit) as ei:
        cli.main(["certify", str(TOUCHING_ZERO), "--out", str(tmp_path / "a"), "--json", "--cross-check", "z3"])
    assert ei.value.code == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["cross_check"]["agree"] is True and doc["cross_check"]["proven"] == doc["pieces"]

    def boom(result, timeout_s=30, **kw):
        raise Z3DisagreementError("piece r0/l0/linear/a1: engine and Z3 disagree")

    monkeypatch.setattr(z3_check, "cross_check", boom)
    with pytest.raises(SystemExit) as ei:
        cli.main(["certify", str(TOUCHING_ZERO), "--out", str(tmp_path / "b"), "--cross-check", "z3"])
    assert ei.value.code == 2
    assert "r0/l0/linear/a1" in capsys.readouterr().err


@pytest.mark.slow
def test_highway_and_rho_variants_agree():
    """Highway preset and rho variants on the touching-zero controller: engine and Z3 agree."""
    cfg = load_config(HIGHWAY)
    r = certify(cfg, falsify_first=False)
    s = cross_check(r, timeout_s=30)
    assert s["agree"]
    assert (decide_config_z3(cfg, 30)[0] == "falsified") == (r.verdict is Verdict.FALSIFIED)
    base = TOUCHING_ZERO.read_text()
    head, _, tail = base.partition("[rho]")
    tail = tail[tail.index("[domain]"):]
    for rho in ('model = "quadratic-braking"\nd0 = 2\ntau = 1\na_e = 3\na_l = 3\n',
                'model = "braking"\nd0 = 2\ntau = 1\na_e = 3\na_l = 3\n'):
        cfg = parse_config(head + "[rho]\n" + rho + "\n" + tail)
        r = certify(cfg, time_budget=60)
        s = cross_check(r, timeout_s=30)
        assert s["agree"]
        zv = decide_config_z3(cfg, 30)[0]
        if r.verdict in (Verdict.CERTIFIED, Verdict.FALSIFIED) and zv != "unknown":
            assert zv == r.verdict.value


def test_config_baseline_has_no_opinion_on_an_implementation():
    """decide_config_z3 writes only the ideal loop: with a non-ideal [implementation] it must not
    answer (it would decide the ideal condition, a different question), whatever that answer is;
    the same config without the table is decided."""
    ideal = TOUCHING_ZERO.read_text()
    assert decide_config_z3(parse_config(ideal), 30)[0] == "certified"
    for table in ("dt_c = 0.1\n", "e_v1 = 0.5\n", "dt_c = 0.1\ntau_a = 0.5\n"):
        cfg = parse_config(ideal + "\n[implementation]\n" + table)
        assert not cfg.implementation.is_ideal
        assert decide_config_z3(cfg, 30)[0] == "unknown"

