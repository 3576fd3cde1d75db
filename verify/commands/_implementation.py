"""The implementation options, one set for every command that takes them.

``certify``, ``region``, ``sweep``, ``envelope`` and ``stress`` accept ``--dt-c``, ``--lag``,
``--v2x-delay``, ``--error-h``, ``--error-v``, ``--error-v1`` and ``--lag-window`` with the same
names, units and ranges, so one set of settings means the same thing everywhere. Each given
option overrides the key of the parameter file's ``[implementation]`` table
(docs/implementation.md); an option left out keeps the file's value.
"""

from __future__ import annotations

import functools
from typing import Any, Callable

import click

from ._options import Real

__all__ = ["implementation_options", "with_implementation", "OPTION_KEYS"]

#: option name -> ([implementation] key, metavar, unit, largest value, help)
OPTION_KEYS: dict[str, tuple[str, str, str, float, str]] = {
    "dt_c": ("dt_c", "DT", "s", 10,
             "Controller sample period dt_c [s] (zero-order hold); 0 = continuous."),
    "lag": ("tau_a", "TAU", "s", 10, "First-order actuator lag tau_a [s]."),
    "v2x_delay": ("sigma_v2x", "D", "s", 10, "V2X latency sigma_v2x [s]: largest age of the V2X data."),
    "error_h": ("e_h", "EH", "m", 100, "Bound on the distance measurement error e_h [m]."),
    "error_v": ("e_v", "EV", "m/s", 10, "Bound on the own-speed measurement error e_v [m/s]."),
    "error_v1": ("e_v1", "EV1", "m/s", 10, "Bound on the lead-speed measurement error e_v1 [m/s]."),
    "lag_window": ("lag_window", "S0", "s", 60,
                   "Window s0 [s] of the actuator-lag bound (docs/implementation.md)."),
}


def implementation_options(func: Callable[..., Any]) -> Callable[..., Any]:
    """Add the implementation options; the command receives ``implementation``: a dict of the
    given ones by ``[implementation]`` key (exact decimal text as floats), for
    :func:`with_implementation`."""

    @functools.wraps(func)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        given = {}
        for opt, (key, *_rest) in OPTION_KEYS.items():
            value = kwargs.pop(opt)
            if value is not None:
                given[key] = value
        return func(*args, implementation=given, **kwargs)

    for opt, (key, metavar, unit, most, text) in reversed(list(OPTION_KEYS.items())):
        flag = "--" + opt.replace("_", "-")
        lo_open = opt == "lag_window"
        wrapper = click.option(flag, opt, default=None, metavar=metavar,
                               type=Real(0, most, lo_open=lo_open, unit=unit),
                               help=text + " Overrides [implementation] " + key + ". Default: "
                               + ("the file's value, else chosen by the tool."
                                  if opt == "lag_window" else "the file's value, else 0.")
                               )(wrapper)
    return wrapper


def with_implementation(cfg: Any, given: dict[str, Any]) -> Any:
    """``cfg`` with the given implementation options in its ``[implementation]`` table
    (re-validated: a value breaking a rule is a ConfigError naming the key)."""
    if not given:
        return cfg
    from ..config import config_with

    return config_with(cfg, **given)
