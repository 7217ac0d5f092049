r"""Closed-chain dynamics with Pinocchio: Eq. 21 (task space) and Eq. 22 (leg space).

The open tree (platform pose chain + six U-P legs, coordinates :math:`\theta`) is closed
by the virtual-work projection (docs/design.md): the leg joints are a closed-form function of
the pose, :math:`\theta = \phi(q)` (:func:`stewart_dyn.kinematics.leg_joint_positions`),
with tangent map :math:`S = \partial\theta/\partial q`, :math:`\dot\theta = S\dot q`,
:math:`\ddot\theta = S\ddot q + \dot S\dot q`. D'Alembert's principle on the tree,
:math:`M_{tree}\ddot\theta + c_{tree} + g_{tree} = \tau`, projected with :math:`S^T`
(the leg forces do virtual work :math:`U_P^T\delta l = U_P^T J\delta q`) gives Eq. 21

.. math::

    M_P = S^T M_{tree} S,\qquad
    C_P\dot q = S^T\big(M_{tree}\dot S\dot q + c_{tree}\big),\qquad
    G_P = S^T g_{tree},\qquad M_P\ddot q + C_P\dot q + G_P = J^T U_P

(kg, kg m, kg m^2 blocks; N and N m). :math:`\dot S\dot q` is computed here from
Pinocchio's frame accelerations (the leg-top point must follow the platform anchor), not
from :math:`\phi`, so it is an independent check of :mod:`stewart_dyn.symbolic`.

Cost per call on the 2-core reference machine (``python benchmarks/dynamics_speed.py``,
which prints them beside Pinocchio's ``constraintDynamics``, 32 us): about 0.6 ms for
:func:`forward_dynamics` and :func:`inverse_dynamics`, 1.2-2 ms for
:func:`task_space_dynamics` (it also builds the Coriolis matrix from seven drift
evaluations). Nearly all of it is Python and numpy overhead on 3x3 and 6x6 arrays; batches
loop over states. This module is the numeric reference; the compiled CasADi plant
(:mod:`stewart_dyn.simulate`) is the fast path.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from .exceptions import InputError, SingularityError
from .kinematics import (SINGULAR_CONDITION, as_array, finite_result, jacobian, jacobian_dot_times_qd, leg_joint_jacobian,
                         leg_joint_positions, matching_batches, solve)

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


def tree_configuration(plat, q: np.ndarray) -> np.ndarray:
    """Tree coordinates :math:`\\theta = [q; \\phi(q)]` in Pinocchio's order (one pose)."""
    theta = np.zeros(plat.model.nq)
    theta[plat.pose_v_index] = q
    theta[plat.leg_v_index] = leg_joint_positions(plat, q)
    return theta


def tree_tangent(plat, q: np.ndarray) -> np.ndarray:
    """Tangent map :math:`S = \\partial\\theta/\\partial q`, shape ``(nv, 6)`` (one pose)."""
    S = np.zeros((plat.model.nv, 6))
    S[plat.pose_v_index, np.arange(6)] = 1.0
    S[plat.leg_v_index] = leg_joint_jacobian(plat, q)
    return S


def _leg_drift(plat, theta: np.ndarray, v: np.ndarray) -> np.ndarray:
    r""":math:`\dot S\dot q` in tree coordinates from Pinocchio's point accelerations.

    With :math:`\ddot q = 0` the platform anchor accelerates by its drift :math:`a_b`;
    the leg top, driven by its three joints, accelerates by
    :math:`J_{top}\ddot\theta_j + a_{top}`. The loop closure equates them, hence
    :math:`\ddot\theta_j = J_{top}^{-1}(a_b - a_{top})` for each leg.
    """
    model, data = plat.model, plat.data
    pin.forwardKinematics(model, data, theta, v, np.zeros(model.nv))
    pin.computeJointJacobians(model, data, theta)
    rhs = np.empty((6, 3))
    J_top = np.empty((6, 3, 3))
    for j, (top, anchor) in enumerate(zip(plat.top_frame_ids.tolist(), plat.anchor_frame_ids.tolist())):
        rhs[j] = (pin.getFrameClassicalAcceleration(model, data, anchor, LWA).linear
                  - pin.getFrameClassicalAcceleration(model, data, top, LWA).linear)
        J_top[j] = pin.getFrameJacobian(model, data, top, LWA)[:3, plat.leg_v_index[j]]
    out = np.zeros(model.nv)
    out[plat.leg_v_index] = solve(J_top, rhs[..., None], "a leg's U-P joint Jacobian",
                                  theta[plat.pose_v_index])[..., 0]
    return out


def _projected_terms(plat, q: np.ndarray, qd: np.ndarray):
    """One state: ``(S, theta, v, M_tree, Sdot qd, nle_tree, g_tree)``."""
    model, data = plat.model, plat.data
    theta, S = tree_configuration(plat, q), tree_tangent(plat, q)
    v = S @ qd
    sdot_qd = _leg_drift(plat, theta, v)
    M = pin.crba(model, data, theta)
    M = np.triu(M) + np.triu(M, 1).T
    nle = pin.nonLinearEffects(model, data, theta, v).copy()
    g = pin.computeGeneralizedGravity(model, data, theta).copy()
    return S, theta, v, M, sdot_qd, nle, g


def _batched(fn, q, qd, *rest, what: str = "the dynamics"):
    """Apply a one-state function over a batch, stacking each output.

    Every argument is ``(6,)`` or ``(N, 6)`` with one ``N`` (a single state broadcasts over
    the batch of ``q``), finite, else InputError naming it; a non-finite result raises
    InputError, a singular matrix SingularityError.
    """
    q = as_array(q, "pose q")
    named = [("pose rate qd", as_array(qd, "pose rate qd"))] + [(name, as_array(r, name)) for r, name in rest]
    everything = [("pose q", q)] + named
    for k, (name, arr) in enumerate(everything):
        for first, other in everything[:k]:
            matching_batches(first, other, name, arr)
    lengths = [len(a) for a in [q] + [a for _, a in named] if a.ndim == 2]
    qd, *rest = [a for _, a in named]
    if 0 in lengths:
        raise InputError(f"{what}: an empty batch (0, 6) of states; give at least one state")
    with np.errstate(all="ignore"):
        if not lengths:
            return finite_result(fn(q, qd, *rest), what, q)
        shape = (max(lengths), 6)
        qb = np.broadcast_to(q, shape)
        outs = [fn(*args) for args in zip(qb, np.broadcast_to(qd, shape),
                                           *(np.broadcast_to(r, shape) for r in rest))]
        if isinstance(outs[0], tuple):
            return finite_result(tuple(np.stack(o) for o in zip(*outs)), what, qb)
        return finite_result(np.stack(outs), what, qb)


def _task_space_bias(plat, q, qd):
    """``(M_P, C_P qd, G_P)`` of one state: the fast path without the Coriolis matrix."""
    S, _, _, M, sdot_qd, nle, g = _projected_terms(plat, q, qd)
    return S.T @ M @ S, S.T @ (M @ sdot_qd + nle - g), S.T @ g


def _polarized(h, qd) -> np.ndarray:
    r""":math:`\dot A(\dot q)` from the quadratic form :math:`h(\dot q) = \dot A(\dot q)\dot q`.

    For a Jacobian :math:`A = \partial f/\partial q` (Hessian-symmetric),
    :math:`\dot A(\dot q)e_k = \tfrac12\,(h(\dot q + e_k) - h(\dot q) - h(e_k))` exactly.
    """
    h0 = h(qd)
    return np.column_stack([0.5 * (h(qd + e) - h0 - h(e)) for e in np.eye(len(qd))])


def _sdot_matrix(plat, theta, S, qd):
    r""":math:`\dot S` of the loop closure, by :func:`_polarized` of the leg drift."""
    return _polarized(lambda w: _leg_drift(plat, theta, S @ w), qd)


def _task_space_dynamics_one(plat, q, qd):
    S, theta, v, M, _, _, g = _projected_terms(plat, q, qd)
    C_tree = pin.computeCoriolisMatrix(plat.model, plat.data, theta, v)
    Sdot = _sdot_matrix(plat, theta, S, qd)
    return S.T @ M @ S, S.T @ (M @ Sdot + C_tree @ S), S.T @ g


def task_space_dynamics(plat, q, qd):
    r"""Eq. 21: :math:`(M_P, C_P, G_P)` with :math:`M_P\ddot q + C_P\dot q + G_P = J^T U_P`.

    :math:`C_P = S^T(M_{tree}\dot S + C_{tree}S)`, with Pinocchio's Coriolis matrix
    :math:`C_{tree}`, so that :math:`\dot M_P - 2C_P` is skew-symmetric.

    Parameters
    ----------
    q, qd : ndarray (6,) or (N, 6)
        Pose (m, rad) and its rate (m/s, rad/s).

    Returns
    -------
    M, C : ndarray (..., 6, 6)
    G : ndarray (..., 6)
    """
    return _batched(lambda a, b: _task_space_dynamics_one(plat, a, b), q, qd,
                    what="task-space dynamics")


def _jdot_matrix(plat, q, qd):
    r""":math:`\dot J` by :func:`_polarized` of :math:`\dot J\dot q`."""
    return _polarized(lambda w: jacobian_dot_times_qd(plat, q, w), qd)


def _regular_jacobian(plat, q) -> np.ndarray:
    """J at one pose; SingularityError if cond(J) > kinematics.SINGULAR_CONDITION."""
    J = jacobian(plat, q)
    cond = np.linalg.cond(J)
    if not cond <= SINGULAR_CONDITION:
        raise SingularityError(f"the platform Jacobian is singular (cond {cond:.3g} > "
                               f"{SINGULAR_CONDITION:.0e}) at pose q = {q.tolist()}")
    return J


def _leg_space_one(plat, q, qd):
    M, C, G = _task_space_dynamics_one(plat, q, qd)
    J = _regular_jacobian(plat, q)
    try:
        Jinv = np.linalg.inv(J)
    except np.linalg.LinAlgError:
        raise SingularityError(f"the platform Jacobian is singular at pose q = {q.tolist()}") from None
    Jinv_dot = -Jinv @ _jdot_matrix(plat, q, qd) @ Jinv
    Mt = Jinv.T @ M @ Jinv
    return Mt, Jinv.T @ M @ Jinv_dot + Jinv.T @ C @ Jinv, Jinv.T @ G


def leg_space_dynamics(plat, q, qd):
    r"""Eq. 22: :math:`\tilde M_P\ddot l + \tilde C_P\dot l + \tilde G_P = U_P`.

    .. math::

        \tilde M_P = J^{-T}M_P J^{-1},\quad
        \tilde C_P = J^{-T}M_P\tfrac{d}{dt}(J^{-1}) + J^{-T}C_P J^{-1},\quad
        \tilde G_P = J^{-T}G_P

    (kg, N s/m, N) with :math:`\tfrac{d}{dt}J^{-1} = -J^{-1}\dot J J^{-1}`.
    """
    return _batched(lambda a, b: _leg_space_one(plat, a, b), q, qd, what="leg-space dynamics")


def _forward_one(plat, q, qd, f):
    M, Cqd, G = _task_space_bias(plat, q, qd)
    finite_result(M, "the task-space mass matrix M_P", q)
    cond = np.linalg.cond(M)
    if not cond <= SINGULAR_CONDITION**2:     # M_P ~ E^T I E: cond(E)^2
        raise SingularityError(f"the task-space mass matrix M_P is singular (cond {cond:.3g} > "
                               f"{SINGULAR_CONDITION**2:.0e}) at pose q = {q.tolist()} (the Euler "
                               "angles are at gimbal lock)")
    return solve(M, jacobian(plat, q).T @ f - Cqd - G, "the mass matrix M_P", q)


def forward_dynamics(plat, q, qd, leg_forces):
    r"""Closed-chain forward dynamics :math:`\ddot q = M_P^{-1}(J^T U_P - C_P\dot q - G_P)`.

    ``leg_forces`` :math:`U_P` (N, positive pushes the legs apart) has shape (6,) or (N, 6).
    """
    return _batched(lambda a, b, c: _forward_one(plat, a, b, c), q, qd, (leg_forces, "leg forces"),
                    what="forward dynamics")


def _inverse_one(plat, q, qd, qdd):
    M, Cqd, G = _task_space_bias(plat, q, qd)
    return solve(_regular_jacobian(plat, q).T, M @ qdd + Cqd + G, "the platform Jacobian", q)


def inverse_dynamics(plat, q, qd, qdd):
    r"""Leg forces :math:`U_P = J^{-T}(M_P\ddot q + C_P\dot q + G_P)` (N)."""
    return _batched(lambda a, b, c: _inverse_one(plat, a, b, c), q, qd, (qdd, "pose acceleration qdd"),
                    what="inverse dynamics")


def mechanical_energy(plat, q, qd) -> tuple[float, float]:
    """Kinetic and potential energy (J) of one state of the closed chain (gravity -z)."""
    theta, S = tree_configuration(plat, as_array(q, "pose q")), tree_tangent(plat, q)
    v = S @ as_array(qd, "pose rate qd")
    kin = pin.computeKineticEnergy(plat.model, plat.data, theta, v)
    pot = pin.computePotentialEnergy(plat.model, plat.data, theta)
    return float(kin), float(pot)
