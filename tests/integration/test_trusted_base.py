"""The trusted checker runs without any optimiser, sampler or plotting library.

Real certificates of every kind (certified, certified-with-tolerance, falsified, inconclusive,
gain region) are written, then re-checked in a fresh interpreter in which importing cvxpy,
clarabel, scipy, matplotlib, hypothesis, z3, dask or typst raises ImportError. The checker must
accept all of them and import none of those modules (docs/trusted-base.md); and again with
python-flint and gmpy2 unimportable too (the pure-Python exact fallback).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from fractions import Fraction
from pathlib import Path

from click.testing import CliRunner

from tests.configs import molnar_text
from verify.certificate import certificate_from_result, write_certificate
from verify.cli import cli
from verify.config import load_config
from verify.engine import certify

ROOT = Path(__file__).resolve().parents[2]

BLOCKED = ("cvxpy", "clarabel", "scipy", "matplotlib", "hypothesis", "z3", "dask", "typst")

RUNNER = r"""
import importlib.abc, json, sys
BLOCK = set(sys.argv[1].split(","))
class Blocker(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in BLOCK:
            raise ImportError("blocked for the trusted-base test: " + name)
        return None
sys.meta_path.insert(0, Blocker())
from verify.checker import verify_certificate
from verify.region_certificate import verify_region_certificate
out = {}
for f in sys.argv[2:]:
    d = json.load(open(f))
    rep = (verify_region_certificate if d.get("kind") == "region" else verify_certificate)(d)
    out[f] = [rep.ok, rep.failures()[:3]]
out["loaded"] = sorted({m.split(".")[0] for m in sys.modules} & BLOCK)
out["modules"] = sorted(m for m in sys.modules if m.split(".")[0] in ("verify", "controllers", "rho_models"))
print(json.dumps(out))
"""


def test_checker_runs_with_solvers_and_plotting_absent(tmp_path):
    files = []
    for name, cfg, kw in [
        ("certified", load_config(ROOT / "examples" / "touching_zero.toml"), {}),
        ("inconclusive", load_config(ROOT / "examples" / "touching_zero.toml"), {"time_budget": 0.0}),
        ("falsified", load_config(ROOT / "controllers" / "presets" / "track.toml"), {}),
        ("tolerance", load_config(ROOT / "controllers" / "presets" / "highway.toml"), {"tolerance": Fraction(100)}),
    ]:
        doc = certificate_from_result(certify(cfg, **kw))
        assert doc["verdict"] == {"certified": "certified", "inconclusive": "inconclusive",
                                  "falsified": "falsified", "tolerance": "certified-with-tolerance"}[name]
        path = tmp_path / f"{name}.json"
        write_certificate(doc, path)
        files.append(str(path))
    cfgp = tmp_path / "molnar.toml"
    cfgp.write_text(molnar_text())
    res = CliRunner().invoke(cli, ["region", str(cfgp), "--axes", "alpha,beta", "--range", "alpha=0:1.2",
                                   "--range", "beta=0:1.2", "--workers", "1", "--out", str(tmp_path / "r"),
                                   "--json"], standalone_mode=False)
    assert res.exception is None, res.output
    files.append(json.loads(res.output)["certificate"])
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.run([sys.executable, "-c", RUNNER, ",".join(BLOCKED), *files], capture_output=True,
                          text=True, env=env, cwd=ROOT, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    out = json.loads(proc.stdout)
    for f in files:
        ok, failures = out[f]
        assert ok, (f, failures)
    assert out["loaded"] == []
    # the pure-Python exact fallback (python-flint and gmpy2 unimportable) accepts the same files
    proc = subprocess.run([sys.executable, "-c", RUNNER, ",".join(BLOCKED + ("flint", "gmpy2")), *files],
                          capture_output=True, text=True, env=env, cwd=ROOT, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    pure = json.loads(proc.stdout)
    assert pure["loaded"] == []
    for f in files:
        assert pure[f] == out[f], f
    # the checker's own modules: no falsifier (sampler), no prover search driver, no engine
    for m in ("verify.falsifier", "verify.engine", "verify.prover", "verify.sweep", "verify.simulator"):
        assert m not in out["modules"], m
