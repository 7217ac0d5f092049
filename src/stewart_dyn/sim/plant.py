r"""The simulated platform: compiled dynamics + cylinders + position sensors, batched.

Two plants (docs/design.md, "Actuators and plants"):

* ``"simulation"``: the multibody model (:mod:`stewart_dyn.model.symbolic`) driven by nominal
  cylinders, per leg the paper's Eq. 26 (:mod:`stewart_dyn.hydraulics.linear`):
  :math:`U_P = K_{SV}U_A - C_A\dot l - M_A\ddot l`, one :math:`K_{SV}` = 90.9 N/V (the
  valve's 0.45 m/s no-load velocity at 10 V), so that

  .. math:: (M_P + J^T M_A J)\ddot q = J^T(K_{SV}U_A - C_A\dot l - M_A\dot J\dot q) - C_P\dot q - G_P

* ``"experiment"``: the same multibody with valve-driven cylinders
  (:func:`stewart_dyn.hydraulics.hydraulic_derivatives`: spool, orifices, chambers,
  friction, end stops; the valve of :mod:`stewart_dyn.hydraulics.valves`) and noisy,
  quantized position sensors.

Both carry the digital loop's delay (:class:`~stewart_dyn.sim.loop_delay.LoopDelay`,
:attr:`PlantConfig.delay`): by default the command computed at a tick acts one period later.

The cylinders are a :class:`~stewart_dyn.sim.cylinders.CylinderModel` (:attr:`PlantConfig.cylinders`).
The plant state advances by fixed-step Runge-Kutta (:data:`stewart_dyn.sim.integrators.PLANT_METHOD`:
two 6th-order steps per 10 ms period on the simulation plant, RK4 at 0.2 ms on the stiff
hydraulics); the controller (any :class:`~stewart_dyn.control.base.DiscreteController`)
runs every ``control_dt`` with zero-order hold. A chunk of controller periods is one CasADi
function (steps unrolled per period, periods folded by ``mapaccum``) generated as C,
compiled once per model (:mod:`stewart_dyn.sim.compiled`, SIMD lanes across trajectories by
:mod:`stewart_dyn.sim.simd`) and run over batches of trajectories on threads (:mod:`stewart_dyn.sim.batch`).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Literal

import casadi as ca
import numpy as np

from ..core import validate
from ..core.defaults import FACTORY, defaults
from ..core.exceptions import ConfigurationError
from ..core.options import PLANT_KINDS, PlantKind
from ..core.status import ROLLOUT_STATUSES, status_texts
from ..hydraulics import NominalCylinder, ServoHydraulicCylinder
from ..hydraulics.lugre import LuGreFriction
from ..hydraulics.valves import ValveName, valve_preset
from ..model.symbolic import spd_solve
from .cylinders import CylinderModel, NominalCylinders, ValveCylinders
from .drawn_parameters import (
    LEG_PARAMETERS,
    N_PARAMETER_STATES,
    PLANT_PARAMETERS,
    disturbance,
    parameter_derivative,
    payload_terms,
    spread_hydraulics,
)
from .integrators import PLANT_METHOD, held_step, rk_step
from .loop_delay import NO_DELAY, LoopDelay, advance_queue
from .exponential import exponential_held_step
from .multirate import held_bristle_decay, held_dynamics, held_multibody_terms
from .rosenbrock import rosenbrock_held_step
from .sensors import SensorModel, measurement

if TYPE_CHECKING:
    from ..studies.robustness.spread import PlantSpread

#: The experiment plant's multirate step (s): multibody terms held over 1 ms while the
#: hydraulics advance by RK4 at 0.2 ms (:mod:`stewart_dyn.sim.multirate`).
MULTIBODY_DT = 1.0e-3
#: Status codes of a trajectory in a rollout (:class:`~stewart_dyn.core.status.Status`) -> text.
STATUS = status_texts(ROLLOUT_STATUSES)
#: A state entry beyond this magnitude counts as diverged (the factory value of
#: ``defaults["plant.divergence_bound"]``, which the rollout reads when it is built).
DIVERGENCE_BOUND = FACTORY["plant.divergence_bound"]
#: The steps of the experiment plant's held hydraulics (:attr:`PlantConfig.hydraulic_step`).
HydraulicStep = Literal["rk4", "ros2", "rodas3", "ros4"]
HYDRAULIC_STEPS: tuple[str, ...] = ("rk4", "ros2", "rodas3", "ros4")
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
        default, at 0.2 ms) or a linearly implicit Rosenbrock step (``"ros2"``,
        ``"rodas3"``, ``"ros4"``, :mod:`stewart_dyn.sim.rosenbrock`: the seal friction at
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
        the multirate step integrates exponentially (:mod:`stewart_dyn.sim.exponential`, with
        ``hydraulic_step="rk4"``; not with a ``spread``).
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
        if self.kind != "experiment" or self.spread is not None or self.hydraulic_step != "rk4":
            raise ConfigurationError(f"PlantConfig.seal_friction (LuGre) applies to the experiment plant "
                                     f"without a spread and with hydraulic_step 'rk4', got kind "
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


def continuous_dynamics(sym, plat, config: PlantConfig) -> ca.Function:
    r"""``xdot = f(x, u)``: plant state derivative for valve commands ``u`` (V).

    State ``x = [q (6), qd (6), cylinder states]``: none for Eq. 26, the directions
    :math:`\sigma` (6, constant over a controller period, see :func:`latch_directions`) of
    flow-switched nominal cylinders,
    or the 4 servo-hydraulic states per leg (24, leg-major). Output also the leg forces
    :math:`U_P` (N).
    """
    if config.spread is not None:
        return _spread_dynamics(sym, plat, config)
    nz = config.n_cylinder_states
    x, u = ca.SX.sym("x", 12 + nz), ca.SX.sym("u", 6)
    q, qd = x[:6], x[6:12]
    J = sym["jacobian"](q)
    mechanism = {"M": sym["mass_matrix"](q), "h": sym["bias"](q, qd), "G": sym["gravity"](q), "J": J,
                 "jd": sym["jdot_qd"](q, qd), "ld": J @ qd}
    l_rel = sym["ik"](q) - ca.DM(plat.mid_stroke_lengths)
    qdd, zdot, U_P = config.cylinders.accelerations(mechanism, x[12:], u, l_rel)
    out = ca.cse(ca.vertcat(qd, qdd, zdot, U_P))
    return ca.Function("plant_dynamics", [x, u], [out[:-6], out[-6:]], ["x", "u"], ["xdot", "U_P"])


def _spread_dynamics(sym, plat, config: PlantConfig) -> ca.Function:
    r"""The experiment plant of a drawn parameter set (:mod:`stewart_dyn.sim.drawn_parameters`):
    ``x = [q, qd, cylinder states (24), parameters]``, the parameters constant (the clock
    advancing),

    .. math:: (M_P + \Delta M)\ddot q = J^T(U_P + F_{ext}) - C_P\dot q - \Delta h - G_P - \Delta G
    """
    nz = config.n_cylinder_states
    x, u = ca.SX.sym("x", 12 + nz + N_PARAMETER_STATES), ca.SX.sym("u", 6)
    q, qd, par = x[:6], x[6:12], x[12 + nz:]
    M, h, G = sym["mass_matrix"](q), sym["bias"](q, qd), sym["gravity"](q)
    J = sym["jacobian"](q)
    zdot, U_P = spread_hydraulics(config.hydraulics, x[12:12 + nz], u,
                                  sym["ik"](q) - ca.DM(plat.mid_stroke_lengths), J @ qd, par)
    f_ext = disturbance(par)[1]
    dM, dh, dG = payload_terms(np.array(plat.model.gravity.linear), q, qd, par)
    qdd = spd_solve(M + dM, J.T @ (U_P + f_ext) - h - dh - G - dG)
    out = ca.cse(ca.vertcat(qd, qdd, zdot, parameter_derivative(), U_P))
    return ca.Function("plant_dynamics", [x, u], [out[:-6], out[-6:]], ["x", "u"], ["xdot", "U_P"])


def latch_directions(sym, config: PlantConfig, x):
    r"""At a controller instant: the nominal cylinders' directions from the leg rates
    :math:`\dot l = J\dot q` (:mod:`stewart_dyn.hydraulics.direction`), held until the next
    instant; the experiment plant's state is returned unchanged."""
    model = config.cylinders
    if not model.latches:
        return x
    nz = model.n_states
    ld = sym["jacobian"](x[:6]) @ x[6:12]
    return ca.vertcat(x[:12], model.latch(x[12:12 + nz], ld), x[12 + nz:])


def plant_step(sym, plat, config: PlantConfig, f: ca.Function, steps: int | None = None) -> ca.Function:
    """``(x, u) -> (x_next, U_P)`` over ``steps`` steps of the plant's Runge-Kutta method on
    ``f`` (:func:`continuous_dynamics`; default ``config.substeps``, one controller period),
    or, with ``config.multibody_dt``, over ``steps`` multirate steps of
    :mod:`stewart_dyn.sim.multirate` (default one period's)."""
    method = PLANT_METHOD[config.kind]
    if config.multibody_dt is None:
        return rk_step(f, config.plant_dt, config.substeps if steps is None else steps, method)
    inner = int(round(config.multibody_dt / config.plant_dt))
    outer = config.substeps // inner if steps is None else steps
    slow = held_multibody_terms(sym, plat, config, config.multibody_dt)
    if config.hydraulic_step != "rk4":
        return rosenbrock_held_step(slow, config, config.plant_dt, inner, outer, config.hydraulic_step)
    if config.seal_friction is not None:
        return exponential_held_step(slow, held_dynamics(config), *held_bristle_decay(config),
                                     config.plant_dt, inner, outer)
    n_x = 12 + config.n_cylinder_states + config.n_parameter_states
    constant = slice(n_x - config.n_parameter_states, n_x - 1) if config.spread is not None else None
    return held_step(slow, held_dynamics(config), config.plant_dt, inner, outer, method,
                     constant=constant)           # a drawn plant's parameters (not its clock) held


def delayed_plant_step(sym, plat, config: PlantConfig, f: ca.Function) -> ca.Function:
    r"""``(x, u_early, u_late) -> (x_next, U_P)`` over one controller period with the
    computation delay :math:`fT` of ``config.delay``: ``u_early`` (the previous command)
    over :math:`[kT, (k+f)T)`, then ``u_late``; ``U_P`` at :math:`kT`. Without a computation
    delay, :func:`plant_step` with ``u_late`` (``u_early`` unused)."""
    x, ue, ul = ca.MX.sym("x", f.size1_in(0)), ca.MX.sym("u_early", 6), ca.MX.sym("u_late", 6)
    first = config.computation_steps()
    if first == 0:
        x_next, force = plant_step(sym, plat, config, f)(x, ul)
    else:
        per_period = config.substeps if config.multibody_dt is None else int(
            round(config.control_dt / config.multibody_dt))
        x_mid, force = plant_step(sym, plat, config, f, first)(x, ue)
        x_next = plant_step(sym, plat, config, f, per_period - first)(x_mid, ul)[0]
    return ca.Function("delayed_plant_step", [x, ue, ul], [x_next, force])


def rk4_step(f: ca.Function, dt: float, steps: int = 1) -> ca.Function:
    r"""``steps`` classical Runge-Kutta steps of ``f`` over ``steps * dt`` with the input held.

    ``(x, u) -> (x_next, U_P)``: per step, with :math:`k_1 = f(x, u)`,
    :math:`k_2 = f(x + \tfrac{h}{2}k_1, u)`, :math:`k_3 = f(x + \tfrac{h}{2}k_2, u)`,
    :math:`k_4 = f(x + h k_3, u)`, :math:`x^+ = x + \tfrac{h}{6}(k_1 + 2k_2 + 2k_3 + k_4)`
    (:math:`h` = ``dt``, s); ``U_P`` is ``f``'s second output at the initial ``(x, u)``.
    :func:`stewart_dyn.sim.integrators.rk_step` with ``method="rk4"``.
    """
    return rk_step(f, dt, steps, "rk4")


#: Per controller sample, the rollout's input is the controllers' reference
#: ``r = [l_d, ld_d, ldd_d, f_g]`` (m, m/s, m/s^2, N, 6 each; ``control.base.N_REFERENCE``)
#: and the sensor noise (m, 6).
REFERENCE_WIDTH = 24
NOISE_WIDTH = 6
INPUT_WIDTH = REFERENCE_WIDTH + NOISE_WIDTH
#: Names of the pose coordinates (``q``, m and rad; ``qd``, their rates).
POSE_NAMES = ("x", "y", "z", "alpha", "beta", "gamma")


def _slices(names: tuple[str, ...], widths: tuple[int, ...]) -> dict[str, slice]:
    """Consecutive slices of the given widths, by name."""
    o = np.cumsum([0, *widths])
    return {n: slice(int(a), int(b)) for n, a, b in zip(names, o[:-1], o[1:])}


def plant_state_labels(config: PlantConfig) -> tuple[str, ...]:
    """The name of every plant state entry: ``q.x`` ... ``qd.gamma``, then per leg the Eq. 23
    direction ``sigma.leg1`` (simulation) or ``xv.leg1, xv_dot.leg1, p_a.leg1, p_b.leg1``
    (experiment, leg-major), then a drawn plant's parameters (``spread``)."""
    labels = [f"q.{n}" for n in POSE_NAMES] + [f"qd.{n}" for n in POSE_NAMES]
    legs = [f"leg{j + 1}" for j in range(6)]
    labels += list(config.cylinders.state_labels())
    if config.spread is not None:
        labels += [f"{name}.{leg}" for name in LEG_PARAMETERS for leg in legs] + list(PLANT_PARAMETERS)
    return tuple(labels)


@dataclass(frozen=True)
class StateLayout:
    """Offsets of the folded rollout state ``s = [x, xc, commands, readings, status,
    t_event, t, p]`` (plant state, controller state, the commands in flight and the past
    readings of the loop delay (:class:`~stewart_dyn.sim.loop_delay.LoopDelay`, oldest first,
    6 per entry), outcome, its time, clock, controller parameters) and of the record of each
    sample (:meth:`record_slices`)."""

    nx: int
    nc: int
    npar: int
    n_commands: int = 0
    n_readings: int = 0

    @classmethod
    def of(cls, nx: int, controller, config: PlantConfig) -> "StateLayout":
        """The layout of ``controller`` on a plant of ``nx`` states with ``config.delay``."""
        return cls(nx, controller.nx, controller.params.size, config.delay.command_queue,
                   config.delay.reading_queue)

    @property
    def size(self) -> int:
        return self.nx + self.nc + 6 * (self.n_commands + self.n_readings) + 3 + self.npar

    def slices(self) -> dict[str, slice]:
        """The parts of the folded state by name."""
        return _slices(("x", "xc", "commands", "readings", "status", "t_event", "t", "p"),
                       (self.nx, self.nc, 6 * self.n_commands, 6 * self.n_readings, 1, 1, 1, self.npar))

    def record_slices(self, n_diag: int) -> dict[str, slice]:
        """The columns of a sample's record by name: readings ``y``, true lengths ``l``,
        commands ``u``, leg forces ``leg_force``, the controller's ``diag`` (``n_diag``),
        the plant state ``x``, ``status``, ``t_event`` (:func:`control_period`)."""
        return _slices(("y", "l", "u", "leg_force", "diag", "x", "status", "t_event"),
                       (6, 6, 6, 6, n_diag, self.nx, 1, 1))


def control_period(sym, plat, config: PlantConfig, controller, f: ca.Function) -> ca.Function:
    r"""One controller sample: measure, control, hold the command over the plant steps.

    ``(s, [r (24); noise (6)]) -> (s_next, record)`` with ``record = [y (6), l (6),
    u (6), U_P (6), diag (nd), x (nx), status, t_event]`` at the sample instant: ``y`` is
    the sensor reading taken there and ``u`` the command computed there. The loop delay
    (``config.delay``, :mod:`stewart_dyn.sim.loop_delay`) decides what the controller sees and
    what the plant gets: with ``"reading"`` placement the controller acts on
    :math:`y_{k-d}` (the queue of past readings), with ``"command"`` placement the plant
    gets :math:`u_{k-d}` (the queue of commands in flight), and a computation delay
    :math:`fT` holds the previous command over the first part of the period
    (:func:`delayed_plant_step`). ``status`` and ``t_event`` are those the trajectory has
    reached this instant with, so that a run's outcome is read from its last real sample,
    never from steps beyond it. The nominal cylinders' directions are updated here, once per
    period (:func:`latch_directions`). A trajectory whose new state is not finite (or
    beyond ``defaults["plant.divergence_bound"]``) or whose legs leave the stroke by more than
    ``stroke_margin`` is frozen with its status and time.
    """
    lay = StateLayout.of(f.size1_in(0), controller, config)
    sl = lay.slices()
    s, rw = ca.MX.sym("s", lay.size), ca.MX.sym("rw", INPUT_WIDTH)
    x, xc, status, t = s[sl["x"]], s[sl["xc"]], s[sl["status"]], s[sl["t"]]
    l_now = sym["ik"](x[:6])
    y_now = measurement(l_now, rw[REFERENCE_WIDTH:], config.sensor)
    y, readings = advance_queue(s[sl["readings"]], y_now)
    xc_next, u, diag = controller.step(xc, y, rw[:REFERENCE_WIDTH], s[sl["p"]])
    commands = s[sl["commands"]]
    oldest, commands_next = advance_queue(commands, u)
    # with a computation delay the queue holds one more command: its oldest acts over fT
    u_early, u_late = (oldest, commands_next[:6]) if config.delay.computation > 0 else (oldest, oldest)
    x = latch_directions(sym, config, x)
    x_next, force = delayed_plant_step(sym, plat, config, f)(x, u_early, u_late)
    l_next = sym["ik"](x_next[:6])
    finite = ca.mmax(ca.fabs(ca.vertcat(x_next, xc_next))) < defaults["plant.divergence_bound"]
    lo, hi = plat.stroke[:, 0] - config.stroke_margin, plat.stroke[:, 1] + config.stroke_margin
    inside = ca.logic_and(ca.mmin(l_next - ca.DM(lo)) >= 0, ca.mmax(l_next - ca.DM(hi)) <= 0)
    running = status == 0
    ok = ca.logic_and(running, ca.logic_and(finite, inside))
    new_status = ca.if_else(running, ca.if_else(finite, ca.if_else(inside, 0, 2), 1), status)
    t_next = t + config.control_dt
    t_event = ca.if_else(ca.logic_and(running, ca.logic_not(ok)), t_next, s[sl["t_event"]])
    s_next = ca.vertcat(ca.if_else(ok, x_next, x), ca.if_else(ok, xc_next, xc), commands_next, readings,
                        new_status, t_event, t_next, s[sl["p"]])
    record = ca.vertcat(y_now, l_now, u, force, diag, x, status, s[sl["t_event"]])
    return ca.Function("control_period", [s, rw], [s_next, record])
