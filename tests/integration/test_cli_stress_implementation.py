"""``cbfcert stress`` under the implementation (issue 16): the shared options, the
parameter file's ``[implementation]`` table as defaults, the measurement-error modes, and
replay of what it finds."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from verify.cli import main

ROOT = Path(__file__).resolve().parents[2]
TOUCHING = ROOT / "examples" / "touching_zero.toml"


def run(capsys, *args: str) -> tuple[int, str, str]:
    with pytest.raises(SystemExit) as exc:
        main(list(args))
    out, err = capsys.readouterr()
    return int(exc.value.code), out, err


def _with_table(tmp_path: Path, table: str) -> Path:
    p = tmp_path / "tz_impl.toml"
    p.write_text(TOUCHING.read_text(encoding="utf-8") + "\n[implementation]\n" + table, encoding="utf-8")
    return p


def _options(out: Path) -> dict:
    return json.loads((out / "stress.json").read_text())["options"]


def test_implementation_table_is_the_default_and_options_override(capsys, tmp_path):
    cfg = _with_table(tmp_path, "dt_c = 0.1\ntau_a = 0.2\ne_h = 0.5\ne_v = 0.05\ne_v1 = 0.1\nsigma_v2x = 0.1\n")
    out = tmp_path / "a"
    code, _, err = run(capsys, "stress", str(cfg), "--trials", "2", "--duration", "2", "--out", str(out), "--json")
    assert code in (0, 1), err
    o = _options(out)
    assert (o["dt_c"], o["lag"], o["e_h"], o["e_v"], o["e_v1"], o["v2x_delay"]) == (0.1, 0.2, 0.5, 0.05, 0.1, 0.1)
    assert o["lag_start"] == "command" and o["error_mode"] == "uniform"
    out = tmp_path / "b"
    code, _, err = run(capsys, "stress", str(cfg), "--trials", "2", "--duration", "2", "--out", str(out),
                       "--json", "--lag", "0", "--error-h", "0", "--dt-c", "0", "--error-mode", "worst")
    assert code in (0, 1), err
    o = _options(out)
    assert (o["dt_c"], o["lag"], o["e_h"], o["e_v"]) == (None, 0.0, 0.0, 0.05)  # dt_c 0 = every step
    assert o["error_mode"] == "worst"


@pytest.mark.parametrize("args, message", [
    (["--error-h", "-1"], "--error-h = -1: must be a finite number in [0, 100] (m)"),
    (["--error-v", "nan"], "--error-v = nan: must be a finite number"),
    (["--error-mode", "sequence"], "'sequence' is not one of 'uniform', 'worst'"),
    (["--lag-start", "now"], "'now' is not one of 'command', 'zero'"),
])
def test_bad_error_options_exit_2(capsys, tmp_path, args, message):
    code, _, err = run(capsys, "stress", str(TOUCHING), "--out", str(tmp_path), *args)
    assert code == 2 and message in err


def test_bad_implementation_table_exit_2(capsys, tmp_path):
    cfg = _with_table(tmp_path, "e_h = -0.5\n")
    code, _, err = run(capsys, "stress", str(cfg), "--out", str(tmp_path / "o"))
    assert code == 2 and "e_h" in err and "-0.5" in err


def test_worst_speed_error_breaks_the_standstill_margin_and_replays(capsys, tmp_path):
    """touching_zero has margin exactly 0 at standstill: any error on v lets the truck creep
    into the safe set's boundary (the issue's note). Stress finds it; replay reproduces it."""
    out = tmp_path / "w"
    code, stdout, err = run(capsys, "stress", str(TOUCHING), "--trials", "80", "--error-v", "0.2",
                            "--error-mode", "worst", "--no-cut-ins", "--out", str(out), "--json")
    assert code == 1, (stdout, err)
    doc = json.loads(stdout)
    sc = json.loads((out / "scenario.json").read_text())
    assert sc["measurement"]["e_v"] == 0.2 and sc["measurement"]["mode"] in ("worst", "sequence")
    code, stdout, _ = run(capsys, "replay", str(out / "scenario.json"), "--json")
    rep = json.loads(stdout)
    assert code == 1 and rep["reproduced"] is True and rep["min_b"] == doc["min_b"]


def test_stress_takes_the_options_certify_takes():
    """One set of settings means the same thing everywhere (issue 16): stress has every
    implementation option of certify, with the same help."""
    from verify.cli import cli

    names = ("--dt-c", "--lag", "--v2x-delay", "--error-h", "--error-v", "--error-v1", "--lag-window")

    def options(command):
        # the click parameters themselves (rendered help wraps with the column widths)
        return {p.opts[0]: (p.help, p.metavar, p.type.rule(), p.default)
                for p in cli.commands[command].params if p.opts[0] in names}

    assert options("stress") == options("certify") and len(options("stress")) == 7
