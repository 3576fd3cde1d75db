"""``cbfcert pcc``: JSON shape, output files, exit codes 0 / 1 / 2 / 3, bundled route names.

Most cases run the CLI in-process on a 400 m piece of the track (fast); one runs the
real ``python -m verify.cli`` on the bundled full track.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from controllers.route import write_route
from controllers.routes import load_bundled_route
from verify.cli import main

ROOT = Path(__file__).resolve().parents[2]
TRACK_TOML = ROOT / "controllers" / "presets" / "track.toml"
JSON_KEYS = {"feasible", "energy", "travel_time", "t_max", "iterations", "profile", "files"}


@pytest.fixture(scope="module")
def short_route(tmp_path_factory: pytest.TempPathFactory) -> Path:
    route = load_bundled_route("track").sub_route(0, 400)
    return write_route(route, tmp_path_factory.mktemp("route") / "short.csv")


def run(capsys: pytest.CaptureFixture[str], *args: str) -> tuple[int, str, str]:
    with pytest.raises(SystemExit) as info:
        main(["pcc", *args])
    out, err = capsys.readouterr()
    return int(info.value.code or 0), out, err


def test_feasible_json_and_files(capsys: pytest.CaptureFixture[str], short_route: Path,
                                 tmp_path: Path) -> None:
    out_dir = tmp_path / "out"
    code, out, err = run(capsys, str(short_route), "--config", str(TRACK_TOML),
                         "--out", str(out_dir), "--json")
    assert code == 0, err
    doc = json.loads(out)  # exactly one JSON object on stdout
    assert set(doc) == JSON_KEYS
    assert doc["feasible"] is True
    assert isinstance(doc["energy"], float) and doc["energy"] > 0
    assert isinstance(doc["travel_time"], float) and doc["travel_time"] <= doc["t_max"] * (1 + 1e-7)
    assert isinstance(doc["iterations"], int) and doc["iterations"] >= 1
    assert Path(doc["profile"]) == out_dir / "profile.csv" and Path(doc["profile"]).is_file()
    assert (out_dir / "pcc.png").stat().st_size > 10_000
    full = json.loads((out_dir / "pcc.json").read_text())
    assert full["status"] == "optimal" and full["energy"] == doc["energy"]
    assert full["parameters"]["v0"] == 2.5 and full["parameters"]["p_max"] == 93000.0
    assert full["t_max"] == pytest.approx(1.05 * full["t_min"])  # the default budget
    assert "never overlap" in full["message"]
    header = (out_dir / "profile.csv").read_text().splitlines()
    assert "s,v,u_dr,u_br" in header


def test_budget_options_and_human_output(capsys: pytest.CaptureFixture[str],
                                         short_route: Path, tmp_path: Path,
                                         monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    code, out, _ = run(capsys, str(short_route), "--config", str(TRACK_TOML),
                       "--t-max-factor", "1.3", "--v0", "5", "--vf", "3")
    assert code == 0 and "optimal: energy" in out
    assert "wrote out/track/pcc/profile.csv, out/track/pcc/pcc.json, out/track/pcc/pcc.png" in out
    code, out, _ = run(capsys, str(short_route), "--config", str(TRACK_TOML),
                       "--t-max", "60", "--json")
    assert code == 0 and json.loads(out)["t_max"] == 60.0
    # no --out: the default directory out/<name>/pcc/
    assert json.loads(out)["profile"] == "out/track/pcc/profile.csv"
    assert set(json.loads(out)["files"]) >= {"out/track/pcc/pcc.json", "out/track/pcc/profile.csv"}


def test_infeasible_budget_exit_1_with_proof(capsys: pytest.CaptureFixture[str],
                                             short_route: Path, tmp_path: Path) -> None:
    code, out, err = run(capsys, str(short_route), "--config", str(TRACK_TOML),
                         "--t-max", "20", "--json", "--out", str(tmp_path))
    assert code == 1
    doc = json.loads(out)
    assert set(doc) == JSON_KEYS
    assert doc == {**doc, "feasible": False, "energy": None, "travel_time": None,
                   "profile": None}
    assert "no speed profile meets t_max = 20 s with P = 93000 W" in err
    assert "the least feasible t_max is about" in err
    assert json.loads((tmp_path / "pcc.json").read_text())["status"] == "infeasible"
    assert not (tmp_path / "profile.csv").exists()


def test_unproven_budget_exit_3(capsys: pytest.CaptureFixture[str], short_route: Path, tmp_path: Path,
                                monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    from controllers.pcc_solver import PCCProblem
    from controllers.route import load_route
    from controllers.vehicle import VehicleParams

    prob = PCCProblem(load_route(short_route), VehicleParams(), u_dr_max=2, u_br_max=4,
                      p_max=93000, v0=2.5, vf=2.5)
    lower, least = prob.minimum_time_lower_bound(), prob.minimum_time_value()
    assert lower < least  # the chord relaxation is loose while accelerating from 2.5 m/s
    mid = f"{0.5 * (lower + least):.4f}"
    code, out, err = run(capsys, str(short_route), "--config", str(TRACK_TOML), "--t-max", mid)
    assert code == 3 and out == "wrote out/track/pcc/pcc.json\n"  # the result, no profile
    assert "undecided" in err and "infeasibility is not proven" in err


@pytest.mark.parametrize("args, needle", [
    (["--t-max", "100", "--t-max-factor", "1.1"], "not both"),
    (["--t-max", "-3"], "--t-max = -3: must be a finite number in (0, 10000000] (s)"),
    (["--t-max-factor", "0"], "--t-max-factor = 0: must be a finite number in (0, 100]"),
    (["--v0", "30"], "v0 = 30.0: must lie within the speed limits"),
])
def test_bad_options_exit_2(capsys: pytest.CaptureFixture[str], short_route: Path,
                            args: list[str], needle: str) -> None:
    code, _, err = run(capsys, str(short_route), "--config", str(TRACK_TOML), *args)
    assert code == 2 and needle in err


def test_bad_route_file_exit_2(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    bad = tmp_path / "bad.csv"
    bad.write_text("s,elevation,v_max\n0,1,10\n5,1,-2\n")
    code, out, err = run(capsys, str(bad), "--config", str(TRACK_TOML))
    assert code == 2 and out == ""
    assert err.startswith("error: ") and "bad.csv, line 3: column v_max = -2.0: must be > 0" in err
    code, _, err = run(capsys, str(tmp_path / "missing.csv"), "--config", str(TRACK_TOML))
    assert code == 2 and "no such route file" in err


def test_bad_config_exit_2(capsys: pytest.CaptureFixture[str], short_route: Path,
                           tmp_path: Path) -> None:
    code, _, err = run(capsys, str(short_route), "--config", str(tmp_path / "none.toml"))
    assert code == 2 and err.startswith("error: ")


def test_bundled_route_subprocess(tmp_path: Path) -> None:
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    res = subprocess.run([sys.executable, "-m", "verify.cli", "pcc", "track", "--config",
                          "track", "--json"], cwd=tmp_path, env=env, capture_output=True,
                         text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    doc = json.loads(res.stdout)
    assert set(doc) == JSON_KEYS and doc["feasible"] is True
    assert 100.0 < doc["energy"] < 2000.0
