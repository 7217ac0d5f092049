r"""The CasADi formulation of the closed-chain model (Eqs. 21-22 and 24), from the URDF.

The PyPI ``pin`` wheel has no ``pinocchio.casadi``, so this module is the project's own
symbolic formulation, built from the parameters of the Pinocchio model (joint
placements, joint types, body inertias): one URDF feeds both. It is a different route to
the same mechanism than :mod:`stewart_dyn.dynamics`, which is checked against it:

* every body's pose is a CasADi expression of its chain's joint values; the pose chain's
  values are :math:`q`, a leg chain's values are the closed-form loop closure of the leg
  vector :math:`d_j = p + R b_j - a_j` (U angles and stroke);
* body velocities, Jacobians and velocity-product accelerations come from algorithmic
  differentiation (``jacobian``, ``jtimes``) instead of Pinocchio's recursions;
* virtual work (d'Alembert) gives, per body with Jacobians :math:`J_v, J_\omega`,

  .. math::

     M_x = \sum_b m_b J_v^T J_v + J_\omega^T I_b J_\omega,\qquad
     h_x = \sum_b J_v^T m_b(\dot J_v\dot x - g) + J_\omega^T(I_b\dot J_\omega\dot x
           + \omega\times I_b\omega)

  in the coordinates :math:`x` of the body (``q`` for the platform, ``d_j`` for leg
  bodies); the leg terms are projected by :math:`\partial d_j/\partial q`.

All functions are :class:`casadi.Function` over ``SX`` (C code generation, ``map``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np
import pinocchio as pin

_AXES = {"X": 0, "Y": 1, "Z": 2}


def rotation_about(axis: int, angle):
    """Rotation matrix (3x3 SX) about coordinate ``axis`` (0, 1, 2) by ``angle`` (rad)."""
    c, s = ca.cos(angle), ca.sin(angle)
    R = ca.SX.eye(3)
    i, j = (axis + 1) % 3, (axis + 2) % 3
    R[i, i], R[i, j], R[j, i], R[j, j] = c, -s, s, c
    return R


def euler_rotation(q):
    r""":math:`R = R_z(\gamma) R_y(\beta) R_x(\alpha)` of the pose ``q`` (SX)."""
    return rotation_about(2, q[5]) @ rotation_about(1, q[4]) @ rotation_about(0, q[3])


def _joint_motion(shortname: str, value):
    """Relative rotation and translation of a 1-DOF Pinocchio joint (RX..RZ, PX..PZ)."""
    kind, axis = shortname[-2], _AXES[shortname[-1]]
    if kind == "R":
        return rotation_about(axis, value), ca.SX.zeros(3)
    t = ca.SX.zeros(3)
    t[axis] = value
    return ca.SX.eye(3), t


def chain_poses(model: pin.Model, joint_ids: list[int], values, base=None):
    """World poses ``[(R, p), ...]`` of a serial chain of 1-DOF joints with given values."""
    R, p = base if base is not None else (ca.SX.eye(3), ca.SX.zeros(3))
    out = []
    for jid, val in zip(joint_ids, values):
        M = model.jointPlacements[jid]
        Rj, tj = _joint_motion(model.joints[jid].shortname(), val)
        p = p + R @ ca.DM(M.translation) + (R @ ca.DM(M.rotation)) @ tj
        R = R @ ca.DM(M.rotation) @ Rj
        out.append((R, p))
    return out


def chain_terms(model: pin.Model, joint_ids: list[int], values, rates, columns: list[int],
                n_coords: int, gravity: np.ndarray, base=None):
    r"""Mass matrix, velocity-product and gravity terms of a serial chain of 1-DOF joints.

    Forward recursion in the world frame, per joint :math:`i` with world axis :math:`a_i`
    (rotation axis or sliding direction) and origin :math:`o_i`:
    :math:`\omega_i = \omega_{i-1} + a_i\dot\theta_i` (revolute), and, at
    :math:`\ddot\theta = 0`, :math:`\dot\omega_i = \dot\omega_{i-1} + \omega_{i-1}\times a_i\dot\theta_i`,
    :math:`\ddot o_i = \ddot o_{i-1} + \dot\omega_{i-1}\times r + \omega_{i-1}\times(\omega_{i-1}\times r)
    + 2\,\omega_{i-1}\times a_i\dot\theta_i` (prismatic), :math:`r = o_i - o_{i-1}`.
    Each body (centre of mass :math:`c`, inertia :math:`I` about it) contributes by virtual work

    .. math::

        M \mathrel{+}= m J_v^T J_v + J_\omega^T I J_\omega,\quad
        h \mathrel{+}= J_v^T m\,\ddot c + J_\omega^T(I\dot\omega + \omega\times I\omega),\quad
        g \mathrel{+}= -J_v^T m\,g_0

    with :math:`J_v[:,k] = a_k\times(c - o_k)` (revolute) or :math:`a_k` (prismatic) and
    :math:`J_\omega[:,k] = a_k` (revolute) or 0. Joint :math:`i` of the chain drives
    coordinate ``columns[i]`` of ``n_coords``.
    """
    poses = chain_poses(model, joint_ids, values, base)
    M = ca.SX.zeros(n_coords, n_coords)
    h, g = ca.SX.zeros(n_coords), ca.SX.zeros(n_coords)
    omega, alpha = ca.SX.zeros(3), ca.SX.zeros(3)
    o_prev, v_o, a_o = (base[1] if base is not None else ca.SX.zeros(3)), ca.SX.zeros(3), ca.SX.zeros(3)
    axes: list = []
    for i, (jid, (R, o), rate) in enumerate(zip(joint_ids, poses, rates)):
        short = model.joints[jid].shortname()
        a = R[:, _AXES[short[-1]]]
        r = o - o_prev
        a_o = a_o + ca.cross(alpha, r) + ca.cross(omega, ca.cross(omega, r))
        v_o = v_o + ca.cross(omega, r)
        if short[-2] == "R":
            alpha = alpha + ca.cross(omega, a) * rate
            omega = omega + a * rate
        else:
            a_o = a_o + 2 * ca.cross(omega, a) * rate
            v_o = v_o + a * rate
        axes.append((short[-2], a, o))
        o_prev = o
        inertia = model.inertias[jid]
        if inertia.mass <= 0.0:
            continue
        c = o + R @ ca.DM(inertia.lever)
        rc = c - o
        Jv, Jw = ca.SX.zeros(3, n_coords), ca.SX.zeros(3, n_coords)
        for k, (kind, ak, ok) in enumerate(axes):
            if kind == "R":
                Jv[:, columns[k]] = ca.cross(ak, c - ok)
                Jw[:, columns[k]] = ak
            else:
                Jv[:, columns[k]] = ak
        Iw = R @ ca.DM(inertia.inertia) @ R.T
        acc = a_o + ca.cross(alpha, rc) + ca.cross(omega, ca.cross(omega, rc))
        m = inertia.mass
        M = M + m * Jv.T @ Jv + Jw.T @ Iw @ Jw
        h = h + m * Jv.T @ acc + Jw.T @ (Iw @ alpha + ca.cross(omega, Iw @ omega))
        g = g - m * Jv.T @ ca.DM(gravity)
    return M, h, g


def leg_joint_values(d, R0: np.ndarray, l_mid: float):
    r"""Closed-form U angles and stroke of a leg from its vector :math:`d` (base frame)."""
    l = ca.norm_2(d)
    w = ca.DM(R0).T @ d / l
    return ca.vertcat(ca.atan2(-w[1], w[2]), ca.asin(w[0]), l - l_mid)


def _pose_chain(model: pin.Model, plat) -> tuple[list[int], list[int]]:
    """Joint ids of the pose chain (root to platform) and the q index of each joint."""
    ids = []
    jid = plat.platform_joint_id
    while jid > 0:
        ids.append(jid)
        jid = model.parents[jid]
    ids.reverse()
    q_index = [int(np.flatnonzero(plat.pose_v_index == model.idx_vs[j])[0]) for j in ids]
    return ids, q_index


@dataclass
class SymbolicModel:
    """CasADi functions of the closed-chain platform model (all SI units).

    Functions (inputs -> outputs, shapes):

    ``ik``: q(6) -> l(6); ``jacobian``: q -> J(6x6); ``jdot_qd``: (q, qd) -> Jdot qd;
    ``mass_matrix``: q -> M_P; ``bias``: (q, qd) -> C_P qd; ``gravity``: q -> G_P;
    ``coriolis_matrix``: (q, qd) -> C_P; ``forward_dynamics``: (q, qd, U_P) -> qdd;
    ``leg_space``: (q, qd) -> (Mt, Ct ld, Gt) of Eq. 22;
    ``leg_space_coriolis``: (q, qd) -> Ct (6x6).
    """

    functions: dict[str, ca.Function] = field(default_factory=dict)
    home_pose: np.ndarray = field(default_factory=lambda: np.zeros(6))

    def __getitem__(self, name: str) -> ca.Function:
        return self.functions[name]


def leg_chain_function(plat, j: int, gravity: np.ndarray) -> ca.Function:
    r"""Dynamics of leg ``j``'s open chain in its joint coordinates :math:`\theta_j`.

    ``leg{j}_chain``: :math:`(\theta, \dot\theta) \mapsto (M_\theta, h_\theta, g_\theta)`,
    the 3x3 mass matrix, velocity-product and gravity terms of U joint + cylinder.
    """
    model = plat.model
    th, thd = ca.SX.sym("theta", 3), ca.SX.sym("theta_dot", 3)
    ids = [int(i) for i in plat.leg_joint_ids[j]]
    M, h, g = chain_terms(model, ids, ca.vertsplit(th), ca.vertsplit(thd), [0, 1, 2], 3, gravity)
    return ca.Function(f"leg{j + 1}_chain", [th, thd], [M, h, g])


def _projected_leg_terms(plat, j, d, dd, Jd, q, qd, gravity):
    r"""Leg ``j`` in pose coordinates: :math:`S_j = J_\theta J_d`, :math:`\dot\theta = S_j\dot q`,
    :math:`\ddot\theta = S_j\ddot q + \dot S_j\dot q`, projected by :math:`S_j^T`."""
    x, xd = ca.SX.sym("d", 3), ca.SX.sym("d_dot", 3)
    theta_of_d = leg_joint_values(x, plat.anchor_rotations[j], plat.mid_stroke_lengths[j])
    J_theta = ca.jacobian(theta_of_d, x)
    leg_map = ca.Function(f"leg{j + 1}_map", [x, xd], [theta_of_d, J_theta, ca.jtimes(J_theta @ xd, x, xd)])
    theta, J_th, jdot_dd = leg_map(d, dd)
    S = J_th @ Jd
    drift = J_th @ ca.jtimes(dd, q, qd) + jdot_dd
    M, h, g = leg_chain_function(plat, j, gravity)(theta, S @ qd)
    return S.T @ M @ S, S.T @ (M @ drift + h), S.T @ g


def _body_sum(terms):
    M, h, g = terms[0]
    for Mi, hi, gi in terms[1:]:
        M, h, g = M + Mi, h + hi, g + gi
    return M, h, g


def build_symbolic_model(plat) -> SymbolicModel:
    """Build the CasADi model of a :class:`~stewart_dyn.platform.Platform`."""
    model = plat.model
    gravity = np.array(model.gravity.linear)
    q, qd, U = ca.SX.sym("q", 6), ca.SX.sym("qd", 6), ca.SX.sym("U", 6)
    R = euler_rotation(q)
    pose_ids, q_index = _pose_chain(model, plat)
    terms = [chain_terms(model, pose_ids, [q[k] for k in q_index], [qd[k] for k in q_index],
                         q_index, 6, gravity)]
    d_all, lengths = [], []
    for j in range(6):
        d = q[:3] + R @ ca.DM(plat.platform_anchors[j]) - ca.DM(plat.base_anchors[j])
        d_all.append(d)
        lengths.append(ca.norm_2(d))
        Jd = ca.jacobian(d, q)
        terms.append(_projected_leg_terms(plat, j, d, Jd @ qd, Jd, q, qd, gravity))
    M, h, G = _body_sum(terms)
    l = ca.vertcat(*lengths)
    J = ca.jacobian(l, q)
    jdot_qd = ca.jtimes(J @ qd, q, qd)
    Mqd = M @ qd
    dMqd = ca.jacobian(Mqd, q)
    C = 0.5 * (ca.jtimes(M, q, qd) + dMqd - dMqd.T)
    qdd = ca.solve(M, J.T @ U - h - G)
    Jinv_T = ca.inv(J).T
    Mt = Jinv_T @ M @ Jinv_T.T
    Ct_ld = Jinv_T @ h - Mt @ jdot_qd
    Jinv = Jinv_T.T
    Ct = Jinv_T @ M @ (-Jinv @ ca.jtimes(J, q, qd) @ Jinv) + Jinv_T @ C @ Jinv
    f = {
        "ik": ca.Function("ik", [q], [l], ["q"], ["l"]),
        "jacobian": ca.Function("jacobian", [q], [J], ["q"], ["J"]),
        "jdot_qd": ca.Function("jdot_qd", [q, qd], [jdot_qd], ["q", "qd"], ["jdot_qd"]),
        "mass_matrix": ca.Function("mass_matrix", [q], [M], ["q"], ["M"]),
        "bias": ca.Function("bias", [q, qd], [h], ["q", "qd"], ["Cqd"]),
        "gravity": ca.Function("gravity", [q], [G], ["q"], ["G"]),
        "coriolis_matrix": ca.Function("coriolis_matrix", [q, qd], [C], ["q", "qd"], ["C"]),
        "forward_dynamics": ca.Function("forward_dynamics", [q, qd, U], [qdd],
                                        ["q", "qd", "U"], ["qdd"]),
        "leg_space": ca.Function("leg_space", [q, qd], [Mt, Ct_ld, Jinv_T @ G],
                                 ["q", "qd"], ["Mt", "Ct_ld", "Gt"]),
        "leg_space_coriolis": ca.Function("leg_space_coriolis", [q, qd], [Ct], ["q", "qd"], ["Ct"]),
    }
    return SymbolicModel(functions=f, home_pose=plat.home_pose.copy())
