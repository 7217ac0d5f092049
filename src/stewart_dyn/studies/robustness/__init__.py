"""Robustness of SMC and SMCSPO over drawn plants: the Monte-Carlo study.

* :mod:`~stewart_dyn.sim.drawn_parameters`: the drawn plant as runtime parameter states of
  the experiment plant (valve spread, null bias, hysteresis, supply pressure, pump flow
  limit, payload, disturbances);
* :mod:`~stewart_dyn.studies.robustness.spread`: the tolerances (``data/robustness.toml``) and the
  seeded draws;
* :mod:`~stewart_dyn.studies.robustness.study`: the Monte-Carlo study (batched, dask, resume);
* :mod:`~stewart_dyn.studies.robustness.plots`: figures, tables and the report section;
* :mod:`~stewart_dyn.studies.robustness.stage`: :func:`robustness_stage` (``stewart-dyn
  robustness``, and for ``reproduce``) and :func:`report_section`.

May import: every layer below :mod:`stewart_dyn.studies` and the evaluation protocol.
"""

from .spread import PlantSet, PlantSpread, payload_reference
from .stage import RobustnessResult, RobustnessSettings, report_section, robustness_stage
from .study import StudyInputs, StudyResult, run_study

__all__ = ["PlantSet", "PlantSpread", "RobustnessResult", "RobustnessSettings", "StudyInputs", "StudyResult",
           "payload_reference", "report_section", "robustness_stage", "run_study"]
