"""PDF rendering of the document model with Typst (the ``typst`` PyPI package).

Offline and self-contained: the template ``reports/templates/report.typ`` reads the model
as JSON and typesets it with the fonts bundled in the ``typst`` package (system fonts are
ignored, so the PDF looks the same on every machine; no TeX, no network). Figures are the
PNG files named in the model, in the same directory.
"""

from __future__ import annotations

import datetime as _dt
import json
from importlib import resources
from pathlib import Path

from .model import Report

__all__ = ["TEMPLATE", "template_text", "pdf_from_model"]

#: File name of the Typst template inside ``reports/templates``.
TEMPLATE = "report.typ"


def template_text(name: str = TEMPLATE) -> str:
    """The Typst template source shipped in ``reports/templates``."""
    return resources.files("reports.templates").joinpath(name).read_text(encoding="utf-8")


def _timestamp(created: str) -> int | None:
    try:
        t = _dt.datetime.fromisoformat(created)
    except (TypeError, ValueError):
        return None
    if t.tzinfo is None:
        t = t.replace(tzinfo=_dt.timezone.utc)
    return int(t.timestamp())


def pdf_from_model(report: Report, work_dir: Path, *, name: str = "report.pdf") -> Path:
    """Typeset ``report`` into ``work_dir / name``.

    Parameters
    ----------
    report : Report
        The document model; its figures must already be in ``work_dir``.
    work_dir : Path
        A scratch directory (Typst's root: the template can read nothing outside it).
    name : str
        Output file name.

    Returns
    -------
    Path
        The written PDF.

    Raises
    ------
    RuntimeError
        Typst failed or warned (a bug in the template or the model builder, not a user
        error): a warning (unknown font, a label that does not resolve, ...) is an error,
        so a report never ships with silently degraded typesetting.
    """
    import typst

    work_dir = Path(work_dir)
    model_file = work_dir / "_report_model.json"
    tpl_file = work_dir / "_report_template.typ"
    model_file.write_text(json.dumps(report.to_json(), ensure_ascii=False), encoding="utf-8")
    tpl_file.write_text(template_text(), encoding="utf-8")
    out = work_dir / name
    kwargs = {}
    ts = _timestamp(report.created)
    if ts is not None:
        kwargs["timestamp"] = ts  # reproducible: the result's date, not the render time
    try:
        _, warnings = typst.compile_with_warnings(
            str(tpl_file), output=str(out), root=str(work_dir), font_paths=[],
            ignore_system_fonts=True, sys_inputs={"model": model_file.name}, **kwargs)
    except typst.TypstError as err:
        raise RuntimeError(f"typst could not typeset the report: {err}") from err
    finally:
        model_file.unlink(missing_ok=True)
        tpl_file.unlink(missing_ok=True)
    if warnings:
        out.unlink(missing_ok=True)
        raise RuntimeError("typst warned while typesetting the report (treated as an error): "
                           + "; ".join(str(w) for w in warnings))
    return out
