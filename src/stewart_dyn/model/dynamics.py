r"""Closed-chain dynamics with Pinocchio: Eq. 21 (task space) and Eq. 22 (leg space).

The open tree (platform pose chain + six U-P legs, coordinates :math:`\theta`) is closed
by the virtual-work projection (docs/design.md): the leg joints are a closed-form function of
the pose, :math:`\theta = \phi(q)` (:func:`stewart_dyn.model.kinematics.leg_joint_positions`),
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
from :math:`\phi`, so it is an independent check of :mod:`stewart_dyn.model.symbolic`.

Cost per call on the 2-core reference machine (``python benchmarks/dynamics_speed.py``,
which prints them beside Pinocchio's ``constraintDynamics``, 32 us): about 0.6 ms for
:func:`forward_dynamics` and :func:`inverse_dynamics`, 1.2-2 ms for
:func:`task_space_dynamics` (it also builds the Coriolis matrix from seven drift
evaluations). Nearly all of it is Python and numpy overhead on 3x3 and 6x6 arrays; batches
loop over states. This module is the numeric reference; the compiled CasADi plant
(:mod:`stewart_dyn.sim.simulate`) is the fast path.

Workspace (as in Pinocchio, where algorithms are free functions of ``(model, data)``): the
functions that run Pinocchio algorithms take ``data``, keyword-only, a workspace from
:meth:`Platform.create_data <stewart_dyn.model.platform.Platform.create_data>`; ``None`` (the
default) uses the calling thread's own (:meth:`~stewart_dyn.model.platform.Platform.thread_data`),
so that calls from several threads never share one. The singularity threshold is
``defaults["kinematics.singular_condition"]`` (:mod:`stewart_dyn.core.defaults`), read at each call.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from ..core.defaults import resolve
from ..core.exceptions import InputError, SingularityError
from .kinematics import (as_array, finite_result, jacobian, jacobian_dot_times_qd, leg_joint_jacobian,
                         leg_joint_positions, matching_batches, solve)

if TYPE_CHECKING:
    from .platform import Platform

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
#: Return type of Eqs. 21 and 22: two matrices and a vector.
Terms = tuple[np.ndarray, np.ndarray, np.ndarray]


def _workspace(plat: Platform, data: pin.Data | None) -> pin.Data:
    """``data``, or the calling thread's workspace of ``plat`` when it is ``None``."""
    return plat.thread_data() if data is None else data


def tree_configuration(plat: Platform, q: np.ndarray) -> np.ndarray:
    """Tree coordinates :math:`\\theta = [q; \\phi(q)]` in Pinocchio's order (one pose)."""
    theta = np.zeros(plat.model.nq)
    theta[plat.pose_v_index] = q
    theta[plat.leg_v_index] = leg_joint_positions(plat, q)
    return theta


def tree_tangent(plat: Platform, q: np.ndarray) -> np.ndarray:
    """Tangent map :math:`S = \\partial\\theta/\\partial q`, shape ``(nv, 6)`` (one pose)."""
    S = np.zeros((plat.model.nv, 6))
    S[plat.pose_v_index, np.arange(6)] = 1.0
    S[plat.leg_v_index] = leg_joint_jacobian(plat, q)
    return S


def _leg_drift(plat: Platform, theta: np.ndarray, v: np.ndarray, *, data: pin.Data | None = None) -> np.ndarray:
    r""":math:`\dot S\dot q` in tree coordinates from Pinocchio's point accelerations.

    With :math:`\ddot q = 0` the platform anchor accelerates by its drift :math:`a_b`;
    the leg top, driven by its three joints, accelerates by
    :math:`J_{top}\ddot\theta_j + a_{top}`. The loop closure equates them, hence
    :math:`\ddot\theta_j = J_{top}^{-1}(a_b - a_{top})` for each leg.
    """
    model, data = plat.model, _workspace(plat, data)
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


def _projected_terms(plat: Platform, q: np.ndarray, qd: np.ndarray, data: pin.Data):
    """One state: ``(S, theta, v, M_tree, Sdot qd, nle_tree, g_tree)``."""
    model = plat.model
    theta, S = tree_configuration(plat, q), tree_tangent(plat, q)
    v = S @ qd
    sdot_qd = _leg_drift(plat, theta, v, data=data)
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
    qd, *extra = [a for _, a in named]
    if 0 in lengths:
        raise InputError(f"{what}: an empty batch (0, 6) of states; give at least one state")
    with np.errstate(all="ignore"):
        if not lengths:
            return finite_result(fn(q, qd, *extra), what, q)
        shape = (max(lengths), 6)
        qb = np.broadcast_to(q, shape)
        outs = [fn(*args) for args in zip(qb, np.broadcast_to(qd, shape),
                                           *(np.broadcast_to(r, shape) for r in extra))]
        if isinstance(outs[0], tuple):
            return finite_result(tuple(np.stack(o) for o in zip(*outs)), what, qb)
        return finite_result(np.stack(outs), what, qb)


def _task_space_bias(plat: Platform, q, qd, *, data: pin.Data | None = None) -> Terms:
    """``(M_P, C_P qd, G_P)`` of one state: the fast path without the Coriolis matrix."""
    S, _, _, M, sdot_qd, nle, g = _projected_terms(plat, q, qd, _workspace(plat, data))
    return S.T @ M @ S, S.T @ (M @ sdot_qd + nle - g), S.T @ g


def _polarized(h, qd) -> np.ndarray:
    r""":math:`\dot A(\dot q)` from the quadratic form :math:`h(\dot q) = \dot A(\dot q)\dot q`.

    For a Jacobian :math:`A = \partial f/\partial q` (Hessian-symmetric),
    :math:`\dot A(\dot q)e_k = \tfrac12\,(h(\dot q + e_k) - h(\dot q) - h(e_k))` exactly.
    """
    h0 = h(qd)
    return np.column_stack([0.5 * (h(qd + e) - h0 - h(e)) for e in np.eye(len(qd))])


def _sdot_matrix(plat, theta, S, qd, data: pin.Data):
    r""":math:`\dot S` of the loop closure, by :func:`_polarized` of the leg drift."""
    return _polarized(lambda w: _leg_drift(plat, theta, S @ w, data=data), qd)


def _task_space_dynamics_one(plat, q, qd, data: pin.Data) -> Terms:
    S, theta, v, M, _, _, g = _projected_terms(plat, q, qd, data)
    C_tree = pin.computeCoriolisMatrix(plat.model, data, theta, v)
    Sdot = _sdot_matrix(plat, theta, S, qd, data)
    return S.T @ M @ S, S.T @ (M @ Sdot + C_tree @ S), S.T @ g


def task_space_dynamics(plat: Platform, q: np.ndarray, qd: np.ndarray, *,
                        data: pin.Data | None = None) -> Terms:
    r"""Eq. 21: :math:`(M_P, C_P, G_P)` with :math:`M_P\ddot q + C_P\dot q + G_P = J^T U_P`.

    :math:`C_P = S^T(M_{tree}\dot S + C_{tree}S)`, with Pinocchio's Coriolis matrix
    :math:`C_{tree}`, so that :math:`\dot M_P - 2C_P` is skew-symmetric.

    Parameters
    ----------
    plat : Platform
    q, qd : ndarray (6,) or (N, 6)
        Pose (m, rad) and its rate (m/s, rad/s).
    data : pinocchio.Data, optional (keyword-only)
        Workspace (:meth:`Platform.create_data`); default: the calling thread's own.

    Returns
    -------
    M, C : ndarray (..., 6, 6)
        Mass and Coriolis matrices (kg, kg m, kg m^2 blocks; kg/s, kg m/s, kg m^2/s).
    G : ndarray (..., 6)
        Gravity term (N, N m).
    """
    data = _workspace(plat, data)
    return _batched(lambda a, b: _task_space_dynamics_one(plat, a, b, data), q, qd,
                    what="task-space dynamics")


def _jdot_matrix(plat, q, qd):
    r""":math:`\dot J` by :func:`_polarized` of :math:`\dot J\dot q`."""
    return _polarized(lambda w: jacobian_dot_times_qd(plat, q, w), qd)


def _regular_jacobian(plat, q) -> np.ndarray:
    """J at one pose; SingularityError if cond(J) > ``defaults["kinematics.singular_condition"]``."""
    J = jacobian(plat, q)
    cond, limit = np.linalg.cond(J), resolve("kinematics.singular_condition")
    if not cond <= limit:
        raise SingularityError(f"the platform Jacobian is singular (cond {cond:.3g} > "
                               f"{limit:.0e}) at pose q = {q.tolist()}")
    return J


def _leg_space_one(plat, q, qd, data: pin.Data) -> Terms:
    M, C, G = _task_space_dynamics_one(plat, q, qd, data)
    J = _regular_jacobian(plat, q)
    try:
        Jinv = np.linalg.inv(J)
    except np.linalg.LinAlgError:
        raise SingularityError(f"the platform Jacobian is singular at pose q = {q.tolist()}") from None
    Jinv_dot = -Jinv @ _jdot_matrix(plat, q, qd) @ Jinv
    Mt = Jinv.T @ M @ Jinv
    return Mt, Jinv.T @ M @ Jinv_dot + Jinv.T @ C @ Jinv, Jinv.T @ G


def leg_space_dynamics(plat: Platform, q: np.ndarray, qd: np.ndarray, *,
                       data: pin.Data | None = None) -> Terms:
    r"""Eq. 22: :math:`\tilde M_P\ddot l + \tilde C_P\dot l + \tilde G_P = U_P`.

    .. math::

        \tilde M_P = J^{-T}M_P J^{-1},\quad
        \tilde C_P = J^{-T}M_P\tfrac{d}{dt}(J^{-1}) + J^{-T}C_P J^{-1},\quad
        \tilde G_P = J^{-T}G_P

    (kg, N s/m, N) with :math:`\tfrac{d}{dt}J^{-1} = -J^{-1}\dot J J^{-1}`. ``q, qd`` and
    ``data`` as in :func:`task_space_dynamics`.
    """
    data = _workspace(plat, data)
    return _batched(lambda a, b: _leg_space_one(plat, a, b, data), q, qd, what="leg-space dynamics")


def _forward_one(plat, q, qd, f, data: pin.Data) -> np.ndarray:
    M, Cqd, G = _task_space_bias(plat, q, qd, data=data)
    finite_result(M, "the task-space mass matrix M_P", q)
    cond, limit = np.linalg.cond(M), resolve("kinematics.singular_condition") ** 2
    if not cond <= limit:                     # M_P ~ E^T I E: cond(E)^2
        raise SingularityError(f"the task-space mass matrix M_P is singular (cond {cond:.3g} > "
                               f"{limit:.0e}) at pose q = {q.tolist()} (the Euler "
                               "angles are at gimbal lock)")
    return solve(M, jacobian(plat, q).T @ f - Cqd - G, "the mass matrix M_P", q)


def forward_dynamics(plat: Platform, q: np.ndarray, qd: np.ndarray, leg_forces: np.ndarray, *,
                     data: pin.Data | None = None) -> np.ndarray:
    r"""Closed-chain forward dynamics :math:`\ddot q = M_P^{-1}(J^T U_P - C_P\dot q - G_P)`
    (m/s^2, rad/s^2).

    ``leg_forces`` :math:`U_P` (N, positive pushes the legs apart) has shape (6,) or (N, 6);
    ``q, qd`` and ``data`` as in :func:`task_space_dynamics`.
    """
    data = _workspace(plat, data)
    return _batched(lambda a, b, c: _forward_one(plat, a, b, c, data), q, qd, (leg_forces, "leg forces"),
                    what="forward dynamics")


def _inverse_one(plat, q, qd, qdd, data: pin.Data) -> np.ndarray:
    M, Cqd, G = _task_space_bias(plat, q, qd, data=data)
    return solve(_regular_jacobian(plat, q).T, M @ qdd + Cqd + G, "the platform Jacobian", q)


def inverse_dynamics(plat: Platform, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, *,
                     data: pin.Data | None = None) -> np.ndarray:
    r"""Leg forces :math:`U_P = J^{-T}(M_P\ddot q + C_P\dot q + G_P)` (N).

    ``qdd`` (m/s^2, rad/s^2) has shape (6,) or (N, 6); ``q, qd`` and ``data`` as in
    :func:`task_space_dynamics`.
    """
    data = _workspace(plat, data)
    return _batched(lambda a, b, c: _inverse_one(plat, a, b, c, data), q, qd, (qdd, "pose acceleration qdd"),
                    what="inverse dynamics")


def mechanical_energy(plat: Platform, q: np.ndarray, qd: np.ndarray, *,
                      data: pin.Data | None = None) -> tuple[float, float]:
    """Kinetic and potential energy (J) of one state of the closed chain (gravity -z);
    ``data`` as in :func:`task_space_dynamics`."""
    data = _workspace(plat, data)
    theta, S = tree_configuration(plat, as_array(q, "pose q")), tree_tangent(plat, q)
    v = S @ as_array(qd, "pose rate qd")
    kin = pin.computeKineticEnergy(plat.model, data, theta, v)
    pot = pin.computePotentialEnergy(plat.model, data, theta)
    return float(kin), float(pot)
