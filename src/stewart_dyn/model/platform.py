r"""The platform model: the URDF read into Pinocchio, and the data every algorithm needs.

A :class:`Platform` is immutable data (model, anchors, stroke, index maps, home pose);
the algorithms are free functions in :mod:`stewart_dyn.model.kinematics` and
:mod:`stewart_dyn.model.dynamics`, exposed here as methods for convenience (the public API of
docs/design.md). As in Pinocchio, the scratch space of the dynamics is separate from the
model: :meth:`Platform.create_data` gives a caller its own ``pinocchio.Data`` to pass as
``data=``; without one, each thread uses a workspace of its own.

Tree model (URDF): ``base_link`` carries the platform through six joints
``platform_x, platform_y, platform_z, platform_yaw, platform_pitch, platform_roll`` whose
coordinates are the pose :math:`q = [x, y, z, \alpha, \beta, \gamma]` (m, rad) in the order
of Pinocchio's joints, and six U-P legs ``leg{j}_u1`` (about the anchor frame's x),
``leg{j}_u2`` (about y) and ``leg{j}_prismatic`` (along z, zero at mid-stroke). The
spherical joint closing each loop pairs frame ``leg{j}_top`` with ``platform_anchor{j}``.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass, field, fields
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin

from ..core.exceptions import ModelError
from . import fk_native
from .dynamics import forward_dynamics, inverse_dynamics, leg_space_dynamics, task_space_dynamics
from .kinematics import forward_kinematics, inverse_kinematics, jacobian, jacobian_dot_times_qd
from .urdf_check import TRIANGLE_RTOL, URDF_NUMBERS, check_urdf, load_model  # noqa: F401 (re-exported)

if TYPE_CHECKING:
    from .kinematics import FKReport

N_LEGS = 6
#: Platform joints in the order of the pose vector q = [x, y, z, alpha, beta, gamma].
POSE_JOINTS = ("platform_x", "platform_y", "platform_z",
               "platform_roll", "platform_pitch", "platform_yaw")
POSE_JOINT_TYPES = ("JointModelPX", "JointModelPY", "JointModelPZ",
                    "JointModelRX", "JointModelRY", "JointModelRZ")
LEG_JOINT_TYPES = ("JointModelRX", "JointModelRY", "JointModelPZ")


def default_urdf_path() -> Path:
    """Path of the packaged ``stewart_platform.urdf`` (the repository's ``urdf/`` file)."""
    return Path(str(resources.files("stewart_dyn") / "data" / "stewart_platform.urdf"))


def _joint_id(model: pin.Model, path: Path, name: str, kind: str) -> int:
    if not model.existJointName(name):
        raise ModelError(f"{path}: missing joint '{name}' (a 6-UPS platform needs the joints "
                         f"{', '.join(POSE_JOINTS)} and leg{{1..6}}_u1/_u2/_prismatic)")
    jid = model.getJointId(name)
    if model.joints[jid].shortname() != kind:
        raise ModelError(f"{path}: joint '{name}' is {model.joints[jid].shortname()}, expected "
                         f"{kind} (check its type and axis)")
    return jid


def _frame_id(model: pin.Model, path: Path, name: str) -> int:
    if not model.existFrame(name):
        raise ModelError(f"{path}: missing frame (link) '{name}'")
    return model.getFrameId(name)


@dataclass(frozen=True, eq=False)
class Platform:
    """A hydraulic 6-UPS Stewart platform read from a URDF (immutable).

    The attributes cannot be reassigned and the arrays are read-only; a variant is a new
    platform, e.g. ``dataclasses.replace(plat, model=pin.Model(plat.model))``. Treat
    ``model`` as read-only too, once the platform is in use: its per-thread workspaces are
    built from it.

    Attributes
    ----------
    urdf_path : Path
        The URDF the platform was read from.
    model : pinocchio.Model
        The open-tree model (platform pose chain + six U-P legs).
    base_anchors : ndarray (6, 3)
        U-joint centres :math:`a_j` in the base frame (m).
    platform_anchors : ndarray (6, 3)
        Spherical-joint centres :math:`b_j` in the platform frame (m).
    anchor_rotations : ndarray (6, 3, 3)
        Orientation of each U-joint frame in the base frame (its z axis is the leg axis
        when both U angles are zero).
    mid_stroke_lengths : ndarray (6,)
        Leg length at zero prismatic displacement (m).
    stroke : ndarray (6, 2)
        Minimum and maximum leg length (m) from the prismatic joint limits.
    pose_v_index : ndarray (6,) of int
        Pinocchio velocity index of each pose coordinate.
    leg_v_index : ndarray (6, 3) of int
        Pinocchio velocity indices of each leg's u1, u2, prismatic joints.
    platform_joint_id : int
        The joint the platform link hangs on (``platform_roll``).
    leg_joint_ids, top_frame_ids, anchor_frame_ids : ndarray of int
        Leg joints (6, 3), leg-top frames (6,) and platform-anchor frames (6,).
    home_pose : ndarray (6,)
        The mid-stroke pose (all legs at ``mid_stroke_lengths``; m, rad), computed by
        :meth:`from_urdf` before the platform is built.
    """

    urdf_path: Path
    model: pin.Model
    base_anchors: np.ndarray
    platform_anchors: np.ndarray
    anchor_rotations: np.ndarray
    mid_stroke_lengths: np.ndarray
    stroke: np.ndarray
    pose_v_index: np.ndarray
    leg_v_index: np.ndarray
    platform_joint_id: int
    leg_joint_ids: np.ndarray
    top_frame_ids: np.ndarray
    anchor_frame_ids: np.ndarray
    home_pose: np.ndarray
    _workspaces: threading.local = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name, None)
            if f.init and isinstance(value, np.ndarray):
                value = np.array(value)          # a read-only copy, the caller's array stays as is
                value.flags.writeable = False
                object.__setattr__(self, f.name, value)
        object.__setattr__(self, "_workspaces", threading.local())

    def __getstate__(self) -> dict[str, Any]:
        state = dict(self.__dict__)
        state.pop("_workspaces", None)           # per thread: never copied or pickled
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        object.__setattr__(self, "_workspaces", threading.local())

    def create_data(self) -> pin.Data:
        """A fresh Pinocchio workspace of this platform's model (``model.createData()``).

        Pass it as ``data=`` to the dynamics functions to choose the scratch space, e.g.
        one per worker; a workspace must not be used by two threads at once.
        """
        return self.model.createData()

    def thread_data(self) -> pin.Data:
        """The calling thread's own workspace (created at its first use, then reused):
        what the dynamics functions use when ``data`` is not given."""
        data = getattr(self._workspaces, "data", None)
        if data is None:
            data = self._workspaces.data = self.create_data()
        return data

    @classmethod
    def from_urdf(cls, path: str | Path | None = None) -> Platform:
        """Load a platform from a URDF file (default: the packaged one).

        Raises
        ------
        ModelError
            If the file is missing, malformed, or lacks a joint or frame of the 6-UPS
            structure (the message names the file and the missing element).
        """
        path = Path(path) if path is not None else default_urdf_path()
        model = load_model(path)
        pose_ids = [_joint_id(model, path, n, k) for n, k in zip(POSE_JOINTS, POSE_JOINT_TYPES)]
        leg_ids = np.array([[_joint_id(model, path, f"leg{j}_{s}", k)
                             for s, k in zip(("u1", "u2", "prismatic"), LEG_JOINT_TYPES)]
                            for j in range(1, N_LEGS + 1)])
        top_ids = np.array([_frame_id(model, path, f"leg{j}_top") for j in range(1, 7)])
        anchor_ids = np.array([_frame_id(model, path, f"platform_anchor{j}") for j in range(1, 7)])
        platform_joint = model.getJointId("platform_roll")
        a, R0, l_mid, stroke, b = [], [], [], [], []
        for j in range(N_LEGS):
            u1, u2, pz = (int(i) for i in leg_ids[j])
            if model.parents[u2] != u1 or model.parents[pz] != u2:
                raise ModelError(f"{path}: leg{j + 1} joints must form the chain u1 -> u2 -> prismatic")
            if not (model.jointPlacements[u2].isIdentity() and
                    np.allclose(model.jointPlacements[pz].rotation, np.eye(3))):
                raise ModelError(f"{path}: leg{j + 1}: u1 and u2 must share their centre and the "
                                 "prismatic axis must be the U frame's z axis")
            oMu = _world_placement(model, u1)
            top = model.frames[int(top_ids[j])]
            if top.parentJoint != pz:
                raise ModelError(f"{path}: frame leg{j + 1}_top must be attached to leg{j + 1}_rod")
            offset = model.jointPlacements[pz].translation + top.placement.translation
            if not np.allclose(offset[:2], 0.0, atol=1e-12):
                raise ModelError(f"{path}: leg{j + 1}_top must lie on the cylinder axis, offset {offset}")
            anchor = model.frames[int(anchor_ids[j])]
            if anchor.parentJoint != platform_joint:
                raise ModelError(f"{path}: frame platform_anchor{j + 1} must be fixed to link 'platform'")
            a.append(oMu.translation)
            R0.append(oMu.rotation)
            l_mid.append(offset[2])
            lo, hi = model.lowerPositionLimit[model.idx_qs[pz]], model.upperPositionLimit[model.idx_qs[pz]]
            if not (np.isfinite(lo) and np.isfinite(hi) and lo < hi):
                raise ModelError(f"{path}: leg{j + 1}_prismatic needs finite limits lower < upper, got {lo}, {hi}")
            stroke.append(offset[2] + np.array([lo, hi]))
            b.append(anchor.placement.translation)
        if not np.allclose(model.jointPlacements[platform_joint].translation, 0.0):
            raise ModelError(f"{path}: the platform rotation joints must share the platform origin")
        parts = dict(urdf_path=path, model=model, base_anchors=np.array(a),
                     platform_anchors=np.array(b), anchor_rotations=np.array(R0),
                     mid_stroke_lengths=np.array(l_mid), stroke=np.array(stroke),
                     pose_v_index=np.array([model.idx_vs[i] for i in pose_ids]),
                     leg_v_index=np.array([[model.idx_vs[int(i)] for i in row] for row in leg_ids]),
                     platform_joint_id=int(platform_joint),
                     leg_joint_ids=leg_ids, top_frame_ids=top_ids, anchor_frame_ids=anchor_ids)
        z0 = 0.5 * (model.lowerPositionLimit[model.idx_qs[pose_ids[2]]]
                    + model.upperPositionLimit[model.idx_qs[pose_ids[2]]])
        start = np.array([0, 0, z0, 0, 0, 0.0])
        draft = cls(**parts, home_pose=start)    # its geometry is all forward kinematics reads
        home = forward_kinematics(draft, draft.mid_stroke_lengths, q0=start)
        return cls(**parts, home_pose=home)

    # Public API (docs/design.md): thin delegates to the free functions.
    def inverse_kinematics(self, q: np.ndarray, *, check: bool = True) -> np.ndarray:
        """Leg lengths ``l`` (m) of pose(s) ``q``; see :func:`kinematics.inverse_kinematics`.

        By default (``check=True``) a leg outside its stroke raises
        :class:`~stewart_dyn.core.exceptions.WorkspaceError` naming the leg, its length and the
        stroke; ``check=False`` returns the lengths of any pose.
        """
        return inverse_kinematics(self, q, check=check)

    def forward_kinematics(self, l: np.ndarray, *, q0: np.ndarray | None = None,
                           tol: float | None = None, max_iterations: int | None = None,
                           singular_condition: float | None = None) -> np.ndarray:
        """Pose(s) (m, rad) with leg lengths ``l`` (m); see :func:`kinematics.forward_kinematics`.

        One pose (``l`` and ``q0`` of shape (6,)) runs the compiled C solver
        (:mod:`stewart_dyn.model.fk_native`; 8-21 us a call, ``benchmarks/single_pose_fk.py``),
        a batch the numpy solver; the results and exceptions are those of
        :func:`kinematics.forward_kinematics`.
        """
        return fk_native.forward_kinematics(self, l, q0=q0, tol=tol, max_iterations=max_iterations,
                                            singular_condition=singular_condition)

    def forward_kinematics_report(self, l: np.ndarray, *, q0: np.ndarray | None = None,
                                  tol: float | None = None, max_iterations: int | None = None,
                                  singular_condition: float | None = None) -> FKReport:
        """Pose(s), iterations and residuals (m); see :func:`kinematics.forward_kinematics_report`
        (one pose by the compiled solver, as :meth:`forward_kinematics`)."""
        return fk_native.forward_kinematics_report(self, l, q0=q0, tol=tol, max_iterations=max_iterations,
                                                   singular_condition=singular_condition)

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """Platform Jacobian ``J = dl/dq`` (6, 6); see :func:`kinematics.jacobian`."""
        return jacobian(self, q)

    def jacobian_dot_times_qd(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """Velocity-product term ``Jdot qd`` (m/s^2); see :func:`kinematics.jacobian_dot_times_qd`."""
        return jacobian_dot_times_qd(self, q, qd)

    def task_space_dynamics(self, q: np.ndarray, qd: np.ndarray, *,
                            data: pin.Data | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Eq. 21 ``(M, C, G)``; see :func:`dynamics.task_space_dynamics`."""
        return task_space_dynamics(self, q, qd, data=data)

    def leg_space_dynamics(self, q: np.ndarray, qd: np.ndarray, *,
                           data: pin.Data | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Eq. 22 ``(Mt, Ct, Gt)``; see :func:`dynamics.leg_space_dynamics`."""
        return leg_space_dynamics(self, q, qd, data=data)

    def forward_dynamics(self, q: np.ndarray, qd: np.ndarray, leg_forces: np.ndarray, *,
                         data: pin.Data | None = None) -> np.ndarray:
        """Pose acceleration ``qdd`` (m/s^2, rad/s^2); see :func:`dynamics.forward_dynamics`."""
        return forward_dynamics(self, q, qd, leg_forces, data=data)

    def inverse_dynamics(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, *,
                         data: pin.Data | None = None) -> np.ndarray:
        """Leg forces ``U_P`` (N); see :func:`dynamics.inverse_dynamics`."""
        return inverse_dynamics(self, q, qd, qdd, data=data)


def _world_placement(model: pin.Model, joint_id: int) -> pin.SE3:
    """Placement of a joint frame in the world at the zero configuration."""
    M = pin.SE3.Identity()
    while joint_id > 0:
        M = model.jointPlacements[joint_id] * M
        joint_id = model.parents[joint_id]
    return M
