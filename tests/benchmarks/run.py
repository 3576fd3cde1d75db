"""Run every benchmark script and write ``BENCHMARKS.md`` at the repository root.

Usage::

    PYTHONPATH=. python tests/benchmarks/run.py [--only NAME ...] [--timeout SECONDS] [--render-only]

Convention for benchmark scripts
--------------------------------
Every ``tests/benchmarks/bench_<name>.py`` is a script that

* accepts ``--out PATH`` and writes one JSON file there, of the form
  ``{"name": str, "rows": [ {column: value, ...}, ... ], "notes": str}``
  (``rows`` rendered as one table, columns the union of the rows' keys in first-seen order;
  ``notes`` printed under it: say what was measured, how often, against what baseline);
* measures medians of repeated runs, and compares against a baseline measured in the same
  process (a ratio), so numbers from different machines stay comparable;
* exits 0 on success (a missed target is a value in the rows, not a failure).

This runner calls each script in turn as a subprocess with
``--out tests/benchmarks/results/<name>.json`` and a per-script timeout (default 15 min).
A failure or timeout is recorded in ``BENCHMARKS.md`` and does not stop the run. Then
``BENCHMARKS.md`` is written from every ``tests/benchmarks/results/*.json`` present. JSON
that does not follow the convention is rendered generically (a dict of scalars as a
two-column table, lists of dicts as tables, anything else as a JSON block).
"""

from __future__ import annotations

import argparse
import datetime as _dt
import json
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
BENCH_DIR = ROOT / "tests" / "benchmarks"
RESULTS = BENCH_DIR / "results"
OUTPUT = ROOT / "BENCHMARKS.md"
DEFAULT_TIMEOUT_S = 15 * 60


def bench_scripts() -> list[Path]:
    return sorted(BENCH_DIR.glob("bench_*.py"))


def script_name(path: Path) -> str:
    return path.stem[len("bench_"):]


def run_script(path: Path, timeout_s: float) -> dict:
    """Run one bench script; return ``{"script", "status", "seconds", "stderr_tail"}``."""
    name = script_name(path)
    out = RESULTS / f"{name}.json"
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT) + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    t0 = time.perf_counter()
    try:
        proc = subprocess.run([sys.executable, str(path), "--out", str(out)], cwd=ROOT, env=env,
                              capture_output=True, text=True, timeout=timeout_s)
        status = "ok" if proc.returncode == 0 else f"failed (exit {proc.returncode})"
        tail = (proc.stderr or "").strip().splitlines()[-5:]
        if proc.stdout:
            sys.stdout.write(proc.stdout)
    except subprocess.TimeoutExpired as err:
        status = f"timeout after {timeout_s:g} s"
        tail = ((err.stderr or b"").decode(errors="replace") if isinstance(err.stderr, bytes)
                else (err.stderr or "")).strip().splitlines()[-5:]
    return {"script": path.name, "status": status, "seconds": round(time.perf_counter() - t0, 1),
            "stderr_tail": "\n".join(tail) if status != "ok" else ""}


# ----------------------------------------------------------------------------- rendering
def _cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.lower().startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def _ram() -> str:
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemTotal:"):
                kb = int(line.split()[1])
                return f"{kb / 1024**2:.1f} GiB"
    except (OSError, ValueError):
        pass
    return "unknown"


def machine_info() -> dict:
    try:
        import numpy

        np_version = numpy.__version__
    except ImportError:  # pragma: no cover
        np_version = "not installed"
    return {"CPU": _cpu_model(), "cores": os.cpu_count(), "RAM": _ram(),
            "Python": platform.python_version(), "numpy": np_version,
            "OS": f"{platform.system()} {platform.release()}",
            "date": _dt.datetime.now().astimezone().strftime("%Y-%m-%d %H:%M %Z")}


def _cell(x) -> str:
    if x is None:
        return ""
    if isinstance(x, bool):
        return "yes" if x else "no"
    if isinstance(x, float):
        if x != x:
            return "nan"
        return f"{x:.4g}" if (abs(x) >= 1e-3 or x == 0) and abs(x) < 1e6 else f"{x:.3e}"
    if isinstance(x, dict):
        # a flat dict reads as "key: value"; anything deeper stays in the JSON file
        s = "; ".join(f"{k}: {_cell(v)}" for k, v in x.items()) if _is_flat(x) else _NESTED
    elif isinstance(x, list):
        s = ", ".join(_cell(v) for v in x) if _is_flat(x) and len(x) <= 8 else _NESTED
    else:
        s = str(x)
    return s.replace("|", "\\|").replace("\n", " ")


_NESTED = "(in the JSON file)"


def _is_flat(x) -> bool:
    vals = x.values() if isinstance(x, dict) else x
    return all(_is_scalar(v) for v in vals)


def _table(rows: list[dict]) -> list[str]:
    cols: list[str] = []
    for r in rows:
        cols += [k for k in r if k not in cols]
    # columns that hold only nested data (raw runs and the like) are left to the JSON file
    cols = [c for c in cols if any(_cell(r.get(c)) != _NESTED for r in rows)]
    out = ["| " + " | ".join(cols) + " |", "|" + "|".join("---" for _ in cols) + "|"]
    for r in rows:
        out.append("| " + " | ".join(_cell(r.get(c)) for c in cols) + " |")
    return out


def _grouped_tables(rows: list[dict]) -> list[str]:
    """One table per ``benchmark`` kind (rows of different kinds share few columns), each with
    only the columns its rows fill."""
    kinds = list(dict.fromkeys(r.get("benchmark") for r in rows))
    if len(kinds) <= 1:
        return _table(rows)
    out: list[str] = []
    for kind in kinds:
        group = [r for r in rows if r.get("benchmark") == kind]
        filled = [{k: v for k, v in r.items() if k != "benchmark"} for r in group]
        cols = [c for c in dict.fromkeys(k for r in filled for k in r)
                if any(r.get(c) not in (None, "") for r in filled)]
        out += ["", f"**{kind}**", ""] + _table([{c: r.get(c) for c in cols} for r in filled])
    return out[1:]


def _is_scalar(x) -> bool:
    return x is None or isinstance(x, (str, int, float, bool))


def render_generic(doc) -> list[str]:
    """Any JSON: lists of dicts as tables, dicts of scalars as key/value tables."""
    if isinstance(doc, list) and doc and all(isinstance(r, dict) for r in doc):
        return _table(doc)
    if isinstance(doc, list) and all(_is_scalar(x) for x in doc):
        return [", ".join(_cell(x) for x in doc) or "(empty)"]
    if isinstance(doc, dict):
        scalars = {k: v for k, v in doc.items() if _is_scalar(v)}
        rest = {k: v for k, v in doc.items() if not _is_scalar(v)}
        lines: list[str] = []
        if scalars:
            lines += _table([{"key": k, "value": v} for k, v in scalars.items()])
        for k, v in rest.items():
            lines += ["", f"**{k}**", ""]
            sub = render_generic(v)
            lines += sub
        return lines
    return [_cell(doc)]


def render_result(path: Path) -> list[str]:
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as err:
        return [f"## {path.stem}", "", f"Could not read `{path.name}`: {err}", ""]
    title = doc.get("name", path.stem) if isinstance(doc, dict) else path.stem
    lines = [f"## {title}", "", f"Source: `tests/benchmarks/results/{path.name}`", ""]
    if isinstance(doc, dict) and isinstance(doc.get("rows"), list):
        rows = [r if isinstance(r, dict) else {"value": r} for r in doc["rows"]]
        lines += _grouped_tables(rows) if rows else ["(no rows)"]
        extra = {k: v for k, v in doc.items() if k not in ("name", "rows", "notes")}
        if extra:
            lines += [""] + render_generic(extra)
        if doc.get("notes"):
            notes = doc["notes"]
            lines += ["", notes if isinstance(notes, str) else _cell(notes)]
    else:
        lines += render_generic(doc)
    return lines + [""]


def write_markdown(runs: list[dict] | None = None) -> Path:
    info = machine_info()
    lines = ["# Benchmarks", "",
             "Generated by `PYTHONPATH=. python tests/benchmarks/run.py` from "
             "`tests/benchmarks/results/*.json`. Numbers are medians of repeated runs, and speeds "
             "are measured as ratios against a baseline in the same process, so they compare across "
             "machines better than absolute times do.", "",
             "Machine:", ""]
    lines += _table([{"key": k, "value": v} for k, v in info.items()]) + [""]
    if runs:
        lines += ["Runs of this invocation:", ""]
        lines += _table([{k: v for k, v in r.items() if k != "stderr_tail"} for r in runs]) + [""]
        for r in runs:
            if r["stderr_tail"]:
                lines += [f"`{r['script']}` {r['status']}; last lines of stderr:", "", "```",
                          r["stderr_tail"], "```", ""]
    files = sorted(RESULTS.glob("*.json")) if RESULTS.is_dir() else []
    if not files:
        lines += ["No results yet.", ""]
    for f in files:
        lines += render_result(f)
    OUTPUT.write_text("\n".join(lines).rstrip() + "\n", encoding="utf-8")
    return OUTPUT


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description="Run tests/benchmarks/bench_*.py and write BENCHMARKS.md.")
    ap.add_argument("--only", nargs="*", default=None, metavar="NAME",
                    help="Run only these scripts (NAME of bench_NAME.py).")
    ap.add_argument("--timeout", type=float, default=DEFAULT_TIMEOUT_S, help="Per-script timeout [s].")
    ap.add_argument("--render-only", action="store_true", help="Do not run; only write BENCHMARKS.md.")
    args = ap.parse_args(argv)
    RESULTS.mkdir(parents=True, exist_ok=True)
    runs: list[dict] = []
    if not args.render_only:
        for path in bench_scripts():
            if args.only is not None and script_name(path) not in args.only:
                continue
            print(f"== {path.name}", file=sys.stderr, flush=True)
            r = run_script(path, args.timeout)
            print(f"   {r['status']} ({r['seconds']} s)", file=sys.stderr, flush=True)
            runs.append(r)
    out = write_markdown(runs)
    print(f"wrote {out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
