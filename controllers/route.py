"""Routes for predictive cruise control: elevation and speed limits along the road.

A route file is a CSV with a header row naming the columns ``s,elevation,v_max`` and
optionally ``v_min`` (any order)::

    # lines starting with '#' are comments (allowed anywhere, e.g. units and provenance)
    s,elevation,v_max,v_min
    0.0,250.000,20.00,2.50
    2.5,250.004,20.00,2.50

Units: ``s`` distance along the road [m] (strictly increasing), ``elevation`` ``E(s)``
[m], ``v_max`` / ``v_min`` speed limits ``v_bar`` / ``v_underbar`` [m/s]
(``eq:speedlimit``). Without a ``v_min`` column the route sets no lower limit (``v_min = 0``)
and the lower limit comes from the controller parameters (``tab:NPG_parameters``).

Files as spreadsheets write them are accepted: a UTF-8 byte-order mark, fields in double
quotes, and ``;`` (or tab) as the delimiter, in which case a decimal comma (``2,5``) is read
as a decimal point. A route has at most :data:`MAX_ROUTE_ROWS` data rows (and the file at
most :data:`MAX_ROUTE_BYTES` bytes); a larger file is refused at once with a message.
Every value must lie in its column's plausible range (:data:`PLAUSIBLE_COLUMNS`: ``|s| <=
10^7`` m, elevation ``[-500, 9000]`` m, speeds ``[0, 100]`` m/s).

The road slope is ``phi(s) = asin(dE/ds)`` (``sec:nominalcontroller``), with ``dE/ds``
from a smoothed numerical differentiation, see :meth:`Route.grade`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .errors import RouteError

__all__ = ["Route", "load_route", "write_route", "DEFAULT_SLOPE_WINDOW", "MAX_GRADE", "REQUIRED_COLUMNS",
           "OPTIONAL_COLUMNS", "MAX_ROUTE_ROWS", "MAX_ROUTE_BYTES", "PLAUSIBLE_COLUMNS"]

#: Most data rows a route file may have (250 km at 2.5 m spacing; the bundled routes
#: have about 1900). A larger file is refused before it is parsed.
MAX_ROUTE_ROWS = 100_000
#: Largest route file [bytes] (32 MiB, far above 100 000 rows of plain numbers).
MAX_ROUTE_BYTES = 32 * 1024 * 1024
#: Documented plausible range of each column (inclusive): ``s`` up to 10 000 km,
#: elevations from the Dead Sea shore to above the highest pass, speeds up to 360 km/h.
PLAUSIBLE_COLUMNS = {"s": (-1e7, 1e7), "elevation": (-500.0, 9000.0), "v_max": (0.0, 100.0),
                     "v_min": (0.0, 100.0)}

#: Width [m] of the local least-squares window used to differentiate the elevation.
DEFAULT_SLOPE_WINDOW = 20.0
#: Largest accepted road grade ``|dE/ds|`` [-] (30 %); beyond it the file is rejected
#: (usually elevation in feet, or ``s`` in km).
MAX_GRADE = 0.3

REQUIRED_COLUMNS = ("s", "elevation", "v_max")
OPTIONAL_COLUMNS = ("v_min",)
_MEANING = {
    "s": "distance along the road, m",
    "elevation": "elevation E(s), m",
    "v_max": "speed limit v_bar, m/s",
    "v_min": "lower speed limit v_underbar, m/s",
}


def _frozen_array(x: object, name: str) -> np.ndarray:
    try:
        a = np.array(x, dtype=float, copy=True).reshape(-1)
    except (TypeError, ValueError) as err:
        raise RouteError(f"{name}: must be a sequence of numbers ({err})") from None
    a.setflags(write=False)
    return a


@dataclass(frozen=True, kw_only=True, eq=False)
class Route:
    """A road sampled at points ``s_i``: elevation and speed limits.

    Attributes
    ----------
    s : numpy.ndarray
        Distance along the road [m], strictly increasing, at least 2 points.
    elevation : numpy.ndarray
        Elevation ``E(s_i)`` [m].
    v_max : numpy.ndarray
        Speed limit ``v_bar(s_i)`` [m/s], > 0.
    v_min : numpy.ndarray
        Lower speed limit ``v_underbar(s_i)`` [m/s], ``0 <= v_min <= v_max``; zeros when the
        file has no ``v_min`` column.
    name : str
        Label for messages and reports (the file stem by default).
    """

    s: np.ndarray
    elevation: np.ndarray
    v_max: np.ndarray
    v_min: np.ndarray | None = None
    name: str = "route"
    _grade_cache: dict = field(default_factory=dict, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        s = _frozen_array(self.s, "s")
        n = s.size
        if self.v_min is None:
            v_min = np.zeros(n)
        else:
            v_min = self.v_min
        arrays = {"s": s, "elevation": _frozen_array(self.elevation, "elevation"),
                  "v_max": _frozen_array(self.v_max, "v_max"),
                  "v_min": _frozen_array(v_min, "v_min")}
        for key, a in arrays.items():
            object.__setattr__(self, key, a)
            if a.size != n:
                raise RouteError(f"route {self.name!r}: {key} has {a.size} points but s has {n}: "
                                 "every column needs one value per point")
            bad = np.flatnonzero(~np.isfinite(a))
            if bad.size:
                i = int(bad[0])
                raise RouteError(f"route {self.name!r}: {key}[{i}] = {a[i]}: must be a finite number "
                                 f"({_MEANING[key]})")
        if n < 2:
            raise RouteError(f"route {self.name!r}: has {n} point(s): needs at least 2 "
                             "(a route is sampled at >= 2 distances s)")
        steps = np.diff(s)
        bad = np.flatnonzero(steps <= 0)
        if bad.size:
            i = int(bad[0]) + 1
            raise RouteError(f"route {self.name!r}: s[{i}] = {s[i]}: must be strictly increasing "
                             f"(previous s = {s[i - 1]}); sort the points and drop duplicates")
        bad = np.flatnonzero(arrays["v_max"] <= 0)
        if bad.size:
            i = int(bad[0])
            raise RouteError(f"route {self.name!r}: v_max[{i}] = {arrays['v_max'][i]} at s = {s[i]}: "
                             "must be > 0 (speed limit, m/s)")
        bad = np.flatnonzero(arrays["v_min"] < 0)
        if bad.size:
            i = int(bad[0])
            raise RouteError(f"route {self.name!r}: v_min[{i}] = {arrays['v_min'][i]} at s = {s[i]}: "
                             "must be >= 0 (lower speed limit, m/s)")
        bad = np.flatnonzero(arrays["v_min"] > arrays["v_max"])
        if bad.size:
            i = int(bad[0])
            raise RouteError(f"route {self.name!r}: v_min[{i}] = {arrays['v_min'][i]} at s = {s[i]}: "
                             f"must be <= v_max = {arrays['v_max'][i]}")
        if not isinstance(self.name, str) or not self.name:
            raise RouteError(f"route name = {self.name!r}: must be a non-empty string")

    # ------------------------------------------------------------------ geometry
    @property
    def length(self) -> float:
        """Route length ``s_f = s[-1] - s[0]`` [m]."""
        return float(self.s[-1] - self.s[0])

    @property
    def n_points(self) -> int:
        """Number of sample points."""
        return int(self.s.size)

    def grade(self, window: float = DEFAULT_SLOPE_WINDOW) -> np.ndarray:
        """Smoothed road grade ``dE/ds`` [-] at every point.

        At each ``s_i`` the elevation points with ``|s_j - s_i| <= window/2`` (at least the
        two neighbours, one-sided at the ends) are fitted with a least-squares line; its
        slope is the grade. This is the first-order Savitzky-Golay derivative, generalised to
        uneven spacing: it equals the central difference for a 3-point window and averages
        out GPS noise with wavelengths shorter than ``window``.

        Parameters
        ----------
        window : float
            Window width [m], >= 0 (0 gives central differences).
        """
        if not (math.isfinite(window) and window >= 0):
            raise RouteError(f"slope window = {window}: must be a finite number >= 0 (m)")
        key = float(window)
        if key in self._grade_cache:
            return self._grade_cache[key]
        s, e = self.s, self.elevation
        n = s.size
        lo = np.searchsorted(s, s - window / 2, side="left")
        hi = np.searchsorted(s, s + window / 2, side="right")
        idx = np.arange(n)
        lo = np.minimum(lo, np.maximum(idx - 1, 0))
        hi = np.maximum(hi, np.minimum(idx + 2, n))
        g = np.empty(n)
        for i in range(n):
            ss = s[lo[i]:hi[i]] - s[i]
            ee = e[lo[i]:hi[i]]
            sm = ss.mean()
            d = ss - sm
            g[i] = float(d @ (ee - ee.mean())) / float(d @ d)
        g.setflags(write=False)
        self._grade_cache[key] = g
        return g

    def slope(self, window: float = DEFAULT_SLOPE_WINDOW, max_grade: float = MAX_GRADE) -> np.ndarray:
        """Road slope ``phi(s_i) = asin(dE/ds)`` [rad] (``sec:nominalcontroller``).

        Raises
        ------
        RouteError
            If ``|dE/ds| > max_grade`` somewhere (an elevation in feet or ``s`` in km
            usually causes this).
        """
        g = self.grade(window)
        bad = np.flatnonzero(np.abs(g) > max_grade)
        if bad.size:
            i = int(bad[0])
            raise RouteError(
                f"route {self.name!r}: grade dE/ds = {g[i]:.4g} at s = {self.s[i]} m: must satisfy "
                f"|dE/ds| <= {max_grade} ({100 * max_grade:g} %); check that elevation and s are "
                "both in metres")
        return np.arcsin(g)

    def sub_route(self, s_start: float, s_end: float, *, name: str | None = None) -> "Route":
        """The points with ``s_start <= s <= s_end``, distances shifted to start at 0."""
        keep = (self.s >= s_start) & (self.s <= s_end)
        if keep.sum() < 2:
            raise RouteError(f"route {self.name!r}: sub-route [{s_start}, {s_end}] m holds "
                             f"{int(keep.sum())} point(s): needs at least 2")
        s = self.s[keep]
        return Route(s=s - s[0], elevation=self.elevation[keep], v_max=self.v_max[keep],
                     v_min=self.v_min[keep], name=name or f"{self.name}[{s_start:g}:{s_end:g}]")


# ---------------------------------------------------------------------- CSV I/O
def load_route(path: str | Path, *, name: str | None = None) -> Route:
    """Read a route CSV (format in the module docstring).

    Parameters
    ----------
    path : str or pathlib.Path
        The CSV file.
    name : str, optional
        Route label; default the file stem.

    Raises
    ------
    RouteError
        Naming the file, line, column, value and the rule broken (missing or unknown
        column, wrong field count, non-number, non-finite, ``s`` not strictly increasing,
        ``v_max <= 0``, ``v_min < 0`` or ``v_min > v_max``, fewer than 2 rows).
    """
    from .files import read_text_file

    path = Path(path)
    if not path.exists():
        raise RouteError(f"{path}: no such route file (give a CSV path or a bundled name: "
                         "track, highway)")
    # a byte-order mark is dropped; binary and oversized files are refused
    text = read_text_file(path, "route file (CSV)", error=RouteError, max_bytes=MAX_ROUTE_BYTES)
    lines = text.splitlines()
    if len(lines) > 2 * MAX_ROUTE_ROWS + 1000:  # refuse at once, before parsing
        raise RouteError(f"{path}: {len(lines)} lines, more than the {MAX_ROUTE_ROWS} data rows a "
                         "route may have; resample the route (e.g. every 2.5 m)")

    header: list[str] | None = None
    header_line = 0
    delimiter = ","
    decimal_comma = False
    rows: list[tuple[int, list[float]]] = []
    for lineno, raw in enumerate(lines, start=1):
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        if header is None:  # the header decides the delimiter: ',' or a spreadsheet's ';' / tab
            for d in (";", "\t"):
                if d in line and "," not in line:
                    delimiter, decimal_comma = d, True
        fields_ = [f.strip().strip('"').strip() for f in line.split(delimiter)]
        if header is None:
            header, header_line = fields_, lineno
            _check_header(path, lineno, header)
            continue
        if len(rows) >= MAX_ROUTE_ROWS:
            raise RouteError(f"{path}, line {lineno}: more than {MAX_ROUTE_ROWS} data rows, the most "
                             "a route may have; resample the route (e.g. every 2.5 m)")
        if decimal_comma:
            fields_ = [f.replace(",", ".") for f in fields_]
        if len(fields_) != len(header):
            raise RouteError(f"{path}, line {lineno}: has {len(fields_)} field(s) but the header "
                             f"(line {header_line}) names {len(header)}: {','.join(header)}")
        values = []
        for col, f in zip(header, fields_):
            try:
                x = float(f)
            except ValueError:
                raise RouteError(f"{path}, line {lineno}: column {col} = {f!r}: must be a number "
                                 f"({_MEANING[col]})") from None
            if not math.isfinite(x):
                raise RouteError(f"{path}, line {lineno}: column {col} = {f}: must be a finite number "
                                 f"({_MEANING[col]})")
            values.append(x)
        rec = dict(zip(header, values))
        if rows:
            prev_line, prev = rows[-1]
            s_prev = prev[header.index("s")]
            if rec["s"] <= s_prev:
                raise RouteError(f"{path}, line {lineno}: column s = {rec['s']}: must be strictly "
                                 f"increasing (line {prev_line} has s = {s_prev}); sort the rows "
                                 "and drop duplicates")
        if rec["v_max"] <= 0:
            raise RouteError(f"{path}, line {lineno}: column v_max = {rec['v_max']}: must be > 0 "
                             "(speed limit, m/s)")
        if "v_min" in rec:
            if rec["v_min"] < 0:
                raise RouteError(f"{path}, line {lineno}: column v_min = {rec['v_min']}: must be >= 0 "
                                 "(lower speed limit, m/s)")
            if rec["v_min"] > rec["v_max"]:
                raise RouteError(f"{path}, line {lineno}: column v_min = {rec['v_min']}: must be <= "
                                 f"v_max = {rec['v_max']} on the same row")
        for col, x in rec.items():  # after the rules above, which say more about their cases
            lo, hi = PLAUSIBLE_COLUMNS[col]
            if not lo <= x <= hi:
                raise RouteError(f"{path}, line {lineno}: column {col} = {x:g}: outside the plausible "
                                 f"range [{lo:g}, {hi:g}] ({_MEANING[col]}); check the unit")
        rows.append((lineno, values))
    if header is None:
        raise RouteError(f"{path}: empty route file: needs a header line "
                         f"'{','.join(REQUIRED_COLUMNS)}[,v_min]' and at least 2 rows")
    if len(rows) < 2:
        raise RouteError(f"{path}: has {len(rows)} data row(s): needs at least 2")
    data = np.array([v for _, v in rows], dtype=float)
    col = {c: data[:, k] for k, c in enumerate(header)}
    try:
        return Route(s=col["s"], elevation=col["elevation"], v_max=col["v_max"],
                     v_min=col.get("v_min"), name=name or path.stem)
    except RouteError as err:  # pragma: no cover - the row checks above catch these first
        raise err.with_context(str(path)) from None


def write_route(route: Route, path: str | Path, *, comments: tuple[str, ...] = ()) -> Path:
    """Write ``route`` as a CSV that :func:`load_route` reads back (``v_min`` column included).

    ``comments`` become ``#`` lines above the units line and the header.
    """
    path = Path(path)
    lines = [f"# {c}" for c in comments]
    lines.append("# units: s [m], elevation [m], v_max [m/s], v_min [m/s]")
    lines.append("s,elevation,v_max,v_min")
    lines += [f"{a!r},{b!r},{c!r},{d!r}" for a, b, c, d in
              zip(route.s.tolist(), route.elevation.tolist(), route.v_max.tolist(),
                  route.v_min.tolist())]
    from .files import atomic_write_text

    atomic_write_text(path, "\n".join(lines) + "\n")
    return path


def _check_header(path: Path, lineno: int, header: list[str]) -> None:
    allowed = REQUIRED_COLUMNS + OPTIONAL_COLUMNS
    for c in header:
        if c not in allowed:
            try:
                float(c)
                hint = "the first non-comment line must be the header"
            except ValueError:
                import difflib

                close = difflib.get_close_matches(c, allowed, n=1)
                hint = f"did you mean {close[0]!r}?" if close else f"allowed: {', '.join(allowed)}"
            raise RouteError(f"{path}, line {lineno}: unknown column {c!r} in the header: {hint}")
    dup = sorted({c for c in header if header.count(c) > 1})
    if dup:
        raise RouteError(f"{path}, line {lineno}: column {dup[0]!r} appears twice in the header")
    missing = [c for c in REQUIRED_COLUMNS if c not in header]
    if missing:
        raise RouteError(f"{path}, line {lineno}: missing required column(s) {', '.join(missing)}: the "
                         f"header must name {','.join(REQUIRED_COLUMNS)} (and optionally v_min)")
