"""One designed document per result kind: region, sweep, chart, stress, simulation, PCC
profile, experiment and the safety case (the certificate's is :mod:`reports.certification`).

Each builder takes a validated result document and a :class:`Context` (figure directory,
the result file's directory, renderer versions) and returns a :class:`~reports.model.Report`
whose page 1 answers the command's question in a coloured verdict box.
"""

from __future__ import annotations

from ._common import Context as Context
from .case import case_model as case_model
from .chart import chart_model as chart_model
from .experiment import experiment_model as experiment_model
from .pcc import pcc_model as pcc_model
from .region import region_model as region_model
from .simulation import simulation_model as simulation_model
from .stress import stress_model as stress_model
from .sweep import sweep_model as sweep_model

#: Builder of each document kind.
BUILDERS = {
    "region": region_model, "sweep": sweep_model, "chart": chart_model,
    "stress": stress_model, "simulation": simulation_model, "pcc": pcc_model,
    "experiment": experiment_model, "case": case_model,
}

__all__ = ["BUILDERS", "Context", "case_model", "chart_model", "experiment_model", "pcc_model",
           "region_model", "simulation_model", "stress_model", "sweep_model"]
