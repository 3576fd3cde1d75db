"""``cbfcert case CONFIG --out DIR [--pdf]``: one safety case per configuration.

Runs, or reuses when DIR already holds them for the same configuration hash, every
analysis the toolkit has for CONFIG, each into its own directory under DIR:

* ``certificate/`` -- ``cbfcert certify`` (Assumption 1, the preliminary checks and the CBF
  certificate), then re-checked exactly by ``cbfcert verify-certificate``;
* ``chart/`` -- ``cbfcert chart``: stability, string stability and the certified gain region
  (``region.json``, also re-checked) with the configuration's gains marked;
* ``stress/`` -- a short ``cbfcert stress`` campaign (sampling, lag, V2X effects, cut-ins);
* ``pcc/`` -- with a route, ``cbfcert pcc`` (the nominal speed profile).

It writes ``DIR/case.json`` (kind ``case``: the verdicts, what the evidence covers and
what it does not, the evidence files with their SHA-256 digests) and ``DIR/case.md``
(with ``--pdf`` also ``DIR/case.pdf``): the document a user hands to a reviewer.

Exit codes: 0 every check passed, 1 a check failed (falsified / violated / refuted),
2 bad input, 3 something is undecided.
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import io
import json
import platform
import shlex
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import click

from ._options import (
    TIME_BUDGET, Real, Whole, default_out, headline, output_options, progress_enabled,
    complete_config,
)

__all__ = ["command", "NOT_COVERED"]

#: What no analysis of the case establishes today (listed in every safety case).
NOT_COVERED = (
    "controller sampling and zero-order hold: the certificate is for the continuous-time loop "
    "(the stress campaign samples it, but a search is not a proof)",
    "actuator and powertrain lag (searched by the stress campaign only when --lag is given)",
    "sensor noise, bias and delay of radar and GPS",
    "V2X packet loss and latency",
    "road grade and drag not compensated by the low-level controller",
    "lead vehicles outside the domain D (speeds or accelerations beyond the stated ranges)",
)


def _digest(path: Path) -> str:
    from reports import file_digest

    return file_digest(path)


def _quiet(fn: Callable[[], Any]) -> tuple[Any, str]:
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        rv = fn()
    return rv, buf.getvalue()


def _run(cmd: click.Command, args: list[str]) -> tuple[int, str]:
    rv, out = _quiet(lambda: cmd.main(args=args, prog_name="cbfcert", standalone_mode=False))
    return (rv if isinstance(rv, int) else 0), out


def _load(path: Path) -> dict:
    return json.loads(path.read_text(encoding="utf-8"))


def _previous(out: Path, sha: str) -> dict[str, dict]:
    """Entries of an earlier case.json for the same configuration whose files are unchanged."""
    p = out / "case.json"
    if not p.is_file():
        return {}
    try:
        old = _load(p)
    except (OSError, json.JSONDecodeError):
        return {}
    if (old.get("config") or {}).get("sha256") != sha:
        return {}
    digests = {e["file"]: e["sha256"] for e in old.get("evidence") or [] if isinstance(e, dict)}
    keep: dict[str, dict] = {}
    for e in old.get("entries") or []:
        files = e.get("evidence") or []
        if files and all((out / f).is_file() and digests.get(f) == _digest(out / f) for f in files):
            keep[e["step"]] = e
    return keep


@click.command("case")
@click.argument("config", metavar="CONFIG", shell_complete=complete_config)  # a TOML file or a preset name
@click.option("--out", "out_dir", default=None, metavar="DIR",
              help="Directory of the safety case. Default: out/<name>/case.")
@click.option("--pdf", is_flag=True, help="Also write DIR/case.pdf (typst, offline).")
@click.option("--route", default=None, metavar="ROUTE",
              help="Route for the PCC profile (CSV or bundled name). Default: the bundled route "
                   "of the configuration's name when it has a [pcc] section; 'none' skips it.")
@click.option("--time-budget", default=30.0, show_default=True, type=TIME_BUDGET,
              help="Budget of each proof step (certificate, gain region) [s].")
@click.option("--trials", default=30, show_default=True, type=Whole(1, 1_000_000),
              help="Stress campaign: Hypothesis examples.")
@click.option("--duration", default=15.0, show_default=True, type=Real(0, 3600, lo_open=True, unit="s"),
              help="Stress campaign: scenario length [s].")
@click.option("--rerun", is_flag=True, help="Run every step again even if DIR holds it.")
@output_options('Print {"verdict", "entries", "seconds", "files"} (the case files written).')
def command(config: str, out_dir: str | None, pdf: bool, route: str | None, time_budget: float,
            trials: int, duration: float, rerun: bool, as_json: bool = False) -> int:
    """Build the safety case of CONFIG in DIR: certificate, gain region and chart, stress, PCC."""
    from controllers.errors import ConfigError
    from reports import canonical_digest, render_report

    from ..config import load_config
    from . import certify as c_certify
    from . import chart as c_chart
    from . import pcc as c_pcc
    from . import stress as c_stress
    from . import verify_certificate as c_verify

    if time_budget <= 0:
        raise ConfigError(f"--time-budget = {time_budget}: must be > 0 (s)")
    if not Path(config).exists():
        from controllers.presets import preset_names, preset_path

        if config in preset_names():  # a preset name: its bundled file
            config = str(preset_path(config))
    cfg = load_config(config)
    sha = cfg.sha256
    out = Path(out_dir) if out_dir is not None else default_out(cfg.name, "case")
    out.mkdir(parents=True, exist_ok=True)
    reuse = {} if rerun else _previous(out, sha)
    if route is None and cfg.pcc is not None:
        from controllers.routes import ROUTE_NAMES

        route = cfg.name if cfg.name in ROUTE_NAMES else None
    if route is not None and route.lower() == "none":
        route = None
    entries: list[dict[str, Any]] = []
    t_all = time.perf_counter()

    def step(name: str, run: Callable[[], dict[str, Any]]) -> dict[str, Any]:
        if name in reuse:
            e = dict(reuse[name])
            e["reused"] = True
            certs = {"certificate": "certificate/certificate.json", "chart": "chart/region.json"}
            if name in certs:  # a reused certificate is re-checked all the same (no solver: fast)
                rc, _ = _run(c_verify.command, [str(out / certs[name])])
                e["rechecked"] = rc == 0
            say(f"  {name}: reused ({e['verdict']}"
                + (", re-checked" if e.get("rechecked") else "") + ")")
        else:
            t0 = time.perf_counter()
            e = run()
            e["step"], e["reused"] = name, False
            e["seconds"] = round(time.perf_counter() - t0, 3)
            say(f"  {name}: {e['verdict']} ({e['seconds']:.1f} s)")
        entries.append(e)
        return e

    def say(line: str) -> None:
        """A step line: on stdout as the case is built; with --json on stderr when it is a
        terminal (or with --verbose), so stdout holds the one JSON object."""
        if not as_json:
            click.echo(line)
        elif progress_enabled():
            click.echo(line, err=True)

    say(f"cbfcert case {config} (configuration SHA-256 {sha[:16]}...)")

    def run_certificate() -> dict[str, Any]:
        d = out / "certificate"
        _run(c_certify.command, [config, "--out", str(d), "--time-budget", str(time_budget)])
        cert = _load(d / "certificate.json")
        rc, _ = _run(c_verify.command, [str(d / "certificate.json")])
        return {"name": "CBF certificate", "verdict": cert["verdict"], "rechecked": rc == 0,
                "evidence": ["certificate/certificate.json"]}

    cert_e = step("certificate", run_certificate)
    cert = _load(out / "certificate/certificate.json")
    a1 = (cert.get("preliminary") or {}).get("assumption1")
    entries.insert(len(entries) - 1, {
        "step": "assumption1", "name": "Assumption 1 (d rho/dv > 0 on D)",
        "verdict": a1["verdict"] if a1 else "not checked", "reused": cert_e["reused"],
        "rechecked": cert_e.get("rechecked", False), "evidence": ["certificate/certificate.json"],
        "words": (a1 or {}).get("method", "")})
    say(f"  assumption1: {entries[-2]['verdict']} (from the certificate)")

    def run_chart() -> dict[str, Any]:
        d = out / "chart"
        _run(c_chart.command, [config, "--out", str(d), "--time-budget", str(time_budget),
                               "--workers", "1", "--tightness", "0.95"])
        ch = _load(d / "chart.json")
        rc, _ = _run(c_verify.command, [str(d / "region.json")])
        reg = _load(d / "region.json")
        return {"name": "Gain region and safety + stability chart",
                "verdict": str(reg.get("status")), "rechecked": rc == 0,
                "gains": ch["point"], "evidence": ["chart/chart.json", "chart/region.json"]}

    step("chart", run_chart)

    def run_stress() -> dict[str, Any]:
        d = out / "stress"
        _run(c_stress.command, [config, "--out", str(d), "--trials", str(trials),
                                "--duration", str(duration), "--json"])
        st = _load(d / "stress.json")
        ev = ["stress/stress.json"] + (["stress/scenario.json"] if (d / "scenario.json").is_file()
                                       and st.get("violated") else [])
        return {"name": "Closed-loop stress campaign", "verdict": st["verdict"], "evidence": ev}

    step("stress", run_stress)
    if route is not None:
        def run_pcc() -> dict[str, Any]:
            d = out / "pcc"
            _run(c_pcc.command, [route, "--config", config, "--out", str(d)])
            pc = _load(d / "pcc.json")
            ev = ["pcc/pcc.json"] + (["pcc/profile.csv"] if (d / "profile.csv").is_file() else [])
            return {"name": f"PCC speed profile on route {route}", "verdict": pc["status"],
                    "evidence": ev}

        step("pcc", run_pcc)
    files = sorted({f for e in entries for f in e["evidence"]})
    evidence = [{"file": f, "sha256": _digest(out / f), "bytes": (out / f).stat().st_size}
                for f in files]
    from importlib.metadata import PackageNotFoundError, version

    tool = {"python": platform.python_version()}
    try:
        tool["cbfcert"] = version("cbfcert")
    except PackageNotFoundError:
        tool["cbfcert"] = "0.1.0+checkout"
    doc: dict[str, Any] = {
        "kind": "case", "schema_version": "1",
        "created_utc": _dt.datetime.now(_dt.timezone.utc).replace(microsecond=0).isoformat(),
        "command": "cbfcert " + " ".join(shlex.quote(a) for a in sys.argv[1:]) if sys.argv else "",
        "tool": tool,
        "config": {"name": cfg.name, "path": str(config), "sha256": sha, "text": cfg.source_text},
        "route": route,
        "entries": entries,
        "not_covered": list(NOT_COVERED),
        "evidence": evidence,
        "budgets": {"time_budget": time_budget, "trials": trials, "duration": duration},
        "seconds": round(time.perf_counter() - t_all, 3),
    }
    doc["digest"] = canonical_digest(doc)
    from controllers.files import atomic_write_text

    atomic_write_text(out / "case.json", json.dumps(doc, indent=1, ensure_ascii=False) + "\n")
    written = render_report(doc, out, formats=("md", "pdf") if pdf else ("md",), base_dir=out,
                            md_name="case.md", pdf_name="case.pdf")
    from reports import case_verdict

    verdict, _ = case_verdict(doc)
    code = {"good": 0, "bad": 1}.get(verdict_tone(verdict), 3)
    if as_json:
        click.echo(json.dumps({"verdict": verdict, "seconds": doc["seconds"],
                               "entries": [{k: e.get(k) for k in ("step", "name", "verdict", "reused", "rechecked")}
                                           for e in entries],
                               "files": [str(out / "case.json"), *(str(p) for p in written.values())]}))
        return code
    headline(f"{config}: safety case {verdict.upper()} ({doc['seconds']:.1f} s)")
    click.echo(f"  case: {out / 'case.json'}")
    for key in ("md", "pdf"):
        if key in written:
            click.echo(f"  {key}: {written[key]}")
    return code


def verdict_tone(verdict: str) -> str:
    from reports.model import tone_of

    return tone_of(verdict)
