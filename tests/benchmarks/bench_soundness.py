"""Benchmark: the price of soundness, against the tools a user would reach for.

1. *rho on D*: the exact analysis of a piecewise rho (branch activity, definedness, continuity:
   ``verify.rho_domain.analyse_rho_on_domain``) against Z3 deciding the same continuity
   question (one QF_NRA query per pair of branches: a point of D on both closed regions where
   the branches differ), on formulas that jump only on a face or between sampled points and on
   continuous ones. Z3 answers yes/no; the exact analysis answers with a proof (Groebner
   reduction) or an exact jump point, and is what every command and verify-certificate run.
2. *verify-certificate*: the trusted re-check of a certificate (every proof, every claim field
   re-derived) against ``certify`` that wrote it and against Z3's bare decision of the same
   condition (``verify.z3_check.decide_config_z3``).

Medians of repeated runs in one process; ratios are what compare across machines.

Usage: ``PYTHONPATH=. python tests/benchmarks/bench_soundness.py [--out PATH]``
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from fractions import Fraction
from pathlib import Path

import sympy

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from controllers.errors import FormulaError  # noqa: E402
from controllers.symbols import v as V, v1 as V1  # noqa: E402
from rho_models import make_rho_model  # noqa: E402
from verify.certificate import certificate_from_result  # noqa: E402
from verify.checker import verify_certificate  # noqa: E402
from verify.config import load_config, parse_config  # noqa: E402
from verify.domain import Domain  # noqa: E402
from verify.engine import certify  # noqa: E402
from verify.rho_domain import analyse_rho_on_domain  # noqa: E402

D = Domain(v=(0, 32), v1=(0, 32), a1=(-3, 2))
FORMULAS = {
    "jump on the face v1 = 0": ("d0 + T*v if v1 > 0 else d0 + T*v - c*max(0, min(v, 2.5 - v))",
                                {"d0": 2, "T": Fraction(9, 4), "c": Fraction(27, 8)}),
    "jump between samples": ("d0 + T*v + c*max(0, min(v1 - 2.5, 5 - v1)) if v > 1 else d0 + T*v",
                             {"d0": 2, "T": Fraction(9, 4), "c": Fraction(27, 8)}),
    "continuous kink": ("d0 + T*v + c*max(0, v - v1)", {"d0": 2, "T": Fraction(9, 4), "c": 1}),
    "continuous piecewise": ("d0 + (T*v if v < 20 else 20*T + 2*T*(v - 20))", {"d0": 1, "T": 2}),
    "curved switch": ("v*v1 if v*v1 < 100 else 100", {}),
}


def _median(fn, runs: int):
    times, out = [], None
    for _ in range(runs):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), out


def exact_answer(model) -> str:
    try:
        analyse_rho_on_domain(model, D)
        return "continuous"
    except FormulaError as err:
        return "jump" if "discontinuous" in str(err) else "refused"


def z3_answer(model) -> str:
    import z3

    zv, zw = z3.Real("v"), z3.Real("v1")

    def conv(e):
        if e.is_Rational:
            return z3.RealVal(f"{e.p}/{e.q}")
        if e == V:
            return zv
        if e == V1:
            return zw
        if isinstance(e, sympy.Add):
            return z3.Sum([conv(a) for a in e.args])
        if isinstance(e, sympy.Mul):
            out = conv(e.args[0])
            for a in e.args[1:]:
                out = out * conv(a)
            return out
        if isinstance(e, sympy.Pow) and e.exp.is_Integer and e.exp >= 0:
            out = z3.RealVal(1)
            for _ in range(int(e.exp)):
                out = out * conv(e.base)
            return out
        raise TypeError(e)

    dom = [zv >= 0, zv <= 32, zw >= 0, zw <= 32]
    brs = model.branches()
    for i in range(len(brs)):
        for j in range(i + 1, len(brs)):
            s = z3.Solver()
            s.set("timeout", 30_000)
            s.add(*dom, *[conv(g) >= 0 for g in brs[i].region], *[conv(g) >= 0 for g in brs[j].region],
                  conv(sympy.expand(brs[i].expr - brs[j].expr)) != 0)
            r = s.check()
            if r == z3.sat:
                return "jump"
            if r != z3.unsat:
                return "unknown"
    return "continuous"


def bench_rho(runs: int = 3) -> list[dict]:
    rows = []
    for name, (formula, params) in FORMULAS.items():
        model = make_rho_model("expression", {"formula": formula, "params": params})
        t_exact, ans = _median(lambda: exact_answer(model), runs)
        try:
            t_z3, zans = _median(lambda: z3_answer(model), runs)
        except ImportError:
            t_z3, zans = float("nan"), "n/a"
        rows.append({"benchmark": "rho on D", "instance": name, "branches": len(model.branches()),
                     "exact_answer": ans, "exact_s": round(t_exact, 4), "z3_answer": zans,
                     "z3_s": round(t_z3, 4), "exact_over_z3": round(t_exact / t_z3, 2) if t_z3 else None,
                     "agree": ans == zans or (ans == "refused" and zans == "jump")})
    return rows


def bench_verify(runs: int = 3) -> list[dict]:
    rows = []
    cases = [
        ("touching_zero (certified)", load_config(ROOT / "examples" / "touching_zero.toml"), {}),
        ("highway (falsified)", load_config(ROOT / "controllers" / "presets" / "highway.toml"), {}),
        ("track (falsified)", load_config(ROOT / "controllers" / "presets" / "track.toml"), {}),
        ("highway, tolerance 100", load_config(ROOT / "controllers" / "presets" / "highway.toml"),
         {"tolerance": Fraction(100)}),
    ]
    for name, cfg, kw in cases:
        t_cert, res = _median(lambda: certify(cfg, time_budget=60, **kw), runs)
        doc = certificate_from_result(res)
        t_ver, rep = _median(lambda: verify_certificate(doc), runs)
        assert rep.ok, rep.failures()
        try:
            from verify.z3_check import decide_config_z3

            zv, t_z3 = decide_config_z3(cfg, timeout_s=30)
        except ImportError:
            zv, t_z3 = "n/a", float("nan")
        rows.append({"benchmark": "verify-certificate", "instance": name, "verdict": res.verdict.value,
                     "pieces": len(res.piece_set.pieces), "certify_s": round(t_cert, 3),
                     "verify_s": round(t_ver, 3), "verify_over_certify": round(t_ver / t_cert, 2),
                     "z3_verdict": zv, "z3_s": round(t_z3, 3),
                     "verify_over_z3": round(t_ver / t_z3, 1) if t_z3 else None})
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(ROOT / "tests" / "benchmarks" / "results" / "soundness.json"))
    ap.add_argument("--runs", type=int, default=3)
    args = ap.parse_args(argv)
    rows = bench_rho(args.runs) + bench_verify(args.runs)
    notes = ("rho on D: median of the runs of verify.rho_domain.analyse_rho_on_domain (exact: Groebner "
             "reduction of the branch difference modulo the boundary equalities, or an exact jump point "
             "confirmed by the formula's literal values) versus Z3 (QF_NRA, one query per branch pair: a "
             "point of D on both closed regions where the branches differ); both on D = [0, 32]^2. "
             "verify-certificate: median of the runs of verify.checker.verify_certificate on the certificate "
             "of the same run, versus verify.engine.certify that wrote it and verify.z3_check.decide_config_z3 "
             "(Z3's bare yes/no for the whole CBF condition, 1 run, 30 s timeout).")
    doc = {"name": "soundness", "rows": rows, "notes": notes}
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(doc, indent=2) + "\n", encoding="utf-8")
    for r in rows:
        print(r)
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
