"""``render_report``: result document -> figures -> document model -> Markdown and PDF.

Atomic: everything is written into a scratch directory next to the target (same file
system) and moved into place only when every file was written, so a failure never
leaves half a report; a malformed or tampered document is rejected before anything is
written (:class:`~controllers.errors.CertificateError`).
"""

from __future__ import annotations

import os
import shutil
import tempfile
from collections.abc import Iterable, Mapping
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import Any

from controllers.errors import CertificateError, ConfigError

from ._params import setup_from_parameters
from ._validate import validate_document
from .certification import certification_model
from .generic import generic_model
from .markdown import markdown_from_model
from .model import Report

__all__ = ["FORMATS", "MD_NAME", "PDF_NAME", "render_report", "parse_formats", "build_model"]

#: Output formats.
FORMATS = ("md", "pdf")
MD_NAME = "report.md"
PDF_NAME = "report.pdf"
_FIG_PREFIX = "fig_"


def parse_formats(formats: str | Iterable[str]) -> tuple[str, ...]:
    """``"md,pdf"`` or ``("md", "pdf")`` -> a tuple of known formats (ConfigError otherwise)."""
    items = formats.split(",") if isinstance(formats, str) else list(formats)
    out: list[str] = []
    for f in items:
        f = str(f).strip().lower()
        if not f:
            continue
        if f not in FORMATS:
            raise ConfigError(f"--format {f!r}: unknown report format; choose from "
                              f"{', '.join(FORMATS)} (comma-separated, e.g. md,pdf)")
        if f not in out:
            out.append(f)
    if not out:
        raise ConfigError("--format: empty; give md, pdf or md,pdf")
    return tuple(out)


def _render_versions() -> dict[str, str]:
    out = {}
    for name in ("matplotlib", "typst"):
        try:
            out[name] = version(name)
        except PackageNotFoundError:
            out[name] = "not installed"
    return out


def _certification_figures(doc: Mapping[str, Any], work: Path) -> tuple[dict, Any]:
    import matplotlib

    matplotlib.use("Agg", force=False)
    from . import figures as F

    setup = setup_from_parameters(doc)
    grid = F.margin_grid(setup)
    figs: dict[str, tuple[str, str | None]] = {}

    def names(pair) -> tuple[str, str]:
        return pair[0].name, pair[1].name

    figs["controller"] = names(F.controller_figure(setup, work / f"{_FIG_PREFIX}controller"))
    figs["cbf_margin"] = names(F.cbf_margin_figure(setup, grid, work / f"{_FIG_PREFIX}cbf_margin",
                                                   doc.get("counterexample")))
    pre = doc["preliminary"]["cbf_valid_under_limits"]
    val = F.cbf_validity_figure(setup, grid, work / f"{_FIG_PREFIX}cbf_validity",
                                pre.get("witness"))
    if val is not None:
        figs["cbf_validity"] = names(val)
    return figs, setup


def _generic_figures(doc: Mapping[str, Any], work: Path,
                     base_dir: Path | None) -> list[tuple[str, str | None, str]]:
    out = []
    for i, f in enumerate(doc.get("figures") or ()):
        path = f.get("path") if isinstance(f, Mapping) else f
        cap = (f.get("caption") if isinstance(f, Mapping) else None) or Path(path).stem.replace("_", " ")
        src = Path(path)
        if not src.is_absolute() and base_dir is not None:
            src = base_dir / src
        if not src.is_file():
            raise CertificateError(f"figures[{i}] = {path!r}: no such PNG file (looked at {src}); "
                                   "keep the figures next to the result file")
        with open(src, "rb") as fh:
            if fh.read(8) != b"\x89PNG\r\n\x1a\n":
                raise CertificateError(f"figures[{i}] = {path!r}: not a PNG file")
        png = f"{_FIG_PREFIX}{i + 1}_{src.stem}.png"
        shutil.copyfile(src, work / png)
        svg = None
        if src.with_suffix(".svg").is_file():
            svg = f"{_FIG_PREFIX}{i + 1}_{src.stem}.svg"
            shutil.copyfile(src.with_suffix(".svg"), work / svg)
        out.append((png, svg, str(cap)))
    return out


def build_model(doc: Mapping[str, Any], work_dir: Path | None = None, *,
                base_dir: Path | None = None, figures: bool = True,
                config_path: Path | None = None) -> Report:
    """Validate ``doc`` and build its :class:`Report`, drawing figures into ``work_dir``.

    With ``figures=False`` (or no ``work_dir``) no figure is drawn or copied.
    ``config_path`` names the configuration of a result file that does not record its
    hash (sweep.jsonl, pcc.json, *.summary.json): the report states its SHA-256 as given
    at report time.
    """
    validate_document(doc)
    versions = _render_versions()
    draw = figures and work_dir is not None
    if doc["kind"] == "certification":
        figs, setup = (_certification_figures(doc, work_dir) if draw else ({}, None))
        return certification_model(doc, figures=figs, render_versions=versions, setup=setup)
    from .documents import BUILDERS, Context

    builder = BUILDERS.get(doc["kind"])
    if builder is not None:
        import matplotlib

        matplotlib.use("Agg", force=False)
        ctx = Context(work=work_dir if draw else None, base_dir=base_dir, versions=versions,
                      config_path=None if config_path is None else Path(config_path))
        return builder(doc, ctx)
    figs_g = _generic_figures(doc, work_dir, base_dir) if draw else []
    return generic_model(doc, figures=figs_g, render_versions=versions)


def _nearest_existing(p: Path) -> Path:
    p = p.absolute()
    while not p.exists():
        p = p.parent
    return p


def render_report(doc: dict, out_dir: Path, formats: Iterable[str] | str = FORMATS, *,
                  base_dir: Path | None = None, config_path: Path | None = None,
                  md_name: str = MD_NAME, pdf_name: str = PDF_NAME) -> dict[str, Path]:
    """Render a result document into ``out_dir``: ``report.md``, ``report.pdf``, figures.

    Parameters
    ----------
    doc : dict
        A result document (``kind``: ``certification``, ``region``, ``sweep``, ``stress``
        or ``experiment``), e.g. the ``certificate.json`` of ``cbfcert certify``.
    out_dir : Path
        Target directory (created if needed; existing files of the same names are replaced).
    formats : iterable of str or str
        ``"md"`` and/or ``"pdf"`` (or ``"md,pdf"``). Figures (PNG + SVG) are written for both.
    base_dir : Path, optional
        Directory that relative paths under ``doc["figures"]`` are relative to.
    config_path : Path, optional
        The configuration of a result file that does not record its hash.
    md_name, pdf_name : str
        File names of the Markdown and the PDF.

    Returns
    -------
    dict of str to Path
        ``{"md": ..., "pdf": ..., "figure:<file name>": ...}`` of the written files.

    Raises
    ------
    CertificateError
        The document is malformed (missing keys, wrong types), tampered (digest mismatch) or
        its parameters do not rebuild; nothing is written.
    ConfigError
        Unknown format.
    """
    fmts = parse_formats(formats)
    validate_document(doc)
    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise ConfigError(f"--out {out_dir}: exists and is not a directory")
    anchor = _nearest_existing(out_dir.parent if not out_dir.exists() else out_dir)
    work = Path(tempfile.mkdtemp(prefix=".cbfcert-report-", dir=anchor))
    try:
        report = build_model(doc, work, base_dir=base_dir, config_path=config_path)
        produced: dict[str, str] = {}
        if "md" in fmts:
            (work / md_name).write_text(markdown_from_model(report), encoding="utf-8")
            produced["md"] = md_name
        if "pdf" in fmts:
            from .pdf import pdf_from_model

            pdf_from_model(report, work, name=pdf_name)
            produced["pdf"] = pdf_name
        for n in report.figures:
            produced[f"figure:{n}"] = n
        # every file is complete: move into place
        if not out_dir.exists():
            out_dir.parent.mkdir(parents=True, exist_ok=True)
            stray = set(os.listdir(work)) - set(produced.values())
            for s in stray:
                (work / s).unlink()
            umask = os.umask(0)
            os.umask(umask)
            os.chmod(work, 0o777 & ~umask)  # mkdtemp made it private (0700)
            os.replace(work, out_dir)
        else:
            for n in produced.values():
                os.replace(work / n, out_dir / n)
    finally:
        if work.exists():
            shutil.rmtree(work, ignore_errors=True)
    return {k: out_dir / n for k, n in produced.items()}
