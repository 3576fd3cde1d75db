"""One convention for every command (docs/cli.md#conventions).

Walks every click command and option: a help text for each option; numeric options typed
(finite, ranged: verify.commands._options.Real/Whole) with their unit in [brackets]; a
default shown one way (click's show_default, or a "Default: ..." sentence when it is not a
plain value); --json, --quiet and --verbose everywhere. Then runs fast commands: --quiet
prints one line, --json one object with the files written, the default output directory
is out/<name>/<command>/, progress goes to stderr with --verbose and never with --json,
and the shell completion script is generated.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import click
import pytest
from click.testing import CliRunner

from verify.cli import cli
from verify.commands._options import Real, Whole

REPO = Path(__file__).resolve().parents[2]
TOUCHING = str(REPO / "examples" / "touching_zero.toml")
COMMANDS = sorted(cli.commands)


def _options(name: str) -> list[click.Option]:
    return [p for p in cli.commands[name].params if isinstance(p, click.Option) and p.name != "help"]


@pytest.mark.parametrize("name", COMMANDS)
def test_every_option_has_help_units_and_one_default_style(name):
    problems = []
    for p in _options(name):
        opt, text = p.opts[-1], p.help or ""
        if not text.strip():
            problems.append(f"{opt}: no help text")
        if isinstance(p.type, (click.types.FloatParamType, click.types.IntParamType)) and \
                not isinstance(p.type, (Real, Whole)):
            problems.append(f"{opt}: a bare {p.type.name}; use Real/Whole (finite, ranged, says its rule)")
        if isinstance(p.type, Real) and p.type.unit and f"[{p.type.unit}]" not in text:
            problems.append(f"{opt}: unit {p.type.unit} not stated as [{p.type.unit}]")
        if re.search(r"\(default", text, re.I) or re.search(r"(?<!\. )\bdefault[: ]", text):
            problems.append(f"{opt}: write defaults as 'Default: ...' (or show_default): {text!r}")
        plain_default = p.default is not None and not p.is_flag and not p.multiple and not p.required
        if plain_default and not p.show_default and "Default:" not in text:
            problems.append(f"{opt}: default {p.default!r} not shown")
        if plain_default and p.show_default and "Default:" in text:
            problems.append(f"{opt}: default shown twice")
        if p.default is None and not (p.required or p.is_flag or p.multiple) and \
                "Default:" not in text and "Required" not in text:
            problems.append(f"{opt}: optional without a value: say what happens ('Default: ...')")
    assert not problems, "\n".join(problems)


@pytest.mark.parametrize("name", COMMANDS)
def test_every_command_has_json_quiet_verbose(name):
    flags = {o for p in _options(name) for o in p.opts}
    assert {"--json", "--quiet", "-q", "--verbose", "-v"} <= flags


def _run(args: list[str], cwd: Path, env: dict | None = None) -> subprocess.CompletedProcess:
    full = {**os.environ, "PYTHONPATH": str(REPO), **(env or {})}
    return subprocess.run([sys.executable, "-m", "verify.cli", *args], cwd=cwd, env=full,
                          capture_output=True, text=True, timeout=300)


@pytest.fixture(scope="module")
def certified(tmp_path_factory) -> Path:
    """`cbfcert certify` without --out: the default directory out/<name>/certify/."""
    cwd = tmp_path_factory.mktemp("cwd")
    res = _run(["certify", TOUCHING, "--time-budget", "60"], cwd)
    assert res.returncode == 0, res.stderr
    return cwd


def test_default_output_directory_is_out_name_command(certified):
    assert (certified / "out/touching_zero/certify/certificate.json").is_file()
    assert (certified / "out/touching_zero/certify/report.md").is_file()
    res = _run(["sweep", TOUCHING, "--over", "T=2,2.5", "--workers", "1", "--time-budget", "30"], certified)
    assert res.returncode == 0, res.stderr
    assert (certified / "out/touching_zero/sweep/sweep.jsonl").is_file()
    assert "out/touching_zero/sweep/sweep.jsonl" in res.stdout


@pytest.mark.parametrize("args", [
    ["certify", TOUCHING, "--out", "q"],
    ["check-rho", TOUCHING],
    ["verify-certificate", "out/touching_zero/certify/certificate.json"],
    ["sweep", TOUCHING, "--over", "kappa=0.6", "--workers", "1", "--out", "qs"],
])
def test_quiet_prints_the_verdict_line_only(certified, args):
    normal = _run(args, certified) if args[0] != "sweep" else None
    res = _run([*args, "--quiet"] + (["--overwrite"] if args[0] == "sweep" else []), certified)
    assert res.returncode == 0, res.stderr
    lines = res.stdout.splitlines()
    assert len(lines) == 1, res.stdout
    if normal is not None:  # the one line is the normal output's verdict line (timings aside)
        def mask(t: str) -> str:
            return re.sub(r"\d+\.\d+ s\b", "... s", t)

        assert mask(lines[0]) in [mask(t) for t in normal.stdout.splitlines()]


def test_quiet_and_verbose_together_is_a_usage_error(certified):
    res = _run(["check-rho", TOUCHING, "-q", "-v"], certified)
    assert res.returncode == 2 and "--quiet and --verbose: choose one" in res.stderr


def test_verbose_adds_detail(certified):
    res = _run(["certify", TOUCHING, "--out", "v", "--verbose"], certified)
    assert res.returncode == 0
    assert re.search(r"piece \S+: proven by \w+ in [\d.]+ s", res.stdout)


@pytest.mark.parametrize("args", [
    ["certify", TOUCHING, "--out", "j"],
    ["sweep", TOUCHING, "--over", "variant=plain,molnar", "--workers", "1", "--out", "js"],
    ["report", "out/touching_zero/certify/certificate.json", "--format", "md", "--out", "jr"],
])
def test_json_is_one_object_listing_the_files_written(certified, args):
    res = _run([*args, "--json", "--verbose"], certified)  # --verbose must not add to stdout
    assert res.returncode == 0, res.stderr
    doc = json.loads(res.stdout)
    assert doc["files"] and all((certified / f).is_file() for f in doc["files"])
    assert res.stderr == ""  # no progress with --json


def test_progress_goes_to_stderr_with_verbose(certified):
    res = _run(["sweep", TOUCHING, "--over", "T=2,2.5", "--workers", "1", "--out", "p", "--verbose"], certified)
    assert res.returncode == 0
    assert re.search(r"^\[\s*[\d.]+ s\] sweep \d/2", res.stderr, re.M)
    assert not re.search(r"\] sweep", res.stdout)


def test_sweep_resume_refuses_other_axes_naming_them(certified):
    base = ["sweep", TOUCHING, "--workers", "1", "--out", "r"]
    assert _run([*base, "--over", "T=2"], certified).returncode == 0
    res = _run([*base, "--over", "variant=molnar", "--resume"], certified)
    assert res.returncode == 2
    assert "the grid's parameters differ (the file's: rho.T; this sweep's: ccc.variant)" in res.stderr
    res = _run([*base, "--over", "T=2.5", "--resume"], certified)
    assert res.returncode == 2 and "the values of rho.T differ" in res.stderr


@pytest.mark.parametrize("bad, rule", [
    ("kapa=1", "unknown parameter; did you mean 'kappa'"),
    ("kappa=-1", "[ccc] kappa = -1: must be > 0"),
    ("v=0:5:2", "domain.v is a range [lo, hi]; sweep one end"),
    ("variant=fast", "variant"),
])
def test_sweep_axis_errors_name_key_and_rule(certified, bad, rule):
    res = _run(["sweep", TOUCHING, "--over", bad, "--out", "e"], certified)
    assert res.returncode == 2 and rule in res.stderr and "Traceback" not in res.stderr


@pytest.mark.parametrize("shell, marker", [("bash", "complete -o nosort -F"), ("zsh", "compdef"),
                                           ("fish", "complete --no-files --command cbfcert")])
def test_shell_completion_script_is_generated(tmp_path, shell, marker):
    res = _run([], tmp_path, env={"_CBFCERT_COMPLETE": f"{shell}_source"})
    assert res.returncode == 0 and marker in res.stdout and "_CBFCERT_COMPLETE" in res.stdout


def test_completion_completes_commands_and_options(tmp_path):
    res = _run([], tmp_path, env={"_CBFCERT_COMPLETE": "bash_complete", "COMP_WORDS": "cbfcert cert",
                                  "COMP_CWORD": "1"})
    assert "certify" in res.stdout
    res = _run([], tmp_path, env={"_CBFCERT_COMPLETE": "bash_complete", "COMP_WORDS": "cbfcert sweep --ov",
                                  "COMP_CWORD": "2"})
    assert "--over" in res.stdout
    # CONFIG: the shipped names, then the shell's file completion
    res = _run([], tmp_path, env={"_CBFCERT_COMPLETE": "bash_complete", "COMP_WORDS": "cbfcert certify hi",
                                  "COMP_CWORD": "2"})
    assert res.stdout.splitlines() == ["plain,highway", "file,hi"]
    res = _run([], tmp_path, env={"_CBFCERT_COMPLETE": "bash_complete", "COMP_WORDS": "cbfcert pcc track --config tr",
                                  "COMP_CWORD": "4"})
    assert "plain,track" in res.stdout.splitlines()
    # sweep axes: the entries of the CONFIG typed before
    res = _run([], tmp_path, env={"_CBFCERT_COMPLETE": "bash_complete",
                                  "COMP_WORDS": "cbfcert sweep track --over rho.t", "COMP_CWORD": "4"})
    assert res.stdout.splitlines() == ["plain,rho.tau="]
    # ROUTE of pcc: the bundled routes, then files; the experiment names
    res = _run([], tmp_path, env={"_CBFCERT_COMPLETE": "bash_complete", "COMP_WORDS": "cbfcert pcc h",
                                  "COMP_CWORD": "2"})
    assert res.stdout.splitlines() == ["plain,highway", "file,h"]
    res = _run([], tmp_path, env={"_CBFCERT_COMPLETE": "bash_complete", "COMP_WORDS": "cbfcert experiment ",
                                  "COMP_CWORD": "2"})
    assert res.stdout.splitlines() == ["plain,track", "plain,highway"]


def test_help_shows_the_conventions():
    out = CliRunner().invoke(cli, ["sweep", "--help"], terminal_width=200).output
    assert "--quiet" in out and "--verbose" in out and "--json" in out and "Default: out/<name>/sweep." in out
