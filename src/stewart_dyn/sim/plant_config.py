r"""What a simulated platform is: :class:`PlantConfig`, its validation and its presets.

The plant kinds (docs/design.md, "Actuators and plants"): ``"simulation"``, the multibody
model driven by the paper's Eq. 26 cylinders, and ``"experiment"``, the same multibody with
valve-driven servo-hydraulic cylinders and noisy, quantized sensors. A :class:`PlantConfig`
holds the kind, the integration and controller steps (s), the sensors, the loop delay
(:class:`~stewart_dyn.sim.loop_delay.LoopDelay`), the cylinder parameters and, for the
experiment plant, the multirate step, a drawn-parameter spread, the held hydraulics' step and
the seal friction model; its :attr:`~PlantConfig.cylinders` is the
:class:`~stewart_dyn.sim.cylinders.CylinderModel` the dynamics ask. The functions that build
the compiled plant from it are in :mod:`stewart_dyn.sim.plant`.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Literal

from ..core import validate
from ..core.exceptions import ConfigurationError
from ..core.options import PLANT_KINDS, PlantKind
from ..hydraulics import NominalCylinder, ServoHydraulicCylinder
from ..hydraulics.lugre import LuGreFriction
from ..hydraulics.valves import ValveName, valve_preset
from .cylinders import CylinderModel, NominalCylinders, ValveCylinders
from .drawn_parameters import N_PARAMETER_STATES
from .loop_delay import NO_DELAY, LoopDelay
from .sensors import SensorModel

if TYPE_CHECKING:
    from ..studies.robustness.spread import PlantSpread

#: The experiment plant's multirate step (s): multibody terms held over 1 ms while the
#: hydraulics advance by RK4 at 0.2 ms (:mod:`stewart_dyn.sim.multirate`).
MULTIBODY_DT = 1.0e-3
#: The steps of the experiment plant's held hydraulics (:attr:`PlantConfig.hydraulic_step`).
HydraulicStep = Literal["rk4", "rk6", "ros2", "rodas3", "ros4"]
HYDRAULIC_STEPS: tuple[str, ...] = ("rk4", "rk6", "ros2", "rodas3", "ros4")
#: Largest controller period (s) a plant accepts.
MAX_CONTROL_DT = 1.0
#: Most plant steps per controller period (they are unrolled in the compiled period).
MAX_SUBSTEPS = 10_000


@dataclass(frozen=True)
class PlantConfig:
    """What to simulate and how (SI units).

    Attributes
    ----------
    kind : str
        ``"simulation"`` (nominal cylinders) or ``"experiment"`` (servo-hydraulic).
    plant_dt : float
        Integration step (s) of the plant's Runge-Kutta method
        (:data:`stewart_dyn.sim.integrators.PLANT_METHOD`); must divide ``control_dt``, at most
        :data:`MAX_SUBSTEPS` steps per period.
    control_dt : float
        Controller sample period (s), 0.01 in the paper; in (0, :data:`MAX_CONTROL_DT`].
    sensor : SensorModel
    delay : LoopDelay
        The loop's delay and where it sits (:mod:`stewart_dyn.sim.loop_delay`); default none
        (:data:`~stewart_dyn.sim.loop_delay.NO_DELAY`), the experiment plant and the evaluation
        protocol: the command one period late (``LoopDelay()``).
    cylinder : NominalCylinder
        Eq. 26 parameters (simulation plant), or the flow-switched variant.
    hydraulics : ServoHydraulicCylinder
        Servo-hydraulic parameters (experiment plant).
    stroke_margin : float
        A trajectory stops when a leg leaves its stroke by more than this (m), >= 0.
    loaded_start : bool
        Experiment plant: start with the chamber pressures holding the static load
        (hydraulic equilibrium) instead of balanced at zero rod force. The simulation
        plant's Eq. 26 force is algebraic in the command, so it always starts as the
        controller's first command makes it; the evaluation protocol starts both plants
        unloaded (``False``) and holds at home before the motion.
    multibody_dt : float or None
        Experiment plant: the multirate step (s) over which the multibody terms are held
        while the cylinders advance at ``plant_dt`` (:mod:`stewart_dyn.sim.multirate`); a
        multiple of ``plant_dt`` that divides ``control_dt``. ``None``: every Runge-Kutta
        stage evaluates the whole model (single rate, the reference).
    spread : PlantSpread or None
        Experiment plant: ``None`` (default) is the nominal plant, unchanged; a
        :class:`~stewart_dyn.studies.robustness.PlantSpread` makes the drawn parameters runtime
        values, :data:`~stewart_dyn.sim.drawn_parameters.N_PARAMETER_STATES` constant entries
        at the end of the plant state (:mod:`stewart_dyn.sim.drawn_parameters`), so that one
        compiled rollout runs a different plant in each trajectory.
    hydraulic_step : str
        Experiment plant, multirate: how the held model advances, ``"rk4"`` (explicit, the
        default, at 0.2 ms), ``"rk6"`` (Butcher's explicit 6th-order method: at 0.5 ms within
        3.8 um of the converged reference over the PD runs and 1.1 um over Fig. 6, but its
        real-axis stability limit, -2.86, is then at the seal friction at rest, -2.7: with the
        friction +30 %, the spread's bound, 53 um (RK4 at 0.2 ms 0.84 um); 68 um at 1 ms;
        ``benchmarks/step_bound.py --hydraulic-step rk6 [--friction-scale 1.3]``: not the
        default; with the LuGre :attr:`seal_friction` 4.0 um at 0.5 ms, 10.6 um at 1 ms, Fig. 6
        5.3 um at 0.5 ms) or a linearly implicit Rosenbrock step (``"ros2"``, ``"rodas3"``,
        ``"ros4"``, :mod:`stewart_dyn.sim.rosenbrock`: the seal friction at
        rest and the chamber pressures implicitly, stable at 1 ms, ROS2 there 3.5x faster, but
        50-60 um from the converged reference over the PD runs of
        ``benchmarks/plant_speed.py``, against the 5 um guard). The simulation plant and the
        single-rate plant (``multibody_dt=None``) take ``"rk4"``
        (:data:`stewart_dyn.sim.integrators.PLANT_METHOD`).
    seal_friction : LuGreFriction or None
        Experiment plant: ``None`` (default), the seal friction of
        :func:`~stewart_dyn.hydraulics.friction_force` (tanh at rest); a
        :class:`~stewart_dyn.hydraulics.lugre.LuGreFriction`, the LuGre model (a pre-sliding
        spring at rest, one bristle state per leg after the hydraulic states), whose bristles
        the multirate step integrates exponentially (:mod:`stewart_dyn.sim.exponential`: with
        ``hydraulic_step="rk4"`` by ETDRK4, with ``"rk6"`` by Lawson's form of RK6; not with a
        ``spread``).
    """

    kind: PlantKind = "simulation"
    plant_dt: float = 1.0e-3
    control_dt: float = 0.01
    sensor: SensorModel = field(default_factory=SensorModel)
    delay: LoopDelay = NO_DELAY
    cylinder: NominalCylinder = field(default_factory=NominalCylinder)
    hydraulics: ServoHydraulicCylinder = field(default_factory=ServoHydraulicCylinder)
    stroke_margin: float = 0.0
    loaded_start: bool = True
    multibody_dt: float | None = None
    spread: PlantSpread | None = None
    hydraulic_step: HydraulicStep = "rk4"
    seal_friction: LuGreFriction | None = None

    def __post_init__(self) -> None:
        if self.kind not in PLANT_KINDS:
            raise ConfigurationError(f"plant kind must be 'simulation' or 'experiment', got '{self.kind}'")
        if self.spread is not None and self.kind != "experiment":
            raise ConfigurationError("a plant spread (PlantConfig.spread) applies to the experiment "
                                     f"plant only, got kind '{self.kind}'")
        validate.positive(self.control_dt, "PlantConfig.control_dt", "s", high=MAX_CONTROL_DT,
                          error=ConfigurationError)
        validate.number(self.plant_dt, "PlantConfig.plant_dt", unit="s", low=self.control_dt / MAX_SUBSTEPS,
                        high=self.control_dt, error=ConfigurationError)
        validate.nonnegative(self.stroke_margin, "PlantConfig.stroke_margin", "m", error=ConfigurationError)
        if not isinstance(self.sensor, SensorModel):
            raise ConfigurationError(f"PlantConfig.sensor must be a SensorModel, got {self.sensor!r}")
        ratio = self.control_dt / self.plant_dt
        if abs(ratio - round(ratio)) > 1e-9:
            raise ConfigurationError(f"plant_dt ({self.plant_dt} s) must be > 0 and divide "
                                     f"control_dt ({self.control_dt} s)")
        if self.multibody_dt is not None:
            self._check_multibody_dt(self.multibody_dt)
        if self.hydraulic_step not in HYDRAULIC_STEPS or (self.hydraulic_step != "rk4" and self.multibody_dt is None):
            raise ConfigurationError(f"PlantConfig.hydraulic_step must be one of {HYDRAULIC_STEPS} ('ros2' on the "
                                     f"multirate experiment plant only, multibody_dt set), got "
                                     f"{self.hydraulic_step!r} with multibody_dt={self.multibody_dt}")
        if self.seal_friction is not None:
            self._check_seal_friction()
        if not isinstance(self.delay, LoopDelay):
            raise ConfigurationError(f"PlantConfig.delay must be a LoopDelay, got {self.delay!r}")
        self.computation_steps()

    def computation_steps(self) -> int:
        """Plant steps (``multibody_dt`` steps on the multirate plant) in the first segment of
        a period, the computation delay :math:`fT` of :attr:`delay`; a ConfigurationError
        unless :math:`fT` is a whole number of them."""
        if self.delay.computation == 0:
            return 0
        step, what = ((self.plant_dt, "the plant's integration step plant_dt") if self.multibody_dt is None
                      else (self.multibody_dt, "the multirate step multibody_dt"))
        return self.delay.split_steps(int(round(self.control_dt / step)), step, self.control_dt, what)

    def _check_seal_friction(self) -> None:
        if not isinstance(self.seal_friction, LuGreFriction):
            raise ConfigurationError(f"PlantConfig.seal_friction must be None or a LuGreFriction, "
                                     f"got {self.seal_friction!r}")
        if self.kind != "experiment" or self.spread is not None or self.hydraulic_step not in ("rk4", "rk6"):
            raise ConfigurationError(f"PlantConfig.seal_friction (LuGre) applies to the experiment plant "
                                     f"without a spread and with hydraulic_step 'rk4' or 'rk6', got kind "
                                     f"'{self.kind}', spread {self.spread!r}, hydraulic_step "
                                     f"{self.hydraulic_step!r}")

    def _check_multibody_dt(self, dt: float) -> None:
        if not self.cylinders.state_forces:
            raise ConfigurationError(f"PlantConfig.multibody_dt applies to cylinders whose rod forces are "
                                     f"functions of their states (the experiment plant's valve-driven ones), "
                                     f"got {dt} s on the '{self.kind}' plant (use None)")
        validate.positive(dt, "PlantConfig.multibody_dt", "s", high=self.control_dt, error=ConfigurationError)
        inner, outer = dt / self.plant_dt, self.control_dt / dt
        if abs(inner - round(inner)) > 1e-9 or abs(outer - round(outer)) > 1e-9:
            raise ConfigurationError(f"PlantConfig.multibody_dt ({dt} s) must be a multiple of plant_dt "
                                     f"({self.plant_dt} s) that divides control_dt ({self.control_dt} s)")

    @property
    def substeps(self) -> int:
        """Plant steps per controller sample."""
        return int(round(self.control_dt / self.plant_dt))

    @classmethod
    def simulation(cls, **kw) -> "PlantConfig":
        """The paper's simulation: Eq. 26 cylinders (``cylinder=`` a flow-switched
        :class:`~stewart_dyn.hydraulics.NominalCylinder` for the variant with a direction),
        ideal sensors, two 6th-order Runge-Kutta steps per 10 ms controller period (5 ms,
        :data:`stewart_dyn.sim.integrators.PLANT_METHOD`; tests/test_step_convergence.py: the
        Fig. 6 run and, with the flow-switched cylinder, a GA population within 10 um of a
        0.1 ms reference and no direction decided at another instant; with the former
        stall-based direction switch one RK4 step per period moved a third of a GA
        population's decisions by mm, benchmarks/step_decisions.py)."""
        kw.setdefault("plant_dt", 5.0e-3)
        return cls(kind="simulation", **kw)

    @classmethod
    def experiment(cls, valve: ValveName = "proportional", **kw) -> "PlantConfig":
        r"""The stand-in for the real platform: valve-driven hydraulics at 5 kHz, 20 um RMS
        noise, 1 um resolution, the command acting one period after its reading
        (``LoopDelay()``), end stops (runs stop 20 mm beyond the
        stroke). The valve is the pilot-operated proportional one
        (:func:`~stewart_dyn.hydraulics.valves.proportional_valve`, the rig whose P loop is
        second order in the band Table 1 measured); ``valve="servo"`` builds the second rig
        with a high-bandwidth servo valve (:mod:`stewart_dyn.hydraulics.valves`), and
        ``hydraulics=`` any other parameter set.

        The 0.2 ms RK4 step (the multibody terms held over 1 ms, :mod:`stewart_dyn.sim.multirate`)
        is inside the RK4 stability limit of every smooth mode of the hydraulics and at the
        0.20 ms limit of a cylinder stalled against its end stop at full valve opening
        (:func:`stewart_dyn.hydraulics.stiffness_hint`); use ``plant_dt=1e-4`` for end-stop
        studies. Measured (``benchmarks/step_bound.py``: max leg-length deviation from the
        single-rate plant at 0.05 ms, itself within 2.1e-9 m of 0.02 ms; 8 PD runs of 10 s of
        ``benchmarks/plant_speed.py`` / the Fig. 6 SMCSPO run), RK4 held over 1 ms at 0.2, 0.25,
        1/3, 0.5, 1 ms: 0.42 / 0.99 / 3.05 / 25.5 / 66 um, Fig. 6 0.50 / 0.54 / 0.81 / 2.3 /
        26 um, all stable (no run stopped). Two things bound it: the friction's slope at rest
        (:math:`F_S/v_\epsilon` on a leg's ~42 kg, a -5.4e3 1/s eigenvalue: with the Stribeck peak
        removed, :math:`F_S = F_C`, 0.6 um at 0.5 ms but 15 um at 1 ms; the LuGre seal,
        :attr:`seal_friction`, 3.1 um at 1 ms there), and the Stribeck curve's falling branch,
        which makes the oil-column modes (660-830 rad/s, relative damping 0.01-0.09, some locally
        unstable) oscillate by themselves on these runs: 4-9 um rms, 21-33 um peaks at
        105-120 Hz in the converged reference, sustained over the 10 s, 1e-2 um with
        :math:`F_S = F_C` or :math:`v_\epsilon` x10 (whose 1 ms step then keeps 1.4 um). A step must
        follow that self-excited oscillation's phase (with the command held, no controller, it
        keeps its 6-15 um rms for 1.5 s from two of three reference states, and decays to 1e-8 um
        with :math:`F_S = F_C`): 1/3 ms keeps the 5 um guard, 0.5 ms does not, with either seal
        model; on the servo-valve rig (``--valve servo``) only 0.2 ms does (1.9 um; 1/3 ms
        21 um, LuGre 8.2 um; Fig. 6 1.3 / 2.0 um). Over a GA population (``--ga 16``, 15 running designs) no
        step keeps um: the designs' runs are sensitive (8 designs of seed 0: the single-rate plant
        at 0.1 ms already differs by up to 342 um from 0.05 ms); the fitness differs by 1.2e-4 median / 4.1e-3 max
        at 0.2 ms, 1.3e-3 / 2.9e-2 at 1/3 ms, the best design the same."""
        kw.setdefault("plant_dt", 2.0e-4)
        kw.setdefault("multibody_dt", MULTIBODY_DT)
        kw.setdefault("sensor", SensorModel(resolution=1e-6, noise_std=2e-5))
        kw.setdefault("delay", LoopDelay())
        kw.setdefault("stroke_margin", 0.02)
        if "hydraulics" not in kw:
            kw["hydraulics"] = valve_preset(valve)
        return cls(kind="experiment", **kw)

    @classmethod
    def for_evaluation(cls, kind: PlantKind, delay: LoopDelay | None = None,
                       valve: ValveName = "proportional") -> "PlantConfig":
        """The plant ``kind`` as the evaluation protocol runs it: default parameters, both
        plants starting unloaded (``loaded_start=False``), and the loop ``delay``
        (``None``: ``LoopDelay()``, the command computed at a tick acting one period later,
        on both plants: the paper's "the sampling period is the dominant time delay",
        Sect. 4.2); ``valve`` chooses the experiment rig's valve preset."""
        if kind not in PLANT_KINDS:
            raise ConfigurationError(f"plant kind must be 'simulation' or 'experiment', got {kind!r}")
        base = cls.simulation() if kind == "simulation" else cls.experiment(valve=valve)
        return replace(base, delay=LoopDelay() if delay is None else delay, loaded_start=False)

    @property
    def cylinders(self) -> CylinderModel:
        """The plant's cylinder model (:mod:`stewart_dyn.sim.cylinders`): Eq. 26 on the simulation
        plant, the valve-driven hydraulics on the experiment plant."""
        if self.kind == "simulation":
            return NominalCylinders(self.cylinder)
        return ValveCylinders(self.hydraulics, self.seal_friction)

    @property
    def command_dead_band(self) -> float:
        """The command dead band (V) of the plant's valves: their land overlap times the command
        range on the valve-driven cylinders (0.3 V on the proportional rig), 0 on Eq. 26's."""
        return self.hydraulics.command_dead_band if self.cylinders.state_forces else 0.0

    @property
    def equivalent_cylinder(self) -> NominalCylinder:
        r"""The Eq. 23 cylinder that stands for this plant's actuators (N/V, N s/m, kg):
        ``cylinder`` itself on the simulation plant; on the experiment plant the flow-switched
        one whose no-load velocities :math:`K_{SV}U_A/C_A(\sigma)` are the valve's
        (:meth:`~stewart_dyn.hydraulics.NominalCylinder.from_servo`, ``basis="velocity"``,
        ``flow_switching=True``, :math:`C_A` = 2000 N s/m expanding). Identification turns its loop gain into N/m with these
        :math:`K_{SV}`; the analytic nominal model of the experiment plant uses it too."""
        return self.cylinders.equivalent()

    @property
    def n_cylinder_states(self) -> int:
        """Direction latches (flow-switched simulation cylinder; none for Eq. 26) or spool
        and pressures (experiment), all legs."""
        return self.cylinders.n_states

    @property
    def n_parameter_states(self) -> int:
        """Constant parameter entries at the end of the plant state (0 without a spread)."""
        if self.spread is None:
            return 0
        return N_PARAMETER_STATES
