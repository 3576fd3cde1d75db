"""``reports``: safety reports from result JSON (Markdown and PDF, with figures).

The pipeline, one way: result document (the JSON a cbfcert command wrote) -> validation
(:func:`validate_document`: keys, types, digest) -> figures (:mod:`reports.figures`,
matplotlib Agg, PNG + SVG) -> document model (:class:`Report`) -> Markdown
(:func:`markdown_from_model`) and PDF (:func:`pdf_from_model`, Typst, offline, template
``reports/templates/report.typ``). :func:`render_report` runs it atomically.

Reports render from the documents alone: they import :mod:`controllers` and
:mod:`rho_models` (to redraw laws and margins from the parameters), never :mod:`verify`.
"""

from . import model as model
from ._params import Setup as Setup
from ._params import setup_from_parameters as setup_from_parameters
from ._validate import KINDS as KINDS
from ._validate import canonical_digest as canonical_digest
from ._validate import load_result as load_result
from ._validate import validate_document as validate_document
from .certification import certification_model as certification_model
from .documents import BUILDERS as BUILDERS
from .documents._common import file_digest as file_digest
from .documents._plot import LABEL_PT as LABEL_PT
from .documents._plot import TEXT_WIDTH_IN as TEXT_WIDTH_IN
from .documents._plot import TICK_PT as TICK_PT
from .documents._plot import print_figure as print_figure
from .documents._plot import style as print_style
from .documents.case import case_verdict as case_verdict
from .documents.chart import draw_chart as draw_chart
from .documents.pcc import draw_pcc as draw_pcc
from .documents.region import configured_gains as configured_gains
from .documents.region import draw_region as draw_region
from .documents.region import region_axes as region_axes
from .layout import LayoutProblem as LayoutProblem
from .layout import layout_problems as layout_problems
from .certification import explain_counterexample as explain_counterexample
from .generic import generic_model as generic_model
from .markdown import certification_markdown as certification_markdown
from .markdown import markdown_from_model as markdown_from_model
from .model import Report as Report
from .pdf import pdf_from_model as pdf_from_model
from .render import FORMATS as FORMATS
from .render import build_model as build_model
from .render import parse_formats as parse_formats
from .render import render_report as render_report

__all__ = [
    "render_report", "build_model", "parse_formats", "FORMATS", "KINDS",
    "load_result", "validate_document", "canonical_digest",
    "certification_model", "generic_model", "explain_counterexample",
    "certification_markdown", "markdown_from_model", "pdf_from_model",
    "Report", "model", "Setup", "setup_from_parameters", "BUILDERS", "file_digest",
    "case_verdict", "LayoutProblem", "layout_problems", "draw_region", "draw_chart", "draw_pcc",
    "configured_gains", "region_axes", "TEXT_WIDTH_IN", "TICK_PT", "LABEL_PT", "print_figure", "print_style",
]
