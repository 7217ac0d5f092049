r"""The platform model: the URDF read into Pinocchio, and the data every algorithm needs.

A :class:`Platform` is data (model, anchors, stroke, index maps); the algorithms are
free functions in :mod:`stewart_dyn.kinematics` and :mod:`stewart_dyn.dynamics`, exposed
here as methods for convenience (the public API of docs/design.md).

Tree model (URDF): ``base_link`` carries the platform through six joints
``platform_x, platform_y, platform_z, platform_yaw, platform_pitch, platform_roll`` whose
coordinates are the pose :math:`q = [x, y, z, \alpha, \beta, \gamma]` (m, rad) in the order
of Pinocchio's joints, and six U-P legs ``leg{j}_u1`` (about the anchor frame's x),
``leg{j}_u2`` (about y) and ``leg{j}_prismatic`` (along z, zero at mid-stroke). The
spherical joint closing each loop pairs frame ``leg{j}_top`` with ``platform_anchor{j}``.
"""

from __future__ import annotations

import os
import re
import sys
import tempfile
import xml.etree.ElementTree as ET
from contextlib import contextmanager
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Iterator

import numpy as np
import pinocchio as pin

from .exceptions import ModelError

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


# -- URDF validation (before Pinocchio, which drops or changes bad values silently) ----
#: Numeric attributes checked in links, joints and materials: element -> {attribute: count}.
URDF_NUMBERS = {
    "origin": {"xyz": 3, "rpy": 3}, "mass": {"value": 1},
    "inertia": {k: 1 for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")},
    "axis": {"xyz": 3}, "limit": {"lower": 1, "upper": 1, "effort": 1, "velocity": 1},
    "dynamics": {"damping": 1, "friction": 1}, "mimic": {"multiplier": 1, "offset": 1},
    "calibration": {"rising": 1, "falling": 1},
    "safety_controller": {k: 1 for k in ("soft_lower_limit", "soft_upper_limit", "k_position", "k_velocity")},
    "box": {"size": 3}, "cylinder": {"radius": 1, "length": 1}, "sphere": {"radius": 1},
    "mesh": {"scale": 3}, "color": {"rgba": 4},
}
#: Attributes that must be positive (geometry sizes, m; mass, kg).
_POSITIVE = {("box", "size"), ("cylinder", "radius"), ("cylinder", "length"), ("sphere", "radius"),
             ("mass", "value")}
_NONZERO = {("axis", "xyz"), ("mesh", "scale")}
_NUMBER = re.compile(r"[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?$")
_NOT_FINITE = re.compile(r"[+-]?(nan|inf|infinity)$", re.IGNORECASE)
#: Relative slack of the triangle inequality of principal moments (rounded URDF values).
TRIANGLE_RTOL = 1e-9


def _numbers(path: Path, owner: str, elem: ET.Element, attr: str, count: int) -> list[float]:
    """The ``count`` finite numbers of attribute ``attr`` of ``elem``."""
    raw = elem.get(attr, "")
    where = f'{path}: {owner}: <{elem.tag} {attr}="{raw}">'
    tokens = raw.split()
    if len(tokens) != count:
        raise ModelError(f"{where} must hold {count} number{'s' * (count > 1)}, has {len(tokens)}")
    for tok in tokens:
        if _NOT_FINITE.match(tok):
            raise ModelError(f"{where}: {tok} is not a finite number")
        if not _NUMBER.match(tok):
            raise ModelError(f"{where}: {tok!r} is not a number")
    values = [float(tok) for tok in tokens]
    if not all(np.isfinite(values)):
        raise ModelError(f"{where}: overflows to infinity")
    if (elem.tag, attr) in _POSITIVE and min(values) <= 0.0:
        raise ModelError(f"{where} must be positive")
    if (elem.tag, attr) in _NONZERO and not any(values):
        raise ModelError(f"{where} must not be zero")
    return values


def _check_numbers(path: Path, owner: str, top: ET.Element) -> None:
    """Every numeric attribute below ``top`` parses as the right count of finite numbers."""
    for elem in top.iter():
        for attr, count in URDF_NUMBERS.get(elem.tag, {}).items():
            if attr in elem.attrib:
                _numbers(path, owner, elem, attr, count)


def _check_inertial(path: Path, owner: str, inertial: ET.Element) -> None:
    """Positive mass; symmetric positive definite inertia whose principal moments satisfy
    the triangle inequality (kg, kg m^2)."""
    mass, inertia = inertial.find("mass"), inertial.find("inertia")
    if mass is None or inertia is None:
        raise ModelError(f"{path}: {owner}: <inertial> needs a <mass> and an <inertia> element")
    _numbers(path, owner, mass, "value", 1)
    i = {k: _numbers(path, owner, inertia, k, 1)[0] for k in URDF_NUMBERS["inertia"]}
    matrix = np.array([[i["ixx"], i["ixy"], i["ixz"]], [i["ixy"], i["iyy"], i["iyz"]],
                       [i["ixz"], i["iyz"], i["izz"]]])
    moments = np.linalg.eigvalsh(matrix)
    text = ", ".join(f"{k}={v:g}" for k, v in i.items())
    if moments[0] <= 0.0:
        raise ModelError(f"{path}: {owner}: inertia ({text}) kg m^2 is not positive definite "
                         f"(principal moments {np.array2string(moments, precision=6)})")
    if moments[0] + moments[1] < moments[2] - TRIANGLE_RTOL * moments.sum():
        raise ModelError(f"{path}: {owner}: inertia ({text}) kg m^2 violates the triangle inequality: "
                         f"principal moments {moments[0]:.6g} + {moments[1]:.6g} < {moments[2]:.6g} "
                         "(no rigid body has it)")


def check_urdf(path: Path, text: str | bytes) -> None:
    """Check the physics of a URDF before Pinocchio reads it.

    Every numeric attribute of links, joints and materials must be the right count of
    finite numbers (urdfdom only prints a warning and drops the element); every
    ``<inertial>`` needs a positive mass (kg) and a symmetric positive definite inertia
    (kg m^2) whose principal moments satisfy the triangle inequality; geometry sizes (m)
    must be positive.

    Raises
    ------
    ModelError
        Naming the file, the link or joint, the attribute and its value.
    """
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise ModelError(f"{path}: could not be parsed as URDF: not well-formed XML: {exc}") from None
    if root.tag != "robot":
        raise ModelError(f"{path}: not a URDF robot description (root element <{root.tag}>)")
    for top in root:
        if top.tag in ("link", "joint", "material"):
            owner = f"{top.tag} '{top.get('name')}'"
            _check_numbers(path, owner, top)
            if top.tag == "link":
                for inertial in top.findall("inertial"):
                    _check_inertial(path, owner, inertial)


@contextmanager
def _stderr_lines() -> Iterator[list[str]]:
    """Capture what C++ code writes to file descriptor 2 in the block; the yielded list
    holds its lines once the block has exited."""
    sys.stderr.flush()
    saved = os.dup(2)
    lines: list[str] = []
    with tempfile.TemporaryFile() as tmp:
        os.dup2(tmp.fileno(), 2)
        try:
            yield lines
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            tmp.seek(0)
            lines.extend(tmp.read().decode("utf-8", "replace").splitlines())


def _load_model(path: Path) -> pin.Model:
    if not path.is_file():
        raise ModelError(f"URDF file not found: {path}")
    text = path.read_text(errors="replace")
    if "<robot" not in text or "</robot>" not in text:
        raise ModelError(f"{path}: not a URDF robot description (no <robot> element)")
    check_urdf(path, path.read_bytes())
    printed: list[str] = []
    try:
        with _stderr_lines() as printed:
            model = pin.buildModelFromUrdf(str(path))
    except Exception as exc:  # pinocchio raises ValueError / RuntimeError / its own
        raise ModelError(f"{path}: could not be parsed as URDF: {exc}"
                         f"{_parser_reports(printed)}") from exc
    reports = _parser_reports(printed)
    if reports:
        raise ModelError(f"{path}: the URDF parser reported{reports}")
    return model


def _parser_reports(lines: list[str]) -> str:
    """urdfdom's (console_bridge) errors and warnings as ``": msg; msg"`` ("" if none);
    other captured output is passed on to stderr."""
    reports = [ln.split(":", 1)[1].strip() for ln in lines if ln.startswith(("Error:", "Warning:"))]
    other = [ln for ln in lines if not ln.startswith(("Error:", "Warning:", "         at line"))]
    if other:
        print("\n".join(other), file=sys.stderr)
    return (": " + "; ".join(reports)) if reports else ""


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


@dataclass(eq=False)
class Platform:
    """A hydraulic 6-UPS Stewart platform read from a URDF.

    Attributes
    ----------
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
    home_pose : ndarray (6,)
        The mid-stroke pose (all legs at ``mid_stroke_lengths``).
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
    home_pose: np.ndarray = field(default_factory=lambda: np.zeros(6))
    data: pin.Data = field(init=False, repr=False)

    def __post_init__(self) -> None:
        self.data = self.model.createData()

    @classmethod
    def from_urdf(cls, path: str | Path | None = None) -> "Platform":
        """Load a platform from a URDF file (default: the packaged one).

        Raises
        ------
        ModelError
            If the file is missing, malformed, or lacks a joint or frame of the 6-UPS
            structure (the message names the file and the missing element).
        """
        path = Path(path) if path is not None else default_urdf_path()
        model = _load_model(path)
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
        plat = cls(urdf_path=path, model=model, base_anchors=np.array(a),
                   platform_anchors=np.array(b), anchor_rotations=np.array(R0),
                   mid_stroke_lengths=np.array(l_mid), stroke=np.array(stroke),
                   pose_v_index=np.array([model.idx_vs[i] for i in pose_ids]),
                   leg_v_index=np.array([[model.idx_vs[int(i)] for i in row] for row in leg_ids]),
                   platform_joint_id=int(platform_joint),
                   leg_joint_ids=leg_ids, top_frame_ids=top_ids, anchor_frame_ids=anchor_ids)
        from .kinematics import forward_kinematics
        z0 = 0.5 * (model.lowerPositionLimit[model.idx_qs[pose_ids[2]]]
                    + model.upperPositionLimit[model.idx_qs[pose_ids[2]]])
        plat.home_pose = forward_kinematics(plat, plat.mid_stroke_lengths,
                                            q0=np.array([0, 0, z0, 0, 0, 0.0]))
        return plat

    # Public API (docs/design.md): thin delegates to the free functions.
    def inverse_kinematics(self, q: np.ndarray, check: bool = True) -> np.ndarray:
        """Leg lengths ``l`` (m) of pose(s) ``q``; see :func:`kinematics.inverse_kinematics`.

        By default (``check=True``) a leg outside its stroke raises
        :class:`~stewart_dyn.exceptions.WorkspaceError` naming the leg, its length and the
        stroke; ``check=False`` returns the lengths of any pose.
        """
        from .kinematics import inverse_kinematics
        return inverse_kinematics(self, q, check=check)

    def forward_kinematics(self, l: np.ndarray, q0: np.ndarray | None = None) -> np.ndarray:
        """Pose(s) with leg lengths ``l``; see :func:`kinematics.forward_kinematics`."""
        from .kinematics import forward_kinematics
        return forward_kinematics(self, l, q0)

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """Platform Jacobian ``J = dl/dq`` (6, 6); see :func:`kinematics.jacobian`."""
        from .kinematics import jacobian
        return jacobian(self, q)

    def jacobian_dot_times_qd(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """Velocity-product term ``Jdot qd`` (m/s^2); see :func:`kinematics.jacobian_dot_times_qd`."""
        from .kinematics import jacobian_dot_times_qd
        return jacobian_dot_times_qd(self, q, qd)

    def task_space_dynamics(self, q: np.ndarray, qd: np.ndarray):
        """Eq. 21 ``(M, C, G)``; see :func:`dynamics.task_space_dynamics`."""
        from .dynamics import task_space_dynamics
        return task_space_dynamics(self, q, qd)

    def leg_space_dynamics(self, q: np.ndarray, qd: np.ndarray):
        """Eq. 22 ``(Mt, Ct, Gt)``; see :func:`dynamics.leg_space_dynamics`."""
        from .dynamics import leg_space_dynamics
        return leg_space_dynamics(self, q, qd)

    def forward_dynamics(self, q: np.ndarray, qd: np.ndarray, leg_forces: np.ndarray) -> np.ndarray:
        """Pose acceleration ``qdd``; see :func:`dynamics.forward_dynamics`."""
        from .dynamics import forward_dynamics
        return forward_dynamics(self, q, qd, leg_forces)

    def inverse_dynamics(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
        """Leg forces ``U_P`` (N); see :func:`dynamics.inverse_dynamics`."""
        from .dynamics import inverse_dynamics
        return inverse_dynamics(self, q, qd, qdd)


def _world_placement(model: pin.Model, joint_id: int) -> pin.SE3:
    """Placement of a joint frame in the world at the zero configuration."""
    M = pin.SE3.Identity()
    while joint_id > 0:
        M = model.jointPlacements[joint_id] * M
        joint_id = model.parents[joint_id]
    return M
