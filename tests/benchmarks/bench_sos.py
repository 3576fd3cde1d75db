"""Benchmark: the Putinar SOS prover (:mod:`verify.sos`) on a few fixed instances.

For each instance: wall time of :func:`verify.sos.sos_certify` (SDP + exact rounding,
projection and the final exact check) and of a separate :func:`check_sos_certificate` on
the certificate re-read from JSON, its size, and whether it was certified. One untimed
warm-up call pays the cvxpy import first.

Run from the repository root::

    PYTHONPATH=. python tests/benchmarks/bench_sos.py [--runs 3] [--degree8] \
        [--out tests/benchmarks/results/sos.json]
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import sys
import time
from pathlib import Path

import sympy

ROOT = Path(__file__).resolve().parents[2]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from controllers.symbols import b, v, v1  # noqa: E402
from verify.sos import SOSCertificate, check_sos_certificate, sos_certify  # noqa: E402

R = sympy.Rational
BVV1 = ("b", "v", "v1")
BOX10 = {"b": (0, 10), "v": (0, 10), "v1": (0, 10)}


def instances(with_degree8: bool) -> list[tuple[str, object, list, tuple, dict | None, int | None]]:
    """(name, p, constraints, variables, box, degree)."""
    deg6 = ((v - 5) ** 2 * (v1 - 3) ** 2 * (b - 2) ** 2 / 1000 + (b - 1) ** 2 / 10
            + R(1, 100) + v * v1 * b / 100)
    out = [
        ("global 1 - v + v^2", 1 + v**2 - v, [], ("v",), None, None),
        ("CBF margin, zero at a corner", R(1, 2) * b + R(3, 10) * v1 + R(1, 5) * v
         + R(1, 10) * v * v1, [], BVV1, BOX10, None),
        ("box and closing speed", (2 - v + v1) + R(1, 10) - b * (10 - b) / 1000,
         [2 - (v - v1)], BVV1, BOX10, None),
        ("highway box [25,32]^2", (v - 28) ** 2 * (v1 - 26) ** 2
         + (v1 - 25) * (v - 25) / 100 + R(1, 1000), [], ("v", "v1"),
         {"v": (25, 32), "v1": (25, 32)}, None),
        ("3 variables, deg 6", deg6, [], BVV1, BOX10, 6),
        ("negative at a corner (None)", 1 + b / 10 - v * v1 / 99, [], BVV1, BOX10, None),
    ]
    if with_degree8:
        out.append(("3 variables, deg 8", deg6, [], BVV1, BOX10, 8))
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--degree8", action="store_true", help="also a degree-8 instance (slow)")
    ap.add_argument("--out", type=Path, default=None, help="write the results as JSON")
    args = ap.parse_args(argv)

    sos_certify(1 + v**2, [], ("v",))  # warm-up: cvxpy import and first compilation
    rows = []
    for name, p, gs, names, box, degree in instances(args.degree8):
        times, check_times = [], []
        cert = None
        for _ in range(args.runs):
            t0 = time.perf_counter()
            cert = sos_certify(p, gs, names, box=box, degree=degree, time_limit=60.0)
            times.append(time.perf_counter() - t0)
        size = 0
        if cert is not None:
            text = json.dumps(cert.to_json())
            size = len(text)
            for _ in range(args.runs):
                t0 = time.perf_counter()
                check_sos_certificate(SOSCertificate.from_json(json.loads(text)), p, gs, names,
                                      box=box)
                check_times.append(time.perf_counter() - t0)
        row = {
            "instance": name,
            "certified": cert is not None,
            "degree": None if cert is None else cert.degree,
            "multipliers": None if cert is None else len(cert.multipliers),
            "certify_s_median": round(statistics.median(times), 4),
            "recheck_s_median": round(statistics.median(check_times), 4) if check_times else None,
            "json_bytes": size,
        }
        rows.append(row)
        print(f"{name:32s} certified={row['certified']!s:5s} degree={row['degree']!s:4s} "
              f"certify {row['certify_s_median']:7.3f} s  "
              f"re-check {row['recheck_s_median'] or 0:6.3f} s  {size:7d} B")
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps({"machine": platform.platform(), "python":
                                        platform.python_version(), "runs": args.runs,
                                        "results": rows}, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
