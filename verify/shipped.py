"""Parameter files shipped with the toolkit: the paper's presets and the examples.

Wherever a command takes a parameter file it also takes a bare *name* (``track``,
``highway``, ``touching_zero``, ...): :func:`resolve_parameter_file` maps the name to the
shipped file when no file of that name exists in the working directory. A path that
exists always wins, so a local ``track`` file is never shadowed.

- presets: ``controllers/presets/*.toml`` (package data of :mod:`controllers.presets`);
- examples: ``examples/*.toml`` of the repository, installed as the package data
  ``verify.examples`` (``pyproject.toml`` maps that package to the ``examples/`` folder),
  so the same names work from a clone and after ``pip install``.
"""

from __future__ import annotations

import enum
import os
import pathlib
from dataclasses import dataclass

from controllers.errors import ConfigError
from controllers.presets import preset_names, preset_path

__all__ = ["ShippedKind", "ShippedFile", "shipped_files", "resolve_parameter_file", "examples_dir"]

_SUFFIX = ".toml"


class ShippedKind(enum.Enum):
    """Where a shipped parameter file comes from."""

    PRESET = "preset"
    EXAMPLE = "example"


@dataclass(frozen=True, kw_only=True)
class ShippedFile:
    """One shipped parameter file.

    Attributes
    ----------
    name : str
        What to type on the command line (the file stem, e.g. ``"track"``).
    kind : ShippedKind
        Preset of the paper or example.
    path : pathlib.Path
        The file.
    summary : str
        Its first comment line (what the file is).
    """

    name: str
    kind: ShippedKind
    path: pathlib.Path
    summary: str

    def __post_init__(self) -> None:
        if not isinstance(self.kind, ShippedKind):
            raise ConfigError(f"ShippedFile.kind = {self.kind!r}: must be a ShippedKind")
        if not self.name:
            raise ConfigError("ShippedFile.name = '': must not be empty")


def examples_dir() -> pathlib.Path | None:
    """The folder of the shipped examples: the installed package data ``verify/examples/``,
    else the ``examples/`` folder of the checkout this module runs from (``None`` if neither)."""
    here = pathlib.Path(__file__).resolve().parent
    for candidate in (here / "examples", here.parent / "examples"):
        if candidate.is_dir():
            return candidate
    return None


def _summary(path: pathlib.Path) -> str:
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except OSError:
        return ""
    for line in lines:
        text = line.strip()
        if text.startswith("#"):
            return text.lstrip("#").strip()
        if text:
            break
    return ""


def shipped_files() -> list[ShippedFile]:
    """Every shipped parameter file, presets first, then examples; each group sorted by name.

    The malformed inputs in ``examples/bad/`` are not listed (they are not parameter files
    a user would run; they demonstrate the error messages).
    """
    out = [ShippedFile(name=n, kind=ShippedKind.PRESET, path=preset_path(n),
                       summary=_summary(preset_path(n))) for n in preset_names()]
    taken = {f.name for f in out}
    ex = examples_dir()
    if ex is not None:
        for p in sorted(ex.glob(f"*{_SUFFIX}")):
            name = p.name[: -len(_SUFFIX)]
            if name not in taken:
                out.append(ShippedFile(name=name, kind=ShippedKind.EXAMPLE, path=p,
                                       summary=_summary(p)))
    return out


def resolve_parameter_file(text: str | os.PathLike[str]) -> pathlib.Path:
    """The file that a command-line parameter-file argument means.

    ``text`` itself when such a file (or directory) exists; otherwise, when ``text`` is a
    bare name (no directory part, optional ``.toml``) of a shipped preset or example, that
    file; otherwise ``text`` unchanged (reading it then reports "cannot read").
    """
    p = pathlib.Path(text)
    if p.exists():
        return p
    s = os.fspath(text)
    if not s or "/" in s or os.sep in s or (os.altsep and os.altsep in s):
        return p
    stem = s[: -len(_SUFFIX)] if s.endswith(_SUFFIX) else s
    for f in shipped_files():
        if f.name == stem:
            return f.path
    return p
