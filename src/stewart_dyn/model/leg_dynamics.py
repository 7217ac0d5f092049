r"""Closed-form dynamics of the 6-UPS mechanism: each leg as a function of its vector :math:`d_j`.

The chain formulation of :mod:`stewart_dyn.model.symbolic` differentiates every body's energy
through the U angles (``atan2``/``asin`` of the leg vector). Here the same Lagrangian is
written in the leg vectors directly. Leg :math:`j`: :math:`d = p + r - a` with
:math:`r = R b` (world, m), :math:`l = \lVert d\rVert`, :math:`n = d/l`, :math:`e_0` the
first U axis (world), :math:`w_0 = e_0^T n`, :math:`c^2 = 1 - w_0^2`. Its cylinder (mass
:math:`m_c`, centre at :math:`s_c n`, inertias :math:`I_{t,c}, I_{a,c}`), rod
(:math:`m_r`, centre at :math:`(l - r_r) n`, :math:`I_{t,r}, I_{a,r}`) and cross
(:math:`I_x` about :math:`e_0`) have, with :math:`\dot n = (\dot d - \dot l n)/l` and the
first U rate :math:`\dot\theta_1 = u^T\dot d`, :math:`u = e_0\times n/(l c^2)`,

.. math::

    T = \tfrac12 A(l)\lVert\dot n\rVert^2 + \tfrac12 m_r\dot l^2 + \tfrac12 K\dot\theta_1^2,\quad
    A = m_c s_c^2 + I_{t,c} + I_{t,r} + m_r(l - r_r)^2,\quad K = I_x + (I_{a,c} + I_{a,r})w_0^2,

    V = -(g^T n)\,B(l),\qquad B = m_c s_c + m_r(l - r_r)\quad(\text{J, up to a constant})

(the spin about the leg axis is :math:`w_0\dot\theta_1`). Lagrange's equations in
:math:`d` (valid through any map :math:`d \mapsto (l, n, w_0, \theta_1)`) give the force
the leg needs at its top, :math:`f = M_d\ddot d + c_d + g_d` (N), with

.. math::

    M_d = \tfrac{A}{l^2}I + \big(m_r - \tfrac{A}{l^2}\big)nn^T + K uu^T,\qquad
    g_d = -m_r(g^T n)n - \tfrac{B}{l}(g - (g^T n)n),

    c_d = m_r r_r\lVert\dot n\rVert^2 n + \tfrac{\dot l}{l}\big(A' - \tfrac{2A}{l}\big)\dot n
        + 2\dot\theta_1\big(K(\tfrac{w_0\dot w_0}{c^2} - \tfrac{\dot l}{l}) + I_a w_0\dot w_0\big)u
        - \tfrac{I_a w_0\dot\theta_1^2}{l}(e_0 - w_0 n)

(:math:`A' = 2m_r(l - r_r)`, :math:`I_a = I_{a,c} + I_{a,r}`; from
:math:`\ddot\theta_1 = u^T\ddot d + 2\dot\theta_1(w_0\dot w_0/c^2 - \dot l/l)`). The platform
(mass :math:`m`, centre :math:`\rho = Rc`, inertia :math:`I` about it, body frame) adds a
point mass at :math:`\rho` and :math:`E_b^T(I\dot\omega_b + \omega_b\times I\omega_b)`,
:math:`\omega_b = E_b\dot\theta`. With the world twist :math:`\nu = [\dot p; \omega] = T\dot q`,
:math:`T = \mathrm{diag}(I, E_w)`, :math:`\dot d = L\nu`, :math:`L = [I, -[r]_\times]`:
:math:`M = T^T(\sum L^T M_d L)T`, :math:`h = T^T\sum L^T(M_d\kappa + c_d)`,
:math:`G = T^T\sum L^T g_d` (plus the platform's), :math:`\kappa = \omega\times(\omega\times r)
+ \zeta\times r` the drift of :math:`\ddot d`, :math:`\zeta = \dot E_w\dot\theta`;
:math:`J_j = n^T L T`, :math:`(\dot J\dot q)_j = n^T\kappa + l\lVert\dot n\rVert^2`.

Hand-derived rather than algorithmic differentiation of :math:`T, V`, by measurement
(CSE'd SX instructions, packaged URDF): M 1033, h 1321, G 411 here; AD of the summed energy
in :math:`(q, \dot q)` gives 2391, 8158, 403; AD per leg in :math:`d` projected as here 2119,
4613; the chain formulation 2733, 4002, 1361. Every parameter is read from the Pinocchio
model; :func:`closed_form_parameters` checks the assumptions.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from ..core.exceptions import ConfigurationError
from .symbolic_rotations import euler_rotation

#: Absolute tolerance (SI units) of the assumption checks, relative to the quantity's scale.
TOLERANCE = 1e-12
POSE_CHAIN = ("JointModelPX", "JointModelPY", "JointModelPZ", "JointModelRZ", "JointModelRY", "JointModelRX")


@dataclass(frozen=True)
class LegParameters:
    """One U-P leg (SI units): anchors, anchor frame and the constants of :math:`T, V`."""

    base_anchor: np.ndarray      #: a (3,), m, world
    rotation: np.ndarray         #: R_0 (3, 3), the U frame in the world
    platform_anchor: np.ndarray  #: b (3,), m, platform frame
    cross_inertia: float         #: I_x about the first U axis, kg m^2
    cylinder_mass: float         #: m_c, kg
    cylinder_com: float          #: s_c, m from the pivot along the axis
    cylinder_transverse: float   #: I_{t,c} about the centre, kg m^2
    cylinder_axial: float        #: I_{a,c}, kg m^2
    rod_mass: float              #: m_r, kg
    rod_offset: float            #: r_r, m from the top anchor down to the rod's centre
    rod_transverse: float        #: I_{t,r}, kg m^2
    rod_axial: float             #: I_{a,r}, kg m^2


@dataclass(frozen=True)
class MechanismParameters:
    """The platform body (mass kg, lever c m, inertia kg m^2 about it, body frame), legs, gravity (m/s^2)."""

    mass: float
    lever: np.ndarray
    inertia: np.ndarray
    legs: tuple[LegParameters, ...]
    gravity: np.ndarray


def _close(a: Any, b: Any, scale: float = 1.0) -> bool:
    return bool(np.all(np.abs(np.asarray(a, float) - np.asarray(b, float)) <= TOLERANCE * max(1.0, scale)))


def _axisymmetric(inertia: Any, name: str, lever_xy: np.ndarray) -> tuple[float, float]:
    """``(I_t, I_a)`` of a body with centre on the z axis and inertia diag(I_t, I_t, I_a)."""
    Ic = np.asarray(inertia.inertia)
    scale = float(np.abs(Ic).max())
    if not _close(lever_xy, 0.0):
        raise ConfigurationError(f"closed-form leg dynamics: {name}'s centre of mass is off the leg axis by {lever_xy} m")
    if not (_close(Ic - np.diag(np.diag(Ic)), 0.0, scale) and _close(Ic[0, 0], Ic[1, 1], scale)):
        raise ConfigurationError(f"closed-form leg dynamics: {name}'s inertia must be diag(I_t, I_t, I_a) about "
                                 f"the leg axis, got {Ic.tolist()} kg m^2")
    return float(Ic[0, 0]), float(Ic[2, 2])


def _pose_chain_ids(plat: Any) -> list[int]:
    model, ids, jid = plat.model, [], plat.platform_joint_id
    while jid > 0:
        ids.append(jid)
        jid = model.parents[jid]
    return ids[::-1]


def closed_form_parameters(plat: Any) -> MechanismParameters:
    """Read and check the parameters of :mod:`stewart_dyn.model.leg_dynamics` from ``plat.model``.

    Raises
    ------
    ConfigurationError
        If the model breaks an assumption: the pose chain is not PX PY PZ RZ RY RX with
        identity placements and massless links but the last; a leg's joints are not
        RX RY PZ from the base with coincident U axes; a cylinder's or rod's centre is off
        its axis or its inertia is not diag(I_t, I_t, I_a); the cross's centre is off its
        first axis; or the model has other bodies.
    """
    model = plat.model
    pose = _pose_chain_ids(plat)
    if [model.joints[j].shortname() for j in pose] != list(POSE_CHAIN) \
            or any(not model.jointPlacements[j].isIdentity() for j in pose) \
            or any(model.inertias[j].mass != 0.0 or np.any(model.inertias[j].inertia != 0.0) for j in pose[:-1]):
        raise ConfigurationError("closed-form leg dynamics: the pose chain must be PX PY PZ RZ RY RX with identity "
                                 "placements, only its last link carrying mass")
    if model.njoints != 1 + len(pose) + 3 * len(plat.leg_joint_ids):
        raise ConfigurationError(f"closed-form leg dynamics: the model has {model.njoints - 1} joints, expected "
                                 "the pose chain and three per leg")
    legs = []
    for j, ids in enumerate(plat.leg_joint_ids):
        u1, u2, pz = (int(i) for i in ids)
        name = f"leg{j + 1}"
        if [model.joints[i].shortname() for i in (u1, u2, pz)] != ["JointModelRX", "JointModelRY", "JointModelPZ"] \
                or model.parents[u1] != 0 or model.parents[u2] != u1 or model.parents[pz] != u2 \
                or not model.jointPlacements[u2].isIdentity() \
                or not _close(model.jointPlacements[pz].rotation, np.eye(3)):
            raise ConfigurationError(f"closed-form leg dynamics: {name} must be RX RY PZ from the base, the U axes "
                                     "meeting and the prismatic axis along the U frame's z")
        cross, cyl, rod = model.inertias[u1], model.inertias[u2], model.inertias[pz]
        if not _close(cross.lever[1:], 0.0):
            raise ConfigurationError(f"closed-form leg dynamics: {name}_cross's centre {cross.lever} m is off its axis")
        t_pz = np.asarray(model.jointPlacements[pz].translation)
        top = np.asarray(model.frames[int(plat.top_frame_ids[j])].placement.translation)
        rod_com = t_pz + np.asarray(rod.lever)
        if not _close((t_pz + top)[:2], 0.0):
            raise ConfigurationError(f"closed-form leg dynamics: {name}_top is off the leg axis by {(t_pz + top)[:2]} m")
        It_c, Ia_c = _axisymmetric(cyl, f"{name}_cylinder", np.asarray(cyl.lever)[:2])
        It_r, Ia_r = _axisymmetric(rod, f"{name}_rod", rod_com[:2])
        anchor = model.frames[int(plat.anchor_frame_ids[j])]
        if anchor.parentJoint != plat.platform_joint_id:
            raise ConfigurationError(f"closed-form leg dynamics: platform_anchor{j + 1} must be fixed to the platform")
        legs.append(LegParameters(
            base_anchor=np.array(model.jointPlacements[u1].translation),
            rotation=np.array(model.jointPlacements[u1].rotation),
            platform_anchor=np.array(anchor.placement.translation),
            cross_inertia=float(cross.inertia[0, 0] + cross.mass * (cross.lever[1] ** 2 + cross.lever[2] ** 2)),
            cylinder_mass=float(cyl.mass), cylinder_com=float(cyl.lever[2]), cylinder_transverse=It_c,
            cylinder_axial=Ia_c, rod_mass=float(rod.mass), rod_offset=float(top[2] - rod.lever[2]),
            rod_transverse=It_r, rod_axial=Ia_r))
    body = model.inertias[plat.platform_joint_id]
    return MechanismParameters(mass=float(body.mass), lever=np.array(body.lever), inertia=np.array(body.inertia),
                               legs=tuple(legs), gravity=np.array(model.gravity.linear))


def _dm(x: Any) -> ca.DM:
    return ca.sparsify(ca.DM(np.asarray(x, float)))


def _symmetric(entries: dict[tuple[int, int], Any], n: int) -> ca.SX:
    """An ``n x n`` SX matrix from its upper-triangle entries ``{(i, k): value}``, mirrored."""
    S = ca.SX.zeros(n, n)
    for (i, k), value in entries.items():
        S[i, k] = value
        S[k, i] = value
    return S


def _twist_block(M_d: Any, r: Any) -> ca.SX:
    r""":math:`L^T M_d L` (6x6), :math:`L = [I, -[r]_\times]`: the inertia :math:`M_d` of a
    point at :math:`r` from the platform origin in the world twist (upper triangles, mirrored)."""
    Q = M_d @ ca.skew(r).T
    W = ca.skew(r) @ Q
    return _symmetric({**{(i, k): M_d[i, k] for i in range(3) for k in range(i, 3)},
                       **{(i, k + 3): Q[i, k] for i in range(3) for k in range(3)},
                       **{(i + 3, k + 3): W[i, k] for i in range(3) for k in range(i, 3)}}, 6)


def closed_form_terms(par: MechanismParameters, q: ca.SX, qd: ca.SX, axial_mass: Any = 0.0) -> dict[str, ca.SX]:
    r"""The mechanism's terms at pose ``q`` (m, rad) and rate ``qd`` (m/s, rad/s), as SX.

    ``axial_mass`` :math:`m_A` (kg, float or SX) makes ``M`` the matrix
    :math:`M + m_A J^T J` of a mass moving with every leg's length (Eq. 23's :math:`M_A`),
    folded into :math:`M_d`'s :math:`nn^T` coefficient: about 420 instructions fewer than
    forming :math:`J^T J` (``h`` and ``G`` are unchanged: add :math:`m_A J^T\dot J\dot q`
    yourself if needed).

    Returns
    -------
    dict
        ``l`` (6, m), ``J`` (6x6), ``jdot_qd`` (6, m/s^2), ``M`` (6x6, kg, kg m, kg m^2),
        ``h`` (6, :math:`C_P\dot q`, N and N m), ``G`` (6, N and N m), with
        :math:`M\ddot q + h + G = J^T U_P`. ``M``, ``G``, ``J``, ``l`` depend on ``q`` only.
    """
    al, be, ga = q[3], q[4], q[5]
    ald, bed, gad = qd[3], qd[4], qd[5]
    R = euler_rotation(q)
    ey = ca.vertcat(-ca.sin(ga), ca.cos(ga), 0)                 # Rz e_y: the pitch axis
    E_w = ca.horzcat(R[:, 0], ey, ca.DM([0, 0, 1]))             # omega = E_w [alpha, beta, gamma]^dot
    sa, ca_, sb, cb = ca.sin(al), ca.cos(al), ca.sin(be), ca.cos(be)
    E_b = ca.vertcat(ca.horzcat(1, 0, -sb), ca.horzcat(0, ca_, sa * cb), ca.horzcat(0, -sa, ca_ * cb))
    rates = qd[3:]
    omega = E_w @ rates
    zeta = ald * ca.cross(ca.vertcat(-ca.sin(ga) * bed, ca.cos(ga) * bed, gad), R[:, 0]) \
        - gad * bed * ca.vertcat(ca.cos(ga), ca.sin(ga), 0)     # Edot_w thetadot
    pd = qd[:3]
    g = _dm(par.gravity)
    # The platform: a point mass at rho plus its rotation (body frame).
    m = par.mass
    rho = R @ _dm(par.lever)
    M_nu = _twist_block(m * ca.DM.eye(3), rho)
    f_h = m * (ca.cross(omega, ca.cross(omega, rho)) + ca.cross(zeta, rho))
    F_h, T_h = f_h, ca.cross(rho, f_h)
    F_g, T_g = -m * g, -m * ca.cross(rho, g)
    lengths, rows, jdot = [], [], []
    for leg in par.legs:
        r = R @ _dm(leg.platform_anchor)
        d = q[:3] + r - _dm(leg.base_anchor)
        l = ca.norm_2(d)
        n = d / l
        e0 = _dm(leg.rotation[:, 0])
        w0 = ca.dot(e0, n)
        c2 = 1 - w0 * w0
        u = ca.cross(e0, n) / (l * c2)
        rxn = ca.cross(r, n)
        lengths.append(l)
        rows.append(ca.horzcat(n.T, rxn.T @ E_w))
        lr = l - leg.rod_offset
        A = leg.cylinder_mass * leg.cylinder_com ** 2 + leg.cylinder_transverse + leg.rod_transverse \
            + leg.rod_mass * lr * lr
        Ia = leg.cylinder_axial + leg.rod_axial
        K = leg.cross_inertia + Ia * w0 * w0
        alpha = A / (l * l)
        beta = leg.rod_mass - alpha + axial_mass
        bn, Ku = beta * n, K * u
        M_d = _symmetric({(i, k): bn[i] * n[k] + Ku[i] * u[k] + (alpha if i == k else 0)
                          for i in range(3) for k in range(i, 3)}, 3)
        M_nu = M_nu + _twist_block(M_d, r)
        # Velocity terms, with ndot = (dd - ld n)/l folded into the coefficients of n and dd.
        dd = pd + ca.cross(omega, r)
        ld = ca.dot(n, dd)
        nd2 = (ca.dot(dd, dd) - ld * ld) / (l * l)
        th1d = ca.dot(u, dd)
        w0d = (ca.dot(e0, dd) - ld * w0) / l
        kappa = ca.cross(omega, ca.cross(omega, r)) + ca.cross(zeta, r)
        n_kappa = ca.dot(n, kappa)
        jdot.append(n_kappa + l * nd2)
        c_dd = 2 * ld * (leg.rod_mass * lr - A / l) / (l * l)
        spin = Ia * w0 * th1d * th1d / l
        c_n = beta * n_kappa + leg.rod_mass * leg.rod_offset * nd2 - c_dd * ld + spin * w0
        c_u = K * ca.dot(u, kappa) + 2 * th1d * (K * (w0 * w0d / c2 - ld / l) + Ia * w0 * w0d)
        f = alpha * kappa + c_n * n + c_u * u + c_dd * dd - spin * e0
        F_h, T_h = F_h + f, T_h + ca.cross(r, f)
        gn = ca.dot(g, n)
        B = leg.cylinder_mass * leg.cylinder_com + leg.rod_mass * lr
        c_gn, c_g = (B / l - leg.rod_mass) * gn, -B / l
        F_g, T_g = F_g + c_gn * n + c_g * g, T_g + c_gn * rxn + c_g * ca.cross(r, g)
    # M = T^T M_nu T + the platform's rotation (upper triangles, mirrored)
    M_pw = M_nu[:3, 3:] @ E_w
    I_b = _dm(par.inertia)
    rot = E_w.T @ M_nu[3:, 3:] @ E_w + E_b.T @ I_b @ E_b
    M_q = _symmetric({**{(i, k): M_nu[i, k] for i in range(3) for k in range(i, 3)},
                      **{(i, k + 3): M_pw[i, k] for i in range(3) for k in range(3)},
                      **{(i + 3, k + 3): rot[i, k] for i in range(3) for k in range(i, 3)}}, 6)
    omega_b = E_b @ rates
    zeta_b = ca.vertcat(-cb * bed * gad, ald * omega_b[2] - sa * sb * bed * gad,
                        -ald * omega_b[1] - ca_ * sb * bed * gad)
    h = ca.vertcat(F_h, E_w.T @ T_h + E_b.T @ (I_b @ zeta_b + ca.cross(omega_b, I_b @ omega_b)))
    G = ca.vertcat(F_g, E_w.T @ T_g)
    return {"l": ca.vertcat(*lengths), "J": ca.vertcat(*rows), "jdot_qd": ca.vertcat(*jdot),
            "M": M_q, "h": h, "G": G}
