"""Fuzzing the real CLI entry point (:func:`verify.cli.main`, in process) with bad inputs.

Hypothesis mutates the bytes and values of the files users pass -- a parameter file
(TOML), a certificate and a scenario (JSON), a route (CSV) -- and picks odd output paths,
then asserts for every run:

* the exit code is one the command documents (:func:`verify.exit_codes.documented_codes`);
* stderr has no traceback (and no warning: warnings are errors in the tests);
* no file appears outside the example's own directory;
* nothing is half-written: no temporary file is left, every JSON written parses;
* the run finishes within :data:`BOUND` seconds.

The default run is short (``CBFCERT_FUZZ_EXAMPLES``, default 30 examples per target);
``CBFCERT_FUZZ_EXAMPLES=500 python -m pytest tests/property/test_cli_fuzz.py`` searches longer.
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import json
import os
import tempfile
import time
from pathlib import Path

import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from verify.cli import main
from verify.exit_codes import documented_codes

ROOT = Path(__file__).resolve().parents[2]
TOUCHING_TEXT = (ROOT / "examples" / "touching_zero.toml").read_text(encoding="utf-8")
EXAMPLES = int(os.environ.get("CBFCERT_FUZZ_EXAMPLES", "30"))
#: Seconds one CLI run may take.
BOUND = 60.0

FUZZ = settings(max_examples=EXAMPLES, deadline=None, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])

# ---------------------------------------------------------------------------------------
# values and mutations
# ---------------------------------------------------------------------------------------
EXTREME_TOML = ["1e308", "-1e308", "1e-308", "5e-324", "0", "-0.0", "nan", "inf", "-inf", '"1/0"',
                '"x"', "9" * 5000, "[" * 3000 + "]" * 3000, "[]", "[1e308, 1e308]", "[0, 1e308]", "{}",
                "true", '"\\u0000"', '"../../../tmp/evil"', "1" * 30, "0.1e400", '"1e308/1e-308"',
                "-1", "100", "1000.5", "[-3.0, 2.0]", "[2.0, -3.0]", '"1/3"', "2.25"]
# values at the edges of the documented plausible ranges: accepted, the exact path must cope
EDGE_TOML = ["100", "1000", "0.01", "60", "50", "0", "1e-9", "0.0001", "[0, 100]", "[-50, 50]",
             "[99.99, 100]", '"1/7"', "123456.789", "200000", "1e7", "0.1", "20"]
KEYS = ["name", "mass", "effective_mass", "max_decel", "max_accel", "max_power", "variant", "h_st",
        "kappa", "v_max", "alpha", "beta", "alpha_cc", "delta", "model", "d0", "T", "v", "v1", "a1",
        "closing_max", "gamma", "unknown_key"]


def _replace_value(text: str, key: str, value: str) -> str:
    out, done = [], False
    for line in text.splitlines():
        if not done and line.split("=")[0].strip() == key:
            out.append(f"{key} = {value}")
            done = True
        else:
            out.append(line)
    if not done:
        out.insert(1, f"{key} = {value}")
    return "\n".join(out) + "\n"


@st.composite
def mutated_bytes(draw, base: bytes) -> bytes:
    """``base`` with a few byte-level edits: flips, deletions, insertions, truncation."""
    data = bytearray(base)
    for _ in range(draw(st.integers(0, 4))):
        kind = draw(st.sampled_from(["flip", "delete", "insert", "truncate", "duplicate"]))
        if not data:
            break
        i = draw(st.integers(0, len(data) - 1))
        if kind == "flip":
            data[i] = draw(st.integers(0, 255))
        elif kind == "delete":
            del data[i:i + draw(st.integers(1, 20))]
        elif kind == "insert":
            data[i:i] = draw(st.binary(min_size=1, max_size=12) | st.sampled_from(
                [b"\xef\xbb\xbf", b"\x00", b"\r\n", b"[[", b"]]", b'"', b"\\", b"9" * 50, b"\xff\xfe"]))
        elif kind == "truncate":
            del data[i:]
        else:
            j = draw(st.integers(i, min(len(data), i + 80)))
            data[j:j] = data[i:j]
    return bytes(data)


@st.composite
def config_bytes(draw) -> bytes:
    text = TOUCHING_TEXT
    for _ in range(draw(st.integers(0, 3))):
        text = _replace_value(text, draw(st.sampled_from(KEYS)),
                              draw(st.sampled_from(EDGE_TOML) | st.sampled_from(EXTREME_TOML) | st.floats().map(
                                  lambda x: repr(x) if x == x and abs(x) != float("inf") else "nan")))
    data = text.encode()
    if draw(st.integers(0, 3)) == 0:
        data = draw(mutated_bytes(data))
    return data


def _scenario(**changes) -> dict:
    doc = {"version": 1, "name": "t", "duration": 3.0, "dt": 0.05,
           "initial": {"h": 60.0, "v": 20.0, "v1": 20.0},
           "lead": {"segments": [{"duration": 3.0, "a1": 0.0}]},
           "nominal": {"kind": "constant", "u": 0.0},
           "config": {"name": "touching_zero", "sha256": hashlib.sha256(TOUCHING_TEXT.encode()).hexdigest(),
                      "text": TOUCHING_TEXT},
           "expected": {"min_b": 13.0, "violated": False}}
    doc.update(changes)
    return doc


JSON_VALUES = st.one_of(
    st.none(), st.booleans(), st.integers(-10**6, 10**6), st.floats(allow_nan=False, allow_infinity=False),
    st.sampled_from([1e308, -1e308, 5e-324, 10**400, "1/0", "nan", "", "x" * 200, [], {}, [[[[]]]],
                     "../../../tmp/evil"]),
    st.text(max_size=20))


@st.composite
def json_mutation(draw, doc: dict) -> bytes:
    """``doc`` with random keys set to odd values (nested paths too), then maybe byte edits."""
    doc = json.loads(json.dumps(doc))
    for _ in range(draw(st.integers(0, 4))):
        target = doc
        while isinstance(target, dict) and target and draw(st.booleans()):
            k = draw(st.sampled_from(sorted(target)))
            if isinstance(target[k], dict):
                target = target[k]
            else:
                break
        if isinstance(target, dict):
            key = draw(st.sampled_from(sorted(target) + ["unknown"])) if target else "unknown"
            if draw(st.integers(0, 5)) == 0:
                target.pop(key, None)
            else:
                target[key] = draw(JSON_VALUES)
    text = json.dumps(doc, allow_nan=True)
    if draw(st.integers(0, 9)) == 0:
        text = draw(st.sampled_from(["[" * 100000 + "]" * 100000, '{"a": ' + "1" * 100000 + "}", "NaN",
                                     "[]", "null", '"x"']))
    data = text.encode()
    if draw(st.integers(0, 3)) == 0:
        data = draw(mutated_bytes(data))
    return data


ROUTE = b"s,elevation,v_max\n0,250,20\n100,251,20\n200,250,20\n"
ODD_OUT = st.sampled_from(["out", "a/b/c", "ü nicode dir", "x" * 300, "/proc/cbfcert-fuzz", "FILE",
                           "sub/../inside", "with\x00nul", ""])

# ---------------------------------------------------------------------------------------
# the runner and its invariants
# ---------------------------------------------------------------------------------------


def _run(command: str, argv: list[str], cwd: Path) -> tuple[int, str, str]:
    """``main(argv)`` in ``cwd``; returns (code, stdout, stderr) and checks the invariants."""
    root = cwd.parent
    before_root = sorted(p.name for p in root.iterdir())
    out, err = io.StringIO(), io.StringIO()
    old = Path.cwd()
    os.chdir(cwd)
    t0 = time.perf_counter()
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                main([command, *argv])
                code = 0
            except SystemExit as exc:
                code = exc.code if isinstance(exc.code, int) else 2
    finally:
        os.chdir(old)
    seconds = time.perf_counter() - t0
    stdout, stderr = out.getvalue(), err.getvalue()
    assert "Traceback" not in stderr, stderr
    assert code in documented_codes(command), (code, stderr)
    assert seconds < BOUND, f"{command} took {seconds:.1f} s"
    assert sorted(p.name for p in root.iterdir()) == before_root, "a file appeared outside the example dir"
    assert not Path("/tmp/evil").exists()
    for p in cwd.rglob("*"):
        assert ".tmp" not in p.name and not p.name.startswith(".cbfcert-"), f"left behind: {p}"
        if p.suffix == ".json" and p.is_file() and p.parent != cwd:
            json.loads(p.read_text(encoding="utf-8"))  # complete, never half-written
    if code == 2:
        assert stderr.strip(), "exit 2 without a message"
    event(f"{command}: exit {code}")
    return code, stdout, stderr


@contextlib.contextmanager
def _example_dir():
    with tempfile.TemporaryDirectory(prefix="cbfcert-fuzz-") as root:
        work = Path(root) / "work"
        work.mkdir()
        yield work


def _out_arg(work: Path, odd: str) -> str:
    if odd == "FILE":
        (work / "a-file").write_text("keep")
        return str(work / "a-file")
    if odd.startswith("/"):
        return odd
    return str(work / odd) if odd else ""


# ---------------------------------------------------------------------------------------
# the targets
# ---------------------------------------------------------------------------------------
@FUZZ
@given(data=config_bytes())
def test_fuzz_parameter_files(data: bytes) -> None:
    with _example_dir() as work:
        cfg = work / "c.toml"
        cfg.write_bytes(data)
        _run("check-rho", [str(cfg), "--json"], work)


@FUZZ
@given(data=config_bytes(), odd=ODD_OUT)
def test_fuzz_certify(data: bytes, odd: str) -> None:
    with _example_dir() as work:
        cfg = work / "c.toml"
        cfg.write_bytes(data)
        argv = [str(cfg), "--time-budget", "2", "--json"]
        out = _out_arg(work, odd)
        if odd != "out":  # without --out the default is out/<name> under the example dir
            argv += ["--out", out]
        code, _, _ = _run("certify", argv, work)
        if odd == "FILE":
            assert (work / "a-file").read_text() == "keep"


@pytest.fixture(scope="module")
def certificate_doc(tmp_path_factory) -> dict:
    d = tmp_path_factory.mktemp("fuzz-cert")
    with pytest.raises(SystemExit) as exc:
        main(["certify", str(ROOT / "examples" / "touching_zero.toml"), "--out", str(d), "--json"])
    assert exc.value.code == 0
    return json.loads((d / "certificate.json").read_text())


@FUZZ
@given(data=st.data())
def test_fuzz_certificates(certificate_doc: dict, data) -> None:
    blob = data.draw(json_mutation(certificate_doc))
    with _example_dir() as work:
        f = work / "certificate.json"
        f.write_bytes(blob)
        code, _, _ = _run("verify-certificate", [str(f)], work)
        _run("report", [str(f), "--format", "md", "--out", str(work / "rep")], work)


@FUZZ
@given(blob=json_mutation(_scenario()), odd=ODD_OUT)
def test_fuzz_scenarios(blob: bytes, odd: str) -> None:
    with _example_dir() as work:
        f = work / "scenario.json"
        f.write_bytes(blob)
        out = _out_arg(work, odd)
        _run("replay", [str(f)], work)
        _run("simulate", [str(f), "--out", out] if out else [str(f)], work)


@FUZZ
@given(blob=mutated_bytes(ROUTE) | st.sampled_from([
    b"\xef\xbb\xbfs;elevation;v_max\n0;250,5;20\n100;251;20\n", b"s,elevation,v_max\n" + b"0,250,20\n" * 3,
    b"s,elevation,v_max\n0,250,1e308\n100,251,1e308\n", b"s,elevation,v_max\n0,1e308,20\n100,-1e308,20\n"]))
def test_fuzz_routes(blob: bytes) -> None:
    with _example_dir() as work:
        f = work / "route.csv"
        f.write_bytes(blob)
        _run("pcc", [str(f), "--config", "track", "--out", str(work / "o")], work)
