"""Benchmark: conservatism of the robust certificate of an implementation (docs/implementation.md).

For ``examples/touching_zero_moving_lead.toml`` (``touching_zero`` with a lead that never
stops; ``touching_zero`` itself is certified for no nonzero lag, period or speed error), one
implementation parameter at a time, the others ideal except the controller period: it is the
simulation step ``dt_c = 0.05`` s (the simulation samples every step, so a continuous-time
certificate, ``dt_c = 0``, would not cover what is simulated; bisecting ``dt_c`` itself, the
others are 0). For ``examples/touching_zero_truck.toml`` (the heavy-truck variant certified at
10 Hz with 0.5 s lag), the lag at ``dt_c = 0.1`` s and the period at ``tau_a = 0.5`` s, both with
the lag window ``s0 = 0.5`` s fixed (so the search is monotone, docs/implementation.md):

* **largest certified**: :func:`verify.implementation_limit.largest_certified` (bisection of
  exact robust certificates, brackets to 5 %);
* **smallest violating**: bisection over ``stress`` campaigns (fixed seed, ``--trials``
  Hypothesis examples of up to 8 scenarios each, no cut-ins, the worst-case measurement error
  for the error bounds, violation = a checked ``b < -1e-4`` m, confirmed by replaying the
  scenario) between the largest certified value and a cap; "none up to the cap" when the cap's
  campaign finds nothing. A campaign that finds nothing is no proof, so the bracket's lower end
  is only "no violation found";
* the **ratio** smallest violating / largest certified (how much the certificate gives away).

Also the time of the robust ``certify`` against the ideal one (medians of ``--repeats``).

Run from the repository root::

    PYTHONPATH=. python tests/benchmarks/bench_implementation.py [--out tests/benchmarks/results/implementation.json] [--trials 100]
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from fractions import Fraction
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from controllers.exact import fraction_str  # noqa: E402
from verify.config import config_with, load_config  # noqa: E402
from verify.engine import certify  # noqa: E402
from verify.implementation_limit import largest_certified  # noqa: E402
from verify.scenario import ErrorMode, parse_scenario, scenario_to_json  # noqa: E402
from verify.simulator import simulate  # noqa: E402
from verify.stress import StressOptions, run_stress  # noqa: E402

CONFIG = ROOT / "examples" / "touching_zero_moving_lead.toml"
TRUCK = ROOT / "examples" / "touching_zero_truck.toml"
DT = 0.05  # simulation step [s]; dt_c and sigma_v2x are bisected on its multiples
TOL = 1e-4  # violation threshold [m] (tests/property/test_implementation_cross_check.py: TOL_NUM)
DURATION = 12.0

#: key -> (option name, unit, certify range, stress cap, error mode of the campaigns)
PARAMETERS = {
    "tau_a": ("--lag", "s", (Fraction(0), Fraction(1, 2)), Fraction(8), ErrorMode.UNIFORM),
    "dt_c": ("--dt-c", "s", (Fraction(0), Fraction(1)), Fraction(3), ErrorMode.UNIFORM),
    "e_v": ("--error-v", "m/s", (Fraction(0), Fraction(1)), Fraction(2), ErrorMode.WORST),
    "e_v1": ("--error-v1", "m/s", (Fraction(0), Fraction(2)), Fraction(3), ErrorMode.WORST),
}


#: rows on the truck variant: (key, the others as overrides [s], certify range, stress cap, error mode)
TRUCK_ROWS = (
    # tau_a = 1/2 only so that the fixed window is valid; the bisection sets tau_a
    ("tau_a", {"dt_c": Fraction(1, 10), "tau_a": Fraction(1, 2), "lag_window": Fraction(1, 2)},
     (Fraction(0), Fraction(2)), Fraction(10), ErrorMode.UNIFORM),
    # caps: 10 s is the largest plausible value of both keys (controllers/implementation.py); campaigns up to 8 s
    # lag and 3 s period found nothing here, because the heavy truck (u_up = 0.5 m/s^2) leaves D first
    ("dt_c", {"tau_a": Fraction(1, 2), "lag_window": Fraction(1, 2)}, (Fraction(0), Fraction(1)), Fraction(10),
     ErrorMode.UNIFORM),
)


def base_config(cfg, key: str):
    """The configuration a key is bisected on: ``dt_c = DT`` unless ``dt_c`` is the key."""
    return cfg if key == "dt_c" else config_with(cfg, dt_c=Fraction(DT).limit_denominator(1000))


def _others_text(key: str, overrides: dict | None) -> str:
    if overrides is None:
        return "ideal" if key == "dt_c" else f"dt_c = {DT} s"
    return ", ".join(f"{k} = {float(x):g} s" if k != "lag_window" else f"s0 = {float(x):g} s"
                     for k, x in overrides.items() if k != key)


def campaign(cfg, key: str, value: Fraction, *, trials: int, seed: int, mode: ErrorMode) -> tuple[bool, float]:
    """``(violated (confirmed by replay), min_b)`` of one stress campaign at ``key = value``."""
    c = config_with(cfg, **{key: value})
    opts = StressOptions.from_implementation(c.implementation, dt=DT, duration=DURATION, trials=trials,
                                             seed=seed, error_mode=mode, tol=TOL, cut_ins=False, shrink=False)
    res = run_stress(c, opts)
    if not res.violated:
        return False, res.min_b
    again = parse_scenario(scenario_to_json(res.scenario))
    rep = simulate(again.config.load(), [again], record=False)
    return bool(rep.violated[0]), float(rep.min_b[0])


def _on_grid(key: str, x: Fraction) -> Fraction:
    if key in ("dt_c", "sigma_v2x"):  # a multiple of the simulation step
        k = max(1, round(x / Fraction(DT).limit_denominator(1000)))
        return k * Fraction(DT).limit_denominator(1000)
    return x


def smallest_violating(cfg, key: str, lo: Fraction, cap: Fraction, *, trials: int, seed: int, mode: ErrorMode,
                       rel: Fraction = Fraction(1, 20)) -> dict:
    """Bisection of stress campaigns on ``(lo, cap]``: the smallest value found violating."""
    points = []

    def run(x):
        t = time.perf_counter()
        v, mb = campaign(cfg, key, x, trials=trials, seed=seed, mode=mode)
        points.append({"value": fraction_str(x), "violated": v, "min_b": mb, "seconds": round(time.perf_counter() - t, 1)})
        return v

    hi = _on_grid(key, cap)
    if not run(hi):
        return {"smallest_violating": None, "no_violation_found_at": fraction_str(hi), "campaigns": points}
    a = _on_grid(key, lo) if lo > 0 else Fraction(0)
    if a > 0 and run(a):  # violated at the certified value: a soundness bug (see the cross-check test)
        return {"smallest_violating": fraction_str(a), "no_violation_found_at": None, "campaigns": points,
                "SOUNDNESS_BUG": True}
    b = hi
    while b - a > rel * b:
        x = _on_grid(key, (a + b) / 2)
        if x in (a, b):
            break
        if run(x):
            b = x
        else:
            a = x
    return {"smallest_violating": fraction_str(b), "no_violation_found_at": fraction_str(a), "campaigns": points}


def _dec(text: str | None) -> str | None:
    """An exact value as a short decimal (the exact fraction stays in ``details``)."""
    return None if text is None else f"{float(Fraction(text)):.4g}"


def make_row(key: str, cert: dict, sv: dict, *, t_cert: float, t_stress: float, config: str = CONFIG.stem,
             overrides: dict | None = None, cap: Fraction | None = None, mode: ErrorMode | None = None) -> dict:
    """The table row of one key from its ``details`` (``LimitResult.to_json()``, the stress bisection)."""
    option, unit, _range, cap0, mode0 = PARAMETERS[key]
    cap = cap0 if cap is None else cap
    mode = mode0 if mode is None else mode
    certified = None if cert["certified"] is None else Fraction(cert["certified"])
    viol = None if sv["smallest_violating"] is None else Fraction(sv["smallest_violating"])
    capv = _on_grid(key, cap)
    if certified and viol is not None:
        ratio = f"{float(viol / certified):.3g}"
    elif certified and viol is None:
        ratio = f"> {float(capv / certified):.3g}"
    else:
        ratio = None
    return {
        "configuration": config,
        "parameter": f"{key} ({option}) [{unit}]",
        "others": _others_text(key, overrides),
        "largest certified": _dec(cert["certified"]),
        "not certified at": _dec(cert["not_certified"]),
        "stress: no violation found at": _dec(sv["no_violation_found_at"]),
        "stress: smallest violating": _dec(sv["smallest_violating"]) or f"none up to {float(capv):.4g}",
        "ratio violating/certified": ratio,
        "error mode": mode.value,
        "certify s": round(t_cert, 1),
        "stress s": round(t_stress, 1),
    }


def _median_time(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(ROOT / "tests" / "benchmarks" / "results" / "implementation.json"))
    ap.add_argument("--trials", type=int, default=100, help="Hypothesis examples per stress campaign")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--keys", default=",".join(PARAMETERS), help="comma-separated [implementation] keys")
    ap.add_argument("--no-truck", dest="truck", action="store_false", help="skip the touching_zero_truck rows")
    args = ap.parse_args(argv)
    cfg0 = load_config(CONFIG)
    rows, details = [], {}
    for key in filter(None, args.keys.split(",")):
        option, unit, (lo, hi), cap, mode = PARAMETERS[key]
        cfg = base_config(cfg0, key)
        t0 = time.perf_counter()
        lim = largest_certified(cfg, key, lo, hi, rel_width=Fraction(1, 20))
        t_cert = time.perf_counter() - t0
        t0 = time.perf_counter()
        start = lim.certified if lim.certified is not None else Fraction(0)
        sv = smallest_violating(cfg, key, start, cap, trials=args.trials, seed=args.seed, mode=mode)
        t_stress = time.perf_counter() - t0
        rows.append(make_row(key, lim.to_json(), sv, t_cert=t_cert, t_stress=t_stress))
        details[key] = {"certify": lim.to_json(), "stress": sv}
        print(json.dumps(rows[-1]), flush=True)
    truck0 = load_config(TRUCK)
    for key, overrides, (lo, hi), cap, mode in TRUCK_ROWS if args.truck else ():
        cfg = config_with(truck0, **overrides)
        t0 = time.perf_counter()
        lim = largest_certified(cfg, key, lo, hi, rel_width=Fraction(1, 20))
        t_cert = time.perf_counter() - t0
        t0 = time.perf_counter()
        start = lim.certified if lim.certified is not None else Fraction(0)
        sv = smallest_violating(cfg, key, start, cap, trials=args.trials, seed=args.seed, mode=mode)
        t_stress = time.perf_counter() - t0
        rows.append(make_row(key, lim.to_json(), sv, t_cert=t_cert, t_stress=t_stress, config=TRUCK.stem,
                             overrides=overrides, cap=cap, mode=mode))
        details[f"{TRUCK.stem}/{key}"] = {"certify": lim.to_json(), "stress": sv}
        print(json.dumps(rows[-1]), flush=True)

    # robust certify time vs ideal
    timing = []
    for label, cfg, changes in (("ideal", cfg0, {}), ("dt_c = 0.1 s", cfg0, {"dt_c": Fraction(1, 10)}),
                                ("tau_a = 0.02 s", cfg0, {"tau_a": Fraction(1, 50)}),
                                ("dt_c = 0.05 s, e_h = 0.5 m, e_v = e_v1 = 0.05 m/s, sigma_v2x = 0.05 s", cfg0,
                                 {"dt_c": Fraction(1, 20), "e_h": Fraction(1, 2), "e_v": Fraction(1, 20),
                                  "e_v1": Fraction(1, 20), "sigma_v2x": Fraction(1, 20)}),
                                ("touching_zero_truck, ideal", truck0, {}),
                                ("touching_zero_truck, dt_c = 0.1 s, tau_a = 0.5 s, s0 = 0.5 s", truck0,
                                 {"dt_c": Fraction(1, 10), "tau_a": Fraction(1, 2), "lag_window": Fraction(1, 2)})):
        c = config_with(cfg, **changes) if changes else cfg
        verdict = certify(c).verdict.value
        med = _median_time(lambda: certify(c), args.repeats)
        if not changes:  # the ideal run of this configuration (listed first) is the ratio's base
            base = med
        timing.append({"implementation": label, "verdict": verdict, "certify s (median)": round(med, 3),
                       "ratio to ideal": round(med / base, 2) if base else None})

    doc = {
        "name": "Conservatism of the robust certificate (touching_zero_moving_lead, touching_zero_truck)",
        "rows": rows,
        "certify_time": timing,
        "details": details,
        "notes": (f"Largest certified value of one [implementation] key (exact robust certificates, bisection to 5 %) "
                  f"against the smallest value at which a stress campaign ({args.trials} Hypothesis examples of up to 8 "
                  f"scenarios, seed {args.seed}, dt = {DT} s, {DURATION} s scenarios, no cut-ins, a(0) = c(0), violation "
                  f"b < -{TOL} m confirmed by replay) finds a violation, bisected to 5 % between the certified value and "
                  "a cap. A campaign that finds nothing proves nothing, so the stress side is an upper bound of the true "
                  "limit only where it found a violation. certify_time: median of "
                  f"{args.repeats} runs of the robust certify against the ideal one, same process."),
    }
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(doc, indent=2) + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
