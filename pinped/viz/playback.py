"""meshcat playback of a solution: live in the browser (:func:`play_live`, server on 127.0.0.1 only)
or as a standalone HTML file that plays from disk (:func:`write_html`, :mod:`pinped.viz.html`).

The scene (:class:`pinped.viz.scene.Scene`) lives under ``/meshcat/pinped``, whose transform turns
the model frame (OpenSim, y up) into meshcat's z-up world and puts the centre of the first pose at
the origin, where meshcat's camera looks; the camera looks at the model's right side. Segments:
``pinped/model/visuals/<geometry>``; pedal pins: ``pinped/pedals/<loop>``; muscles:
``pinped/muscles/<muscle>/<segment>``, coloured by activation (blue 0 -> red 1).
"""
from __future__ import annotations

import contextlib
import io
import math
import time

import numpy as np

from ..errors import InputError
from ..io import atomic
from .scene import NEUTRAL, Scene, activation_color, cylinder_pose

ROOT = "pinped"
#: model frame (y up) -> meshcat world (z up): rotation of +90 deg about x
MODEL_TO_WORLD = np.array([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]])
MUSCLE_RADIUS = 0.006  # m
PIN_RADIUS = 0.02  # m
MAX_FPS = 60.0


def _matrix(pose, with_scale=True):
    p, R, s = pose
    T = np.eye(4)
    T[:3, :3] = R * s[None, :] if with_scale else R
    T[:3, 3] = p
    return T


class Playback:
    """A solution with its model, ready to draw: ``time`` (N,), ``q`` (N, n), and per scene muscle
    its activation column (or None when the solution has no activation for it)."""

    def __init__(self, solution, model=None):
        from ..model import load_model

        if model is None:
            if not solution.model_path:
                raise InputError(f"{solution.problem}: the result does not name its model file (summary.json 'model')")
            model = load_model(solution.model_path)
        if list(model.coordinate_names) != list(solution.coordinate_names):
            raise InputError(f"{model.where}: coordinates {', '.join(model.coordinate_names)} do not match the "
                             f"solution's ({', '.join(solution.coordinate_names)})")
        self.scene = Scene(model)
        self.time = np.asarray(solution.time, float)
        self.q = np.asarray(solution.q, float)
        if not np.all(np.isfinite(self.q)) or len(self.time) < 2:
            raise InputError(f"{solution.problem}: the solution has non-finite coordinates or fewer than 2 "
                             f"nodes; nothing to play ({solution.status})")
        names = list(solution.muscle_names)
        act = np.asarray(solution.activation, float).reshape(len(self.time), len(names))
        self.activation = [act[:, names.index(m)] if m in names else None for m in self.scene.muscle_names]

    @property
    def duration(self) -> float:
        return float(self.time[-1] - self.time[0])

    def poses(self, q, activations) -> list:
        """[(path, pose, rgb or None)] of every drawn object at q with the given activations."""
        out = [(f"{ROOT}/model/visuals/{name}", pose, None) for name, pose in self.scene.segment_poses(q)]
        paths, pins = self.scene.points(q)
        for name, pts, a in zip(self.scene.muscle_names, paths, activations):
            rgb = NEUTRAL if a is None else activation_color(a)
            out += [(f"{ROOT}/muscles/{name}/{k}", cylinder_pose(pts[k], pts[k + 1]), rgb)
                    for k in range(len(pts) - 1)]
        out += [(f"{ROOT}/pedals/{name}", (p, np.eye(3), np.ones(3)), None)
                for name, p in zip(self.scene.loop_names, pins)]
        return out

    def frame(self, k) -> list:
        return self.poses(self.q[k], [None if a is None else a[k] for a in self.activation])

    def at_time(self, t) -> list:
        """Poses at time t (s, wrapped into the solution's interval), linearly interpolated."""
        t = self.time[0] + (t - self.time[0]) % self.duration if self.duration > 0 else self.time[0]
        k = int(np.clip(np.searchsorted(self.time, t) - 1, 0, len(self.time) - 2))
        w = (t - self.time[k]) / (self.time[k + 1] - self.time[k])
        q = (1 - w) * self.q[k] + w * self.q[k + 1]
        acts = [None if a is None else (1 - w) * a[k] + w * a[k + 1] for a in self.activation]
        return self.poses(q, acts)

    def load(self, vis):
        """Create the scene's objects in meshcat visualizer ``vis`` and set the camera."""
        import meshcat.geometry as g
        from pinocchio.visualize import MeshcatVisualizer

        first = self.frame(0)
        pts = np.array([pose[0] for _, pose, _ in first])
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        root = np.eye(4)
        root[:3, :3] = MODEL_TO_WORLD
        root[:3, 3] = -MODEL_TO_WORLD @ (0.5 * (lo + hi))
        vis[ROOT].set_transform(root)
        viz = MeshcatVisualizer(self.scene.model.pin, None, self.scene.visual)
        viz.initViewer(viewer=vis[ROOT])
        viz.loadViewerModel(rootNodeName="model")
        for name, path in zip(self.scene.muscle_names, self.scene.points(self.q[0])[0]):
            for k in range(len(path) - 1):
                vis[f"{ROOT}/muscles/{name}/{k}"].set_object(
                    g.Cylinder(1.0, MUSCLE_RADIUS), g.MeshLambertMaterial(color=0xffffff))
        for name in self.scene.loop_names:
            vis[f"{ROOT}/pedals/{name}"].set_object(g.Sphere(PIN_RADIUS), g.MeshLambertMaterial(color=0x202020))
        # camera 1.6 x the pose's extent (at least 1 m) to the model's right (meshcat -y)
        vis["/Cameras/default/rotated/<object>"].set_property(
            "position", [0.0, 0.0, max(1.0, 1.6 * float(np.max(hi - lo)))])
        for helper in ("/Grid", "/Axes"):
            vis[helper].set_property("visible", False)

    def show(self, vis, poses):
        """Send one pose of every object to a live visualizer."""
        for path, pose, rgb in poses:
            vis[path].set_transform(_matrix(pose))
            if rgb is not None:
                vis[path].set_property("color", [*map(float, rgb), 1.0])

    def animation(self, vis):
        """A meshcat Animation with one keyframe per node (frame k at time t_k)."""
        from meshcat.animation import Animation

        fps = (len(self.time) - 1) / self.duration
        anim = Animation(default_framerate=fps)
        for k in range(len(self.time)):
            with anim.at_frame(vis, k) as f:
                for path, pose, rgb in self.frame(k):
                    f[path].set_transform(_matrix(pose, with_scale=False))
                    if not np.allclose(pose[2], 1.0):
                        f[path].set_property("scale", "vector3", [float(x) for x in pose[2]])
                    if rgb is not None:  # meshcat keeps a node's mesh in its child "<object>"
                        f[f"{path}/<object>"].set_property("material.color", "color", [float(x) for x in rgb])
        return anim


def _live_visualizer(server):
    import meshcat

    with contextlib.redirect_stdout(io.StringIO()):  # meshcat prints its URL; we say it ourselves
        return meshcat.Visualizer(zmq_url=server.zmq_url)


def write_html(solution, path, model=None):
    """Write a standalone HTML file that plays the solution in a loop, from disk (no server)."""
    import meshcat

    from .html import HtmlWindow

    pb = Playback(solution, model)
    vis = meshcat.Visualizer(window=HtmlWindow(title=f"pinped: {solution.problem}"))
    pb.load(vis)
    pb.show(vis, pb.frame(0))
    vis.set_animation(pb.animation(vis), play=True, repetitions=math.inf)
    atomic.write_text(path, vis.static_html())
    return path


def play_live(solution, model=None, loops=None, echo=print):
    """Serve the scene on 127.0.0.1 and play the motion at real time, ``loops`` times (None: until
    Ctrl-C). Frames are interpolated at wall-clock time, at most MAX_FPS per second."""
    from .server import LocalServer

    pb = Playback(solution, model)
    with LocalServer() as srv:
        vis = _live_visualizer(srv)
        pb.load(vis)
        echo(f"meshcat viewer (this machine only): {srv.web_url}  (Ctrl-C to stop)")
        t0 = time.perf_counter()
        while True:
            t = time.perf_counter() - t0
            if loops is not None and t >= loops * pb.duration:
                break
            pb.show(vis, pb.at_time(t))
            time.sleep(max(0.0, 1.0 / MAX_FPS - (time.perf_counter() - t0 - t)))
