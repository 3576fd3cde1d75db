"""``cbfcert certify CONFIG``: prove or falsify the CBF condition, write certificate and report.

Exit codes: 0 certified (also with tolerance), 1 falsified, 3 inconclusive, 2 bad input.
"""

from __future__ import annotations

import json
import shlex
import sys
import time
from pathlib import Path

import click

from controllers.errors import ConfigError
from controllers.exact import fraction_str, parse_fraction

from ._implementation import implementation_options, with_implementation
from ._options import (
    TIME_BUDGET, default_out, detail, headline, output_options, progress_enabled,
    complete_config,
)

__all__ = ["command"]


def _three(holds: bool | None) -> str:
    """A preliminary check in words: holds (proven), fails (exact witness), undecided (neither)."""
    return {True: "holds", False: "fails"}.get(holds, "undecided")  # type: ignore[arg-type]


@click.command("certify")
@click.argument("config", metavar="CONFIG", shell_complete=complete_config)
@implementation_options
@click.option("--out", "out_dir", default=None, metavar="DIR",
              help="Directory for certificate.json and report.md. Default: out/<name>/certify.")
@click.option("--tolerance", default=None, metavar="EPS",
              help="Allow certified-with-tolerance: prove m >= -EPS [m/s] (exact rational, e.g. 1/1000). "
                   "Default: exact (no tolerance).")
@click.option("--time-budget", default=120.0, show_default=True, type=TIME_BUDGET,
              help="Wall-clock budget for the provers [s]; undecided pieces make the verdict inconclusive.")
@click.option("--pdf", is_flag=True, help="Also write report.pdf (typst, offline) next to report.md.")
@click.option("--no-report", "no_report", is_flag=True,
              help="Write certificate.json only: no report.md and no figures (the report needs matplotlib "
                   "and takes seconds; cbfcert report certificate.json writes it later). Default: write the report.")
@click.option("--worst-counterexample", "worst_counterexample", is_flag=True,
              help="When falsified, search on for the worst counterexample (random and refinement states, "
                   "exactly confirmed) instead of stopping at the first exactly confirmed one. "
                   "Default: the first exactly confirmed counterexample.")
@click.option("--cross-check", "cross_check", type=click.Choice(["z3"]), default=None,
              help="Second opinion: decide every piece again with Z3 (nonlinear real arithmetic); "
                   "a disagreement is an error naming the piece. Default: no second opinion.")
@output_options()
def command(config: str, out_dir: str | None, as_json: bool, tolerance: str | None,
            time_budget: float, pdf: bool, cross_check: str | None = None,
            implementation: dict | None = None, no_report: bool = False,
            worst_counterexample: bool = False) -> int:
    """Certify the CBF condition for the saturated CCC of CONFIG (a TOML parameter file, or a
    shipped name: cbfcert presets)."""
    from controllers.files import check_output_dir

    from ..certificate import certificate_from_result, write_certificate
    from ..config import load_config
    from ..engine import certify

    cfg = with_implementation(load_config(config), implementation or {})
    eps = None
    if tolerance is not None:
        eps = parse_fraction(tolerance, "--tolerance")
        if eps <= 0:
            raise ConfigError(f"--tolerance = {tolerance}: must be > 0 (m/s)")
    if no_report and pdf:
        raise ConfigError("--no-report with --pdf: the PDF is a report; give one of them")
    out = check_output_dir(Path(out_dir) if out_dir else default_out(cfg.name, "certify"))  # before the work
    t0 = time.perf_counter()
    progress = None
    prog_ctx = None
    if progress_enabled(as_json):
        from rich.console import Console
        from rich.progress import Progress

        prog_ctx = Progress(console=Console(stderr=True), transient=True)
        task = prog_ctx.add_task("certifying", total=1)

        def progress(phase: str, done: int, total: int) -> None:
            if time.perf_counter() - t0 > 1.0:
                prog_ctx.update(task, description=phase, completed=done, total=max(total, 1))

        prog_ctx.start()
    try:
        result = certify(cfg, tolerance=eps, time_budget=time_budget, progress=progress,
                         worst_counterexample=worst_counterexample)
    finally:
        if prog_ctx is not None:
            prog_ctx.stop()
    xcheck = None
    if cross_check == "z3":
        from ..z3_check import cross_check as z3_cross_check

        xcheck = z3_cross_check(result, timeout_s=30)  # raises Z3DisagreementError (exit 2)
    command_line = "cbfcert " + " ".join(shlex.quote(a) for a in sys.argv[1:]) if sys.argv else ""
    doc = certificate_from_result(result, command=command_line)
    cert_path = out / "certificate.json"
    write_certificate(doc, cert_path)
    written: dict = {}
    if not no_report:  # importing reports (matplotlib) and drawing the figures dominate the wall time
        from reports import render_report

        # one pipeline for Markdown and PDF (same facts, same figures); see reports.render_report
        written = render_report(doc, out, formats=("md", "pdf") if pdf else ("md",))
    cx = result.counterexample
    if as_json:
        click.echo(json.dumps({
            "verdict": result.verdict.value,
            "tolerance": None if result.tolerance is None else fraction_str(result.tolerance),
            "counterexample": None if cx is None else {
                "h": fraction_str(cx.h), "v": fraction_str(cx.v), "v1": fraction_str(cx.v1),
                "a1": fraction_str(cx.a1), "margin": fraction_str(cx.margin), "exact": cx.exact,
                "search": "worst-found" if worst_counterexample else "first-confirmed"},
            # three-valued like the certificate: true holds, false fails, null undecided
            "cbf_valid_under_limits": result.cbf_valid.holds,
            "collision_free_set": result.collision_free.holds,
            "pieces": len(result.piece_set.pieces),
            # what the verdict is about: the certificate's implementation block (parameters, E,
            # s0, n, eps, A; docs/implementation.md), null for the ideal loop
            "implementation": doc["claim"].get("implementation"),
            "seconds": round(result.seconds, 4),
            "certificate": str(cert_path),
            "files": [str(cert_path), *(str(p) for p in written.values())],
            **({} if xcheck is None else {"cross_check": {
                k: xcheck[k] for k in ("solver", "agree", "proven", "counterexample", "unknown",
                                       "skipped", "compared", "seconds", "counterexample_margin")}}),
        }))
    else:
        headline(f"{config}: {result.verdict.value.upper()} ({len(result.piece_set.pieces)} pieces, "
                 f"{result.seconds:.2f} s)")
        if not cfg.implementation.is_ideal:
            click.echo("  " + _implementation_line(cfg, result))
        for phase, sec in sorted(result.timings.items(), key=lambda kv: -kv[1]):
            detail(f"  time in {phase}: {sec:.3f} s")
        for oc in sorted(result.outcomes, key=lambda o: -o.proof.seconds)[:20]:
            detail(f"  piece {oc.piece.id}: {oc.proof.status.value} by {oc.proof.method or '-'} "
                   f"in {oc.proof.seconds:.3f} s ({oc.proof.boxes} boxes)")
        a1 = result.assumption1
        if a1 is not None:
            click.echo(f"  Assumption 1: {a1.verdict.value}")
        click.echo(f"  rho valid CBF under limits: {_three(result.cbf_valid.holds)}; collision-free set: "
                   f"{_three(result.collision_free.holds)}")
        if cx is not None:
            fz = result.falsifier
            which = "" if fz is None else (" (the worst found)" if worst_counterexample else " (the first confirmed)")
            margin = (f"margin = {fraction_str(cx.margin)} (≈ {float(cx.margin):.4g}) < 0" if cx.exact else
                      f"margin <= {fraction_str(cx.margin)} (≈ {float(cx.margin):.4g}) < 0 (rigorous bound: "
                      "rho is irrational here)")
            click.echo(f"  counterexample{which}: h = {fraction_str(cx.h)} m, v = {fraction_str(cx.v)} m/s, "
                       f"v1 = {fraction_str(cx.v1)} m/s, a1 = {fraction_str(cx.a1)} m/s^2: {margin}")
            click.echo(f"    CCC commands {float(cx.u_ccc):.4g} m/s^2 (applied {float(cx.u_eff):.4g}); "
                       + (f"the condition allows at most {float(cx.u_allowed):.4g} m/s^2"
                          if cx.u_allowed is not None else ""))
        if result.tolerance is not None:
            click.echo(f"  with tolerance {fraction_str(result.tolerance)}: proven m >= -{fraction_str(result.tolerance)} "
                       f"on the inflated set b >= -{fraction_str(result.tolerance / cfg.gamma)} m, which is invariant "
                       "relative to D; C itself is NOT shown invariant")
        for note in result.notes:
            if note.startswith("the claim under tolerance ") and result.tolerance is None:
                click.echo(f"  {note}")
        if xcheck is not None:
            click.echo(f"  cross-check ({xcheck['solver']}): agrees; Z3 proved {xcheck['proven']}, found "
                       f"p < 0 on {xcheck['counterexample']}, no opinion on {xcheck['unknown']} piece(s) "
                       f"({xcheck['compared']} compared with the engine, {xcheck['seconds']:.2f} s)")
        click.echo(f"  certificate: {cert_path}")
        if no_report:
            click.echo("  report:      not written (--no-report); cbfcert report " + shlex.quote(str(cert_path))
                       + " writes it")
        else:
            click.echo(f"  report:      {written['md']}" + (f", {written['pdf']}" if "pdf" in written else ""))
        figures = [p for k, p in written.items() if k.startswith("figure:")]
        if figures:
            click.echo(f"  figures:     {len(figures)} files in {out}")
    return result.verdict.exit_code


def _implementation_line(cfg, result) -> str:
    """The implementation the verdict is about (docs/implementation.md), in one line."""
    from controllers.implementation import IMPLEMENTATION_KEYS

    from ..robust import robust_condition

    rc = robust_condition(cfg)
    im = ", ".join(f"{k} = {fraction_str(x)} {IMPLEMENTATION_KEYS[k][1]}"
                   for k, x in cfg.implementation.as_mapping().items() if x)
    eps = fraction_str(rc.eps) if len(fraction_str(rc.eps)) <= 12 else f"{float(rc.eps):.4g} (exact rational)"
    line = f"implementation: {im}: robust condition (R), command age A = {fraction_str(rc.age)} s, lag weight eps = {eps}"
    bad = next((n for n in result.notes if n.startswith("the robust condition (R) fails exactly")), None)
    return line + (f"; {bad.split(':')[0]}" if bad else "")
