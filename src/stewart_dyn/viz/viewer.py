"""Live meshcat viewer, pose sources (files, rollouts, the Fig. 6 demo) and command lines.

``stewart-dyn view`` opens a live viewer (:func:`main`, or :func:`add_view_arguments` and
:func:`run_view` on a sub-parser); ``stewart-dyn reproduce`` writes
``results/animation.html`` with :func:`write_results_animation`; :func:`main_animate`
writes an animation from the command line.

Pose files
----------
* ``.npz``: array ``t`` (T,) in s, and the poses as ``q`` or ``poses`` (T, 6), or as a
  plant state ``x`` of shape (T, nx) or (N, T, nx) whose first 6 columns are the pose
  (trajectory 0 is shown), as in :class:`stewart_dyn.sim.simulate.RolloutResult`.
* ``.csv``: a header line ``t,x,y,z,alpha,beta,gamma`` and one sample per line.
"""

from __future__ import annotations

import argparse
import signal
import contextlib
import io
import sys
import time
import webbrowser
import zipfile
from pathlib import Path

import meshcat
import numpy as np

from ..core import validate
from ..core.exceptions import InputError, StewartDynError
from ..model.platform import Platform
from ..model.trajectory import paper_roll_translation
from .arguments import DEFAULT_FPS, DEFAULT_HOST, MAX_FPS, MAX_REPETITIONS, add_animate_arguments, add_view_arguments
from .recording import record_animation
from .scene import PlatformScene, as_pose_trajectory, set_camera
from .server import is_loopback, start_server, stop

#: Column names of a pose CSV file.
CSV_COLUMNS = ("t", "x", "y", "z", "alpha", "beta", "gamma")
#: Sample period (s) assumed for poses given without times (the controller's 100 Hz).
DEFAULT_DT = 0.01


def demo_poses(platform: Platform) -> tuple[np.ndarray, np.ndarray]:
    """Times (s) and poses (T, 6) of the paper's Fig. 6 reference (roll + surge + heave).

    The reference leg lengths of :func:`stewart_dyn.model.trajectory.paper_roll_translation`
    mapped through the forward kinematics.
    """
    ref = paper_roll_translation(platform)
    return ref.t, platform.forward_kinematics(ref.position[0])


def rollout_poses(result, index: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Times (s) and poses (T, 6) of trajectory ``index`` of a ``RolloutResult``."""
    x = np.asarray(result.x)
    if x.ndim != 3 or x.shape[2] < 6 or not 0 <= index < x.shape[0]:
        raise InputError(f"rollout state x must be (N, T, nx >= 6) with trajectory {index}, "
                         f"got shape {x.shape}")
    return as_pose_trajectory(result.t, x[index, :, :6])


def load_poses(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """Times (s) and poses (T, 6) from a ``.npz`` or ``.csv`` file (formats: module doc).

    Raises
    ------
    InputError
        Missing file, unknown suffix, missing arrays or columns, or bad shapes.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"pose file not found: {path}")
    try:
        t, q = _read_pose_arrays(path)
    except (ValueError, IndexError, UnicodeDecodeError, OSError, EOFError, zipfile.BadZipFile, KeyError) as exc:
        raise InputError(f"cannot read pose file {path}: {type(exc).__name__}: {exc}") from None
    try:
        return as_pose_trajectory(t, q)
    except InputError as exc:
        raise InputError(f"{path}: {exc}") from exc


def _read_pose_arrays(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """``(t, q)`` arrays of a pose file, unchecked (:func:`load_poses` checks them)."""
    suffix = path.suffix.lower()
    if suffix == ".npz":
        with np.load(path, allow_pickle=False) as f:
            key = next((k for k in ("q", "poses", "x") if k in f.files), None)
            if "t" not in f.files or key is None:
                raise InputError(f"{path}: needs an array 't' and one of 'q', 'poses', 'x'; "
                                 f"has {sorted(f.files)}")
            t, q = f["t"], f[key]
        if key == "x":
            if q.ndim not in (2, 3):
                raise InputError(f"{path}: array 'x' must be (T, nx) or (N, T, nx), got shape {q.shape}")
            q = q[0] if q.ndim == 3 else q
            q = q[..., :6]
    elif suffix == ".csv":
        with path.open() as fh:
            header = [h.strip() for h in fh.readline().split(",")]
        if tuple(header) != CSV_COLUMNS:
            raise InputError(f"{path}: the header must be {','.join(CSV_COLUMNS)}, got {','.join(header)}")
        data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
        t, q = data[:, 0], data[:, 1:]
    else:
        raise InputError(f"{path}: pose files are .npz or .csv, not '{path.suffix}'")
    return t, q


def view(platform: Platform, poses: np.ndarray | None = None, t: np.ndarray | None = None,
         open_browser: bool = False, fps: float = DEFAULT_FPS, repetitions: int = 1,
         zmq_url: str | None = None, host: str = DEFAULT_HOST) -> meshcat.Visualizer:
    """Show the platform in a live meshcat viewer and play ``poses``.

    Parameters
    ----------
    platform : Platform
        The platform to draw.
    poses : ndarray (6,) or (T, 6), optional
        One pose to show, or a trajectory to play as a meshcat animation (the viewer's
        Animations panel replays it). Default: the home pose.
    t : ndarray (T,), optional
        Sample times (s) of a trajectory; default ``DEFAULT_DT`` spacing.
    open_browser : bool
        Open the viewer URL in the default web browser.
    fps : float
        Animation frame rate (1/s).
    repetitions : int
        How many times the animation plays.
    zmq_url : str, optional
        Address of a running ``meshcat-server``; default: start one in a subprocess
        (:func:`~stewart_dyn.viz.server.start_server`; it stops when this Python process
        exits or with :func:`stop_server`).
    host : str
        Address the started server's viewer page listens on: default 127.0.0.1 (this
        machine only); ``0.0.0.0`` serves every network interface. Its zmq command socket
        always stays on 127.0.0.1. Ignored with ``zmq_url``.

    Returns
    -------
    meshcat.Visualizer
        The visualizer; ``vis.url()`` is the viewer address (printed).
    """
    validate.positive(fps, "viewer fps", "1/s", high=MAX_FPS)
    validate.integer(repetitions, "viewer repetitions", low=1, high=MAX_REPETITIONS)
    proc = None
    if zmq_url is None:
        proc, zmq_url, _ = start_server(host)
    try:
        with contextlib.redirect_stdout(io.StringIO()):  # meshcat prints the URL its own way
            vis = meshcat.Visualizer(zmq_url=zmq_url)
    except BaseException:
        if proc is not None:
            stop(proc)
        raise
    if proc is not None:
        vis.window.server_proc = proc                   # so that stop_server stops it
    print(f"meshcat viewer: {vis.url()}", flush=True)
    scene = PlatformScene(platform)
    vis[scene.root].delete()
    q = None if poses is None else np.asarray(poses, dtype=float)
    if q is not None and q.ndim == 2:
        times = DEFAULT_DT * np.arange(len(q)) if t is None else t
        times, q = as_pose_trajectory(times, q)
        scene.add_to(vis, q[0])
        vis.set_animation(scene.animation(times, q, fps), play=True, repetitions=int(repetitions))
    else:
        scene.add_to(vis, q)
    set_camera(vis)
    if open_browser:
        webbrowser.open(vis.url(), new=2)
    return vis


def _poses_from_args(args: argparse.Namespace, platform: Platform) -> tuple[np.ndarray, np.ndarray] | None:
    if getattr(args, "poses", None):
        return load_poses(args.poses)
    if getattr(args, "demo", False):
        return demo_poses(platform)
    return None


def run_view(args: argparse.Namespace) -> int:
    """Run ``stewart-dyn view`` with parsed arguments; serves until Ctrl+C or ``--seconds``."""
    platform = Platform.from_urdf(args.urdf)
    motion = _poses_from_args(args, platform)
    t, q = motion if motion is not None else (None, None)
    host = getattr(args, "host", DEFAULT_HOST)
    previous = signal.signal(signal.SIGTERM, _exit_on_signal)  # SIGTERM runs the finally below
    vis = view(platform, q, t, open_browser=args.open, fps=args.fps, repetitions=args.repetitions,
               host=host)
    if not is_loopback(host):
        print(f"warning: the viewer listens on {host}: anyone who can reach this machine can "
              "watch it", flush=True)
    deadline = np.inf if args.seconds is None else time.monotonic() + args.seconds
    print("serving; press Ctrl+C to stop" if args.seconds is None else f"serving for {args.seconds:g} s",
          flush=True)
    try:
        while time.monotonic() < deadline:
            time.sleep(min(0.2, max(0.0, deadline - time.monotonic())))
    except KeyboardInterrupt:
        pass
    finally:
        stop_server(vis)
        signal.signal(signal.SIGTERM, previous)
    return 0


def _exit_on_signal(signum: int, frame: object) -> None:
    """SIGTERM as :class:`SystemExit` (status 128 + signum): the viewer stops its meshcat server
    child (started in its own session, so a signal to this process does not reach it)."""
    raise SystemExit(128 + signum)


def stop_server(vis: meshcat.Visualizer) -> None:
    """Stop the meshcat server that ``vis`` started (nothing if it connected to one)."""
    proc = getattr(vis.window, "server_proc", None)
    if proc is not None and proc.poll() is None:
        proc.kill()
        proc.wait()


def write_results_animation(out_dir: str | Path, platform: Platform | None = None, rollout=None,
                            index: int = 0, fps: float = DEFAULT_FPS) -> Path:
    """Write ``out_dir/animation.html`` for ``stewart-dyn reproduce``.

    Shows trajectory ``index`` of ``rollout`` (a ``RolloutResult``) if given, else the
    Fig. 6 reference poses. Returns the written path.
    """
    platform = Platform.from_urdf() if platform is None else platform
    if rollout is not None:
        t, q = rollout_poses(rollout, index)
        title = "stewart-dyn: closed-loop run on the Fig. 6 reference"
    else:
        t, q = demo_poses(platform)
        title = "stewart-dyn: Fig. 6 reference (roll + surge + heave)"
    return record_animation(platform, t, q, Path(out_dir) / "animation.html", fps=fps, title=title)


def run_animate(args: argparse.Namespace) -> int:
    """Write the animation HTML described by parsed :func:`add_animate_arguments` options."""
    platform = Platform.from_urdf(args.urdf)
    t, q = load_poses(args.poses) if args.poses else demo_poses(platform)
    path = record_animation(platform, t, q, args.out, fps=args.fps,
                            title=f"stewart-dyn: {Path(args.poses).name if args.poses else 'Fig. 6 reference'}")
    print(f"wrote {path} ({path.stat().st_size / 1e6:.1f} MB, {t[-1] - t[0]:g} s at {args.fps:g} fps)")
    return 0


def _run(parser: argparse.ArgumentParser, run, argv: list[str] | None) -> int:
    args = parser.parse_args(argv)
    try:
        return run(args)
    except StewartDynError as exc:
        print(f"{parser.prog}: error: {exc}", file=sys.stderr)
        return 2


def main(argv: list[str] | None = None) -> int:
    """``stewart-dyn view``: live meshcat viewer of the platform."""
    parser = argparse.ArgumentParser(prog="stewart-dyn view", description=main.__doc__)
    return _run(add_view_arguments(parser), run_view, argv)


def main_animate(argv: list[str] | None = None) -> int:
    """Write a self-contained HTML animation of the platform (meshcat, opens offline)."""
    parser = argparse.ArgumentParser(prog="stewart-dyn animate", description=main_animate.__doc__)
    return _run(add_animate_arguments(parser), run_animate, argv)
