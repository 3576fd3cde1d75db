"""controllers.files: the guarded readers and atomic writers every command uses."""

from __future__ import annotations

import pytest

from controllers.errors import CertificateError, ConfigError, OutputError, ScenarioError
from controllers.files import (MAX_NESTING, atomic_write_bytes, check_file_name, check_output_dir,
                               nesting_depth, parse_json_text, parse_toml_text, read_json_file,
                               read_text_file)


def test_json_reader_refuses_every_unreadable_form(tmp_path) -> None:
    cases = {
        "deep": (b"[" * 100000 + b"]" * 100000, "nested too deeply"),
        "just-too-deep": (b"[" * (MAX_NESTING + 1) + b"]" * (MAX_NESTING + 1), "nested more than 64"),
        "bigint": (b"[" + b"7" * 5000 + b"]", "more than 4300 digits"),
        "binary": (b"\x89PNG\r\n\x1a\n\x00\x00", "not UTF-8"),
        "nul": (b'{"a": "\x00"}', "NUL"),
        "nan": (b'{"a": NaN}', "NaN is not a JSON number"),
        # json keeps the last of two equal keys: a reader and the checker would see different values
        "duplicate": (b'{"a": 1, "b": {"c": 1, "c": 2}}', "key 'c' appears twice"),
        "list": (b"[1]", "JSON object"),
        "empty": (b"", "not valid JSON"),
    }
    for name, (data, needle) in cases.items():
        p = tmp_path / f"{name}.json"
        p.write_bytes(data)
        with pytest.raises(CertificateError, match=needle) as info:
            read_json_file(p, "certificate")
        assert str(p) in str(info.value), name
    ok = tmp_path / "ok.json"
    ok.write_bytes(b'\xef\xbb\xbf{"a": [1, 2]}')  # a byte-order mark is dropped
    assert read_json_file(ok) == {"a": [1, 2]}
    assert nesting_depth({"a": [[1]]}) == 3
    with pytest.raises(ScenarioError, match="x.json: not valid JSON"):
        parse_json_text("{", "x.json", error=ScenarioError)


def test_missing_and_directory_inputs(tmp_path) -> None:
    with pytest.raises(ConfigError, match="cannot read the parameter file: no such parameter file"):
        read_text_file(tmp_path / "nope.toml", "parameter file")
    with pytest.raises(ConfigError, match="is a directory"):
        read_text_file(tmp_path, "parameter file")
    with pytest.raises(ConfigError, match="NUL character"):
        read_text_file("a\x00b", "parameter file")


def test_toml_reader(tmp_path) -> None:
    assert parse_toml_text("a = 1", "f.toml") == {"a": 1}
    for text, needle in (("a = " + "1" * 5000, "4300 digits"), ("a = " + "[" * 5000 + "]" * 5000, "nested"),
                         ("a = [", "TOML syntax error")):
        with pytest.raises(ConfigError, match=needle):
            parse_toml_text(text, "f.toml")


def test_output_dir_checks(tmp_path) -> None:
    f = tmp_path / "file"
    f.write_text("x")
    for bad in (f, f / "sub", "/proc/cbfcert-x", "a\x00b"):
        with pytest.raises(OutputError, match="--out"):
            check_output_dir(bad)
    probe = tmp_path / "new" / "deeper"
    assert check_output_dir(probe, create=False) == probe and not (tmp_path / "new").exists()
    assert check_output_dir(probe).is_dir()
    assert sorted(p.name for p in probe.iterdir()) == []  # the probe file is gone


def test_file_names() -> None:
    assert check_file_name("highway 2") == "highway 2"
    for bad in ("", ".", "..", "../x", "a/b", "a\\b", ".hidden", "-rf", "x" * 101, "a\nb", " x", "c:"):
        with pytest.raises(ConfigError, match="must be a plain file name"):
            check_file_name(bad)


def test_atomic_write_replaces_whole_files(tmp_path) -> None:
    p = tmp_path / "a.json"
    atomic_write_bytes(p, b"one")
    atomic_write_bytes(p, b"two")
    assert p.read_bytes() == b"two" and [x.name for x in tmp_path.iterdir()] == ["a.json"]
    with pytest.raises(OutputError):
        atomic_write_bytes(tmp_path / "a.json" / "inside", b"x")  # a parent is a file
