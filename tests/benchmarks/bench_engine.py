"""Engine benchmarks: certification wall time, falsifier kernel throughput, Z3 side by side.

Usage::

    PYTHONPATH=. python tests/benchmarks/bench_engine.py [--out tests/benchmarks/results/engine.json]

(a) ``verify.engine.certify`` wall time, median and worst of 3 runs (each from cold caches),
    on the presets ``track`` and ``highway``, every ``examples/*.toml``, the touching-zero
    controller with ``rho`` = braking, quadratic-braking, rss, and hard cases: narrow closing
    bounds (``closing_max = 0.5``) for each of those rho, and braking rho near its threshold
    (``tau = 1.45``: certified with little slack; ``tau = 1.0``: falsified). Targets (issue 14):
    none above 2 s, falsified answers under 0.2 s, the median over the set at or below Z3's;
(b) falsifier kernel throughput: states/s of ``verify.falsifier.margin_batched`` on 2e6
    random states (median of 5), against a naive per-state Python loop over the same float
    formulas (``margin_numpy`` called on one state at a time, 2e4 states, extrapolated);
    target >= 1e7 states/s;
(c) the same instances decided by the whole problem written directly in Z3
    (``verify.z3_check.decide_config_z3``, 30 s timeout, median and worst of 3 runs): both
    verdicts and times, and the ratio engine median / Z3 median;
(d) ``verify.checker.verify_certificate`` on each instance's certificate, median of 3 cold
    runs, against the same check with the reference primitives of ``verify.polynomial``
    (sympy ``Poly`` conversion, ``Fraction`` unit-box tensors and evaluation: the code before
    issue 14) and with the pure-Python exact backend (``CBFCERT_EXACT_BACKEND=python``), in the
    same run; target < 0.3 s per certificate of the presets;
(e) one summary row: medians and worst times over the set, engine and Z3;
(f) CLI start: ``cbfcert --help`` and ``cbfcert check-rho track`` as fresh processes
    (``python -m verify.cli``), median of 5, against ``python -c pass`` (the interpreter alone)
    and ``python -c "import sympy"`` in the same run; targets 0.3 s and "well under 1 s".

Writes ``{"name": "engine", "rows": [...], "notes": "..."}`` (the convention of
``tests/benchmarks/run.py``) and prints a table.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from verify.certificate import certificate_from_result  # noqa: E402
from verify.checker import verify_certificate  # noqa: E402
from verify.config import load_config, parse_config  # noqa: E402
from verify.engine import certify  # noqa: E402
from verify.polynomial import clear_caches, exact_backend, set_exact_backend  # noqa: E402
from verify.falsifier import margin_batched, margin_numpy  # noqa: E402

CERTIFY_TARGET_S = 2.0
FALSIFIED_TARGET_S = 0.2
VERIFY_TARGET_S = 0.3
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


#: hard cases: narrow closing bounds, braking rho near its threshold (tau = 1.45 certified with
#: little slack, tau = 1.0 falsified)
NARROW = _CONTROLLER.replace("closing_max = 2.0", "closing_max = 0.5")
HARD = {
    "narrow/braking": VARIANTS["touching_zero/braking"] + NARROW,
    "narrow/quadratic-braking": VARIANTS["touching_zero/quadratic-braking"] + NARROW,
    "narrow/rss": VARIANTS["touching_zero/rss"] + NARROW,
    "narrow/braking tau=1.45": VARIANTS["touching_zero/braking"].replace("tau = 2.25", "tau = 1.45") + NARROW,
    "narrow/braking tau=1.0": VARIANTS["touching_zero/braking"].replace("tau = 2.25", "tau = 1.0") + NARROW,
}


def instances():
    out = [
        ("track", load_config(ROOT / "controllers" / "presets" / "track.toml")),
        ("highway", load_config(ROOT / "controllers" / "presets" / "highway.toml")),
        ("touching_zero", load_config(ROOT / "examples" / "touching_zero.toml")),
    ]
    for f in sorted((ROOT / "examples").glob("*.toml")):
        if f.stem != "touching_zero":
            out.append((f"examples/{f.name}", load_config(f)))
    for name, rho in VARIANTS.items():
        out.append((name, parse_config(rho + _CONTROLLER, source=f"<bench {name}>")))
    for name, text in HARD.items():
        out.append((name, parse_config(text, source=f"<bench {name}>")))
    return out


def _cold() -> None:
    """Every timed run starts from cold caches (as one CLI call does)."""
    clear_caches()


def bench_certify(name, cfg, runs: int = 3) -> tuple[dict, object]:
    times, cpu, verdict, pieces, result = [], [], None, None, None
    for _ in range(runs):
        _cold()
        t0, c0 = time.perf_counter(), time.process_time()
        result = certify(cfg, time_budget=60)
        times.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
        verdict, pieces = result.verdict.value, len(result.piece_set.pieces)
    med, worst = statistics.median(times), max(times)
    target = FALSIFIED_TARGET_S if verdict == "falsified" else CERTIFY_TARGET_S
    return {"benchmark": "certify", "instance": name, "pieces": pieces, "engine_verdict": verdict,
            "engine_s": round(med, 3), "engine_worst_s": round(worst, 3),
            "engine_cpu_s": round(statistics.median(cpu), 3), "runs": runs,
            "target": f"< {target:g} s", "meets_target": worst < target}, result


def bench_certify_worst(name, cfg, runs: int = 3) -> dict:
    """The exhaustive counterexample search (``worst_counterexample=True``) on a falsified
    instance, in the same run: what the first-confirmed default saves."""
    times = []
    for _ in range(runs):
        _cold()
        t0 = time.perf_counter()
        result = certify(cfg, time_budget=60, worst_counterexample=True)
        times.append(time.perf_counter() - t0)
    return {"benchmark": "certify-worst", "instance": name, "engine_verdict": result.verdict.value,
            "engine_s": round(statistics.median(times), 3), "engine_worst_s": round(max(times), 3),
            "runs": runs, "target": None, "meets_target": None}


def bench_z3(name, cfg, row: dict, runs: int = 3) -> None:
    try:
        from verify.z3_check import decide_config_z3
    except ImportError:  # pragma: no cover
        row.update(z3_verdict="n/a", z3_s=None)
        return
    times, verdict = [], None
    for _ in range(runs):
        try:
            verdict, sec = decide_config_z3(cfg, timeout_s=30)
        except Exception as err:  # a baseline failure is recorded, not fatal
            verdict, sec = f"error: {type(err).__name__}", float("nan")
        times.append(sec)
    med = statistics.median(times)
    row["z3_verdict"] = verdict
    row["z3_s"] = round(med, 3)
    row["z3_worst_s"] = round(max(times), 3)
    row["ratio_engine_z3"] = round(row["engine_s"] / med, 1) if med and med == med else None
    row["agree"] = (verdict == row["engine_verdict"]) if verdict in ("certified", "falsified") and \
        row["engine_verdict"] in ("certified", "falsified") else None


@contextlib.contextmanager
def _reference_primitives():
    """The checker with the pre-issue-14 primitives (sympy ``Poly``, ``Fraction`` tensors and
    evaluation): the reference implementations kept in :mod:`verify.polynomial`."""
    import verify.pieces as pieces_mod
    import verify.polynomial as poly_mod
    import verify.recheck as recheck_mod

    saved = (pieces_mod.poly_from_sympy, pieces_mod.to_unit_box, recheck_mod.to_unit_box,
             poly_mod.nonneg_tester, poly_mod.poly_eval)

    def nonneg_reference(polys, n):
        return lambda pt: all(poly_mod.poly_eval_reference(g, pt) >= 0 for g in polys)

    pieces_mod.poly_from_sympy = poly_mod.poly_from_sympy_reference
    pieces_mod.to_unit_box = recheck_mod.to_unit_box = poly_mod.to_unit_box_reference
    poly_mod.nonneg_tester, poly_mod.poly_eval = nonneg_reference, poly_mod.poly_eval_reference
    try:
        yield
    finally:
        (pieces_mod.poly_from_sympy, pieces_mod.to_unit_box, recheck_mod.to_unit_box,
         poly_mod.nonneg_tester, poly_mod.poly_eval) = saved


def _median_cold(fn, runs: int, cpu: list | None = None):
    times, out = [], None
    for _ in range(runs):
        _cold()
        t0, c0 = time.perf_counter(), time.process_time()
        out = fn()
        times.append(time.perf_counter() - t0)
        if cpu is not None:
            cpu.append(time.process_time() - c0)
    return statistics.median(times), out


def bench_verify(name, result, runs: int = 3) -> dict:
    doc = json.loads(json.dumps(certificate_from_result(result)))
    cpu: list = []
    t_fast, rep = _median_cold(lambda: verify_certificate(doc), runs, cpu)
    before = exact_backend()
    set_exact_backend("python")
    try:
        t_pure, rep_pure = _median_cold(lambda: verify_certificate(doc), runs)
    finally:
        set_exact_backend(before)
    with _reference_primitives():
        t_ref, rep_ref = _median_cold(lambda: verify_certificate(doc), runs)
    if not (rep.ok and rep_pure.ok and rep_ref.ok) or not (rep.checks == rep_pure.checks == rep_ref.checks):
        raise AssertionError(f"{name}: the three checker paths disagree")
    preset = name in ("track", "highway", "touching_zero") or name.startswith("touching_zero/")
    return {"benchmark": "verify-certificate", "instance": name, "verdict": doc["verdict"],
            "checker_s": round(t_fast, 3), "checker_cpu_s": round(statistics.median(cpu), 3),
            "pure_python_s": round(t_pure, 3),
            "reference_s": round(t_ref, 3), "speedup_vs_reference": round(t_ref / t_fast, 1),
            "runs": runs, "target": f"< {VERIFY_TARGET_S:g} s" if preset else "",
            "meets_target": (t_fast < VERIFY_TARGET_S) if preset else None}


def _median_process_s(args: list[str], env: dict, runs: int) -> float:
    """Median wall time [s] of ``runs`` fresh ``python ARGS`` processes (start-up included)."""
    import subprocess

    times = []
    for _ in range(runs):
        t0 = time.perf_counter()
        subprocess.run([sys.executable, *args], cwd=ROOT, env=env, capture_output=True, check=False)
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def bench_cli(runs: int = 5) -> list[dict]:
    import os

    env = {**os.environ, "PYTHONPATH": str(ROOT)}

    def med(args):
        return _median_process_s(args, env, runs)

    bare = med(["-c", "pass"])
    sym = med(["-c", "import sympy"])
    out = []
    for label, args, target in (("cbfcert --help", ["-m", "verify.cli", "--help"], 0.3),
                                ("cbfcert check-rho track", ["-m", "verify.cli", "check-rho", "track"], 1.0)):
        t = med(args)
        out.append({"benchmark": "cli-start", "instance": label, "engine_s": round(t, 3),
                    "python_bare_s": round(bare, 3), "import_sympy_s": round(sym, 3),
                    "runs": runs, "target": f"< {target:g} s", "meets_target": t < target})
    out += bench_cli_wall(env)
    return out


def bench_cli_wall(env: dict, runs: int = 3) -> list[dict]:
    """User-visible wall time of whole commands (fresh processes, median of ``runs``): ``certify``
    with its report against ``certify --no-report``, and ``verify-certificate`` on the presets'
    certificates as one call with every file against one call per file (the baseline)."""
    import subprocess
    import tempfile

    def med(args):
        return _median_process_s(args, env, runs)

    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp)
        for name in ("touching_zero", "track"):
            with_report = med(["-m", "verify.cli", "certify", name, "--out", str(d / f"{name}-r"), "-q"])
            no_report = med(["-m", "verify.cli", "certify", name, "--out", str(d / f"{name}-n"), "-q",
                             "--no-report"])
            rows.append({"benchmark": "cli-wall", "instance": f"cbfcert certify {name} --no-report",
                         "engine_s": round(no_report, 3), "baseline_s": round(with_report, 3),
                         "baseline": "cbfcert certify (report.md and figures)",
                         "ratio": round(no_report / with_report, 2), "target": None, "meets_target": None})
        files = []
        for name in ("track", "highway", "touching_zero"):
            out = d / f"{name}-cert"
            subprocess.run([sys.executable, "-m", "verify.cli", "certify", name, "--out", str(out), "-q",
                            "--no-report"], cwd=ROOT, env=env, capture_output=True, check=False)
            files.append(str(out / "certificate.json"))
        many = med(["-m", "verify.cli", "verify-certificate", *files, "-q"])
        singles = sum(med(["-m", "verify.cli", "verify-certificate", f, "-q"]) for f in files)
        rows.append({"benchmark": "cli-wall", "instance": f"cbfcert verify-certificate ({len(files)} preset files)",
                     "engine_s": round(many, 3), "baseline_s": round(singles, 3),
                     "baseline": f"{len(files)} calls, one file each",
                     "per_certificate_s": round(many / len(files), 3),
                     "ratio": round(many / singles, 2), "target": None, "meets_target": None})
    return rows


def summary_row(rows: list[dict]) -> dict:
    cert = [r for r in rows if r["benchmark"] == "certify"]
    fals = [r["engine_worst_s"] for r in cert if r["engine_verdict"] == "falsified"]
    eng = statistics.median(r["engine_s"] for r in cert)
    z3 = [r["z3_s"] for r in cert if r.get("z3_s") is not None]
    z3_med = statistics.median(z3) if z3 else None
    return {"benchmark": "certify summary", "instance": f"{len(cert)} instances",
            "engine_s": round(eng, 3), "engine_worst_s": round(max(r["engine_worst_s"] for r in cert), 3),
            "z3_s": None if z3_med is None else round(z3_med, 3),
            "z3_worst_s": round(max(r.get("z3_worst_s") or 0 for r in cert), 3),
            "ratio_engine_z3": None if not z3_med else round(eng / z3_med, 1),
            "falsified_worst_s": round(max(fals), 3) if fals else None,
            "target": "median <= z3 median; none > 2 s; falsified < 0.2 s",
            "meets_target": (z3_med is not None and eng <= z3_med
                             and max(r["engine_worst_s"] for r in cert) <= CERTIFY_TARGET_S
                             and all(t < FALSIFIED_TARGET_S for t in fals))}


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
    rows, results = [], []
    insts = instances()
    for name, cfg in insts:
        row, result = bench_certify(name, cfg)
        bench_z3(name, cfg, row)
        rows.append(row)
        results.append((name, result))
        print(f"certify {name}: {row['engine_verdict']} {row['engine_s']} s; z3 {row['z3_verdict']} "
              f"{row['z3_s']} s", file=sys.stderr)
    for name, cfg in insts:
        if next(r for r in rows if r["instance"] == name)["engine_verdict"] == "falsified":
            rows.append(bench_certify_worst(name, cfg))
    rows.append(summary_row(rows))
    for name, result in results:
        row = bench_verify(name, result)
        rows.append(row)
        print(f"verify-certificate {name}: {row['checker_s']} s (reference {row['reference_s']} s)",
              file=sys.stderr)
    rows += bench_cli()
    for name, cfg in insts:
        if name in ("touching_zero", "track"):
            rows.append(bench_throughput(name, cfg))
    notes = ("certify: median and worst of 3 wall-clock runs of verify.engine.certify (time_budget 60 s), "
             "each from cold caches (verify.polynomial.clear_caches), in one process (imports not "
             "counted; see the cli-start rows for process start): the "
             "falsifier's coarse stage (a sub-grid of the dense grid and breakpoint states), then the "
             "Bernstein/SOS provers if it saw no negative margin, the dense grid, breakpoint, random and "
             "refinement stages only from the first piece not proven (certify-worst: the grid and "
             "breakpoint stage first, as before). "
             "z3: verify.z3_check.decide_config_z3, "
             "the whole CBF condition as one QF_NRA query written directly in Z3 (If-then-else law, "
             "sat as closed cases), 30 s timeout, median and worst of 3 runs; z3 'unsat' is a solver "
             "answer, not a re-checkable certificate; ratio_engine_z3 = engine median / z3 median. "
             "verify-certificate: median of 3 cold runs of verify.checker.verify_certificate on the "
             "instance's certificate; pure_python_s with CBFCERT_EXACT_BACKEND=python (no python-flint); "
             "reference_s with the reference primitives of verify.polynomial swapped in (sympy Poly "
             "conversion, Fraction unit-box tensors and evaluation; the other issue-14 changes, e.g. "
             "integer evaluation of rho, matmul axis products, the integer Bernstein leaf check and the "
             "pieces composed from coefficient maps (which call the conversion only once per rho branch "
             "and law piece), stay, so the ratio understates the "
             "gain over the pre-issue-14 code); all three give the same checks. *_cpu_s: the "
             "process CPU time of the same runs (all threads; the machine was shared with other "
             "jobs, so wall times include waiting for a core). falsifier-kernel: margin_batched on 2e6 uniform random "
             "(b, v, v1, a1), median of 5, versus margin_numpy called once per state in a Python loop "
             "on 2e4 states (extrapolated rate); both give the same margins. "
             "certify: a falsified verdict stops at the first exactly confirmed counterexample (the "
             "default; certify-worst rows: worst_counterexample=True, the exhaustive search of the "
             "previous round, same verdict). cli-wall: whole commands as fresh processes, median of 3: "
             "certify with its report (matplotlib figures) against certify --no-report, and one "
             "verify-certificate call on the presets' three certificates against three calls "
             "(per_certificate_s includes the process start).")
    doc = {"name": "engine", "rows": rows, "notes": notes}
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(doc, indent=2) + "\n", encoding="utf-8")
    print_table(rows)
    print(f"\nwrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
