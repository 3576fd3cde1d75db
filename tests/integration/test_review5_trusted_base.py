"""Review (round 5, issue 14): certificates of the new code re-check on the trusted base alone.

tests/integration/test_trusted_base.py re-checks certificates of the shipped examples in an
interpreter where the solvers, samplers and plotting libraries (and then python-flint and gmpy2)
cannot be imported. These are the certificates the new code paths write: root ``P``/``X`` leaves
and simplex multiplier leaves (the cubic rho on the heavy truck), a counterexample the coarse
stage confirms (IDM gap), a certified-with-tolerance one, and a falsified one with a ``sqrt``
branch (its ``rho_bounds`` from the enclosure with ``defined_only``, re-derived by the checker).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from fractions import Fraction
from pathlib import Path

from tests.integration.test_trusted_base import BLOCKED, RUNNER
from verify.certificate import certificate_from_result, write_certificate
from verify.config import parse_config
from verify.engine import certify

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tests" / "benchmarks"))
import bench_engine as be  # noqa: E402


def test_issue14_certificates_recheck_on_the_trusted_base(tmp_path):
    cases = [
        ("simplex", be.HARD["cubic heavy-truck"], None, "certified"),
        ("coarse", be.HARD["idm T=21/16"], None, "falsified"),
        ("tolerance", be._CUBIC.replace('k = "12775/4"', "k = 2900") + be._CONTROLLER, Fraction(1),
         "certified-with-tolerance"),
        ("sqrt", be._expression("sq", "d0 + T*v + sqrt(v*v + 1) - 1", d0="2.0", T="2.25") + be._CONTROLLER, None,
         "falsified"),
    ]
    files = []
    for name, text, tol, verdict in cases:
        doc = certificate_from_result(certify(parse_config(text, source=f"<review {name}>"), tolerance=tol))
        assert doc["verdict"] == verdict, name
        path = tmp_path / f"{name}.json"
        write_certificate(doc, path)
        files.append(str(path))
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    outs = []
    for blocked in (BLOCKED, BLOCKED + ("flint", "gmpy2")):
        proc = subprocess.run([sys.executable, "-c", RUNNER, ",".join(blocked), *files], capture_output=True,
                              text=True, env=env, cwd=ROOT, timeout=600)
        assert proc.returncode == 0, proc.stderr[-3000:]
        out = json.loads(proc.stdout)
        assert out["loaded"] == []
        for f in files:
            assert out[f][0], (f, out[f][1])
        outs.append(out)
    assert all(outs[0][f] == outs[1][f] for f in files)
