"""meshcat playback: the scene geometry, the localhost-only server, and the standalone HTML file as
headless Chromium renders it (non-blank, pose changes over time, no JavaScript errors)."""
import os
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from pinped.viz.scene import Scene, activation_color, cylinder_pose
from test_figures import kinematic_solution

CHROMIUM_FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--enable-unsafe-swiftshader", "--disable-quic",
                  "--no-first-run", "--disable-background-networking", "--disable-component-update",
                  "--disable-sync", "--enable-logging=stderr", "--v=0", "--window-size=800,600"]
#: console lines of software WebGL that are not errors of the page
BENIGN = ("GL Driver Message", "Automatic fallback to software WebGL")


@pytest.fixture(scope="module")
def bicycle():
    """The bicycle-rider model turning its crank once, with activations for its 18 muscles."""
    from pinped.model import load_model

    from conftest import MODELS

    model = load_model(MODELS / "bicycle_rider.urdf")
    return model, kinematic_solution("bicycle_rider.urdf", muscles=[m.name for m in model.muscles])


def test_cylinder_pose_spans_the_segment():
    p0, p1 = np.array([0.1, -0.2, 0.3]), np.array([-0.05, 0.4, 0.2])
    c, R, s = cylinder_pose(p0, p1)
    assert np.allclose(R.T @ R, np.eye(3)) and np.isclose(np.linalg.det(R), 1.0)
    half = R @ (s * np.array([0.0, 0.5, 0.0]))  # meshcat's unit cylinder: axis y, height 1
    assert np.allclose(c + half, p1) and np.allclose(c - half, p0)
    assert np.allclose(activation_color(0.0), [0.25, 0.35, 0.85])
    assert np.allclose(activation_color(2.0), [0.9, 0.1, 0.1])  # clipped to 1


def test_scene_muscle_paths_and_pedal_pins(bicycle):
    import casadi as ca

    from pinped.model.kinematics import SymbolicKinematics
    from pinped.muscles.path import path_points

    model, sol = bicycle
    scene = Scene(model)
    q = sol.q[7]
    paths, pins = scene.points(q)
    assert scene.muscle_names == [m.name for m in model.muscles] and len(paths) == 18
    qs = ca.SX.sym("q", model.nq)
    kin = SymbolicKinematics(model, qs)
    for muscle, pts in zip(model.muscles, paths):
        direct = ca.Function("p", [qs], [ca.horzcat(*path_points(kin, muscle))])(q)
        assert np.allclose(pts, np.asarray(direct).T, atol=1e-14)
    crank = sol.q[7, model.coordinate_index("crank")]
    assert np.allclose(np.linalg.norm(pins[:, :2], axis=1), 0.17)  # pedal spindles on the crank
    assert np.isclose(np.arctan2(pins[0, 0], pins[0, 1]), crank)  # right pedal: 0 at top, forward = +x first
    names = [n for n, _ in scene.segment_poses(q)]
    assert {"crank_0", "thigh_r_0", "shank_l_0", "foot_r_0"} <= set(names)


def _listening_sockets():
    """(address, port) of the TCP sockets in LISTEN state that this process owns (from /proc)."""
    inodes = set()
    for fd in os.listdir("/proc/self/fd"):
        try:
            link = os.readlink(f"/proc/self/fd/{fd}")
        except OSError:
            continue
        m = re.fullmatch(r"socket:\[(\d+)\]", link)
        if m:
            inodes.add(m.group(1))
    out = []
    for table, size in (("/proc/net/tcp", 8), ("/proc/net/tcp6", 32)):
        for line in Path(table).read_text().splitlines()[1:]:
            f = line.split()
            if f[3] == "0A" and f[9] in inodes:  # 0A = LISTEN
                addr, port = f[1].split(":")
                out.append((addr, int(port, 16)))
    return out


def test_live_server_listens_on_localhost_only(bicycle):
    import meshcat

    from pinped.viz.playback import Playback
    from pinped.viz.server import LocalServer

    model, sol = bicycle
    before = set(_listening_sockets())
    with LocalServer() as srv:
        mine = set(_listening_sockets()) - before
        web_port = int(srv.web_url.split(":")[2].split("/")[0])
        zmq_port = int(srv.zmq_url.rsplit(":", 1)[1])
        assert {p for _, p in mine} == {web_port, zmq_port}
        assert all(addr == "0100007F" for addr, _ in mine), mine  # 127.0.0.1, no IPv6 / 0.0.0.0
        assert srv.web_url.startswith("http://127.0.0.1:")
        vis = meshcat.Visualizer(zmq_url=srv.zmq_url)
        pb = Playback(sol, model)
        pb.load(vis)
        pb.show(vis, pb.at_time(0.37))
    for _ in range(50):  # ZeroMQ releases a closed socket's port from its own I/O thread
        if not set(_listening_sockets()) - before:
            break
        time.sleep(0.05)
    assert not set(_listening_sockets()) - before


def test_play_live_runs_at_real_time_on_localhost(bicycle):
    from pinped.viz.playback import play_live

    model, sol = bicycle
    said = []
    t0 = time.perf_counter()
    play_live(sol, model, loops=1, echo=said.append)
    assert time.perf_counter() - t0 >= sol.time[-1]  # one cycle of the motion took its own duration
    assert len(said) == 1 and "http://127.0.0.1:" in said[0]


def test_unplayable_solution_is_an_input_error(bicycle):
    import dataclasses

    from pinped.errors import InputError
    from pinped.viz.playback import Playback

    model, sol = bicycle
    bad = dataclasses.replace(sol, q=np.where(sol.time[:, None] > 0.5, np.nan, sol.q))
    with pytest.raises(InputError, match="non-finite coordinates"):
        Playback(bad, model)
    with pytest.raises(InputError, match="do not match"):
        Playback(kinematic_solution(), model)


def test_at_time_interpolates_and_wraps(bicycle):
    from pinped.viz.playback import Playback

    model, sol = bicycle
    pb = Playback(sol, model)
    t = 0.5 * (sol.time[3] + sol.time[4])
    mid = dict((p, pose[0]) for p, pose, _ in pb.at_time(t + 2 * pb.duration))
    a, b = (dict((p, pose[0]) for p, pose, _ in pb.frame(k)) for k in (3, 4))
    crank = "pinped/model/visuals/crank_0"
    assert np.linalg.norm(mid[crank] - 0.5 * (a[crank] + b[crank])) < 0.01  # 18 deg chord of a 0.09 m offset


def _chromium():
    """The Chromium executable. Without one the test is skipped, except under CI (the CI environment
    variable set, as by .ci/run, which installs Chromium), where it fails."""
    exe = shutil.which("chromium") or shutil.which("chromium-browser")
    if exe is None:
        why = ("headless Chromium not found (neither 'chromium' nor 'chromium-browser' on PATH): install the "
               "Debian package 'chromium' (apt-get install -y chromium) to run this test")
        if os.environ.get("CI", "").lower() not in ("", "0", "false", "no"):
            pytest.fail(f"{why}; it is required when CI is set")
        pytest.skip(why)
    return exe


def _screenshots(exe, jobs, tmp_path):
    """Screenshot each (url, virtual-time budget in ms) in parallel Chromium processes; returns the
    images (H, W, 3) and, per run, the console lines that are not known-benign."""
    procs = []
    for k, (url, budget) in enumerate(jobs):
        png = tmp_path / f"shot{k}.png"
        cmd = [exe, *CHROMIUM_FLAGS, f"--user-data-dir={tmp_path / f'profile{k}'}",
               f"--virtual-time-budget={budget}", f"--screenshot={png}", url]
        procs.append((subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True), png))
    shots, logs = [], []
    for proc, png in procs:
        _, err = proc.communicate(timeout=120)
        assert png.exists(), f"Chromium wrote no screenshot:\n{err[-2000:]}"
        shots.append(np.asarray(Image.open(png).convert("RGB"), float))
        logs.append([ln for ln in err.splitlines() if ":CONSOLE" in ln and not any(b in ln for b in BENIGN)])
    return shots, logs


def _commands(html_text):
    """The meshcat commands a page written by pinped.viz.html replays, decoded."""
    import base64
    import json

    import umsgpack

    encoded = json.loads(re.search(r"var commands = (\[.*?\]);", html_text, re.S).group(1))
    return [umsgpack.unpackb(base64.b64decode(c)) for c in encoded]


#: the objects a bicycle playback draws besides the model's own (pinped.viz.playback), each checked
#: to be drawn by hiding it
ELEMENTS = {"saddle": ["bike/saddle"], "seat tube": ["bike/seat_tube"], "crank circle": ["bike/crank_circle"],
            "chainring": ["bike/chainring"], "ground": ["bike/ground"], "cranks": ["bike/crank_r", "bike/crank_l"],
            "pedals": ["bike/pedal_r", "bike/pedal_l"], "muscles": ["muscles"], "colour bar": ["hud/colorbar"],
            "readout": ["hud/readout/7"]}


def _static_page(pb, k, hidden, path):
    """A page showing frame k without animation, the objects ``hidden`` (paths under pinped/) hidden."""
    import meshcat

    from pinped.viz.html import HtmlWindow

    vis = meshcat.Visualizer(window=HtmlWindow())
    pb.load(vis)
    pb.show(vis, pb.frame(k))
    if k != 0:
        vis["pinped/hud/readout/0"].set_property("visible", False)
        vis[f"pinped/hud/readout/{k}"].set_property("visible", True)
    for h in hidden:
        vis[f"pinped/{h}"].set_property("visible", False)
    path.write_text(vis.static_html())
    return path.as_uri()


def test_standalone_html_plays_in_headless_chromium(bicycle, tmp_path):
    from pinped.viz.playback import Playback, write_html

    exe = _chromium()
    model, sol = bicycle
    html = write_html(sol, tmp_path / "play.html", model=model)
    assert not re.search(r"(https?|wss?)://", Path(html).read_text().split("<script>")[0])
    pb = Playback(sol, model)
    jobs = [(Path(html).as_uri(), 1000), (Path(html).as_uri(), 1500),
            (_static_page(pb, 7, [], tmp_path / "full.html"), 500),
            (_static_page(pb, 7, ["model", "muscles", "pedals", "bike", "hud"], tmp_path / "blank.html"), 500)]
    jobs += [(_static_page(pb, 7, paths, tmp_path / f"hide{j}.html"), 500) for j, paths in enumerate(ELEMENTS.values())]
    shots, logs = [], []
    # 2 Chromium processes at a time, one a core: with 4 on the 2-core machine under other load, the
    # readout once did not change between the two animated screenshots (the rest of the scene did)
    for b in range(0, len(jobs), 2):
        s, lg = _screenshots(exe, jobs[b:b + 2], tmp_path / f"batch{b}")
        shots += s
        logs += lg
    assert logs == [[]] * len(jobs), logs  # no JavaScript error or warning of any page
    s1, s2, full, blank, *hidden = shots
    changed = lambda a, b: np.any(np.abs(a - b) > 40, axis=2)  # noqa: E731
    assert np.mean(changed(s1, blank)) > 0.05 and np.mean(changed(s2, blank)) > 0.05  # the scene rendered
    assert np.mean(changed(s1, s2)) > 0.01  # and moved between the two times
    for (what, _), im in zip(ELEMENTS.items(), hidden):
        assert np.mean(changed(full, im)) > 2e-4, f"{what} is not drawn"  # hiding it changes the picture
    area = dict(zip(ELEMENTS, (np.mean(changed(full, im)) for im in hidden)))
    assert area["muscles"] > 0.01  # muscles thick enough to see: > 1 % of the picture (800 x 600)
    reddish = lambda im: (im[..., 0] > 180) & (im[..., 1] < 100) & (im[..., 2] < 100)  # noqa: E731
    bluish = lambda im: (im[..., 2] > 150) & (im[..., 0] < 120) & (im[..., 1] < 140)  # noqa: E731
    bar = changed(full, hidden[list(ELEMENTS).index("colour bar")])
    assert np.any(bar & reddish(full)) and np.any(bar & bluish(full))  # the colour bar spans blue to red
    assert np.mean(reddish(s1)) > 1e-4 and not np.any(reddish(blank))  # muscles near full activation are red
    # the readout: where hiding it changes the picture, the two times of the animation differ too
    box = changed(full, hidden[list(ELEMENTS).index("readout")])
    rows, cols = np.flatnonzero(box.any(axis=1)), np.flatnonzero(box.any(axis=0))
    region = (slice(rows[0], rows[-1] + 1), slice(cols[0], cols[-1] + 1))
    assert rows[-1] < full.shape[0] / 4  # above the rider
    assert np.mean(changed(s1[region], s2[region])) > 0.01  # the time and crank angle changed


def test_default_view_is_the_right_side(bicycle):
    """The camera sits on the model's +z axis (its right side), looking at the sagittal plane."""
    import meshcat

    from pinped.viz.html import HtmlWindow
    from pinped.viz.playback import Playback

    model, sol = bicycle
    win = HtmlWindow()
    Playback(sol, model).load(meshcat.Visualizer(window=win))
    import umsgpack

    cmds = [umsgpack.unpackb(c) for c in win.commands]
    cam = [c for c in cmds if c["type"] == "set_property" and c["path"] == "/Cameras/default/rotated/<object>"]
    x, y, z = cam[-1]["value"]
    assert x == 0 and y == 0 and z > 0.5  # meshcat's "rotated" camera frame: +z = world -y = the model's +z


def test_bike_geometry_from_the_model(bicycle, tmp_path):
    from pinped.model.bicycle import BikeFit, make_bicycle_rider
    from pinped.viz.bike import Bike

    model, sol = bicycle
    b = Bike.of(model)
    assert np.allclose(b.axis, 0) and np.isclose(b.radius, 0.17)
    assert np.allclose(b.seat[:2], [-0.2038, 0.6664])  # the hip joint centres (both legs: z cancels)
    moving = dict(b.moving(sol.q[3], Scene(model).points(sol.q[3])[1]))
    p0, p1 = moving["crank_r"]
    assert np.isclose(np.linalg.norm((p1 - p0)[:2]), 0.17)
    other, _ = make_bicycle_rider(BikeFit(crank_length=0.16, seat_height=0.655), out=tmp_path / "b.urdf")
    b2 = Bike.of(other)
    assert np.isclose(b2.radius, 0.16) and np.allclose(b2.seat[:2], [-0.2038, 0.655])
    assert Bike.of(load_two_link()) is None


def load_two_link():
    from pinped.model import load_model

    from conftest import MODELS

    return load_model(MODELS / "two_link_arm.urdf")


def test_play_command_writes_html(tmp_path):
    sol = kinematic_solution()
    out = sol.save(tmp_path / "sp")
    r = subprocess.run([sys.executable, "-c", "from pinped.cli import entry; entry()", "play", str(out),
                        "--html", str(tmp_path / "sp.html")], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    cmds = _commands((tmp_path / "sp.html").read_text())
    created = {c["path"] for c in cmds if c["type"] == "set_object"}
    segments = {f"/meshcat/pinped/model/visuals/{g}" for g in
                ("crank_0", "thigh_r_0", "shank_r_0", "shank_r_1", "thigh_l_0", "shank_l_0", "shank_l_1")}
    pins = {"/meshcat/pinped/pedals/pedal_r", "/meshcat/pinped/pedals/pedal_l"}
    bike = {f"/meshcat/pinped/bike/{b}" for b in ("saddle", "seat_tube", "crank_circle", "chainring", "ground",
                                                   "crank_r", "crank_l", "pedal_r", "pedal_l")}
    readouts = {f"/meshcat/pinped/hud/readout/{k}" for k in range(sol.nodes)}
    assert segments | pins | bike | readouts == created  # no muscles: no colour bar
    anim = cmds[-1]
    assert anim["type"] == "set_animation" and anim["options"]["repetitions"] == float("inf")
    clips = {a["path"]: a["clip"] for a in anim["animations"]}
    moving = {f"/meshcat/pinped/bike/{b}" for b in ("crank_r", "crank_l", "pedal_r", "pedal_l")}
    assert set(clips) == segments | pins | moving | readouts
    crank = clips["/meshcat/pinped/model/visuals/crank_0"]
    times = [k["time"] / crank["fps"] for k in crank["tracks"][0]["keys"]]
    assert np.allclose(times, sol.time)  # one keyframe per node, at the node's time: real time
    for k in (0, 5, sol.nodes - 1):  # readout k visible from node k to node k + 1, every clip the whole motion
        keys = clips[f"/meshcat/pinped/hud/readout/{k}"]["tracks"][0]["keys"]
        shown = {round(key["time"]): key["value"] for key in keys}
        assert shown[k] is True and all(v is False for j, v in shown.items() if j != k)
        assert max(shown) == sol.nodes - 1
