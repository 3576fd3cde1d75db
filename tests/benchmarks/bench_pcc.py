"""Benchmark: the PCC speed-profile solver (sequential convexification, cvxpy + Clarabel)
against IPOPT (via casadi) on the exact NLP of the same transcription.

Both solve ``eq:PCCoptimization`` transcribed as in :mod:`controllers.pcc_solver` (same
route, grid, trapezoidal dynamics and travel time, midpoint power limit); IPOPT sees the
true power constraint ``u_dr <= P/(m_eff sqrt(2 E_mid))`` and the original variables
``u_dr, u_br``. Both start from the same guess (:meth:`PCCProblem.initial_guess`). Timed
per run, in the same process, after one untimed warm-up run each:

* SCP: ``PCCProblem(...)`` (data + cvxpy compilation) and ``.solve(t_max)``;
* IPOPT: building the casadi NLP and ``nlpsol`` plus the solve (the route data arrays are
  prepared once outside the timing, which favours IPOPT slightly).

Run from the repository root (casadi is a bench-only dependency)::

    PYTHONPATH=. python tests/benchmarks/bench_pcc.py [--route track] [--runs 3] \
        [--out tests/benchmarks/results/pcc.json]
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


def problem_kwargs(route_name: str) -> tuple[object, dict]:
    """Route and PCCProblem keyword arguments from the preset of the same name."""
    cfg = load_config(preset_path(route_name))
    route = load_bundled_route(route_name)
    v_min = float(cfg.pcc.v_min)
    v_lo = max(float(route.v_min[0]), v_min)
    kw = dict(u_dr_max=cfg.pcc.u_dr_max, u_br_max=cfg.pcc.u_br_max, p_max=cfg.limits.max_power,
              v0=v_lo, vf=max(float(route.v_min[-1]), v_min), v_min=v_min)
    return route, {"vehicle": cfg.vehicle, **kw}


def run_scp(route, kw: dict, t_max: float) -> dict:
    t0 = time.perf_counter()
    prob = PCCProblem(route, kw["vehicle"], **{k: v for k, v in kw.items() if k != "vehicle"})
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


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--route", default="track", choices=("track", "highway"))
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--t-max-factor", type=float, default=1.05)
    ap.add_argument("--out", default=str(ROOT / "tests/benchmarks/results/pcc.json"))
    args = ap.parse_args(argv)
    if args.runs < 3:
        ap.error("--runs must be >= 3 (medians)")

    route, kw = problem_kwargs(args.route)
    data = PCCProblem(route, kw["vehicle"], **{k: v for k, v in kw.items() if k != "vehicle"})
    t_min = data.minimum_time_value()
    t_max = args.t_max_factor * t_min

    run_scp(route, kw, t_max)  # warm-up: imports, cvxpy/casadi first-call costs
    run_ipopt(data, t_max)
    scp, ipopt = [], []
    for _ in range(args.runs):  # interleaved so machine load hits both alike
        scp.append(run_scp(route, kw, t_max))
        ipopt.append(run_ipopt(data, t_max))

    e_scp, e_ip = scp[-1]["energy"], ipopt[-1]["energy"]
    rel = abs(e_scp - e_ip) / abs(e_ip)
    med = {name: {k: _median(runs, k) for k in ("build", "solve", "total")}
           for name, runs in (("scp", scp), ("ipopt", ipopt))}
    result = {
        "benchmark": "pcc",
        "route": args.route, "intervals": data.N, "t_max": t_max, "t_min": t_min,
        "t_max_factor": args.t_max_factor, "runs": args.runs,
        "scp": {"median": med["scp"], "energy": e_scp, "subproblems": scp[-1]["subproblems"],
                "history": scp[-1]["history"], "max_violation": scp[-1]["max_violation"],
                "runs": scp},
        "ipopt": {"median": med["ipopt"], "energy": e_ip, "status": ipopt[-1]["status"],
                  "iterations": ipopt[-1]["iterations"],
                  "max_violation": ipopt[-1]["max_violation"], "runs": ipopt},
        "relative_energy_difference": rel,
        "agree": rel <= REL_AGREEMENT,
        "speedup_total": med["ipopt"]["total"] / med["scp"]["total"],
        "speedup_solve": med["ipopt"]["solve"] / med["scp"]["solve"],
        "platform": {"python": platform.python_version(), "machine": platform.machine()},
    }
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=2) + "\n", encoding="utf-8")

    print(f"PCC benchmark: route {args.route}, {data.N} intervals, t_max = {t_max:.3f} s "
          f"({args.t_max_factor} x least time {t_min:.3f} s), median of {args.runs} runs")
    print(f"{'solver':<14}{'build [s]':>11}{'solve [s]':>11}{'total [s]':>11}"
          f"{'energy [J/kg]':>17}{'max viol':>11}")
    for name, label, runs in (("scp", "SCP/Clarabel", scp), ("ipopt", "IPOPT", ipopt)):
        m = med[name]
        print(f"{label:<14}{m['build']:>11.3f}{m['solve']:>11.3f}{m['total']:>11.3f}"
              f"{runs[-1]['energy']:>17.8f}{runs[-1]['max_violation']:>11.1e}")
    print(f"relative energy difference {rel:.2e} ({'agree' if rel <= REL_AGREEMENT else 'DISAGREE'}"
          f" to {REL_AGREEMENT:g}); SCP subproblems {scp[-1]['subproblems']}, IPOPT iterations "
          f"{ipopt[-1]['iterations']}; time ratio IPOPT/SCP: total "
          f"{result['speedup_total']:.2f}, solve {result['speedup_solve']:.2f}")
    print(f"wrote {out}")
    return 0 if result["agree"] else 1


if __name__ == "__main__":
    sys.exit(main())
