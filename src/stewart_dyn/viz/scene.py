r"""The platform as a meshcat scene: the URDF's visual geometry placed by Pinocchio.

The shapes and colours come from the URDF's ``<visual>`` elements, read by Pinocchio's
``buildGeomFromUrdf(model, path, GeometryType.VISUAL)``: boxes, cylinders, spheres and
STL/OBJ/DAE meshes. Their placements for a pose :math:`q` come from forward kinematics
on the closed-loop tree configuration :math:`\theta = [q; \phi(q)]` of
:func:`stewart_dyn.model.dynamics.tree_configuration`.

Scene layout (below the visualizer's root ``/meshcat``)::

    /stewart_platform/<geometry name>          transform = Pinocchio's oMg (world placement)
    /stewart_platform/<geometry name>/shape    fixed shape transform + meshcat object

Geometry names are Pinocchio's, ``<link>_<k>`` (``base_link_0``, ``leg3_rod_0``, ...).
The ``shape`` transform absorbs the convention differences: three.js cylinders run along
their y axis, URDF (coal) cylinders along z; meshes carry their URDF scale.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import meshcat
import meshcat.geometry as mg
import numpy as np
import pinocchio as pin
from meshcat.animation import Animation, AnimationClip, AnimationTrack
from meshcat.path import Path as MeshcatPath

from ..core import validate
from .arguments import MAX_FPS
from ..model.dynamics import tree_configuration
from ..core.exceptions import InputError, ModelError
from ..model.platform import Platform

#: Scene node that holds the platform's shapes.
ROOT = "stewart_platform"
#: meshcat loaders of the mesh file formats the viewer draws.
MESH_LOADERS = {".stl": mg.StlMeshGeometry, ".obj": mg.ObjMeshGeometry, ".dae": mg.DaeMeshGeometry}
#: Root of every meshcat.Visualizer's paths.
_VISUALIZER_ROOT = ("meshcat",)
#: Rotation taking a three.js cylinder (axis y) onto a URDF cylinder (axis z): Rx(+pi/2).
CYLINDER_TO_Z = np.array([[1.0, 0, 0, 0], [0, 0, -1, 0], [0, 1, 0, 0], [0, 0, 0, 1]])
#: Camera position of a new scene (m, world frame); meshcat 0.3's camera looks at the origin.
CAMERA_POSITION = np.array([2.6, -2.0, 1.3])


@dataclass(frozen=True)
class VisualShape:
    """One URDF visual.

    Attributes
    ----------
    name : str
        Pinocchio geometry name (``<link>_<k>``), the node name in the scene.
    link : str
        URDF link the visual belongs to.
    kind : str
        ``"box"``, ``"cylinder"``, ``"sphere"`` or ``"mesh"``.
    size : tuple of float
        Box edge lengths (sx, sy, sz), cylinder (radius, length) or sphere (radius,), m;
        for a mesh its scale factors (sx, sy, sz).
    rgba : ndarray (4,)
        Colour and opacity of the URDF material, each in [0, 1].
    fixed : bool
        True if the visual is attached to the base (never moves).
    mesh_path : str
        Mesh file (STL, OBJ or DAE) of a ``"mesh"`` shape, else empty.
    """

    name: str
    link: str
    kind: str
    size: tuple
    rgba: np.ndarray
    fixed: bool
    mesh_path: str = ""

    def meshcat_geometry(self) -> mg.Geometry:
        """The meshcat geometry of the shape (before the :data:`CYLINDER_TO_Z` turn)."""
        if self.kind == "box":
            return mg.Box(list(self.size))
        if self.kind == "cylinder":
            return mg.Cylinder(height=self.size[1], radius=self.size[0])
        if self.kind == "mesh":
            return MESH_LOADERS[Path(self.mesh_path).suffix.lower()].from_file(self.mesh_path)
        return mg.Sphere(self.size[0])

    def meshcat_material(self) -> mg.Material:
        """A Phong material with the URDF colour; transparent if its alpha is below 1."""
        r, g, b, a = (float(c) for c in self.rgba)
        color = (round(255 * r) << 16) | (round(255 * g) << 8) | round(255 * b)
        return mg.MeshPhongMaterial(color=color, opacity=a, transparent=a < 1.0)

    def shape_transform(self) -> np.ndarray:
        """Transform (4, 4) from the shape's URDF frame to its meshcat object."""
        if self.kind == "cylinder":
            return CYLINDER_TO_Z
        return np.diag([*self.size, 1.0]) if self.kind == "mesh" else np.eye(4)


def _visual_shape(model: pin.Model, obj: pin.GeometryObject, path: str) -> VisualShape:
    geom = obj.geometry
    kind = type(geom).__name__
    if kind == "Box":
        size = tuple(float(s) for s in 2.0 * np.asarray(geom.halfSide))
    elif kind == "Cylinder":
        size = (float(geom.radius), 2.0 * float(geom.halfLength))
    elif kind == "Sphere":
        size = (float(geom.radius),)
    elif Path(obj.meshPath).suffix.lower() in MESH_LOADERS:
        kind, size = "mesh", tuple(float(s) for s in obj.meshScale)
    else:
        raise ModelError(f"{path}: visual '{obj.name}' is a {kind} ({obj.meshPath or 'no file'}); "
                         f"the viewer draws boxes, cylinders, spheres and {'/'.join(MESH_LOADERS)} meshes")
    return VisualShape(name=obj.name, link=model.frames[obj.parentFrame].name, kind=kind.lower(),
                       size=size, rgba=np.array(obj.meshColor, dtype=float),
                       fixed=obj.parentJoint == 0, mesh_path=obj.meshPath if kind == "mesh" else "")


def as_pose_trajectory(t: np.ndarray, poses: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Validate a pose trajectory: ``t (T,)`` strictly increasing (s), ``poses (T, 6)``.

    Raises
    ------
    InputError
        Wrong shapes, non-finite entries or non-increasing times.
    """
    t = np.asarray(t, dtype=float)
    poses = np.asarray(poses, dtype=float)
    if t.ndim != 1 or poses.shape != (len(t), 6):
        raise InputError(f"pose trajectory: need t of shape (T,) and poses of shape (T, 6), "
                         f"got t {t.shape} and poses {poses.shape}")
    if len(t) == 0 or not (np.all(np.isfinite(t)) and np.all(np.isfinite(poses))):
        raise InputError("pose trajectory: empty or non-finite times or poses")
    if np.any(np.diff(t) <= 0):
        raise InputError("pose trajectory: times t must be strictly increasing")
    return t, poses




def resample(t: np.ndarray, poses: np.ndarray, fps: float) -> np.ndarray:
    """Poses at the animation frames ``t[0] + k / fps`` up to ``t[-1]``, shape (F, 6);
    ``fps`` in (0, :data:`MAX_FPS`] 1/s, else InputError.

    Linear interpolation of each pose coordinate (positions in m, Euler angles in rad).
    """
    t, poses = as_pose_trajectory(t, poses)
    fps = validate.positive(fps, "animation fps", "1/s", high=MAX_FPS)
    n_frames = int(np.floor((t[-1] - t[0]) * fps + 1e-9)) + 1
    frames = t[0] + np.arange(n_frames) / fps
    return np.column_stack([np.interp(frames, t, poses[:, k]) for k in range(6)])


class PlatformScene:
    """The URDF visuals of a platform and their placements for a pose.

    Parameters
    ----------
    platform : Platform
        The platform; its URDF file supplies the visuals.
    root : str
        Scene node under which the shapes are drawn.

    Raises
    ------
    ModelError
        The URDF has no visuals, a visual that is not a box, cylinder, sphere or
        STL/OBJ/DAE mesh, or a mesh file that cannot be read.
    """

    def __init__(self, platform: Platform, root: str = ROOT) -> None:
        self.platform = platform
        self.root = root
        path = str(platform.urdf_path)
        try:
            self.geometry = pin.buildGeomFromUrdf(platform.model, path, pin.GeometryType.VISUAL,
                                                  package_dirs=[str(Path(path).parent)])
        except (ValueError, RuntimeError) as exc:  # e.g. a mesh file that cannot be found
            raise ModelError(f"{path}: could not read the visual geometry: {exc}") from exc
        if self.geometry.ngeoms == 0:
            raise ModelError(f"{path}: no <visual> elements to draw")
        self.shapes = tuple(_visual_shape(platform.model, obj, path)
                            for obj in self.geometry.geometryObjects)
        self._data = platform.model.createData()
        self._geometry_data = pin.GeometryData(self.geometry)

    @property
    def names(self) -> tuple[str, ...]:
        """Node names of the shapes, in Pinocchio's geometry order."""
        return tuple(s.name for s in self.shapes)

    def placements(self, q: np.ndarray) -> np.ndarray:
        """World placements (4, 4) of every shape's URDF frame at pose ``q``: (n_shapes, 4, 4)."""
        q = np.asarray(q, dtype=float)
        if q.shape != (6,) or not np.all(np.isfinite(q)):
            raise InputError(f"pose q must be 6 finite numbers, got shape {q.shape}")
        model = self.platform.model
        pin.forwardKinematics(model, self._data, tree_configuration(self.platform, q))
        pin.updateGeometryPlacements(model, self._data, self.geometry, self._geometry_data)
        return np.array([M.homogeneous for M in self._geometry_data.oMg])

    def node(self, vis: meshcat.Visualizer, name: str) -> meshcat.Visualizer:
        """The visualizer node of shape ``name``."""
        return vis[self.root][name]

    def add_to(self, vis: meshcat.Visualizer, q: np.ndarray | None = None) -> None:
        """Draw every shape into ``vis`` at pose ``q`` (default: the home pose)."""
        for shape in self.shapes:
            node = self.node(vis, shape.name)["shape"]
            node.set_object(shape.meshcat_geometry(), shape.meshcat_material())
            node.set_transform(shape.shape_transform())
        self.set_pose(vis, self.platform.home_pose if q is None else q)

    def set_pose(self, vis: meshcat.Visualizer, q: np.ndarray) -> None:
        """Move the shapes in ``vis`` to pose ``q``."""
        for shape, M in zip(self.shapes, self.placements(q)):
            self.node(vis, shape.name).set_transform(M)

    def animation(self, t: np.ndarray, poses: np.ndarray, fps: float = 30.0) -> Animation:
        """A meshcat animation of the moving shapes through a pose trajectory.

        Parameters
        ----------
        t : ndarray (T,)
            Sample times (s), strictly increasing.
        poses : ndarray (T, 6)
            Poses q at the sample times.
        fps : float
            Animation frame rate (1/s); frame k shows the pose interpolated at
            ``t[0] + k / fps``.

        Returns
        -------
        meshcat.animation.Animation
            One clip per moving shape with ``position`` and ``quaternion`` tracks,
            keyed for the nodes of a ``meshcat.Visualizer``.
        """
        frames = resample(t, poses, fps)
        placements = np.array([self.placements(q) for q in frames])  # (F, n_shapes, 4, 4)
        keys = list(range(len(frames)))
        anim = Animation(default_framerate=fps)
        for i, shape in enumerate(self.shapes):
            if shape.fixed:
                continue
            positions = [list(map(float, M[:3, 3])) for M in placements[:, i]]
            quaternions = [list(map(float, pin.Quaternion(M[:3, :3]).coeffs()))  # x, y, z, w
                           for M in placements[:, i]]
            path = MeshcatPath(_VISUALIZER_ROOT + (self.root, shape.name))
            anim.clips[path] = AnimationClip(
                tracks={"position": AnimationTrack("position", "vector3", keys, positions),
                        "quaternion": AnimationTrack("quaternion", "quaternion", keys, quaternions)},
                fps=fps)
        return anim


def set_camera(vis: meshcat.Visualizer, position: np.ndarray = CAMERA_POSITION) -> None:
    """Put the default camera of ``vis`` at ``position`` (m, world frame).

    The camera looks at the world origin (the base centre): meshcat 0.3's orbit controls
    aim there. Its node ``/Cameras/default/rotated`` is y-up, so the world point
    (x, y, z) is (x, z, -y) there.
    """
    x, y, z = (float(c) for c in position)
    vis["/Cameras/default/rotated/<object>"].set_property("position", [x, z, -y])
