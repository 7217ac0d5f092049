"""Closed-chain dynamics (Eqs. 21-22) against Pinocchio's constrained dynamics and physics."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from conftest import random_states
from stewart_dyn.model import dynamics as dyn


def constrained_tree_acceleration(plat, q, qd, leg_forces):
    """Reference: Pinocchio's constraintDynamics with one CONTACT_3D per spherical joint."""
    model = plat.model
    constraints = pin.StdVec_RigidConstraintModel()
    for j in range(6):
        top = model.frames[int(plat.top_frame_ids[j])]
        anchor = model.frames[int(plat.anchor_frame_ids[j])]
        constraints.append(pin.RigidConstraintModel(
            pin.ContactType.CONTACT_3D, model, top.parentJoint, top.placement,
            anchor.parentJoint, anchor.placement, pin.ReferenceFrame.LOCAL))
    datas = pin.StdVec_RigidConstraintData()
    for c in constraints:
        datas.append(c.createData())
    data = model.createData()
    pin.initConstraintDynamics(model, data, constraints, datas)
    theta = dyn.tree_configuration(plat, q)
    v = dyn.tree_tangent(plat, q) @ qd
    tau = np.zeros(model.nv)
    tau[plat.leg_v_index[:, 2]] = leg_forces
    settings = pin.ProximalSettings(1e-14, 1e-12, 50)
    ddq = pin.constraintDynamics(model, data, theta, v, tau, constraints, datas, settings)
    return ddq


def test_forward_dynamics_matches_pinocchio_constraint_dynamics(platform):
    q, qd = random_states(platform, 40, seed=11)
    forces = np.random.default_rng(12).normal(500.0, 2000.0, size=(40, 6))
    qdd = platform.forward_dynamics(q, qd, forces)
    for k in range(len(q)):
        ref = constrained_tree_acceleration(platform, q[k], qd[k], forces[k])
        ref_pose = ref[platform.pose_v_index]
        rel = np.linalg.norm(qdd[k] - ref_pose) / np.linalg.norm(ref_pose)
        assert rel < 1e-8, (k, rel)
        # the leg joints of the reference follow the closure: S qdd + Sdot qd
        S = dyn.tree_tangent(platform, q[k])
        theta = dyn.tree_configuration(platform, q[k])
        legs = S @ qdd[k] + dyn._leg_drift(platform, theta, S @ qd[k])
        np.testing.assert_allclose(legs, ref, atol=1e-8 * np.abs(ref).max())


def test_inverse_dynamics_inverts_forward_dynamics(platform):
    q, qd = random_states(platform, 10, seed=13)
    qdd = np.random.default_rng(14).normal(size=(10, 6))
    forces = platform.inverse_dynamics(q, qd, qdd)
    np.testing.assert_allclose(platform.forward_dynamics(q, qd, forces), qdd, atol=1e-9)


def test_mass_matrix_symmetric_positive_definite(platform):
    q, qd = random_states(platform, 20, seed=15)
    M, _, _ = platform.task_space_dynamics(q, qd)
    np.testing.assert_allclose(M, np.swapaxes(M, -1, -2), atol=1e-12)
    assert np.all(np.linalg.eigvalsh(M) > 0.0)


def test_coriolis_matrix_consistent_and_passive(platform):
    """C qd equals the bias of the fast path; Mdot - 2C is skew-symmetric."""
    eps = 1e-6
    q, qd = random_states(platform, 8, seed=16)
    for qi, qdi in zip(q, qd):
        M, C, G = platform.task_space_dynamics(qi, qdi)
        _, Cqd, G2 = dyn._task_space_bias(platform, qi, qdi)
        np.testing.assert_allclose(C @ qdi, Cqd, atol=1e-9 * (1 + np.abs(Cqd).max()))
        np.testing.assert_allclose(G, G2, atol=1e-12)
        Mp, _, _ = platform.task_space_dynamics(qi + eps * qdi, qdi)
        Mm, _, _ = platform.task_space_dynamics(qi - eps * qdi, qdi)
        N = (Mp - Mm) / (2 * eps) - 2 * C
        assert np.abs(N + N.T).max() < 1e-6 * np.abs(M).max()


def test_static_forces_hold_home_pose(platform):
    """U_P = J^-T G holds the home pose: zero acceleration; and it equals Eq. 22's G~."""
    home = platform.home_pose
    zero = np.zeros(6)
    _, _, G = platform.task_space_dynamics(home, zero)
    J = platform.jacobian(home)
    hold = np.linalg.solve(J.T, G)
    np.testing.assert_allclose(platform.inverse_dynamics(home, zero, zero), hold, rtol=1e-12)
    np.testing.assert_allclose(platform.forward_dynamics(home, zero, hold), 0.0, atol=1e-10)
    _, _, Gt = platform.leg_space_dynamics(home, zero)
    np.testing.assert_allclose(Gt, hold, rtol=1e-12)
    # total weight of the moving parts: platform + payload + rods + half of the legs' share
    weight = G[2]
    masses = [i.mass for i in platform.model.inertias]
    assert 0 < weight < 9.81 * sum(masses)


def test_leg_space_dynamics_matches_task_space(platform):
    """Eq. 22 applied to ldd = J qdd + Jdot qd gives the same leg forces as Eq. 21."""
    q, qd = random_states(platform, 6, seed=17)
    qdd = np.random.default_rng(18).normal(size=(6, 6))
    for qi, qdi, qddi in zip(q, qd, qdd):
        Mt, Ct, Gt = platform.leg_space_dynamics(qi, qdi)
        J = platform.jacobian(qi)
        ld, ldd = J @ qdi, J @ qddi + platform.jacobian_dot_times_qd(qi, qdi)
        np.testing.assert_allclose(Mt @ ldd + Ct @ ld + Gt, platform.inverse_dynamics(qi, qdi, qddi),
                                   rtol=1e-9, atol=1e-9)


def _rk4(f, x, dt):
    k1 = f(x)
    k2 = f(x + 0.5 * dt * k1)
    k3 = f(x + 0.5 * dt * k2)
    k4 = f(x + dt * k3)
    return x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


@pytest.mark.parametrize("gravity", [True, False])
def test_energy_conserved_in_passive_motion(platform, gravity):
    """Passive motion, no damping, fixed-step RK4 (1 ms) over 2 s: energy to 1e-8.

    With gravity on, the legs act as ideal springs about the static holding force
    (a conservative force with potential 1/2 k (l - l0)^2 - U0 (l - l0)) so that the
    platform oscillates inside the workspace; with gravity off no leg force acts at all.
    """
    import dataclasses
    plat = dataclasses.replace(platform, model=pin.Model(platform.model))
    if not gravity:
        plat.model.gravity.linear[:] = 0.0
    home, zero = plat.home_pose, np.zeros(6)
    l0 = plat.inverse_kinematics(home)
    u0 = plat.inverse_dynamics(home, zero, zero) if gravity else zero
    k = 1.0e4 if gravity else 0.0  # N/m

    def forces(q):
        return u0 - k * (plat.inverse_kinematics(q) - l0)

    def energy(x):
        kin_e, pot = dyn.mechanical_energy(plat, x[:6], x[6:])
        dl = plat.inverse_kinematics(x[:6]) - l0
        return kin_e + pot + np.sum(0.5 * k * dl**2 - u0 * dl)

    def f(x):
        return np.concatenate([x[6:], plat.forward_dynamics(x[:6], x[6:], forces(x[:6]))])

    x = np.concatenate([home + [0.01, -0.01, 0.02, 0.02, -0.01, 0.03],
                        np.array([0.05, 0.02, -0.04, 0.1, -0.05, 0.08]) * (1.0 if gravity else 0.5)])
    e0, dt = energy(x), 1e-3
    scale = abs(e0) + dyn.mechanical_energy(plat, x[:6], x[6:])[0]
    drift = 0.0
    for _ in range(int(2.0 / dt)):
        x = _rk4(f, x, dt)
        drift = max(drift, abs(energy(x) - e0))
    assert np.all(np.abs(plat.inverse_kinematics(x[:6]) - l0) < 0.2)   # stayed in the workspace
    print(f"gravity={gravity}: max relative energy drift {drift / scale:.2e} over 2 s")
    assert drift / scale < 1e-8
