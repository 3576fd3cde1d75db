"""Benchmark: the PCC speed-profile solver (sequential convexification, cvxpy + Clarabel)
against IPOPT (via casadi) on the exact NLP of the same transcription.

Both solve ``eq:PCCoptimization`` transcribed as in :mod:`controllers.pcc_solver` (same
route, grid, trapezoidal dynamics and travel time, midpoint power limit); IPOPT sees the
true power constraint ``u_dr <= P/(m_eff sqrt(2 E_mid))`` and the original variables
``u_dr, u_br``. Both start from the same guess (:meth:`PCCProblem.initial_guess`). Timed
per run, in the same process, after one untimed warm-up run each:

* SCP: ``PCCProblem(...)`` (data + conic program: direct assembly, or cvxpy
  compilation with ``backend="cvxpy"``) and ``.solve(t_max)``;
* IPOPT: building the casadi NLP and ``nlpsol`` plus the solve (the route data arrays are
  prepared once outside the timing, which favours IPOPT slightly).

Run from the repository root (casadi is a bench-only dependency)::

    PYTHONPATH=. python tests/benchmarks/bench_pcc.py [--route all|track|highway] [--runs 5] \
        [--out tests/benchmarks/results/pcc.json]   (--route all: track and highway)
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from controllers.pcc_solver import PCCProblem  # noqa: E402
from controllers.presets import preset_path  # noqa: E402
from controllers.routes import load_bundled_route  # noqa: E402
from verify.config import load_config  # noqa: E402

REL_AGREEMENT = 1e-5
BACKENDS = ("clarabel", "cvxpy")
LABELS = {"clarabel": "SCP direct Clarabel", "cvxpy": "SCP cvxpy DPP", "ipopt": "IPOPT (casadi)"}


def problem_kwargs(route_name: str) -> tuple[object, dict]:
    """Route and PCCProblem keyword arguments from the preset of the same name."""
    cfg = load_config(preset_path(route_name))
    route = load_bundled_route(route_name)
    v_min = float(cfg.pcc.v_min)
    v_lo = max(float(route.v_min[0]), v_min)
    kw = dict(u_dr_max=cfg.pcc.u_dr_max, u_br_max=cfg.pcc.u_br_max, p_max=cfg.limits.max_power,
              v0=v_lo, vf=max(float(route.v_min[-1]), v_min), v_min=v_min)
    return route, {"vehicle": cfg.vehicle, **kw}


def run_scp(route, kw: dict, t_max: float, backend: str) -> dict:
    t0 = time.perf_counter()
    prob = PCCProblem(route, kw["vehicle"], backend=backend,
                      **{k: v for k, v in kw.items() if k != "vehicle"})
    t1 = time.perf_counter()
    sol = prob.solve(t_max)
    t2 = time.perf_counter()
    viol = prob.violations(sol.v ** 2 / 2, sol.u_dr, sol.u_br, t_max)
    return {"build": t1 - t0, "solve": t2 - t1, "total": t2 - t0, "energy": sol.energy,
            "feasible": sol.feasible, "subproblems": sol.iterations,
            "max_violation": max(viol.values()), "history": list(sol.history)}


def run_ipopt(data: PCCProblem, t_max: float) -> dict:
    import casadi as ca

    P = data
    N = P.N
    t0 = time.perf_counter()
    E = ca.SX.sym("E", N + 1)
    u_dr = ca.SX.sym("u_dr", N)
    u_br = ca.SX.sym("u_br", N)
    E_mid = 0.5 * (E[:-1] + E[1:])
    dyn = (E[1:] - E[:-1]) / ca.DM(P.ds) - (u_dr + u_br - ca.DM(P.f1_mid) - P.c * E_mid)
    power = u_dr - P.p / ca.sqrt(2 * E_mid)
    T = ca.dot(ca.DM(P.w), 1 / ca.sqrt(2 * E))
    g = ca.vertcat(dyn, power, T)
    lbg = np.r_[np.zeros(N), -np.inf * np.ones(N), -np.inf]
    ubg = np.r_[np.zeros(N), np.zeros(N), t_max]
    lbE, ubE = P.E_lo.copy(), P.E_hi.copy()
    lbE[0] = ubE[0] = P.E0
    lbE[-1] = ubE[-1] = P.EN
    lbx = np.r_[lbE, np.zeros(N), -P.u_br_max * np.ones(N)]
    ubx = np.r_[ubE, P.u_dr_max * np.ones(N), np.zeros(N)]
    nlp = {"x": ca.vertcat(E, u_dr, u_br), "f": ca.dot(ca.DM(P.ds), u_dr), "g": g}
    solver = ca.nlpsol("pcc", "ipopt", nlp, {"ipopt.print_level": 0, "print_time": 0,
                                             "ipopt.sb": "yes", "ipopt.tol": 1e-9})
    E0 = P.initial_guess(t_max)
    net = P.net_input(E0)
    x0 = np.r_[E0, np.clip(net, 0, P.u_dr_max), np.clip(net, -P.u_br_max, 0)]
    t1 = time.perf_counter()
    res = solver(x0=x0, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
    t2 = time.perf_counter()
    x = np.array(res["x"]).ravel()
    E_s, ud, ub = x[:N + 1], x[N + 1:2 * N + 1], x[2 * N + 1:]
    viol = P.violations(E_s, ud, ub, t_max)
    stats = solver.stats()
    return {"build": t1 - t0, "solve": t2 - t1, "total": t2 - t0, "energy": float(res["f"]),
            "status": stats["return_status"], "iterations": int(stats["iter_count"]),
            "max_violation": max(v for k, v in viol.items() if k != "overlap"),
            "overlap_max": viol["overlap"]}


def _median(runs: list[dict], key: str) -> float:
    return statistics.median(r[key] for r in runs)


def bench_route(route_name: str, runs_n: int, factor: float) -> dict:
    route, kw = problem_kwargs(route_name)
    data = PCCProblem(route, kw["vehicle"], **{k: v for k, v in kw.items() if k != "vehicle"})
    t_min = data.minimum_time_value()
    t_max = factor * t_min

    for backend in BACKENDS:  # warm-up: imports, cvxpy/casadi first-call costs
        run_scp(route, kw, t_max, backend)
    run_ipopt(data, t_max)
    runs: dict[str, list[dict]] = {name: [] for name in (*BACKENDS, "ipopt")}
    for _ in range(runs_n):  # interleaved so machine load hits all alike
        for backend in BACKENDS:
            runs[backend].append(run_scp(route, kw, t_max, backend))
        runs["ipopt"].append(run_ipopt(data, t_max))
    e_ip = runs["ipopt"][-1]["energy"]
    rel = {b: abs(runs[b][-1]["energy"] - e_ip) / abs(e_ip) for b in BACKENDS}
    med = {name: {k: _median(rs, k) for k in ("build", "solve", "total")}
           for name, rs in runs.items()}
    return {"route": route_name, "intervals": data.N, "t_max": t_max, "t_min": t_min,
            "runs": runs, "median": med, "rel": rel}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--route", default="all", choices=("all", "track", "highway"))
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--t-max-factor", type=float, default=1.05)
    ap.add_argument("--out", default=str(ROOT / "tests/benchmarks/results/pcc.json"))
    args = ap.parse_args(argv)
    if args.runs < 3:
        ap.error("--runs must be >= 3 (medians)")
    names = ("track", "highway") if args.route == "all" else (args.route,)
    results = [bench_route(n, args.runs, args.t_max_factor) for n in names]

    rows = []
    for r in results:
        m = r["median"]
        for name in (*BACKENDS, "ipopt"):
            last = r["runs"][name][-1]
            scp = name != "ipopt"
            rows.append({
                "route": r["route"], "intervals": r["intervals"], "solver": LABELS[name],
                "build_s": round(m[name]["build"], 4), "solve_s": round(m[name]["solve"], 4),
                "total_s": round(m[name]["total"], 4),
                "energy_J_per_kg": round(last["energy"], 6),
                "max_violation": float(f"{last['max_violation']:.2e}"),
                "steps": last["subproblems"] if scp else last["iterations"],
                "ipopt_over_this_total": round(m["ipopt"]["total"] / m[name]["total"], 3),
                "ipopt_over_this_solve": round(m["ipopt"]["solve"] / m[name]["solve"], 3),
                "rel_energy_diff_vs_ipopt": float(f"{r['rel'][name]:.2e}") if scp else 0.0,
                "agree_1e-5": (r["rel"][name] <= REL_AGREEMENT) if scp else True,
            })
    notes = (
        f"eq:PCCoptimization on the bundled routes, t_max = {args.t_max_factor} x least travel "
        "time, same transcription for both solvers (IPOPT: exact NLP with the true power "
        "constraint; SCP: tangent convexification, conic subproblems). Medians of "
        f"{args.runs} interleaved runs after one warm-up each, same process. build = data + "
        "cvxpy compilation (SCP) / casadi graph + nlpsol (IPOPT); steps = conic subproblems "
        "(SCP) / IPOPT iterations. ratios > 1: this solver faster than IPOPT. SCP backends: "
        "'direct Clarabel' assembles the conic program with scipy.sparse (default), 'cvxpy "
        "DPP' models it in cvxpy with parameters; both re-solve via Clarabel's data update.")
    doc = {"name": "pcc", "rows": rows, "notes": notes,
           "details": results,
           "platform": {"python": platform.python_version(), "machine": platform.machine()}}
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(doc, indent=2) + "\n", encoding="utf-8")

    cols = ("route", "solver", "build_s", "solve_s", "total_s", "energy_J_per_kg", "max_violation",
            "steps")
    print(f"PCC benchmark, median of {args.runs} runs (t_max = {args.t_max_factor} x least time)")
    print("  ".join(f"{c:>16}" if i > 1 else f"{c:<20}" for i, c in enumerate(cols)))
    for row in rows:
        print("  ".join(f"{row[c]!s:>16}" if i > 1 else f"{row[c]!s:<20}"
                        for i, c in enumerate(cols)))
    for r in results:
        m = r["median"]
        for b in BACKENDS:
            print(f"{r['route']} ({r['intervals']} intervals), {LABELS[b]}: relative energy "
                  f"difference to IPOPT {r['rel'][b]:.2e} "
                  f"({'agree' if r['rel'][b] <= REL_AGREEMENT else 'DISAGREE'} to "
                  f"{REL_AGREEMENT:g}); time IPOPT/SCP: total "
                  f"{m['ipopt']['total'] / m[b]['total']:.2f}, solve "
                  f"{m['ipopt']['solve'] / m[b]['solve']:.2f}")
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
