"""Click types for numeric options: finite, in a documented range, saying the rule.

``--time-budget nan`` or ``-1`` is refused before any work with exit code 2 and a message
such as ``--time-budget = nan: must be a finite number in [0, 86400] (s)``.
"""

from __future__ import annotations

import math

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
