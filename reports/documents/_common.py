"""Shared pieces of the result-kind documents: title block, numbers, figures, appendix.

Numbers are shown the way a reviewer reads them: words and decimals first, the exact
rational beside it (``0.4444 (= 4/9)``). Long unbreakable strings (hashes, exact
rationals, paths) get zero-width break opportunities so that a table cell wraps instead
of running into the next column.
"""

from __future__ import annotations

import hashlib
import tomllib
from collections.abc import Callable, Mapping, Sequence
from fractions import Fraction
from pathlib import Path
from typing import Any

from .. import model as M
from .._symbols import param_info, unit_text
from ..model import code

__all__ = ["Context", "frac", "dec", "dec_exact", "breakable", "title_block", "repro_section",
           "config_section", "unit_of", "symbol_text", "config_values", "draw_figure",
           "file_digest"]

_ZWSP = "\u200b"


class Context:
    """What a document builder gets besides the document: where to draw figures, where the
    result file lived, the versions of the rendering tools, and the configuration given at
    report time (for result files that do not record their configuration's hash)."""

    def __init__(self, *, work: Path | None, base_dir: Path | None,
                 versions: Mapping[str, str], config_path: Path | None = None) -> None:
        self.work = work
        self.base_dir = base_dir
        self.versions = dict(versions)
        self.config_path = config_path
        self.figures: list[tuple[str, str | None]] = []


def frac(x: Any) -> Fraction | None:
    """An exact number from a document value (``"4/9"``, ``3``), else ``None``."""
    if isinstance(x, bool) or x is None:
        return None
    if isinstance(x, int):
        return Fraction(x)
    if isinstance(x, str):
        try:
            return Fraction(x)
        except (ValueError, ZeroDivisionError):
            return None
    return None


def dec(x: Any, digits: int = 4) -> str:
    """A number as a short decimal (``0.4444``); exact strings, ints and floats alike."""
    if x is None:
        return "-"
    f = frac(x)
    val = float(f) if f is not None else float(x)
    if val == 0:
        return "0"
    return f"{val:.{digits}g}"


def dec_exact(x: Any, digits: int = 4) -> str:
    """The decimal first, the exact rational beside it when it differs: ``0.4444 (= 4/9)``."""
    f = frac(x)
    if f is None:
        return dec(x, digits)
    d = dec(f, digits)
    exact = str(f)
    if f.denominator == 1 or exact == d:
        return exact if f.denominator == 1 else d
    return f"{d} (= {breakable(exact)})"


def breakable(text: str, every: int = 16) -> str:
    """Insert zero-width spaces into long unbroken runs so that Typst may wrap them."""
    out, run = [], 0
    for ch in str(text):
        out.append(ch)
        run = 0 if ch.isspace() else run + 1
        if run >= every:
            out.append(_ZWSP)
            run = 0
    return "".join(out)


def unit_of(name: str) -> str:
    """The unit of a parameter name (``alpha`` -> ``1/s``); ``""`` when unknown."""
    return unit_text(param_info(name)[2])


def symbol_text(name: str) -> str:
    """The plain paper symbol of a parameter (``alpha`` -> ``α``)."""
    sym = param_info(name)[0]
    return name if sym in ("-", "") else sym


def with_unit(name: str) -> str:
    """Axis label: ``β [1/s]``."""
    u = unit_of(name)
    return f"{symbol_text(name)} [{u}]" if u and u != "-" else symbol_text(name)


def config_values(doc: Mapping[str, Any]) -> dict[str, Any]:
    """The embedded configuration text of ``doc`` parsed as TOML (``{}`` when absent)."""
    cfg = doc.get("config")
    if not isinstance(cfg, Mapping) or not isinstance(cfg.get("text"), str):
        return {}
    try:
        return tomllib.loads(cfg["text"])
    except tomllib.TOMLDecodeError:
        return {}


def file_digest(path: Path) -> str:
    """SHA-256 (hex) of a file's bytes."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def config_facts(cfg: Mapping[str, Any] | None, ctx: Context) -> list[tuple[str, tuple[M.Span, ...]]]:
    """Title-block facts of the configuration: name, path, SHA-256 (or how it is known)."""
    facts: list[tuple[str, tuple[M.Span, ...]]] = []
    cfg = cfg if isinstance(cfg, Mapping) else {}
    name = cfg.get("name")
    path = cfg.get("path")
    sha = cfg.get("sha256")
    if name:
        facts.append(("Configuration", M.spans([code(str(name))]
                                               + ([f" ({breakable(str(path))})"] if path else []))))
    if sha:
        facts.append(("Configuration SHA-256", M.spans(code(str(sha)))))
    elif ctx.config_path is not None:
        facts.append(("Configuration SHA-256", M.spans([
            code(file_digest(ctx.config_path)),
            f" (of {breakable(str(ctx.config_path))}, given at report time with --config; the result "
            "file itself does not record its configuration's hash)"])))
    else:
        facts.append(("Configuration SHA-256", M.spans(
            "not recorded in this result file (pass --config CONFIG to cbfcert report to state it)")))
    return facts


def title_block(doc: Mapping[str, Any], ctx: Context, *, title: str, question: str,
                cfg: Mapping[str, Any] | None = None,
                extra: Sequence[tuple[str, M.Inline]] = (),
                digest_label: str = "Result digest") -> M.TitleBlock:
    """Title, the question the command answers (subtitle), configuration, date, tool, digest."""
    facts = config_facts(cfg if cfg is not None else doc.get("config"), ctx)
    created = str(doc.get("created_utc") or "")
    facts.append(("Date", M.spans(created.replace("T", " ").replace("+00:00", " UTC") or
                                  "not recorded")))
    tool = doc.get("tool") if isinstance(doc.get("tool"), Mapping) else {}
    if tool:
        facts.append(("Tool", M.spans(f"cbfcert {tool.get('cbfcert', '?')}"
                                      + (f" (Python {tool['python']})" if tool.get("python") else ""))))
    for k, v in extra:
        facts.append((k, M.spans(v)))
    if doc.get("digest"):
        facts.append((digest_label, M.spans([code(str(doc["digest"])),
                                                " (SHA-256 of the canonical JSON; checked)"])))
    return M.TitleBlock(title=title, subtitle=question, facts=tuple(facts))


def repro_section(doc: Mapping[str, Any], ctx: Context, *, report_cmd: str,
                  files: Sequence[tuple[str, str]] = ()) -> M.Section:
    """How the result was made and how to remake the report."""
    s = M.SectionBuilder("Reproducibility")
    items: list[M.Inline] = []
    if doc.get("command"):
        items.append(["Command: ", code(breakable(str(doc["command"]), 40))])
    items.append(["This report: ", code(report_cmd)])
    for label, value in files:
        items.append([f"{label}: ", code(breakable(value, 40))])
    s.add(M.bullets(items))
    tool = doc.get("tool") if isinstance(doc.get("tool"), Mapping) else {}
    rows = [[k, code(str(v))] for k, v in tool.items()]
    rows += [[f"{k} (report)", code(v)] for k, v in ctx.versions.items()]
    if rows:
        s.add(M.table(["component", "version"], rows, widths=(0.4, 0.6), small=True))
    return s.build()


def config_section(doc: Mapping[str, Any]) -> M.Section | None:
    """The embedded configuration, verbatim."""
    cfg = doc.get("config")
    if not isinstance(cfg, Mapping) or not cfg.get("text"):
        return None
    return M.Section(title="Appendix: configuration", blocks=(
        M.para("The configuration as run (verbatim; its SHA-256 is in the title block):"),
        M.CodeBlock(text=str(cfg["text"]), lang="toml", small=True)))


def draw_figure(ctx: Context, stem: str, draw: Callable[[Path], tuple[Path, Path | None]],
                caption: str, width: float = 1.0) -> M.Figure | None:
    """Draw one figure into the work directory (``None`` without one)."""
    if ctx.work is None:
        return None
    png, svg = draw(ctx.work / f"fig_{stem}")
    ctx.figures.append((png.name, svg.name if svg else None))
    return M.Figure(png=png.name, svg=svg.name if svg else None, caption=caption, width=width)


def copy_figure(ctx: Context, src: Path, stem: str, caption: str,
                width: float = 1.0) -> M.Figure | None:
    """Copy a PNG the command wrote (and its SVG) next to the report.

    Raises
    ------
    CertificateError
        The result names a figure that is not there or is not a PNG file.
    """
    import shutil

    from controllers.errors import CertificateError

    if ctx.work is None:
        return None
    if not src.is_file():
        raise CertificateError(f"figure {src.name!r}: no such PNG file (looked at {src}); keep the "
                               "figures next to the result file")
    with open(src, "rb") as fh:
        if fh.read(8) != b"\x89PNG\r\n\x1a\n":
            raise CertificateError(f"figure {src.name!r}: not a PNG file")
    png = f"fig_{stem}.png"
    shutil.copyfile(src, ctx.work / png)
    svg = None
    if src.with_suffix(".svg").is_file():
        svg = f"fig_{stem}.svg"
        shutil.copyfile(src.with_suffix(".svg"), ctx.work / svg)
    ctx.figures.append((png, svg))
    return M.Figure(png=png, svg=svg, caption=caption, width=width)


def resolve(ctx: Context, path: str | None) -> Path | None:
    """A path named in a result file, relative to the result file's directory."""
    if not path:
        return None
    p = Path(path)
    if not p.is_absolute() and ctx.base_dir is not None:
        p = ctx.base_dir / p
    return p


def report(kind: str, head: M.TitleBlock, verdict: M.VerdictBox, sections: Sequence[M.Section | None],
           ctx: Context, created: str) -> M.Report:
    """Assemble the report (``None`` sections dropped; figures from the context)."""
    figs = tuple(n for pair in ctx.figures for n in pair if n)
    return M.Report(kind=kind, head=head, verdict=verdict,
                    sections=tuple(s for s in sections if s is not None and s.blocks),
                    figures=figs, created=created)


def plain_key(key: str) -> str:
    """A field name as words (``t_ccc_estimate`` -> ``t ccc estimate``), never a raw key."""
    return str(key).replace("_", " ")


def plain(x: Any) -> str:
    """A scalar as text (no JSON syntax)."""
    if x is None:
        return "none"
    if isinstance(x, bool):
        return "yes" if x else "no"
    if isinstance(x, float):
        return f"{x:.6g}"
    return breakable(str(x), 30)
