"""The CLI foundation: ``cbfcert models``, ``cbfcert check-rho``, bad inputs, README and CI script.

Runs ``python -m verify.cli`` in a subprocess with ``PYTHONPATH`` = the repo root, as a
user would run the installed ``cbfcert``.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = ROOT / "examples"
PRESETS = ROOT / "controllers" / "presets"
TEST_COMMAND = """pip install '.[test]' && python -m pytest -q -m "not slow\""""


def cbfcert(*args: str, cwd: Path = ROOT) -> subprocess.CompletedProcess[str]:
    env = dict(os.environ, PYTHONPATH=str(ROOT), COLUMNS="120")
    return subprocess.run([sys.executable, "-m", "verify.cli", *args], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=120)


def one_json(stdout: str) -> dict:
    """stdout must be exactly one JSON object."""
    obj = json.loads(stdout)
    assert isinstance(obj, dict)
    return obj


def write_config(tmp_path: Path, rho: str, *, closing: bool = False) -> Path:
    text = (EXAMPLES / "touching_zero.toml").read_text()
    start, end = text.index("[rho]"), text.index("[domain]")
    text = text[:start] + "[rho]\n" + rho.strip() + "\n\n" + text[end:]
    if not closing:
        text = re.sub(r"closing_max = .*\n", "", text)
    path = tmp_path / "case.toml"
    path.write_text(text)
    return path


# ---------------------------------------------------------------------------------------
def test_models_lists_every_model() -> None:
    res = cbfcert("models")
    assert res.returncode == 0, res.stderr
    for name in ("time-headway", "braking", "quadratic-braking", "rss", "sampled-braking",
                 "ttc", "expression"):
        assert name in res.stdout
    assert "[rho]" in res.stdout and "d0 [m]" in res.stdout  # markup not eaten


def test_models_json() -> None:
    res = cbfcert("models", "--json")
    assert res.returncode == 0, res.stderr
    models = {m["name"]: m for m in one_json(res.stdout)["models"]}
    th = models["time-headway"]
    assert th["formula"] == "d0 + T v" and th["source"]
    assert [p["name"] for p in th["parameters"]] == ["d0", "T"]
    assert {"name", "unit", "meaning", "rule"} <= set(th["parameters"][0])


@pytest.mark.parametrize("path", [PRESETS / "highway.toml", PRESETS / "track.toml",
                                  EXAMPLES / "touching_zero.toml"],
                         ids=["highway", "track", "touching_zero"])
def test_check_rho_proven(path: Path) -> None:
    res = cbfcert("check-rho", str(path))
    assert res.returncode == 0, res.stdout + res.stderr
    assert "PROVEN" in res.stdout and "d rho/dv" in res.stdout


def test_check_rho_json_proven() -> None:
    res = cbfcert("check-rho", "--json", str(EXAMPLES / "touching_zero.toml"))
    assert res.returncode == 0, res.stderr
    obj = one_json(res.stdout)
    assert set(obj) == {"assumption1"}
    a1 = obj["assumption1"]
    assert set(a1) == {"verdict", "method", "derivative", "counterexample", "failing_region"}
    assert a1["verdict"] == "proven" and a1["derivative"] == "9/4"
    assert a1["counterexample"] is None and a1["failing_region"] is None
    assert isinstance(a1["method"], str) and a1["method"]


def test_check_rho_refuted_exit_1(tmp_path: Path) -> None:
    path = write_config(tmp_path, 'model = "ttc"\nd0 = 2.0\nT = 3.0')
    res = cbfcert("check-rho", str(path))
    assert res.returncode == 1, res.stdout + res.stderr
    assert "REFUTED" in res.stdout and "counterexample" in res.stdout
    res = cbfcert("check-rho", "--json", str(path))
    assert res.returncode == 1
    a1 = one_json(res.stdout)["assumption1"]
    assert a1["verdict"] == "refuted"
    ce = a1["counterexample"]
    assert set(ce) == {"v", "v1", "value"} and all(isinstance(x, str) for x in ce.values())
    assert "v < v1" in a1["failing_region"]


def test_check_rho_refuted_expression_json_exact(tmp_path: Path) -> None:
    rho = ('model = "expression"\nformula = "d0 + T*v - 0.01*v**2"\n\n'
           "[rho.params]\nd0 = 2.0\nT = 0.5\n")
    res = cbfcert("check-rho", "--json", str(write_config(tmp_path, rho)))
    assert res.returncode == 1, res.stdout + res.stderr
    ce = one_json(res.stdout)["assumption1"]["counterexample"]
    from fractions import Fraction

    assert Fraction(ce["v"]) >= 25 and Fraction(ce["value"]) <= 0


def test_check_rho_unknown_exit_3(tmp_path: Path) -> None:
    # rho_v = (v^2 - 2)^2/1000 > 0 except at the irrational v = sqrt(2): no rational point refutes it
    # and no interval bound proves it, so the honest answer is "unknown" (a sqrt rho such as
    # d0 + 3 sqrt(v + 2) is now PROVEN by exact interval bounds)
    rho = 'model = "expression"\nformula = "d0 + (v**5/5 - 4*v**3/3 + 4*v)/1000"\n\n[rho.params]\nd0 = 2.0\n'
    res = cbfcert("check-rho", "--json", str(write_config(tmp_path, rho)))
    assert res.returncode == 3, res.stdout + res.stderr
    assert one_json(res.stdout)["assumption1"]["verdict"] == "unknown"


BAD = sorted((EXAMPLES / "bad").glob("*.toml"))


def test_five_bad_examples_exist() -> None:
    assert {p.stem for p in BAD} == {"syntax_error", "unknown_key", "negative_mass",
                                     "empty_range", "hostile_formula"}


EXPECT = {
    "syntax_error": "TOML syntax error: Expected '=' after a key",
    "unknown_key": "[ccc] kapa = 0.4: unknown key; did you mean 'kappa'",
    "negative_mass": "[vehicle] mass = -9000.0: must be > 0 (truck mass m, kg)",
    "empty_range": "[domain] v = [32.0, 0.0]: empty range",
    "hostile_formula": "[rho] rho model 'expression': formula = ",
}


@pytest.mark.parametrize("path", BAD, ids=[p.stem for p in BAD])
@pytest.mark.parametrize("as_json", [False, True], ids=["text", "json"])
def test_bad_inputs_exit_2_without_traceback(path: Path, as_json: bool) -> None:
    args = ["check-rho", *(["--json"] if as_json else []), str(path.relative_to(ROOT))]
    res = cbfcert(*args)
    assert res.returncode == 2, res.stdout + res.stderr
    assert "Traceback" not in res.stderr and "Traceback" not in res.stdout
    assert res.stdout == ""  # nothing ran: `echo pwned` would print a line "pwned"
    assert "pwned" not in [ln.strip() for ln in res.stderr.splitlines()]
    msg = res.stderr.strip()
    assert msg.startswith(f"error: {path.relative_to(ROOT)}: ")
    assert "\n" not in msg  # one paragraph
    assert EXPECT[path.stem] in msg  # says what is wrong, where


@pytest.mark.parametrize("args", [["check-rho"], ["check-rho", "--bogus", "x.toml"],
                                  ["no-such-command"], ["check-rho", "missing.toml"],
                                  ["check-rho", str(EXAMPLES)]],
                         ids=["missing-arg", "bad-option", "bad-command", "missing-file",
                              "directory"])
def test_usage_errors_exit_2(args: list[str]) -> None:
    res = cbfcert(*args)
    assert res.returncode == 2, res.stdout + res.stderr
    assert "Traceback" not in res.stderr


def test_help_exits_0() -> None:
    res = cbfcert("--help")
    assert res.returncode == 0 and "check-rho" in res.stdout and "models" in res.stdout


# ---------------------------------------------------------------------------------------
def test_readme_starts_with_the_two_commands() -> None:
    text = (ROOT / "README.md").read_text()
    blocks = re.findall(r"```(?:sh|bash|console)?\n(.*?)```", text, flags=re.S)
    assert text.lstrip().startswith("```")
    first = [ln for b in blocks[:2] for ln in b.splitlines() if ln.strip()]
    assert first[:2] == [
        "pip install . && cbfcert certify examples/touching_zero.toml --out out/touching_zero",
        TEST_COMMAND,
    ]


def test_ci_script_runs_the_readme_test_command() -> None:
    script = ROOT / ".ci" / "run"
    assert os.access(script, os.X_OK)
    lines = script.read_text().splitlines()
    assert lines[0].startswith("#!") and "bash" in lines[0]
    assert "set -euo pipefail" in lines
    assert "export HYPOTHESIS_PROFILE=ci" in lines
    assert lines[-1] == TEST_COMMAND
    assert lines.index("export HYPOTHESIS_PROFILE=ci") < len(lines) - 1
