"""``cbfcert pcc``: the optimal-in-energy speed profile ``v_PCC`` of ``eq:PCCoptimization``.

Solves the spatial-domain optimal control problem on a route (CSV or a bundled route name)
with the truck, limits and ``[pcc]`` settings of a parameter file, by sequential
convexification (:mod:`controllers.pcc_solver`). Writes ``profile.csv`` (``s, v, u_dr,
u_br``), ``pcc.json`` (the full result) and ``pcc.png`` (elevation, speed profile with
limits, ``u_dr``/``u_br``) to ``--out``.

Exit codes: 0 a profile was found; 1 proven infeasible (no profile meets the budget; the
proof and the least feasible ``t_max`` go to stderr); 2 bad input; 3 no profile found
but infeasibility not proven.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import click

from ._options import (
    Real, complete_config, complete_route, default_out, headline, output_options, progress,
)

__all__ = ["command", "DEFAULT_T_MAX_FACTOR"]

#: Default budget: this factor times the least travel time found on the route.
DEFAULT_T_MAX_FACTOR = 1.05


def _resolve_route(route: str):
    from controllers.route import load_route
    from controllers.routes import ROUTE_NAMES, load_bundled_route

    if not Path(route).exists() and route in ROUTE_NAMES:
        return load_bundled_route(route), f"bundled:{route}"
    return load_route(route), str(route)


def _num(x: float | None) -> float | None:
    return None if x is None or not math.isfinite(x) else float(x)


class _ticker:
    """While the solver runs, show its count of convex subproblems (``problem.subproblems``)
    in the progress display every 0.2 s (a thread: the solver has no callback)."""

    def __init__(self, problem, bar) -> None:
        import threading

        self.problem, self.bar = problem, bar
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True)

    def _run(self) -> None:
        while not self.stop.wait(0.2):
            self.bar.update(self.problem.subproblems)

    def __enter__(self):
        if self.bar.enabled:
            self.thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self.stop.set()
        if self.thread.is_alive():
            self.thread.join()


def _plot(route, solution, v_min: float | None, path: Path) -> None:
    """``DIR/pcc.png`` (+ ``.svg``): the report's figure (:func:`reports.draw_pcc`, print
    size, legends beside the axes, ``u_PCC = u_dr + u_br`` at its real values)."""
    import numpy as np

    from reports import draw_pcc

    prof = {"s": [float(x) for x in solution.s], "v": [float(x) for x in solution.v],
            "u_dr": [float(x) for x in np.append(solution.u_dr, solution.u_dr[-1])],
            "u_br": [float(x) for x in np.append(solution.u_br, solution.u_br[-1])]}
    draw_pcc(prof, route, v_min, path.with_suffix(""))


@click.command("pcc")
@click.argument("route", metavar="ROUTE", shell_complete=complete_route)
@click.option("--config", "config", shell_complete=complete_config, required=True, metavar="CONFIG",
              help="Parameter file (TOML; a preset name such as 'track' works too): the "
                   "truck, [limits] max_power, and [pcc] v_min, u_dr_max, u_br_max "
                   "(without [pcc]: u_dr_max = max_accel, u_br_max = max_decel).")
@click.option("--t-max", "t_max", type=Real(0, 10**7, lo_open=True, unit="s"), default=None,
              help="Travel-time budget t_max [s]. Default: --t-max-factor x the least travel time found.")
@click.option("--t-max-factor", "t_max_factor", type=Real(0, 100, lo_open=True), default=None,
              help=f"Budget as a factor of the least travel time found. Default: {DEFAULT_T_MAX_FACTOR}.")
@click.option("--v0", type=Real(0, 100, unit="m/s"), default=None,
              help="Speed at the start [m/s]. Default: the lowest permitted speed there.")
@click.option("--vf", type=Real(0, 100, unit="m/s"), default=None,
              help="Speed at the end [m/s]. Default: the lowest permitted speed there.")
@click.option("--out", "out_dir", default=None, metavar="DIR",
              help="Write DIR/profile.csv, DIR/pcc.json and DIR/pcc.png. Default: out/<name>/pcc.")
@click.option("--pdf", is_flag=True, help="Also write report.md and report.pdf of DIR/pcc.json.")
@output_options('Print {"feasible", "energy", "travel_time", "t_max", "iterations", "profile", '
                '"files"} (energy and travel_time null when infeasible).')
def command(route: str, config: str, t_max: float | None, t_max_factor: float | None,
            v0: float | None, vf: float | None, out_dir: str | None, pdf: bool = False,
            as_json: bool = False) -> int:
    """Optimal-in-energy speed profile v_PCC on ROUTE (a CSV s,elevation,v_max[,v_min] or
    a bundled route: track, highway), eq:PCCoptimization."""
    from controllers.errors import ConfigError
    from controllers.pcc_solver import PCCProblem, PCCStatus, write_profile_csv

    if t_max is not None and t_max_factor is not None:
        raise click.UsageError("give --t-max or --t-max-factor, not both")
    if t_max is not None and not (math.isfinite(t_max) and t_max > 0):
        raise ConfigError(f"--t-max = {t_max}: must be a finite number > 0 (travel-time budget, s)")
    factor = DEFAULT_T_MAX_FACTOR if t_max_factor is None else t_max_factor
    if not (math.isfinite(factor) and factor > 0):
        raise ConfigError(f"--t-max-factor = {factor}: must be a finite number > 0 "
                          f"(e.g. {DEFAULT_T_MAX_FACTOR}: 5 % slower than the least time)")

    from controllers.files import atomic_output, atomic_write_text, check_output_dir

    rt, route_source = _resolve_route(route)
    from ..config import load_config

    cfg = load_config(config)
    pcc = cfg.pcc
    u_dr_max = pcc.u_dr_max if pcc is not None else cfg.limits.u_up
    u_br_max = pcc.u_br_max if pcc is not None else cfg.limits.u_low
    p_max = cfg.limits.max_power
    v_min = float(pcc.v_min) if pcc is not None and pcc.v_min > 0 else None
    v_lo0 = max(float(rt.v_min[0]), v_min or 0.0)
    v_loN = max(float(rt.v_min[-1]), v_min or 0.0)
    v0_ = v_lo0 if v0 is None else v0
    vf_ = v_loN if vf is None else vf
    problem = PCCProblem(rt, cfg.vehicle, u_dr_max=u_dr_max, u_br_max=u_br_max, p_max=p_max,
                         v0=v0_, vf=vf_, v_min=v_min)
    out = check_output_dir(Path(out_dir) if out_dir is not None else default_out(cfg.name, "pcc"))  # before the work
    with progress(f"pcc {rt.name}", as_json=as_json) as bar:
        with _ticker(problem, bar):
            if t_max is None:
                bar.update(description="least travel time")
                t_least = problem.minimum_time_value()
                # without any profile the budget does not matter: ask for the slowest possible
                budget = factor * t_least if t_least is not None else problem.slowest_time()
                rule = (f"{factor:g} x least travel time found ({t_least:.6g} s)" if t_least is not None
                        else "no profile found: slowest possible time")
            else:
                budget, rule = t_max, "given"
            bar.update(description=f"least energy within t_max = {budget:.6g} s")
            sol = problem.solve(budget)

    profile_path: Path | None = None
    files: list[Path] = []
    # every run writes DIR/pcc.json (and the profile and plot when one was found)
    if sol.feasible:
        profile_path = write_profile_csv(sol, out / "profile.csv")
        _plot(rt, sol, v_min, out / "pcc.png")
    doc = {
        "route": {"name": rt.name, "source": route_source, "length": rt.length,
                  "points": rt.n_points},
        "config": str(config),
        "parameters": {"u_dr_max": _num(None if u_dr_max is None else float(u_dr_max)),
                       "u_br_max": _num(None if u_br_max is None else float(u_br_max)),
                       "p_max": _num(None if p_max is None else float(p_max)),
                       "v_min": v_min, "v0": v0_, "vf": vf_},
        "status": sol.status.value,
        "feasible": sol.feasible,
        "energy": _num(sol.energy) if sol.feasible else None,
        "travel_time": _num(sol.travel_time) if sol.feasible else None,
        "t_max": sol.t_max,
        "t_max_rule": rule,
        "t_min": _num(sol.t_min),
        "t_min_lower": _num(sol.t_min_lower),
        "iterations": problem.subproblems,
        "overlap_max": sol.overlap_max,
        "message": sol.message,
        "profile": "profile.csv" if profile_path else None,
        "plot": "pcc.png" if sol.feasible else None,
    }
    atomic_write_text(out / "pcc.json", json.dumps(doc, indent=2) + "\n")
    files = ([profile_path] if profile_path else []) + [out / "pcc.json"] + (
        [out / "pcc.png", out / "pcc.svg"] if profile_path else [])
    if pdf:
        from reports import load_result, render_report

        written = render_report(load_result(out / "pcc.json"), out, formats=("md", "pdf"), base_dir=out,
                                config_path=cfg.path)
        files += [written[k] for k in ("md", "pdf") if k in written]

    if as_json:
        click.echo(json.dumps({
            "feasible": sol.feasible,
            "energy": _num(sol.energy) if sol.feasible else None,
            "travel_time": _num(sol.travel_time) if sol.feasible else None,
            "t_max": sol.t_max,
            "iterations": problem.subproblems,
            "profile": None if profile_path is None else str(profile_path),
            "files": [str(f) for f in files],
        }))
    elif sol.feasible:
        headline(f"{rt.name}: {sol.message}")
        click.echo("wrote " + ", ".join(str(f) for f in files if f.suffix != ".svg"))
    else:
        click.echo("wrote " + ", ".join(str(f) for f in files))
    if not sol.feasible:
        click.echo(f"{rt.name}: {sol.status.value}: {sol.message}", err=True)
        return 1 if sol.status is PCCStatus.INFEASIBLE else 3
    return 0
