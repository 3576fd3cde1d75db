"""Shared command-line conventions: numeric option types and the output options.

Numeric types: finite, in a documented range, saying the rule.

``--time-budget nan`` or ``-1`` is refused before any work with exit code 2 and a message
such as ``--time-budget = nan: must be a finite number in [0, 86400] (s)``.

Output (docs/cli.md#conventions): :func:`output_options` gives every command ``--json``,
``--quiet`` and ``--verbose``; :func:`progress` shows progress on stderr; :func:`default_out`
is the one default output directory ``out/<name>/<command>/``.
"""

from __future__ import annotations

import contextlib
import enum
import functools
import io
import math
import sys
import time
from pathlib import Path

import click

__all__ = ["Real", "Whole", "TIME_BUDGET", "TIGHTNESS", "WORKERS"]


def _fmt(x: float | int) -> str:
    return str(int(x)) if float(x).is_integer() else repr(float(x))


class Real(click.ParamType):
    """A finite float in ``lo..hi`` (``lo_open``/``hi_open``: that end itself excluded)."""

    name = "number"

    def __init__(self, lo: float | None = None, hi: float | None = None, *, lo_open: bool = False,
                 hi_open: bool = False, unit: str = "") -> None:
        self.lo, self.hi, self.lo_open, self.hi_open, self.unit = lo, hi, lo_open, hi_open, unit

    def rule(self) -> str:
        left = "-inf" if self.lo is None else _fmt(self.lo)
        right = "inf)" if self.hi is None else f"{_fmt(self.hi)}{')' if self.hi_open else ']'}"
        rule = f"a finite number in {'(' if self.lo_open or self.lo is None else '['}{left}, {right}"
        return rule + (f" ({self.unit})" if self.unit else "")

    def convert(self, value, param, ctx):
        opt = param.opts[0] if param is not None and param.opts else "value"
        if isinstance(value, bool):
            self.fail(f"{opt} = {value}: must be {self.rule()}", param, ctx)
        try:
            x = float(value)
        except (TypeError, ValueError, OverflowError):
            self.fail(f"{opt} = {value!s}: must be {self.rule()}", param, ctx)
        if not math.isfinite(x):
            self.fail(f"{opt} = {value!s}: must be {self.rule()}", param, ctx)
        if self.lo is not None and (x < self.lo or (self.lo_open and x == self.lo)):
            self.fail(f"{opt} = {value!s}: must be {self.rule()}", param, ctx)
        if self.hi is not None and (x > self.hi or (self.hi_open and x == self.hi)):
            self.fail(f"{opt} = {value!s}: must be {self.rule()}", param, ctx)
        return x

    def get_metavar(self, param, ctx=None):  # noqa: ARG002
        return "NUMBER"


class Whole(click.ParamType):
    """A whole number in ``[lo, hi]``."""

    name = "integer"

    def __init__(self, lo: int | None = None, hi: int | None = None) -> None:
        self.lo, self.hi = lo, hi

    def rule(self) -> str:
        parts = []
        if self.lo is not None:
            parts.append(f">= {self.lo}")
        if self.hi is not None:
            parts.append(f"<= {self.hi}")
        return " and ".join(parts) + " (a whole number)" if parts else "a whole number"

    def convert(self, value, param, ctx):
        opt = param.opts[0] if param is not None and param.opts else "value"
        if isinstance(value, bool):
            self.fail(f"{opt} = {value}: must be {self.rule()}", param, ctx)
        if isinstance(value, int):
            n = value
        else:
            text = str(value).strip()
            if len(text) > 20:
                self.fail(f"{opt} = {text[:20]}...: must be {self.rule()}", param, ctx)
            try:
                n = int(text)
            except ValueError:
                self.fail(f"{opt} = {text}: must be {self.rule()}", param, ctx)
        if (self.lo is not None and n < self.lo) or (self.hi is not None and n > self.hi):
            self.fail(f"{opt} = {n}: must be {self.rule()}", param, ctx)
        return n

    def get_metavar(self, param, ctx=None):  # noqa: ARG002
        return "N"


#: ``--time-budget``: 0 (decide nothing, report undecided) to one day.
TIME_BUDGET = Real(0, 86400, unit="s")
#: ``--tightness``: area(inner)/area(outer) to reach.
TIGHTNESS = Real(0, 1, lo_open=True)
#: ``--workers``: processes.
WORKERS = Whole(1, 256)


# ---------------------------------------------------------------------------------------
# one output convention for every command: --json, --quiet, --verbose, progress, out/<name>/<command>/
# ---------------------------------------------------------------------------------------

__all__ += ["Verbosity", "output_options", "verbosity", "headline", "detail", "progress_enabled",
            "progress", "default_out", "JSON_HELP"]

#: The ``--json`` text of a command that says nothing more specific.
JSON_HELP = "Print one JSON object on stdout (with a 'files' list when files are written); no progress display."

_META = "cbfcert.verbosity"
_REAL_STDOUT = "cbfcert.stdout"


class Verbosity(enum.Enum):
    """How much a command prints: ``--quiet`` only the verdict line (and errors on stderr),
    normal, ``--verbose`` more detail (and progress on stderr even when it is not a terminal)."""

    QUIET = "quiet"
    NORMAL = "normal"
    VERBOSE = "verbose"


def verbosity() -> Verbosity:
    """The verbosity of the running command (``NORMAL`` outside a command)."""
    ctx = click.get_current_context(silent=True)
    while ctx is not None:
        if _META in ctx.meta:
            return ctx.meta[_META]
        ctx = ctx.parent
    return Verbosity.NORMAL


def _json_mode() -> bool:
    ctx = click.get_current_context(silent=True)
    return bool(ctx is not None and ctx.meta.get("cbfcert.json"))


def headline(text: str) -> None:
    """Print the command's verdict line: the one line ``--quiet`` keeps."""
    ctx = click.get_current_context(silent=True)
    real = None if ctx is None else ctx.meta.get(_REAL_STDOUT)
    click.echo(text if real is None else text.strip(), file=real)


def detail(text: str) -> None:
    """Print a line only with ``--verbose`` (per-piece timings and the like)."""
    if verbosity() is Verbosity.VERBOSE:
        click.echo(text)


def progress_enabled(as_json: bool = False) -> bool:
    """Show progress on stderr? Never with ``--json`` or ``--quiet``; with ``--verbose``
    always; otherwise only when stderr is a terminal."""
    if as_json or _json_mode():
        return False
    v = verbosity()
    if v is Verbosity.QUIET:
        return False
    return v is Verbosity.VERBOSE or sys.stderr.isatty()


class _Progress:
    """Progress of one run on stderr: a rich bar on a terminal, else (``--verbose``) a
    plain line at most once a second; nothing when disabled."""

    def __init__(self, label: str, total: float | None, enabled: bool) -> None:
        self.label, self.total, self.enabled = label, total, enabled
        self.t0 = time.perf_counter()
        self._last = 0.0
        self._bar = None
        self._task = None
        self._done: float = 0
        self._desc = ""
        self._shown = ""
        if enabled and sys.stderr.isatty():
            from rich.console import Console
            from rich.progress import BarColumn, MofNCompleteColumn, Progress, SpinnerColumn, TextColumn
            from rich.progress import TimeElapsedColumn

            columns = [SpinnerColumn(), TextColumn(f"[bold]{label}")]
            if total is not None:
                columns += [BarColumn(), MofNCompleteColumn()]
            columns += [TimeElapsedColumn(), TextColumn("{task.description}")]
            self._bar = Progress(*columns, console=Console(stderr=True), transient=True)
            self._task = self._bar.add_task("", total=total)
            self._bar.start()

    def update(self, completed: float | None = None, *, total: float | None = None,
               description: str | None = None) -> None:
        if not self.enabled:
            return
        if completed is not None:
            self._done = completed
        if total is not None:
            self.total = total
        if description is not None:
            self._desc = description
        if self._bar is not None:
            self._bar.update(self._task, completed=self._done, total=self.total, description=self._desc)
            return
        now = time.perf_counter()
        phase_changed = self.total is None and description is not None and description != self._shown
        if now - self._last >= 1.0 or phase_changed:
            self._shown = self._desc
            self._last = now
            count = f" {self._done:g}/{self.total:g}" if self.total is not None else ""
            click.echo(f"[{now - self.t0:6.1f} s] {self.label}{count} {self._desc}".rstrip(), err=True)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.stop()
            self._bar = None


@contextlib.contextmanager
def progress(label: str, total: float | None = None, *, as_json: bool = False):
    """``with progress("experiment", total=27) as p: ... p.update(done, description=...)``."""
    p = _Progress(label, total, progress_enabled(as_json))
    try:
        yield p
    finally:
        p.close()


def default_out(name: str, command: str, *parts: str) -> Path:
    """The default output directory of every command: ``out/<name>/<command>/`` (``name`` =
    the parameter file's ``name``; envelope and repair add one directory per axis set)."""
    return Path("out", name, command, *parts)


def output_options(json_help: str | None = JSON_HELP):
    """Add ``--json`` (``json_help`` None: the command has no JSON output of its own to
    add), ``-q/--quiet`` and ``-v/--verbose`` to a command.

    ``--quiet`` prints only the line the command passes to :func:`headline` (errors still go
    to stderr); ``--verbose`` prints :func:`detail` lines and progress even when stderr is
    not a terminal. ``--json`` prints one JSON object and no progress (``--quiet`` does not
    hide it). ``--quiet`` with ``--verbose`` is a usage error (exit code 2).
    """

    def decorate(fn):
        @functools.wraps(fn)
        def run(*args, quiet: bool = False, verbose: bool = False, **kwargs):
            if quiet and verbose:
                raise click.UsageError("--quiet and --verbose: choose one")
            ctx = click.get_current_context()
            level = Verbosity.QUIET if quiet else Verbosity.VERBOSE if verbose else Verbosity.NORMAL
            ctx.meta[_META] = level
            as_json = bool(kwargs.get("as_json"))
            ctx.meta["cbfcert.json"] = as_json
            if level is not Verbosity.QUIET or as_json:
                return fn(*args, **kwargs)
            ctx.meta[_REAL_STDOUT] = sys.stdout
            with contextlib.redirect_stdout(io.StringIO()):
                return fn(*args, **kwargs)

        run = click.option("-v", "--verbose", is_flag=True,
                           help="More detail (e.g. per-piece timings); progress on stderr even "
                                "when it is not a terminal.")(run)
        run = click.option("-q", "--quiet", is_flag=True,
                           help="Print only the verdict line (errors still go to stderr).")(run)
        if json_help is not None:
            run = click.option("--json", "as_json", is_flag=True, help=json_help)(run)
        return run

    return decorate


# ---------------------------------------------------------------------------------------
# shell completion (docs/cli.md#shell-completion)
# ---------------------------------------------------------------------------------------

__all__ += ["complete_config", "complete_over"]


def complete_config(ctx, param, incomplete: str):
    """Complete a CONFIG: the shipped preset and example names (``cbfcert presets``), then
    the shell's own file completion."""
    from click.shell_completion import CompletionItem

    from ..shipped import shipped_files

    names = [CompletionItem(f.name, help=f.summary) for f in shipped_files() if f.name.startswith(incomplete)]
    return [*names, CompletionItem(incomplete, type="file")]


def complete_over(ctx, param, incomplete: str):
    """Complete a sweep axis ``table.key=``: the entries of the CONFIG already typed."""
    from click.shell_completion import CompletionItem

    # while an option waits for its value click leaves the positional CONFIG in ctx.args
    config = (ctx.params or {}).get("config") or next((a for a in ctx.args if not a.startswith("-")), None)
    if not config or "=" in incomplete:
        return []
    try:
        from ..config import load_config
        from ..sweep_axes import sweep_keys

        keys = sweep_keys(load_config(config))
    except Exception:  # an unreadable CONFIG while typing: no suggestions, never a traceback
        return []
    return [CompletionItem(f"{k}=") for k in keys if k.startswith(incomplete)]


__all__ += ["complete_route", "complete_experiment"]


def complete_route(ctx, param, incomplete: str):
    """Complete a ROUTE: the bundled route names, then the shell's file completion."""
    from click.shell_completion import CompletionItem

    from controllers.routes import ROUTE_NAMES

    return [*(CompletionItem(n) for n in ROUTE_NAMES if n.startswith(incomplete)),
            CompletionItem(incomplete, type="file")]


def complete_experiment(ctx, param, incomplete: str):
    """Complete the experiment name of ``cbfcert experiment``."""
    from click.shell_completion import CompletionItem

    from ..experiments import EXPERIMENT_NAMES

    return [CompletionItem(n) for n in EXPERIMENT_NAMES if n.startswith(incomplete)]
