"""The ranges of every scenario field and the rules between fields, checked at load.

:func:`validate_scenario` runs on the merged scenario (packaged defaults + the user's
file) before any work starts, so that ``lambda_d = -20`` is an error in milliseconds, not
after identification and the GA. Every message names the file, the field's path
(``table.field``), the value and the allowed range with its unit.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..control.design import DESIGN_MODES
from ..core.exceptions import ConfigurationError
from ..core.options import OBJECTIVES
from ..model.trajectory import REFERENCE_LIMITS
from ..sim.loop_delay import DELAY_PLACEMENTS, LoopDelay
from ..sim.plant_config import PlantConfig
from .packaged import LAMBDA_MAX, STUDY_PRECISIONS


@dataclass(frozen=True)
class Range:
    """A numeric field: ``low < value`` (or ``<=`` when ``closed_low``) ``<= high``, unit."""
    low: float
    high: float = math.inf
    unit: str = ""
    closed_low: bool = False

    def check(self, value: float) -> bool:
        above = value >= self.low if self.closed_low else value > self.low
        return math.isfinite(value) and above and value <= self.high

    def text(self) -> str:
        return f"{'[' if self.closed_low else '('}{self.low:g}, {self.high:g}] {self.unit}".strip()


POSITIVE = Range(0.0)
NONNEGATIVE = Range(0.0, closed_low=True)

#: ``(table, field) -> Range`` or a tuple of allowed values.
FIELDS: dict[tuple[str, str], Range | tuple] = {
    ("design", "lambda_d"): Range(0.0, LAMBDA_MAX, "rad/s"),
    ("design", "eps_o"): Range(0.0, 1.0, "m"),
    ("design", "eps_s"): Range(0.0, 100.0, "m/s"),
    ("design", "beta"): Range(0.0, 10.0, "-", closed_low=True),
    ("design", "mode"): DESIGN_MODES,
    ("identification", "kp"): Range(0.0, 1e4, "V/m"),
    ("identification", "hold_gain"): Range(0.0, 1e4, "V/m"),
    ("identification", "hold_damping"): Range(0.0, 1e3, "V s/m", closed_low=True),
    ("identification", "ramp_mm_s"): Range(0.0, 100.0, "mm/s"),
    ("identification", "amplitude_mm"): Range(0.0, 50.0, "mm"),
    ("identification", "delay_samples"): (0, 1),
    ("identification", "experiment_kp"): Range(0.0, 1e4, "V/m"),
    ("identification", "experiment_hold_gain"): Range(0.0, 1e4, "V/m"),
    ("identification", "experiment_hold_damping"): Range(0.0, 1e3, "V s/m", closed_low=True),
    ("identification", "experiment_delay_samples"): (0, 1),
    **{("reference", name): Range(low, high, unit, closed_low=closed)
       for name, (low, high, unit, closed) in REFERENCE_LIMITS.items()},
    ("plant", "delay_placement"): DELAY_PLACEMENTS,
    ("plant", "delay_samples"): (0, 1, 2, 3, 4),
    ("plant", "computation_delay"): Range(0.0, 0.9, "control periods", closed_low=True),
    ("plant", "valve"): ("proportional", "servo"),
    ("pareto", "population"): Range(4, 10000, "individuals", closed_low=True),
    ("pareto", "generations"): Range(1, 100000, "generations", closed_low=True),
    ("pareto", "lambda_max"): Range(0.0, LAMBDA_MAX, "rad/s"),
    ("pareto", "beta_max"): Range(0.0, 10.0, "-"),
    ("pareto", "eps_o_min"): Range(0.0, 1.0, "m"),
    ("pareto", "eps_o_max"): Range(0.0, 1.0, "m"),
    ("pareto", "eps_s_min"): Range(0.0, 100.0, "m/s"),
    ("pareto", "eps_s_max"): Range(0.0, 100.0, "m/s"),
    ("tuning", "design_mode"): DESIGN_MODES,
    ("tuning", "objective"): OBJECTIVES,
    ("tuning", "plant"): ("simulation", "experiment"),
    ("tuning", "generations"): Range(1, 100000, "generations", closed_low=True),
    ("tuning", "population"): Range(2, 10000, "individuals", closed_low=True),
    ("tuning", "lambda_min"): Range(0.0, LAMBDA_MAX, "rad/s"),
    ("tuning", "lambda_max"): Range(0.0, LAMBDA_MAX, "rad/s"),
    ("tuning", "seed"): Range(0, 2**63 - 1, "", closed_low=True),
    ("robustness", "plants"): Range(1, 100000, "plants", closed_low=True),
    ("robustness", "seed"): Range(0, 2**63 - 1, "", closed_low=True),
    ("robustness", "failure_rms_mm"): Range(0.0, 1000.0, "mm"),
    ("robustness", "failure_peak_mm"): Range(0.0, 1000.0, "mm"),
    ("robustness", "batch"): Range(1, 4096, "plants", closed_low=True),
    ("robustness", "quantile"): Range(0.0, 1.0, "-"),
    ("robustness", "tuning_plants"): Range(1, 10000, "plants", closed_low=True),
    ("robustness", "tuning_population"): Range(2, 10000, "individuals", closed_low=True),
    ("robustness", "tuning_generations"): Range(1, 100000, "generations", closed_low=True),
    ("robustness", "tuning_seed"): Range(0, 2**63 - 1, "", closed_low=True),
    ("robustness", "precision"): STUDY_PRECISIONS,
}
#: ``(lower, upper)`` field pairs that must be ordered, ``lower < upper``.
ORDERED = [(("tuning", "lambda_min"), ("tuning", "lambda_max")),
           (("tuning", "lambda_min"), ("pareto", "lambda_max")),
           (("pareto", "eps_o_min"), ("pareto", "eps_o_max")),
           (("pareto", "eps_s_min"), ("pareto", "eps_s_max"))]


def _check_field(where: str, table: str, key: str, value: Any) -> None:
    rule = FIELDS.get((table, key))
    if rule is None:
        return
    if isinstance(rule, tuple):
        if value not in rule or isinstance(value, bool):
            raise ConfigurationError(f"{where}: {table}.{key} = {value!r}; allowed: {list(rule)}")
    elif not rule.check(float(value)):
        raise ConfigurationError(f"{where}: {table}.{key} = {value!r} lies outside the allowed range "
                                 f"{rule.text()}")


def check_section(table: str, section: Any, where: str = "argument") -> Any:
    """Every field of one scenario section (a :mod:`~stewart_dyn.scenario.sections` dataclass,
    e.g. a :class:`~stewart_dyn.scenario.sections.RobustnessSection` changed by
    :func:`dataclasses.replace`) against :data:`FIELDS`; returns it, else ConfigurationError
    naming ``where``, ``table.field``, the value and the range."""
    for f in dataclasses.fields(section):
        value = getattr(section, f.name)
        rule = FIELDS.get((table, f.name))
        if isinstance(rule, Range) and (isinstance(value, bool) or not isinstance(value, (int, float))):
            raise ConfigurationError(f"{where}: {table}.{f.name} = {value!r} must be a number in {rule.text()}")
        _check_field(where, table, f.name, value)
    return section


def validate_scenario(scenario: dict, where: str | Path) -> dict:
    """Check every field of ``scenario`` and the rules between fields; returns it.

    Raises
    ------
    ConfigurationError
        Naming ``where`` (the file), the field's path, the value and what would pass.
    """
    for table, fields in scenario.items():
        for key, value in fields.items():
            _check_field(str(where), table, key, value)
    for (ta, ka), (tb, kb) in ORDERED:
        if scenario[ta][ka] >= scenario[tb][kb]:
            raise ConfigurationError(f"{where}: {ta}.{ka} = {scenario[ta][ka]!r} must be below "
                                     f"{tb}.{kb} = {scenario[tb][kb]!r}")
    design, tuning = scenario["design"], scenario["tuning"]
    if tuning["enabled"] and not tuning["lambda_min"] <= design["lambda_d"] <= tuning["lambda_max"]:
        raise ConfigurationError(f"{where}: design.lambda_d = {design['lambda_d']!r} must lie within the GA's "
                                 f"[tuning.lambda_min, tuning.lambda_max] = [{tuning['lambda_min']:g}, "
                                 f"{tuning['lambda_max']:g}] rad/s")
    _check_delay(scenario["plant"], where)
    return scenario


def _check_delay(plant: dict, where: str | Path) -> None:
    """``[plant]``'s loop delay on both plants as the evaluation runs them (a computation
    delay must be a whole number of each plant's integration steps)."""
    try:
        delay = LoopDelay(plant["delay_placement"], plant["delay_samples"], plant["computation_delay"])
        for kind in ("simulation", "experiment"):
            PlantConfig.for_evaluation(kind, delay)
    except ConfigurationError as exc:
        raise ConfigurationError(f"{where}: [plant] delay_placement = {plant['delay_placement']!r}, "
                                 f"delay_samples = {plant['delay_samples']!r}, computation_delay = "
                                 f"{plant['computation_delay']!r}: {exc}") from None


__all__ = ["FIELDS", "ORDERED", "Range", "check_section", "validate_scenario"]
