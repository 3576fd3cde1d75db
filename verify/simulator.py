"""Batched closed-loop simulation of the truck, its preceding vehicles, sensors and the safety filter.

One call simulates thousands of scenarios (:class:`verify.scenario.Scenario`) at once,
vectorised over the batch with numpy, at a fixed step ``dt``:

* **Truck.** Reduced model ``vdot = u`` (``eq:vehiclemodel_control``) or the full model
  ``vdot = u_hat - f1(phi(s)) - f2(v)`` (``eq:vehiclemodel2``) with a low-level controller
  ``u_hat = sat(a_des + f1(phi_hat) + f2(v))`` that compensates grade, rolling resistance
  and drag from a grade estimate ``phi_hat = phi + grade_error`` and is bounded by the
  actuator limits (so a steep downhill can leave less braking than commanded). Optional
  first-order actuator lag ``tau_a`` starting at ``a(0) = 0`` or at the first applied
  command (``lag_start``). ``v >= 0`` is enforced physically (a truck that brakes to a stop
  stays stopped; no reversing).
* **Preceding vehicles.** The CV follows its piecewise-constant acceleration profile with
  its speed held in ``[v1_min, v1_max]``; non-connected vehicles (nCVs) cut in at a given
  time, gap (or margin ``b``) and speed, drive at constant acceleration and may cut out.
  Between steps every vehicle moves exactly for its piecewise-constant acceleration.
* **Sensors.** Radar: range limit and noise, sees the CLOSEST vehicle (a cut-in makes
  ``h^r`` jump). V2X: packets from the CV every ``period`` with loss probability, latency
  and GPS noise; CCC uses the newest packet received: ``v1^c = v1(t - latency)``,
  ``h^c = s1(t - latency) - s(t)`` (plus ``v1^c`` times the packet's age when extrapolated).
  Bounded measurement errors (``MeasurementSpec``: ``|n_h| <= e_h``, ``|n_v| <= e_v``,
  ``|n_v1| <= e_v1``, uniform, the worst corner per sample, or a corner sequence) are added
  to what ACC, CCC and the nominal controller see; the saturation acts at the true speed.
* **Controllers** (``controllers/``). ACC = the CCC law on radar data, CCC = the law on
  V2X data, the nominal controller (PCC on a speed profile ``v_PCC(s)``, or an adversarial
  stand-in), combined by the min safety filter ``eq:safetyfilter``, sampled every ``dt_c``
  with a zero-order hold.

Per sample the trace holds ``t, s, h, h_r, h_c, v, v1, v1_c, a1, u_ACC, u_CCC, u_PCC, u,
active, b, rho, w, in_domain, checked, v_pcc`` where ``h, v1, a1`` belong to the closest
vehicle (CV or nCV), ``b = h - rho(v, v1)`` (``eq:safetytask``) and ``w`` is the drive
energy per unit effective mass (``eq:energy`` with ``eq:drivetorque_from_accel``).

Which samples are *checked* against the CBF claim. ``C ∩ D`` is forward invariant while
the state stays in ``D`` (docs/verification.md#the-margin), so a sample is checked when, since the start
or since the last change of the closest vehicle (a cut-in or cut-out makes ``h`` jump), the
state started in ``C`` (``b >= 0``) and has stayed in ``D`` (speeds in their ranges, the
closing bound, ``h >= 0`` and the closest vehicle's commanded ``a1`` in its range). A
violation is ``b < -tol`` at a checked sample.

Discretisation (the "design" the convergence tests check): within a step the input is held
and every vehicle is moved exactly for its constant acceleration (with exact stopping /
speed-cap times), so a run with piecewise-constant inputs on the step grid is exact; the
closed loop itself (the controller is evaluated at the start of each step) is first order
in ``dt`` like explicit Euler. With a controller period ``dt_c`` on the step grid the hold IS
the implementation, and the reduced model is integrated exactly, also under lag (the lag's
exponential in closed form; a step in which the truck stops or starts in 64 exact
sub-steps). The full model holds ``f1(phi(s))`` and ``f2(v)`` at the start of the step
(first order).

Determinism: noise and packet loss come from a counter-based hash of ``(scenario seed,
step, channel)``, so a scenario gives bit-identical results alone or inside any batch.

:func:`simulate_loop` is a plain per-step, per-truck Python implementation of the same
reduced model with ideal sensors: the benchmark baseline and an independent cross-check.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from controllers.ccc_law import ccc_command
from controllers.errors import ScenarioError
from controllers.safety_filter import safety_filter
from controllers.saturation import saturate
from controllers.truck import drive_input, f1, f2

from .scenario import ErrorMode, LagStart, NominalKind, Scenario, TruckModel

__all__ = [
    "TRACE_FIELDS",
    "FULL_THROTTLE",
    "H_NO_TARGET",
    "Trace",
    "SimulationResult",
    "simulate",
    "simulate_one",
    "simulate_loop",
]

#: Command [m/s^2] of the ``full-throttle`` nominal controller: far above any acceleration
#: limit, so the filter saturates it to ``min(u_up, P/(m_eff v))``.
FULL_THROTTLE = 1.0e3
#: Headway [m] fed to ACC/CCC when they have no target (radar out of range, no V2X packet
#: yet): the law then cruises at ``v_max`` (``W(v_max) = v_max``).
H_NO_TARGET = 1.0e6
#: Tolerance [m] for "the state starts in C" at t = 0 and after a change of the closest
#: vehicle (absorbs the round-off of ``h = rho + b0``).
_START_TOL = 1e-9
#: Truck speeds below this [m/s] are standstill (keeps P/(m_eff v) finite).
_V_STOP = 1e-12
#: Time comparisons on the step grid forgive this much round-off [s].
_T_EPS = 1e-9

TRACE_FIELDS = (
    "s", "h", "h_r", "h_c", "v", "v1", "v1_c", "a1", "u_acc", "u_ccc", "u_pcc", "u",
    "active", "b", "rho", "w", "in_domain", "checked", "v_pcc",
)


@dataclass(frozen=True, eq=False)
class Trace:
    """Recorded samples of a batch: each field has shape ``(n_scenarios, n_samples)``.

    Attributes
    ----------
    t : numpy.ndarray
        Sample times [s], shape ``(n_samples,)``.
    s : position of the truck [m]; h : headway to the closest vehicle [m];
    h_r : radar headway [m] (nan: no target / no radar); h_c : V2X headway to the CV [m]
    (nan: no packet yet / no V2X); v : truck speed [m/s]; v1 : speed of the closest vehicle
    [m/s]; v1_c : V2X speed of the CV [m/s]; a1 : commanded acceleration of the closest
    vehicle [m/s^2]; u_acc, u_ccc, u_pcc : controller commands [m/s^2] (``inf``: absent);
    u : filtered, saturated command [m/s^2]; active : int8 code (0 ACC, 1 CCC, 2 PCC);
    b : ``h - rho(v, v1)`` [m]; rho : ``rho(v, v1)`` [m]; w : drive energy [J/kg];
    in_domain, checked : bool; v_pcc : PCC target speed [m/s] (nan: not a PCC).
    """

    t: np.ndarray
    data: dict[str, np.ndarray] = field(default_factory=dict)

    def __getattr__(self, name: str) -> np.ndarray:
        data = self.__dict__.get("data", {})
        if name in data:
            return data[name]
        raise AttributeError(name)

    def row(self, i: int, n: int | None = None) -> dict[str, np.ndarray]:
        """The samples of scenario ``i`` (the first ``n`` samples) as a dict of 1-D arrays."""
        sl = slice(None) if n is None else slice(0, n)
        out = {"t": self.t[sl]}
        out.update({k: v[i, sl] for k, v in self.data.items()})
        return out


@dataclass(frozen=True, kw_only=True, eq=False)
class SimulationResult:
    """Summary (always) and trace (when recorded) of a simulated batch.

    Every summary array has shape ``(n_scenarios,)``.

    Attributes
    ----------
    dt : float
        Step [s].
    steps : numpy.ndarray
        Steps simulated per scenario (``n_samples - 1``).
    tol : numpy.ndarray
        Violation tolerance [m] per scenario (``check.tol``).
    min_b : numpy.ndarray
        Smallest ``b`` [m] over the checked samples (``inf``: none checked).
    t_min_b, h_min_b, v_min_b, v1_min_b : numpy.ndarray
        Time [s] and state (closest vehicle) at that sample (nan: none checked).
    active_min_b : numpy.ndarray
        int8 active-controller code at that sample (-1: none checked).
    min_b_all : numpy.ndarray
        Smallest ``b`` [m] over all samples (checked or not).
    violated : numpy.ndarray
        bool, ``min_b < -tol``.
    left_domain : numpy.ndarray
        bool, some sample was outside ``D``.
    fraction_in_domain, fraction_checked : numpy.ndarray
        Share of samples in ``D`` / checked.
    energy : numpy.ndarray
        Final ``w`` [J/kg] (``eq:energy``).
    active_share : numpy.ndarray
        Share of samples each controller was active, shape ``(n_scenarios, 3)``
        (ACC, CCC, PCC).
    truncated : bool
        The run stopped early (``stop_early``): only ``violated`` is final.
    trace : Trace or None
    """

    dt: float
    steps: np.ndarray
    tol: np.ndarray
    min_b: np.ndarray
    t_min_b: np.ndarray
    h_min_b: np.ndarray
    v_min_b: np.ndarray
    v1_min_b: np.ndarray
    active_min_b: np.ndarray
    min_b_all: np.ndarray
    violated: np.ndarray
    left_domain: np.ndarray
    fraction_in_domain: np.ndarray
    fraction_checked: np.ndarray
    energy: np.ndarray
    active_share: np.ndarray
    truncated: bool = False
    trace: Trace | None = None

    @property
    def n(self) -> int:
        return int(self.min_b.shape[0])

    def summary(self, i: int = 0) -> dict[str, object]:
        """JSON-ready summary of scenario ``i``."""

        def fl(x: float) -> float | None:
            x = float(x)
            return x if math.isfinite(x) else None

        names = ("ACC", "CCC", "PCC")
        return {
            "min_b": fl(self.min_b[i]),
            "violated": bool(self.violated[i]),
            "tol": float(self.tol[i]),
            "t_min_b": fl(self.t_min_b[i]),
            "state_at_min_b": {"h": fl(self.h_min_b[i]), "v": fl(self.v_min_b[i]),
                               "v1": fl(self.v1_min_b[i]),
                               "active": names[self.active_min_b[i]] if self.active_min_b[i] >= 0 else None},
            "min_b_all": fl(self.min_b_all[i]),
            "left_domain": bool(self.left_domain[i]),
            "fraction_in_domain": float(self.fraction_in_domain[i]),
            "fraction_checked": float(self.fraction_checked[i]),
            "energy": float(self.energy[i]),
            "active_share": {n: float(x) for n, x in zip(names, self.active_share[i])},
            "steps": int(self.steps[i]),
            "dt": self.dt,
        }


# ---------------------------------------------------------------------------------------
# numerical helpers
# ---------------------------------------------------------------------------------------
def _clipped_step(v0: np.ndarray, a: np.ndarray, dt: float, lo, hi) -> tuple[np.ndarray, np.ndarray]:
    """Exact motion over ``dt`` at constant acceleration ``a`` with the speed held in ``[lo, hi]``.

    Returns ``(v_end, ds)``: the speed accelerates until it reaches a bound, then stays there
    (a vehicle braking to ``lo = 0`` stops and does not reverse).
    """
    v_free = v0 + a * dt
    hit = (v_free < lo) | (v_free > hi)
    if not hit.any():  # the common case: no bound reached within the step
        return v_free, (v0 + 0.5 * a * dt) * dt
    v_end = np.minimum(np.maximum(v_free, lo), hi)
    moving = a != 0
    tau = np.divide(v_end - v0, a, out=np.full(v0.shape, dt), where=moving)
    tau = np.minimum(np.maximum(tau, 0.0), dt)
    ds = v0 * tau + 0.5 * a * tau * tau + v_end * (dt - tau)
    # rows that reach no bound: the fast path's formula, so that a scenario's result does not
    # depend on the other scenarios of its batch (bit for bit)
    return v_end, np.where(hit, ds, (v0 + 0.5 * a * dt) * dt)


_C_GOLD = np.uint64(0x9E3779B97F4A7C15)
_C_MIX1 = np.uint64(0xBF58476D1CE4E5B9)
_C_MIX2 = np.uint64(0x94D049BB133111EB)
_S30, _S27, _S31, _S11 = np.uint64(30), np.uint64(27), np.uint64(31), np.uint64(11)
# noise channels
_CH_RADAR_H, _CH_RADAR_V, _CH_V2X_H, _CH_V2X_V, _CH_LOSS = 1, 2, 3, 4, 5
# bounded measurement errors (uniform mode), drawn directly with _uniform: channels 12..16
# are used by no Gaussian pair (2 ch, 2 ch + 1 <= 11) and stay below the counter stride 17
_CH_ERR_RADAR_H, _CH_ERR_RADAR_V1, _CH_ERR_V2X_H, _CH_ERR_V2X_V1, _CH_ERR_V = 12, 13, 14, 15, 16


def _uniform(seed: np.ndarray, counter: np.ndarray, channel: int) -> np.ndarray:
    """Counter-based uniform numbers in ``[0, 1)``: splitmix64 of (seed, counter, channel).

    ``seed`` and ``counter`` are arrays of the batch shape (array arithmetic wraps modulo
    2**64 silently, which a hash wants).
    """
    x = seed * _C_GOLD
    x = x + (np.asarray(counter).astype(np.uint64) * np.uint64(2 * 8 + 1) + np.uint64(channel)) * _C_MIX2
    x = x ^ (x >> _S30)
    x = x * _C_MIX1
    x = x ^ (x >> _S27)
    x = x * _C_MIX2
    x = x ^ (x >> _S31)
    return (x >> _S11).astype(np.float64) * (1.0 / 9007199254740992.0)


def _normal(seed: np.ndarray, counter: np.ndarray, channel: int) -> np.ndarray:
    """Standard normal numbers (Box-Muller on two hashed uniforms)."""
    u1 = _uniform(seed, counter, 2 * channel)
    u2 = _uniform(seed, counter, 2 * channel + 1)
    return np.sqrt(-2.0 * np.log1p(-u1)) * np.cos(2.0 * np.pi * u2)


class _TimeTable:
    """Per-scenario piecewise-constant values in time, with a forward-only pointer."""

    def __init__(self, ends: list[list[float]], values: list[list[float]], tail: list[float]):
        n = len(ends)
        k = max((len(e) for e in ends), default=0) + 1
        self.ends = np.full((n, k), np.inf)
        self.values = np.empty((n, k))
        for i, (e, val) in enumerate(zip(ends, values)):
            self.ends[i, : len(e)] = e
            self.values[i, : len(val)] = val
            self.values[i, len(val):] = tail[i]
        self.idx = np.zeros(n, dtype=np.intp)
        self.rows = np.arange(n)
        self.current = self.values[:, 0].copy()
        self.next_end = float(self.ends[:, 0].min()) if n else math.inf

    def at(self, t: float) -> np.ndarray:
        """The values at time ``t`` [s]; ``t`` must not decrease between calls."""
        if t + _T_EPS < self.next_end:  # no segment ends before t: nothing to do
            return self.current
        adv = t + _T_EPS >= self.ends[self.rows, self.idx]
        while adv.any():
            self.idx += adv
            adv = t + _T_EPS >= self.ends[self.rows, self.idx]
        self.current = self.values[self.rows, self.idx]
        self.next_end = float(self.ends[self.rows, self.idx].min())
        return self.current


class _SpaceTable:
    """Per-scenario piecewise-linear functions of the (non-decreasing) truck position."""

    def __init__(self, knots: list[Sequence[float]], values: list[Sequence[float]]):
        n = len(knots)
        k = max((len(x) for x in knots), default=1) + 1
        self.s = np.full((n, k), np.inf)
        self.y = np.empty((n, k))
        for i, (x, y) in enumerate(zip(knots, values)):
            self.s[i, : len(x)] = x
            self.y[i, : len(y)] = y
            self.y[i, len(y):] = y[-1]
        self.idx = np.zeros(n, dtype=np.intp)
        self.rows = np.arange(n)
        self.constant = k == 2  # a single knot per row: the value everywhere
        self._load()

    def _load(self) -> None:
        """Cache the current piece of every row: start, width, value and slope."""
        r, i = self.rows, self.idx
        s0, s1, y0, y1 = self.s[r, i], self.s[r, i + 1], self.y[r, i], self.y[r, i + 1]
        finite = np.isfinite(s1)
        width = np.where(finite, s1 - s0, np.inf)
        self.s0, self.s1, self.y0 = s0, s1, y0
        self.width = width
        self.slope = np.divide(y1 - y0, width, out=np.zeros(s0.shape), where=finite)

    def at(self, s: np.ndarray) -> np.ndarray:
        """The values at positions ``s`` [m]; ``s`` must not decrease between calls."""
        if self.constant:
            return self.y[:, 0]
        adv = s >= self.s1
        if adv.any():
            r = self.rows
            while adv.any():
                self.idx = self.idx + adv
                adv = s >= self.s[r, self.idx + 1]
            self._load()
        # clamped at the first knot (s < s0) and held beyond the last (slope 0)
        return self.y0 + self.slope * np.minimum(np.maximum(s - self.s0, 0.0), self.width)


def _floats(config) -> dict[str, float]:
    d = config.domain
    return {
        "v_lo": float(d.v[0]), "v_hi": float(d.v[1]),
        "v1_lo": float(d.v1[0]), "v1_hi": float(d.v1[1]),
        "a1_lo": float(d.a1[0]), "a1_hi": float(d.a1[1]),
        "closing": math.inf if d.closing_max is None else float(d.closing_max),
        "v_max": float(config.ccc.v_max),
        "alpha_cc": float(config.ccc.alpha_cc),
    }


def _in_domain(f: dict[str, float], h, v, v1, a1, *, skip_v1: bool = False, skip_a1: bool = False) -> np.ndarray:
    """Membership of the samples in ``D`` (docs/verification.md#the-domain-d).

    ``skip_v1`` / ``skip_a1``: the caller knows every vehicle's speed / commanded
    acceleration is inside its range by construction (speed caps, drawn segments).
    """
    ok = (h >= 0) & (v <= f["v_hi"])
    if f["v_lo"] > 0:
        ok &= v >= f["v_lo"]
    if not skip_v1:
        ok &= (v1 >= f["v1_lo"]) & (v1 <= f["v1_hi"])
    if not skip_a1:
        ok &= (a1 >= f["a1_lo"]) & (a1 <= f["a1_hi"])
    if math.isfinite(f["closing"]):
        ok &= np.abs(v - v1) <= f["closing"]
    return ok


# ---------------------------------------------------------------------------------------
# the batched simulator
# ---------------------------------------------------------------------------------------
def simulate(config, scenarios: Sequence[Scenario], *, record: bool = True,
             record_every: int = 1, stop_early: bool = False) -> SimulationResult:
    """Simulate a batch of scenarios in closed loop with the safety filter.

    Parameters
    ----------
    config : verify.config.Config
        Controller parameters, limits, critical distance ``rho``, domain ``D``.
    scenarios : sequence of Scenario
        The batch; all must share ``dt``. Durations may differ (each scenario's summary
        covers its own duration; the trace runs to the longest).
    record : bool
        Keep the per-sample trace (memory ``~20 * 8 * n * n_samples`` bytes); ``False``
        keeps only the summary (what the falsifier and the benchmark use).
    record_every : int
        Record every ``record_every``-th sample (the summary still sees every sample).
    stop_early : bool
        Stop once every scenario has either violated or can no longer be checked (it left
        ``D`` or ``C`` and no cut-in is pending or present); then ``violated`` is final but
        the other summary fields cover only the simulated part (``truncated`` is set) and
        the energy is not computed (0).
        For the falsifier's inner loop; needs ``record=False``.

    Returns
    -------
    SimulationResult

    Raises
    ------
    ScenarioError
        An empty batch or mixed ``dt``.
    """
    if stop_early and record:
        raise ScenarioError("simulate: stop_early=True needs record=False (a trace would be cut short)")
    return _Batch(config, list(scenarios), record=record, record_every=record_every,
                  stop_early=stop_early).run()


def simulate_one(config, scenario: Scenario, *, record: bool = True) -> SimulationResult:
    """:func:`simulate` for a batch of one."""
    return simulate(config, [scenario], record=record)


class _Batch:
    def __init__(self, config, scs: list[Scenario], *, record: bool, record_every: int,
                 stop_early: bool = False):
        if not scs:
            raise ScenarioError("scenarios = []: a batch needs at least one scenario")
        dt = scs[0].dt
        for i, sc in enumerate(scs):
            if sc.dt != dt:
                raise ScenarioError(
                    f"scenarios[{i}].dt = {sc.dt!r}: a batch needs one dt (scenarios[0].dt = {dt!r}); "
                    "simulate different steps in separate batches"
                )
        if isinstance(record_every, bool) or not isinstance(record_every, int) or record_every < 1:
            raise ScenarioError(f"record_every = {record_every!r}: must be an integer >= 1")
        self.config = config
        self.scs = scs
        self.dt = float(dt)
        self.record = record
        self.record_every = record_every
        self.stop_early = stop_early
        self.f = _floats(config)
        n = self.n = len(scs)
        self.rows = np.arange(n)
        self.n_steps = np.array([sc.n_steps for sc in scs], dtype=np.int64)
        self.n_max = int(self.n_steps.max())
        self.seed = np.array([sc.seed for sc in scs], dtype=np.uint64)
        self.tol = np.array([sc.check.tol for sc in scs])
        arr = lambda xs: np.array(list(xs), dtype=np.float64)  # noqa: E731

        # --- lead (CV) ------------------------------------------------------------------
        self.lead = _TimeTable(
            [list(np.cumsum([g.duration for g in sc.lead.segments])) for sc in scs],
            [[g.a1 for g in sc.lead.segments] for sc in scs],
            [0.0] * n,
        )
        self.v1_lo = arr(sc.lead.v1_min for sc in scs)
        self.v1_hi = arr(sc.lead.v1_max for sc in scs)

        # --- nCVs -------------------------------------------------------------------------
        m = self.m = max(len(sc.cut_ins) for sc in scs)
        if m:
            self.c_t = np.full((n, m), np.inf)
            self.c_out = np.full((n, m), np.inf)
            self.c_gap = np.zeros((n, m))
            self.c_is_margin = np.zeros((n, m), dtype=bool)
            self.c_v = np.zeros((n, m))
            self.c_a = np.zeros((n, m))
            for i, sc in enumerate(scs):
                for j, c in enumerate(sc.cut_ins):
                    self.c_t[i, j] = c.t
                    self.c_out[i, j] = math.inf if c.t_out is None else c.t_out
                    self.c_is_margin[i, j] = c.margin is not None
                    self.c_gap[i, j] = c.margin if c.margin is not None else c.gap
                    self.c_v[i, j] = c.v
                    self.c_a[i, j] = c.a

        # --- sensors ---------------------------------------------------------------------
        self.radar_on = np.array([sc.radar.enabled for sc in scs])
        self.radar_range = arr(sc.radar.range for sc in scs)
        self.radar_nh = arr(sc.radar.noise_h for sc in scs)
        self.radar_nv = arr(sc.radar.noise_v for sc in scs)
        self.radar_noise = bool(np.any(self.radar_nh > 0) or np.any(self.radar_nv > 0))
        self.radar_limited = bool(np.any(np.isfinite(self.radar_range)))
        self.v2x_on = np.array([sc.v2x.enabled for sc in scs])
        self.v2x_ideal = all(sc.v2x.ideal for sc in scs)
        self.v2x_period = np.array([max(1, round(sc.v2x.period / dt)) for sc in scs], dtype=np.int64)
        self.v2x_lat = np.array([round(sc.v2x.latency / dt) for sc in scs], dtype=np.int64)
        self.v2x_loss = arr(sc.v2x.loss for sc in scs)
        self.v2x_nh = arr(sc.v2x.noise_h for sc in scs)
        self.v2x_nv = arr(sc.v2x.noise_v for sc in scs)
        self.v2x_extrap = np.array([sc.v2x.extrapolate for sc in scs])
        self.v2x_lossy = bool(np.any(self.v2x_loss > 0))
        self.v2x_noise_h = bool(np.any(self.v2x_nh > 0))
        self.v2x_noise_v = bool(np.any(self.v2x_nv > 0))

        # --- nominal controller -------------------------------------------------------------
        gains, knots, speeds, ends, vals, tails = [], [], [], [], [], []
        for sc in scs:
            nom = sc.nominal
            if nom.kind is NominalKind.PCC:
                gains.append(self.f["alpha_cc"] if nom.alpha_cc is None else nom.alpha_cc)
                knots.append(nom.s)
                speeds.append(nom.v)
                ends.append([]), vals.append([]), tails.append(0.0)
            else:
                gains.append(0.0)
                knots.append((0.0,))
                speeds.append((0.0,))
                if nom.kind is NominalKind.SCHEDULE:
                    ends.append(list(np.cumsum([g.duration for g in nom.segments])))
                    vals.append([g.u for g in nom.segments])
                    tails.append(nom.segments[-1].u)
                else:
                    ends.append([]), vals.append([])
                    tails.append(FULL_THROTTLE if nom.kind is NominalKind.FULL_THROTTLE else nom.u)
        self.pcc_gain = arr(gains)
        self.is_pcc = np.array([sc.nominal.kind is NominalKind.PCC for sc in scs])
        self.profile = _SpaceTable(knots, speeds)
        self.u_ff = _TimeTable(ends, vals, tails)

        # --- implementation ---------------------------------------------------------------
        self.ratio = np.array([sc.controller_ratio for sc in scs], dtype=np.int64)
        self.all_every_step = bool(np.all(self.ratio == 1))
        tau = arr(sc.implementation.lag for sc in scs)
        self.any_lag = bool(np.any(tau > 0))
        with np.errstate(divide="ignore"):
            self.lag_decay = np.where(tau > 0, np.exp(-dt / np.where(tau > 0, tau, 1.0)), 0.0)
        self.lag_avg = np.where(tau > 0, tau / dt * (1.0 - self.lag_decay), 0.0)
        # Exact position under lag. Within a step a(r) = u + (a0 - u) e^{-r/tau}; the speed
        # step uses the mean lag_avg exactly, the position adds
        # int_0^dt int_0^t (a(r) - a_mean) dr dt = (a0 - u) tau (dt (1 + d)/2 - tau (1 - d)),
        # d = e^{-dt/tau} (written with expm1 so that it keeps its digits for tau >> dt).
        em1 = np.expm1(-dt / np.where(tau > 0, tau, 1.0))  # d - 1
        self.lag_pos = np.where(tau > 0, tau * (dt * (2.0 + em1) / 2.0 + tau * em1), 0.0)
        self.lag_tau = tau
        self.lag_from_command = np.array(
            [sc.implementation.lag > 0 and sc.implementation.lag_start is LagStart.COMMAND for sc in scs])
        self.any_lag_from_command = bool(self.lag_from_command.any())
        self.full = np.array([sc.implementation.model is TruckModel.FULL for sc in scs])
        self.any_full = bool(self.full.any())
        self.grade_error = arr(sc.implementation.grade_error for sc in scs)
        self.any_grade = any(sc.implementation.grade_s for sc in scs)
        self.grade = _SpaceTable(
            [sc.implementation.grade_s or (0.0,) for sc in scs],
            [sc.implementation.grade_phi or (0.0,) for sc in scs],
        )
        # Every vehicle's speed is held in the lead's range and, if every commanded
        # acceleration is in the domain's range, those two checks of D hold by construction.
        f = self.f
        self.v1_inside = bool(np.all(self.v1_lo >= f["v1_lo"]) and np.all(self.v1_hi <= f["v1_hi"]))
        a_all = [g.a1 for sc in scs for g in sc.lead.segments] + [c.a for sc in scs for c in sc.cut_ins]
        self.a1_inside = all(f["a1_lo"] <= a <= f["a1_hi"] for a in a_all)
        # --- bounded measurement errors (MeasurementSpec) --------------------------------
        me = [sc.measurement for sc in scs]
        self.e_h = arr(x.e_h for x in me)
        self.e_v = arr(x.e_v for x in me)
        self.e_v1 = arr(x.e_v1 for x in me)
        self.any_meas = not all(x.zero for x in me)
        self.meas_worst = np.array([x.mode is ErrorMode.WORST and not x.zero for x in me])
        self.meas_uniform = np.array([x.mode is ErrorMode.UNIFORM and not x.zero for x in me])
        self.meas_seq = np.array([x.mode is ErrorMode.SEQUENCE and not x.zero for x in me])
        if self.meas_seq.any():
            ends_c = [list(np.cumsum([c.duration for c in x.corners])) if x.mode is ErrorMode.SEQUENCE else []
                      for x in me]

            def signs(key):
                vals = [[getattr(c, key) for c in x.corners] if x.mode is ErrorMode.SEQUENCE else [] for x in me]
                tails = [float(getattr(x.corners[-1], key)) if x.mode is ErrorMode.SEQUENCE else 0.0 for x in me]
                return _TimeTable(ends_c, vals, tails)

            self.corner_h, self.corner_v, self.corner_v1 = signs("h"), signs("v"), signs("v1")
        # with exact sensors and no nCV on the road ACC and CCC see the same vehicle
        self.same_target = (not self.any_meas and self.v2x_ideal and not self.radar_noise
                            and not self.radar_limited
                            and bool(np.all(self.radar_on)) and bool(np.all(self.v2x_on)))

    # ---------------------------------------------------------------------------------
    def _lag_position(self, v0, v_end, a_mean, a0, u, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """The position correction that makes a lagged reduced-model step exact [m], and the
        rows that need sub-steps instead.

        ``_clipped_step`` moves the truck at the step's mean acceleration ``a_mean``: its
        end speed is exact, its distance misses ``(a0 - u) lag_pos`` (see ``__init__``).
        Added where the exact speed ``v0 + u r + (a0 - u) tau (1 - e^{-r/tau})`` stays
        positive through the step (not clipped at the end; for ``a0 < 0 < u`` also at its
        interior minimum, where ``a(r) = 0``). The other lagged reduced-model rows (the truck
        stops, or stands and the lagged acceleration turns positive) are returned as
        ``stops`` for :func:`_lagged_substeps`. Full-model rows are first order anyway (their
        ``f1``, ``f2`` are held over the step) and get neither.
        """
        tau = self.lag_tau
        lagged = (tau > 0) & ~self.full
        ok = lagged & (v0 + a_mean * dt > 0) & (v_end > 0)
        dip = ok & (a0 < 0) & (u > 0)
        if dip.any():
            with np.errstate(divide="ignore", invalid="ignore"):
                r = np.where(dip, tau * np.log(np.where(dip, (u - a0) / np.where(dip, u, 1.0), 1.0)), 0.0)
                v_min = v0 + u * r + (a0 - u) * tau * (-np.expm1(-r / np.where(tau > 0, tau, 1.0)))
            ok &= ~dip | ((r >= dt) | (v_min > 0))
        # standing still with a <= 0 all through the step (a0 <= 0, u <= 0) is exact already
        stops = lagged & ~ok & ~((v0 == 0) & (a0 <= 0) & (u <= 0))
        return np.where(ok, (a0 - u) * self.lag_pos, 0.0), stops

    def _measured_commands(self, k: int, t: float, v, h_r, v1_r, seen, h_c, v1_c, have_c, v_pcc, u_ff):
        """ACC, CCC, nominal and filtered commands computed from the measured state ``x + n``.

        ``|n_h| <= e_h``, ``|n_v| <= e_v``, ``|n_v1| <= e_v1`` (:class:`MeasurementSpec`): the
        radar's (ACC) and the V2X (CCC) errors on ``h`` and ``v1`` are independent, the speed
        error ``n_v`` is shared by the laws (the truck knows one speed). The saturation
        ``eq:adeslimits`` is the actuator's limit: it acts at the true speed of the sample
        (docs/implementation.md: ``c = sat_{v_p}(u(measured state))``). A sensor without a
        target (radar out of range, no V2X packet) has no error to add.

        Modes per row: ``uniform`` draws every error uniformly in its interval at each
        controller sample; ``sequence`` takes the scheduled corner; ``worst`` takes, per
        sample, the corner that maximises the applied command ``sat(min(u_ACC, u_CCC,
        u_nom))`` (eq:safetyfilter): for each sign of ``n_v`` the (h, v1) corner maximising
        ``u_ACC`` and, independently, ``u_CCC`` (the minimum and the saturation are monotone,
        so this maximises the filtered command for that ``n_v``), then the better ``n_v``.
        """
        cfg, n = self.config, self.n
        params, limits, v_max = cfg.ccc, cfg.limits, self.f["v_max"]
        e_h, e_v, e_v1 = self.e_h, self.e_v, self.e_v1

        def commands(nh_r, n1_r, nh_c, n1_c, nv):
            vm = v + nv
            u_both = ccc_command(
                params,
                np.concatenate((np.where(seen, h_r + nh_r, H_NO_TARGET), np.where(have_c, h_c + nh_c, H_NO_TARGET))),
                np.concatenate((vm, vm)),
                np.concatenate((np.where(seen, v1_r + n1_r, v_max), np.where(have_c, v1_c + n1_c, v_max))),
            )
            u_acc = np.where(self.radar_on, u_both[:n], np.inf)
            u_ccc = np.where(have_c, u_both[n:], np.inf)
            u_pcc = self.pcc_gain * (v_pcc - vm) + u_ff  # eq:nominalcontroller on the measured v
            u, act = safety_filter(u_acc, u_ccc, u_pcc, v, limits)  # eq:safetyfilter, sat at the true v
            return u_acc, u_ccc, u_pcc, u, act

        zero = np.zeros(n)
        nh_r, n1_r, nh_c, n1_c, nv = zero, zero, zero, zero, zero
        if self.meas_uniform.any():
            kk = np.full(n, k, dtype=np.int64)
            uni = self.meas_uniform

            def draw(bound, channel):
                return np.where(uni, bound * (2.0 * _uniform(self.seed, kk, channel) - 1.0), 0.0)

            nh_r, n1_r = draw(e_h, _CH_ERR_RADAR_H), draw(e_v1, _CH_ERR_RADAR_V1)
            nh_c, n1_c = draw(e_h, _CH_ERR_V2X_H), draw(e_v1, _CH_ERR_V2X_V1)
            nv = draw(e_v, _CH_ERR_V)
        if self.meas_seq.any():
            seq = self.meas_seq
            sh, sv, s1 = self.corner_h.at(t), self.corner_v.at(t), self.corner_v1.at(t)
            nh_r = nh_c = np.where(seq, sh * e_h, nh_r)
            n1_r = n1_c = np.where(seq, s1 * e_v1, n1_r)
            nv = np.where(seq, sv * e_v, nv)
        out = commands(nh_r, n1_r, nh_c, n1_c, nv)
        if not self.meas_worst.any():
            return out
        best = None
        corners = [(sh, s1) for sh in (-1.0, 1.0) for s1 in (-1.0, 1.0)]
        for sv in (-1.0, 1.0):
            vm = v + sv * e_v
            hh = np.concatenate([np.where(seen, h_r + sh * e_h, H_NO_TARGET) for sh, _ in corners]
                                + [np.where(have_c, h_c + sh * e_h, H_NO_TARGET) for sh, _ in corners])
            vv1 = np.concatenate([np.where(seen, v1_r + s1 * e_v1, v_max) for _, s1 in corners]
                                 + [np.where(have_c, v1_c + s1 * e_v1, v_max) for _, s1 in corners])
            u_all = ccc_command(params, hh, np.tile(vm, 2 * len(corners)), vv1).reshape(2, len(corners), n)
            u_acc = np.where(self.radar_on, u_all[0].max(axis=0), np.inf)
            u_ccc = np.where(have_c, u_all[1].max(axis=0), np.inf)
            u_pcc = self.pcc_gain * (v_pcc - vm) + u_ff
            u, act = safety_filter(u_acc, u_ccc, u_pcc, v, limits)
            cand = (u_acc, u_ccc, u_pcc, u, act)
            if best is None:
                best = cand
            else:
                better = cand[3] > best[3]
                best = tuple(np.where(better, x, y) for x, y in zip(cand, best))
        w = self.meas_worst
        return tuple(np.where(w, x, y) for x, y in zip(best, out))

    def run(self) -> SimulationResult:
        cfg, f, dt, n, rows = self.config, self.f, self.dt, self.n, self.rows
        # parameter objects cache their own hash (controllers._validate.cached_field_hash)
        params, limits, vehicle = cfg.ccc, cfg.limits, cfg.vehicle
        rho_fn = cfg.rho
        v_max = f["v_max"]

        s = np.array([sc.initial.s for sc in self.scs], dtype=np.float64)
        v = np.array([sc.initial.v for sc in self.scs], dtype=np.float64)
        v = np.where(v < _V_STOP, 0.0, v)
        s1 = s + np.array([sc.initial.h for sc in self.scs])
        v1 = np.array([sc.initial.v1 for sc in self.scs], dtype=np.float64)
        w = np.zeros(n)
        a_act = np.zeros(n)  # actuator state (lag)
        m = self.m
        any_present = False
        if m:
            present = np.zeros((n, m), dtype=bool)
            gone = np.zeros((n, m), dtype=bool)
            s_n = np.zeros((n, m))
            v_n = np.zeros((n, m))
            # steps at which some cut-in happens or ends (cheap test in the loop)
            with np.errstate(invalid="ignore"):
                k_in = np.ceil((self.c_t - _T_EPS) / dt)
                k_out = np.ceil((self.c_out - _T_EPS) / dt)
            events = set(int(x) for x in np.concatenate((k_in.ravel(), k_out.ravel())) if np.isfinite(x))
            cid = np.zeros(n, dtype=np.int64)
        else:
            cid = None
        if not self.v2x_ideal:
            L = int(self.v2x_lat.max()) + 1
            buf_s = np.zeros((n, L))
            buf_v = np.zeros((n, L))
            held_s = np.zeros(n)
            held_v = np.zeros(n)
            held_t = np.zeros(n)
            have = np.zeros(n, dtype=bool)
        hold = None  # zero-order hold of the controller outputs
        seg_ok = np.ones(n, dtype=bool)

        # Per-sample values go to chunk buffers (the full trace when recording every sample)
        # and are reduced to the summary a chunk at a time: fewer numpy calls per step.
        n_samples = self.n_max + 1
        full_rec = self.record and self.record_every == 1
        chunk = n_samples if full_rec else min(n_samples, 32 if self.stop_early else 256)
        names = TRACE_FIELDS if full_rec else _SUMMARY_FIELDS
        # buffers are (sample, scenario): a sample is one contiguous row write
        buf = {name: np.zeros((chunk, n), dtype=_DTYPES.get(name, np.float64)) for name in names}
        rec: dict[str, np.ndarray] = {}
        n_rec = self.n_max // self.record_every + 1
        if self.record and not full_rec:
            rec = {name: np.zeros((n, n_rec), dtype=_DTYPES.get(name, np.float64)) for name in TRACE_FIELDS}
            buf.update({name: np.zeros((chunk, n), dtype=_DTYPES.get(name, np.float64))
                        for name in TRACE_FIELDS if name not in buf})
        acc = _Summary(n, self.n_steps, dt)
        w_end = np.zeros(n)
        cols = list(buf.items())

        for k in range(n_samples):
            t = k * dt
            a1_cv = self.lead.at(t)
            # --- nCVs cut in / out ---------------------------------------------------------
            if m and k in events:
                appear = ~present & ~gone & (t + _T_EPS >= self.c_t)
                if appear.any():
                    ii, jj = np.nonzero(appear)
                    vc = self.c_v[ii, jj]
                    gap = np.where(self.c_is_margin[ii, jj],
                                   rho_fn(v[ii], vc) + self.c_gap[ii, jj], self.c_gap[ii, jj])
                    s_n[ii, jj] = s[ii] + gap
                    v_n[ii, jj] = vc
                    present |= appear
                leave = present & (t + _T_EPS >= self.c_out)
                if leave.any():
                    present &= ~leave
                    gone |= leave
                any_present = bool(present.any())
            h_cv = s1 - s
            if any_present:
                # the closest vehicle: the CV unless an nCV is strictly closer (the first of equals)
                h, v1c, a1c, new_cid = h_cv, v1, a1_cv, np.zeros(n, dtype=np.int64)
                for j in range(m):
                    hj = np.where(present[:, j], s_n[:, j] - s, np.inf)
                    closer = hj < h
                    if closer.any():
                        h = np.where(closer, hj, h)
                        v1c = np.where(closer, v_n[:, j], v1c)
                        a1c = np.where(closer, self.c_a[:, j], a1c)
                        new_cid = np.where(closer, j + 1, new_cid)
            else:
                h, v1c, a1c = h_cv, v1, a1_cv
                new_cid = 0 if m else None

            # --- barrier, domain, checked samples (module doc) ------------------------------
            rho = rho_fn(v, v1c)
            b = h - rho
            in_d = _in_domain(f, h, v, v1c, a1c, skip_v1=self.v1_inside, skip_a1=self.a1_inside)
            if k == 0:
                seg_ok = (b >= -_START_TOL) & in_d
            elif m and (any_present or np.any(cid)):
                jump = new_cid != cid
                seg_ok = np.where(jump, (b >= -_START_TOL) & in_d, seg_ok & in_d)
            else:
                seg_ok = seg_ok & in_d
            if m:
                cid = new_cid if isinstance(new_cid, np.ndarray) else np.zeros(n, dtype=np.int64)

            # --- sensors ---------------------------------------------------------------------
            if not self.v2x_ideal:
                buf_s[:, k % L] = s1
                buf_v[:, k % L] = v1
                g = k - self.v2x_lat
                gen = (g >= 0) & (g % self.v2x_period == 0) & self.v2x_on
                gc = np.maximum(g, 0)
                if self.v2x_lossy:
                    gen &= _uniform(self.seed, gc, _CH_LOSS) >= self.v2x_loss
                if gen.any():
                    idx = gc % L
                    ps = buf_s[rows, idx]
                    pv = buf_v[rows, idx]
                    if self.v2x_noise_h:
                        ps = ps + self.v2x_nh * _normal(self.seed, gc, _CH_V2X_H)
                    if self.v2x_noise_v:
                        pv = pv + self.v2x_nv * _normal(self.seed, gc, _CH_V2X_V)
                    held_s = np.where(gen, ps, held_s)
                    held_v = np.where(gen, pv, held_v)
                    held_t = np.where(gen, gc * dt, held_t)
                    have = have | gen

            if self.all_every_step or hold is None or bool(np.any(k % self.ratio == 0)):
                # radar: the closest vehicle
                h_r, v1_r = h, v1c
                if self.radar_noise:
                    kk = np.full(n, k, dtype=np.int64)
                    h_r = h + self.radar_nh * _normal(self.seed, kk, _CH_RADAR_H)
                    v1_r = v1c + self.radar_nv * _normal(self.seed, kk, _CH_RADAR_V)
                seen = self.radar_on & (h <= self.radar_range) if self.radar_limited else self.radar_on
                # V2X: the CV
                if self.v2x_ideal:
                    have_c = self.v2x_on
                    h_c, v1_c = h_cv, v1
                else:
                    have_c = have
                    h_c = held_s - s + np.where(self.v2x_extrap, held_v * (t - held_t), 0.0)
                    v1_c = held_v
                # ACC and CCC are the same law (eq:safecontroller) on radar / V2X data
                if self.any_meas:  # bounded measurement errors: the command from x + n
                    v_pcc = self.profile.at(s)
                    u_acc, u_ccc, u_pcc, u_new, act_new = self._measured_commands(
                        k, t, v, h_r, v1_r, seen, h_c, v1_c, have_c, v_pcc, self.u_ff.at(t))
                elif self.same_target and not any_present:  # both see the CV exactly
                    u_acc = u_ccc = ccc_command(params, h, v, v1)
                else:  # one call on the stacked inputs
                    u_both = ccc_command(
                        params,
                        np.concatenate((np.where(seen, h_r, H_NO_TARGET), np.where(have_c, h_c, H_NO_TARGET))),
                        np.concatenate((v, v)),
                        np.concatenate((np.where(seen, v1_r, v_max), np.where(have_c, v1_c, v_max))),
                    )
                    u_acc = np.where(self.radar_on, u_both[:n], np.inf)
                    u_ccc = np.where(have_c, u_both[n:], np.inf)
                if not self.any_meas:
                    # nominal: eq:nominalcontroller alpha_cc (v_PCC(s) - v) (as controllers.pcc_law,
                    # with a per-scenario gain), or the adversarial stand-in's command
                    v_pcc = self.profile.at(s)
                    u_pcc = self.pcc_gain * (v_pcc - v) + self.u_ff.at(t)
                    u_new, act_new = safety_filter(u_acc, u_ccc, u_pcc, v, limits)  # eq:safetyfilter
                new = (u_acc, u_ccc, u_pcc, u_new, act_new, h_r, seen, h_c, v1_c, have_c, v_pcc)
                if hold is None or self.all_every_step:
                    hold = new
                else:
                    mask = (k % self.ratio) == 0
                    hold = tuple(np.where(mask, x, y) for x, y in zip(new, hold))
            u_h, act_h = hold[3], hold[4]
            if k == 0 and self.any_lag_from_command:
                # lag_start = "command": the actuator starts at the first applied command,
                # a(0) = c(0), as the robust certificate assumes
                a_act = np.where(self.lag_from_command, u_h, a_act)

            # --- store the sample ----------------------------------------------------------
            c = k % chunk
            sample = {"b": b, "checked": seg_ok, "in_domain": in_d, "active": act_h, "h": h,
                      "v": v, "v1": v1c}
            if self.record:
                sample.update({
                    "s": s, "a1": a1c, "rho": rho, "w": w, "u": u_h,
                    "u_acc": hold[0], "u_ccc": hold[1], "u_pcc": hold[2],
                    "h_r": np.where(hold[6], hold[5], np.nan),
                    "h_c": np.where(hold[9], hold[7], np.nan),
                    "v1_c": np.where(hold[9], hold[8], np.nan),
                    "v_pcc": np.where(self.is_pcc, hold[10], np.nan),
                })
            for name, arr_ in cols:
                arr_[c] = sample[name]
            if c == chunk - 1 or k == self.n_max:
                k0 = k - c
                acc.reduce(buf, k0, c + 1)
                if rec:
                    ks = np.arange(k0, k + 1)
                    sel = ks % self.record_every == 0
                    for name in TRACE_FIELDS:
                        rec[name][:, ks[sel] // self.record_every] = buf[name][: c + 1][sel].T
                if self.stop_early and k < self.n_max:
                    alive = seg_ok & (k < self.n_steps)
                    if m:  # a cut-in or cut-out may start a new checked stretch
                        pending = present | (~gone & np.isfinite(self.c_t))
                        alive |= pending.any(axis=1) & (k < self.n_steps)
                    if np.all((acc.min_b < -self.tol) | ~alive):
                        acc.truncated = True
                        break

            if not acc.uniform:  # the energy at each scenario's own end
                w_end = np.where(k == self.n_steps, w, w_end)
            if k == self.n_max:
                break
            # --- truck ---------------------------------------------------------------------------
            if self.any_lag:
                a_start = a_act
                a_des = u_h + (a_act - u_h) * self.lag_avg
                a_act = u_h + (a_act - u_h) * self.lag_decay
            else:
                a_des = u_h
            phi = self.grade.at(s) if self.any_grade else 0.0
            if self.any_full:
                # low-level controller: compensate f1, f2 with the grade estimate, within the
                # actuator limits (eq:vehiclemodel2)
                u_hat = saturate(a_des + f1(phi + self.grade_error, vehicle) + f2(v, vehicle), v, limits)
                vdot = np.where(self.full, u_hat - f1(phi, vehicle) - f2(v, vehicle), a_des)
            else:
                vdot = a_des
            v_new, ds = _clipped_step(v, vdot, dt, 0.0, np.inf)  # no reversing
            if self.any_lag:
                corr, stops = self._lag_position(v, v_new, vdot, a_start, u_h, dt)
                ds = ds + corr
                if stops.any():  # the truck stops (or starts) within a lagged step: sub-steps
                    i = np.nonzero(stops)[0]
                    v_i, ds_i = _lagged_substeps(v[i], a_start[i], u_h[i], self.lag_tau[i], dt)
                    v_new = v_new.copy()
                    ds = ds.copy()
                    v_new[i], ds[i] = v_i, ds_i
            v_new = np.where(v_new < _V_STOP, 0.0, v_new)
            # eq:energy with eq:drivetorque_from_accel: w += u_dr * ds, u_dr at the midpoint
            if not self.stop_early:  # (the falsifier's inner loop does not need it)
                w = w + drive_input((v_new - v) * (1.0 / dt), 0.5 * (v + v_new), phi, vehicle) * ds
            s = s + ds
            v = v_new
            # --- preceding vehicles -------------------------------------------------------------
            v1, ds1 = _clipped_step(v1, a1_cv, dt, self.v1_lo, self.v1_hi)
            s1 = s1 + ds1
            if any_present:
                vn_new, dsn = _clipped_step(v_n, self.c_a, dt, self.v1_lo[:, None], self.v1_hi[:, None])
                v_n = np.where(present, vn_new, v_n)
                s_n = np.where(present, s_n + dsn, s_n)

        trace = None
        if self.record:
            if full_rec:
                rec = {name: np.ascontiguousarray(x.T) for name, x in buf.items()}
            trace = Trace(t=np.arange(n_rec) * self.record_every * dt, data=rec)
        return acc.result(dt=dt, tol=self.tol, energy=w if acc.uniform else w_end, trace=trace)


#: sub-steps of a lagged step in which the truck stops or starts (:func:`_lagged_substeps`)
_LAG_SUBSTEPS = 64


def _lagged_substeps(v0: np.ndarray, a0: np.ndarray, u: np.ndarray, tau: np.ndarray,
                     dt: float) -> tuple[np.ndarray, np.ndarray]:
    """One lagged reduced-model step of rows that stop or start in it: ``(v_end, ds)``.

    The step is cut into ``_LAG_SUBSTEPS`` sub-steps, each moved exactly as in the main loop
    (mean acceleration plus the lag's position term) when the speed stays positive, and at
    the sub-step's mean acceleration with the stop (``v >= 0``, no reversing) otherwise. Only
    the sub-step in which the truck stops or starts is approximate: its distance is off by at
    most ``|a| h^2`` and its end speed by ``|a'| h^2`` with ``h = dt/_LAG_SUBSTEPS`` (for
    ``dt = 0.05`` s, 3 m/s^2 and ``tau = 0.1`` s: below 2e-6 m and 4e-5 m/s per stop).
    """
    h = dt / _LAG_SUBSTEPS
    em1 = np.expm1(-h / tau)
    decay = 1.0 + em1
    avg = -tau / h * em1
    pos = tau * (h * (2.0 + em1) / 2.0 + tau * em1)
    v, a, ds = v0.copy(), a0.copy(), np.zeros_like(v0)
    for _ in range(_LAG_SUBSTEPS):
        a_mean = u + (a - u) * avg
        v_free = v + a_mean * h
        v_end, d = _clipped_step(v, a_mean, h, 0.0, np.inf)
        # exact where the truck moves all through the sub-step (from a stop only if a >= 0 throughout)
        free = (v_free > 0) & ((v > 0) | ((a >= 0) & (u >= 0)))
        ds = ds + np.where(free, d + (a - u) * pos, d)
        v = np.where(v_end < _V_STOP, 0.0, v_end)
        a = u + (a - u) * decay
    return v, ds


_DTYPES = {"active": np.int8, "in_domain": np.bool_, "checked": np.bool_}
_SUMMARY_FIELDS = ("b", "checked", "in_domain", "active", "h", "v", "v1")


class _Summary:
    """Accumulates the per-scenario summary from chunks of samples."""

    def __init__(self, n: int, n_steps: np.ndarray, dt: float):
        self.n, self.n_steps, self.dt = n, n_steps, dt
        self.rows = np.arange(n)
        self.min_b = np.full(n, np.inf)
        self.t_min = np.full(n, np.nan)
        self.h_min = np.full(n, np.nan)
        self.v_min = np.full(n, np.nan)
        self.v1_min = np.full(n, np.nan)
        self.act_min = np.full(n, -1, dtype=np.int8)
        self.min_b_all = np.full(n, np.inf)
        self.left = np.zeros(n, dtype=bool)
        self.cnt_in = np.zeros(n, dtype=np.int64)
        self.cnt_chk = np.zeros(n, dtype=np.int64)
        self.cnt_act = np.zeros((n, 3), dtype=np.int64)
        self.uniform = bool(np.all(n_steps == n_steps.max()))
        self.truncated = False

    def reduce(self, buf: dict[str, np.ndarray], k0: int, length: int) -> None:
        # (scenario, sample) views of the (sample, scenario) buffers
        b = buf["b"][:length].T
        chk = buf["checked"][:length].T
        in_d = buf["in_domain"][:length].T
        act = buf["active"][:length].T
        if self.uniform:
            valid = np.ones((1, length), dtype=bool)
        else:
            valid = (k0 + np.arange(length))[None, :] <= self.n_steps[:, None]
        chk = chk & valid
        bc = np.where(chk, b, np.inf)
        j = np.argmin(bc, axis=1)
        r = self.rows
        val = bc[r, j]
        better = val < self.min_b
        if better.any():
            self.min_b = np.where(better, val, self.min_b)
            self.t_min = np.where(better, (k0 + j) * self.dt, self.t_min)
            self.h_min = np.where(better, buf["h"][j, r], self.h_min)
            self.v_min = np.where(better, buf["v"][j, r], self.v_min)
            self.v1_min = np.where(better, buf["v1"][j, r], self.v1_min)
            self.act_min = np.where(better, act[r, j], self.act_min).astype(np.int8)
        self.min_b_all = np.minimum(self.min_b_all, np.where(valid, b, np.inf).min(axis=1))
        self.left |= np.any(~in_d & valid, axis=1)
        self.cnt_in += np.sum(in_d & valid, axis=1)
        self.cnt_chk += np.sum(chk, axis=1)
        for code in range(3):
            self.cnt_act[:, code] += np.sum((act == code) & valid, axis=1)

    def result(self, *, dt: float, tol: np.ndarray, energy: np.ndarray, trace) -> SimulationResult:
        samples = (self.n_steps + 1).astype(np.float64)
        return SimulationResult(
            dt=dt,
            steps=self.n_steps.copy(),
            tol=tol,
            min_b=self.min_b,
            t_min_b=self.t_min,
            h_min_b=self.h_min,
            v_min_b=self.v_min,
            v1_min_b=self.v1_min,
            active_min_b=self.act_min,
            min_b_all=self.min_b_all,
            violated=self.min_b < -tol,
            left_domain=self.left,
            fraction_in_domain=self.cnt_in / samples,
            fraction_checked=self.cnt_chk / samples,
            energy=energy,
            active_share=self.cnt_act / samples[:, None],
            truncated=self.truncated,
            trace=trace,
        )


# ---------------------------------------------------------------------------------------
# the plain per-step loop (benchmark baseline, cross-check)
# ---------------------------------------------------------------------------------------
def simulate_loop(config, scenario: Scenario) -> dict[str, object]:
    """Simulate one scenario with a plain Python loop, one truck and one step at a time.

    The same reduced model as :func:`simulate` (``vdot = u``, exact motion within a step,
    no reversing, speed caps, cut-ins, zero-order hold every ``dt_c``), with IDEAL sensors
    only; the controller laws are the same :mod:`controllers` functions, called on scalars.

    Returns
    -------
    dict
        ``{"t", "h", "v", "v1", "u", "active", "b", "w": lists of floats/ints, "min_b": float,
        "violated": bool}`` with ``min_b`` over the checked samples (see the module doc).

    Raises
    ------
    ScenarioError
        If the scenario needs what this loop does not model (lag, full model, sensor
        imperfections, grade).
    """
    sc = scenario
    im = sc.implementation
    if (im.lag or im.model is not TruckModel.REDUCED or im.grade_s or not sc.radar.ideal
            or not (sc.v2x.ideal or not sc.v2x.enabled) or not sc.measurement.zero):
        raise ScenarioError(
            "simulate_loop: models the ideal reduced truck only (no lag, model = 'reduced', "
            "flat road, exact radar and V2X, no measurement errors); use simulate() for this scenario"
        )
    f = _floats(config)
    params, limits, rho_fn, vehicle = config.ccc, config.limits, config.rho, config.vehicle
    dt = sc.dt
    n_steps = sc.n_steps
    ratio = sc.controller_ratio
    tol = sc.check.tol
    lo, hi = sc.lead.v1_min, sc.lead.v1_max

    def step(v0: float, a: float, lo_: float, hi_: float) -> tuple[float, float]:
        v_end = min(max(v0 + a * dt, lo_), hi_)
        tau = dt if a == 0 else min(max((v_end - v0) / a, 0.0), dt)
        return v_end, v0 * tau + 0.5 * a * tau * tau + v_end * (dt - tau)

    ends = list(np.cumsum([g.duration for g in sc.lead.segments]))

    def lead_a(t: float) -> float:
        for e, g in zip(ends, sc.lead.segments):
            if t + _T_EPS < e:
                return g.a1
        return 0.0

    nom = sc.nominal
    if nom.kind is NominalKind.PCC:
        from controllers.pcc_law import pcc_command

        profile = nom.profile()
        gain = f["alpha_cc"] if nom.alpha_cc is None else nom.alpha_cc

        def nominal(t: float, s_: float, v_: float) -> float:
            return float(pcc_command(profile(s_), v_, gain))
    elif nom.kind is NominalKind.SCHEDULE:
        sends = list(np.cumsum([g.duration for g in nom.segments]))

        def nominal(t: float, s_: float, v_: float) -> float:
            for e, g in zip(sends, nom.segments):
                if t + _T_EPS < e:
                    return g.u
            return nom.segments[-1].u
    else:
        const = FULL_THROTTLE if nom.kind is NominalKind.FULL_THROTTLE else nom.u

        def nominal(t: float, s_: float, v_: float) -> float:
            return const

    s, v = sc.initial.s, sc.initial.v
    v = 0.0 if v < _V_STOP else v
    s1, v1 = s + sc.initial.h, sc.initial.v1
    w = 0.0
    state = {j: "waiting" for j in range(len(sc.cut_ins))}
    pos: dict[int, list[float]] = {}  # present nCVs: cut-in index -> [s, v]
    out: dict[str, list] = {k: [] for k in ("t", "h", "v", "v1", "u", "active", "b", "w")}
    min_b = math.inf
    seg_ok = True
    prev_cid = 0
    u = 0.0
    act = 2
    for k in range(n_steps + 1):
        t = k * dt
        a1 = lead_a(t)
        for j, c in enumerate(sc.cut_ins):
            if state[j] == "waiting" and t + _T_EPS >= c.t:
                gap = float(rho_fn(v, c.v)) + c.margin if c.margin is not None else c.gap
                pos[j] = [s + gap, c.v]
                state[j] = "present"
            if state[j] == "present" and c.t_out is not None and t + _T_EPS >= c.t_out:
                state[j] = "gone"
                del pos[j]
        h, v1c, a1c, cid = s1 - s, v1, a1, 0
        best = math.inf
        for j, (sj, vj) in sorted(pos.items()):
            if sj - s < best:
                best, jbest = sj - s, j
        if best < h:
            h, v1c, a1c, cid = best, pos[jbest][1], sc.cut_ins[jbest].a, jbest + 1
        b = h - float(rho_fn(v, v1c))
        in_d = bool(_in_domain(f, np.float64(h), np.float64(v), np.float64(v1c), np.float64(a1c)))
        if k == 0 or cid != prev_cid:
            seg_ok = b >= -_START_TOL and in_d
        else:
            seg_ok = seg_ok and in_d
        prev_cid = cid
        if seg_ok:
            min_b = min(min_b, b)
        if k % ratio == 0:
            u_acc = float(ccc_command(params, h, v, v1c)) if sc.radar.enabled else math.inf
            u_ccc = float(ccc_command(params, s1 - s, v, v1)) if sc.v2x.enabled else math.inf
            u_pcc = nominal(t, s, v)
            uu, aa = safety_filter(u_acc, u_ccc, u_pcc, v, limits)
            u, act = float(uu), int(aa)
        for key, val in (("t", t), ("h", h), ("v", v), ("v1", v1c), ("u", u), ("active", act),
                         ("b", b), ("w", w)):
            out[key].append(val)
        if k == n_steps:
            break
        v_new, ds = step(v, u, 0.0, math.inf)
        v_new = 0.0 if v_new < _V_STOP else v_new
        w += float(drive_input((v_new - v) / dt, 0.5 * (v + v_new), 0.0, vehicle)) * ds
        s += ds
        v = v_new
        v1, ds1 = step(v1, a1, lo, hi)
        s1 += ds1
        for j in pos:
            vj_new, dsj = step(pos[j][1], sc.cut_ins[j].a, lo, hi)
            pos[j] = [pos[j][0] + dsj, vj_new]
    out["min_b"] = min_b
    out["violated"] = min_b < -tol
    return out
