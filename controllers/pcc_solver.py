"""The optimal-in-energy speed profile of ``eq:PCCoptimization`` by sequential convexification.

Transcription (spatial domain, docs/pcc.md#how-it-is-solved). With kinetic energy per unit mass
``E = v^2/2`` [m^2/s^2 = J/kg], ``dE/ds = v dv/ds`` turns ``eq:PCCoptimization_vehicle`` into
the *linear* ODE

    dE/ds = u_dr + u_br - f1(phi(s)) - c E,      c = 2 k_air / m_eff,

``f1(phi) = (m g / m_eff)(sin phi + gamma_r cos phi)`` (``eq:vehiclemodel``). On the route
points ``s_0 < ... < s_N`` (``ds_i = s_{i+1} - s_i``) the unknowns are ``E_i`` at the
nodes and ``u_dr,i``, ``u_br,i`` constant on each interval ``[s_i, s_{i+1})``
(``E_mid,i = (E_i + E_{i+1})/2``):

* dynamics, trapezoidal rule on the drift (second order)::

      (E_{i+1} - E_i)/ds_i = u_dr,i + u_br,i - (f1_i + f1_{i+1})/2 - c E_mid,i

* ``0 <= u_dr,i <= u_dr_max``, ``-u_br_max <= u_br,i <= 0`` (``eq:acclimit``, ``eq:breaklimit``);
* power at the interval's mean kinetic energy: ``u_dr,i <= g(E_mid,i)``,
  ``g(E) = P / (m_eff sqrt(2E))`` (``eq:acclimit``);
* ``E_lo,i <= E_i <= E_hi,i`` from ``v_min <= v <= v_max(s)`` (``eq:speedlimit``, ``v_min > 0``),
  ``E_0 = v0^2/2``, ``E_N = vf^2/2``;
* travel time, trapezoidal rule: ``T = sum_i ds_i (1/v_i + 1/v_{i+1})/2 <= t_max``;
  ``1/v = (2E)^(-1/2)`` is convex (one 3-d power cone per node: ``2 E_i tau_i^2 >= 1``);
* cost ``J = sum_i ds_i u_dr,i`` [J/kg] (``eq:energy`` in the spatial domain).

``u_dr u_br = 0`` (``eq:PCCoptimization_udrubr``) is dropped: driving and braking together
only adds cost, so an optimum never uses both; the solver output is checked for it
(``PCCSolution.overlap_max``) and solver-noise overlap is cancelled (same net input).

Only the power limit is non-convex (``g`` is *convex*, so ``u_dr <= g(E)`` is the hypograph
of a convex function). Its tangent lines lie below ``g``: replacing ``g`` by the tangent at
the previous iterate is an inner (conservative) approximation, every iterate is feasible
for the discretised problem, and the cost never increases (the previous iterate is
feasible for the next subproblem). Each subproblem is a conic program solved by Clarabel,
built once per route: either modelled in cvxpy with the tangent data as DPP parameters, or
(default, faster) assembled directly with scipy.sparse; re-solves only update numbers
(``DefaultSolver.update``, no new setup). An interior-point method gains nothing from a
primal warm start, so instead the first tangents are taken at a physically sensible guess
(forward/backward pass, :meth:`PCCProblem.initial_guess`), and the iteration stops on a
first-order test (power-line multipliers times the tangent error at the new point), which
saves the confirming solve: 2-3 conic solves per budget on the bundled routes.

Infeasibility: the chord of ``g`` over ``[E_lo, E_hi]`` lies *above* ``g`` there, so it
gives a convex relaxation; its minimum travel time is a lower bound on every feasible
``t_max``. If it exceeds ``t_max``, no profile exists (up to the conic solver's tolerance).
"""

from __future__ import annotations

import enum
import math
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .errors import ConfigError, SolverError
from .route import DEFAULT_SLOPE_WINDOW, Route
from .vehicle import VehicleParams

__all__ = ["PCCStatus", "PCCSolution", "PCCProblem", "solve_pcc", "write_profile_csv",
           "power_tangent", "power_chord", "OVERLAP_TOL", "FEAS_TOL"]

#: Largest ``u_dr * |u_br|`` [m^2/s^4] accepted as "no overlap" (solver noise).
OVERLAP_TOL = 1e-6
#: Relative margin by which the relaxation's minimum time must exceed ``t_max`` for an
#: infeasibility proof (absorbs the conic solver's tolerance).
PROOF_MARGIN = 1e-6
#: Relative constraint violation accepted from the conic solver (bounds, budget).
FEAS_TOL = 1e-7
_CLARABEL = {"tol_gap_rel": 1e-8, "tol_gap_abs": 1e-8, "tol_feas": 1e-8}


class PCCStatus(enum.Enum):
    """Outcome of :func:`solve_pcc`."""

    OPTIMAL = "optimal"          #: a feasible (locally) optimal profile
    INFEASIBLE = "infeasible"    #: proven: no profile meets the constraints
    UNDECIDED = "undecided"      #: no feasible profile found, infeasibility not proven


@dataclass(frozen=True, kw_only=True, eq=False)
class PCCSolution:
    """Result of :func:`solve_pcc`.

    Attributes
    ----------
    feasible : bool
        True when ``v, u_dr, u_br`` satisfy every constraint of the transcription.
    s : numpy.ndarray
        Route points [m] (``N + 1``).
    v : numpy.ndarray
        Optimal speed ``v_PCC(s_i)`` [m/s] (``N + 1``). For an infeasible budget: the
        fastest profile found, or empty when none satisfies the speed limits.
    u_dr, u_br : numpy.ndarray
        Scaled driving / braking torque [m/s^2] on each interval ``[s_i, s_{i+1})`` (``N``).
    energy : float
        ``J = sum ds_i u_dr,i`` [J/kg] (``eq:energy``); ``nan`` without a profile.
    travel_time : float
        Trapezoidal ``sum ds_i (1/v_i + 1/v_{i+1})/2`` [s]; ``nan`` without a profile.
    t_max : float
        The travel-time budget ``t_bar_f`` [s].
    iterations : int
        Convex subproblems solved (all phases).
    overlap_max : float
        ``max_i u_dr,i |u_br,i|`` [m^2/s^4] of the solver output, before cancelling.
    message : str
        One sentence for the user (for infeasible budgets: the proof and the least
        feasible ``t_max``).
    status : PCCStatus
        Optimal / infeasible (proven) / undecided.
    t_min : float or None
        Least travel time found (achievable) [s], when it was computed.
    t_min_lower : float or None
        Proven lower bound on the travel time (chord relaxation) [s], when computed.
    history : tuple of float
        Cost after each energy subproblem [J/kg] (non-increasing).
    solve_seconds : float
        Wall time of the solve [s].
    """

    feasible: bool
    s: np.ndarray
    v: np.ndarray
    u_dr: np.ndarray
    u_br: np.ndarray
    energy: float
    travel_time: float
    t_max: float
    iterations: int
    overlap_max: float
    message: str
    status: PCCStatus = PCCStatus.OPTIMAL
    t_min: float | None = None
    t_min_lower: float | None = None
    history: tuple[float, ...] = ()
    solve_seconds: float = 0.0

    def v_pcc(self, s: float | np.ndarray) -> float | np.ndarray:
        """``v_PCC(s)`` by linear interpolation (``eq:nominalcontroller``) [m/s].

        The same profile as ``controllers.pcc_law.PiecewiseLinearProfile(s=sol.s, v=sol.v)``.
        """
        if self.v.size == 0:
            raise SolverError(f"no speed profile to interpolate: {self.message}")
        return np.interp(s, self.s, self.v)


def write_profile_csv(solution: PCCSolution, path: str | Path) -> Path:
    """Write ``s, v, u_dr, u_br`` (one row per route point) with '#' comment lines.

    ``u_dr``/``u_br`` on row ``i`` hold on ``[s_i, s_{i+1})``; the last row repeats the last
    interval's values. Units: s [m], v [m/s], u_dr and u_br [m/s^2].
    """
    if solution.v.size == 0:
        raise SolverError(f"no speed profile to write: {solution.message}")
    path = Path(path)
    u_dr = np.append(solution.u_dr, solution.u_dr[-1])
    u_br = np.append(solution.u_br, solution.u_br[-1])
    lines = [
        "# optimal-in-energy speed profile (eq:PCCoptimization), cbfcert pcc",
        f"# status = {solution.status.value}, energy = {solution.energy:.6f} J/kg, "
        f"travel_time = {solution.travel_time:.4f} s, t_max = {solution.t_max:.4f} s",
        "# units: s [m], v [m/s], u_dr [m/s^2], u_br [m/s^2]; u on row i holds on [s_i, s_i+1)",
        "s,v,u_dr,u_br",
    ]
    lines += [f"{a:.6g},{b:.9g},{c:.9g},{d:.9g}"
              for a, b, c, d in zip(solution.s, solution.v, u_dr, u_br)]
    from .files import atomic_write_text

    atomic_write_text(path, "\n".join(lines) + "\n")
    return path


def _opt_limit(value: object, name: str, meaning: str) -> float | None:
    if value is None:
        return None
    x = float(value)
    if math.isinf(x) and x > 0:
        return None
    if not (math.isfinite(x) and x > 0):
        raise ConfigError(f"{name} = {value}: must be > 0 or None for no limit ({meaning})")
    return x


def _positive(value: object, name: str, meaning: str) -> float:
    try:
        x = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise ConfigError(f"{name} = {value!r}: must be a number ({meaning})") from None
    if not (math.isfinite(x) and x > 0):
        raise ConfigError(f"{name} = {value}: must be a finite number > 0 ({meaning})")
    return x


def power_tangent(p: float, E: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Tangent ``a + b E`` of ``g(E) = p/sqrt(2E)`` at ``E`` (``p = P/m_eff``).

    ``g`` is convex, so the tangent lies below it for every ``E > 0``: ``u_dr <= a + b E``
    implies the power limit (an inner approximation).
    """
    E = np.asarray(E, dtype=float)
    b = -p * (2.0 * E) ** -1.5  # g'(E)
    return p / np.sqrt(2.0 * E) - b * E, b


def power_chord(p: float, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Chord ``a + b E`` of ``g(E) = p/sqrt(2E)`` through ``lo`` and ``hi``.

    ``g`` is convex, so the chord lies above it on ``[lo, hi]``: ``u_dr <= a + b E`` there
    is a relaxation of the power limit. ``lo == hi`` gives the constant ``g(lo)``.
    """
    lo, hi = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
    glo, ghi = p / np.sqrt(2.0 * lo), p / np.sqrt(2.0 * hi)
    span = hi - lo
    b = np.where(span > 0, (ghi - glo) / np.where(span > 0, span, 1.0), 0.0)
    return glo - b * lo, b


@dataclass
class _Iterate:
    E: np.ndarray
    u_dr: np.ndarray
    history: list[float] = field(default_factory=list)
    iterations: int = 0


class PCCProblem:
    """The transcribed ``eq:PCCoptimization`` on one route, compiled once for many budgets.

    Parameters
    ----------
    route : Route
        Elevation and speed limits.
    vehicle : VehicleParams
        Truck parameters (``m``, ``m_eff``, ``gamma_r``, ``k_air``, ``g``).
    u_dr_max : float or None
        ``u_bar_dr`` [m/s^2] (``eq:acclimit``); ``None`` = no torque limit.
    u_br_max : float or None
        ``u_underbar_br`` [m/s^2], positive (``eq:breaklimit``); ``None`` = no limit.
    p_max : float or None
        ``P_bar`` [W]; ``None`` = no power limit (the problem is then convex).
    v0, vf : float
        Boundary speeds ``v(0)``, ``v(s_f)`` [m/s].
    v_min : float, optional
        Lower speed limit [m/s]; combined with the route's ``v_min`` column by ``max``.
        The spatial-domain model needs ``v >= v_min > 0`` everywhere.
    slope_window : float
        Elevation smoothing window [m] (:meth:`Route.grade`).
    backend : {"clarabel", "cvxpy"}
        How the conic subproblem is built (both solve it with Clarabel, same rows):
        ``"cvxpy"`` models it once with DPP parameters for the tangent data, budget and
        objective weights (re-solves re-stuff numbers, no recompilation; Clarabel's data
        is updated in place via cvxpy's ``warm_start``); ``"clarabel"`` (default) assembles
        the same conic program with scipy.sparse and patches the tangent coefficients in
        place (``DefaultSolver.update``). Same results; ``"clarabel"`` skips cvxpy's
        parametrised compilation, whose cost grows like ``N^2`` here (0.1 s at 1200
        intervals, 0.4 s at 1900), see ``tests/benchmarks/bench_pcc.py``.

    Raises
    ------
    ConfigError
        Bad limits, ``v_min <= 0`` somewhere, or boundary speeds outside the limits.
    """

    def __init__(self, route: Route, vehicle: VehicleParams, *, u_dr_max: object,
                 u_br_max: object, p_max: object, v0: object, vf: object,
                 v_min: object = None, slope_window: float = DEFAULT_SLOPE_WINDOW,
                 backend: str = "clarabel") -> None:
        self.route = route
        self.vehicle = vehicle
        self.u_dr_max = _opt_limit(u_dr_max, "u_dr_max", "maximum driving acceleration, m/s^2")
        self.u_br_max = _opt_limit(u_br_max, "u_br_max", "maximum braking deceleration, m/s^2")
        self.p_max = _opt_limit(p_max, "p_max", "powertrain power P, W")
        self.v0 = _positive(v0, "v0", "speed at s = 0, m/s")
        self.vf = _positive(vf, "vf", "speed at the end of the route, m/s")
        v_min_f = None if v_min is None else _positive(v_min, "v_min", "lower speed limit, m/s")

        s = np.asarray(route.s, dtype=float)
        self.s = s
        self.ds = np.diff(s)
        self.N = int(self.ds.size)
        m, m_eff = float(vehicle.mass), float(vehicle.effective_mass)
        g_acc, gamma_r = float(vehicle.gravity), float(vehicle.rolling_resistance)
        phi = route.slope(slope_window)
        self.f1 = (m * g_acc / m_eff) * (np.sin(phi) + gamma_r * np.cos(phi))  # eq:vehiclemodel
        self.f1_mid = 0.5 * (self.f1[:-1] + self.f1[1:])
        self.c = 2.0 * float(vehicle.air_drag) / m_eff
        self.p = None if self.p_max is None else self.p_max / m_eff  # P/m_eff [m^2/s^3]

        v_lo = np.asarray(route.v_min, dtype=float)
        if v_min_f is not None:
            v_lo = np.maximum(v_lo, v_min_f)
        v_hi = np.asarray(route.v_max, dtype=float)
        bad = np.flatnonzero(v_lo <= 0)
        if bad.size:
            i = int(bad[0])
            raise ConfigError(
                f"route {route.name!r}: v_min = {v_lo[i]} at s = {s[i]} m: must be > 0 (the "
                "spatial-domain model eq:speedlimit needs 0 < v_min); set the PCC v_min "
                "(e.g. [pcc] v_min = 2.5) or a v_min column in the route")
        bad = np.flatnonzero(v_lo > v_hi)
        if bad.size:
            i = int(bad[0])
            raise ConfigError(f"v_min = {v_lo[i]}: must be <= v_max = {v_hi[i]} at s = {s[i]} m "
                              f"of route {route.name!r}")
        for name, val, k in (("v0", self.v0, 0), ("vf", self.vf, -1)):
            if not (v_lo[k] - 1e-12 <= val <= v_hi[k] + 1e-12):
                raise ConfigError(f"{name} = {val}: must lie within the speed limits at s = {s[k]} m: "
                                  f"[{v_lo[k]}, {v_hi[k]}] m/s")
        self.v_lo, self.v_hi = v_lo, v_hi
        self.E_lo, self.E_hi = 0.5 * v_lo ** 2, 0.5 * v_hi ** 2
        self.E0, self.EN = 0.5 * self.v0 ** 2, 0.5 * self.vf ** 2
        # range of E_mid,i = (E_i + E_{i+1})/2 over the bounds (ends fixed at E0, EN)
        lo, hi = self.E_lo.copy(), self.E_hi.copy()
        lo[0] = hi[0] = self.E0
        lo[-1] = hi[-1] = self.EN
        self.E_lo_mid = 0.5 * (lo[:-1] + lo[1:])
        self.E_hi_mid = 0.5 * (hi[:-1] + hi[1:])
        self._line_at: np.ndarray | None = None
        w = np.zeros(self.N + 1)
        w[:-1] += self.ds / 2
        w[1:] += self.ds / 2
        self.w = w  # trapezoid weights of the travel time
        self._t_upper = float(w @ (1.0 / v_lo))  # no profile is slower than this
        if backend not in _BACKENDS:
            raise ConfigError(f"backend = {backend!r}: must be one of {', '.join(_BACKENDS)}")
        self.backend = backend
        self._line: tuple[np.ndarray, np.ndarray] | None = None
        self._sub = _BACKENDS[backend](self)  # built (compiled) once
        self._min_time: _Iterate | None = None
        self._t_lower: float | None | bool = False  # False = not computed yet
        self.subproblems = 0
        self.solver_failures = 0

    # ------------------------------------------------------------------ model pieces
    def g(self, E: np.ndarray) -> np.ndarray:
        """Power limit ``P/(m_eff sqrt(2E))`` [m/s^2] (convex, decreasing in ``E``)."""
        return self.p / np.sqrt(2.0 * np.asarray(E))

    def travel_time(self, E: np.ndarray) -> float:
        """Trapezoidal travel time [s] of the node energies ``E``."""
        return float(self.w @ (1.0 / np.sqrt(2.0 * np.asarray(E))))

    def slowest_time(self) -> float:
        """Travel time [s] at the lower speed limit everywhere: no profile is slower."""
        return self._t_upper

    def energy(self, u_dr: np.ndarray) -> float:
        """Cost ``sum ds_i u_dr,i`` [J/kg]."""
        return float(self.ds @ np.asarray(u_dr))

    def violations(self, E: np.ndarray, u_dr: np.ndarray, u_br: np.ndarray,
                   t_max: float | None = None) -> dict[str, float]:
        """Largest violation of each constraint group of the transcription (0 = satisfied).

        Keys: ``dynamics`` [m/s^2], ``speed`` [J/kg], ``boundary`` [J/kg], ``u_dr``,
        ``u_br``, ``power`` [m/s^2], ``overlap`` (``max u_dr |u_br|``, m^2/s^4) and ``time``
        [s] (only with ``t_max``).
        """
        E, u_dr, u_br = (np.asarray(x, dtype=float) for x in (E, u_dr, u_br))
        out = {
            "dynamics": float(np.max(np.abs(self.net_input(E) - (u_dr + u_br)))),
            "speed": float(max(np.max(self.E_lo - E), np.max(E - self.E_hi), 0.0)),
            "boundary": float(max(abs(E[0] - self.E0), abs(E[-1] - self.EN))),
            "u_dr": float(max(np.max(-u_dr), 0.0 if self.u_dr_max is None
                              else np.max(u_dr - self.u_dr_max), 0.0)),
            "u_br": float(max(np.max(u_br), 0.0 if self.u_br_max is None
                              else np.max(-self.u_br_max - u_br), 0.0)),
            "power": 0.0,
            "overlap": float(np.max(np.maximum(u_dr, 0.0) * np.maximum(-u_br, 0.0))),
        }
        if self.p is not None:
            out["power"] = float(max(np.max(u_dr - self.g(0.5 * (E[:-1] + E[1:]))), 0.0))
        if t_max is not None:
            out["time"] = max(self.travel_time(E) - t_max, 0.0)
        return out

    # ------------------------------------------------------------------ the conic subproblem
    def _udr_bound_needed(self) -> np.ndarray:
        """Intervals where ``u_dr <= u_dr_max`` is not implied by the power line.

        On interval ``i`` every line used (tangent or chord of ``g`` on ``[E_lo, E_hi]``)
        is at most ``g(E_lo,mid)`` for ``E_mid >= E_lo,mid``; if that is ``<= u_dr_max``
        the torque limit can never bind there.
        """
        if self.p is None:
            return np.ones(self.N, dtype=bool)
        return self.g(self.E_lo_mid) > self.u_dr_max

    def _set_line(self, E_mid: np.ndarray) -> None:
        """Tangents of ``g`` at ``E_mid`` (inner approximation of the power limit)."""
        if self.p is None:
            return
        E_mid = np.clip(E_mid, self.E_lo_mid, self.E_hi_mid)
        self._line = power_tangent(self.p, E_mid)
        self._sub.set_line(*self._line)
        self._line_at = E_mid

    def _set_chord(self) -> None:
        """Chords of ``g`` on ``[E_lo,mid, E_hi,mid]`` (relaxation of the power limit)."""
        if self.p is None:
            return
        self._line = power_chord(self.p, self.E_lo_mid, self.E_hi_mid)
        self._sub.set_line(*self._line)
        self._line_at = None

    def _solve_sub(self, *, energy: bool, t_max: float | None) -> str:
        """Solve the current subproblem: ``"ok"``, ``"infeasible"`` (Clarabel certificate)
        or ``"failed"`` (numerical trouble, inaccurate infeasibility)."""
        self.subproblems += 1
        status = self._sub.solve(energy=energy,
                                 t_max=self._t_upper * 1.01 + 1.0 if t_max is None else float(t_max))
        if status == "failed":
            self.solver_failures += 1
        return status

    def _values(self) -> tuple[np.ndarray, np.ndarray]:
        E, u_dr = self._sub.values()
        return np.maximum(E, 1e-12), u_dr

    def _acceptable(self, E: np.ndarray, t_max: float | None) -> bool:
        """Does a subproblem solution satisfy the bounds and the budget to ``FEAS_TOL``?"""
        scale = float(np.max(self.E_hi))
        if np.max(self.E_lo - E) > FEAS_TOL * scale or np.max(E - self.E_hi) > FEAS_TOL * scale:
            return False
        if abs(E[0] - self.E0) > FEAS_TOL * scale or abs(E[-1] - self.EN) > FEAS_TOL * scale:
            return False
        return t_max is None or self.travel_time(E) <= t_max * (1.0 + FEAS_TOL)

    def net_input(self, E: np.ndarray) -> np.ndarray:
        """Net input ``u_dr + u_br`` [m/s^2] on each interval implied by the node energies."""
        E = np.asarray(E, dtype=float)
        return np.diff(E) / self.ds + self.f1_mid + 0.5 * self.c * (E[:-1] + E[1:])

    def _predicted_gain(self, E: np.ndarray) -> float:
        """First-order cost decrease of re-linearising at ``E``: sum(mu_i * tangent gap_i)."""
        if self.p is None or self._line_at is None:
            return 0.0
        mu = self._sub.power_dual()
        if mu is None:
            return float("inf")
        a, b = self._line
        E_mid = np.clip(0.5 * (E[:-1] + E[1:]), self.E_lo_mid, self.E_hi_mid)
        gap = self.g(E_mid) - (a + b * E_mid)
        return float(np.maximum(np.asarray(mu), 0.0) @ np.maximum(gap, 0.0))

    def _scp(self, *, energy: bool, t_max: float | None, E_lin: np.ndarray,
             max_iter: int, tol: float) -> _Iterate | None:
        """Sequential convexification from tangents at ``E_lin``; None if step 1 is infeasible.

        Stops when the first-order gain of another step, ``sum mu_i gap_i`` (power-line
        multipliers times the tangent error at the new point), or the realised gain is at
        most ``tol * max(1, |J|)``.
        """
        best: _Iterate | None = None
        for k in range(max_iter):
            self._set_line(0.5 * (E_lin[:-1] + E_lin[1:]))
            if self._solve_sub(energy=energy, t_max=t_max) != "ok":
                if best is None:
                    return None
                break  # numerically infeasible later on: keep the last feasible iterate
            E, u_dr = self._values()
            if not self._acceptable(E, t_max):  # OPTIMAL_INACCURATE beyond tolerance
                self.solver_failures += 1
                if best is None:
                    return None
                break
            if not energy:  # u_dr is not penalised in the min-time problem: use the least
                u_dr = np.maximum(self.net_input(E), 0.0)
            J = self.energy(u_dr) if energy else self.travel_time(E)
            prev = best.history[-1] if best else None
            hist = (best.history if best else []) + [J]
            if prev is not None and J > prev:  # solver noise: keep the better iterate
                best.history = hist
                break
            best = _Iterate(E=E, u_dr=u_dr, history=hist, iterations=k + 1)
            scale = tol * max(1.0, abs(J))
            if prev is not None and prev - J <= scale:
                break
            if self._predicted_gain(E) <= scale:
                break
            E_lin = E
        return best

    # ------------------------------------------------------------------ public solves
    def initial_guess(self, t_max: float | None) -> np.ndarray:
        """Node energies for the first tangents [J/kg].

        Constant speed ``s_f / t_max`` (``v_max`` for the minimum-time problem) within the
        limits, then a forward pass accelerating from ``v0`` with the full driving force and
        a backward pass braking into ``vf`` (explicit Euler): the speed dips at the start,
        the end and the turns are where the tangents matter most.
        """
        cap = self.E_hi.copy() if t_max is None else np.minimum(
            self.E_hi, 0.5 * ((self.s[-1] - self.s[0]) / t_max) ** 2)
        cap = np.maximum(cap, self.E_lo)
        E = cap.copy()
        E[0] = self.E0
        ds, f1, c = self.ds, self.f1, self.c
        drive = np.inf if self.u_dr_max is None else self.u_dr_max
        brake = 1e3 if self.u_br_max is None else self.u_br_max
        for i in range(self.N):
            a = drive if self.p is None else min(drive, self.p / math.sqrt(2.0 * E[i]))
            E[i + 1] = min(cap[i + 1], max(E[i] + ds[i] * (a - f1[i] - c * E[i]), self.E_lo[i + 1]))
        E[-1] = self.EN
        for i in range(self.N - 1, -1, -1):
            E[i] = min(E[i], E[i + 1] + ds[i] * (brake + f1[i] + c * E[i + 1]))
        return np.clip(E, self.E_lo, self.E_hi)

    def _minimum_time(self, *, max_iter: int = 30, tol: float = 1e-7) -> _Iterate | None:
        """Least travel time found (sequential convexification of the min-time problem).

        The result is achievable (inner approximation), so it is an upper bound on the true
        minimum. Cached. None when no profile satisfying the speed limits was found.
        """
        if self._min_time is None:
            it = self._scp(energy=False, t_max=None, E_lin=self.initial_guess(None),
                           max_iter=max_iter, tol=tol)
            if it is None:
                it = self._scp(energy=False, t_max=None, E_lin=self.E_hi, max_iter=max_iter,
                               tol=tol)
            if it is None:  # tangents at v_max too conservative: restart from the relaxation
                self._set_chord()
                if self._solve_sub(energy=False, t_max=None) == "ok":
                    E_r, _ = self._values()
                    it = self._scp(energy=False, t_max=None, E_lin=E_r, max_iter=max_iter, tol=tol)
            self._min_time = it if it is not None else _Iterate(E=np.empty(0), u_dr=np.empty(0))
        return self._min_time if self._min_time.E.size else None

    def minimum_time_value(self, *, max_iter: int = 30, tol: float = 1e-7) -> float | None:
        """Least travel time found [s] (achievable: an upper bound on the true minimum), or
        None when no profile satisfying the speed limits was found. Cached."""
        mt = self._minimum_time(max_iter=max_iter, tol=tol)
        return None if mt is None else self.travel_time(mt.E)

    def minimum_time_lower_bound(self) -> float | None:
        """Proven lower bound [s] on the travel time: minimum time of the chord relaxation.

        None when the relaxation is infeasible (Clarabel's certificate): then no profile
        meets the speed limits and boundary speeds, whatever ``t_max``. NaN when the
        conic solver failed (nothing is proven).
        """
        if self._t_lower is False:
            self._set_chord()
            status = self._solve_sub(energy=False, t_max=None)
            if status == "ok":
                E, _ = self._values()
                self._t_lower = self.travel_time(E) if self._acceptable(E, None) else math.nan
            else:
                self._t_lower = None if status == "infeasible" else math.nan
        return self._t_lower  # type: ignore[return-value]

    def solve(self, t_max: float, *, max_iter: int = 30, tol: float = 1e-7,
              E_start: np.ndarray | None = None) -> PCCSolution:
        """Minimise the energy subject to ``T <= t_max`` (see the module docstring).

        Parameters
        ----------
        t_max : float
            Travel-time budget [s].
        max_iter : int
            Convexification steps per phase.
        tol : float
            Relative stopping tolerance on the cost.
        E_start : numpy.ndarray, optional
            Node energies [J/kg] for the first tangents (e.g. a previous solution's
            ``v**2/2``); default :meth:`initial_guess`.
        """
        t_max = _positive(t_max, "t_max", "travel-time budget, s")
        if max_iter < 1:
            raise ConfigError(f"max_iter = {max_iter}: must be >= 1")
        start = time.perf_counter()
        n0 = self.subproblems
        if E_start is None:
            E_start = self.initial_guess(t_max)
        elif np.shape(E_start) != (self.N + 1,):
            raise ConfigError(f"E_start has shape {np.shape(E_start)}: must be ({self.N + 1},)")
        it = self._scp(energy=True, t_max=t_max, E_lin=np.asarray(E_start, dtype=float),
                       max_iter=max_iter, tol=tol)
        if it is None:
            # Phase I: the least-time profile is feasible whenever any profile found is;
            # energy iterations restart from its tangents.
            mt = self._minimum_time(max_iter=max_iter, tol=tol)
            if mt is not None and self.travel_time(mt.E) <= t_max:
                it = self._scp(energy=True, t_max=t_max, E_lin=mt.E, max_iter=max_iter, tol=tol)
                if it is None:  # budget at the least time: the fastest profile is the answer
                    it = _Iterate(E=mt.E, u_dr=mt.u_dr, history=[self.energy(mt.u_dr)],
                                  iterations=0)
            if it is None:
                return self._infeasible(t_max, start, n0)
        return self._solution(it, t_max, start, n0)

    # ------------------------------------------------------------------ results
    def _split(self, it: _Iterate) -> tuple[np.ndarray, np.ndarray, float]:
        """(u_dr, u_br, raw overlap): cancel solver-noise overlap, keep the net input."""
        net = self.net_input(it.E)
        u_br_raw = net - it.u_dr
        overlap_max = float(np.max(np.maximum(it.u_dr, 0.0) * np.maximum(-u_br_raw, 0.0),
                                   initial=0.0))
        return np.maximum(net, 0.0), np.minimum(net, 0.0), overlap_max

    def _solution(self, it: _Iterate, t_max: float, start: float, n0: int) -> PCCSolution:
        u_dr, u_br, overlap_max = self._split(it)
        J = self.energy(u_dr)
        T = self.travel_time(it.E)
        if overlap_max <= OVERLAP_TOL:
            ov = f"driving and braking never overlap (max u_dr*|u_br| = {overlap_max:.1e} m^2/s^4)"
        else:
            ov = (f"WARNING: the solver output drives and brakes at once (max u_dr*|u_br| = "
                  f"{overlap_max:.3g} m^2/s^4, cancelled in the result)")
        mt = self._min_time if self._min_time is not None and self._min_time.E.size else None
        return PCCSolution(
            feasible=True, s=self.s.copy(), v=np.sqrt(2.0 * it.E), u_dr=u_dr, u_br=u_br,
            energy=J, travel_time=T, t_max=t_max, iterations=self.subproblems - n0,
            overlap_max=overlap_max,
            message=(f"optimal: energy {J:.6g} J/kg, travel time {T:.6g} s <= t_max = "
                     f"{t_max:.6g} s, {it.iterations} convexification step(s); {ov}"
                     if it.iterations else
                     f"feasible: t_max = {t_max:.6g} s is (numerically) the least travel time "
                     f"{T:.6g} s, so the fastest profile is returned (energy {J:.6g} J/kg)"),
            status=PCCStatus.OPTIMAL,
            t_min=None if mt is None else self.travel_time(mt.E),
            t_min_lower=(self._t_lower if isinstance(self._t_lower, float)
                         and math.isfinite(self._t_lower) else None),
            history=tuple(it.history), solve_seconds=time.perf_counter() - start)

    def _infeasible(self, t_max: float, start: float, n0: int) -> PCCSolution:
        mt = self._minimum_time()
        t_low = self.minimum_time_lower_bound()
        p_txt = "no power limit" if self.p_max is None else f"P = {self.p_max:g} W"
        if t_low is None:
            status = PCCStatus.INFEASIBLE
            msg = (f"no speed profile satisfies the speed limits with v0 = {self.v0:g} m/s, "
                   f"vf = {self.vf:g} m/s and {p_txt} on route {self.route.name!r}, for any t_max "
                   "(proof: even the convex relaxation of the power limit is infeasible)")
        elif math.isfinite(t_low) and t_low > t_max * (1.0 + PROOF_MARGIN):
            status = PCCStatus.INFEASIBLE
            least = f"about {self.travel_time(mt.E):.6g} s" if mt is not None else "unknown"
            msg = (f"no speed profile meets t_max = {t_max:.6g} s with {p_txt}; the least "
                   f"feasible t_max is {least} (proven lower bound {t_low:.6g} s: the minimum "
                   "time with the power limit relaxed to its chord)")
        elif not math.isfinite(t_low):
            status = PCCStatus.UNDECIDED
            msg = (f"no speed profile found for t_max = {t_max:.6g} s with {p_txt}, and the "
                   "conic solver failed on the relaxation: infeasibility is not proven")
        else:
            status = PCCStatus.UNDECIDED
            least = f"{self.travel_time(mt.E):.6g} s" if mt is not None else "none found"
            msg = (f"no speed profile found for t_max = {t_max:.6g} s with {p_txt}, but "
                   f"infeasibility is not proven: t_max lies between the relaxation's minimum "
                   f"time {t_low:.6g} s and the least time found ({least})")
        if mt is not None:
            u_dr, u_br, overlap_max = self._split(mt)
            v = np.sqrt(2.0 * mt.E)
            J, T = self.energy(u_dr), self.travel_time(mt.E)
        else:
            v = u_dr = u_br = np.empty(0)
            J = T = float("nan")
            overlap_max = 0.0
        return PCCSolution(
            feasible=False, s=self.s.copy(), v=v, u_dr=u_dr, u_br=u_br, energy=J, travel_time=T,
            t_max=t_max, iterations=self.subproblems - n0, overlap_max=overlap_max, message=msg,
            status=status, t_min=None if mt is None else T,
            t_min_lower=t_low if t_low is not None and math.isfinite(t_low) else None,
            solve_seconds=time.perf_counter() - start)


# ---------------------------------------------------------------------- conic backends
# Both build the same conic program in the variables x = (E_0..E_N, u_dr,0..u_dr,N-1,
# tau_0..tau_N). The trapezoidal dynamics fix the net input u = u_dr + u_br on every
# interval, u_i(E) = (E_{i+1} - E_i)/ds_i + (f1_i + f1_{i+1})/2 + c E_mid,i, so u_br = u - u_dr
# is eliminated: u_br <= 0 becomes u_dr >= u(E), and (after cancelling any overlap,
# u_dr = max(u, 0), u_br = min(u, 0)) u_br >= -u_br_max becomes u(E) >= -u_br_max. Same
# feasible (E, u) set, ~15 % fewer rows. Rows:
#   E_0 = v0^2/2, E_N = vf^2/2; E_lo <= E_i <= E_hi (i = 1..N-1)      eq:speedlimit
#   u_dr >= 0, u_dr >= u(E), u(E) >= -u_br_max, u_dr <= u_dr_max (where not implied)
#   u_dr,i <= a_i + b_i E_mid,i (tangent or chord of the power limit)   eq:acclimit
#   sum w_i tau_i <= t_max, (2 E_i, tau_i, 1) in the 3-d power cone (1/3): 2 E tau^2 >= 1
# objective w_E sum ds_i u_dr,i + w_T sum w_i tau_i (energy, or time for Phase I / bounds).


class _CvxpySubproblem:
    """The conic subproblem modelled in cvxpy with DPP parameters, compiled once."""

    def __init__(self, pb: PCCProblem) -> None:
        import cvxpy as cp

        self._cp = cp
        N = pb.N
        E = cp.Variable(N + 1, name="E")
        u_dr = cp.Variable(N, name="u_dr")
        tau = cp.Variable(N + 1, name="tau")  # tau_i >= 1/v_i
        self._a = cp.Parameter(N, name="a", value=np.zeros(N))
        self._b = cp.Parameter(N, name="b", value=np.zeros(N))
        self._tmax = cp.Parameter(nonneg=True, name="t_max", value=1.0)
        self._wE = cp.Parameter(nonneg=True, name="w_energy", value=1.0)
        self._wT = cp.Parameter(nonneg=True, name="w_time", value=0.0)
        E_mid = 0.5 * (E[:-1] + E[1:])
        u = cp.multiply(1.0 / pb.ds, E[1:] - E[:-1]) + pb.f1_mid + pb.c * E_mid
        cons = [
            E[0] == pb.E0, E[N] == pb.EN,
            E[1:N] >= pb.E_lo[1:N], E[1:N] <= pb.E_hi[1:N],
            u_dr >= 0, u_dr >= u,
            cp.constraints.PowCone3D(2 * E, tau, np.ones(N + 1), 1.0 / 3.0),
            pb.w @ tau <= self._tmax,
        ]
        if pb.u_dr_max is not None:
            need = np.flatnonzero(pb._udr_bound_needed())
            if need.size == N:
                cons.append(u_dr <= pb.u_dr_max)
            elif need.size:
                cons.append(u_dr[need] <= pb.u_dr_max)
        if pb.u_br_max is not None:
            cons.append(u >= -pb.u_br_max)
        self._power = None
        if pb.p is not None:
            self._power = u_dr <= self._a + cp.multiply(self._b, E_mid)
            cons.append(self._power)
        obj = cp.Minimize(self._wE * (pb.ds @ u_dr) + self._wT * (pb.w @ tau))
        self._prob = cp.Problem(obj, cons)
        if not self._prob.is_dpp():  # pragma: no cover - a programming error
            raise SolverError("internal: the PCC subproblem is not DPP")
        self._vars = (E, u_dr)
        # compile now (cvxpy caches the parametrised program; solves only re-stuff numbers)
        self._prob.get_problem_data(cp.CLARABEL)

    def set_line(self, a: np.ndarray, b: np.ndarray) -> None:
        self._a.value, self._b.value = a, b

    def solve(self, *, energy: bool, t_max: float) -> str:
        cp = self._cp
        self._wE.value = 1.0 if energy else 0.0
        self._wT.value = 0.0 if energy else 1.0
        self._tmax.value = t_max
        try:
            with warnings.catch_warnings():  # OPTIMAL_INACCURATE is judged by the caller
                warnings.simplefilter("ignore", UserWarning)
                # warm_start: cvxpy hands Clarabel the new numbers via DefaultSolver.update
                self._prob.solve(solver=cp.CLARABEL, warm_start=True, **_CLARABEL)
        except cp.error.SolverError:
            return "failed"  # typically a feasible set without interior (t_max = least time)
        st = self._prob.status
        if st == cp.INFEASIBLE:
            return "infeasible"
        return "ok" if st in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE) else "failed"

    def values(self) -> tuple[np.ndarray, np.ndarray]:
        E, u_dr = (np.array(x.value, dtype=float) for x in self._vars)
        return E, u_dr

    def power_dual(self) -> np.ndarray | None:
        return None if self._power is None else self._power.dual_value


class _ClarabelSubproblem:
    """The same conic program assembled directly (scipy.sparse) for Clarabel.

    Only the tangent/chord coefficients (entries of ``A`` and ``b`` in the power rows), the
    budget (one entry of ``b``) and the objective change between solves; they are patched
    in place and handed over with ``DefaultSolver.update`` (no new setup).
    """

    def __init__(self, pb: PCCProblem) -> None:
        import clarabel
        import scipy.sparse as sp

        self._clarabel = clarabel
        N, n_E = pb.N, pb.N + 1
        iE, iU, iT = 0, n_E, n_E + N
        self._n, self._iE, self._iU, self._iT, self._N = iT + n_E, iE, iU, iT, N
        R: list[np.ndarray] = []
        C: list[np.ndarray] = []
        V: list[np.ndarray] = []
        B: list[np.ndarray] = []
        nrow = 0

        def rows(count: int, entries: list[tuple[np.ndarray, object]], rhs: object) -> int:
            """Append ``count`` rows ``s = rhs - A x``; entries (column indices, values)."""
            nonlocal nrow
            for cols, vals in entries:
                R.append(nrow + np.arange(count))
                C.append(np.asarray(cols, dtype=np.int64))
                V.append(np.broadcast_to(np.asarray(vals, dtype=float), (count,)).copy())
            B.append(np.broadcast_to(np.asarray(rhs, dtype=float), (count,)).copy())
            first, nrow = nrow, nrow + count
            return first

        k = np.arange(N)
        inner = np.arange(1, N)
        # zero cone: boundary speeds
        rows(1, [(np.array([iE]), 1.0)], pb.E0)
        rows(1, [(np.array([iE + N]), 1.0)], pb.EN)
        n_zero = nrow
        # nonnegative cone
        rows(N - 1, [(iE + inner, -1.0)], -pb.E_lo[1:N])
        rows(N - 1, [(iE + inner, 1.0)], pb.E_hi[1:N])
        rows(N, [(iU + k, -1.0)], 0.0)
        c_lo, c_hi = -1.0 / pb.ds + 0.5 * pb.c, 1.0 / pb.ds + 0.5 * pb.c  # u(E) coefficients
        rows(N, [(iE + k, c_lo), (iE + k + 1, c_hi), (iU + k, -1.0)], -pb.f1_mid)
        if pb.u_br_max is not None:
            rows(N, [(iE + k, -c_lo), (iE + k + 1, -c_hi)], pb.u_br_max + pb.f1_mid)
        if pb.u_dr_max is not None:
            need = np.flatnonzero(pb._udr_bound_needed())
            if need.size:
                rows(need.size, [(iU + need, 1.0)], pb.u_dr_max)
        self._pw = None
        if pb.p is not None:  # u_dr - b E_mid <= a; placeholder slope -1 keeps the pattern
            self._pw = rows(N, [(iU + k, 1.0), (iE + k, 0.5), (iE + k + 1, 0.5)], 1.0)
        self._time_row = nrow  # one dense row: sum w_i tau_i <= t_max
        R.append(np.full(n_E, nrow))
        C.append(iT + np.arange(n_E))
        V.append(np.asarray(pb.w, dtype=float).copy())
        B.append(np.array([1.0]))
        nrow += 1
        n_nonneg = nrow - n_zero
        # power cones (2 E_i, tau_i, 1)
        j = np.arange(n_E)
        R += [nrow + 3 * j, nrow + 3 * j + 1]
        C += [iE + j, iT + j]
        V += [np.full(n_E, -2.0), np.full(n_E, -1.0)]
        B.append(np.tile([0.0, 0.0, 1.0], n_E))
        nrow += 3 * n_E
        A = sp.csc_matrix((np.concatenate(V), (np.concatenate(R), np.concatenate(C))),
                          shape=(nrow, self._n))
        A.sort_indices()
        self._A, self._bvec = A, np.concatenate(B)
        if self._pw is not None:  # positions of the power rows' E entries in A.data
            self._pos = (self._data_index(self._pw + k, iE + k),
                         self._data_index(self._pw + k, iE + k + 1))
        self._cones = ([clarabel.ZeroConeT(n_zero), clarabel.NonnegativeConeT(n_nonneg)]
                       + [clarabel.PowerConeT(1.0 / 3.0)] * n_E)
        self._q_energy = np.zeros(self._n)
        self._q_energy[iU:iU + N] = pb.ds
        self._q_time = np.zeros(self._n)
        self._q_time[iT:] = pb.w
        self._P = sp.csc_matrix((self._n, self._n))
        settings = clarabel.DefaultSettings()
        settings.verbose = False
        for key, val in _CLARABEL.items():
            setattr(settings, key, val)
        self._settings = settings
        self._solver = None
        self._x: np.ndarray | None = None
        self._z: np.ndarray | None = None

    def _data_index(self, r: np.ndarray, c: np.ndarray) -> np.ndarray:
        A = self._A
        out = np.empty(r.size, dtype=np.int64)
        for t, (ri, ci) in enumerate(zip(r.tolist(), c.tolist())):
            lo, hi = A.indptr[ci], A.indptr[ci + 1]
            out[t] = lo + int(np.searchsorted(A.indices[lo:hi], ri))
        return out

    def set_line(self, a: np.ndarray, b: np.ndarray) -> None:
        if self._pw is None:
            return
        self._A.data[self._pos[0]] = -0.5 * b
        self._A.data[self._pos[1]] = -0.5 * b
        self._bvec[self._pw:self._pw + self._N] = a

    def solve(self, *, energy: bool, t_max: float) -> str:
        clarabel = self._clarabel
        q = self._q_energy if energy else self._q_time
        self._bvec[self._time_row] = t_max
        if self._solver is None or not self._solver.is_data_update_allowed():
            self._solver = clarabel.DefaultSolver(self._P, q, self._A, self._bvec, self._cones,
                                                  self._settings)
        else:
            self._solver.update(q=q, A=self._A, b=self._bvec)
        sol = self._solver.solve()
        st = sol.status
        self._x = self._z = None
        if st == clarabel.SolverStatus.PrimalInfeasible:
            return "infeasible"
        if st not in (clarabel.SolverStatus.Solved, clarabel.SolverStatus.AlmostSolved):
            return "failed"
        self._x, self._z = np.array(sol.x), np.array(sol.z)
        return "ok"

    def values(self) -> tuple[np.ndarray, np.ndarray]:
        x = self._x
        assert x is not None
        return x[self._iE:self._iE + self._N + 1].copy(), x[self._iU:self._iU + self._N].copy()

    def power_dual(self) -> np.ndarray | None:
        if self._pw is None or self._z is None:
            return None
        return self._z[self._pw:self._pw + self._N]


_BACKENDS = {"clarabel": _ClarabelSubproblem, "cvxpy": _CvxpySubproblem}


def solve_pcc(route: Route, vehicle: VehicleParams, *, u_dr_max: object, u_br_max: object,
              p_max: object, v0: object, vf: object, t_max: object, v_min: object = None,
              max_iter: int = 30, tol: float = 1e-7,
              slope_window: float = DEFAULT_SLOPE_WINDOW, backend: str = "clarabel") -> PCCSolution:
    """Optimal-in-energy speed profile of ``eq:PCCoptimization`` on ``route``.

    Parameters
    ----------
    route : Route
        Elevation and speed limits.
    vehicle : VehicleParams
        Truck parameters.
    u_dr_max, u_br_max : float or None
        Driving / braking limits [m/s^2] (``tab:NPG_parameters``: 2 and 4); None = none.
    p_max : float or None
        Powertrain power [W] (93 kW in ``tab:truckparameters``); None = no power limit.
    v0, vf : float
        Speeds at the start and the end [m/s].
    t_max : float
        Travel-time budget ``t_bar_f`` [s].
    v_min : float, optional
        Lower speed limit [m/s] (max with the route's ``v_min``); must make ``v_min > 0``.
    max_iter : int
        Convexification steps per phase.
    tol : float
        Stop when an energy step improves the cost by at most ``tol * max(1, J)``.
    slope_window : float
        Elevation smoothing window [m].
    backend : {"clarabel", "cvxpy"}
        How the conic subproblems are built (:class:`PCCProblem`).

    Returns
    -------
    PCCSolution
        ``status`` OPTIMAL (feasible), INFEASIBLE (proven, with the least feasible
        ``t_max`` in the message) or UNDECIDED.
    """
    problem = PCCProblem(route, vehicle, u_dr_max=u_dr_max, u_br_max=u_br_max, p_max=p_max,
                         v0=v0, vf=vf, v_min=v_min, slope_window=slope_window, backend=backend)
    return problem.solve(float(t_max), max_iter=max_iter, tol=tol)  # type: ignore[arg-type]
