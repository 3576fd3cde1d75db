"""The falsifier: Hypothesis as a search engine for closed-loop scenarios that break ``b >= 0``.

Where :mod:`verify` proves the CBF condition of the *model*, ``cbfcert stress`` attacks the
*implemented* loop (sample period, actuator lag, packet loss and latency, radar range):

1. Each Hypothesis example is a small batch of scenarios (:func:`verify.strategies.scenario_batches`)
   inside the configuration's domain, simulated together (:func:`verify.simulator.simulate`).
2. ``hypothesis.target(-min_b)`` steers the search towards small ``b``.
3. A violation (``b < -tol`` at a checked sample, i.e. in ``D`` after starting in ``C``)
   raises, so Hypothesis shrinks the batch to one minimal scenario.
4. The example database in ``DIR/.hypothesis`` makes a rerun replay what was found first.

The minimal scenario is written as ``DIR/scenario.json`` (with the configuration embedded,
so ``cbfcert replay`` needs nothing else) and ``DIR/scenario.png``.
"""

from __future__ import annotations

import hashlib
import json
import math
import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Callable

import numpy as np

from controllers.errors import ConfigError

from .scenario import (
    EmbeddedConfig,
    ErrorMode,
    Expected,
    ImplementationSpec,
    LagStart,
    MeasurementSpec,
    NominalKind,
    RadarSpec,
    Scenario,
    TruckModel,
    V2XSpec,
    save_scenario,
)
from .simulator import FULL_THROTTLE, SimulationResult, simulate

__all__ = [
    "StressOptions",
    "StressResult",
    "run_stress",
    "embed",
    "describe_scenario",
    "describe_result",
    "plot_run",
    "write_outputs",
]


@dataclass(frozen=True, kw_only=True)
class StressOptions:
    """What the falsifier searches over and how hard.

    Attributes
    ----------
    trials : int
        Hypothesis examples to generate (each a batch of up to ``batch`` scenarios).
    seed : int
        Seed of the search (same seed, same database contents: same search).
    dt : float
        Simulation step [s].
    duration : float
        Length of each scenario [s].
    dt_c : float or None
        Controller sample period [s] (multiple of ``dt``); ``None`` = every step.
    lag : float
        Actuator time constant [s].
    v2x_loss : float
        V2X packet-loss probability.
    v2x_delay : float
        V2X latency [s] (multiple of ``dt``).
    v2x_period : float
        V2X packet period [s]; ``0`` = every step.
    radar_range : float
        Radar range [m] (``inf`` = unlimited).
    model : TruckModel
        Truck model of every scenario.
    tol : float or None
        Violation tolerance [m]; ``None`` = :func:`verify.strategies.default_tol`.
    batch : int
        Largest number of scenarios per Hypothesis example.
    cut_ins : bool
        Draw nCV cut-ins.
    e_h, e_v, e_v1 : float
        Bounds on the measurement errors of ``h`` [m], ``v`` [m/s], ``v1`` [m/s]
        (:class:`verify.scenario.MeasurementSpec`); 0 = exact.
    error_mode : ErrorMode
        ``uniform`` (random in the box per sample) or ``worst`` (the greedy worst corner per
        sample, or a drawn sequence of corners).
    lag_start : LagStart
        The lagged actuator's initial state; ``command`` (``a(0) = c(0)``) is what the
        robust certificate assumes.
    shrink : bool
        Shrink a violating batch to a minimal scenario (``False``: stop at the first
        violation, as a campaign that only asks *whether* there is one).
    """

    trials: int = 200
    seed: int = 0
    dt: float = 0.05
    duration: float = 20.0
    dt_c: float | None = None
    lag: float = 0.0
    v2x_loss: float = 0.0
    v2x_delay: float = 0.0
    v2x_period: float = 0.0
    radar_range: float = math.inf
    model: TruckModel = TruckModel.REDUCED
    tol: float | None = None
    batch: int = 8
    cut_ins: bool = True
    e_h: float = 0.0
    e_v: float = 0.0
    e_v1: float = 0.0
    error_mode: ErrorMode = ErrorMode.UNIFORM
    lag_start: LagStart = LagStart.COMMAND
    shrink: bool = True

    def __post_init__(self) -> None:
        for name in ("trials", "batch", "seed"):
            x = getattr(self, name)
            if isinstance(x, bool) or not isinstance(x, int) or x < (0 if name == "seed" else 1):
                raise ConfigError(f"{name} = {x!r}: must be an integer >= {0 if name == 'seed' else 1}")
        if self.error_mode is ErrorMode.SEQUENCE:
            raise ConfigError("error_mode = 'sequence': stress draws sequences itself under 'worst'; "
                              "use 'uniform' or 'worst'")
        # the scenario classes validate the rest (multiples of dt, ranges): build one now
        self.template()

    def radar(self) -> RadarSpec:
        return RadarSpec(range=self.radar_range)

    def v2x(self) -> V2XSpec:
        return V2XSpec(period=self.v2x_period, loss=self.v2x_loss, latency=self.v2x_delay)

    def implementation(self) -> ImplementationSpec:
        return ImplementationSpec(dt_c=self.dt_c, lag=self.lag, model=self.model, lag_start=self.lag_start)

    def measurement(self) -> MeasurementSpec:
        """The error box (the mode's corners are drawn by the search)."""
        return MeasurementSpec(e_h=self.e_h, e_v=self.e_v, e_v1=self.e_v1,
                               mode=ErrorMode.UNIFORM if self.error_mode is ErrorMode.UNIFORM else ErrorMode.WORST)

    def template(self) -> Scenario:
        """A scenario with these settings (checks them: multiples of ``dt`` and so on)."""
        from .scenario import InitialState

        return Scenario(duration=self.duration, dt=self.dt, initial=InitialState(h=0, v=0, v1=0),
                        radar=self.radar(), v2x=self.v2x(), implementation=self.implementation(),
                        measurement=self.measurement())

    @classmethod
    def from_implementation(cls, implementation, **kwargs) -> "StressOptions":
        """Options simulating a :class:`controllers.implementation.Implementation` (the
        certificate's settings): ``dt_c`` (0 = every step), ``tau_a``, the error bounds and
        ``sigma_v2x`` as the V2X latency, with the actuator starting at the first command.

        ``kwargs`` set the other fields (``dt``, ``trials``, ``error_mode``, ...)."""
        im = implementation
        return cls(dt_c=None if im.dt_c == 0 else float(im.dt_c), lag=float(im.tau_a),
                   v2x_delay=float(im.sigma_v2x), e_h=float(im.e_h), e_v=float(im.e_v),
                   e_v1=float(im.e_v1), **kwargs)

    def digest(self) -> bytes:
        """What defines the search space (for the example database key)."""
        keys = ("dt", "duration", "dt_c", "lag", "v2x_loss", "v2x_delay", "v2x_period",
                "radar_range", "tol", "batch", "cut_ins", "e_h", "e_v", "e_v1")
        text = json.dumps({k: repr(getattr(self, k)) for k in keys}
                          | {"model": self.model.value, "error_mode": self.error_mode.value,
                             "lag_start": self.lag_start.value},
                          sort_keys=True)
        return text.encode()


@dataclass(frozen=True, kw_only=True)
class StressResult:
    """Outcome of a search.

    Attributes
    ----------
    violated : bool
        A violating scenario was found.
    min_b : float
        The violating (shrunk) scenario's smallest checked ``b`` [m]; without a violation
        the smallest checked ``b`` over every trial (``inf`` if nothing was checked).
    trials : int
        Hypothesis examples run (every phase: replay, generation, targeting, shrinking).
    scenarios : int
        Scenarios simulated.
    left_domain : int
        Scenarios that left ``D`` at some sample (their later samples are not checked).
    seconds : float
        Wall time of the search [s].
    scenario : Scenario or None
        The minimal violating scenario (configuration embedded, ``expected`` filled in).
    closest : Scenario or None
        Without a violation: the scenario with the smallest ``min_b``.
    summary : dict or None
        :meth:`SimulationResult.summary` of ``scenario`` (or ``closest``).
    """

    violated: bool
    min_b: float
    trials: int
    scenarios: int
    left_domain: int
    seconds: float
    scenario: Scenario | None = None
    closest: Scenario | None = None
    summary: dict | None = None


class _Violation(Exception):
    """Raised inside the search so that Hypothesis shrinks the example."""


def embed(config, scenario: Scenario, result: SimulationResult | None = None) -> Scenario:
    """``scenario`` with ``config`` embedded and (when given) the run's ``expected`` outcome."""
    sc = replace(scenario, config=EmbeddedConfig(name=config.name, sha256=config.sha256,
                                                 text=config.source_text))
    if result is not None:
        mb = float(result.min_b[0])
        sc = replace(sc, expected=Expected(min_b=mb if math.isfinite(mb) else None,
                                           violated=bool(result.violated[0])))
    return sc


def run_stress(
    config,
    options: StressOptions,
    *,
    database_dir: str | Path | None = None,
    progress: Callable[[str, int], None] | None = None,
) -> StressResult:
    """Search for a scenario that violates ``b >= -tol`` inside ``D``.

    Parameters
    ----------
    config : verify.config.Config
    options : StressOptions
    database_dir : path, optional
        Hypothesis example database (``DIR/.hypothesis``); ``None`` = no database.
    progress : callable, optional
        Called as ``progress(phase, trials_so_far)`` after every example; ``phase`` is
        ``"searching"`` or ``"shrinking"``.

    Returns
    -------
    StressResult
    """
    from hypothesis import HealthCheck, Phase, Verbosity, given, seed, settings, target
    from hypothesis import strategies as st
    from hypothesis.database import DirectoryBasedExampleDatabase
    from hypothesis.errors import Unsatisfiable

    from .strategies import measurement_specs, scenario_batches

    strategy = scenario_batches(
        config,
        max_size=options.batch,
        dt=options.dt,
        duration=options.duration,
        radar=st.just(options.radar()),
        v2x=st.just(options.v2x()),
        implementation=st.just(options.implementation()),
        measurement=measurement_specs(e_h=options.e_h, e_v=options.e_v, e_v1=options.e_v1,
                                      mode=options.error_mode, dt=options.dt, duration=options.duration),
        cuts=None if options.cut_ins else st.just(()),
        tol=options.tol,
    )
    state: dict = {"calls": 0, "scenarios": 0, "left": 0, "best": math.inf, "closest": None,
                   "failure": None}

    def search(batch: list[Scenario]) -> None:
        state["calls"] += 1
        state["scenarios"] += len(batch)
        res = simulate(config, batch, record=False, stop_early=True)
        state["left"] += int(np.count_nonzero(res.left_domain))
        i = int(np.argmin(res.min_b))
        mb = float(res.min_b[i])
        if math.isfinite(mb):
            target(-mb, label="-min_b")
            if mb < state["best"]:
                state["best"], state["closest"] = mb, batch[i]
        if progress is not None:
            progress("shrinking" if state["failure"] is not None else "searching", state["calls"])
        hit = np.nonzero(res.violated)[0]
        if hit.size:
            j = int(hit[np.argmin(res.min_b[hit])])
            state["failure"] = batch[j]
            raise _Violation(f"b = {float(res.min_b[j])!r} < -tol")

    # the example database is keyed by this function, the configuration and the options
    search._hypothesis_internal_add_digest = hashlib.sha256(  # type: ignore[attr-defined]
        config.sha256.encode() + options.digest()
    ).digest()
    db = DirectoryBasedExampleDatabase(str(Path(database_dir))) if database_dir is not None else None
    test = given(strategy)(search)
    test = seed(options.seed)(test)
    # settings after seed: @seed switches the database off, these settings switch it back on
    test = settings(
        max_examples=options.trials,
        database=db,
        deadline=None,
        verbosity=Verbosity.quiet,
        report_multiple_bugs=False,
        suppress_health_check=list(HealthCheck),
        print_blob=False,
        # no explain phase: it re-runs the shrunk example many times only to annotate a report
        phases=(Phase.explicit, Phase.reuse, Phase.generate, Phase.target)
        + ((Phase.shrink,) if options.shrink else ()),
    )(test)

    t0 = time.perf_counter()
    violated = False
    try:
        test()
    except _Violation:
        violated = True
    except Unsatisfiable:  # pragma: no cover - a domain too narrow to draw states from
        pass
    seconds = time.perf_counter() - t0

    if violated:
        sc = state["failure"]
        res = simulate(config, [sc], record=False)
        sc = embed(config, sc, res)
        return StressResult(violated=True, min_b=float(res.min_b[0]), trials=state["calls"],
                            scenarios=state["scenarios"], left_domain=state["left"],
                            seconds=seconds, scenario=sc, summary=res.summary(0))
    closest = state["closest"]
    summary = None
    if closest is not None:
        res = simulate(config, [closest], record=False)
        closest = embed(config, closest, res)
        summary = res.summary(0)
    return StressResult(violated=False, min_b=state["best"], trials=state["calls"],
                        scenarios=state["scenarios"], left_domain=state["left"], seconds=seconds,
                        closest=closest, summary=summary)


# ---------------------------------------------------------------------------------------
# words
# ---------------------------------------------------------------------------------------
def _n(x: float, unit: str = "") -> str:
    if x == math.inf:
        return "unlimited"
    text = f"{x:.4g}"
    return f"{text} {unit}".strip()


def describe_scenario(sc: Scenario) -> list[str]:
    """The scenario in words, one line per part."""
    lines = [f"duration {_n(sc.duration, 's')}, step dt = {_n(sc.dt, 's')}"]
    ini = sc.initial
    lines.append(f"start: truck at {_n(ini.v, 'm/s')}, CV at {_n(ini.v1, 'm/s')}, "
                 f"headway {_n(ini.h, 'm')}")
    parts = []
    t = 0.0
    for seg in sc.lead.segments:
        what = "keeps its speed" if seg.a1 == 0 else (
            f"brakes at {_n(-seg.a1, 'm/s^2')}" if seg.a1 < 0 else f"accelerates at {_n(seg.a1, 'm/s^2')}")
        parts.append(f"t = {_n(t)}-{_n(t + seg.duration)} s {what}")
        t += seg.duration
    cap = f"speed kept in [{_n(sc.lead.v1_min)}, {_n(sc.lead.v1_max)}] m/s"
    lines.append("CV: " + ("; ".join(parts) + "; then constant speed" if parts else "constant speed")
                 + f" ({cap})")
    if not sc.cut_ins:
        lines.append("cut-ins: none")
    for c in sc.cut_ins:
        where = f"gap {_n(c.gap, 'm')}" if c.gap is not None else f"b = {_n(c.margin, 'm')} over rho"
        out = f", leaves at t = {_n(c.t_out, 's')}" if c.t_out is not None else ""
        lines.append(f"cut-in: at t = {_n(c.t, 's')} an nCV appears at {where}, "
                     f"{_n(c.v, 'm/s')}, then {_n(c.a, 'm/s^2')}{out}")
    nom = sc.nominal
    if nom.kind is NominalKind.FULL_THROTTLE:
        lines.append("nominal controller: always full throttle (a misbehaving PCC)")
    elif nom.kind is NominalKind.CONSTANT:
        lines.append(f"nominal controller: constant command {_n(nom.u, 'm/s^2')}")
    elif nom.kind is NominalKind.SCHEDULE:
        segs = ", ".join(f"{_n(g.u if g.u != FULL_THROTTLE else math.inf)} for {_n(g.duration, 's')}"
                         for g in nom.segments)
        lines.append(f"nominal controller: commands {segs} (m/s^2), last one held")
    else:
        gain = "alpha_cc from the configuration" if nom.alpha_cc is None else f"alpha_cc = {_n(nom.alpha_cc, '1/s')}"
        if len(nom.s) == 1:
            lines.append(f"nominal controller: PCC to {_n(nom.v[0], 'm/s')} ({gain})")
        else:
            pts = ", ".join(f"{_n(v)} m/s at {_n(s)} m" for s, v in zip(nom.s, nom.v))
            lines.append(f"nominal controller: PCC on the profile {pts} ({gain})")
    im, r, x = sc.implementation, sc.radar, sc.v2x
    impl = []
    impl.append("controller every step" if im.dt_c is None else f"controller every {_n(im.dt_c, 's')}")
    impl.append("no actuator lag" if im.lag == 0 else
                f"actuator lag {_n(im.lag, 's')} (a(0) = {'first command' if im.lag_start is LagStart.COMMAND else '0'})")
    impl.append(f"{im.model.value} truck model")
    if im.grade_s:
        impl.append("grade " + ", ".join(f"{_n(p)} rad from {_n(s)} m" for s, p in zip(im.grade_s, im.grade_phi)))
    if im.grade_error:
        impl.append(f"grade estimate off by {_n(im.grade_error, 'rad')}")
    lines.append("implementation: " + ", ".join(impl))
    me = sc.measurement
    if not me.zero:
        box = f"|n_h| <= {_n(me.e_h, 'm')}, |n_v| <= {_n(me.e_v, 'm/s')}, |n_v1| <= {_n(me.e_v1, 'm/s')}"
        if me.mode is ErrorMode.UNIFORM:
            how = "uniform in the box per sample"
        elif me.mode is ErrorMode.WORST:
            how = "per sample the corner maximising the command"
        else:
            how = "corners (h, v, v1) " + ", ".join(
                f"({c.h:+d}, {c.v:+d}, {c.v1:+d}) for {_n(c.duration, 's')}" for c in me.corners) + ", last held"
        lines.append(f"measurement errors: {box}; {how}")
    lines.append("radar: " + ("off" if not r.enabled else
                              f"range {_n(r.range, 'm' if r.range != math.inf else '')}, noise "
                              f"{_n(r.noise_h, 'm')} / {_n(r.noise_v, 'm/s')}"))
    lines.append("V2X: " + ("off" if not x.enabled else
                            f"{'every step' if x.period == 0 else 'every ' + _n(x.period, 's')}, "
                            f"loss {_n(x.loss)}, latency {_n(x.latency, 's')}, GPS noise "
                            f"{_n(x.noise_h, 'm')} / {_n(x.noise_v, 'm/s')}"
                            + (", extrapolated" if x.extrapolate else "")))
    return lines


def describe_result(summary: dict) -> str:
    """One sentence about a run's smallest checked ``b``."""
    mb = summary["min_b"]
    if mb is None:
        return "no sample was checked (the run never was in C ∩ D)"
    st_ = summary["state_at_min_b"]
    verdict = "VIOLATION" if summary["violated"] else "no violation"
    return (f"{verdict}: smallest checked b = {mb:.4g} m at t = {summary['t_min_b']:.4g} s "
            f"(h = {st_['h']:.4g} m, v = {st_['v']:.4g} m/s, v1 = {st_['v1']:.4g} m/s, "
            f"{st_['active']} active; tolerance {summary['tol']:.3g} m); "
            f"{100 * summary['fraction_checked']:.0f} % of the samples checked, "
            f"{'left D' if summary['left_domain'] else 'stayed in D'}")


# ---------------------------------------------------------------------------------------
# plot
# ---------------------------------------------------------------------------------------
_COLORS = {"ACC": "tab:purple", "CCC": "tab:cyan", "PCC": "tab:green"}


def plot_run(config, scenario: Scenario, path: str | Path, *, result: SimulationResult | None = None,
             title: str | None = None) -> Path:
    """Plot one simulated scenario: headway with ``rho``, ``b``, speeds, controller outputs.

    Drawn at print size (the report's text width, :data:`reports.TEXT_WIDTH_IN`, tick labels
    :data:`reports.TICK_PT`), legends beside the axes (never over the data). The active
    controller is shaded in the last panel (ACC purple, CCC cyan, PCC green). The u axis
    covers the input limits and the applied ``u`` at its real values; a command beyond it
    (e.g. the stress search's full-throttle nominal) is cut at the axis and its legend entry
    gives its real extreme value.
    Uses matplotlib's Agg canvas (no display needed).
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    from reports import print_figure, print_style

    if result is None or result.trace is None:
        result = simulate(config, [scenario], record=True)
    tr = result.trace.row(0)
    t = tr["t"]
    side = {"loc": "upper left", "bbox_to_anchor": (1.01, 1.0), "frameon": False,
            "borderaxespad": 0.0}
    with print_style():
        fig, ax = print_figure(1.0, 1.12, rows=4, sharex=True)
        FigureCanvasAgg(fig)
        ax[0].plot(t, tr["h"], color="k", label="h (closest\nvehicle)")
        if np.any(np.isfinite(tr["h_r"])):
            ax[0].plot(t, tr["h_r"], color="tab:purple", lw=0.8, alpha=0.8, label="h_r (radar)")
        if np.any(np.isfinite(tr["h_c"])):
            ax[0].plot(t, tr["h_c"], color="tab:cyan", lw=0.8, alpha=0.8, label="h_c (V2X)")
        ax[0].plot(t, tr["rho"], color="tab:orange", ls="--", label="rho(v, v1)\n(target)")
        ax[0].set_ylabel("headway [m]")
        ax[0].legend(**side)

        tol = float(result.tol[0])
        b = tr["b"]
        b_lo = float(np.nanmin(b)) if np.any(np.isfinite(b)) else -1.0
        b_hi = float(np.nanmax(b)) if np.any(np.isfinite(b)) else 1.0
        ax[1].plot(t, b, color="k", label="b = h - rho")
        if np.any(~tr["checked"]):
            ax[1].fill_between(t, b_lo, b_hi, where=~tr["checked"], color="0.9", step="post",
                               label="not checked\n(outside D)")
        ax[1].axhline(0, color="tab:red", lw=0.8)
        ax[1].axhline(-tol, color="tab:red", ls=":", lw=0.8, label=f"-tol = {-tol:.3g} m")
        if math.isfinite(float(result.min_b[0])):
            ax[1].plot([result.t_min_b[0]], [result.min_b[0]], "rv",
                       label=f"min checked b\n= {result.min_b[0]:.3g} m")
        ax[1].set_ylabel("b [m]")
        ax[1].legend(**side)

        ax[2].plot(t, tr["v"], color="tab:blue", label="v (truck)")
        ax[2].plot(t, tr["v1"], color="k", label="v1 (closest\nvehicle)")
        if np.any(np.isfinite(tr["v_pcc"])):
            ax[2].plot(t, tr["v_pcc"], color="tab:green", ls=":", label="v_PCC(s)")
        ax[2].set_ylabel("speed [m/s]")
        ax[2].legend(**side)

        lo, hi = _input_range(config, tr)
        for name, color in _COLORS.items():
            u = tr[f"u_{name.lower()}"]
            if not np.any(np.isfinite(u)):
                continue
            fin = u[np.isfinite(u)]
            note = ""
            if np.any(fin > hi):
                note += f"\n(cut; max {float(fin.max()):.4g})"
            if np.any(fin < lo):
                note += f"\n(cut; min {float(fin.min()):.4g})"
            ax[3].plot(t, np.clip(u, lo, hi), color=color, lw=0.9, label=f"u_{name}{note}")
        ax[3].plot(t, tr["u"], color="k", lw=1.4, label="u (filtered,\nsaturated)")
        act = tr["active"]
        for code, (name, color) in enumerate(_COLORS.items()):
            if np.any(act == code):
                ax[3].fill_between(t, lo, hi, where=act == code, color=color, alpha=0.12,
                                   step="post", label=f"{name} active")
        ax[3].set_ylim(lo, hi)
        ax[3].set_ylabel("input u [m/s²]")
        ax[3].set_xlabel("time t [s]")
        ax[3].legend(**side)
        for a in ax:
            a.grid(True, lw=0.3, alpha=0.6)
        fig.suptitle(title or f"{config.name}: {scenario.name or 'scenario'}")
        from controllers.files import atomic_output

        p = Path(path)
        p.parent.mkdir(parents=True, exist_ok=True)
        with atomic_output(p) as tmp:  # an interrupted run leaves no half-written figure
            fig.savefig(tmp, dpi=200, format="png", metadata={"Software": None})
    return p


def _input_range(config, tr: dict) -> tuple[float, float]:
    """The u axis: the input limits and the real values of the applied ``u``, padded."""
    lo = -(float(config.limits.u_low) if config.limits.u_low is not None else 10.0)
    hi = float(config.limits.u_up) if config.limits.u_up is not None else 10.0
    for key in ("u",):
        x = tr[key][np.isfinite(tr[key])]
        if x.size:
            lo, hi = min(lo, float(x.min())), max(hi, float(x.max()))
    pad = 0.06 * (hi - lo)
    return lo - pad, hi + pad


def write_outputs(config, scenario: Scenario, out_dir: str | Path, *, stem: str = "scenario",
                  title: str | None = None) -> tuple[Path, Path]:
    """Write ``DIR/<stem>.json`` and ``DIR/<stem>.png`` for a scenario."""
    out = Path(out_dir)
    json_path = save_scenario(scenario, out / f"{stem}.json")
    png_path = plot_run(config, scenario, out / f"{stem}.png", title=title)
    return json_path, png_path

