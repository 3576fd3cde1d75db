"""Robustness of every command (issue 12): bad input gives one message and exit code 2,
never a traceback; output locations are checked before any work; results are written
atomically; a resumed sweep never mixes two sweeps; interrupts exit 130.

Each reproduction of the issue is one test here (the real CLI entry point, in process).
"""

from __future__ import annotations

import hashlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from controllers.errors import OutputError
from controllers.files import atomic_output, atomic_write_text, check_output_dir
from verify.cli import cli, main
from verify.exit_codes import COMMAND_EXIT_CODES, COMMON_EXIT_CODES, ExitCode

ROOT = Path(__file__).resolve().parents[2]
TOUCHING = ROOT / "examples" / "touching_zero.toml"
TOUCHING_TEXT = TOUCHING.read_text(encoding="utf-8")


def run(capsys, *args: str) -> tuple[int, str, str]:
    with pytest.raises(SystemExit) as exc:
        main([str(a) for a in args])
    out, err = capsys.readouterr()
    assert "Traceback" not in err, err
    return int(exc.value.code), out, err


def variant(tmp_path: Path, old: str, new: str, name: str = "c.toml") -> Path:
    """touching_zero.toml with the line starting ``old`` replaced by ``new``."""
    lines = [new if line.startswith(old) else line for line in TOUCHING_TEXT.splitlines()]
    assert lines != TOUCHING_TEXT.splitlines(), old
    p = tmp_path / name
    p.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return p


def scenario_doc(**changes) -> dict:
    """A 5 s scenario with touching_zero.toml embedded (the documented format)."""
    doc = {"version": 1, "name": "t", "duration": 5.0, "dt": 0.05,
           "initial": {"h": 60.0, "v": 20.0, "v1": 20.0},
           "lead": {"segments": [{"duration": 5.0, "a1": 0.0}]},
           "nominal": {"kind": "constant", "u": 0.0},
           "config": {"name": "touching_zero", "sha256": hashlib.sha256(TOUCHING_TEXT.encode()).hexdigest(),
                      "text": TOUCHING_TEXT}}
    doc.update(changes)
    return doc


@pytest.fixture(scope="module")
def files(tmp_path_factory) -> dict[str, Path]:
    """A certificate, a stress result and a scenario written by the tool itself."""
    d = tmp_path_factory.mktemp("robust-inputs")
    for argv in (["certify", str(TOUCHING), "--out", str(d / "cert"), "--json"],
                 ["stress", str(TOUCHING), "--trials", "2", "--out", str(d / "stress"), "--json"]):
        with pytest.raises(SystemExit) as exc:
            main(argv)
        assert exc.value.code == 0
    sc = d / "scenario.json"
    sc.write_text(json.dumps(scenario_doc(expected={"min_b": 13.0, "violated": False})), encoding="utf-8")
    return {"certificate": d / "cert" / "certificate.json", "stress": d / "stress" / "stress.json",
            "scenario": sc}


# ---------------------------------------------------------------------------------------
# 1. exit codes: one table, in every --help and in the README
# ---------------------------------------------------------------------------------------
def test_every_command_documents_its_exit_codes(capsys) -> None:
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    assert set(cli.commands) == set(COMMAND_EXIT_CODES)
    for name in cli.commands:
        code, out, _ = run(capsys, name, "--help")
        assert code == 0
        assert "Exit codes:" in out
        for c, meaning in {**COMMAND_EXIT_CODES[name], **COMMON_EXIT_CODES}.items():
            assert f"{int(c):>3}  {meaning[:20]}" in out, (name, c)
        row = f"| `{name}` | " + "; ".join(f"{c} {m}" for c, m in sorted(COMMAND_EXIT_CODES[name].items())) + " |"
        assert row in readme, f"README exit-code table out of date for {name}: {row}"
    for c in ExitCode:
        assert f"| {int(c)} |" in readme


def test_keyboard_interrupt_during_work(capsys, monkeypatch, tmp_path) -> None:
    import verify.engine

    def interrupted(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(verify.engine, "certify", interrupted)
    code, out, err = run(capsys, "certify", TOUCHING, "--out", tmp_path / "o")
    assert code == 130 and err.strip() == "interrupted"
    assert not (tmp_path / "o" / "certificate.json").exists()


# ---------------------------------------------------------------------------------------
# 2. output locations: checked before computing, written atomically, never outside out/
# ---------------------------------------------------------------------------------------
def _commands_writing(files: dict[str, Path]) -> dict[str, list[str]]:
    cfg = str(TOUCHING)
    return {
        "certify": ["certify", cfg, "--time-budget", "600"],
        "region": ["region", cfg, "--time-budget", "600"],
        "stress": ["stress", cfg, "--trials", "1000"],
        "pcc": ["pcc", "track", "--config", "track"],
        "chart": ["chart", cfg, "--time-budget", "600"],
        "sweep": ["sweep", cfg, "--over", "alpha=0.1:0.9:50"],
        "experiment": ["experiment", "track", "--runs", "1"],
        "report": ["report", str(files["certificate"])],
        "simulate": ["simulate", str(files["scenario"])],
        "replay": ["replay", str(files["scenario"])],
    }


@pytest.mark.parametrize("command", ["certify", "region", "stress", "pcc", "chart", "sweep", "experiment",
                                     "report", "simulate", "replay"])
@pytest.mark.parametrize("where", ["proc", "file"])
def test_bad_output_location_is_refused_before_any_work(capsys, tmp_path, files, command, where) -> None:
    argv = _commands_writing(files)[command]
    if where == "proc":
        out = "/proc/cbfcert-x"
    else:
        out = tmp_path / "a-file"
        out.write_text("keep me")
    t0 = time.perf_counter()
    code, _, err = run(capsys, *argv, "--out", out)
    assert code == 2, err
    assert err.startswith("error: --out ") and str(out) in err
    assert time.perf_counter() - t0 < 20  # refused before a 600 s budget is spent
    if where == "file":
        assert out.read_text() == "keep me"


def test_config_name_cannot_escape_the_output_directory(capsys, tmp_path, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    for evil in ("../../../tmp/evil", "/etc/x", "a/b", "..", ".hidden", "a\\b", "x\u0000y"):
        cfg = variant(tmp_path, "name = ", f"name = {json.dumps(evil)}")
        code, _, err = run(capsys, "certify", cfg)
        assert code == 2, evil
        assert "must be a plain file name" in err and str(cfg) in err
    assert not (tmp_path / "out").exists()
    assert not Path("/tmp/evil").exists()


def test_atomic_write_leaves_the_old_file_on_failure(tmp_path) -> None:
    target = tmp_path / "result.json"
    atomic_write_text(target, "old")
    with pytest.raises(RuntimeError):
        with atomic_output(target) as tmp:
            tmp.write_text("half a fi")
            raise RuntimeError("interrupted mid-write")
    assert target.read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["result.json"]  # no temp file left
    with pytest.raises(OutputError, match="is an existing file"):
        check_output_dir(target)


# ---------------------------------------------------------------------------------------
# 3. documented plausible ranges
# ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("old, new, needle", [
    ("T = ", "T = 1e308", "[rho] rho model 'time-headway': T = 1e+308: outside the plausible range [0.01, 60]"),
    ("T = ", "T = 1e-308", "T = 1e-308: outside the plausible range"),
    ("alpha = ", "alpha = 1e308", "[ccc] alpha = 1e+308: outside the plausible range [0, 100]"),
    ("h_st = ", "h_st = 1e308", "[ccc] h_st = 1e+308: outside the plausible range [0, 1000]"),
    ("v = ", "v = [0, 1e308]", "[domain] v = [0, 1e+308]: outside the plausible range [0, 100]"),
    ("kappa = ", "kappa = 1e308", "[ccc] kappa = 1e+308: outside the plausible range (0, 100]"),
    ("kappa = ", 'kappa = "1/0"', '[ccc] kappa = "1/0": not a number'),
    ("max_power = ", "max_power = 1e308", "[limits] max_power = 1e+308: outside the plausible range"),
    ("gamma = ", "gamma = 1e308", "[cbf] gamma = 1e+308: outside the plausible range (0, 1000]"),
    ("a1 = ", "a1 = [-1e308, 2]", "[domain] a1 = [-1e+308, 2]: outside the plausible range [-50, 50]"),
    ("closing_max = ", "closing_max = 1e308", "[domain] closing_max = 1e+308: outside the plausible range"),
    ("delta = ", "delta = 1e308", "[ccc] delta = 1e+308: outside the plausible range"),
    ("h_st = ", "h_st = 1e309", "h_st = inf: must be a finite number"),
    ("d0 = ", "d0 = " + "9" * 5000, "not a readable TOML file: an integer with more than 4300 digits"),
])
def test_implausible_parameters_are_refused(capsys, tmp_path, old, new, needle) -> None:
    cfg = variant(tmp_path, old, new)
    code, _, err = run(capsys, "check-rho", cfg)
    assert code == 2, err
    assert needle in err and str(cfg) in err
    assert "\n" not in err.strip()  # one message


def test_vehicle_and_pcc_ranges(capsys, tmp_path) -> None:
    for table, needle in (("[vehicle]\nmass = 1e308\neffective_mass = 1e308", "[vehicle] mass = 1e+308"),
                          ("[vehicle]\ngravity = 0.001", "[vehicle] gravity = 0.001"),
                          ("[pcc]\nu_dr_max = 1e308", "[pcc] u_dr_max = 1e+308")):
        cfg = tmp_path / "v.toml"
        cfg.write_text(TOUCHING_TEXT + "\n" + table + "\n", encoding="utf-8")
        code, _, err = run(capsys, "check-rho", cfg)
        assert code == 2 and needle in err and "plausible range" in err, err


# ---------------------------------------------------------------------------------------
# 4. malformed files
# ---------------------------------------------------------------------------------------
MALFORMED_JSON = {
    "deep": ("[" * 100000 + "]" * 100000, "nested too deeply"),
    "bigint": ('{"a": ' + "1" * 100000 + "}", "more than 4300 digits"),
    "binary": (bytes(range(256)) * 4, "not UTF-8"),
    "nan": ('{"kind": "certification", "a": NaN}', "NaN is not a JSON number"),
    "array": ("[1, 2]", "JSON object"),
    "truncated": ('{"kind": "certif', "not valid JSON"),
}


@pytest.mark.parametrize("command", ["verify-certificate", "report", "simulate", "replay"])
@pytest.mark.parametrize("kind", sorted(MALFORMED_JSON))
def test_malformed_json_files(capsys, tmp_path, command, kind) -> None:
    data, needle = MALFORMED_JSON[kind]
    p = tmp_path / "bad.json"
    p.write_bytes(data if isinstance(data, bytes) else data.encode())
    code, _, err = run(capsys, command, p)
    assert code == 2, err
    assert str(p) in err and needle in err, err


@pytest.mark.parametrize("text, needle", [
    ("a = " + "1" * 5000, "more than 4300 digits"),
    ("a = " + "[" * 5000 + "]" * 5000, "nested too deeply"),
])
def test_malformed_toml_files(capsys, tmp_path, text, needle) -> None:
    p = tmp_path / "bad.toml"
    p.write_text(text, encoding="utf-8")
    for command in ("certify", "check-rho"):
        code, _, err = run(capsys, command, p)
        assert code == 2 and needle in err and str(p) in err, err


def test_binary_file_given_as_config(capsys, tmp_path) -> None:
    p = tmp_path / "x.toml"
    p.write_bytes(b"\x7fELF\x02\x01\x01\x00" + bytes(range(256)))
    code, _, err = run(capsys, "certify", p)
    assert code == 2 and "not UTF-8" in err


# ---------------------------------------------------------------------------------------
# 5. route CSVs
# ---------------------------------------------------------------------------------------
def test_spreadsheet_route_csv_is_read(tmp_path) -> None:
    from controllers.route import load_route

    p = tmp_path / "r.csv"
    p.write_bytes("\ufeff\"s\";\"elevation\";\"v_max\"\r\n0;250,5;20\r\n2,5;250,75;20\r\n5;251;20\r\n".encode())
    r = load_route(p)
    assert list(r.s) == [0.0, 2.5, 5.0] and list(r.elevation) == [250.5, 250.75, 251.0]


def test_oversized_route_csv_is_refused_quickly(tmp_path) -> None:
    from controllers.errors import RouteError
    from controllers.route import MAX_ROUTE_ROWS, load_route

    p = tmp_path / "big.csv"
    p.write_text("s,elevation,v_max\n" + "".join(f"{2.5 * i},250,20\n" for i in range(MAX_ROUTE_ROWS + 1)))
    t0 = time.perf_counter()
    with pytest.raises(RouteError, match=f"more than {MAX_ROUTE_ROWS} data rows"):
        load_route(p)
    assert time.perf_counter() - t0 < 10


# ---------------------------------------------------------------------------------------
# 6. numeric options
# ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("argv, needle", [
    (["certify", TOUCHING, "--time-budget", "nan"], "--time-budget = nan: must be a finite number in [0, 86400] (s)"),
    (["certify", TOUCHING, "--time-budget", "inf"], "--time-budget = inf: must be a finite number"),
    (["region", TOUCHING, "--time-budget", "-1"], "--time-budget = -1: must be a finite number in [0, 86400]"),
    (["region", TOUCHING, "--tightness", "0"], "--tightness = 0: must be a finite number in (0, 1]"),
    (["region", TOUCHING, "--workers", "0"], "--workers = 0: must be >= 1"),
    (["chart", TOUCHING, "--delay", "nan"], "--delay = nan: must be a finite number in [0, 10] (s)"),
    (["sweep", TOUCHING, "--over", "alpha=0.3", "--time-budget", "nan"], "--time-budget = nan"),
    (["stress", TOUCHING, "--dt", "nan"], "--dt = nan"),
    (["stress", TOUCHING, "--seed", "9" * 40], "--seed = 99999999999999999999...: must be"),
    (["pcc", "track", "--config", "track", "--v0", "nan"], "--v0 = nan"),
    (["experiment", "track", "--dt", "-1"], "--dt = -1"),
    (["chart", TOUCHING, "--range", "alpha=0:1e308"], "high = 1e+308 is outside the plausible range of alpha [0, 100]"),
    (["region", TOUCHING, "--range", "beta=0:1e308"], "high = 1e+308 is outside the plausible range"),
    (["sweep", TOUCHING, "--over", "alpha=1e308"], "--over ccc.alpha=1e+308: "),
    (["sweep", TOUCHING, "--over", "alpha=0:1:1000000000"], "must be <= 100000"),
    (["certify", TOUCHING, "--tolerance", "9" * 5000], "(at most 4300 digits)"),
])
def test_numeric_options_are_finite_and_in_range(capsys, argv, needle) -> None:
    code, _, err = run(capsys, *argv)
    assert code == 2 and needle in err, err
    assert len(err) < 1000  # never thousands of digits in a message


# ---------------------------------------------------------------------------------------
# 7. sweep integrity, replay, verify-certificate
# ---------------------------------------------------------------------------------------
def test_resume_of_another_sweep_is_refused(capsys, tmp_path) -> None:
    a = TOUCHING
    b = variant(tmp_path, "kappa = ", "kappa = 0.6", "B.toml")
    out = tmp_path / "sw"
    common = ["--workers", "1", "--time-budget", "30", "--out", out]
    code, _, err = run(capsys, "sweep", a, "--over", "alpha=0.4", *common)
    assert code == 0, err
    before = (out / "sweep.jsonl").read_bytes()
    header = json.loads(before.splitlines()[0])["header"]
    assert header["config"]["sha256"] == hashlib.sha256(TOUCHING_TEXT.encode()).hexdigest()
    assert header["grid"] == [["ccc.alpha", ["0.4"]]]  # the canonical table.key of the axis
    code, _, err = run(capsys, "sweep", b, "--over", "alpha=0.4", *common, "--resume")
    assert code == 2 and "the configuration differs" in err and err.count("sha256") == 2
    code, _, err = run(capsys, "sweep", a, "--over", "alpha=0.5", *common, "--resume")
    assert code == 2 and "the values of ccc.alpha differ" in err
    code, _, err = run(capsys, "sweep", a, "--over", "beta=0.3", *common, "--resume")
    assert code == 2 and "the grid's parameters differ" in err
    code, _, err = run(capsys, "sweep", a, "--over", "ccc.alpha=0.4", "--workers", "1", "--time-budget", "5",
                       "--out", out, "--resume")  # the same axis by its table.key: only the budget differs
    assert code == 2 and "time_budget differs" in err
    assert (out / "sweep.jsonl").read_bytes() == before  # nothing appended by a refused resume
    code, _, err = run(capsys, "sweep", a, "--over", "alpha=0.4", *common)
    assert code == 2 and "pass --resume to continue that sweep or --overwrite" in err
    assert "resume=True" not in err
    code, _, err = run(capsys, "sweep", a, "--over", "alph=0.4", *common)
    assert code == 2 and "--over alph=...: unknown parameter; did you mean 'alpha'" in err
    assert "config_with" not in err
    # a file without a header (older version) cannot be resumed into
    (out / "sweep.jsonl").write_bytes(b"\n".join(before.splitlines()[1:]) + b"\n")
    code, _, err = run(capsys, "sweep", a, "--over", "alpha=0.4", *common, "--resume")
    assert code == 2 and "no header" in err


def test_replay_of_an_edited_scenario_exits_1(capsys, tmp_path, files) -> None:
    code, out, err = run(capsys, "replay", files["scenario"])
    assert code == 0 and "reproduced: min_b = 13.0" in out
    edited = tmp_path / "edited.json"
    edited.write_text(json.dumps(scenario_doc(initial={"h": 61.0, "v": 20.0, "v1": 20.0},
                                              expected={"min_b": 13.0, "violated": False})))
    code, _, err = run(capsys, "replay", edited)
    assert code == 1 and "NOT reproduced" in err


def test_verify_certificate_says_not_a_certificate(capsys, files) -> None:
    code, _, err = run(capsys, "verify-certificate", files["stress"])
    assert code == 2 and "not a certificate" in err and "cbfcert report" in err
    code, out, _ = run(capsys, "verify-certificate", files["certificate"])
    assert code == 0 and "VALID" in out


# ---------------------------------------------------------------------------------------
# 9. stress results are sealed
# ---------------------------------------------------------------------------------------
def test_edited_stress_result_is_refused_by_report(capsys, tmp_path, files) -> None:
    doc = json.loads(files["stress"].read_text())
    assert doc["config"]["sha256"] and len(doc["digest"]) == 64
    doc["min_b"] = "x"
    p = tmp_path / "stress.json"
    p.write_text(json.dumps(doc))
    code, _, err = run(capsys, "report", p, "--format", "md")
    assert code == 2 and "digest mismatch" in err
    assert not (tmp_path / "report.md").exists()


# ---------------------------------------------------------------------------------------
# interrupts of worker pools (real processes)
# ---------------------------------------------------------------------------------------
def _group(pgid: int) -> list[str]:
    out = subprocess.run(["ps", "-o", "pid=,stat=", "-g", str(pgid)], capture_output=True, text=True).stdout
    return [line.split()[0] for line in out.splitlines() if line.split() and not line.split()[1].startswith("Z")]


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_interrupted_sweep_stops_its_workers(tmp_path, sig) -> None:
    out = tmp_path / "sw"
    argv = [sys.executable, "-m", "verify.cli", "sweep", str(TOUCHING), "--over", "alpha=0.1:0.9:9",
            "--over", "beta=0.1,0.2,0.3", "--workers", "2", "--time-budget", "30", "--out", str(out)]
    p = subprocess.Popen(argv, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True,
                         preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    deadline = time.time() + 60
    while time.time() < deadline and not ((out / "sweep.jsonl").exists()
                                          and len((out / "sweep.jsonl").read_bytes().splitlines()) >= 2):
        time.sleep(0.2)
    if sig == signal.SIGINT:
        os.killpg(p.pid, sig)  # Ctrl-C reaches the whole process group
    else:
        p.send_signal(sig)  # `kill PID`: the parent only
    _, err = p.communicate(timeout=60)
    err = err.decode()
    assert p.returncode == 130, err
    assert "Traceback" not in err
    lines = [x for x in err.splitlines() if x.strip()]
    assert len(lines) == 1 and "--resume" in lines[0], err
    time.sleep(1.0)
    assert _group(p.pid) == [], "worker processes left running"
