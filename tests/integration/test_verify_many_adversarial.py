"""``verify-certificate FILE...`` on a hostile mix (verify/commands/verify_certificate.py):
valid, doctored (digest recomputed, so only the claim is false), unreadable, not-a-certificate,
region certificates and a proof the checker cannot walk (a degenerate deep tree). Every file is
named on its own line, in order, the exit code is the worst (2 > 1 > 0), ``--json`` is a list
with one entry per file, no traceback; a doctored file after a valid one is never VALID (no
state carried from one file to the next).
"""

from __future__ import annotations

import copy
import hashlib
import json
from pathlib import Path

import pytest

from verify.certificate import canonical_digest
from verify.cli import main

ROOT = Path(__file__).resolve().parents[2]


def run(capsys, *args) -> tuple[int, str, str]:
    with pytest.raises(SystemExit) as exc:
        main([str(a) for a in args])
    out, err = capsys.readouterr()
    assert "Traceback" not in out + err, out + err
    return int(exc.value.code), out, err


def _write(path: Path, doc) -> Path:
    path.write_text(json.dumps(doc))
    return path


def _redigest(doc):
    doc["digest"] = canonical_digest(doc)
    return doc


@pytest.fixture(scope="module")
def files(tmp_path_factory) -> dict[str, Path]:
    d = tmp_path_factory.mktemp("many")
    with pytest.raises(SystemExit) as exc:
        main(["certify", str(ROOT / "examples" / "touching_zero.toml"), "--out", str(d / "ok"), "--no-report"])
    assert exc.value.code == 0
    with pytest.raises(SystemExit) as exc:
        main(["region", str(ROOT / "examples" / "molnar_chart.toml"), "--axes", "alpha,beta", "--range",
              "alpha=0:1.2", "--range", "beta=0:1.2", "--out", str(d / "reg")])
    assert exc.value.code in (0, 3)
    good = d / "ok" / "certificate.json"
    region = d / "reg" / "region.json"
    base = json.loads(good.read_text())
    out = {"good": good, "region": region}
    # a false multiplier, digest recomputed
    bad = copy.deepcopy(base)
    for st in bad["pieces"]:
        tree = st["certificate"]["tree"]
        if isinstance(tree[0], list) and tree[0][0] == "L":
            tree[0][1][0][1] = "-" + tree[0][1][0][1]
            break
    out["doctored"] = _write(d / "doctored.json", _redigest(bad))
    # a gain edited in the embedded configuration, its SHA-256 and the digest recomputed, the
    # verdict kept 'certified' (alpha = 0.1 is falsified for touching_zero's other data)
    cfgd = copy.deepcopy(base)
    text = cfgd["config"]["text"]
    assert "alpha = 0.4" in text
    cfgd["config"]["text"] = text.replace("alpha = 0.4", "alpha = 1.9", 1)
    cfgd["config"]["sha256"] = hashlib.sha256(cfgd["config"]["text"].encode()).hexdigest()
    out["edited_config"] = _write(d / "edited_config.json", _redigest(cfgd))
    # a tree deeper than the checker walks
    deep = copy.deepcopy(base)
    deep["pieces"][1]["certificate"]["tree"] = [["S", 0]] * 3000 + ["P"] * 3001
    out["deep"] = _write(d / "deep.json", _redigest(deep))
    # the region certificate with a vertex moved, digest recomputed
    reg = json.loads(region.read_text())
    out["region_doctored"] = _write(d / "region_doctored.json", _redigest(_edit_region(reg)))
    (d / "trunc.json").write_text(good.read_text()[: len(good.read_text()) // 2])
    out["truncated"] = d / "trunc.json"
    (d / "binary.json").write_bytes(b"\xff\xfe\x00\x01garbage")
    out["binary"] = d / "binary.json"
    out["other_kind"] = _write(d / "stress.json", {"kind": "stress", "rows": []})
    out["list"] = _write(d / "list.json", [1, 2, 3])
    out["missing"] = d / "missing.json"
    out["dir"] = d
    return out


def _edit_region(reg):
    """A certified vertex moved to other gains (its embedded certificate is of the old gains)."""
    reg = copy.deepcopy(reg)
    assert reg.get("vertices"), "the region has no certified vertex to move"
    gains = reg["vertices"][0]["gains"]
    gains[next(iter(gains))] = "1000"
    return reg


def _headlines(out: str) -> list[str]:
    return [ln for ln in out.splitlines() if not ln.startswith("  ")]


def test_a_doctored_file_after_a_valid_one_is_invalid(capsys, files):
    for name in ("doctored", "edited_config", "deep", "region_doctored"):
        code, out, err = run(capsys, "verify-certificate", files["good"], files[name])
        heads = _headlines(out)
        assert heads[0] == f"{files['good']}: VALID certificate (verdict 'certified')", heads
        assert f"{files[name]}: VALID" not in out, (name, out)
        assert any(h.startswith(f"{files[name]}: ") for h in heads), (name, out, err)
        assert code in (1, 2), name
        assert heads[-1] == "1 of 2 certificates VALID", heads


def test_the_mix_names_every_file_in_order_with_the_worst_exit_code(capsys, files):
    order = ["good", "doctored", "truncated", "region", "deep", "binary", "other_kind", "list", "missing", "dir",
             "edited_config", "region_doctored", "good"]
    paths = [files[k] for k in order]
    code, out, err = run(capsys, "verify-certificate", *paths)
    heads = [h for h in _headlines(out)]
    named = [h for h in heads if " certificates VALID" not in h]
    assert len(named) == len(paths), (heads, err)
    for h, p in zip(named, paths):
        assert h.startswith(f"{p}: "), (h, p)
    status = {k: h.split(": ", 1)[1].split(" ")[0] for k, h in zip(order, named)}
    assert status["good"] == "VALID" and status["doctored"] == "INVALID" and status["edited_config"] == "INVALID"
    assert status["region_doctored"] == "INVALID"
    for k in ("truncated", "binary", "other_kind", "list", "missing", "dir"):
        assert status[k] == "UNREADABLE", (k, status[k])
    assert status["deep"] in ("INVALID", "UNREADABLE")
    assert code == 2
    n_valid = sum(1 for k in order if status[k] == "VALID")
    assert heads[-1] == f"{n_valid} of {len(paths)} certificates VALID"


def test_the_mix_as_json_is_one_entry_per_file(capsys, files):
    order = ["good", "doctored", "deep", "missing", "region", "region_doctored"]
    code, out, _ = run(capsys, "verify-certificate", *[files[k] for k in order], "--json")
    entries = json.loads(out)
    assert [e["file"] for e in entries] == [str(files[k]) for k in order]
    ok = {k: e["ok"] for k, e in zip(order, entries)}
    assert ok["good"] is True and ok["doctored"] is False and ok["missing"] is None
    assert ok["deep"] in (False, None) and ok["region_doctored"] is False
    assert code == 2


def test_worst_exit_code_without_unreadable_files(capsys, files):
    code, _, _ = run(capsys, "verify-certificate", files["good"], files["region"])
    assert code in (0, 1)  # the region certificate is VALID (0) unless its own checks fail
    code, _, _ = run(capsys, "verify-certificate", files["good"], files["doctored"], files["good"])
    assert code == 1
