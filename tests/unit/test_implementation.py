"""``[implementation]``: the parameters, the table, the shared command-line options."""

from __future__ import annotations

from fractions import Fraction as F

import pytest
import subprocess
import sys
from pathlib import Path

from click.testing import CliRunner

from controllers.errors import ConfigError
from controllers.implementation import IMPLEMENTATION_KEYS, Implementation
from verify.cli import cli
from verify.config import config_to_toml, config_with, load_config, parse_config


def _with_table(body: str) -> str:
    return config_to_toml(load_config("touching_zero")) + "\n[implementation]\n" + body + "\n"


def test_ideal_is_all_zero_and_absent_table_is_ideal():
    assert Implementation.ideal.is_ideal
    assert load_config("touching_zero").implementation == Implementation.ideal
    assert not Implementation(dt_c=F(1, 10)).is_ideal


def test_table_is_parsed_exactly():
    cfg = parse_config(_with_table("dt_c = 0.1\ntau_a = \"1/3\"\ne_h = 0.5\nlag_window = 1"), source="x.toml")
    im = cfg.implementation
    assert (im.dt_c, im.tau_a, im.e_h, im.lag_window) == (F(1, 10), F(1, 3), F(1, 2), F(1))
    # canonical TOML round trip keeps it; an ideal configuration keeps its text
    assert parse_config(config_to_toml(cfg)).implementation == im
    assert "[implementation]" not in config_to_toml(load_config("touching_zero"))


@pytest.mark.parametrize("body,needle", [
    ("dt_c = -0.1", "[implementation] dt_c = -0.1: must be >= 0"),
    ("e_v = nan", "[implementation] e_v = nan"),
    ("tau_a = 11", "[implementation] tau_a = 11: outside the plausible range [0, 10]"),
    ("e_h = 1e-12", "nonzero but smaller than 1e-09"),
    ("dtc = 0.1", "[implementation] dtc = 0.1: unknown key; did you mean 'dt_c'"),
    ("lag_window = 1", "only meaningful with tau_a > 0"),
    ("tau_a = 0.5\nlag_window = 0", "lag_window = 0: must be > 0"),
    ("e_v1 = \"fast\"", "[implementation] e_v1 = \"fast\": must be a number"),
])
def test_bad_values_name_file_key_value_rule(body, needle):
    with pytest.raises(ConfigError) as err:
        parse_config(_with_table(body), source="x.toml")
    assert str(err.value).startswith("x.toml: ")
    assert needle in str(err.value)


def test_config_with_sets_and_clears_keys():
    cfg = config_with(load_config("touching_zero"), dt_c=0.1, tau_a=0.5, lag_window=2)
    assert cfg.implementation.lag_window == 2
    assert config_with(cfg, lag_window=None).implementation.lag_window is None
    assert config_with(cfg, dt_c=0, tau_a=0, lag_window=None).implementation.is_ideal


def test_keys_are_the_dataclass_fields():
    from dataclasses import fields

    assert [f.name for f in fields(Implementation)] == list(IMPLEMENTATION_KEYS)


@pytest.mark.parametrize("command", ["certify", "region", "sweep", "envelope", "implementation-limit"])
def test_every_command_takes_the_same_options(command):
    out = CliRunner().invoke(cli, [command, "--help"]).output
    for opt in ("--dt-c", "--lag ", "--v2x-delay", "--error-h", "--error-v ", "--error-v1", "--lag-window"):
        assert opt in out, (command, opt)


@pytest.mark.parametrize("args,needle", [
    (["--lag", "-1"], "--lag = -1: must be a finite number in [0, 10] (s)"),
    (["--error-h", "nan"], "--error-h = nan"),
    (["--lag-window", "1"], "lag_window = 1: only meaningful with tau_a > 0"),
])
def test_bad_options_exit_2_without_traceback(tmp_path, args, needle):
    res = _run(["certify", "touching_zero", "--out", str(tmp_path / "o"), *args])
    assert res.returncode == 2, res.stderr
    assert needle in res.stderr
    assert "Traceback" not in res.stderr


def test_no_braking_limit_is_refused(tmp_path):
    res = _run(["certify", "molnar_chart", "--dt-c", "0.1", "--out", str(tmp_path / "o")])
    assert res.returncode == 2
    assert "[limits] max_decel = inf" in res.stderr


def _run(args):
    root = Path(__file__).resolve().parents[2]
    return subprocess.run([sys.executable, "-m", "verify.cli", *args], capture_output=True, text=True, cwd=root,
                          env={"PYTHONPATH": str(root), "PATH": "/usr/bin:/bin"}, timeout=120)


def test_derived_configuration_hash_does_not_depend_on_the_order_of_the_options():
    # the canonical text (and so the sha256 a certificate or report binds) is one per
    # configuration: [implementation] keys are written in one order
    from verify.config import config_with, load_config

    base = load_config("touching_zero")
    a = config_with(base, tau_a=0.5, dt_c=0.2, e_v1=0.1)
    b = config_with(base, e_v1=0.1, dt_c=0.2, tau_a=0.5)
    assert a.sha256 == b.sha256 and a.source_text == b.source_text


def test_collision_words_follow_rho_min_against_eta():
    """{b >= -eta} ∩ D excludes collision exactly when rho >= eta on D (h = rho + b >= rho - eta)."""
    from verify.robust import collision_words

    assert collision_words(F(2), F(0)).startswith("collision-free")
    assert collision_words(F(2), F(2)).startswith("collision-free")  # h >= 0 at the boundary
    assert collision_words(F(2), F(201, 100)).startswith("collisions are NOT excluded")
    assert collision_words(F(0), F(1, 10**6)).startswith("collisions are NOT excluded")
