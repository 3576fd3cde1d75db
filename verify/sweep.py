"""Parameter sweeps: independent tasks over a grid, streamed to JSON lines, resumable.

A sweep runs ``task_fn(point) -> dict`` for every grid point (a dict of parameters such as
``{"kappa": Fraction(3, 5), "h_st": Fraction(5)}``), on a local process pool or a Dask
cluster, and appends one JSON line per finished point to the output file::

    {"key":"h_st=5,kappa=0.6","point":{"h_st":"5","kappa":"0.6"},"result":{...}}

``key`` is the canonical text of the point (names sorted, numbers exact: decimal text
when it terminates, else ``p/q``), so ``0.6``, ``"0.6"`` and ``Fraction(3, 5)`` give the
same key. Every line is flushed and fsynced when written, so an interrupted sweep (Ctrl-C,
a killed job, a lost node) loses at most the line being written; ``resume=True`` skips the
points already in the file and drops a truncated last line (a line counts only once its
newline is written), so nothing is lost or done twice. The order of lines depends on the
executor and timing; compare sweeps with :func:`load_sweep`.

Why JSON lines and not one JSON document: appending is atomic enough per line, a partial
file is still readable, and ``jq``/pandas read it directly.
"""

from __future__ import annotations

import concurrent.futures as cf
import itertools
import json
import keyword
import logging
import os
import re
from collections.abc import Callable, Iterable, Mapping, Sequence
from fractions import Fraction
from pathlib import Path
from typing import IO, Any

from controllers.errors import CbfcertError, CertificateError, ConfigError
from controllers.exact import fraction_str, is_number, parse_fraction, to_fraction

__all__ = [
    "range_values",
    "SweepError",
    "run_sweep",
    "parse_over",
    "grid",
    "point_key",
    "value_text",
    "load_sweep",
    "read_sweep_records",
    "read_sweep_header",
    "EXECUTORS",
    "MAX_POINTS",
]

#: The executors :func:`run_sweep` knows.
EXECUTORS = ("local", "dask")

# a parameter name, or a dotted ``table.key`` of the parameter file (``rho.T``, ``domain.v.lo``)
_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)*$")


class SweepError(CbfcertError, RuntimeError):
    """A sweep task raised (with ``on_error="raise"``); the cause is chained. The results
    finished before it are in the output file, so ``resume=True`` continues the sweep."""


# ---------------------------------------------------------------------------------------
# grids and keys
# ---------------------------------------------------------------------------------------


def _decimal_text(x: Fraction) -> str | None:
    """``x`` as a terminating decimal (``"0.15"``, ``"-2"``), or ``None`` if it has none."""
    d, twos, fives = x.denominator, 0, 0
    while d % 2 == 0:
        d //= 2
        twos += 1
    while d % 5 == 0:
        d //= 5
        fives += 1
    if d != 1:
        return None
    k = max(twos, fives)
    scaled = abs(x.numerator) * (10**k // x.denominator)
    digits = str(scaled).rjust(k + 1, "0")
    whole, frac = (digits[:-k], digits[-k:].rstrip("0")) if k else (digits, "")
    sign = "-" if x < 0 else ""
    return f"{sign}{whole}.{frac}" if frac else f"{sign}{whole}"


def value_text(value: object, name: str = "value") -> Any:
    """Canonical JSON value of a grid parameter.

    Numbers (int, float via its decimal text, Fraction, numeric strings are *not*
    converted) become exact text: the terminating decimal if there is one (``"0.15"``),
    else ``"p/q"``; booleans, strings and ``None`` stay as they are.
    """
    if value is None or isinstance(value, (bool, str)):
        return value
    if is_number(value) or type(value).__module__ in {"numpy", "sympy.core.numbers"}:
        x = to_fraction(value, name)
        return _decimal_text(x) or fraction_str(x)
    raise ConfigError(
        f"{name} = {value!r}: a sweep parameter must be a number, a string, a boolean or None "
        f"(got {type(value).__name__})"
    )


def _check_name(name: object) -> str:
    if not isinstance(name, str) or not _NAME.match(name) or any(keyword.iskeyword(p) for p in name.split(".")):
        raise ConfigError(
            f"sweep parameter name {name!r}: must be an identifier such as 'kappa' or a "
            "table.key such as 'rho.T'"
        )
    return name


def point_key(point: Mapping[str, Any]) -> str:
    """Canonical key of a grid point: ``"h_st=5,kappa=0.6"`` (names sorted; strings are
    JSON-quoted so ``"0.6"`` the string differs from ``0.6`` the number)."""
    if not isinstance(point, Mapping):
        raise ConfigError(f"grid point {point!r}: must be a dict of parameter name -> value")
    parts = []
    for name in sorted(point):
        _check_name(name)
        raw = point[name]
        v = value_text(raw, name)
        numeric = not (raw is None or isinstance(raw, (bool, str)))
        parts.append(f"{name}={v if numeric else json.dumps(v)}")
    return ",".join(parts)


def _point_json(point: Mapping[str, Any]) -> dict[str, Any]:
    return {name: value_text(point[name], name) for name in sorted(point)}


def parse_over(text: str) -> tuple[str, list[Fraction]]:
    """Parse one sweep axis.

    Forms: ``"kappa=0.1:0.9:17"`` (17 equally spaced values from 0.1 to 0.9 inclusive),
    ``"kappa=0.2,0.4,0.8"`` (a list), ``"kappa=0.6"`` (one value). Values are exact
    Fractions from the decimal text (``"0.1"`` is 1/10).

    Returns
    -------
    (str, list of Fraction)
        The parameter name and its values in order.

    Raises
    ------
    ConfigError
        On a malformed axis (the message shows the accepted forms).
    """
    forms = "use name=start:stop:count, name=v1,v2,... or name=value, e.g. kappa=0.1:0.9:17"
    if not isinstance(text, str) or "=" not in text:
        raise ConfigError(f"sweep axis {text!r}: missing '='; {forms}")
    name, _, spec = text.partition("=")
    name = name.strip()
    try:
        _check_name(name)
    except ConfigError as err:
        raise ConfigError(f"sweep axis {text!r}: {err}; {forms}") from None
    spec = spec.strip()
    if not spec:
        raise ConfigError(f"sweep axis {text!r}: no values; {forms}")
    if ":" in spec:
        return name, range_values(spec, where=f"sweep axis {text!r}", label=name, forms=forms)
    values = [parse_fraction(p, name) for p in spec.split(",")]
    if len(set(values)) != len(values):
        raise ConfigError(f"sweep axis {text!r}: repeated values; list each value once")
    return name, values


def range_values(spec: str, *, where: str, label: str, forms: str) -> list[Fraction]:
    """The exact values of a range ``lo:hi:n`` (``n`` evenly spaced, ends included).

    ``where`` starts each error message (``"--over T=1:3"``), ``label`` names the bounds.

    Raises
    ------
    ConfigError
        Not three parts, a bound that is not an exact number, ``n`` not a whole number in
        ``1..MAX_POINTS``, or ``n = 1`` with ``lo != hi``.
    """
    parts = spec.split(":")
    if len(parts) != 3:
        raise ConfigError(f"{where}: a range needs lo:hi:n; {forms}")
    lo = parse_fraction(parts[0], f"{label} lo")
    hi = parse_fraction(parts[1], f"{label} hi")
    try:
        n = int(parts[2].strip())
    except ValueError:
        raise ConfigError(f"{where}: n = {parts[2]!r} must be a whole number >= 1; {forms}") from None
    if n < 1:
        raise ConfigError(f"{where}: n = {n} must be >= 1; {forms}")
    if n > MAX_POINTS:
        raise ConfigError(f"{where}: n = {n} must be <= {MAX_POINTS} (a sweep has at most that many points)")
    if n == 1:
        if lo != hi:
            raise ConfigError(f"{where}: n = 1 needs lo = hi; use n >= 2 for a range")
        return [lo]
    step = (hi - lo) / (n - 1)
    return [lo + i * step for i in range(n)]


def grid(
    overs: Iterable[str | tuple[str, Sequence[Any]]] | Mapping[str, Sequence[Any]],
) -> list[dict[str, Any]]:
    """Cartesian product of sweep axes, in a deterministic order (the first axis varies
    slowest, like nested loops in the order given).

    Parameters
    ----------
    overs : iterable of axis text or (name, values), or a mapping name -> values
        Axis texts are parsed with :func:`parse_over`.

    Returns
    -------
    list of dict
        One dict per grid point, ``{name: value}``.
    """
    items = list(overs.items()) if isinstance(overs, Mapping) else list(overs)
    axes: list[tuple[str, list[Any]]] = []
    for item in items:
        name, values = parse_over(item) if isinstance(item, str) else item
        _check_name(name)
        values = list(values)
        if not values:
            raise ConfigError(f"sweep axis {name}: has no values; give at least one")
        if name in {a[0] for a in axes}:
            raise ConfigError(f"sweep axis {name}: given twice; give each parameter once")
        axes.append((name, values))
    names = [a[0] for a in axes]
    size = 1
    for a in axes:
        size *= len(a[1])
    if size > MAX_POINTS:
        raise ConfigError(f"sweep grid: {size} points ({' x '.join(str(len(a[1])) for a in axes)}), "
                          f"more than the {MAX_POINTS} a sweep may have; use fewer values per axis")
    return [dict(zip(names, combo)) for combo in itertools.product(*(a[1] for a in axes))]


# ---------------------------------------------------------------------------------------
# the results file
# ---------------------------------------------------------------------------------------


#: Most grid points a sweep may have (``--over`` counts multiply).
MAX_POINTS = 100_000


def _scan(path: Path) -> tuple[list[dict[str, Any]], int]:
    """Complete records of a sweep file and the byte length of its complete lines."""
    return _scan_with_header(path)[1:]


def read_sweep_header(path: str | Path) -> dict[str, Any] | None:
    """The header of a sweep file (``{"config": ..., "grid": ..., "task": ...}``) or ``None``
    for a file written without one."""
    return _scan_with_header(Path(path))[0]


def _scan_with_header(path: Path) -> tuple[dict[str, Any] | None, list[dict[str, Any]], int]:
    from controllers.files import read_bytes_file

    data = read_bytes_file(path, "sweep file", error=CertificateError)
    end = data.rfind(b"\n") + 1  # a line counts once its newline is written
    records = []
    header = None
    for lineno, line in enumerate(data[:end].split(b"\n")[:-1], start=1):
        if not line.strip():
            continue
        try:
            rec = json.loads(line)
        except (ValueError, RecursionError):
            raise CertificateError(
                f"{path}: line {lineno} is not valid JSON: a sweep file holds one JSON "
                f"record per line; restore it or remove the line"
            ) from None
        if lineno == 1 and isinstance(rec, dict) and set(rec) == {"header"} and isinstance(rec["header"], dict):
            header = rec["header"]
            continue
        if not isinstance(rec, dict) or not isinstance(rec.get("key"), str):
            raise CertificateError(
                f"{path}: line {lineno} has no 'key': not a sweep record; restore it or remove the line"
            )
        records.append(rec)
    return header, records, end


def read_sweep_records(path: str | Path) -> list[dict[str, Any]]:
    """All complete records of a sweep file in file order (a truncated last line is
    ignored). Each record has ``key``, ``point`` and ``result`` or ``error``."""
    return _scan(Path(path))[0]


def load_sweep(path: str | Path) -> dict[str, Any]:
    """``{key: result}`` of a sweep file (error records left out), for comparing sweeps
    whose line order differs.

    Raises
    ------
    CertificateError
        If a key appears twice or a line (other than a truncated last one) is corrupt.
    """
    out: dict[str, Any] = {}
    seen: set[str] = set()
    for rec in read_sweep_records(path):
        key = rec["key"]
        if key in seen:
            raise CertificateError(f"{path}: key {key!r} appears twice: a sweep runs each point once")
        seen.add(key)
        if "result" in rec:
            out[key] = rec["result"]
    return out


class _Writer:
    """Appends records as JSON lines, durable per line."""

    def __init__(self, fh: IO[str]) -> None:
        self.fh = fh

    def write(self, rec: dict[str, Any]) -> dict[str, Any]:
        try:
            line = json.dumps(rec, sort_keys=True, separators=(",", ":"), allow_nan=False)
        except (TypeError, ValueError) as exc:
            rec = {k: v for k, v in rec.items() if k != "result"}
            rec["error"] = f"result is not JSON-able: {exc}"
            line = json.dumps(rec, sort_keys=True, separators=(",", ":"))
        self.fh.write(line + "\n")
        self.fh.flush()
        os.fsync(self.fh.fileno())
        return rec


# ---------------------------------------------------------------------------------------
# executors
# ---------------------------------------------------------------------------------------


class _Task:
    __slots__ = ("key", "point", "index")

    def __init__(self, key: str, point: dict[str, Any], index: int) -> None:
        self.key, self.point, self.index = key, point, index


def _error_text(exc: BaseException) -> str:
    return f"{type(exc).__name__}: {exc}"


def _run_local(
    task_fn: Callable, tasks: list[_Task], handle: Callable, workers: int | None, window: int
) -> None:
    from .workers import process_pool, shutdown_pool

    pool = process_pool(workers)
    pending: dict[cf.Future, _Task] = {}
    it = iter(tasks)
    stop = False
    interrupted = True  # until the loop ends normally: Ctrl-C / SIGTERM terminate the workers
    try:
        while True:
            while not stop and len(pending) < window:
                t = next(it, None)
                if t is None:
                    break
                pending[pool.submit(task_fn, t.point)] = t
            if not pending:
                break
            done, _ = cf.wait(pending, return_when=cf.FIRST_COMPLETED)
            for fut in done:
                t = pending.pop(fut)
                exc = fut.exception()
                stop = handle(t, exc, None if exc is not None else fut.result()) or stop
        interrupted = False
    except Exception:
        interrupted = False  # an error of ours: let running tasks finish and keep them
        raise
    finally:
        for fut in pending:
            fut.cancel()
        # running tasks finish (unless interrupted); write them so nothing computed is lost
        shutdown_pool(pool, interrupted=interrupted)
        for fut, t in pending.items():
            if fut.done() and not fut.cancelled() and fut.exception() is None:
                handle(t, None, fut.result())


def _run_dask(
    task_fn: Callable,
    tasks: list[_Task],
    handle: Callable,
    workers: int | None,
    scheduler: Any,
    window: int,
) -> None:
    try:
        from distributed import Client, LocalCluster, as_completed
    except ImportError:
        raise ConfigError(
            "executor = 'dask': the 'distributed' package is not installed; "
            "pip install 'cbfcert[dask]' or use executor='local'"
        ) from None
    cluster = None
    own_client = True
    if scheduler is None:
        cluster = LocalCluster(
            n_workers=workers, threads_per_worker=1, processes=True,
            dashboard_address=None, silence_logs=logging.ERROR,
        )
        client = Client(cluster)
    elif isinstance(scheduler, Client):
        client, own_client = scheduler, False
    elif isinstance(scheduler, str):
        client = Client(scheduler)
    else:
        raise ConfigError(
            f"scheduler = {scheduler!r}: must be a Dask scheduler address such as "
            f"'tcp://host:8786', a distributed.Client, or None for a local cluster"
        )
    pending: dict[Any, _Task] = {}
    it = iter(tasks)
    stop = False
    try:
        def submit() -> Any:
            t = next(it, None)
            if t is None or stop:
                return None
            fut = client.submit(task_fn, t.point, pure=False)
            pending[fut] = t
            return fut

        first = [f for f in (submit() for _ in range(window)) if f is not None]
        ac = as_completed(first)
        for fut in ac:
            t = pending.pop(fut)
            exc = fut.exception() if fut.status == "error" else None
            result = fut.result() if exc is None else None
            stop = handle(t, exc, result) or stop
            nxt = submit()
            if nxt is not None:
                ac.add(nxt)
            if stop and not pending:
                break
            if stop:
                continue
    finally:
        for fut, t in list(pending.items()):
            if fut.status == "finished":
                handle(t, None, fut.result())
            else:
                fut.cancel()
        if own_client:
            client.close()
        if cluster is not None:
            cluster.close()


# ---------------------------------------------------------------------------------------
# the runner
# ---------------------------------------------------------------------------------------


def run_sweep(
    task_fn: Callable[[dict[str, Any]], dict[str, Any]],
    grid_points: Sequence[Mapping[str, Any]],
    out_path: str | Path,
    *,
    executor: str = "local",
    workers: int | None = None,
    scheduler: Any = None,
    resume: bool = False,
    overwrite: bool = False,
    progress: Callable[[int, int, dict[str, Any]], None] | None = None,
    on_error: str = "raise",
    max_in_flight: int | None = None,
    header: Mapping[str, Any] | None = None,
) -> list[dict[str, Any]]:
    """Run ``task_fn`` on every grid point and stream the results to ``out_path`` (JSON lines).

    Parameters
    ----------
    task_fn : callable
        A picklable *top-level* function (importable by the workers) taking the point dict
        (values as given, e.g. Fractions) and returning a JSON-able dict.
    grid_points : sequence of dict
        The points, e.g. from :func:`grid`; keys (:func:`point_key`) must be distinct.
    out_path : path
        The JSON-lines file. Parent directories are created.
    executor : {"local", "dask"}
        ``local``: :class:`concurrent.futures.ProcessPoolExecutor` (spawn context) with
        ``workers`` processes (default ``os.cpu_count()``). ``dask``: a
        ``distributed.Client(scheduler)`` if ``scheduler`` is given (an address or a
        Client, which is left open), else a ``LocalCluster(n_workers=workers,
        threads_per_worker=1, processes=True)`` closed at the end.
    workers : int, optional
        Number of worker processes (local executor or local Dask cluster).
    scheduler : str or distributed.Client, optional
        Dask scheduler to use (``executor="dask"`` only).
    resume : bool
        Continue the sweep in ``out_path``: points whose key is in the file are not run
        again; a truncated last line is removed first.
    overwrite : bool
        Start afresh even if ``out_path`` holds results (otherwise that is an error, so a
        finished sweep is not lost by accident).
    progress : callable, optional
        ``progress(done, total, record)`` after each record is written (``done`` counts
        resumed points too).
    on_error : {"raise", "record"}
        ``raise``: after a task raises, submit no more points, write the results of the
        tasks still running, then raise :class:`SweepError` (the failing point is not
        written, so a resume retries it). ``record``: write ``{"key", "point", "error"}``
        and go on (a resume does not retry it).
    max_in_flight : int, optional
        Tasks submitted ahead of the results (default ``4 * workers``, at least 8).
    header : mapping, optional
        What identifies the sweep (JSON-able): ``config`` (``name``, ``sha256``), ``grid``
        (``[[name, [values]], ...]``) and ``task`` (budgets, axes). Written as the file's
        first line ``{"header": {...}}``; a resume whose header differs from the file's
        (or a file without one) is refused with a message saying what differs, so one
        file never mixes the results of two sweeps.

    Returns
    -------
    list of dict
        One record per grid point, in grid order: ``key``, ``point`` (exact text) and
        ``result`` (or ``error``), including the points read back from the file.

    Raises
    ------
    ConfigError
        Bad arguments, duplicate points, or an existing results file without
        ``resume``/``overwrite``.
    SweepError
        A task raised and ``on_error="raise"``.
    """
    if not callable(task_fn):
        raise ConfigError(f"task_fn = {task_fn!r}: must be a callable (a top-level function)")
    if executor not in EXECUTORS:
        raise ConfigError(f"executor = {executor!r}: must be one of {', '.join(map(repr, EXECUTORS))}")
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
        raise ConfigError(f"workers = {workers!r}: must be a whole number >= 1 (or None for all cores)")
    if scheduler is not None and executor != "dask":
        raise ConfigError(f"scheduler = {scheduler!r}: only used with executor='dask'")
    if on_error not in ("raise", "record"):
        raise ConfigError(f"on_error = {on_error!r}: must be 'raise' or 'record'")
    if resume and overwrite:
        raise ConfigError("resume = True and overwrite = True: choose one")

    points = [dict(p) for p in grid_points]
    keys = [point_key(p) for p in points]
    index_of: dict[str, int] = {}
    for i, k in enumerate(keys):
        if k in index_of:
            raise ConfigError(f"grid point {k!r}: appears twice in the grid; give each point once")
        index_of[k] = i

    path = Path(out_path)
    path.parent.mkdir(parents=True, exist_ok=True)
    found: dict[str, dict[str, Any]] = {}
    head = None if header is None else json.loads(json.dumps(header, sort_keys=True))
    fresh = True
    if path.exists() and path.stat().st_size > 0:
        if resume:
            file_header, records, end = _scan_with_header(path)
            if head is not None:
                _check_header(path, file_header, head)
            fresh = False
            for rec in records:
                if rec["key"] in found:
                    raise CertificateError(
                        f"{path}: key {rec['key']!r} appears twice: not a file written by run_sweep"
                    )
                found[rec["key"]] = rec
            if end < path.stat().st_size:  # drop the truncated last line
                with path.open("r+b") as fh:
                    fh.truncate(end)
                    fh.flush()
                    os.fsync(fh.fileno())
        elif overwrite:
            path.write_bytes(b"")
        else:
            raise ConfigError(
                f"{path}: already holds sweep results; pass resume=True to continue it "
                f"(--resume) or overwrite=True to start again"
            )

    if fresh and head is not None:
        with path.open("wb") as fh:
            fh.write((json.dumps({"header": head}, sort_keys=True, separators=(",", ":")) + "\n").encode())
            fh.flush()
            os.fsync(fh.fileno())

    out: list[dict[str, Any] | None] = [found.get(k) for k in keys]
    tasks = [_Task(k, p, i) for i, (k, p) in enumerate(zip(keys, points)) if k not in found]
    total = len(points)
    done_count = total - len(tasks)
    if not tasks:
        return [r for r in out if r is not None]

    n_workers = workers or os.cpu_count() or 1
    window = max_in_flight or max(8, 4 * n_workers)
    failure: list[tuple[_Task, BaseException]] = []

    with path.open("a", encoding="utf-8") as fh:
        writer = _Writer(fh)

        def handle(t: _Task, exc: BaseException | None, result: Any) -> bool:
            """Write one finished task; return True to stop submitting."""
            nonlocal done_count
            rec: dict[str, Any] = {"key": t.key, "point": _point_json(t.point)}
            if exc is not None:
                if on_error == "raise":
                    failure.append((t, exc))
                    return True
                rec["error"] = _error_text(exc)
            elif not isinstance(result, dict):
                err = TypeError(f"task_fn returned {type(result).__name__}, not a dict")
                if on_error == "raise":
                    failure.append((t, err))
                    return True
                rec["error"] = _error_text(err)
            else:
                rec["result"] = result
            rec = writer.write(rec)
            out[t.index] = rec
            done_count += 1
            if progress is not None:
                progress(done_count, total, rec)
            return False

        if executor == "local":
            _run_local(task_fn, tasks, handle, workers, window)
        else:
            _run_dask(task_fn, tasks, handle, workers, scheduler, window)

    if failure:
        t, exc = failure[0]
        raise SweepError(
            f"sweep task for point {t.key!r} raised {_error_text(exc)}; the results finished "
            f"before it are in {path}; fix the task and rerun with resume=True"
        ) from exc
    return [r for r in out if r is not None]


def _short_value(x: Any) -> str:
    text = json.dumps(x, sort_keys=True)
    return text if len(text) <= 80 else text[:77] + "..."


def _check_header(path: Path, old: Mapping[str, Any] | None, new: Mapping[str, Any]) -> None:
    """Refuse to resume ``path`` unless it was written by the same sweep (``new``)."""
    if old is None:
        raise ConfigError(
            f"{path}: holds results but no header (configuration hash and grid), so a resume "
            "cannot check that they belong to this sweep; start again (overwrite, "
            "`cbfcert sweep --overwrite`) or choose another output directory")
    diffs: list[str] = []
    oc, nc = old.get("config") or {}, new.get("config") or {}
    if oc.get("sha256") != nc.get("sha256"):
        diffs.append(f"the configuration differs (the file's: {oc.get('name')!r}, sha256 "
                     f"{str(oc.get('sha256'))[:12]}...; this sweep's: {nc.get('name')!r}, sha256 "
                     f"{str(nc.get('sha256'))[:12]}...)")
    og, ng = old.get("grid"), new.get("grid")
    if og != ng:
        o_axes = {a[0]: a[1] for a in og or [] if isinstance(a, list) and len(a) == 2}
        n_axes = {a[0]: a[1] for a in ng or [] if isinstance(a, list) and len(a) == 2}
        if set(o_axes) != set(n_axes):
            diffs.append(f"the grid's parameters differ (the file's: {', '.join(o_axes) or 'none'}; "
                         f"this sweep's: {', '.join(n_axes)})")
        else:
            for name in n_axes:
                if o_axes[name] != n_axes[name]:
                    diffs.append(f"the values of {name} differ (the file's: {_short_value(o_axes[name])}; "
                                 f"this sweep's: {_short_value(n_axes[name])})")
            if not diffs or all("values of" not in d for d in diffs):
                diffs.append("the order of the grid's axes differs")
    ot, nt = old.get("task") or {}, new.get("task") or {}
    for key in sorted(set(ot) | set(nt)):
        if ot.get(key) != nt.get(key):
            diffs.append(f"{key} differs (the file's: {_short_value(ot.get(key))}; this sweep's: "
                         f"{_short_value(nt.get(key))})")
    if diffs:
        raise ConfigError(
            f"{path}: holds the results of another sweep: " + "; ".join(diffs)
            + "; resume only the same sweep, or start again (overwrite, `cbfcert sweep --overwrite`) "
            "or choose another output directory")
