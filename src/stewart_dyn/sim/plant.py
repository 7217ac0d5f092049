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
:attr:`~stewart_dyn.sim.plant_config.PlantConfig.delay`): by default the command computed at a tick
acts one period later.

What to simulate is a :class:`~stewart_dyn.sim.plant_config.PlantConfig` (its validation and
presets in :mod:`stewart_dyn.sim.plant_config`; also importable from here), the rollout's state
and record layout a :class:`~stewart_dyn.sim.state_layout.StateLayout`; this module builds the
CasADi functions from them: the dynamics (:func:`continuous_dynamics`), the plant's step over a
controller period (:func:`plant_step`, :func:`delayed_plant_step`) and one closed-loop sample
(:func:`control_period`).

The cylinders are a :class:`~stewart_dyn.sim.cylinders.CylinderModel`
(:attr:`~stewart_dyn.sim.plant_config.PlantConfig.cylinders`).
The plant state advances by fixed-step Runge-Kutta (:data:`stewart_dyn.sim.integrators.PLANT_METHOD`:
two 6th-order steps per 10 ms period on the simulation plant, RK4 at 0.2 ms on the stiff
hydraulics); the controller (any :class:`~stewart_dyn.control.base.DiscreteController`)
runs every ``control_dt`` with zero-order hold. A chunk of controller periods is one CasADi
function (steps unrolled per period, periods folded by ``mapaccum``) generated as C,
compiled once per model (:mod:`stewart_dyn.sim.compiled`, SIMD lanes across trajectories by
:mod:`stewart_dyn.sim.simd`) and run over batches of trajectories on threads (:mod:`stewart_dyn.sim.batch`).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from ..core.defaults import FACTORY, defaults
from ..core.status import ROLLOUT_STATUSES, status_texts
from ..model.symbolic import spd_solve
from .drawn_parameters import (
    N_PARAMETER_STATES,
    disturbance,
    parameter_derivative,
    parameter_index,
    payload_terms,
    spread_hydraulics,
)
from .integrators import PLANT_METHOD, held_step, rk_step
from .loop_delay import advance_queue
from .exponential import exponential_held_step
from .multirate import held_bristle_decay, held_dynamics, held_multibody_terms
from .plant_config import PlantConfig
from .rosenbrock import rosenbrock_held_step
from .sensors import measurement
from .state_layout import INPUT_WIDTH, REFERENCE_WIDTH, StateLayout

#: Status codes of a trajectory in a rollout (:class:`~stewart_dyn.core.status.Status`) -> text.
STATUS = status_texts(ROLLOUT_STATUSES)
#: A state entry beyond this magnitude counts as diverged (the factory value of
#: ``defaults["plant.divergence_bound"]``, which the rollout reads when it is built).
DIVERGENCE_BOUND = FACTORY["plant.divergence_bound"]

__all__ = ["DIVERGENCE_BOUND", "STATUS", "PlantConfig", "continuous_dynamics", "control_period",
           "delayed_plant_step", "latch_directions", "plant_step", "rk4_step"]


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
    if config.hydraulic_step not in ("rk4", "rk6"):
        return rosenbrock_held_step(slow, config, config.plant_dt, inner, outer, config.hydraulic_step)
    if config.seal_friction is not None:
        return exponential_held_step(slow, held_dynamics(config), *held_bristle_decay(config),
                                     config.plant_dt, inner, outer, config.hydraulic_step)
    first = 12 + config.n_cylinder_states      # a drawn plant's parameter block, held up to its clock (last)
    clock = parameter_index("clock")
    assert isinstance(clock, int)                 # a plant parameter, not a leg row
    constant = slice(first, first + clock) if config.spread is not None else None
    return held_step(slow, held_dynamics(config), config.plant_dt, inner, outer, config.hydraulic_step,
                     constant=constant)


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
