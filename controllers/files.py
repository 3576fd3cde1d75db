"""Guarded reading and atomic writing of the files the toolkit reads and writes.

Reading: every user file goes through :func:`read_text_file`, :func:`read_json_file` or
:func:`parse_toml_text`, which turn every way a file can be unreadable (missing, a
directory, binary, too large, nested too deep, an integer with too many digits) into one
:class:`~controllers.errors.CbfcertError` whose message names the file and the rule.

Writing: :func:`check_output_dir` checks an output directory *before* a command
computes anything; :func:`atomic_write_text`, :func:`atomic_write_bytes` and
:func:`atomic_output` write through a temporary file in the same directory and
:func:`os.replace`, so an interrupted run never leaves half a file.

Limits (documented in ``docs/robustness.md``):

* :data:`MAX_FILE_BYTES` -- a JSON/TOML/CSV input file is at most 256 MiB;
* :data:`MAX_NESTING` -- JSON/TOML values nest at most 64 levels deep;
* Python's limit of 4300 digits for an integer (``sys.get_int_max_str_digits``).
"""

from __future__ import annotations

import contextlib
import json
import os
import tempfile
import tomllib
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from .errors import CbfcertError, CertificateError, ConfigError, OutputError

__all__ = [
    "MAX_FILE_BYTES",
    "MAX_NESTING",
    "read_bytes_file",
    "read_text_file",
    "read_json_file",
    "parse_json_text",
    "parse_toml_text",
    "nesting_depth",
    "check_output_dir",
    "check_file_name",
    "atomic_write_text",
    "atomic_write_bytes",
    "atomic_output",
]

#: Largest input file read [bytes] (256 MiB): a bigger file is refused before reading.
MAX_FILE_BYTES = 256 * 1024 * 1024
#: Deepest nesting of lists/tables accepted in a JSON or TOML file.
MAX_NESTING = 64


def _reason(err: OSError) -> str:
    return err.strerror or type(err).__name__


def read_bytes_file(path: str | Path, what: str, *, error: type[CbfcertError] = ConfigError,
                    max_bytes: int = MAX_FILE_BYTES) -> bytes:
    """The bytes of a user file, or ``error`` naming the file (missing, directory, too big)."""
    p = Path(path)
    if "\x00" in str(path):
        raise error(f"{str(path)!r}: a path cannot contain a NUL character; pass the {what}'s path")
    try:
        if p.is_dir():
            raise error(f"{path}: is a directory, not a {what}; pass a file")
        size = p.stat().st_size
        if size > max_bytes:
            raise error(f"{path}: {size} bytes, larger than the {max_bytes} bytes a {what} may have")
        with p.open("rb") as fh:
            data = fh.read(max_bytes + 1)
    except FileNotFoundError:
        raise error(f"{path}: cannot read the {what}: no such {what}; check the path") from None
    except OSError as err:
        raise error(f"{path}: cannot read the {what} ({_reason(err)}); check the path and its "
                    "permissions") from None
    if len(data) > max_bytes:  # grew while reading, or a pipe/device without a size
        raise error(f"{path}: larger than the {max_bytes} bytes a {what} may have")
    return data


def read_text_file(path: str | Path, what: str, *, error: type[CbfcertError] = ConfigError,
                   max_bytes: int = MAX_FILE_BYTES) -> str:
    """A user file as UTF-8 text (a leading byte-order mark is dropped)."""
    data = read_bytes_file(path, what, error=error, max_bytes=max_bytes)
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as err:
        raise error(f"{path}: not UTF-8 text (byte {err.start}): a binary file, or not saved as "
                    f"UTF-8; pass the {what} as UTF-8 text") from None
    if "\x00" in text:
        raise error(f"{path}: not UTF-8 text (NUL bytes): a binary file, not a {what}")
    return text[1:] if text.startswith("\ufeff") else text


def nesting_depth(value: Any) -> int:
    """Deepest nesting of lists/dicts in ``value`` (iterative: no recursion limit)."""
    deepest = 0
    stack = [(value, 1)]
    while stack:
        x, d = stack.pop()
        if isinstance(x, dict):
            deepest = max(deepest, d)
            stack.extend((y, d + 1) for y in x.values())
        elif isinstance(x, (list, tuple)):
            deepest = max(deepest, d)
            stack.extend((y, d + 1) for y in x)
    return deepest


def _check_depth(value: Any, source: str, error: type[CbfcertError]) -> None:
    if nesting_depth(value) > MAX_NESTING:
        raise error(f"{source}: values nested more than {MAX_NESTING} levels deep; "
                    "not a file cbfcert writes or reads")


def _overflow_reason(err: BaseException) -> str:
    if isinstance(err, RecursionError):
        return f"nested too deeply (more than {MAX_NESTING} levels)"
    text = str(err)
    if "digits" in text:
        return "an integer with more than 4300 digits"
    return text


class _DuplicateKey(Exception):
    """A JSON object with a repeated key (internal to :func:`parse_json_text`)."""


def parse_json_text(text: str, source: str, *, error: type[CbfcertError] = CertificateError,
                    what: str = "JSON file") -> Any:
    """``json.loads`` with every failure as ``error`` naming ``source``.

    ``NaN``/``Infinity`` (not JSON) are refused, like deep nesting and huge integers. A key that
    appears twice in one object is refused too: ``json`` would silently keep the last value, so a
    reader of the file and the checker could see different claims (a doctored certificate).
    """
    def no_constant(name: str) -> Any:
        raise ValueError(f"{name} is not a JSON number")

    def unique_keys(pairs: list[tuple[str, Any]]) -> dict:
        out: dict = {}
        for key, value in pairs:
            if key in out:
                raise _DuplicateKey(key)
            out[key] = value
        return out

    try:
        value = json.loads(text, parse_constant=no_constant, object_pairs_hook=unique_keys)
    except _DuplicateKey as err:
        raise error(f"{source}: the key {err.args[0]!r} appears twice in one JSON object; a {what} "
                    f"has each key once (the file was edited or is not a {what})") from None
    except json.JSONDecodeError as err:
        raise error(f"{source}: not valid JSON (line {err.lineno}, column {err.colno}: {err.msg}); "
                    f"the {what} is truncated or was edited") from None
    except (RecursionError, ValueError, MemoryError) as err:
        raise error(f"{source}: not a readable {what}: {_overflow_reason(err)}") from None
    _check_depth(value, source, error)
    return value


def read_json_file(path: str | Path, what: str = "JSON file", *,
                   error: type[CbfcertError] = CertificateError) -> dict:
    """Read a JSON object from a user file.

    Parameters
    ----------
    path : str or Path
        The file.
    what : str
        What the file should be, for messages (``"certificate"``, ``"scenario file"``).
    error : type
        The :class:`CbfcertError` subclass raised (default :class:`CertificateError`).

    Returns
    -------
    dict
        The top-level JSON object.

    Raises
    ------
    CbfcertError
        ``error``: unreadable, binary, not JSON, too large, nested more than
        :data:`MAX_NESTING` levels, an integer of more than 4300 digits, or not an object.
    """
    text = read_text_file(path, what, error=error)
    value = parse_json_text(text, str(path), error=error, what=what)
    if not isinstance(value, dict):
        raise error(f"{path}: a {what} is a JSON object {{...}}, not a "
                    f"{type(value).__name__}")
    return value


def parse_toml_text(text: str, source: str, *, error: type[CbfcertError] = ConfigError) -> dict:
    """``tomllib.loads`` with every failure as ``error`` naming ``source``."""
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise error(
            f"{source}: TOML syntax error: {err}; fix the syntax (https://toml.io: key = value, "
            "strings in double quotes, sections as [name])") from None
    except (RecursionError, ValueError, MemoryError) as err:
        raise error(f"{source}: not a readable TOML file: {_overflow_reason(err)}") from None
    _check_depth(doc, source, error)
    return doc


# ---------------------------------------------------------------------------------------
# writing
# ---------------------------------------------------------------------------------------
_BAD_NAME_CHARS = set('/\\:*?"<>|')


def check_file_name(name: str, key: str = "name") -> str:
    """``name`` if it is one plain file-name component (it becomes a directory name under
    ``out/``); otherwise :class:`ConfigError`. Refused: empty, ``.``/``..``, a leading
    ``.`` or ``-``, path separators and ``:*?"<>|``, control characters, over 100 characters."""
    bad = (not name or name in (".", "..") or name[0] in ".-" or len(name) > 100
           or any(c in _BAD_NAME_CHARS or ord(c) < 32 or ord(c) == 127 for c in name)
           or name != name.strip())
    if bad:
        raise ConfigError(
            f"{key} = {json.dumps(name, ensure_ascii=False)}: must be a plain file name (it names "
            "the output directory out/<name>): 1-100 characters, no '/', '\\', ':', '*', '?', "
            "'\"', '<', '>', '|' or control characters, not starting with '.' or '-', no "
            'surrounding spaces; write e.g. name = "highway"')
    return name


def check_output_dir(path: str | Path, option: str = "--out", *, create: bool = True) -> Path:
    """Create ``path`` (with parents) and prove it writable, before any computation.

    With ``create=False`` nothing is left behind: a missing ``path`` is probed by creating
    and removing a temporary directory in its nearest existing ancestor (for commands
    that write nothing when their input turns out to be bad).

    Raises
    ------
    OutputError
        ``path`` names an existing file, cannot be created, or is not writable; the
        message names the option and the path.
    """
    p = Path(path)
    if "\x00" in str(path):
        raise OutputError(f"{option} {str(path)!r}: a path cannot contain a NUL character; pass "
                          "a directory")
    if p.exists() and not p.is_dir():
        raise OutputError(f"{option} {path}: is an existing file, not a directory; pass a "
                          "directory (it is created if missing)")
    if not create and not p.exists():
        anchor = p.absolute().parent
        while not anchor.exists():
            anchor = anchor.parent
        if not anchor.is_dir():
            raise OutputError(f"{option} {path}: {anchor} is an existing file, not a directory; "
                              "pass another directory")
        try:
            os.rmdir(tempfile.mkdtemp(prefix=".cbfcert-probe-", dir=anchor))
        except OSError as err:
            raise OutputError(f"{option} {path}: cannot write there ({_reason(err)}); pass a "
                              "writable directory") from None
        return p
    try:
        p.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(prefix=".cbfcert-probe-", dir=p)
        os.close(fd)
        os.unlink(probe)
    except FileExistsError:
        raise OutputError(f"{option} {path}: a parent is an existing file, not a directory; "
                          "pass another directory") from None
    except OSError as err:
        raise OutputError(f"{option} {path}: cannot write there ({_reason(err)}); pass a "
                          "writable directory") from None
    return p


@contextlib.contextmanager
def atomic_output(path: str | Path) -> Iterator[Path]:
    """Yield a temporary path next to ``path`` (same suffix, so matplotlib and numpy pick
    the format); on success it replaces ``path`` atomically, on failure it is removed.

    Example::

        with atomic_output(out / "chart.png") as tmp:
            fig.savefig(tmp)
    """
    p = Path(path)
    try:
        p.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp_name = tempfile.mkstemp(prefix=f".{p.stem}.", suffix=f".tmp{p.suffix}", dir=p.parent)
        os.close(fd)
    except OSError as err:
        raise OutputError(f"{p}: cannot write the file ({_reason(err)}); pass a writable "
                          "directory") from None
    tmp = Path(tmp_name)
    try:
        yield tmp
        os.replace(tmp, p)
    except OSError as err:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise OutputError(f"{p}: cannot write the file ({_reason(err)})") from None
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise


def atomic_write_bytes(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically (temp file in the same directory, fsync, rename)."""
    p = Path(path)
    with atomic_output(p) as tmp:
        with tmp.open("wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
    return p


def atomic_write_text(path: str | Path, text: str) -> Path:
    """Write UTF-8 ``text`` to ``path`` atomically (see :func:`atomic_write_bytes`)."""
    return atomic_write_bytes(path, text.encode("utf-8"))
