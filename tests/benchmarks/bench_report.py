"""Benchmark: generation time of a certification report (Markdown + PDF + figures).

Usage::

    PYTHONPATH=. python tests/benchmarks/bench_report.py [--out tests/benchmarks/results/report.json]

Target: under 3 s per report, for every document kind. Certifies ``examples/touching_zero.toml`` (certified) and
``controllers/presets/highway.toml`` (falsified) once, then renders each report 3 times in
this process (:func:`reports.render_report`, fresh output directory each time; the first
run includes matplotlib's and Typst's start-up) and once cold through the CLI
(``python -m verify.cli report``: interpreter start and imports included). Reports the
median wall clock and the median CPU time of this process (the machine is shared: wall
clock grows with the load average recorded in the notes), and as a baseline measured in
the same process the Markdown-only report (:func:`reports.certification_markdown`: no
figures, no PDF), with the ratio. Then the other kinds, each from one small real run
through the CLI (region, chart, a 3-point sweep, a stress campaign that finds a violation,
simulate of its scenario, pcc and experiment on the track preset): the same timings of
:func:`reports.render_report`, baseline the Markdown of the same document without figures.
Exits 0; a missed target is a value in the rows.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

TARGET_S = 3.0
RUNS = 3
CASES = {"touching_zero": ROOT / "examples" / "touching_zero.toml",
         "highway": ROOT / "controllers" / "presets" / "highway.toml"}


def _certificate(config: Path, out: Path) -> Path:
    from verify.certificate import certificate_from_result, write_certificate
    from verify.config import load_config
    from verify.engine import certify

    doc = certificate_from_result(certify(load_config(config), time_budget=60.0),
                                  command=f"cbfcert certify {config.name}")
    write_certificate(doc, out / "certificate.json")
    return out / "certificate.json"


def _median_time(fn, runs: int) -> tuple[float, float, list[float]]:
    wall, cpu = [], []
    for i in range(runs):
        t0, c0 = time.perf_counter(), time.process_time()
        fn(i)
        wall.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    return statistics.median(wall), statistics.median(cpu), wall


def _cli(*args: object, env: dict) -> None:
    res = subprocess.run([sys.executable, "-m", "verify.cli", *map(str, args)], env=env, cwd=ROOT,
                         capture_output=True, text=True)
    if res.returncode not in (0, 1):
        raise SystemExit(f"cbfcert {' '.join(map(str, args))} failed: {res.stderr[-1000:]}")


def _other_kinds(d: Path) -> list[dict]:
    """Time the report of every other kind, each from one small real run."""
    import reports

    env = dict(os.environ, PYTHONPATH=str(ROOT))
    tz = CASES["touching_zero"]
    track = ROOT / "controllers" / "presets" / "track.toml"
    _cli("region", tz, "--out", d / "region", "--time-budget", "20", "--workers", "1",
         "--tightness", "0.9", env=env)
    _cli("chart", tz, "--out", d / "chart", "--time-budget", "20", "--workers", "1",
         "--tightness", "0.9", env=env)
    _cli("sweep", tz, "--over", "gamma=0.2:1.5:3", "--workers", "1", "--out", d / "sweep", env=env)
    _cli("stress", tz, "--trials", "20", "--duration", "10", "--lag", "0.5", "--dt-c", "0.2", "--lag-start", "zero",
         "--out", d / "stress", env=env)
    _cli("simulate", d / "stress" / "scenario.json", "--config", tz, "--out", d / "sim", env=env)
    _cli("pcc", "track", "--config", "track", "--out", d / "pcc", env=env)
    _cli("experiment", "track", "--runs", "1", "--out", d / "exp", env=env)
    files = {"region": (d / "region" / "region.json", None), "chart": (d / "chart" / "chart.json", None),
             "sweep": (d / "sweep" / "sweep.jsonl", tz), "stress": (d / "stress" / "stress.json", None),
             "simulation": (d / "sim" / "scenario.summary.json", tz),
             "pcc": (d / "pcc" / "pcc.json", track), "experiment": (d / "exp" / "experiment.json", None)}
    rows = []
    for kind, (path, cfg) in files.items():
        doc = reports.load_result(path)

        def full(i: int) -> None:
            reports.render_report(doc, d / f"{kind}-run{i}", base_dir=path.parent, config_path=cfg)

        med, cpu, wall = _median_time(full, RUNS)
        base, _, _ = _median_time(lambda i: reports.markdown_from_model(
            reports.build_model(doc, base_dir=path.parent, figures=False, config_path=cfg)), RUNS)
        pdf = d / f"{kind}-run0" / "report.pdf"
        from pypdf import PdfReader

        pages = len(PdfReader(str(pdf)).pages)
        problems = len(reports.layout_problems(pdf))
        rows.append({"benchmark": "report md+pdf+figures", "instance": f"{kind} ({path.name})",
                     "verdict": reports.build_model(doc, base_dir=path.parent, figures=False,
                                                    config_path=cfg).verdict.label,
                     "pages": pages, "layout_problems": problems, "runs": RUNS,
                     "median_s": round(med, 3), "cpu_median_s": round(cpu, 3),
                     "runs_s": ", ".join(f"{t:.3f}" for t in wall),
                     "markdown_only_s": round(base, 4), "ratio_to_markdown": round(med / base, 1),
                     "target": f"< {TARGET_S:g} s", "meets_target": med < TARGET_S})
        print(f"{kind:14s}: median {med:.3f} s (CPU {cpu:.3f} s; runs {rows[-1]['runs_s']}), "
              f"{pages} pages, {problems} layout problems, Markdown only {base:.4f} s, target < "
              f"{TARGET_S:g} s: {'met' if med < TARGET_S else 'MISSED'}")
    return rows


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(ROOT / "tests" / "benchmarks" / "results" / "report.json"))
    args = ap.parse_args()
    import reports

    rows = []
    with tempfile.TemporaryDirectory() as td:
        tmp = Path(td)
        for name, cfg in CASES.items():
            (tmp / name).mkdir()
            cert = _certificate(cfg, tmp / name)
            doc = reports.load_result(cert)
            written: dict = {}

            def full(i: int) -> None:
                written.update(reports.render_report(doc, tmp / name / f"run{i}"))

            med, cpu, wall = _median_time(full, RUNS)
            base, _, _ = _median_time(lambda i: reports.certification_markdown(doc), RUNS)
            env = dict(os.environ, PYTHONPATH=str(ROOT))
            t0 = time.perf_counter()
            subprocess.run([sys.executable, "-m", "verify.cli", "report", str(cert), "--out",
                            str(tmp / name / "cli")], check=True, env=env, cwd=ROOT,
                           capture_output=True)
            cold = time.perf_counter() - t0
            rows.append({"benchmark": "report md+pdf+figures", "instance": name,
                         "verdict": doc["verdict"], "files": len(written), "runs": RUNS,
                         "median_s": round(med, 3), "cpu_median_s": round(cpu, 3),
                         "runs_s": ", ".join(f"{t:.3f}" for t in wall),
                         "markdown_only_s": round(base, 4), "ratio_to_markdown": round(med / base, 1),
                         "cli_cold_s": round(cold, 3), "target": f"< {TARGET_S:g} s",
                         "meets_target": med < TARGET_S})
            print(f"{name:14s} ({doc['verdict']}): median {med:.3f} s (CPU {cpu:.3f} s; runs "
                  f"{rows[-1]['runs_s']}), Markdown only {base:.4f} s, CLI cold {cold:.3f} s, "
                  f"target < {TARGET_S:g} s: {'met' if med < TARGET_S else 'MISSED'}")
        rows += _other_kinds(tmp / "kinds")
    load = os.getloadavg()[0]
    out = {"name": "report", "rows": rows, "notes": (
        f"Every document kind; certificates: render_report(certificate, dir) with formats md+pdf: 3 figures (PNG + SVG, matplotlib "
        f"Agg), Markdown, PDF (Typst, bundled fonts). Median of {RUNS} in-process runs (the first "
        "includes matplotlib/Typst start-up), wall clock and CPU time of the process; baseline: "
        "the Markdown-only report in the same process. cli_cold_s: one `python -m verify.cli "
        f"report` run, interpreter start and imports included. Load average (1 min) at the end: "
        f"{load:.2f} on {os.cpu_count()} CPUs.")}
    path = Path(args.out)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(out, indent=1) + "\n")
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
