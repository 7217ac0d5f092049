r"""The scenario as typed data: one frozen dataclass per TOML table, changed with
:func:`dataclasses.replace` (or :meth:`Scenario.with_changes`), never edited in place.

:func:`~stewart_dyn.scenario.loader.load_scenario` validates a TOML file
(:mod:`stewart_dyn.scenario.schema`: every field's type and range, the rules between
fields) and returns a :class:`Scenario`; ``data/paper.toml`` documents every field.
Units are SI unless a field's name says otherwise (``roll_deg``, ``ramp_mm_s``,
``amplitude_mm``, ``failure_rms_mm``).

>>> from stewart_dyn.scenario.loader import load_scenario
>>> s = load_scenario()
>>> s.design.lambda_d, s.plant.valve
(20.0, 'proportional')
>>> s.with_changes("tuning", enabled=False).tuning.enabled, s.tuning.enabled
(False, True)
"""

from __future__ import annotations

import dataclasses
from dataclasses import asdict, dataclass, fields
from typing import Any

from ..core.exceptions import ConfigurationError
from ..hydraulics.valves import ValveName
from ..sim.loop_delay import DelayPlacement, LoopDelay
from ..core.options import DesignMode, Objective, PlantKind


@dataclass(frozen=True)
class DesignSection:
    """``[design]``: the Eq. 18 design of both plants.

    Attributes: ``lambda_d`` (rad/s), ``eps_o`` (m), ``eps_s`` (m/s), ``beta`` (-), ``mode``.
    """

    lambda_d: float
    eps_o: float
    eps_s: float
    beta: float
    mode: DesignMode


@dataclass(frozen=True)
class IdentificationSection:
    """``[identification]``: the signal-compression experiments of both plants.

    P gains ``kp``, ``hold_gain`` (V/m), ``hold_damping`` (V s/m) and ``delay_samples`` of the
    simulation plant, ``experiment_kp``, ``experiment_hold_gain``, ``experiment_hold_damping``,
    ``experiment_delay_samples`` of the experiment rig; the ramp ``ramp_mm_s`` (mm/s) and the TSP peak ``amplitude_mm`` (mm).
    """

    kp: float
    hold_gain: float
    hold_damping: float
    ramp_mm_s: float
    amplitude_mm: float
    delay_samples: int
    experiment_kp: float
    experiment_hold_gain: float
    experiment_delay_samples: int
    experiment_hold_damping: float

    def loop(self, kind: PlantKind) -> tuple[float, float, int]:
        """``(kp, hold_gain, delay_samples)`` of the identification loops on plant ``kind``."""
        if kind == "simulation":
            return self.kp, self.hold_gain, self.delay_samples
        return self.experiment_kp, self.experiment_hold_gain, self.experiment_delay_samples

    def loop_damping(self, kind: PlantKind) -> float:
        """The holding legs' derivative gain (V s/m) of the identification loops on plant ``kind``."""
        return self.hold_damping if kind == "simulation" else self.experiment_hold_damping


@dataclass(frozen=True)
class ReferenceSection:
    """``[reference]``: the Fig. 6 motion, keyword arguments of
    :func:`~stewart_dyn.model.trajectory.paper_roll_translation` (:meth:`as_kwargs`).

    ``duration`` (s), ``roll_deg`` (deg), ``roll_hz``, ``surge_hz``, ``heave_hz`` (Hz),
    ``surge``, ``heave`` (m), ``ramp`` (s, fade-in), ``hold`` (s at home before the motion).
    """

    duration: float
    roll_deg: float
    roll_hz: float
    surge: float
    surge_hz: float
    heave: float
    heave_hz: float
    ramp: float
    hold: float

    def as_kwargs(self) -> dict[str, float]:
        """The fields as the keyword arguments of the reference generator."""
        return asdict(self)


@dataclass(frozen=True)
class PlantSection:
    """``[plant]``: the loop delay of both plants (``delay_placement``, ``delay_samples``,
    ``computation_delay`` as a fraction of the control period,
    :class:`~stewart_dyn.sim.loop_delay.LoopDelay`) and the experiment rig's ``valve``
    (:mod:`stewart_dyn.hydraulics.valves`); ``urdf``: the platform's URDF file (absolute once
    loaded), ``""`` the packaged model (:meth:`urdf_path`)."""

    delay_placement: DelayPlacement
    delay_samples: int
    computation_delay: float
    urdf: str
    valve: ValveName

    @property
    def urdf_path(self) -> str | None:
        """The URDF for :meth:`~stewart_dyn.model.platform.Platform.from_urdf` (``None``: packaged)."""
        return self.urdf or None

    @property
    def delay(self) -> LoopDelay:
        """The loop delay of both plants."""
        return LoopDelay(self.delay_placement, self.delay_samples, self.computation_delay)

    def identification_delay(self, samples: int) -> LoopDelay:
        """An identification loop's delay: ``samples`` periods at this placement, no
        computation delay (the sampled-loop model has whole samples)."""
        return LoopDelay(self.delay_placement, samples, 0.0)


@dataclass(frozen=True)
class ParetoSection:
    """``[pareto]``: NSGA-II over (lambda_d, beta, eps_o, eps_s); bounds in rad/s, -, m, m/s."""

    enabled: bool
    population: int
    generations: int
    lambda_max: float
    beta_max: float
    eps_o_min: float
    eps_o_max: float
    eps_s_min: float
    eps_s_max: float


@dataclass(frozen=True)
class TuningSection:
    """``[tuning]``: the paper GA (and the project GA) over ``lambda_d`` in
    [``lambda_min``, ``lambda_max``] rad/s on ``plant``."""

    enabled: bool
    design_mode: DesignMode
    objective: Objective
    project_ga: bool
    plant: PlantKind
    generations: int
    population: int
    lambda_min: float
    lambda_max: float
    seed: int


@dataclass(frozen=True)
class RobustnessSection:
    """``[robustness]``: the Monte-Carlo study (:mod:`stewart_dyn.studies.robustness`); thresholds in
    mm, ``spread`` a tolerance file ("" the packaged one)."""

    enabled: bool
    plants: int
    seed: int
    failure_rms_mm: float
    failure_peak_mm: float
    batch: int
    quantile: float
    tuning: bool
    tuning_plants: int
    tuning_population: int
    tuning_generations: int
    tuning_seed: int
    spread: str
    precision: str


#: TOML table -> its section type, in the order of ``data/paper.toml``.
SECTIONS: dict[str, type] = {
    "design": DesignSection, "identification": IdentificationSection, "reference": ReferenceSection,
    "plant": PlantSection, "pareto": ParetoSection, "tuning": TuningSection, "robustness": RobustnessSection}


@dataclass(frozen=True)
class Scenario:
    """A validated scenario: one typed, frozen section per table, and where it came from."""

    design: DesignSection
    identification: IdentificationSection
    reference: ReferenceSection
    plant: PlantSection
    pareto: ParetoSection
    tuning: TuningSection
    robustness: RobustnessSection
    source: str = dataclasses.field(default="", compare=False)

    @classmethod
    def from_tables(cls, tables: dict[str, dict[str, Any]], source: str = "") -> "Scenario":
        """Build from validated TOML tables (:func:`~stewart_dyn.scenario.loader.load_scenario`); a
        missing or unknown table or field is a ConfigurationError naming it."""
        missing = sorted(set(SECTIONS) - set(tables))
        if missing:
            raise ConfigurationError(f"{source}: missing table(s) {missing}")
        sections = {}
        for name, kind in SECTIONS.items():
            expected = {f.name for f in fields(kind)}
            given = set(tables[name])
            if given != expected:
                raise ConfigurationError(f"{source}: [{name}] has fields {sorted(given ^ expected)} "
                                         f"that do not match {sorted(expected)}")
            sections[name] = kind(**tables[name])
        return cls(**sections, source=source)

    def to_tables(self) -> dict[str, dict[str, Any]]:
        """The TOML tables (``{table: {field: value}}``), e.g. to write the scenario back."""
        return {name: asdict(getattr(self, name)) for name in SECTIONS}

    def with_changes(self, table: str, **changes: Any) -> "Scenario":
        """A copy with fields of one table changed (``dataclasses.replace`` on the section);
        the values are not re-validated: use :func:`~stewart_dyn.scenario.loader.load_scenario` on a
        file for user input."""
        if table not in SECTIONS:
            raise ConfigurationError(f"unknown scenario table {table!r}; allowed: {list(SECTIONS)}")
        return dataclasses.replace(self, **{table: dataclasses.replace(getattr(self, table), **changes)})


__all__ = ["Scenario", "SECTIONS", "DesignSection", "IdentificationSection", "ReferenceSection",
           "PlantSection", "ParetoSection", "TuningSection", "RobustnessSection"]
