r"""Plant spread: the tolerances of the drawn experiment plants, from TOML, and the draws.

The packaged file ``data/robustness.toml`` states every tolerance with its unit and its
source; :meth:`PlantSpread.from_toml` reads it (a user file may override any subset of
its tables and fields) and validates every field: an unknown table or field, a wrong unit,
distribution or type, a range outside what the model allows (:data:`ALLOWED`) or
``low > high`` raise :class:`~stewart_dyn.core.exceptions.ConfigurationError` naming the file,
the field, the value and the allowed range.

:meth:`PlantSpread.draw` draws ``n`` plants: plant ``k`` from the random stream
``(seed, k)`` alone, so a plant does not depend on how many are drawn with it. Each plant
is a row of the parameter block of :mod:`stewart_dyn.sim.drawn_parameters` and a pair of
per-leg multipliers of the controller's nominal :math:`M_{TL}, C_{TL}` (the nominal-model
error).
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field, replace
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from ...scenario.loader import override_items
from ...core.exceptions import ConfigurationError
from ...hydraulics import ServoHydraulicCylinder
from ...model.nominal import NominalModel
from ...sim.drawn_parameters import N_PARAMETER_STATES, nominal_parameters, parameter_index, payload_reference

DISTRIBUTIONS = ("uniform", "loguniform")
#: ``(scope, name) -> (unit, lowest, highest)``: what the model accepts for each drawn quantity.
ALLOWED: dict[tuple[str, str], tuple[str, float, float]] = {
    ("leg", "flow_gain"): ("-", 0.5, 2.0),
    ("leg", "null_bias"): ("-", -0.1, 0.1),
    ("leg", "hysteresis"): ("-", 0.0, 0.1),
    ("leg", "coulomb_friction"): ("-", 0.0, 5.0),
    ("leg", "viscous_friction"): ("-", 0.0, 5.0),
    ("leg", "valve_leakage"): ("-", 0.0, 10.0),
    ("leg", "internal_leakage"): ("-", 0.0, 100.0),
    ("leg", "overlap"): ("-", -0.1, 0.1),
    ("plant", "supply_pressure"): ("-", 0.5, 1.2),
    ("plant", "pump_flow"): ("m^3/s", 1e-5, 1.0),
    ("plant", "payload_mass"): ("-", 0.0, 3.0),
    ("plant", "payload_x"): ("m", -0.5, 0.5),
    ("plant", "payload_y"): ("m", -0.5, 0.5),
    ("plant", "payload_z"): ("m", -0.5, 0.5),
    ("nominal", "m_tl"): ("-", 0.1, 10.0),
    ("nominal", "c_tl"): ("-", 0.1, 10.0),
}
#: ``[disturbance]`` fields: (unit, lowest, highest).
DISTURBANCE: dict[str, tuple[str, float, float]] = {
    "step_mass": ("kg", -500.0, 500.0), "step_time": ("s", -600.0, 600.0),
    "pulse_force": ("N", -6.0e4, 6.0e4), "pulse_leg": ("-", 1, 6),
    "pulse_time": ("s", -600.0, 600.0), "pulse_width": ("s", 0.0, 60.0),
}
_KEYS = ("distribution", "low", "high", "unit", "source")


def default_spread_path() -> Path:
    """The packaged tolerances, ``data/robustness.toml``."""
    return Path(str(resources.files("stewart_dyn") / "data" / "robustness.toml"))


@dataclass(frozen=True)
class Tolerance:
    """One drawn quantity: ``distribution`` over ``[low, high]`` in ``unit``, and its ``source``."""

    distribution: str
    low: float
    high: float
    unit: str
    source: str

    def sample(self, rng: np.random.Generator, size: int | None = None) -> np.ndarray:
        if self.distribution == "loguniform":
            return np.exp(rng.uniform(math.log(self.low), math.log(self.high), size))
        return rng.uniform(self.low, self.high, size)


def _tolerance(where: str, scope: str, name: str, table: Any) -> Tolerance:
    path = f"{scope}.{name}"
    if not isinstance(table, dict):
        raise ConfigurationError(f"{where}: [{path}] must be a table with fields {list(_KEYS)}")
    unknown = sorted(set(table) - set(_KEYS))
    missing = [k for k in _KEYS if k not in table]
    if unknown or missing:
        raise ConfigurationError(f"{where}: [{path}] has unknown fields {unknown} / misses {missing}; "
                                 f"fields: {list(_KEYS)}")
    unit, lo, hi = ALLOWED[(scope, name)]
    if table["distribution"] not in DISTRIBUTIONS:
        raise ConfigurationError(f"{where}: {path}.distribution = {table['distribution']!r}; allowed: "
                                 f"{list(DISTRIBUTIONS)}")
    if table["unit"] != unit:
        raise ConfigurationError(f"{where}: {path}.unit = {table['unit']!r} must be {unit!r}")
    if not isinstance(table["source"], str) or not table["source"].strip():
        raise ConfigurationError(f"{where}: {path}.source must say where the tolerance comes from")
    bounds = []
    for key in ("low", "high"):
        value = table[key]
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not lo <= value <= hi:
            raise ConfigurationError(f"{where}: {path}.{key} = {value!r} lies outside the allowed range "
                                     f"[{lo:g}, {hi:g}] {unit}")
        bounds.append(float(value))
    if bounds[0] > bounds[1]:
        raise ConfigurationError(f"{where}: {path}.low = {bounds[0]!r} must be <= {path}.high = {bounds[1]!r}")
    if table["distribution"] == "loguniform" and bounds[0] <= 0:
        raise ConfigurationError(f"{where}: {path}.low = {bounds[0]!r} must be > 0 for a loguniform draw")
    return Tolerance(table["distribution"], bounds[0], bounds[1], unit, table["source"])


def _disturbance(where: str, table: Any) -> dict[str, float]:
    if not isinstance(table, dict):
        raise ConfigurationError(f"{where}: [disturbance] must be a table with fields {list(DISTURBANCE)}")
    unknown = sorted(set(table) - set(DISTURBANCE))
    if unknown:
        raise ConfigurationError(f"{where}: unknown field(s) disturbance.{unknown}; allowed: {list(DISTURBANCE)}")
    out = {}
    for key, (unit, lo, hi) in DISTURBANCE.items():
        if key not in table:
            raise ConfigurationError(f"{where}: missing field disturbance.{key} ({unit})")
        value = table[key]
        integer = key == "pulse_leg"
        if (isinstance(value, bool) or not isinstance(value, int if integer else (int, float))
                or not lo <= value <= hi):
            raise ConfigurationError(f"{where}: disturbance.{key} = {value!r} lies outside the allowed "
                                     f"range [{lo:g}, {hi:g}] {unit}{' (an integer)' if integer else ''}")
        out[key] = int(value) if integer else float(value)
    return out


@dataclass(frozen=True)
class PlantSet:
    """``n`` drawn plants.

    Attributes
    ----------
    parameters : ndarray (n, N_PARAMETER_STATES)
        Parameter blocks (:mod:`stewart_dyn.sim.drawn_parameters`), no disturbance.
    m_tl_scale, c_tl_scale : ndarray (n, 6)
        Multipliers of the controller's nominal :math:`M_{TL}`, :math:`C_{TL}` per leg.
    drawn : dict[str, ndarray]
        Every drawn quantity as drawn (``(n, 6)`` leg ones, ``(n,)`` plant ones).
    """

    parameters: np.ndarray
    m_tl_scale: np.ndarray
    c_tl_scale: np.ndarray
    drawn: dict[str, np.ndarray] = field(default_factory=dict)

    @property
    def n(self) -> int:
        return len(self.parameters)

    def nominal(self, nominal: NominalModel, k: int) -> NominalModel:
        """The controller's nominal model of plant ``k`` (``nominal`` with its errors)."""
        return NominalModel(nominal.m_tl * self.m_tl_scale[k][:, None],
                            nominal.c_tl * self.c_tl_scale[k][:, None], nominal.k_sv,
                            source=f"{nominal.source}, Monte-Carlo nominal error {k}")

    def subset(self, index: slice | np.ndarray) -> "PlantSet":
        return PlantSet(self.parameters[index], self.m_tl_scale[index], self.c_tl_scale[index],
                        {k: v[index] for k, v in self.drawn.items()})


@dataclass(frozen=True)
class PlantSpread:
    """Tolerances of the drawn plants (``tolerances[(scope, name)]``), the disturbance
    scenario's fields and the file they come from (module docstring)."""

    tolerances: tuple[tuple[tuple[str, str], Tolerance], ...]
    disturbance: tuple[tuple[str, float], ...]
    source: str = "defaults"

    def tolerance(self, scope: str, name: str) -> Tolerance:
        return dict(self.tolerances)[(scope, name)]

    @classmethod
    def from_toml(cls, path: str | Path | None = None) -> "PlantSpread":
        """The packaged tolerances, with the tables and fields of ``path`` replacing theirs."""
        data = _read(default_spread_path())
        where = str(default_spread_path())
        if path is not None:
            where = str(path)
            for scope, name, value in list(override_items(where, data, _read(Path(path)))):
                if isinstance(value, dict) and isinstance(data[scope][name], dict):
                    data[scope][name] = {**data[scope][name], **value}
                else:
                    data[scope][name] = value
        tolerances = tuple(((scope, name), _tolerance(where, scope, name, data.get(scope, {}).get(name)))
                           for scope, name in ALLOWED)
        return cls(tolerances, tuple(_disturbance(where, data.get("disturbance")).items()), where)

    def without_spread(self) -> "PlantSpread":
        """Every tolerance collapsed onto its nominal value (multipliers 1, offsets 0)."""
        def point(key: tuple[str, str], t: Tolerance) -> Tolerance:
            v = 0.0 if t.unit == "m" or key[1] in ("null_bias", "hysteresis", "overlap") else 1.0
            if key == ("plant", "pump_flow"):
                v = ALLOWED[key][2]
            return replace(t, distribution="uniform", low=v, high=v)
        return replace(self, tolerances=tuple((k, point(k, t)) for k, t in self.tolerances))

    def draw(self, n: int, seed: int, *, hydraulics: ServoHydraulicCylinder, platform: Any) -> PlantSet:
        """``n`` plants around ``hydraulics`` and the platform's payload, plant ``k`` from the
        stream ``(seed, k)``."""
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
            raise ConfigurationError(f"number of plants must be an integer >= 1, got {n!r}")
        mass0, com0 = payload_reference(platform)
        base = nominal_parameters(hydraulics, com0)
        rows, m_s, c_s = np.tile(base, (n, 1)), np.ones((n, 6)), np.ones((n, 6))
        drawn: dict[str, np.ndarray] = {f"{s}.{k}": np.zeros((n, 6) if s != "plant" else n)
                                        for s, k in ALLOWED}
        for i in range(n):
            rng = np.random.default_rng([int(seed), i])
            for (scope, name), tol in self.tolerances:
                drawn[f"{scope}.{name}"][i] = tol.sample(rng, 6 if scope != "plant" else None)
            d = {k: v[i] for k, v in drawn.items()}
            for name in ("flow_gain", "null_bias", "hysteresis", "coulomb_friction", "viscous_friction",
                         "valve_leakage", "internal_leakage", "overlap"):
                rows[i, parameter_index(name)] = d[f"leg.{name}"]
            rows[i, parameter_index("supply_pressure")] = d["plant.supply_pressure"] * hydraulics.supply_pressure
            rows[i, parameter_index("pump_flow")] = d["plant.pump_flow"]
            rows[i, parameter_index("payload_mass")] = (d["plant.payload_mass"] - 1.0) * mass0
            for axis, name in enumerate(("payload_x", "payload_y", "payload_z")):
                rows[i, parameter_index(name)] = com0[axis] + d[f"plant.{name}"]
            m_s[i], c_s[i] = d["nominal.m_tl"], d["nominal.c_tl"]
        _check_supply(self.source, rows, hydraulics)
        return PlantSet(rows, m_s, c_s, drawn)

    def with_disturbance(self, parameters: np.ndarray) -> np.ndarray:
        """``parameters`` (rows of the parameter block) with the ``[disturbance]`` scenario:
        the payload step and the leg-force pulse (times from the start of the motion)."""
        d = dict(self.disturbance)
        out = np.array(parameters, dtype=float, copy=True)
        out[..., parameter_index("step_mass")] = d["step_mass"]
        out[..., parameter_index("step_time")] = d["step_time"]
        force = np.zeros(6)
        force[int(d["pulse_leg"]) - 1] = d["pulse_force"]
        out[..., parameter_index("pulse_force")] = force
        out[..., parameter_index("pulse_time")] = d["pulse_time"]
        out[..., parameter_index("pulse_width")] = d["pulse_width"]
        return out


def _check_supply(where: str, rows: np.ndarray, hydraulics: ServoHydraulicCylinder) -> None:
    """The drawn supply pressures must leave the pressure band of the model room."""
    ps = rows[:, parameter_index("supply_pressure")]
    need = hydraulics.tank_pressure + 2.0 * hydraulics.pressure_band
    if np.any(ps <= need):
        raise ConfigurationError(f"{where}: plant.supply_pressure draws down to {ps.min():.4g} Pa; the "
                                 f"cylinder model needs > tank + 2 x pressure band = {need:.4g} Pa")


def _read(path: Path) -> dict:
    try:
        with open(path, "rb") as fh:
            return tomllib.load(fh)
    except OSError as exc:
        raise ConfigurationError(f"cannot read plant spread file {path}: {exc.strerror or exc}") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigurationError(f"{path}: not valid TOML: {exc}") from None


__all__ = ["ALLOWED", "DISTRIBUTIONS", "DISTURBANCE", "N_PARAMETER_STATES", "PlantSet", "PlantSpread",
           "Tolerance", "default_spread_path", "payload_reference"]
