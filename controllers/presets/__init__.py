"""Parameter presets shipped with the toolkit (TOML files next to this module).

``track`` -- the on-track experiments (``tab:NPG_parameters``, ``tab:truckparameters``);
``highway`` -- the highway experiments (``tab:Kentucky_parameters``). Both follow the
parameter-file schema read by :mod:`verify.config`.
"""

from __future__ import annotations

import difflib
import os
import pathlib
from importlib import resources

from ..errors import UnknownNameError

__all__ = ["preset_path", "preset_names"]

_SUFFIX = ".toml"


def _files() -> pathlib.Path:
    root = resources.files(__name__)
    # A package installed from a directory or wheel is a real directory; a zipped install
    # (not supported) would give a Traversable without a file-system path.
    return pathlib.Path(os.fspath(root))  # type: ignore[arg-type]


def preset_names() -> list[str]:
    """Names of the shipped presets (file stems), sorted: e.g. ``["highway", "track"]``."""
    return sorted(p.name[: -len(_SUFFIX)] for p in _files().iterdir() if p.name.endswith(_SUFFIX))


def preset_path(name: str) -> pathlib.Path:
    """Path of the preset ``name`` (``"track"``; ``"track.toml"`` is accepted too).

    Raises
    ------
    UnknownNameError
        If there is no such preset; the message suggests close matches.
    """
    stem = name[: -len(_SUFFIX)] if name.endswith(_SUFFIX) else name
    names = preset_names()
    if stem not in names:
        close = difflib.get_close_matches(stem, names, n=3, cutoff=0.5)
        hint = f"; did you mean {', '.join(repr(c) for c in close)}?" if close else ""
        raise UnknownNameError(
            f"preset = {name!r}: no such preset{hint} (known: {', '.join(names)})"
        )
    return _files() / f"{stem}{_SUFFIX}"
