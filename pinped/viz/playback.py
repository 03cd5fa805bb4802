"""meshcat playback of a solution: live in the browser (:func:`play_live`, server on 127.0.0.1 only)
or as a standalone HTML file that plays from disk (:func:`write_html`, :mod:`pinped.viz.html`).

The scene (:class:`pinped.viz.scene.Scene`) lives under ``/meshcat/pinped``, whose transform turns
the model frame (OpenSim, y up) into meshcat's z-up world and puts the centre of the first pose at
the origin, where meshcat's camera looks; the camera looks at the model's right side (the sagittal
view). Segments: ``pinped/model/visuals/<geometry>``; pedal pins: ``pinped/pedals/<loop>``; muscles:
``pinped/muscles/<muscle>/<segment>``, coloured by activation (blue 0 -> red 1), with the colour bar
``pinped/hud/colorbar``; the time and crank-angle readout: ``pinped/hud/readout/<node>``, one
textured plane per node, the current one visible. For a bicycle model (:mod:`pinped.viz.bike`):
``pinped/bike/{saddle, seat_tube, crank_circle, chainring, ground}`` (fixed) and
``pinped/bike/{crank_r, crank_l, pedal_r, pedal_l}`` (moving).
"""
from __future__ import annotations

import contextlib
import io
import logging
import math
import time

import numpy as np

from ..errors import InputError
from ..io import atomic
from . import labels
from .bike import CHAINRING_RADIUS, CRANK_RADIUS, PEDAL, SADDLE, TUBE_RADIUS, Bike, torus
from .scene import NEUTRAL, Scene, activation_color, cylinder_pose

log = logging.getLogger(__name__)

ROOT = "pinped"
#: model frame (y up) -> meshcat world (z up): rotation of +90 deg about x
MODEL_TO_WORLD = np.array([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]])
MUSCLE_RADIUS = 0.011  # m
PIN_RADIUS = 0.02  # m
MAX_FPS = 60.0
#: pixels per metre of the text and colour-bar planes
HUD_PX_PER_M = 700.0
BACKGROUND = ([1.0, 1.0, 1.0], [0.82, 0.85, 0.88])  # top, bottom colours
COLORS = {"saddle": 0x303030, "seat_tube": 0x2f6f4f, "crank_circle": 0x909090, "chainring": 0x505050,
          "ground": 0x8a9a7a, "crank": 0x202020, "pedal": 0x404040}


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
        self.bike = Bike.of(self.scene.model)
        ic = list(model.coordinate_names).index("crank") if "crank" in model.coordinate_names else None
        self.readouts = [labels.readout_text(t - self.time[0], None if ic is None else q[ic])
                         for t, q in zip(self.time, self.q)]

    @property
    def duration(self) -> float:
        return float(self.time[-1] - self.time[0])

    def poses(self, q, activations) -> list:
        """[(path, pose, rgb or None)] of every moving object at q with the given activations."""
        out = [(f"{ROOT}/model/visuals/{name}", pose, None) for name, pose in self.scene.segment_poses(q)]
        paths, pins = self.scene.points(q)
        for name, pts, a in zip(self.scene.muscle_names, paths, activations):
            rgb = NEUTRAL if a is None else activation_color(a)
            out += [(f"{ROOT}/muscles/{name}/{k}", cylinder_pose(pts[k], pts[k + 1]), rgb)
                    for k in range(len(pts) - 1)]
        out += [(f"{ROOT}/pedals/{name}", (p, np.eye(3), np.ones(3)), None)
                for name, p in zip(self.scene.loop_names, pins)]
        if self.bike is not None:
            for name, what in self.bike.moving(q, pins):
                pose = cylinder_pose(*what) if name.startswith("crank") else what
                out.append((f"{ROOT}/bike/{name}", pose, None))
        return out

    def frame(self, k) -> list:
        return self.poses(self.q[k], [None if a is None else a[k] for a in self.activation])

    def node_at(self, t) -> int:
        """Index of the node nearest time t (s, wrapped into the solution's interval)."""
        t = self.time[0] + (t - self.time[0]) % self.duration if self.duration > 0 else self.time[0]
        return int(np.argmin(np.abs(self.time - t)))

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
        if self.bike is not None:
            pts = np.vstack([pts, self.bike.static_points()])
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        centre = 0.5 * (lo + hi)
        root = np.eye(4)
        root[:3, :3] = MODEL_TO_WORLD
        root[:3, 3] = -MODEL_TO_WORLD @ centre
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
        if self.bike is not None:
            self._load_bike(vis, g)
        self._load_hud(vis, g, lo, hi)
        # camera to the model's right (meshcat -y), the scene and the hud planes beside it in view
        # (meshcat's camera: 75 deg vertical field of view)
        extent = max(float(hi[1] - lo[1]) + 0.3, 0.75 * (float(hi[0] - lo[0]) + 0.8))
        vis["/Cameras/default/rotated/<object>"].set_property("position", [0.0, 0.0, max(1.0, 0.8 * extent)])
        vis["/Background"].set_property("top_color", BACKGROUND[0])
        vis["/Background"].set_property("bottom_color", BACKGROUND[1])
        for helper in ("/Grid", "/Axes"):
            vis[helper].set_property("visible", False)

    def _load_bike(self, vis, g):
        b = self.bike
        lam = lambda c: g.MeshLambertMaterial(color=c)  # noqa: E731
        z_r = max(z for _, z, _ in b.pins)
        a = b.axis
        if b.seat is not None:
            vis[f"{ROOT}/bike/saddle"].set_object(g.Box(SADDLE), lam(COLORS["saddle"]))
            vis[f"{ROOT}/bike/saddle"].set_transform(_matrix((b.saddle, np.eye(3), np.ones(3))))
            bottom = b.saddle - [0.0, SADDLE[1] / 2, 0.0]
            vis[f"{ROOT}/bike/seat_tube"].set_object(g.Cylinder(1.0, TUBE_RADIUS), lam(COLORS["seat_tube"]))
            vis[f"{ROOT}/bike/seat_tube"].set_transform(_matrix(cylinder_pose(a, bottom)))
        verts, faces = torus(b.radius, 0.004)
        vis[f"{ROOT}/bike/crank_circle"].set_object(g.TriangularMeshGeometry(verts, faces), lam(COLORS["crank_circle"]))
        vis[f"{ROOT}/bike/crank_circle"].set_transform(_matrix((a + [0, 0, z_r], np.eye(3), np.ones(3))))
        ring = np.array([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]])  # cylinder axis y -> z
        vis[f"{ROOT}/bike/chainring"].set_object(g.Cylinder(0.006, CHAINRING_RADIUS), lam(COLORS["chainring"]))
        vis[f"{ROOT}/bike/chainring"].set_transform(_matrix((a + [0, 0, z_r - 0.03], ring, np.ones(3))))
        vis[f"{ROOT}/bike/ground"].set_object(g.Box([3.0, 0.015, 0.03]), lam(COLORS["ground"]))
        vis[f"{ROOT}/bike/ground"].set_transform(
            _matrix((np.array([a[0], b.ground_y - 0.006, 0.0]), np.eye(3), np.ones(3))))
        for name, _, _ in b.pins:
            side = name.split("_")[-1]
            vis[f"{ROOT}/bike/crank_{side}"].set_object(g.Cylinder(1.0, CRANK_RADIUS), lam(COLORS["crank"]))
            vis[f"{ROOT}/bike/pedal_{side}"].set_object(g.Box(PEDAL), lam(COLORS["pedal"]))

    def _plane(self, vis, g, path, png, size, centre):
        """A textured plane (the image upright, facing the camera) of ``size`` px at ``centre``."""
        w, h = (s / HUD_PX_PER_M for s in size)
        tex = g.ImageTexture(g.PngImage(png))
        vis[path].set_object(g.Box([w, h, 0.002]), g.MeshBasicMaterial(map=tex))
        vis[path].set_transform(_matrix((np.asarray(centre, float), np.eye(3), np.ones(3))))
        return w, h

    def _load_hud(self, vis, g, lo, hi):
        """The colour bar (right of the scene, if there are muscles) and the readout planes (above)."""
        z = hi[2] + 0.05
        if self.scene.muscle_names:
            png, size = labels.colorbar_png(activation_color)
            w, h = (s / HUD_PX_PER_M for s in size)
            self._plane(vis, g, f"{ROOT}/hud/colorbar", png, size, [hi[0] + 0.08 + w / 2, 0.5 * (lo[1] + hi[1]), z])
        for k, text in enumerate(self.readouts):
            png, size = labels.text_png(text)
            w, h = (s / HUD_PX_PER_M for s in size)
            path = f"{ROOT}/hud/readout/{k}"
            self._plane(vis, g, path, png, size, [lo[0] + w / 2, hi[1] + 0.06 + h / 2, z])
            if k:
                vis[path].set_property("visible", False)
        self._shown = 0

    def show_readout(self, vis, k):
        """Make the readout of node k the visible one (after ``load``; for a pose sent by ``show``)."""
        if k != self._shown:
            vis[f"{ROOT}/hud/readout/{self._shown}"].set_property("visible", False)
            vis[f"{ROOT}/hud/readout/{k}"].set_property("visible", True)
            self._shown = k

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
        last = len(self.time) - 1
        for j in range(len(self.time)):
            # readout j: shown from frame j to frame j + 1 (boolean tracks step); keys at the first
            # and the last frame too, so that its clip lasts the whole motion
            keys = {0: j == 0, j: True, last: j == last}
            if j < last:
                keys[j + 1] = False
            for k in sorted(keys):
                with anim.at_frame(vis, k) as f:
                    f[f"{ROOT}/hud/readout/{j}"].set_property("visible", "boolean", keys[k])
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


def play_live(solution, model=None, loops=None, echo=None):
    """Serve the scene on 127.0.0.1 and play the motion at real time, ``loops`` times (None: until
    Ctrl-C). Frames are interpolated at wall-clock time, at most MAX_FPS per second; the readout
    shows the nearest node. ``echo(line)`` gets the viewer's address (default: the
    ``pinped.viz.playback`` logger, INFO)."""
    echo = echo or log.info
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
            pb.show_readout(vis, pb.node_at(t))
            time.sleep(max(0.0, 1.0 / MAX_FPS - (time.perf_counter() - t0 - t)))
