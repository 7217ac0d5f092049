r"""Recordings for the payload identification and its validation on the drawn payloads.

A drawn plant of the Monte-Carlo study (:mod:`stewart_dyn.studies.robustness.spread`) keeps the
URDF's payload :math:`\pi_0` and adds a point mass :math:`\Delta m` at :math:`c` (platform
frame, :mod:`stewart_dyn.sim.drawn_parameters`), so its payload is

.. math::

    \pi = \pi_0 + \Delta m\,[1,\; c,\; -[c]_\times^2\ \text{entries}]

(:func:`drawn_payload`). Two recordings of an exciting trajectory:

* :func:`rigid_body_recording`: the leg forces of the drawn rigid-body plant,
  :math:`f = J^{-T}((M_P + \Delta M)\ddot q + C_P\dot q + \Delta h + G_P + \Delta G)`, by
  the drawn plant's own formulation (the symbolic model and
  :func:`~stewart_dyn.sim.drawn_parameters.payload_function`, independent of Pinocchio's
  regressor), with white noise on the pose and the forces;
* :func:`rollout_recording`: a closed-loop run of the experiment plant, the pose from the
  forward kinematics of the measured leg lengths, the leg forces from the chamber pressures,
  :math:`f = p_A A_A - p_B A_B` (N) with white pressure noise, less the nominal seal
  friction at the filtered leg rate (a known leg term; a drawn friction multiplier is an
  error the identification sees).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import casadi as ca
import numpy as np
import pinocchio as pin

from ..control.leg_pd import leg_pd_controller
from ..core.exceptions import InputError
from ..hydraulics import ServoHydraulicCylinder, friction_force
from ..sim.plant_config import PlantConfig
from ..sim.drawn_parameters import parameter_index, payload_function
from ..sim.simulate import ClosedLoop, RolloutResult
from ..model.split import EXPERIMENT_GAIN
from ..model.trajectory import LegReference, from_pose_trajectory
from .arguments import FRICTION_MODES
from .payload import PayloadEstimate, identify_payload, payload_inertia
from .payload_excitation import SumOfSines, recording_derivatives

if TYPE_CHECKING:
    from ..model.platform import Platform
    from ..studies.robustness.spread import PlantSpread
    from ..model.symbolic import SymbolicModel

#: Recording period (s) of :func:`simulate_experiment`: the loop and its record at 500 Hz, a
#: data logger's rate. At the controller's 100 Hz the chamber pressures alias (42 % of the
#: rod force's power lies above 50 Hz on the proportional-valve rig) and the inertia is lost.
RECORD_DT = 2.0e-3


def drawn_payload(plat: Platform, row: np.ndarray) -> np.ndarray:
    r""":math:`\pi` (10,) of the payload of one drawn plant's parameter block ``row``
    (URDF payload + the drawn point mass, module docstring)."""
    mass = float(row[parameter_index("payload_mass")])
    first = parameter_index("payload_x")
    assert isinstance(first, int)
    c = np.asarray(row[first:first + 3], float)
    point = pin.Inertia(mass, c, np.zeros((3, 3))).toDynamicParameters()
    return payload_inertia(plat).toDynamicParameters() + point


def payload_spread(spread: PlantSpread) -> PlantSpread:
    """``spread`` with every tolerance but the payload's collapsed onto its nominal value
    (:meth:`~stewart_dyn.studies.robustness.spread.PlantSpread.without_spread`): the drawn payloads
    alone, the legs' friction as the identification subtracts it."""
    base, tol = spread.without_spread(), dict(spread.tolerances)
    return replace(base, tolerances=tuple((key, tol[key] if key[1].startswith("payload") else t)
                                          for key, t in base.tolerances))


def _drawn_inverse_dynamics(plat: Platform, sym: SymbolicModel, mass: float, com: np.ndarray) -> ca.Function:
    """``(q, qd, qdd) -> f`` of the drawn rigid-body plant (module docstring)."""
    q, qd, qdd = ca.SX.sym("q", 6), ca.SX.sym("qd", 6), ca.SX.sym("qdd", 6)
    dM, dh, dG = payload_function(np.array(plat.model.gravity.linear))(q, qd, mass, ca.DM(com))
    rhs = (sym["mass_matrix"](q) + dM) @ qdd + sym["bias"](q, qd) + dh + sym["gravity"](q) + dG
    return ca.Function("drawn_inverse_dynamics", [q, qd, qdd], [ca.solve(sym["jacobian"](q).T, rhs)])


def rigid_body_recording(plat: Platform, sym: SymbolicModel, row: np.ndarray, traj: SumOfSines,
                         t: np.ndarray, *, pose_noise: float = 0.0, force_noise: float = 0.0,
                         seed: int = 0) -> dict[str, np.ndarray]:
    r"""A recording ``{t, q, leg_forces}`` of ``traj`` at ``t`` (s) on the drawn rigid-body
    plant of the parameter block ``row``, with white noise of standard deviation
    ``pose_noise`` (m and rad) on the pose and ``force_noise`` (N) on the leg forces."""
    mass = float(row[parameter_index("payload_mass")])
    first = parameter_index("payload_x")
    assert isinstance(first, int)
    f = _drawn_inverse_dynamics(plat, sym, mass, np.asarray(row[first:first + 3], float))
    q, qd, qdd = traj.sample(t)
    forces = np.asarray(f.map(len(t))(q.T, qd.T, qdd.T)).T
    rng = np.random.default_rng(seed)
    return {"t": np.asarray(t, float), "q": q + pose_noise * rng.normal(size=q.shape),
            "leg_forces": forces + force_noise * rng.normal(size=forces.shape)}


def rollout_recording(plat: Platform, result: RolloutResult, k: int, hydraulics: ServoHydraulicCylinder,
                      *, pressure_noise: float = 0.0, seed: int = 0) -> dict[str, np.ndarray]:
    r"""A recording ``{t, q, hydraulic_forces}`` of trajectory ``k`` of an experiment-plant
    rollout: the pose from the forward kinematics of the measured leg lengths ``result.y``,
    :math:`p_A A_A - p_B A_B` (N) from the chamber-pressure states with white noise of
    ``pressure_noise`` (Pa) on each pressure. The seal friction is not in it:
    :func:`identify_from_recording` subtracts the nominal one."""
    rng = np.random.default_rng(seed)
    p_a = np.stack([result.state(f"p_a.leg{j}")[k] for j in range(1, 7)], axis=1)
    p_b = np.stack([result.state(f"p_b.leg{j}")[k] for j in range(1, 7)], axis=1)
    p_a, p_b = (p + pressure_noise * rng.normal(size=p.shape) for p in (p_a, p_b))
    q = plat.forward_kinematics(result.y[k], q0=plat.home_pose)
    return {"t": np.asarray(result.t, float), "q": q,
            "hydraulic_forces": p_a * hydraulics.piston_area - p_b * hydraulics.annulus_area}


def simulate_experiment(plat: Platform, traj: SumOfSines, spread: PlantSpread, parameters: np.ndarray, *,
                        duration: float, record_dt: float = RECORD_DT, kp: float = EXPERIMENT_GAIN,
                        seed: int = 0) -> RolloutResult:
    r"""Run ``traj`` for ``duration`` s on the experiment plant of each drawn parameter block
    (``parameters`` (n, N_PARAMETER_STATES), drawn from ``spread``), leg P loops of gain
    ``kp`` (V/m) sampled, and recorded, every ``record_dt`` s; sensor noise stream ``seed``.
    :func:`rollout_recording` reads the recordings out of the result."""
    rows = np.atleast_2d(parameters)
    config = PlantConfig.experiment(control_dt=record_dt, spread=spread)
    t = np.arange(0.0, duration, record_dt)
    q, qd, qdd = traj.sample(t)
    ref = LegReference.concatenate([from_pose_trajectory(plat, t, q, qd, qdd)] * len(rows))
    loop = ClosedLoop(plat, config, leg_pd_controller(kp, 0.0, dt=record_dt), block=1)
    return loop.run(ref, q0=np.broadcast_to(q[0], (len(rows), 6)), plant_parameters=rows, seed=seed)




def friction_columns(hydraulics: ServoHydraulicCylinder, J: np.ndarray, ld: np.ndarray) -> np.ndarray:
    r"""``(N, 6, 12)`` generalized-force columns of the legs' friction levels: per leg
    :math:`j`, :math:`J^T e_j F_{C}(\dot l_j)` (the Coulomb and break-away part of
    :func:`~stewart_dyn.hydraulics.friction_force`, per unit multiplier) and
    :math:`J^T e_j\,\sigma\dot l_j` (the viscous part): the multipliers the Monte-Carlo
    study draws (``leg.coulomb_friction``, ``leg.viscous_friction``)."""
    viscous = hydraulics.viscous_friction * ld
    coulomb = np.asarray(friction_force(hydraulics, ld)) - viscous
    return np.concatenate([np.einsum("nji,nj->nij", J, c) for c in (coulomb, viscous)], axis=2)


def identify_from_recording(plat: Platform, recording: dict[str, np.ndarray], *, cutoff: float,
                            hydraulics: ServoHydraulicCylinder | None = None,
                            min_leg_speed: float | None = None, friction: str = "identified",
                            max_condition: float = 1.0e4) -> PayloadEstimate:
    r"""Differentiate a recording (:func:`recording_derivatives`) and identify its payload
    (:func:`identify_payload`).

    ``recording`` has ``t`` (s), ``q`` (m, rad) and either ``leg_forces`` (N, the rods'
    forces) or ``hydraulic_forces`` (N, :math:`p_A A_A - p_B A_B`). Of the latter, the seal
    friction of ``hydraulics`` at the leg rate :math:`\dot l = J\dot q` is either taken off
    at its nominal level (``friction="nominal"``) or its per-leg Coulomb and viscous
    multipliers are estimated with the payload (``"identified"``, the default,
    :func:`friction_columns`; in :attr:`PayloadEstimate.extra`): on the Monte-Carlo plants,
    whose friction levels are drawn within +-30 %, the nominal one leaves the centre of mass
    up to 0.5 m off. Samples where a leg moves slower than
    ``min_leg_speed`` (m/s; default: the friction's Stribeck velocity with
    ``hydraulic_forces``, else 0) are left out: there the friction switches within the rate
    estimate's error.
    """
    if friction not in FRICTION_MODES:
        raise InputError(f"friction must be one of {FRICTION_MODES}, got {friction!r}")
    key = "leg_forces" if "leg_forces" in recording else "hydraulic_forces"
    d = recording_derivatives(recording["t"], recording["q"], recording[key], cutoff=cutoff)
    forces, extra = d["leg_forces"], None
    names: tuple[str, ...] = ()
    J = plat.jacobian(d["q"])
    ld = np.einsum("nij,nj->ni", J, d["qd"])
    if key == "hydraulic_forces":
        if hydraulics is None:
            raise InputError("a recording of hydraulic forces needs hydraulics= (the seal friction)")
        if friction == "nominal":
            forces = forces - np.asarray(friction_force(hydraulics, ld))
        else:
            extra = friction_columns(hydraulics, J, ld)
            names = tuple(f"{kind}_friction_multiplier_leg{j}" for kind in ("coulomb", "viscous") for j in range(1, 7))
    default = hydraulics.stribeck_velocity if key == "hydraulic_forces" and hydraulics is not None else 0.0
    speed = default if min_leg_speed is None else float(min_leg_speed)
    keep = np.all(np.abs(ld) > speed, axis=1)
    if keep.sum() < 30:
        raise InputError(f"recording: only {int(keep.sum())} samples have every leg faster than "
                         f"min_leg_speed = {speed} m/s; lower it or excite faster")
    return identify_payload(plat, d["q"][keep], d["qd"][keep], d["qdd"][keep], forces[keep],
                            extra=None if extra is None else extra[keep], extra_names=names,
                            max_condition=max_condition)


@dataclass(frozen=True)
class PayloadErrors:
    """Errors of an estimate against the true payload: mass (relative, -), centre of mass
    (m, Euclidean), inertia about the centre of mass (relative Frobenius, -)."""

    mass: float
    com: float
    inertia: float

    @classmethod
    def of(cls, estimate: PayloadEstimate, truth: np.ndarray) -> PayloadErrors:
        true = pin.Inertia.FromDynamicParameters(np.asarray(truth, float))
        est = estimate.inertia
        return cls(abs(est.mass - true.mass) / true.mass,
                   float(np.linalg.norm(np.asarray(est.lever) - np.asarray(true.lever))),
                   float(np.linalg.norm(np.asarray(est.inertia) - np.asarray(true.inertia))
                         / np.linalg.norm(np.asarray(true.inertia))))


__all__ = ["RECORD_DT", "drawn_payload", "payload_spread", "rigid_body_recording", "simulate_experiment",
           "rollout_recording", "FRICTION_MODES", "friction_columns", "identify_from_recording",
           "PayloadErrors"]
