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
