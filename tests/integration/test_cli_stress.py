"""The falsifier CLI: ``cbfcert stress``, ``cbfcert replay``, ``cbfcert simulate``."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from verify.cli import main

ROOT = Path(__file__).resolve().parents[2]
TOUCHING = str(ROOT / "examples" / "touching_zero.toml")
HIGHWAY = str(ROOT / "controllers" / "presets" / "highway.toml")


def run(capsys, *args: str) -> tuple[int, str, str]:
    with pytest.raises(SystemExit) as exc:
        main(list(args))
    out, err = capsys.readouterr()
    return int(exc.value.code), out, err


@pytest.fixture(scope="module")
def highway_violation(tmp_path_factory):
    """One search on the highway preset (expected to be falsified), shared by the tests."""
    out = tmp_path_factory.mktemp("stress-highway")
    # capsys is function-scoped: call main directly (the JSON goes to the captured setup output)
    try:
        main(["stress", HIGHWAY, "--trials", "30", "--seed", "2", "--out", str(out), "--json"])
    except SystemExit as exc:
        code = exc.code
    return out, code


def test_stress_json_reports_the_violation(highway_violation, capsys):
    out, code = highway_violation
    assert code == 1
    # rerun: the example database replays the minimal scenario first
    code2, stdout, stderr = run(capsys, "stress", HIGHWAY, "--trials", "30", "--seed", "2",
                                "--out", str(out), "--json")
    assert code2 == 1 and stderr == ""
    doc = json.loads(stdout)
    assert list(doc) == ["violated", "min_b", "trials", "scenario", "seconds", "files"]
    assert doc["files"] == [str(out / "stress.json"), str(out / "scenario.json"), str(out / "scenario.png")]
    assert doc["violated"] is True and doc["trials"] <= 3
    assert doc["min_b"] < -0.12 and isinstance(doc["seconds"], float)  # tol = 0.02 + 2 dt
    assert Path(doc["scenario"]) == out / "scenario.json"
    assert (out / "scenario.json").is_file() and (out / "scenario.png").stat().st_size > 10_000
    assert (out / ".hypothesis").is_dir()


def test_replay_reproduces_min_b_exactly(highway_violation, capsys):
    out, _ = highway_violation
    recorded = json.loads((out / "scenario.json").read_text())["expected"]["min_b"]
    code, stdout, _ = run(capsys, "replay", str(out / "scenario.json"), "--json")
    assert code == 1
    doc = json.loads(stdout)
    assert doc["min_b"] == recorded and doc["reproduced"] is True and doc["violated"] is True
    code, stdout, _ = run(capsys, "replay", str(out / "scenario.json"), "--out", str(out / "replay"))
    assert code == 1
    assert "identical to the recorded value" in stdout
    assert (out / "replay" / "scenario.png").is_file()


def test_replay_detects_a_tampered_record(highway_violation, capsys, tmp_path):
    out, _ = highway_violation
    doc = json.loads((out / "scenario.json").read_text())
    doc["expected"]["min_b"] += 1.0
    p = tmp_path / "tampered.json"
    p.write_text(json.dumps(doc))
    code, _, err = run(capsys, "replay", str(p))
    assert code == 1 and "NOT reproduced" in err  # issue 12: a failed claim, not bad input
    doc["config"]["text"] += "\n# edited"
    p.write_text(json.dumps(doc))
    code, _, err = run(capsys, "replay", str(p))
    assert code == 2 and "config.sha256" in err


def test_stress_human_output_describes_the_scenario(capsys, tmp_path):
    # a(0) = 0 (not the certificate's a(0) = c(0)): the lag then starts from coasting, found fast
    code, stdout, _ = run(capsys, "stress", TOUCHING, "--trials", "60", "--lag", "0.6", "--dt-c", "0.5",
                          "--lag-start", "zero", "--out", str(tmp_path))
    assert code == 1
    assert "VIOLATION" in stdout and "actuator lag 0.6 s (a(0) = 0)" in stdout and "controller every 0.5 s" in stdout
    assert re.search(r"smallest checked b = -[0-9.]+ m at t = ", stdout)
    assert "cbfcert replay" in stdout


def test_stress_certified_configuration_finds_nothing(capsys, tmp_path):
    code, stdout, _ = run(capsys, "stress", TOUCHING, "--trials", "15", "--out", str(tmp_path), "--json")
    assert code == 0
    doc = json.loads(stdout)
    assert doc["violated"] is False and doc["scenario"] is None and doc["trials"] == 15
    assert doc["min_b"] >= -0.12
    assert not (tmp_path / "scenario.json").exists()


@pytest.mark.parametrize("args, message", [
    (["--dt-c", "0.07"], "implementation.dt_c = 0.07: must be a whole multiple of dt = 0.05"),
    (["--v2x-delay", "0.03"], "v2x.latency = 0.03: must be a whole multiple of dt = 0.05"),
    (["--v2x-loss", "1.5"], "--v2x-loss = 1.5: must be a finite number in [0, 1)"),
    (["--v2x-loss", "nan"], "--v2x-loss = nan: must be a finite number"),
    (["--trials", "0"], "--trials = 0: must be >= 1"),
])
def test_stress_bad_options_exit_2(capsys, tmp_path, args, message):
    code, _, err = run(capsys, "stress", TOUCHING, "--out", str(tmp_path), *args)
    assert code == 2 and message in err


def test_simulate_documented_example(capsys, tmp_path):
    text = (ROOT / "docs" / "scenario-format.md").read_text(encoding="utf-8")
    block = re.search(r"```json\n(.*?)```", text, re.S).group(1)
    sc = tmp_path / "run.json"
    sc.write_text(block)
    code, stdout, _ = run(capsys, "simulate", str(sc), "--config", HIGHWAY, "--out", str(tmp_path / "o"), "--json")
    assert code in (0, 1)
    doc = json.loads(stdout)
    assert doc["config"] == "highway" and doc["steps"] == 1500 and doc["energy"] > 0
    for name in ("run.png", "run.npz", "run.summary.json"):
        assert (tmp_path / "o" / name).is_file()
    code, stdout, _ = run(capsys, "simulate", str(sc), "--config", HIGHWAY, "--out", str(tmp_path / "o"))
    assert "energy w =" in stdout and "nominal controller: PCC on the profile" in stdout


def test_simulate_bad_scenario_names_the_key(capsys, tmp_path):
    p = tmp_path / "bad.json"
    p.write_text(json.dumps({"version": 1, "duration": 5, "initial": {"h": 10, "v": 5, "v1": 5},
                             "lead": {"segments": [{"duration": 1, "a1": "fast"}]}}))
    code, _, err = run(capsys, "simulate", str(p), "--config", TOUCHING)
    assert code == 2
    assert 'lead.segments[0].a1 = "fast": must be a number' in err
    code, _, err = run(capsys, "simulate", str(p))
    assert code == 2
    code, _, err = run(capsys, "simulate", str(tmp_path / "bad2.json"), "--config", TOUCHING)
    assert code == 2 and "no such scenario file" in err
