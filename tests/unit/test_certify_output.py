"""``cbfcert certify`` reports the preliminary checks three-valued: holds / fails / undecided."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from verify import cli
from verify.commands.certify import _three


def test_three_valued_words() -> None:
    assert [_three(True), _three(False), _three(None)] == ["holds", "fails", "undecided"]


def test_json_keeps_undecided_distinct_from_false(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                                  monkeypatch: pytest.MonkeyPatch) -> None:
    from verify import engine

    real = engine.certify

    def undecided(*args, **kwargs):  # the same run, with the collision check left undecided
        res = real(*args, **kwargs)
        res.collision_free.holds = None
        return res

    monkeypatch.setattr(engine, "certify", undecided)
    with pytest.raises(SystemExit) as ei:
        cli.main(["certify", "touching_zero", "--out", str(tmp_path / "a"), "--json"])
    assert ei.value.code == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["cbf_valid_under_limits"] is True and doc["collision_free_set"] is None
    with pytest.raises(SystemExit):
        cli.main(["certify", "touching_zero", "--out", str(tmp_path / "b")])
    out = capsys.readouterr().out
    assert "rho valid CBF under limits: holds; collision-free set: undecided" in out


def test_json_names_the_implementation(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as ei:
        cli.main(["certify", "touching_zero", "--error-h", "0.1", "--out", str(tmp_path / "a"), "--json"])
    assert ei.value.code == 0
    doc = json.loads(capsys.readouterr().out)
    cert = json.loads((tmp_path / "a" / "certificate.json").read_text())
    impl = doc["implementation"]
    assert impl == cert["claim"]["implementation"]
    assert impl["parameters"]["e_h"] == "1/10" and impl["error_box"]["e_h"] == ["-1/10", "1/10"]
    assert {"lag_window_s0", "series_terms_n", "lag_weight_eps", "command_age_A"} <= set(impl)
    with pytest.raises(SystemExit):
        cli.main(["certify", "touching_zero", "--out", str(tmp_path / "b"), "--json"])
    assert json.loads(capsys.readouterr().out)["implementation"] is None


@pytest.mark.parametrize("eps,words", [
    ("1/20", "the claim under tolerance 1/20: refuted, the counterexample's exact margin -1/10 < -1/20"),
    ("1/10", "the claim under tolerance 1/10: undecided"),
])
def test_a_tolerance_that_is_not_established_says_why(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                                      eps: str, words: str) -> None:
    """molnar_tolerance's least margin is -1/10 at b = 0: the verdict stays FALSIFIED (the exact claim
    fails), and the output says what became of the tolerance claim that was asked for."""
    with pytest.raises(SystemExit) as ex:
        cli.main(["certify", "molnar_tolerance", "--tolerance", eps, "--no-report", "--out", str(tmp_path)])
    out = capsys.readouterr().out
    assert ex.value.code == 1 and "FALSIFIED" in out
    assert words in out
    with pytest.raises(SystemExit) as ex:
        cli.main(["certify", "molnar_tolerance", "--tolerance", "1", "--no-report", "--out", str(tmp_path / "t")])
    out = capsys.readouterr().out
    assert ex.value.code == 0 and "CERTIFIED-WITH-TOLERANCE" in out and "the claim under tolerance" not in out
