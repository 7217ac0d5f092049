r"""Export the platform as MJCF for MuJoCo users (``stewart-dyn export-mjcf``).

The tree is the URDF's: the platform as a free body (MuJoCo ``freejoint``: world-frame
linear, body-frame angular velocity), each leg as hinge (U-joint x) -> hinge (U-joint y)
-> slide (cylinder) bodies with the URDF's masses and inertias. The spherical joints
that URDF cannot express become ``connect`` equality constraints between each rod end
and its platform anchor, made stiff (``solref``) and nearly hard (``solimp`` close to 1)
so that MuJoCo's soft-constraint regularization changes the accelerations by well below
1 %. Each cylinder is a ``motor`` on its slide joint: ``ctrl`` is the leg force U_P (N).
The home pose is the model's ``qpos0``, where every loop is closed. The slide joints are
``limited="true"`` with the URDF's stroke range (leg length relative to mid-stroke, m), so
MuJoCo enforces the stroke by a joint-limit constraint with the stiffness of the loop
closures (``solreflimit``, ``solimplimit``: a leg driven into its end stop overshoots by
millimetres on impact, then rests within a micrometre of it); the U-joint hinges are not
limited. Values within :data:`ZERO_TOL` of zero are written as ``0``.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pinocchio as pin

from ..core import validate
from ..core.atomic import atomic_write_text
from ..core.exceptions import InputError
from .dynamics import tree_configuration, tree_tangent
from .limits import MAX_TIMESTEP
from .rotations import euler_rate_matrix, euler_rate_matrix_dot, rotation_matrix

SOLREF = "0.002 1"
SOLIMP = "0.9999 0.9999 0.001 0.5 2"


#: Values this close to zero are written as 0 (round-off such as -3.98e-14 m).
ZERO_TOL = 1e-12


def _num(x: float) -> str:
    """``x`` with 12 significant digits; ``0`` when ``|x| < ZERO_TOL`` (no ``-0``)."""
    x = float(x)
    return "0" if abs(x) < ZERO_TOL else f"{x:.12g}"


def _fmt(v) -> str:
    return " ".join(_num(x) for x in np.ravel(v))


def _quat(R: np.ndarray) -> str:
    q = pin.Quaternion(R)
    return _fmt([q.w, q.x, q.y, q.z])


def _inertial(parent: ET.Element, inertia: pin.Inertia) -> None:
    I = inertia.inertia
    ET.SubElement(parent, "inertial", pos=_fmt(inertia.lever), mass=_num(inertia.mass),
                  fullinertia=_fmt([I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2]]))


_MJ_JOINT = {"R": "hinge", "P": "slide"}
_AXIS = {"X": "1 0 0", "Y": "0 1 0", "Z": "0 0 1"}
#: MuJoCo's integrators (``<option integrator=...>``).
INTEGRATORS = ("Euler", "RK4", "implicit", "implicitfast")


def mjcf_string(plat, timestep: float = 1e-3, integrator: str = "RK4") -> str:
    """The MJCF document of the platform (see the module docstring): ``timestep`` (s) in
    (0, :data:`MAX_TIMESTEP`], ``integrator`` one of :data:`INTEGRATORS`; else InputError."""
    timestep = validate.positive(timestep, "MJCF timestep", "s", high=MAX_TIMESTEP)
    if integrator not in INTEGRATORS:
        raise InputError(f"MJCF integrator = {integrator!r}; allowed: {list(INTEGRATORS)}")
    model = plat.model
    root = ET.Element("mujoco", model="stewart_platform")
    ET.SubElement(root, "compiler", angle="radian", autolimits="true")
    opt = ET.SubElement(root, "option", timestep=f"{timestep}", integrator=integrator,
                        gravity=_fmt(model.gravity.linear), solver="Newton", iterations="100",
                        tolerance="1e-12", cone="pyramidal")
    ET.SubElement(opt, "flag", contact="disable")   # joint limits stay active (flag "limit")
    world = ET.SubElement(root, "worldbody")
    home = plat.home_pose
    platform = ET.SubElement(world, "body", name="platform", pos=_fmt(home[:3]))
    ET.SubElement(platform, "freejoint", name="platform_free")
    _inertial(platform, model.inertias[plat.platform_joint_id])
    ET.SubElement(platform, "geom", type="cylinder", size="0.7 0.03", pos="0 0 0.04",
                  rgba="0.75 0.75 0.8 1", mass="0")
    for j in range(6):
        ET.SubElement(platform, "site", name=f"platform_anchor{j + 1}", pos=_fmt(plat.platform_anchors[j]))
    theta0 = tree_configuration(plat, home)
    equality = ET.SubElement(root, "equality")
    actuators = ET.SubElement(root, "actuator")
    for j in range(6):
        parent = world
        for k, jid in enumerate(int(i) for i in plat.leg_joint_ids[j]):
            M = model.jointPlacements[jid]
            short = model.joints[jid].shortname()
            body = ET.SubElement(parent, "body", name=f"leg{j + 1}_{('cross', 'cylinder', 'rod')[k]}",
                                 pos=_fmt(M.translation), quat=_quat(M.rotation))
            name = model.names[jid]
            lo, hi = model.lowerPositionLimit[model.idx_qs[jid]], model.upperPositionLimit[model.idx_qs[jid]]
            kind = _MJ_JOINT[short[-2]]
            # the cylinder stroke is enforced (a joint limit as stiff as the loop closures);
            # the U-joints are free
            limit = (dict(limited="true", solreflimit=SOLREF, solimplimit=SOLIMP) if kind == "slide"
                     else dict(limited="false"))
            attrs: dict[str, str] = dict(name=name, type=kind, axis=_AXIS[short[-1]], range=_fmt([lo, hi]),
                                         ref=_num(theta0[model.idx_qs[jid]]), **limit)
            ET.SubElement(body, "joint", attrs)
            _inertial(body, model.inertias[jid])
            parent = body
        ET.SubElement(parent, "geom", type="capsule", fromto="0 0 0 0 0 -0.7", size="0.018", mass="0")
        ET.SubElement(equality, "connect", name=f"leg{j + 1}_spherical", body1=f"leg{j + 1}_rod",
                      body2="platform", anchor="0 0 0", solref=SOLREF, solimp=SOLIMP)
        ET.SubElement(actuators, "motor", name=f"leg{j + 1}_force", joint=f"leg{j + 1}_prismatic",
                      gear="1", ctrllimited="false")
    ET.indent(root)
    return ET.tostring(root, encoding="unicode")


def export_mjcf(plat, path: str | Path, **kw) -> Path:
    """Write :func:`mjcf_string` to ``path`` (parent folders created)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    return atomic_write_text(path, mjcf_string(plat, **kw))


def mujoco_state(plat, mj_model, q: np.ndarray, qd: np.ndarray):
    """MuJoCo ``(qpos, qvel)`` of the closed-chain state ``(q, qd)`` (one state)."""
    theta, S = tree_configuration(plat, q), tree_tangent(plat, q)
    v = S @ qd
    R = rotation_matrix(q)
    quat = pin.Quaternion(R)
    qpos = np.zeros(mj_model.nq)
    qvel = np.zeros(mj_model.nv)
    qpos[:7] = [*q[:3], quat.w, quat.x, quat.y, quat.z]
    qvel[:3] = qd[:3]
    qvel[3:6] = R.T @ euler_rate_matrix(q) @ qd[3:]
    for j in range(6):
        for jid in (int(i) for i in plat.leg_joint_ids[j]):
            mj = mj_model.joint(plat.model.names[jid])
            qpos[mj.qposadr[0]] = theta[plat.model.idx_qs[jid]]
            qvel[mj.dofadr[0]] = v[plat.model.idx_vs[jid]]
    return qpos, qvel


def pose_acceleration_from_mujoco(plat, q, qd, qacc_free: np.ndarray) -> np.ndarray:
    r"""Our :math:`\ddot q` from MuJoCo's free-joint acceleration (world linear, body angular).

    :math:`\dot\omega_b = R^T\dot\omega`, :math:`\dot\omega = E\ddot\theta + \dot E\dot\theta`
    :math:`\Rightarrow \ddot\theta = E^{-1}(R\dot\omega_b - \dot E\dot\theta)`.
    """
    R, E, Ed = rotation_matrix(q), euler_rate_matrix(q), euler_rate_matrix_dot(q, qd)
    ang = np.linalg.solve(E, R @ qacc_free[3:6] - Ed @ qd[3:])
    return np.concatenate([qacc_free[:3], ang])
