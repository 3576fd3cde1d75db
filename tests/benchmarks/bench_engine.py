"""Engine benchmarks: certification wall time, falsifier kernel throughput, Z3 side by side.

Usage::

    PYTHONPATH=. python tests/benchmarks/bench_engine.py [--out tests/benchmarks/results/engine.json]

(a) ``verify.engine.certify`` wall time, median of 3 runs, on the presets ``track`` and
    ``highway``, ``examples/touching_zero.toml`` and the touching-zero controller with
    ``rho`` = braking, quadratic-braking, rss (target: < 5 s each);
(b) falsifier kernel throughput: states/s of ``verify.falsifier.margin_batched`` on 2e6
    random states (median of 5), against a naive per-state Python loop over the same float
    formulas (``margin_numpy`` called on one state at a time, 2e4 states, extrapolated);
    target >= 1e7 states/s;
(c) the same instances decided by the whole problem written directly in Z3
    (``verify.z3_check.decide_config_z3``, 30 s timeout, 1 run): both verdicts and times.

Writes ``{"name": "engine", "rows": [...], "notes": "..."}`` (the convention of
``tests/benchmarks/run.py``) and prints a table.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from verify.config import load_config, parse_config  # noqa: E402
from verify.engine import certify  # noqa: E402
from verify.falsifier import margin_batched, margin_numpy  # noqa: E402

CERTIFY_TARGET_S = 5.0
THROUGHPUT_TARGET = 1e7

# the touching-zero controller (examples/touching_zero.toml) with other critical distances
_CONTROLLER = """
[limits]
max_decel = 3.0
max_accel = 2.0
max_power = 93000.0

[ccc]
variant = "tapered"
h_st = 5.0
kappa = 0.4
v_max = 32.0
alpha = 0.4
beta = 0.3
alpha_cc = 0.7
delta = 20.0

[domain]
v = [0.0, 32.0]
v1 = [0.0, 32.0]
a1 = [-3.0, 2.0]
closing_max = 2.0

[cbf]
gamma = 0.5
"""

VARIANTS = {
    "touching_zero/braking": """name = "touching_zero_braking"
[rho]
model = "braking"   # He & Orosz: truck and lead brake at 3 m/s^2, 2.25 s margin (certified)
d0 = 2.0
tau = 2.25
a_e = 3.0
a_l = 3.0
""",
    "touching_zero/quadratic-braking": """name = "touching_zero_quadratic_braking"
[rho]
model = "quadratic-braking"
d0 = 2.0
tau = 1.0
a_e = 3.0
a_l = 3.0
""",
    "touching_zero/rss": """name = "touching_zero_rss"
[rho]
model = "rss"
d0 = 2.0
r = 0.5
a_acc = 1.0
b_min = 3.0
b_max = 3.0
""",
}


def instances():
    out = [
        ("track", load_config(ROOT / "controllers" / "presets" / "track.toml")),
        ("highway", load_config(ROOT / "controllers" / "presets" / "highway.toml")),
        ("touching_zero", load_config(ROOT / "examples" / "touching_zero.toml")),
    ]
    for name, rho in VARIANTS.items():
        out.append((name, parse_config(rho + _CONTROLLER, source=f"<bench {name}>")))
    return out


def bench_certify(name, cfg, runs: int = 3) -> dict:
    times, verdict, pieces = [], None, None
    for _ in range(runs):
        t0 = time.perf_counter()
        r = certify(cfg, time_budget=60)
        times.append(time.perf_counter() - t0)
        verdict, pieces = r.verdict.value, len(r.piece_set.pieces)
    med = statistics.median(times)
    return {"benchmark": "certify", "instance": name, "pieces": pieces, "engine_verdict": verdict,
            "engine_s": round(med, 3), "runs": runs, "target": f"< {CERTIFY_TARGET_S:g} s",
            "meets_target": med < CERTIFY_TARGET_S}


def bench_z3(name, cfg, row: dict) -> None:
    try:
        from verify.z3_check import decide_config_z3
    except ImportError:  # pragma: no cover
        row.update(z3_verdict="n/a", z3_s=None)
        return
    try:
        verdict, sec = decide_config_z3(cfg, timeout_s=30)
    except Exception as err:  # a baseline failure is recorded, not fatal
        verdict, sec = f"error: {type(err).__name__}", float("nan")
    row["z3_verdict"] = verdict
    row["z3_s"] = round(sec, 3)
    row["agree"] = (verdict == row["engine_verdict"]) if verdict in ("certified", "falsified") and \
        row["engine_verdict"] in ("certified", "falsified") else None


def _random_states(cfg, n: int, seed: int = 1):
    rng = np.random.default_rng(seed)
    dom = cfg.domain
    b = rng.uniform(0, 50, n)
    v = rng.uniform(float(dom.v[0]), float(dom.v[1]), n)
    v1 = rng.uniform(float(dom.v1[0]), float(dom.v1[1]), n)
    a1 = rng.uniform(float(dom.a1[0]), float(dom.a1[1]), n)
    return b, v, v1, a1


def bench_throughput(name, cfg, n: int = 2_000_000, runs: int = 5, n_naive: int = 20_000) -> dict:
    b, v, v1, a1 = _random_states(cfg, n)
    margin_batched(cfg, b[:100_000], v[:100_000], v1[:100_000], a1[:100_000])  # warm-up
    rates = []
    for _ in range(runs):
        t0 = time.perf_counter()
        m = margin_batched(cfg, b, v, v1, a1)
        rates.append(n / (time.perf_counter() - t0))
    rate = statistics.median(rates)
    # naive baseline: the same float formulas, one state per call, in a Python loop
    bs, vs, v1s, a1s = (x[:n_naive].tolist() for x in (b, v, v1, a1))
    t0 = time.perf_counter()
    naive = [float(margin_numpy(cfg, bi, vi, v1i, ai)) for bi, vi, v1i, ai in zip(bs, vs, v1s, a1s)]
    naive_rate = n_naive / (time.perf_counter() - t0)
    if not np.allclose(np.asarray(naive), m[:n_naive], rtol=1e-12, atol=1e-9):
        raise AssertionError(f"{name}: batched and per-state margins differ")
    return {"benchmark": "falsifier-kernel", "instance": name, "states": n,
            "states_per_s": float(f"{rate:.4g}"), "naive_states_per_s": float(f"{naive_rate:.4g}"),
            "speedup": round(rate / naive_rate, 1), "runs": runs,
            "target": f">= {THROUGHPUT_TARGET:.0e} states/s", "meets_target": rate >= THROUGHPUT_TARGET}


def print_table(rows) -> None:
    cols: list[str] = []
    for r in rows:
        cols += [k for k in r if k not in cols]
    cells = [[("" if r.get(c) is None else str(r.get(c))) for c in cols] for r in rows]
    width = [max(len(c), *(len(x[i]) for x in cells)) for i, c in enumerate(cols)]
    print(" | ".join(c.ljust(w) for c, w in zip(cols, width)))
    print("-|-".join("-" * w for w in width))
    for x in cells:
        print(" | ".join(s.ljust(w) for s, w in zip(x, width)))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(ROOT / "tests" / "benchmarks" / "results" / "engine.json"))
    args = ap.parse_args(argv)
    rows = []
    insts = instances()
    for name, cfg in insts:
        row = bench_certify(name, cfg)
        bench_z3(name, cfg, row)
        rows.append(row)
        print(f"certify {name}: {row['engine_verdict']} {row['engine_s']} s; z3 {row['z3_verdict']} "
              f"{row['z3_s']} s", file=sys.stderr)
    for name, cfg in insts:
        if name in ("touching_zero", "track"):
            rows.append(bench_throughput(name, cfg))
    notes = ("certify: median of 3 wall-clock runs of verify.engine.certify (time_budget 60 s), "
             "falsifier first, then the Bernstein/SOS provers. z3: verify.z3_check.decide_config_z3, "
             "the whole CBF condition as one QF_NRA query written directly in Z3 (If-then-else law, "
             "sat as closed cases), 30 s timeout, 1 run; z3 'unsat' is a solver answer, not a "
             "re-checkable certificate. falsifier-kernel: margin_batched on 2e6 uniform random "
             "(b, v, v1, a1), median of 5, versus margin_numpy called once per state in a Python loop "
             "on 2e4 states (extrapolated rate); both give the same margins.")
    doc = {"name": "engine", "rows": rows, "notes": notes}
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(doc, indent=2) + "\n", encoding="utf-8")
    print_table(rows)
    print(f"\nwrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
