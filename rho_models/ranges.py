"""Documented plausible ranges of the built-in critical-distance parameters.

A value outside its range is a typing error (a unit, a missing decimal point) and would
overflow the floating-point paths (``a_e = 1e-308`` makes ``v^2/(2 a_e)`` infinite), so
every built-in model refuses it in ``__post_init__`` with a
:class:`~controllers.errors.ConfigError` naming the parameter, the value and the range.
The ``expression`` model's parameters are the user's own and are not limited here.

========================  ==========================  ==============
parameter                 models                      range
========================  ==========================  ==============
``d0`` [m]                every model                 ``[0, 1000]``
``T`` [s]                 time-headway, ttc           ``[0.01, 60]``
``tau``, ``r`` [s]        braking, rss                ``[0, 60]``
``a_e``, ``a_l`` [m/s^2]  braking, quadratic-braking  ``[0.1, 50]``
``b_min``, ``b_max``      rss                         ``[0.1, 50]``
``b``, ``B`` [m/s^2]      sampled-braking             ``[0.1, 50]``
``a_acc``, ``A``          rss, sampled-braking        ``[0, 50]``
``eps`` [s]               sampled-braking             ``[0, 10]``
========================  ==========================  ==============

A nonzero value below ``1e-9`` in magnitude is refused too (no parameter is that fine).
"""

from __future__ import annotations

from fractions import Fraction

from controllers.errors import ConfigError
from controllers.exact import short_number_text

__all__ = ["PLAUSIBLE", "check_plausible_parameters"]

_DECEL = (Fraction(1, 10), Fraction(50))

#: ``{parameter name: (lo, hi)}``, inclusive, for the built-in models.
PLAUSIBLE: dict[str, tuple[Fraction, Fraction]] = {
    "d0": (Fraction(0), Fraction(1000)),
    "T": (Fraction(1, 100), Fraction(60)),
    "tau": (Fraction(0), Fraction(60)),
    "r": (Fraction(0), Fraction(60)),
    "a_e": _DECEL, "a_l": _DECEL, "b_min": _DECEL, "b_max": _DECEL, "b": _DECEL, "B": _DECEL,
    "a_acc": (Fraction(0), Fraction(50)),
    "A": (Fraction(0), Fraction(50)),
    "eps": (Fraction(0), Fraction(10)),
}


def check_plausible_parameters(model) -> None:
    """Refuse a parameter of ``model`` (already exact, after ``_validate_parameters``)
    outside :data:`PLAUSIBLE`."""
    for spec in model.parameters:
        rng = PLAUSIBLE.get(spec.name)
        if rng is None:
            continue
        x = getattr(model, spec.name)
        lo, hi = rng
        if not lo <= x <= hi or (x != 0 and abs(x) < Fraction(1, 10**9)):
            raise ConfigError(
                f"rho model {model.name!r}: {spec.name} = {short_number_text(x)}: outside the plausible range "
                f"[{short_number_text(lo)}, {short_number_text(hi)}] ({spec.meaning}, {spec.unit}); values outside it are "
                "typing errors (a unit, a missing decimal point)")
