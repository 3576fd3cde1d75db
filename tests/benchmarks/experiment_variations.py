"""What drives the on-track energy saving? The track experiment with one thing changed at a time.

The paper reports PCC 23 +- 4 % and the safety filter 18 +- 3 % saving against CCC on the
test track (``tab:NPG_results``, "Recorded"); ``cbfcert experiment track`` measures about
twice that. This script re-runs the experiment (``verify.experiments.run_experiment``)
with variations of the three things that set the saving -- the lead (CV) profile, the
road grade and the PCC's travel-time budget -- and prints one Markdown table row per
variation (docs/experiments.md quotes the table)::

    python tests/benchmarks/experiment_variations.py [--runs 4] [--dt 0.1] [--experiment highway]

Each row: energies of the three runs (mean over the noisy repetitions, J/kg), the savings
(mean +- std over the repetitions, %), the finish times (s) and the PCC budget t_max (s).
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from controllers.route import Route  # noqa: E402
from controllers.routes import load_bundled_route  # noqa: E402
from verify.experiments import SpeedEvent, get_experiment, run_experiment  # noqa: E402


def _flat(route: Route) -> Route:
    return Route(name=f"{route.name}-flat", s=route.s,
                 elevation=np.full(route.s.size, route.elevation[0]), v_max=route.v_max,
                 v_min=route.v_min)


def highway_variations() -> list[tuple[str, object]]:
    base = get_experiment("highway")
    return [("as bundled", base),
            ("grade: flat highway (E = const)", replace(base, route=_flat(load_bundled_route("highway")))),
            ("no nCV cut-ins", replace(base, cut_ins=()))]


def variations() -> list[tuple[str, object]]:
    base = get_experiment("track")
    cv = base.cv
    track = load_bundled_route("track")
    flat = _flat(track)
    no_stops = tuple(e for e in cv.events if e.v > 0)
    slow_stops = tuple(SpeedEvent(s=e.s, v=4.0, label="slowdown") if e.v == 0 else e
                       for e in cv.events)
    out: list[tuple[str, object]] = [("as bundled (2 stops, 2 slowdowns)", base)]
    out.append(("lead: stops replaced by slowdowns to 4 m/s", replace(base, cv=replace(cv, events=slow_stops))))
    out.append(("lead: no stops (2 slowdowns)", replace(base, cv=replace(cv, events=no_stops))))
    out.append(("lead: no events (cruise only)", replace(base, cv=replace(cv, events=()))))
    out.append(("lead: gentler CV (a_acc 0.3, a_dec 0.5 m/s²)",
                replace(base, cv=replace(cv, a_acc=0.3, a_dec=0.5))))
    out.append(("grade: flat track (E = const)", replace(base, route=flat)))
    return out


def budgets(t_least: float) -> list[tuple[str, float]]:
    return [(f"budget: t_max = {f:g} x least time", f * t_least)
            for f in (1.05, 1.08, 1.1, 1.12, 1.15, 1.2, 1.3)]


def row(label: str, spec, runs: int, dt: float) -> str:
    t0 = time.perf_counter()
    r = run_experiment(spec, runs=runs, dt=dt)
    rows = {x["controller"]: x for x in r.rows}

    def pm(stat) -> str:
        return "-" if stat is None else f"{stat['mean']:.1f} ± {stat['std'] or 0:.1f}"

    e = " / ".join(f"{rows[c]['energy']['mean']:.0f}" for c in ("PCC", "CCC", "filter"))
    t = " / ".join(f"{rows[c]['finish_time']['mean']:.0f}" for c in ("PCC", "CCC", "filter"))
    return (f"| {label} | {e} | {pm(rows['PCC']['saving'])} | {pm(rows['filter']['saving'])} | "
            f"{t} | {r.t_max:.0f} | {time.perf_counter() - t0:.0f} s |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=4)
    ap.add_argument("--dt", type=float, default=0.1)
    ap.add_argument("--experiment", choices=("track", "highway"), default="track")
    a = ap.parse_args()
    if a.experiment == "highway":
        print(f"highway experiment, {a.runs} noisy repetitions, dt = {a.dt} s")
        print("| variation | energy PCC / ACC/CCC / filter [J/kg] | PCC saving [%] | filter saving [%] "
              "| finish PCC / ACC/CCC / filter [s] | t_max [s] | time |")
        print("|---|---|---|---|---|---|---|")
        for label, spec in highway_variations():
            print(row(label, spec, a.runs, a.dt), flush=True)
        return
    print(f"track experiment, {a.runs} noisy repetitions, dt = {a.dt} s")
    print("| variation | energy PCC / CCC / filter [J/kg] | PCC saving [%] | filter saving [%] "
          "| finish PCC / CCC / filter [s] | t_max [s] | time |")
    print("|---|---|---|---|---|---|---|")
    base = get_experiment("track")
    for label, spec in variations():
        print(row(label, spec, a.runs, a.dt), flush=True)
    from controllers.pcc_solver import PCCProblem
    from verify.config import load_config
    from controllers.presets import preset_path

    cfg = load_config(str(preset_path("track")))
    track = load_bundled_route("track")
    pcc = cfg.pcc
    prob = PCCProblem(track, cfg.vehicle, u_dr_max=pcc.u_dr_max, u_br_max=pcc.u_br_max,
                      p_max=float(cfg.limits.max_power), v0=base.v0, vf=base.vf,
                      v_min=float(pcc.v_min) if pcc.v_min > 0 else None)
    t_least = prob.minimum_time_value()
    for label, t_max in budgets(t_least):
        print(row(label, replace(base, t_max=t_max), a.runs, a.dt), flush=True)
    no_stops = replace(base, cv=replace(base.cv, events=tuple(e for e in base.cv.events if e.v > 0)))
    for f in (1.15, 1.2, 1.25):
        print(row(f"no stops and t_max = {f:g} x least time", replace(no_stops, t_max=f * t_least),
                  a.runs, a.dt), flush=True)


if __name__ == "__main__":
    main()
