r"""Parameters of the servo-hydraulic cylinder, with SI defaults and TOML input/output.

Every field carries its unit, an allowed range and the source of its default in the
dataclass field metadata; :class:`ServoHydraulicCylinder` validates all of them on
construction, so a bad TOML file fails with a :class:`~stewart_dyn.core.exceptions.ConfigurationError`
that names the file, the field, the value and the allowed range.

Defaults describe one leg of a mid-size motion platform: a 63 mm bore / 36 mm rod
cylinder with 0.5 m stroke, driven by a 40 L/min servo valve from a 21 MPa supply.
The equations are the standard servo-valve/cylinder model (Merritt, *Hydraulic Control
Systems*, 1967; Jelali and Kroll, *Hydraulic Servo-systems*, 2003); the defaults are
typical catalogue magnitudes for these sizes, not values identified on a real rig.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

import tomli_w

from ..core.exceptions import ConfigurationError

#: TOML table that holds the cylinder parameters unless the caller names another one.
DEFAULT_TABLE = "hydraulics"


def _p(default: float, unit: str, lo: float, hi: float, doc: str, lo_open: bool = True) -> Any:
    """A dataclass field with unit, allowed range ``(lo, hi]`` (or ``[lo, hi]``) and doc."""
    return field(default=default, metadata={"unit": unit, "lo": lo, "hi": hi,
                                            "lo_open": lo_open, "doc": doc})


@dataclass(frozen=True)
class ServoHydraulicCylinder:
    r"""Physical parameters of one servo-valve-controlled asymmetric cylinder (SI units).

    The piston area is :math:`A_A = \pi D^2/4`, the annulus area
    :math:`A_B = \pi (D^2 - d^2)/4`; at the defaults :math:`A_A = 3.117\times10^{-3}` m²,
    :math:`A_B = 2.099\times10^{-3}` m², :math:`A_B/A_A = 0.673`. The valve is rated by the
    flow :math:`Q_N` at the total drop :math:`\Delta p_N` (half of it across each of the
    two metering lands, the standard servo-valve rating), which gives the orifice
    coefficient :math:`K_v = C_d w x_{max} \sqrt{2/\rho} = Q_N / \sqrt{\Delta p_N / 2}`.

    Attributes
    ----------
    bore_diameter, rod_diameter : float
        Piston and rod diameters :math:`D`, :math:`d` (m). Default 63 mm / 36 mm.
    stroke : float
        Full stroke (m); the piston moves :math:`\pm` stroke/2 around mid-stroke. 0.5 m.
    dead_volume_a, dead_volume_b : float
        Oil volume of each side at its stroke end: end clearance (~15 mm of bore, 0.05 L)
        plus manifold bores and about 0.7 m of 3/8" hose (0.05 L) (m³). Default 1.0e-4.
    bulk_modulus : float
        Effective bulk modulus of oil, hose and entrained air (Pa). 1.2e9, inside the
        usual 1.0-1.4e9 for rigid piping with short hoses (mineral oil alone is about
        1.5-1.8e9; hose compliance and air lower it).
    supply_pressure, tank_pressure : float
        :math:`p_s`, :math:`p_t` (Pa). 21 MPa (platforms run 14-21 MPa) and 0.3 MPa
        (return-line back pressure).
    rated_flow, rated_pressure_drop : float
        Valve rating :math:`Q_N` (m³/s) at :math:`\Delta p_N` (Pa): 40 L/min at 7 MPa
        (3.5 MPa per land), a common size for this bore.
    valve_natural_frequency, valve_damping : float
        Spool second-order lag :math:`\omega_v` (rad/s) and :math:`\zeta_v`:
        :math:`2\pi\cdot 80` rad/s and 0.7 (the 90° phase point of such valves is 60-100 Hz).
    command_max : float
        Valve command giving full spool opening (V); the command saturates there. 10 V.
    valve_overlap : float
        Positive overlap (lap) of the metering lands, a fraction :math:`o` of the spool
        stroke: a land opens only beyond :math:`|x_v| > o`, so that the valve has a dead band
        of :math:`o\,U_{max}` in the command (:func:`~stewart_dyn.hydraulics.servo.valve_flows`).
        0 (critically centred, zero lap): servo valves are ground to zero lap (overlap
        within a few tenths of a per cent). Proportional valves for closed-loop use are
        offered with zero or small positive lap (about 0-3 %), those for open-loop use
        with 10-20 % (catalogue ranges, an assumption for a particular valve); the
        proportional preset's value is argued in :mod:`stewart_dyn.hydraulics.valves`.
    valve_slew_rate : float
        Largest spool rate :math:`|\dot x_v|` (strokes per second, 1/s), e.g. the main
        stage of a pilot-operated valve whose pilot flow saturates. 1e4: never reached by
        the default spool (its peak rate on a full -1 to +1 step is about 460 1/s).
    valve_leakage : float
        Laminar leakage conductance of each metering land (m³/(s Pa)); 4e-13 gives a
        null leakage :math:`(p_s-p_t)\,G \approx 0.5` L/min at 21 MPa, typical of this size.
        It makes the null-spool pressures well defined.
    internal_leakage : float
        Piston-seal leakage conductance between the chambers (m³/(s Pa)). 2e-14
        (0.012 L/min at 10 MPa).
    laminar_pressure : float
        Pressure drop :math:`\Delta p_{lam}` below which the orifice law is regularised to
        laminar (finite derivative at :math:`\Delta p = 0`) (Pa). 0.1 MPa: at 1 MPa the
        flow is within 0.25 % of the turbulent law.
    pressure_band : float
        Width :math:`\delta` of the band inside :math:`[p_t, p_s]` in which pressure rates
        that point out of the interval fade to zero (Pa), see
        :func:`stewart_dyn.hydraulics.servo.hydraulic_derivatives`. 0.5 MPa.
    coulomb_friction, static_friction : float
        Coulomb level :math:`F_C` and break-away level :math:`F_S` of the seal friction (N):
        300 N and 450 N (about 0.5 % of the stall force, low-friction servo seals).
    stribeck_velocity : float
        Velocity scale :math:`v_S` of the Stribeck decay (m/s). 0.01.
    viscous_friction : float
        Viscous friction coefficient :math:`\sigma` (N s/m). 1000.
    friction_smoothing_velocity : float
        Velocity :math:`v_\epsilon` of the tanh that replaces sign(v) (m/s). 2e-3: the
        friction reaches 96 % of its level at 2 :math:`v_\epsilon`; its slope at rest,
        about :math:`F_S/v_\epsilon = 2.3\times10^5` N s/m, enters the stiffness estimate.
    end_stop_stiffness, end_stop_damping : float
        One-sided spring (N/m) and damper (N s/m) at the stroke ends: 1e8 and 1e5.
    end_stop_damping_depth : float
        Penetration over which the end-stop damping ramps in (m), so that the contact
        force is continuous at first contact. 1e-4.
    """

    bore_diameter: float = _p(0.063, "m", 0.0, 1.0, "piston (bore) diameter")
    rod_diameter: float = _p(0.036, "m", 0.0, 1.0, "rod diameter, < bore_diameter")
    stroke: float = _p(0.5, "m", 0.0, 10.0, "full stroke, +-stroke/2 around mid-stroke")
    dead_volume_a: float = _p(1.0e-4, "m^3", 0.0, 1.0, "piston-side volume at its stroke end")
    dead_volume_b: float = _p(1.0e-4, "m^3", 0.0, 1.0, "rod-side volume at its stroke end")
    bulk_modulus: float = _p(1.2e9, "Pa", 1.0e8, 2.5e9, "effective bulk modulus")
    supply_pressure: float = _p(21.0e6, "Pa", 1.0e6, 4.0e7, "supply pressure p_s")
    tank_pressure: float = _p(0.3e6, "Pa", 0.0, 2.0e6, "tank pressure p_t", lo_open=False)
    rated_flow: float = _p(40.0 / 60000.0, "m^3/s", 0.0, 0.1, "valve rated flow Q_N")
    rated_pressure_drop: float = _p(7.0e6, "Pa", 1.0e5, 4.0e7, "total valve drop at Q_N")
    valve_natural_frequency: float = _p(2.0 * math.pi * 80.0, "rad/s", 0.0, 2.0 * math.pi * 1000.0,
                                        "spool natural frequency")
    valve_damping: float = _p(0.7, "-", 0.0, 5.0, "spool damping ratio")
    command_max: float = _p(10.0, "V", 0.0, 100.0, "command for full spool opening")
    valve_overlap: float = _p(0.0, "-", 0.0, 0.3, "land overlap, fraction of the spool stroke",
                              lo_open=False)
    valve_slew_rate: float = _p(1.0e4, "1/s", 0.0, 1.0e6, "largest spool rate, strokes per second")
    valve_leakage: float = _p(4.0e-13, "m^3/(s Pa)", 0.0, 1.0e-9,
                              "laminar leakage conductance per metering land", lo_open=False)
    internal_leakage: float = _p(2.0e-14, "m^3/(s Pa)", 0.0, 1.0e-9,
                                 "piston-seal leakage conductance", lo_open=False)
    laminar_pressure: float = _p(1.0e5, "Pa", 0.0, 5.0e6, "orifice laminar regularisation")
    pressure_band: float = _p(0.5e6, "Pa", 0.0, 5.0e6, "fade band of out-of-range rates")
    coulomb_friction: float = _p(300.0, "N", 0.0, 1.0e5, "Coulomb friction", lo_open=False)
    static_friction: float = _p(450.0, "N", 0.0, 1.0e5, "break-away friction", lo_open=False)
    stribeck_velocity: float = _p(0.01, "m/s", 0.0, 10.0, "Stribeck velocity")
    viscous_friction: float = _p(1000.0, "N s/m", 0.0, 1.0e6, "viscous friction", lo_open=False)
    friction_smoothing_velocity: float = _p(2.0e-3, "m/s", 0.0, 1.0, "tanh smoothing velocity")
    end_stop_stiffness: float = _p(1.0e8, "N/m", 0.0, 1.0e12, "end-stop stiffness")
    end_stop_damping: float = _p(1.0e5, "N s/m", 0.0, 1.0e9, "end-stop damping", lo_open=False)
    end_stop_damping_depth: float = _p(1.0e-4, "m", 0.0, 0.1, "end-stop damping ramp depth")
    #: Where the values came from; used in error messages (not a TOML field).
    source: str = field(default="defaults", compare=False, metadata={"internal": True})

    def __post_init__(self) -> None:
        for f in _numeric_fields():
            object.__setattr__(self, f.name, _checked(self.source, f, getattr(self, f.name)))
        checks = (
            (self.rod_diameter < self.bore_diameter, "rod_diameter", self.rod_diameter,
             f"< bore_diameter = {self.bore_diameter} m"),
            (self.tank_pressure < self.supply_pressure, "tank_pressure", self.tank_pressure,
             f"< supply_pressure = {self.supply_pressure} Pa"),
            (2.0 * self.pressure_band < self.supply_pressure - self.tank_pressure,
             "pressure_band", self.pressure_band,
             f"< (supply_pressure - tank_pressure) / 2 = "
             f"{(self.supply_pressure - self.tank_pressure) / 2} Pa"),
        )
        for ok, name, value, allowed in checks:
            if not ok:
                raise ConfigurationError(f"{self.source}: field '{name}' = {value!r} "
                                         f"is not allowed; it must be {allowed}")

    # ----------------------------------------------------------------- derived values
    @property
    def command_dead_band(self) -> float:
        r""":math:`u_{db} = o\,U_{max}` (V): the command dead band of the land overlap
        :math:`o` (``valve_overlap``)."""
        return self.valve_overlap * self.command_max

    @property
    def piston_area(self) -> float:
        r""":math:`A_A = \pi D^2 / 4` (m²)."""
        return math.pi * self.bore_diameter**2 / 4.0

    @property
    def annulus_area(self) -> float:
        r""":math:`A_B = \pi (D^2 - d^2) / 4` (m²)."""
        return math.pi * (self.bore_diameter**2 - self.rod_diameter**2) / 4.0

    @property
    def area_ratio(self) -> float:
        r""":math:`\alpha = A_B / A_A` (-), 0.673 at the defaults."""
        return self.annulus_area / self.piston_area

    @property
    def orifice_coefficient(self) -> float:
        r""":math:`K_v = Q_N / \sqrt{\Delta p_N/2}` (m³/(s √Pa)) at full spool opening."""
        return self.rated_flow / math.sqrt(self.rated_pressure_drop / 2.0)

    @property
    def stall_force_expansion(self) -> float:
        r"""Largest pushing rod force at rest, :math:`p_s A_A - p_t A_B` (N)."""
        return self.supply_pressure * self.piston_area - self.tank_pressure * self.annulus_area

    @property
    def stall_force_retraction(self) -> float:
        r"""Largest pulling rod force at rest, :math:`p_s A_B - p_t A_A` (N, positive)."""
        return self.supply_pressure * self.annulus_area - self.tank_pressure * self.piston_area

    # ---------------------------------------------------------------- input / output
    def to_dict(self) -> dict[str, float]:
        """All numeric fields as a flat, TOML-ready ``{name: value}`` dictionary (SI)."""
        data = asdict(self)
        data.pop("source")
        return data

    @classmethod
    def from_dict(cls, data: dict[str, Any], where: str = "hydraulic parameters",
                  ) -> "ServoHydraulicCylinder":
        """Build from ``{name: value}``; missing fields keep their defaults.

        Raises
        ------
        ConfigurationError
            On an unknown key (the message lists the allowed ones), a value that is not a
            real number, or a value outside its allowed range.
        """
        if not isinstance(data, dict):
            raise ConfigurationError(f"{where}: expected a table of parameters, "
                                     f"got {type(data).__name__}")
        allowed = [f.name for f in _numeric_fields()]
        unknown = sorted(set(data) - set(allowed))
        if unknown:
            raise ConfigurationError(f"{where}: unknown field(s) {unknown}; allowed fields "
                                     f"are {allowed}")
        return cls(**data, source=where)

    @classmethod
    def from_toml(cls, path: str | Path, table: str | None = DEFAULT_TABLE,
                  ) -> "ServoHydraulicCylinder":
        """Read the parameters from table ``table`` (dotted for nested tables, ``None``
        for the top level) of the TOML file ``path``."""
        path = Path(path)
        try:
            with path.open("rb") as fh:
                data: Any = tomllib.load(fh)
        except OSError as exc:
            raise ConfigurationError(f"{path}: cannot read hydraulic parameters ({exc})") from exc
        except tomllib.TOMLDecodeError as exc:
            raise ConfigurationError(f"{path}: invalid TOML ({exc})") from exc
        where = str(path)
        for key in (table.split(".") if table else []):
            if not isinstance(data, dict) or key not in data:
                raise ConfigurationError(f"{path}: missing table [{table}]")
            data, where = data[key], f"{path} [{table}]"
        return cls.from_dict(data, where=where)

    def to_toml(self, path: str | Path, table: str | None = DEFAULT_TABLE) -> None:
        """Write all fields to ``path`` (under ``[table]``, dotted for nested tables)."""
        data: dict[str, Any] = self.to_dict()
        for key in reversed(table.split(".") if table else []):
            data = {key: data}
        Path(path).write_text(tomli_w.dumps(data))


def _numeric_fields() -> list:
    """The dataclass fields that are physical parameters (all but ``source``)."""
    return [f for f in fields(ServoHydraulicCylinder) if not f.metadata.get("internal")]


def _checked(where: str, f: Any, value: Any) -> float:
    """``value`` as a float if it is a finite real number inside ``f``'s range, else raise."""
    m = f.metadata
    lo_bracket = "(" if m["lo_open"] else "["
    allowed = f"a real number in {lo_bracket}{m['lo']:g}, {m['hi']:g}] {m['unit']} ({m['doc']})"
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigurationError(f"{where}: field '{f.name}' = {value!r} has type "
                                 f"{type(value).__name__}; expected {allowed}")
    value = float(value)
    below = value <= m["lo"] if m["lo_open"] else value < m["lo"]
    if not math.isfinite(value) or below or value > m["hi"]:
        raise ConfigurationError(f"{where}: field '{f.name}' = {value!r} is out of range; "
                                 f"expected {allowed}")
    return value
