"""Engine benchmarks: certification wall time, falsifier kernel throughput, Z3 side by side.

Usage::

    PYTHONPATH=. python tests/benchmarks/bench_engine.py [--out tests/benchmarks/results/engine.json]

(a) ``verify.engine.certify`` wall time, median and worst of 3 runs (each from cold caches),
    on the presets ``track`` and ``highway``, every ``examples/*.toml``, the touching-zero
    controller with ``rho`` = braking, quadratic-braking, rss, and hard cases: narrow closing
    bounds (``closing_max = 0.5``) for each of those rho, braking rho near its threshold
    (``tau = 1.45``: certified with little slack; ``tau = 1.0``: falsified), and seven cases
    where Z3 needs seconds (``ADDED_FOR_Z3``: a degree-3 rho and the IDM gap, near-threshold
    gains, a power-limited heavy truck, a narrow closing bound; see ``HARD``). Targets (issue 14):
    none above 2 s, falsified answers under 0.2 s, the median over the set at or below Z3's;
(b) falsifier kernel throughput: states/s of ``verify.falsifier.margin_batched`` on 2e6
    random states (median of 5), against a naive per-state Python loop over the same float
    formulas (``margin_numpy`` called on one state at a time, 2e4 states, extrapolated);
    target >= 1e7 states/s;
(c) the same instances decided by the whole problem written directly in Z3
    (``verify.z3_check.decide_config_z3``, 30 s timeout, median and worst of 3 runs, one run
    only where a run takes over 5 s; a timeout is ``unknown`` at the timeout's time): both
    verdicts and times, and the ratio engine median / Z3 median;
(d) ``verify.checker.verify_certificate`` on each instance's certificate, median of 3 cold
    runs, against the same check with the reference primitives of ``verify.polynomial``
    (sympy ``Poly`` conversion, ``Fraction`` unit-box tensors and evaluation: the code before
    issue 14) and with the pure-Python exact backend (``CBFCERT_EXACT_BACKEND=python``), in the
    same run; target < 0.3 s per certificate of the presets;
(e) summary rows: medians and worst times, engine and Z3, over the whole set, over the
    earlier rounds' 16 instances alone (the set without ``ADDED_FOR_Z3``) and over the added
    ones alone;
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


def _expression(name: str, formula: str, **params: str) -> str:
    """A ``[rho]`` table of the ``expression`` model (docs/rho-models.md#user-formulas)."""
    return (f'name = "{name}"\n[rho]\nmodel = "expression"\nformula = "{formula}"\n[rho.params]\n'
            + "".join(f"{k} = {v}\n" for k, v in params.items()))


#: the touching-zero controller as a loaded heavy truck: m = 40 t, u_up = 0.5 m/s^2 and
#: P = 300 kW, so the power limit P/(m_eff v) binds above v = 14.7 m/s (half the speed range)
_HEAVY = _CONTROLLER.replace("[limits]", "[vehicle]\nmass = 40000.0\neffective_mass = 40700.0\n\n[limits]") \
    .replace("max_accel = 2.0", "max_accel = 0.5").replace("max_power = 93000.0", "max_power = 300000.0")
NARROW = _CONTROLLER.replace("closing_max = 2.0", "closing_max = 0.5")

#: rho = d0 + T v + v^3/k: a user formula of degree 3, e.g. a polynomial fit of a measured
#: stopping-distance curve with brake fade (the deceleration a truck achieves falls at high
#: speed, so the distance grows faster than v^2). k = 12775/4 m/s is 6.5 % above the least
#: certified k (about 2998: k = 2990 is falsified), so the margin is small at high speed where
#: rho_v = T + 3 v^2/k, the power limit and the cruise law all act.
_CUBIC = _expression("cubic", "d0 + T*v + v**3/k", d0="2.0", T="2.25", k='"12775/4"')
#: the Intelligent Driver Model's desired gap (Treiber, Hennecke & Helbing 2000),
#: s0 + T v + v (v - v1)/(2 c) with c = sqrt(a b): the cross term v (v - v1) makes rho_v1 = -v/(2c)
#: depend on v and rho_v = T + (2 v - v1)/(2 c). c = 215/8 m/s^2 is a weak dynamic term (with the
#: IDM's usual c ~ 1-2 m/s^2 this controller is falsified: rho_v reaches ~17 s at 32 m/s;
#: c >= ~12 is certified at T = 2.25 s).
_IDM = _expression("idm", "s0 + T*v + v*(v - v1)/(2*c)", s0="2.0", T="2.25", c='"215/8"')

#: hard cases. The first five (in the set since round 3): narrow closing bounds, braking rho near
#: its threshold (tau = 1.45 certified with little slack, tau = 1.0 falsified); Z3 decides them
#: in 10-50 ms. The rest (ADDED_FOR_Z3, issue 14: "cases where Z3 needs seconds"): found by
#: bisecting a parameter of the touching-zero controller with rho models whose margin is
#: smallest at high speed (where rho's degree, the power limit and the cruise law meet) and
#: timing decide_config_z3 at each step; Z3's time there is erratic (neighbouring values take
#: 0.05 s or 15 s), these are values where it needs seconds in a fresh process. Near-threshold
#: values are what a region search (cbfcert region) asks the engine about.
HARD = {
    "narrow/braking": VARIANTS["touching_zero/braking"] + NARROW,
    "narrow/quadratic-braking": VARIANTS["touching_zero/quadratic-braking"] + NARROW,
    "narrow/rss": VARIANTS["touching_zero/rss"] + NARROW,
    "narrow/braking tau=1.45": VARIANTS["touching_zero/braking"].replace("tau = 2.25", "tau = 1.45") + NARROW,
    "narrow/braking tau=1.0": VARIANTS["touching_zero/braking"].replace("tau = 2.25", "tau = 1.0") + NARROW,
    # degree-3 rho (above): Z3 25-30 s (its nonlinear arithmetic grows with the degree)
    "cubic": _CUBIC + _CONTROLLER,
    # the same with gamma = 3/8, 0.03 % above its least certified value (about 0.37488:
    # 7677/20480 is falsified): a near-threshold class-K gain; Z3 about 1 s (the least hard of
    # the added ones), the engine's slowest here (its provers ~0.3-0.5 s)
    "cubic gamma=3/8": _CUBIC + _CONTROLLER.replace("gamma = 0.5", 'gamma = "3/8"'),
    # power-limited heavy truck (_HEAVY): the sat case s = P/(m_eff v) (Z3: s v = P/m_eff)
    # meets the degree-3 rho over half the speed range; Z3 25-30 s
    "cubic heavy-truck": _CUBIC + _HEAVY,
    # narrow closing bound |v - v1| <= 0.5 m/s (a platoon at steady speed): Z3 about 5 s
    "cubic narrow": _CUBIC + NARROW,
    # IDM desired gap (above): a bilinear v v1 term in rho; Z3 about 10 s
    "idm": _IDM + _CONTROLLER,
    # IDM with T = 3093/2048 s, 0.13 % above the least certified T (about 1.5083 s at this c:
    # 49423/32768 is falsified): a near-threshold headway; Z3 about 10 s (so were the other
    # certified values within 0.2 % of the threshold; the falsified ones took 0.03 s)
    "idm T=3093/2048": _IDM.replace("T = 2.25", 'T = "3093/2048"') + _CONTROLLER,
    # IDM with T = 21/16 s, 13 % below that threshold: falsified, and Z3 still needs about 10 s
    # to find its model (a hard sat answer, not only hard unsat ones)
    "idm T=21/16": _IDM.replace("T = 2.25", 'T = "21/16"') + _CONTROLLER,
}
#: the instances added for issue 14's "cases where Z3 needs seconds"; the summary also reports
#: the set without them (the 16 instances of the earlier rounds), so the target is not moved
ADDED_FOR_Z3 = frozenset(("cubic", "cubic gamma=3/8", "cubic heavy-truck", "cubic narrow", "idm",
                          "idm T=3093/2048", "idm T=21/16"))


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


#: Z3's time limit [s] per query; a timeout is the verdict "unknown" with this time
Z3_TIMEOUT_S = 30
#: an instance on which one Z3 run takes longer [s] is not run again (keeps the bench short)
Z3_ONCE_ABOVE_S = 5.0


def bench_z3(name, cfg, row: dict, runs: int = 3) -> None:
    try:
        from verify.z3_check import decide_config_z3
    except ImportError:  # pragma: no cover
        row.update(z3_verdict="n/a", z3_s=None)
        return
    times, verdict = [], None
    for _ in range(runs):
        try:
            verdict, sec = decide_config_z3(cfg, timeout_s=Z3_TIMEOUT_S)
        except Exception as err:  # a baseline failure is recorded, not fatal
            verdict, sec = f"error: {type(err).__name__}", float("nan")
        times.append(sec)
        if sec > Z3_ONCE_ABOVE_S:
            break
    med = statistics.median(times)
    row["z3_verdict"] = verdict
    row["z3_s"] = round(med, 3)
    row["z3_worst_s"] = round(max(times), 3)
    row["z3_runs"] = len(times)
    row["ratio_engine_z3"] = round(row["engine_s"] / med, 2) if med and med == med else None
    row["agree"] = (verdict == row["engine_verdict"]) if verdict in ("certified", "falsified") and \
        row["engine_verdict"] in ("certified", "falsified") else None
    if row["agree"] is False:  # a soundness alarm: say it loudly, the row keeps the verdicts
        print(f"DISAGREEMENT on {name}: engine {row['engine_verdict']}, z3 {verdict}", file=sys.stderr)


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


def summary_row(rows: list[dict], label: str | None = None, keep=lambda name: True) -> dict:
    """Medians and worst times over the certify rows whose instance ``keep`` accepts."""
    cert = [r for r in rows if r["benchmark"] == "certify" and keep(r["instance"])]
    fals = [r["engine_worst_s"] for r in cert if r["engine_verdict"] == "falsified"]
    eng = statistics.median(r["engine_s"] for r in cert)
    z3 = [r["z3_s"] for r in cert if r.get("z3_s") is not None]
    z3_med = statistics.median(z3) if z3 else None
    return {"benchmark": "certify summary", "instance": label or f"{len(cert)} instances",
            "engine_s": round(eng, 3), "engine_worst_s": round(max(r["engine_worst_s"] for r in cert), 3),
            "z3_s": None if z3_med is None else round(z3_med, 3),
            "z3_worst_s": round(max(r.get("z3_worst_s") or 0 for r in cert), 3),
            "ratio_engine_z3": None if not z3_med else round(eng / z3_med, 2),
            "falsified_worst_s": round(max(fals), 3) if fals else None,
            "target": "median <= z3 median; none > 2 s; falsified < 0.2 s",
            "meets_target": (z3_med is not None and eng <= z3_med
                             and max(r["engine_worst_s"] for r in cert) <= CERTIFY_TARGET_S
                             and all(t < FALSIFIED_TARGET_S for t in fals))}


def summary_rows(rows: list[dict]) -> list[dict]:
    """The whole set; the earlier rounds' instances alone (the set without ADDED_FOR_Z3, so the
    target is judged on the same instances as before); and the added ones alone."""
    n_all = sum(r["benchmark"] == "certify" for r in rows)
    n_old = sum(r["benchmark"] == "certify" and r["instance"] not in ADDED_FOR_Z3 for r in rows)
    return [summary_row(rows, f"{n_all} instances (all)"),
            summary_row(rows, f"{n_old} instances (earlier rounds' set)", lambda n: n not in ADDED_FOR_Z3),
            summary_row(rows, f"{n_all - n_old} instances (added: Z3 needs seconds)",
                        lambda n: n in ADDED_FOR_Z3)]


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
    rows += summary_rows(rows)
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
             "sat as closed cases; a fresh Z3 context per query, so a query's time does not depend on the "
             "queries before it), 30 s timeout, median and worst of 3 runs (z3_runs: 1 where a run "
             "took over 5 s; a timeout would be z3 'unknown' at the timeout's time, neither a win nor a "
             "loss); decide_config_z3 encodes only the ideal loop, so a config with a non-ideal "
             "[implementation] (the robust condition R) is z3 'unknown' (none in this set: "
             "touching_zero_truck runs without its --dt-c/--lag flags); z3 'unsat' is a solver "
             "answer, not a re-checkable certificate; ratio_engine_z3 = engine median / z3 median. "
             "Instances: the presets, examples/*.toml, the touching-zero controller with other rho and "
             "the hard cases of bench_engine.HARD; seven of them (ADDED_FOR_Z3) are where Z3 needs "
             "seconds, found by bisecting one parameter and timing Z3 at each step (Z3's time is "
             "erratic near a threshold): 'cubic' rho = d0 + T v + v^3/k (a degree-3 user formula, e.g. "
             "a fitted stopping-distance curve with brake fade; k = 12775/4 m/s, 6.5 % above the least "
             "certified k ~ 2998); 'cubic gamma=3/8' the same with gamma 0.03 % above its threshold "
             "(~0.37488; Z3 about 1 s); 'cubic heavy-truck' the same on a 40 t truck with u_up = 0.5 m/s^2 and P = 300 "
             "kW (the power limit binds above 14.7 m/s); 'cubic narrow' the same with |v - v1| <= 0.5 "
             "m/s; 'idm' the IDM desired gap s0 + T v + v (v - v1)/(2 c) (a bilinear v v1 term; c = "
             "215/8 m/s^2, a weak dynamic term: the IDM's usual c ~ 1-2 falsifies this controller); "
             "'idm T=3093/2048' T 0.13 % above its threshold (~1.5083 s); 'idm T=21/16' 13 % below it "
             "(falsified: a hard sat answer). The summary rows give the whole set, the earlier rounds' "
             "16 instances alone (the target as set before the added ones) and the added seven alone. "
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
