r"""Settings of the GA tuning of :math:`\lambda_d` (Sec. 3.2), validated, stored as TOML.

A settings file has one table ``[tuning]``; every field is optional::

    [tuning]
    lambda_d = [5.0, 47.5]     # rad/s, bounds searched by the GA (Eq. 18 pole magnitude)
    beta = 1.0                 # -, fixed; or [lo, hi] to let the GA search it too (Eq. 15)
    eps_o = 0.0135             # m, observer boundary layer (Eq. 16), fixed or [lo, hi]
    eps_s = 0.5                # m/s, controller boundary layer (Eq. 12), fixed or [lo, hi]
    population = 8             # individuals per generation
    generations = 20           # the paper ran 500
    seed = 1                   # GA random stream (and sensor noise of the experiment plant)
    levels = 4096              # values per free variable between its bounds (0: continuous)
    weight = 1.0               # W of Eq. 20
    plant = "simulation"       # or "experiment"
    duration = 10.0            # s of the Fig. 6 reference per evaluation
    hold = 3.0                 # s at home before the motion (not in S_e)
    delay_samples = 1          # loop delay of the plant in periods (0-4); default 1
    delay_placement = "command"   # or "reading" (a stale sensor) or "none" (stewart_dyn.sim.loop_delay)
    computation_delay = 0.0    # fraction of the period before the command acts
    identification = "identification.toml"   # nominal model; default: the Eq. 25 split
    design_mode = "compensated"   # or "paper" (Table 2): gains_from_lambda's mode
    objective = "sliding"      # Eq. 19 on the estimated s_hat; "tracking": on the true state;
                               # "measured": on the measured error y - l_d; "measured_effort":
                               # that plus the input's total variation (tuning/objectives.py)
    noise_std = 2e-5           # m, sensor white noise of the plant; default: the plant's
    checkpoint = "tuning_checkpoint.npz"     # default: beside the outputs
    scheduler = "tcp://host:8786"            # dask scheduler; default: evaluate locally

Relative paths are taken relative to the settings file. Every bad field raises
:class:`~stewart_dyn.core.exceptions.ConfigurationError` naming the file, the field, the value
and the allowed range.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import asdict, dataclass, fields, replace
from pathlib import Path
from typing import Any

import tomli_w

from ..control.design import DESIGN_MODES
from ..control.gains import MAX_LAMBDA_DT
from ..core import options
from ..core.atomic import atomic_write_text
from ..core.exceptions import ConfigurationError
from ..core.options import PLANT_KINDS, DesignMode, Objective, PlantKind
from ..sim.loop_delay import MAX_DELAY_SAMPLES, DelayPlacement, LoopDelay
from ..sim.plant_config import PlantConfig

#: Searchable design variables: (unit, smallest allowed value, whether it may equal it).
VARIABLES: dict[str, tuple[str, float, bool]] = {
    "lambda_d": ("rad/s", 0.0, False),
    "beta": ("-", 0.0, True),
    "eps_o": ("m", 0.0, False),
    "eps_s": ("m/s", 0.0, False),
}
PLANTS = PLANT_KINDS
#: Fitness objectives (:class:`~stewart_dyn.tuning.fitness.RolloutFitness`).
OBJECTIVES = options.OBJECTIVES
MAX_DURATION = 600.0
#: Largest design grid (:mod:`stewart_dyn.tuning.grid`): 24 bits per variable.
MAX_LEVELS = 2**24
#: Largest sensor noise (m) of ``noise_std``: 1 mm, far above any leg-length sensor's.
MAX_NOISE = 1e-3
#: Fields a resumed run may change (they do not alter the search).
RUN_ONLY_FIELDS = ("generations", "checkpoint", "scheduler")

Spec = float | tuple[float, float]


def plant_config(kind: PlantKind, delay: LoopDelay | None = None) -> PlantConfig:
    """The plant of ``kind`` ("simulation" or "experiment") as the evaluation protocol runs
    it with the loop ``delay`` (:meth:`~stewart_dyn.sim.plant_config.PlantConfig.for_evaluation`)."""
    return PlantConfig.for_evaluation(kind, delay)


def _number(name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ConfigurationError(f"field '{name}' = {value!r} must be a finite number")
    return float(value)


def _integer(name: str, value: Any, low: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < low:
        raise ConfigurationError(f"field '{name}' = {value!r} must be an integer >= {low}")
    return value


def _variable(name: str, value: Any, high: float) -> Spec:
    """A fixed value or ``(lo, hi)`` bounds of a design variable, checked against its range."""
    unit, low, closed = VARIABLES[name]
    allowed = f"{'[' if closed else '('}{low:g}, {high:g}] {unit}"
    bounded = isinstance(value, (list, tuple))
    if bounded and len(value) != 2:
        raise ConfigurationError(f"field '{name}' = {value!r} must be a number or a pair "
                                 f"[lo, hi] within {allowed}")
    values = tuple(_number(name, v) for v in value) if bounded else (_number(name, value),)
    for v in values:
        if v < low or (v == low and not closed) or v > high:
            raise ConfigurationError(f"field '{name}' = {value!r} lies outside the allowed "
                                     f"range {allowed}")
    if bounded and not values[0] < values[1]:
        raise ConfigurationError(f"field '{name}' = {value!r}: bounds must satisfy lo < hi")
    return (values[0], values[1]) if bounded else values[0]


@dataclass(frozen=True)
class TuningSettings:
    r"""What the GA searches and how (Sec. 3.2, Eqs. 18-20).

    Attributes
    ----------
    lambda_d : (float, float)
        Bounds of :math:`\lambda_d` (rad/s); the upper one obeys
        :math:`\lambda_d\Delta t \le` :data:`~stewart_dyn.control.gains.MAX_LAMBDA_DT`.
        Default upper bound: :func:`~stewart_dyn.control.stability.lambda_upper_bound` of
        the default design on the Eq. 25 nominal model with one sample of loop delay,
        :math:`0.75 \cdot 63.3` = 47.5 rad/s (the stable limit of the sampled loop with the
        delay, with the margin of :data:`~stewart_dyn.control.stability.BOUND_FRACTION`).
    beta, eps_o, eps_s : float or (float, float)
        Fixed value or GA bounds of :math:`\beta` (-), :math:`\varepsilon_o` (m),
        :math:`\varepsilon_s` (m/s).
    population, generations, seed : int
        GA population size, number of generations, random seed.
    levels : int
        Number of evenly spaced values each free variable may take between its bounds
        (:mod:`stewart_dyn.tuning.grid`: the resolution of a binary-coded GA, 4096 = 12 bits,
        8.4 mrad/s over the default :math:`\lambda_d` bounds), in [2, 2^24]; a design proposed
        again is not simulated again. 0: the continuous real-coded GA.
    weight : float
        :math:`W` of Eq. 20 (> 0).
    plant : str
        "simulation" or "experiment" (:class:`~stewart_dyn.sim.plant_config.PlantConfig`).
    duration : float
        Length (s) of the Fig. 6 motion each individual tracks.
    hold : float
        Hold at home (s) before the motion, under control; excluded from :math:`S_e`.
    delay_samples : int or None
        The plant's loop delay in periods (0 to 4); ``None``: 1, the evaluation's default.
    delay_placement : str
        Where it sits: ``"command"``, ``"reading"`` or ``"none"`` (:attr:`delay`).
    computation_delay : float
        Computation delay as a fraction of the control period, [0, 1).
    identification : str or None
        ``identification.toml`` with the nominal model; ``None``: the Eq. 25 split.
    design_mode : str
        ``mode`` of :func:`~stewart_dyn.control.gains_from_lambda` (``"compensated"`` or
        ``"paper"``).
    objective : str
        ``"sliding"`` (the paper's Eq. 19 on the estimated :math:`\hat s`),
        ``"tracking"`` (the same sum on :math:`\dot e + c_0 e` of the true leg error,
        :math:`c_0` = 20 1/s fixed, which sees the error the estimate cannot, e.g. that of
        the sample delay or of a sluggish observer; a simulation-study option),
        ``"measured"`` (the same sum on the measured error :math:`y - l_d`, what a rig
        computes) or ``"measured_effort"`` (``"measured"`` plus
        :math:`w\,\mathrm{TV}(u)`); :mod:`stewart_dyn.tuning.objectives`.
    noise_std : float or None
        Standard deviation (m) of the sensor's white noise, in [0, 1e-3]; ``None``: the
        plant's (20 um on the experiment plant).
    checkpoint : str or None
        Checkpoint file; ``None``: ``tuning_checkpoint.npz`` in the output folder.
    scheduler : str or None
        Address of a dask scheduler; ``None``: one local batch per generation.
    """

    lambda_d: tuple[float, float] = (5.0, 47.5)
    beta: Spec = 1.0
    eps_o: Spec = 0.0135
    eps_s: Spec = 0.5
    population: int = 8
    generations: int = 20
    seed: int = 1
    levels: int = 4096
    weight: float = 1.0
    plant: PlantKind = "simulation"
    duration: float = 10.0
    hold: float = 3.0
    delay_samples: int | None = None
    delay_placement: DelayPlacement = "command"
    computation_delay: float = 0.0
    identification: str | None = None
    urdf: str | None = None
    design_mode: DesignMode = "compensated"
    objective: Objective = "sliding"
    noise_std: float | None = None
    checkpoint: str | None = None
    scheduler: str | None = None

    def __post_init__(self) -> None:
        if self.plant not in PLANTS:
            raise ConfigurationError(f"field 'plant' = {self.plant!r}; allowed: {list(PLANTS)}")
        lam_max = MAX_LAMBDA_DT / plant_config(self.plant).control_dt
        for name in VARIABLES:
            spec = _variable(name, getattr(self, name), lam_max if name == "lambda_d" else math.inf)
            object.__setattr__(self, name, spec)
        if not isinstance(self.lambda_d, tuple):
            raise ConfigurationError(f"field 'lambda_d' = {self.lambda_d!r} must be bounds "
                                     f"[lo, hi] within (0, {lam_max:g}] rad/s")
        object.__setattr__(self, "population", _integer("population", self.population, 2))
        object.__setattr__(self, "generations", _integer("generations", self.generations, 1))
        object.__setattr__(self, "seed", _integer("seed", self.seed, 0))
        levels = _integer("levels", self.levels, 0)
        if levels == 1 or levels > MAX_LEVELS:
            raise ConfigurationError(f"field 'levels' = {levels!r} must be 0 (continuous) or an "
                                     f"integer in [2, {MAX_LEVELS}]")
        for name, high in (("weight", math.inf), ("duration", MAX_DURATION)):
            value = _number(name, getattr(self, name))
            if not 0.0 < value <= high:
                raise ConfigurationError(f"field '{name}' = {value!r} lies outside the allowed "
                                         f"range (0, {high:g}]")
            object.__setattr__(self, name, value)
        hold = _number("hold", self.hold)
        if not 0.0 <= hold <= MAX_DURATION:
            raise ConfigurationError(f"field 'hold' = {hold!r} lies outside the allowed range "
                                     f"[0, {MAX_DURATION:g}] s")
        object.__setattr__(self, "hold", hold)
        if self.delay_samples is not None and (isinstance(self.delay_samples, bool) or self.delay_samples
                                               not in range(MAX_DELAY_SAMPLES + 1)):
            raise ConfigurationError(f"field 'delay_samples' = {self.delay_samples!r} must be an integer "
                                     f"in [0, {MAX_DELAY_SAMPLES}]")
        try:
            plant_config(self.plant, self.delay)
        except ConfigurationError as exc:
            raise ConfigurationError(f"fields 'delay_placement' = {self.delay_placement!r}, "
                                     f"'computation_delay' = {self.computation_delay!r}: {exc}") from None
        if self.objective not in OBJECTIVES:
            raise ConfigurationError(f"field 'objective' = {self.objective!r}; allowed: {list(OBJECTIVES)}")
        if self.noise_std is not None:
            noise = _number("noise_std", self.noise_std)
            if not 0.0 <= noise <= MAX_NOISE:
                raise ConfigurationError(f"field 'noise_std' = {noise!r} lies outside the allowed range "
                                         f"[0, {MAX_NOISE:g}] m")
            object.__setattr__(self, "noise_std", noise)
        if self.design_mode not in DESIGN_MODES:
            raise ConfigurationError(f"field 'design_mode' = {self.design_mode!r}; allowed: "
                                     f"{list(DESIGN_MODES)}")
        for name in ("identification", "urdf", "checkpoint", "scheduler"):
            value = getattr(self, name)
            if value is not None and (not isinstance(value, str) or not value):
                raise ConfigurationError(f"field '{name}' = {value!r} must be a non-empty string")

    @property
    def delay(self) -> LoopDelay:
        """The plant's loop delay (:class:`~stewart_dyn.sim.loop_delay.LoopDelay`)."""
        samples = 1 if self.delay_samples is None else self.delay_samples
        return LoopDelay(self.delay_placement, samples, self.computation_delay)

    # -- design variables ------------------------------------------------------------
    @property
    def free_variables(self) -> tuple[str, ...]:
        """Names of the variables the GA searches, in the column order of ``X``."""
        return tuple(n for n in VARIABLES if isinstance(getattr(self, n), tuple))

    @property
    def bounds(self) -> tuple[list[float], list[float]]:
        """Lower and upper bounds of the free variables (SI units)."""
        specs = [getattr(self, n) for n in self.free_variables]
        return [s[0] for s in specs], [s[1] for s in specs]

    def decode(self, x: Any) -> dict[str, float]:
        """All four design values of one individual ``x`` (free ones from ``x``)."""
        free = dict(zip(self.free_variables, (float(v) for v in x)))
        return {n: free.get(n, getattr(self, n)) for n in VARIABLES}

    def search_key(self) -> dict[str, Any]:
        """The fields that define the search (a resumed run must keep them)."""
        return {k: v for k, v in self.to_dict().items() if k not in RUN_ONLY_FIELDS}

    def with_changes(self, **changes: Any) -> "TuningSettings":
        """A validated copy with some fields replaced."""
        return replace(self, **changes)

    # -- TOML ------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """TOML-ready fields (``None`` ones omitted, bounds as lists)."""
        return {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(self).items()
                if v is not None}

    @classmethod
    def from_dict(cls, table: dict[str, Any], where: str = "tuning settings") -> "TuningSettings":
        """Validated settings from a ``[tuning]`` table; ``where`` prefixes every error."""
        if not isinstance(table, dict):
            raise ConfigurationError(f"{where}: [tuning] must be a table")
        allowed = [f.name for f in fields(cls)]
        unknown = sorted(set(table) - set(allowed))
        if unknown:
            raise ConfigurationError(f"{where}: unknown field(s) {unknown}; allowed: {allowed}")
        values: dict[str, Any] = {k: tuple(v) if isinstance(v, list) else v for k, v in table.items()}
        try:
            return cls(**values)
        except ConfigurationError as exc:
            raise ConfigurationError(f"{where}: {exc}") from None

    @classmethod
    def from_toml(cls, path: str | Path) -> "TuningSettings":
        """Read the ``[tuning]`` table of ``path``; relative file fields are resolved
        against the folder of ``path``."""
        path = Path(path)
        try:
            data = tomllib.loads(path.read_text(encoding="utf-8"))
        except OSError as exc:
            raise ConfigurationError(f"cannot read tuning settings '{path}': {exc}") from None
        except tomllib.TOMLDecodeError as exc:
            raise ConfigurationError(f"{path}: not valid TOML: {exc}") from None
        if "tuning" not in data:
            raise ConfigurationError(f"{path}: no [tuning] table (tables: {sorted(data)})")
        table = dict(data["tuning"]) if isinstance(data["tuning"], dict) else data["tuning"]
        for name in ("identification", "urdf", "checkpoint"):
            value = table.get(name) if isinstance(table, dict) else None
            if isinstance(value, str) and value and not Path(value).is_absolute():
                table[name] = str(path.parent / value)
        return cls.from_dict(table, where=f"{path} [tuning]")

    def to_toml(self, path: str | Path) -> Path:
        """Write ``[tuning]`` to ``path``; returns the path."""
        return atomic_write_text(Path(path), tomli_w.dumps({"tuning": self.to_dict()}))
