"""Benchmarks of certified gain regions (docs/regions.md).

Run from the repository root::

    PYTHONPATH=. python tests/benchmarks/bench_regions.py            # all
    PYTHONPATH=. python tests/benchmarks/bench_regions.py molnar     # one

Each benchmark prints one JSON line: areas, ratios, vertex counts, engine calls, seconds.

* ``molnar``: Molnar, Orosz & Ames's setting (molnar law, no saturation, h_st 5, kappa 0.6,
  v_max 15, rho = 1 + T v, v, v1 in [0, 15], gamma 5), alpha, beta in [0, 1.2]: inner area /
  closed-form area (docs/regions.md#the-closed-form-chart), vertices outside the closed form; for T = 5/3
  (kappa T = 1) and T = 1 (kappa T = 0.6, where the exact region exceeds the sufficient chart
  alpha >= |1/T - beta| vmax/(kappa (h_st - d_sf))).
* ``gamma``: the fixed-gamma regions for gamma = 1/2, 1, 2, 5 (monotone in gamma since b >= 0).
* ``touching_zero``: examples/touching_zero.toml (saturated, tapered) over alpha, beta in [0, 2].
* ``curved``: a saturated tapered CCC with the smooth braking distance rho = 3 + 0.6 v + v^2/6
  - v1^2/8, whose region has a curved boundary; ``min_vertices = 24``.
"""

from __future__ import annotations

import json
import sys
import time
from fractions import Fraction as F
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from tests.configs import molnar_text  # noqa: E402
from verify.config import load_config, parse_config  # noqa: E402
from verify.regions import (  # noqa: E402
    compute_region,
    molnar_chart_region,
    molnar_closed_form_region,
    point_in_polygon,
    polygon_area,
)


CURVED = """name = "curved"
[limits]
max_decel = 4
max_accel = 2
max_power = 93000
[ccc]
variant = "tapered"
h_st = 5
kappa = 0.6
v_max = 15
alpha = 0.4
beta = 0.5
alpha_cc = 0.9
delta = 40
[rho]
model = "quadratic-braking"
d0 = 3
tau = 0.6
a_e = 3
a_l = 4
[domain]
v = [0, 15]
v1 = [0, 15]
a1 = [-1, 1]
[cbf]
gamma = 2
"""

BOX12 = ((F(0), F(6, 5)), (F(0), F(6, 5)))


def _summary(r) -> dict:
    return {"status": r.status.value, "vertices": len(r.vertices), "certified_points": r.certified_points,
            "inner_area": float(r.inner_area), "outer_area": float(r.outer_area),
            "tightness": round(float(r.tightness), 6), "cuts": len(r.cuts),
            "engine_calls": r.stats["engine_calls"], "falsified": r.stats["falsified"],
            "inconclusive": r.stats["inconclusive"], "seconds": round(r.seconds, 2)}


def bench_molnar(workers: int = 1) -> list[dict]:
    out = []
    for T in ('"5/3"', "1"):
        cfg = parse_config(molnar_text(T=T, gamma=5), source="molnar")
        r = compute_region(cfg, ("alpha", "beta"), BOX12, time_budget=60, workers=workers)
        exact = molnar_closed_form_region(cfg, BOX12)
        chart = molnar_chart_region(cfg, BOX12)
        out.append({"bench": "molnar", "T": T.strip('"'), **_summary(r),
                    "closed_form_area": float(polygon_area(exact)),
                    "inner_over_closed_form": float(r.inner_area / polygon_area(exact)),
                    "vertices_outside_closed_form": sum(not point_in_polygon(exact, p) for p in r.inner),
                    "chart_area": float(polygon_area(chart)),
                    "closed_form_over_chart": float(polygon_area(exact) / polygon_area(chart)),
                    "inner_over_chart": float(r.inner_area / polygon_area(chart))})
    return out


def bench_gamma(workers: int = 1) -> list[dict]:
    out = []
    for g in ("0.5", "1", "2", "5"):
        cfg = parse_config(molnar_text(T='"5/3"', gamma=g), source="molnar")
        r = compute_region(cfg, ("alpha", "beta"), BOX12, time_budget=60, workers=workers)
        out.append({"bench": "gamma", "gamma": g, **_summary(r)})
    return out


def bench_touching_zero(workers: int = 2, min_vertices: int = 0) -> list[dict]:
    cfg = load_config(ROOT / "examples" / "touching_zero.toml")
    r = compute_region(cfg, ("alpha", "beta"), None, time_budget=60, workers=workers,
                       min_vertices=min_vertices)
    return [{"bench": "touching_zero", "min_vertices": min_vertices, **_summary(r),
             "inner": [[round(float(x), 5), round(float(y), 5)] for x, y in r.inner]}]


def bench_curved(workers: int = 2) -> list[dict]:
    cfg = parse_config(CURVED, source="curved")
    r = compute_region(cfg, ("alpha", "beta"), ((F(0), F(2)), (F(0), F(2))), time_budget=60,
                       workers=workers, min_vertices=24)
    return [{"bench": "curved", **_summary(r)}]


BENCHES = {"molnar": bench_molnar, "gamma": bench_gamma, "touching_zero": bench_touching_zero,
           "curved": bench_curved}


def main(argv: list[str]) -> None:
    """``bench_regions.py [NAME ...] [--out PATH]`` (the convention of tests/benchmarks/run.py)."""
    import argparse

    ap = argparse.ArgumentParser()
    ap.add_argument("names", nargs="*", help=f"subset of {sorted(BENCHES)}")
    ap.add_argument("--out", default=str(ROOT / "tests" / "benchmarks" / "results" / "regions.json"))
    args = ap.parse_args(argv)
    names = args.names or list(BENCHES)
    rows = []
    for name in names:
        t0 = time.perf_counter()
        for row in BENCHES[name]():
            print(json.dumps(row), flush=True)
            rows.append({k: v for k, v in row.items() if not isinstance(v, (list, dict))})
        rows.append({"bench": name, "total_seconds": round(time.perf_counter() - t0, 2)})
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps({
        "name": "regions", "rows": rows,
        "notes": ("cbfcert region (verify.regions.compute_region): inner polygon of engine-certified "
                  "vertices, outer polygon of exact cuts; tightness = area(inner)/area(outer). molnar: "
                  "against the closed-form region of docs/regions.md#the-closed-form-chart "
                  "(area ratio); gamma: fixed-gamma "
                  "regions are nested; touching_zero and curved: saturated tapered CCC. One run each "
                  "(each run is dozens of engine calls)."),
    }, indent=1))


if __name__ == "__main__":
    main(sys.argv[1:])
