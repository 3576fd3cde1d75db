"""Verification layer: parameter files, the domain, Assumption 1, the CBF certificate.

Public API (one ``from .x import Y as Y`` line per name; modules append below).
"""

from .assumption1 import Assumption1Result as Assumption1Result
from .assumption1 import Assumption1Verdict as Assumption1Verdict
from .assumption1 import check_assumption1 as check_assumption1
from .config import Config as Config
from .config import PCCSettings as PCCSettings
from .config import config_to_dict as config_to_dict
from .config import config_to_toml as config_to_toml
from .config import config_with as config_with
from .config import load_config as load_config
from .config import parse_config as parse_config
from .domain import Domain as Domain
from .pieces import Piece as Piece
from .pieces import PieceSet as PieceSet
from .pieces import build_pieces as build_pieces
from .engine import CertificationResult as CertificationResult
from .engine import Verdict as Verdict
from .engine import certify as certify
from .falsifier import Counterexample as Counterexample
from .falsifier import exact_margin as exact_margin
from .falsifier import falsify as falsify
from .falsifier import margin_numpy as margin_numpy
from .certificate import certificate_from_result as certificate_from_result
from .certificate import load_certificate as load_certificate
from .certificate import verify_certificate as verify_certificate
from .certificate import write_certificate as write_certificate
from .stability import chart_data as chart_data
from .stability import max_gain as max_gain
from .stability import plant_stable as plant_stable
from .stability import string_stable as string_stable
from .sweep import run_sweep as run_sweep
