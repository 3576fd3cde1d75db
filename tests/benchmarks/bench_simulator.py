"""Benchmark: throughput of the batched closed-loop simulator (verify/simulator.py).

Truck-steps per second (scenarios x steps / wall time) of :func:`verify.simulator.simulate`
on batches of 1 to 4096 scenarios of the highway preset (ideal implementation, no trace
recorded; varied initial states, CV profiles, cut-ins and nominal controllers), against the
plain per-step, per-truck Python loop :func:`verify.simulator.simulate_loop` of the same
reduced model, measured in the same process. Medians of ``--repeats`` runs after a warm-up.
Target: >= 2e6 truck-steps/s for the largest batch (numpy ufuncs run on one core).

Run from the repository root::

    PYTHONPATH=. python tests/benchmarks/bench_simulator.py [--out tests/benchmarks/results/simulator.json] [--repeats 3]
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

from verify.config import load_config  # noqa: E402
from verify.scenario import (  # noqa: E402
    CutIn,
    InitialState,
    LeadProfile,
    LeadSegment,
    NominalKind,
    NominalSpec,
    Scenario,
    V2XSpec,
)
from verify.simulator import simulate, simulate_loop  # noqa: E402

TARGET = 2e6
DT = 0.01
DURATION = 10.0


def make_scenarios(config, n: int, seed: int = 0) -> list[Scenario]:
    """``n`` varied ideal scenarios inside the preset's domain."""
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        v = float(rng.uniform(5, 32))
        v1 = float(rng.uniform(5, 32))
        h = float(config.rho(np.array([v]), np.array([v1]))[0] + rng.uniform(0, 30))
        segs = tuple(LeadSegment(duration=float(rng.integers(1, 40)) * 0.1, a1=float(rng.uniform(-3, 2)))
                     for _ in range(4))
        if i % 3 == 0:
            nominal = NominalSpec(kind=NominalKind.FULL_THROTTLE)
        else:
            nominal = NominalSpec(kind=NominalKind.PCC, s=(0.0, 150.0, 300.0),
                                  v=tuple(float(x) for x in rng.uniform(20, 32, 3)))
        cuts = (CutIn(t=float(rng.integers(1, 80)) * 0.1, margin=float(rng.uniform(0, 10)),
                      v=float(rng.uniform(5, 32)), t_out=None),) if i % 4 == 0 else ()
        out.append(Scenario(duration=DURATION, dt=DT, initial=InitialState(h=h, v=v, v1=v1), seed=i,
                            lead=LeadProfile(segments=segs, v1_max=32.0), cut_ins=cuts,
                            v2x=V2XSpec(period=0.0), nominal=nominal))
    return out


def time_batched(config, scs: list[Scenario], repeats: int) -> list[float]:
    simulate(config, scs[: min(len(scs), 8)], record=False)  # warm-up (caches, imports)
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        simulate(config, scs, record=False)
        times.append(time.perf_counter() - t0)
    return times


def time_loop(config, scs: list[Scenario], repeats: int) -> list[float]:
    simulate_loop(config, scs[0].with_(duration=0.1))  # warm-up
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for sc in scs:
            simulate_loop(config, sc)
        times.append(time.perf_counter() - t0)
    return times


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(ROOT / "tests" / "benchmarks" / "results" / "simulator.json"))
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--sizes", default="1,64,1024,4096,16384", help="comma-separated batch sizes")
    args = ap.parse_args(argv)
    repeats = max(3, args.repeats)
    config = load_config(ROOT / "controllers" / "presets" / "highway.toml")
    steps = round(DURATION / DT)
    sizes = [int(x) for x in args.sizes.split(",")]
    pool = make_scenarios(config, max(sizes))

    loop_scs = pool[:3]
    loop_t = statistics.median(time_loop(config, loop_scs, repeats))
    loop_rate = len(loop_scs) * (steps + 1) / loop_t
    rows = [{
        "implementation": "plain per-step Python loop (simulate_loop)",
        "scenarios": len(loop_scs), "steps": steps,
        "median_s": round(loop_t, 4),
        "truck_steps_per_s": round(loop_rate),
        "ratio_vs_loop": 1.0,
        "meets_target": loop_rate >= TARGET,
    }]
    for n in sizes:
        t = statistics.median(time_batched(config, pool[:n], repeats))
        rate = n * (steps + 1) / t
        rows.append({
            "implementation": "batched numpy (simulate, record=False)",
            "scenarios": n, "steps": steps,
            "median_s": round(t, 4),
            "truck_steps_per_s": round(rate),
            "ratio_vs_loop": round(rate / loop_rate, 1),
            "meets_target": rate >= TARGET,
        })
        print(f"batch {n:5d}: {rate:12.0f} truck-steps/s ({rate / loop_rate:8.1f} x loop)", file=sys.stderr)
    print(f"loop      : {loop_rate:12.0f} truck-steps/s", file=sys.stderr)
    doc = {
        "name": "simulator",
        "rows": rows,
        "notes": (
            f"Closed-loop truck simulation, highway preset, dt = {DT} s, {DURATION} s per scenario "
            f"({steps} steps), ideal sensors, varied CV profiles / cut-ins / nominal controllers. "
            f"Median of {repeats} runs after a warm-up, wall time, same process; the baseline is "
            "the plain per-step Python loop of the same reduced model (simulate_loop, calling the "
            "same controllers functions on scalars). Target >= 2e6 truck-steps/s on the largest "
            f"batch. Python {platform.python_version()}, numpy {np.__version__}, {platform.machine()}."
        ),
    }
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(doc, indent=2) + "\n", encoding="utf-8")
    print(f"wrote {out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
