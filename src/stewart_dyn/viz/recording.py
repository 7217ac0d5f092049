"""Self-contained HTML recordings of the platform, written without a meshcat server.

``meshcat.Visualizer.static_html()`` asks its window for the scene. A live window asks
the zmq server, which replays its scene tree as drawing commands inlined after the
bundled viewer script. :class:`OfflineWindow` keeps the same scene tree in this process
(same update rules as ``meshcat.servers.zmqserver``) and writes the same kind of page,
so a recording needs neither a server, nor a port, nor a browser. The page embeds
meshcat's ``main.min.js`` (three.js included) and loads its commands from ``data:``
URLs: it opens offline.
"""

from __future__ import annotations

import html
from pathlib import Path

import meshcat
import numpy as np
import umsgpack
from meshcat.servers.tree import SceneTree, find_node, walk
from meshcat.servers.zmqserver import VIEWER_ROOT, create_command

from ..core import validate
from ..core.atomic import atomic_write_text
from ..model.platform import Platform
from .arguments import DEFAULT_FPS, MAX_REPETITIONS
from .scene import PlatformScene, as_pose_trajectory, set_camera

_PAGE = """<!DOCTYPE html>
<html>
  <head><meta charset="utf-8"><title>{title}</title></head>
  <body>
    <div id="meshcat-pane"></div>
    <script>
{script}
    </script>
    <script>
      var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
{commands}
    </script>
    <style>
      body {{ margin: 0; }}
      #meshcat-pane {{ width: 100vw; height: 100vh; overflow: hidden; }}
    </style>
  </body>
</html>
"""


class OfflineWindow:
    """A meshcat window that keeps the scene in memory and renders it as static HTML.

    Pass it as ``meshcat.Visualizer(window=OfflineWindow())``; ``static_html()`` of that
    visualizer then returns the page.

    Parameters
    ----------
    title : str
        Title of the HTML page.
    """

    web_url = None

    def __init__(self, title: str = "stewart-dyn") -> None:
        self.title = title
        self.tree = SceneTree()

    def send(self, command) -> None:
        """Apply a meshcat command to the scene tree (as the zmq server does)."""
        lowered = command.lower()
        kind = lowered["type"]
        data = umsgpack.packb(lowered)
        path = [p for p in lowered["path"].split("/") if p]
        if kind == "delete":
            if not path:
                self.tree = SceneTree()
            else:
                find_node(self.tree, path[:-1]).pop(path[-1], None)
            return
        node = find_node(self.tree, path)
        if kind == "set_object":
            node.object, node.properties = data, []
        elif kind == "set_transform":
            node.transform = data
        elif kind == "set_property":
            node.properties.append(data)
        elif kind == "set_animation":
            node.animation = data
        else:
            raise ValueError(f"OfflineWindow cannot record meshcat command '{kind}'")

    def commands(self) -> list[bytes]:
        """The packed drawing commands that rebuild the scene, in replay order."""
        out = []
        for node in walk(self.tree):
            out += [node.object] if node.object is not None else []
            out += node.properties
            out += [node.transform] if node.transform is not None else []
            out += [node.animation] if node.animation is not None else []
        return out

    def get_scene(self) -> str:
        """The scene as a self-contained HTML page (meshcat's viewer script inlined)."""
        script = (Path(VIEWER_ROOT) / "main.min.js").read_text(encoding="utf-8")
        commands = "".join(create_command(c) for c in self.commands())
        return _PAGE.format(title=html.escape(self.title), script=script, commands=commands)

    def open(self) -> "OfflineWindow":
        raise RuntimeError("an OfflineWindow has no server to open; write static_html() to a file")


def record_animation(platform: Platform, t: np.ndarray, poses: np.ndarray, path: str | Path,
                     fps: float = DEFAULT_FPS, title: str = "stewart-dyn animation",
                     repetitions: int = 1) -> Path:
    """Write a self-contained HTML animation of the platform moving through ``poses``.

    Parameters
    ----------
    platform : Platform
        The platform (its URDF supplies the visuals).
    t : ndarray (T,)
        Sample times (s), strictly increasing.
    poses : ndarray (T, 6)
        Poses q = [x, y, z, alpha, beta, gamma] (m, rad) at the sample times.
    path : str or Path
        Output HTML file; parent directories are created.
    fps : float
        Animation frame rate (1/s); poses are linearly interpolated at the frames.
    title : str
        Page title.
    repetitions : int
        How many times the animation plays when the page opens (the viewer's
        Animations panel replays it).

    Returns
    -------
    Path
        The written file. It embeds meshcat's viewer script and opens offline; a 10 s
        motion at 30 fps takes about 2 MB.

    Raises
    ------
    InputError
        Bad shapes, non-finite entries, non-increasing times, fps outside (0, 1000] or
        repetitions outside [1, 10000].
    """
    t, poses = as_pose_trajectory(t, poses)
    repetitions = validate.integer(repetitions, "animation repetitions", low=1, high=MAX_REPETITIONS)
    scene = PlatformScene(platform)
    vis = meshcat.Visualizer(window=OfflineWindow(title))
    scene.add_to(vis, poses[0])
    set_camera(vis)
    vis.set_animation(scene.animation(t, poses, fps), play=True, repetitions=int(repetitions))
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(path, vis.static_html())
    return path
