"""``controllers``: the truck, its control laws, saturation, the safety filter and presets.

The bottom layer of cbfcert (numpy and sympy only). Paper labels are the LaTeX
labels of the paper's source; the models are documented in docs/models.md.

* parameters: :class:`CCCParams` (:class:`CCCVariant`), :class:`InputLimits`,
  :class:`VehicleParams`, :class:`Implementation` (sampling, lag, sensor error, V2X age);
* the CCC/ACC law ``eq:safecontroller``: :func:`range_policy`, :func:`speed_policy`,
  :func:`gain_A`, :func:`gain_B`, :func:`ccc_command` (= :data:`acc_command`),
  :func:`ccc_command_exact`, :func:`ccc_law_pieces` (:class:`LawPiece`);
* saturation ``eq:adeslimits``: :func:`saturate`, :func:`upper_limit`,
  :func:`effective_input` (+ ``_exact`` forms);
* PCC ``eq:nominalcontroller``: :func:`pcc_command`, :class:`PiecewiseLinearProfile`;
* the safety filter ``eq:safetyfilter``: :func:`safety_filter`, :class:`ActiveController`;
* the truck ``eq:vehiclemodel2``, ``eq:energy``: :func:`f1`, :func:`f2`,
  :func:`truck_acceleration`, :func:`drive_input`, :func:`energy`;
* presets: :func:`preset_path`, :func:`preset_names`.
"""

# The names are imported lazily (PEP 562): ``import controllers.errors`` (which every command
# needs for its error messages) must not pay for sympy and numpy; `cbfcert --help` starts fast.
from __future__ import annotations

import importlib

# Two functions share their module's name; bound eagerly (numpy only) so that the package
# attribute is the function, whatever is imported later (as with the former eager imports).
from .range_policy import range_policy as range_policy
from .safety_filter import safety_filter as safety_filter

_API = {
    "symbols": ".symbols",
    "CCCParams": "ccc",
    "CCCVariant": "ccc",
    "LawPiece": "ccc_law",
    "acc_command": "ccc_law",
    "acc_command_exact": "ccc_law",
    "ccc_command": "ccc_law",
    "ccc_command_exact": "ccc_law",
    "ccc_law_pieces": "ccc_law",
    "CbfcertError": "errors",
    "CertificateError": "errors",
    "ConfigError": "errors",
    "FormulaError": "errors",
    "OutputError": "errors",
    "RouteError": "errors",
    "ScenarioError": "errors",
    "SolverError": "errors",
    "UnknownNameError": "errors",
    "fraction_str": "exact",
    "is_number": "exact",
    "parse_fraction": "exact",
    "to_fraction": "exact",
    "gain_A": "gains",
    "gain_A_exact": "gains",
    "gain_B": "gains",
    "gain_B_exact": "gains",
    "Implementation": "implementation",
    "InputLimits": "limits",
    "PiecewiseLinearProfile": "pcc_law",
    "pcc_command": "pcc_law",
    "pcc_command_exact": "pcc_law",
    "preset_names": "presets",
    "preset_path": "presets",
    "range_policy": "range_policy",
    "range_policy_exact": "range_policy",
    "speed_policy": "range_policy",
    "speed_policy_exact": "range_policy",
    "ActiveController": "safety_filter",
    "safety_filter": "safety_filter",
    "safety_filter_exact": "safety_filter",
    "effective_input": "saturation",
    "effective_input_exact": "saturation",
    "lower_limit": "saturation",
    "saturate": "saturation",
    "saturate_exact": "saturation",
    "upper_limit": "saturation",
    "upper_limit_exact": "saturation",
    "drive_input": "truck",
    "energy": "truck",
    "f1": "truck",
    "f2": "truck",
    "truck_acceleration": "truck",
    "VehicleParams": "vehicle",
}


def __getattr__(name: str):
    mod = _API.get(name)
    if mod is None:
        raise AttributeError(f"module 'controllers' has no attribute {name!r}")
    if mod.startswith("."):
        value = importlib.import_module(mod, __name__)
    else:
        value = getattr(importlib.import_module(f".{mod}", __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_API))


__all__ = [
    "symbols",
    "CCCParams", "CCCVariant", "InputLimits", "VehicleParams", "Implementation",
    "CbfcertError", "ConfigError", "FormulaError", "UnknownNameError", "CertificateError",
    "ScenarioError", "RouteError", "SolverError", "OutputError",
    "to_fraction", "fraction_str", "parse_fraction", "is_number",
    "range_policy", "speed_policy", "range_policy_exact", "speed_policy_exact",
    "gain_A", "gain_B", "gain_A_exact", "gain_B_exact",
    "ccc_command", "acc_command", "ccc_command_exact", "acc_command_exact",
    "LawPiece", "ccc_law_pieces",
    "lower_limit", "upper_limit", "upper_limit_exact", "saturate", "saturate_exact",
    "effective_input", "effective_input_exact",
    "pcc_command", "pcc_command_exact", "PiecewiseLinearProfile",
    "ActiveController", "safety_filter", "safety_filter_exact",
    "f1", "f2", "truck_acceleration", "drive_input", "energy",
    "preset_path", "preset_names",
]
