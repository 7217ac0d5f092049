"""Per-call cost of the kinematics and Pinocchio dynamics, against constraintDynamics.

    python benchmarks/dynamics_speed.py

Prints microseconds per call for single states and for a batch of 1000 poses (per pose),
and the ratio to Pinocchio's ``constraintDynamics`` (6 CONTACT_3D loop closures) timed
in the same run on the same states.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np
import pinocchio as pin

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from conftest import random_states  # noqa: E402
from test_dynamics import constrained_tree_acceleration  # noqa: E402,F401

from stewart_dyn import Platform, dynamics  # noqa: E402


def per_call(fn, n: int) -> float:
    fn()
    t0 = time.perf_counter()
    for _ in range(n):
        fn()
    return (time.perf_counter() - t0) / n * 1e6


def constraint_dynamics_setup(plat):
    model = plat.model
    cms = pin.StdVec_RigidConstraintModel()
    for j in range(6):
        top, anc = model.frames[int(plat.top_frame_ids[j])], model.frames[int(plat.anchor_frame_ids[j])]
        cms.append(pin.RigidConstraintModel(pin.ContactType.CONTACT_3D, model, top.parentJoint,
                                            top.placement, anc.parentJoint, anc.placement,
                                            pin.ReferenceFrame.LOCAL))
    cds = pin.StdVec_RigidConstraintData()
    for c in cms:
        cds.append(c.createData())
    data = model.createData()
    pin.initConstraintDynamics(model, data, cms, cds)
    return data, cms, cds


def main() -> None:
    plat = Platform.from_urdf()
    q, qd = random_states(plat, 1000, seed=0)
    f = np.full(6, 400.0)
    l = plat.inverse_kinematics(q)
    data, cms, cds = constraint_dynamics_setup(plat)
    theta = dynamics.tree_configuration(plat, q[0])
    v = dynamics.tree_tangent(plat, q[0]) @ qd[0]
    tau = np.zeros(plat.model.nv)
    tau[plat.leg_v_index[:, 2]] = f
    settings = pin.ProximalSettings(1e-12, 1e-12, 50)
    base = per_call(lambda: pin.constraintDynamics(plat.model, data, theta, v, tau, cms, cds, settings), 2000)
    rows = [
        ("inverse_kinematics", per_call(lambda: plat.inverse_kinematics(q[0]), 5000),
         per_call(lambda: plat.inverse_kinematics(q), 50) / len(q)),
        ("jacobian", per_call(lambda: plat.jacobian(q[0]), 5000),
         per_call(lambda: plat.jacobian(q), 50) / len(q)),
        ("jacobian_dot_times_qd", per_call(lambda: plat.jacobian_dot_times_qd(q[0], qd[0]), 5000),
         per_call(lambda: plat.jacobian_dot_times_qd(q, qd), 50) / len(q)),
        ("forward_kinematics", per_call(lambda: plat.forward_kinematics(l[0]), 500),
         per_call(lambda: plat.forward_kinematics(l), 5) / len(q)),
        ("forward_dynamics", per_call(lambda: plat.forward_dynamics(q[0], qd[0], f), 500),
         per_call(lambda: plat.forward_dynamics(q[:100], qd[:100], f), 3) / 100),
        ("task_space_dynamics", per_call(lambda: plat.task_space_dynamics(q[0], qd[0]), 100),
         per_call(lambda: plat.task_space_dynamics(q[:50], qd[:50]), 2) / 50),
    ]
    print(f"pinocchio constraintDynamics (baseline, C++): {base:9.1f} us/call")
    print(f"{'function':24s} {'single us':>10s} {'batch us/pose':>14s} {'single/baseline':>16s}")
    for name, single, batch in rows:
        print(f"{name:24s} {single:10.1f} {batch:14.2f} {single / base:16.2f}")


if __name__ == "__main__":
    main()
