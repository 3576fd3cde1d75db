"""Shipped parameter files usable by name (verify/shipped.py, ``cbfcert presets``)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from controllers.errors import ConfigError
from controllers.presets import preset_names, preset_path
from verify.config import load_config
from verify.shipped import ShippedKind, examples_dir, resolve_parameter_file, shipped_files

ROOT = Path(__file__).resolve().parents[2]


def test_every_preset_and_example_is_listed() -> None:
    files = shipped_files()
    names = [f.name for f in files]
    assert names[: len(preset_names())] == preset_names()  # presets first
    assert {"track", "highway", "touching_zero", "molnar_chart", "ttc"} <= set(names)
    assert len(names) == len(set(names))
    assert examples_dir() == ROOT / "examples"
    assert {p.stem for p in (ROOT / "examples").glob("*.toml")} == {
        f.name for f in files if f.kind is ShippedKind.EXAMPLE}
    for f in files:
        assert f.path.is_file() and f.summary, f  # one line saying what the file is
        assert "bad" not in f.path.parts


@pytest.mark.parametrize("name", ["track", "highway", "track.toml", "touching_zero", "ttc"])
def test_a_bare_name_loads_the_shipped_file(name: str, tmp_path: Path,
                                            monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)  # no such file here
    stem = name.removesuffix(".toml")
    want = preset_path(stem) if stem in preset_names() else ROOT / "examples" / f"{stem}.toml"
    assert resolve_parameter_file(name) == want
    cfg = load_config(name)
    assert cfg.sha256 == load_config(want).sha256 and cfg.path == want


def test_an_existing_file_wins_over_a_preset(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    text = (ROOT / "examples" / "touching_zero.toml").read_text()
    Path("track").write_text(text)
    assert resolve_parameter_file("track") == Path("track")
    assert load_config("track").name == "touching_zero"


@pytest.mark.parametrize("text", ["nope", "sub/track", "./track", ""])
def test_paths_and_unknown_names_are_not_resolved(text: str, tmp_path: Path,
                                                  monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    assert resolve_parameter_file(text) == Path(text)
    if text:
        with pytest.raises(ConfigError, match="cannot read the parameter file.*cbfcert presets"):
            load_config(text)


def test_examples_are_package_data() -> None:
    """pyproject installs examples/ as verify/examples (where examples_dir looks first)."""
    meta = tomllib.loads((ROOT / "pyproject.toml").read_text())
    st = meta["tool"]["setuptools"]
    assert "verify.examples" in st["packages"]
    assert st["package-dir"]["verify.examples"] == "examples"
    assert "*.toml" in st["package-data"]["verify.examples"]
    assert "*.toml" in st["package-data"]["controllers.presets"]


def _cli(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    return subprocess.run([sys.executable, "-m", "verify.cli", *args], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=120)


def test_presets_command(tmp_path: Path) -> None:
    res = _cli("presets", "--json", cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    rows = json.loads(res.stdout)["presets"]
    assert [r["name"] for r in rows] == [f.name for f in shipped_files()]
    assert {r["kind"] for r in rows} == {"preset", "example"}
    text = _cli("presets", cwd=tmp_path)
    assert text.returncode == 0 and "track" in text.stdout and "preset" in text.stdout


def test_a_preset_name_works_on_the_command_line(tmp_path: Path) -> None:
    res = _cli("check-rho", "track", cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    assert res.stdout.startswith("track: Assumption 1") and "PROVEN" in res.stdout
