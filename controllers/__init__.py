"""``controllers``: the truck, its control laws, saturation, the safety filter and presets.

The bottom layer of cbfcert (numpy and sympy only). Paper labels refer to
``shared/reference`` (the LaTeX source); MATH.md sections 1-2 are normative.

* parameters: :class:`CCCParams` (:class:`CCCVariant`), :class:`InputLimits`,
  :class:`VehicleParams`;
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

from . import symbols as symbols
from .ccc import CCCParams as CCCParams
from .ccc import CCCVariant as CCCVariant
from .ccc_law import LawPiece as LawPiece
from .ccc_law import acc_command as acc_command
from .ccc_law import acc_command_exact as acc_command_exact
from .ccc_law import ccc_command as ccc_command
from .ccc_law import ccc_command_exact as ccc_command_exact
from .ccc_law import ccc_law_pieces as ccc_law_pieces
from .errors import CbfcertError as CbfcertError
from .errors import CertificateError as CertificateError
from .errors import ConfigError as ConfigError
from .errors import FormulaError as FormulaError
from .errors import OutputError as OutputError
from .errors import RouteError as RouteError
from .errors import ScenarioError as ScenarioError
from .errors import SolverError as SolverError
from .errors import UnknownNameError as UnknownNameError
from .exact import fraction_str as fraction_str
from .exact import is_number as is_number
from .exact import parse_fraction as parse_fraction
from .exact import to_fraction as to_fraction
from .gains import gain_A as gain_A
from .gains import gain_A_exact as gain_A_exact
from .gains import gain_B as gain_B
from .gains import gain_B_exact as gain_B_exact
from .limits import InputLimits as InputLimits
from .pcc_law import PiecewiseLinearProfile as PiecewiseLinearProfile
from .pcc_law import pcc_command as pcc_command
from .pcc_law import pcc_command_exact as pcc_command_exact
from .presets import preset_names as preset_names
from .presets import preset_path as preset_path
from .range_policy import range_policy as range_policy
from .range_policy import range_policy_exact as range_policy_exact
from .range_policy import speed_policy as speed_policy
from .range_policy import speed_policy_exact as speed_policy_exact
from .safety_filter import ActiveController as ActiveController
from .safety_filter import safety_filter as safety_filter
from .safety_filter import safety_filter_exact as safety_filter_exact
from .saturation import effective_input as effective_input
from .saturation import effective_input_exact as effective_input_exact
from .saturation import lower_limit as lower_limit
from .saturation import saturate as saturate
from .saturation import saturate_exact as saturate_exact
from .saturation import upper_limit as upper_limit
from .saturation import upper_limit_exact as upper_limit_exact
from .truck import drive_input as drive_input
from .truck import energy as energy
from .truck import f1 as f1
from .truck import f2 as f2
from .truck import truck_acceleration as truck_acceleration
from .vehicle import VehicleParams as VehicleParams

__all__ = [
    "symbols",
    "CCCParams", "CCCVariant", "InputLimits", "VehicleParams",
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
