"""Visualization: scene contents, placements against Pinocchio, HTML recordings, viewer."""

from __future__ import annotations

import base64
import re
import xml.etree.ElementTree as ET
from types import SimpleNamespace

import meshcat
import numpy as np
import pinocchio as pin
import pytest
import umsgpack
from conftest import random_poses

from stewart_dyn.model.dynamics import tree_configuration
from stewart_dyn.core.exceptions import InputError, ModelError
from stewart_dyn.model.platform import Platform
from stewart_dyn.viz import (OfflineWindow, PlatformScene, load_poses, main_animate, record_animation, resample,
                             rollout_poses, set_camera, stop_server, view, write_results_animation)
from stewart_dyn.viz.scene import CYLINDER_TO_Z

LEGS = range(1, 7)
EXPECTED_LINKS = ({"base_link", "platform", "cockpit"}
                  | {f"leg{j}_{part}" for j in LEGS for part in ("cross", "cylinder", "rod")})


@pytest.fixture(scope="module")
def scene(platform) -> PlatformScene:
    return PlatformScene(platform)


def short_motion(platform: Platform, duration: float = 0.5, dt: float = 0.01):
    """A 0.5 s roll + heave motion around home."""
    t = np.arange(0.0, duration + 0.5 * dt, dt)
    q = np.tile(platform.home_pose, (len(t), 1))
    q[:, 3] += 0.1 * np.sin(2 * np.pi * t)
    q[:, 2] += 0.05 * np.sin(2 * np.pi * t)
    return t, q


def decoded_commands(html: str) -> list[dict]:
    """The meshcat commands inlined in a static HTML page, unpacked."""
    blobs = re.findall(r"data:application/octet-binary;base64,([A-Za-z0-9+/=]+)", html)
    return [umsgpack.unpackb(base64.b64decode(b)) for b in blobs]


def urdf_visuals(path) -> dict[str, tuple[ET.Element, np.ndarray]]:
    """Link name -> (geometry element, rgba) parsed directly from the URDF."""
    out = {}
    for link in ET.parse(path).getroot().iter("link"):
        vis = link.find("visual")
        if vis is not None:
            rgba = np.array(vis.find("material/color").get("rgba").split(), dtype=float)
            out[link.get("name")] = (vis.find("geometry")[0], rgba)
    return out


def test_scene_has_every_urdf_visual_with_its_size_and_colour(platform, scene):
    assert {s.link for s in scene.shapes} == EXPECTED_LINKS
    assert len(scene.shapes) == 21
    assert [s.link for s in scene.shapes if s.fixed] == ["base_link"]
    parsed = urdf_visuals(platform.urdf_path)
    for shape in scene.shapes:
        element, rgba = parsed[shape.link]
        np.testing.assert_allclose(shape.rgba, rgba, atol=1e-6)
        if element.tag == "box":
            assert shape.kind == "box"
            np.testing.assert_allclose(shape.size, np.array(element.get("size").split(), dtype=float))
        else:
            assert (element.tag, shape.kind) == ("cylinder", "cylinder")
            np.testing.assert_allclose(shape.size, [float(element.get("radius")), float(element.get("length"))])
    cockpit = next(s for s in scene.shapes if s.link == "cockpit")
    material = cockpit.meshcat_material().lower(None)
    assert material["transparent"] and material["opacity"] == pytest.approx(0.6)
    assert material["color"] == 0xCC331A


def test_recorded_scene_tree_holds_objects_and_placements(platform, scene):
    window = OfflineWindow()
    vis = meshcat.Visualizer(window=window)
    q = random_poses(platform, 1, seed=3)[0]
    scene.add_to(vis, q)
    set_camera(vis)
    root = window.tree["meshcat"][scene.root]
    assert set(root) == set(scene.names)
    for shape, M in zip(scene.shapes, scene.placements(q)):
        node = root[shape.name]
        sent = umsgpack.unpackb(node.transform)["matrix"]
        np.testing.assert_allclose(np.reshape(sent, (4, 4)).T, M, atol=1e-12)
        obj = umsgpack.unpackb(node["shape"].object)["object"]
        assert obj["geometries"][0]["type"] == {"box": "BoxGeometry", "cylinder": "CylinderGeometry"}[shape.kind]
        np.testing.assert_allclose(np.reshape(umsgpack.unpackb(node["shape"].transform)["matrix"], (4, 4)).T,
                                   shape.shape_transform())
    camera = window.tree["Cameras"]["default"]["rotated"]["<object>"].properties
    assert umsgpack.unpackb(camera[0])["property"] == "position"


def test_placements_close_every_leg_loop(platform, scene):
    """For random poses the rods end on the platform anchors and the barrels start on the base anchors."""
    model, data = platform.model, platform.model.createData()
    index = {s.link: i for i, s in enumerate(scene.shapes)}
    for q in random_poses(platform, 4, seed=11):
        M = scene.placements(q)
        R, p = pin.rpy.rpyToMatrix(*q[3:]), q[:3]  # R = Rz(gamma) Ry(beta) Rx(alpha)
        b_world = p + platform.platform_anchors @ R.T
        for j in LEGS:
            rod, barrel = M[index[f"leg{j}_rod"]], M[index[f"leg{j}_cylinder"]]
            half_rod = 0.5 * scene.shapes[index[f"leg{j}_rod"]].size[1]
            half_barrel = 0.5 * scene.shapes[index[f"leg{j}_cylinder"]].size[1]
            rod_top = rod[:3, :3] @ [0, 0, half_rod] + rod[:3, 3]
            barrel_foot = barrel[:3, :3] @ [0, 0, -half_barrel] + barrel[:3, 3]
            np.testing.assert_allclose(rod_top, b_world[j - 1], atol=1e-9)
            np.testing.assert_allclose(barrel_foot, platform.base_anchors[j - 1], atol=1e-9)
            np.testing.assert_allclose(rod[:3, 2], barrel[:3, 2], atol=1e-9)  # one leg axis
        # Plate and cockpit ride on the platform frame: visual origin 0.04 m, cockpit mount 0.35 m up.
        for link, height in (("platform", 0.04), ("cockpit", 0.35)):
            np.testing.assert_allclose(M[index[link], :3, :3], R, atol=1e-12)
            np.testing.assert_allclose(M[index[link], :3, 3], p + height * R[:, 2], atol=1e-12)
        # Against Pinocchio's joint placements of the same tree configuration.
        pin.forwardKinematics(model, data, tree_configuration(platform, q))
        for obj, Mi in zip(scene.geometry.geometryObjects, M):
            expected = data.oMi[obj.parentJoint] * obj.placement
            np.testing.assert_allclose(Mi, expected.homogeneous, atol=1e-12)


def test_cylinder_turn_maps_threejs_axis_onto_urdf_axis():
    np.testing.assert_allclose(CYLINDER_TO_Z[:3, :3] @ [0, 1, 0], [0, 0, 1], atol=1e-15)
    np.testing.assert_allclose(np.linalg.det(CYLINDER_TO_Z[:3, :3]), 1.0)


def test_animation_tracks_follow_the_poses(platform, scene):
    t, q = short_motion(platform)
    anim = scene.animation(t, q, fps=20.0)
    frames = resample(t, q, 20.0)
    assert len(frames) == 11  # 0.5 s at 20 fps, both ends
    assert len(anim.clips) == 20  # every shape but the base
    k = 7
    M = scene.placements(frames[k])
    for path, clip in anim.clips.items():
        i = scene.names.index(path.entries[-1])
        assert path.lower() == f"/meshcat/{scene.root}/{scene.names[i]}"
        pos, quat = clip.tracks["position"], clip.tracks["quaternion"]
        assert pos.frames == list(range(11)) and clip.fps == 20.0
        np.testing.assert_allclose(pos.values[k], M[i, :3, 3], atol=1e-12)
        x, y, z, w = quat.values[k]
        np.testing.assert_allclose(pin.Quaternion(w, x, y, z).toRotationMatrix(), M[i, :3, :3], atol=1e-12)


def test_resample_interpolates_and_checks_inputs(platform):
    t = np.array([0.0, 1.0])
    q = np.array([platform.home_pose, platform.home_pose + 0.1])
    np.testing.assert_allclose(resample(t, q, 4.0)[2], platform.home_pose + 0.05)
    with pytest.raises(InputError, match="strictly increasing"):
        resample(t[::-1], q, 4.0)
    with pytest.raises(InputError, match="shape"):
        resample(t, q[:, :5], 4.0)
    with pytest.raises(InputError, match="fps"):
        resample(t, q, 0.0)
    with pytest.raises(InputError, match="non-finite"):
        resample(t, np.where(q > 1.0, np.nan, q), 4.0)


def test_record_animation_writes_a_self_contained_page(platform, tmp_path):
    t, q = short_motion(platform)
    path = record_animation(platform, t, q, tmp_path / "sub" / "anim.html", fps=10.0, title="short <motion>")
    html = path.read_text()
    assert path.stat().st_size > 800_000  # meshcat's viewer script is inlined
    assert "<title>short &lt;motion&gt;</title>" in html
    assert "new MeshCat.Viewer" in html
    assert not re.search(r"<script[^>]*\bsrc\s*=", html) and not re.search(r"<link[^>]*\bhref\s*=", html)
    urls = set(re.findall(r"https?://[^\s\"'<>)]+", html))
    assert all(u.startswith("http://www.w3.org/") for u in urls), urls  # XML namespaces only
    commands = decoded_commands(html)
    kinds = [c["type"] for c in commands]
    assert kinds.count("set_object") == 21 and kinds.count("set_animation") == 1
    anim = next(c for c in commands if c["type"] == "set_animation")
    assert anim["options"]["play"] is True
    assert len(anim["animations"]) == 20
    keys = anim["animations"][0]["clip"]["tracks"][0]["keys"]
    assert len(keys) == 6  # 0.5 s at 10 fps


def test_pose_files_and_rollouts(platform, tmp_path):
    t, q = short_motion(platform)
    np.savez(tmp_path / "q.npz", t=t, q=q)
    x = np.concatenate([q, np.zeros((len(t), 12))], axis=1)[None].repeat(2, axis=0)
    np.savez(tmp_path / "x.npz", t=t, x=x)
    np.savetxt(tmp_path / "q.csv", np.column_stack([t, q]), delimiter=",",
               header="t,x,y,z,alpha,beta,gamma", comments="")
    for name in ("q.npz", "x.npz", "q.csv"):
        t2, q2 = load_poses(tmp_path / name)
        np.testing.assert_allclose(t2, t)
        np.testing.assert_allclose(q2, q)
    t3, q3 = rollout_poses(SimpleNamespace(t=t, x=x), index=1)
    np.testing.assert_allclose(q3, q)
    np.savez(tmp_path / "bad.npz", time=t, q=q)
    (tmp_path / "bad.csv").write_text("a,b\n1,2\n")
    for bad, match in (("bad.npz", "needs an array 't'"), ("bad.csv", "header"), ("none.npz", "not found")):
        with pytest.raises(InputError, match=match):
            load_poses(tmp_path / bad)
    with pytest.raises(InputError, match="trajectory 2"):
        rollout_poses(SimpleNamespace(t=t, x=x), index=2)


def test_animate_command_and_results_animation(platform, tmp_path, capsys):
    t, q = short_motion(platform, duration=0.2)
    np.savez(tmp_path / "q.npz", t=t, q=q)
    out = tmp_path / "a.html"
    assert main_animate(["--poses", str(tmp_path / "q.npz"), "--out", str(out), "--fps", "10"]) == 0
    assert "wrote" in capsys.readouterr().out and out.is_file()
    assert main_animate(["--poses", str(tmp_path / "missing.npz"), "--out", str(out)]) == 2
    assert "not found" in capsys.readouterr().err
    x = np.concatenate([q, np.zeros((len(t), 12))], axis=1)[None]
    path = write_results_animation(tmp_path / "results", platform, SimpleNamespace(t=t, x=x), fps=10.0)
    assert path == tmp_path / "results" / "animation.html"
    assert "closed-loop run" in path.read_text()[:2000]


def test_unsupported_visual_is_a_model_error(tmp_path):
    stl = tmp_path / "tri.stl"
    stl.write_text("solid t\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 1 0\n"
                   "endloop\nendfacet\nendsolid t\n")
    source = Platform.from_urdf().urdf_path.read_text()
    box = '<box size="0.8 0.6 0.7"/>'
    assert box in source
    (tmp_path / "mesh.urdf").write_text(source.replace(box, f'<mesh filename="{stl}" scale="2 2 2"/>'))
    mesh = next(s for s in PlatformScene(Platform.from_urdf(tmp_path / "mesh.urdf")).shapes if s.kind == "mesh")
    np.testing.assert_allclose(mesh.shape_transform(), np.diag([2.0, 2, 2, 1]))
    assert mesh.meshcat_geometry().lower(None)["type"] == "_meshfile"
    (tmp_path / "missing.urdf").write_text(source.replace(box, '<mesh filename="missing.stl"/>'))
    with pytest.raises(ModelError, match="visual geometry"):
        PlatformScene(Platform.from_urdf(tmp_path / "missing.urdf"))


def test_live_viewer_plays_poses(platform, capsys):
    t, q = short_motion(platform, duration=0.2)
    try:
        vis = view(platform, q, t, fps=10.0)
    except (RuntimeError, OSError) as exc:  # no zmq server possible here
        pytest.skip(f"meshcat server could not start: {exc}")
    try:
        assert vis.url().startswith("http://127.0.0.1:")
        assert vis.url() in capsys.readouterr().out
        kinds = [c["type"] for c in decoded_commands(vis.static_html())]
        assert kinds.count("set_object") == 21 and kinds.count("set_animation") == 1
    finally:
        stop_server(vis)
    assert vis.window.server_proc.poll() is not None
