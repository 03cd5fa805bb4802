"""Bike-fit parameters of the bicycle-rider (pinped.model.bicycle, `pinped model bicycle-rider`):
the defaults give the shipped model, each parameter moves what it names, and fits the model cannot
pedal are refused with one line."""
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from pinped.errors import InputError
from pinped.model import load_model
from pinped.model.bicycle import BikeFit, bicycle_rider_urdf, check_fit, fit_from, make_bicycle_rider

ROOT = Path(__file__).resolve().parent.parent
SHIPPED = ROOT / "models" / "bicycle_rider.urdf"
NS = "{urn:pinped}"


def _cli(*args):
    return subprocess.run([sys.executable, "-c", "from pinped.cli import entry; entry()", *args],
                          capture_output=True, text=True, timeout=120)


def _loops(text):
    return {e.get("name"): e for e in ET.fromstring(text).findall(f"{NS}loop")}


def _muscle(text, name):
    return next(e for e in ET.fromstring(text).findall(f"{NS}muscle") if e.get("name") == name)


def test_defaults_regenerate_the_shipped_model():
    text, _ = bicycle_rider_urdf(BikeFit())
    assert text == SHIPPED.read_text()  # byte for byte, so numerically identical


def test_shipped_model_passes_the_check():
    rep = check_fit(load_model(SHIPPED))
    assert rep.closure_residual < 1e-10
    lo, hi = rep.ranges_deg["knee_r"]
    assert -126 < lo < -120 and hi < -15  # past the fitted range by 1.3 deg at top dead centre, within the margin
    assert 30 < rep.knee_flexion_bdc_deg < 50


def test_each_parameter_moves_what_it_names(tmp_path):
    fit = BikeFit(seat_height=0.655, seat_setback=0.21, crank_length=0.165, cleat_x=-0.01)
    model, rep = make_bicycle_rider(fit, out=tmp_path / "fit.urdf")
    text = (tmp_path / "fit.urdf").read_text()
    hip = model.pin.jointPlacements[model.pin.getJointId("hip_r")].translation
    assert np.allclose(hip[:2], [-0.21, 0.655])  # the hip joint centres sit at the seat
    loops = _loops(text)
    assert np.allclose([float(t) for t in loops["pedal_r"].get("xyz").split()][:2], [0, 0.165])
    mtp = np.array([float(t) for t in _loops(SHIPPED.read_text())["pedal_r"].get("to_xyz").split()])
    assert np.allclose([float(t) for t in loops["pedal_r"].get("to_xyz").split()], mtp + [-0.01, 0, 0])
    assert "bike fit" in text.splitlines()[1] and "crank_length=0.165" in text.splitlines()[1]
    assert rep.fit == fit and rep.closure_residual < 1e-8
    # the muscles, masses and other segments are the shipped ones
    shipped = load_model(SHIPPED)
    assert [m.l_opt for m in model.muscles] == [m.l_opt for m in shipped.muscles]
    assert np.allclose([i.mass for i in model.pin.inertias], [i.mass for i in shipped.pin.inertias])


def test_segment_scale_scales_the_segment_and_its_muscles():
    shipped = load_model(SHIPPED)
    text, _ = bicycle_rider_urdf(BikeFit(shank_scale=1.04))
    model = load_model(None, text=text)
    knee = lambda m, j: m.pin.jointPlacements[m.pin.getJointId(j)].translation  # noqa: E731
    assert np.allclose(knee(model, "ankle_r"), 1.04 * knee(shipped, "ankle_r"))
    assert np.allclose(knee(model, "knee_r"), knee(shipped, "knee_r"))  # the thigh is not scaled
    jid = model.pin.getJointId("knee_r")
    assert np.isclose(model.pin.inertias[jid].mass, shipped.pin.inertias[jid].mass)
    assert np.allclose(model.pin.inertias[jid].lever, 1.04 * shipped.pin.inertias[jid].lever)
    # a shank muscle's fibre and tendon grow with its musculotendon length at the upright pose; a
    # muscle that does not cross the shank keeps them
    from pinped.model.functions import muscle_path_function as path_function

    L0 = np.asarray(path_function(shipped)(np.zeros(shipped.nq))[0]).ravel()
    L1 = np.asarray(path_function(model)(np.zeros(model.nq))[0]).ravel()
    names = [m.name for m in model.muscles]
    for name in ("SOL_r", "GMAX_r"):
        i = names.index(name)
        assert np.isclose(model.muscles[i].l_opt / shipped.muscles[i].l_opt, L1[i] / L0[i], rtol=1e-9)
        assert np.isclose(model.muscles[i].l_slack / shipped.muscles[i].l_slack, L1[i] / L0[i], rtol=1e-9)
    sol, gmax = names.index("SOL_r"), names.index("GMAX_r")
    assert L1[sol] > L0[sol] and L1[gmax] == L0[gmax]


@pytest.mark.parametrize("values, message", [
    (dict(seat_height=0.74), "the l foot cannot reach its pedal at crank 180 deg"),
    (dict(seat_height=0.69), "the feet cannot stay on the pedals at crank"),
    (dict(seat_height=0.63), "knee_r reaches -12"),
    (dict(seat_height=2.0), "seat_height = 2 is outside [0.3, 1.2] (m)"),
    (dict(saddle_height=0.7), "unknown fit parameter 'saddle_height'"),
])
def test_fits_the_model_cannot_pedal_are_refused(values, message):
    with pytest.raises(InputError) as e:
        make_bicycle_rider(fit_from(**values))
    assert message in str(e.value) and "\n" not in str(e.value)


def test_cli_writes_a_checked_model_or_refuses(tmp_path):
    out = tmp_path / "my_bike.urdf"
    r = _cli("model", "bicycle-rider", "--seat-height", "0.67", "--crank-length", "0.175", "--out", str(out))
    assert r.returncode == 0, r.stderr
    assert "seat: hip joint centre 0.6700 m above" in r.stdout and f"wrote {out}" in r.stdout
    assert np.isclose(float(_loops(out.read_text())["pedal_r"].get("xyz").split()[1]), 0.175)
    bad = tmp_path / "bad.urdf"
    r = _cli("model", "bicycle-rider", "--seat-height", "0.74", "--out", str(bad))
    assert r.returncode == 2 and not bad.exists()
    assert r.stderr.startswith("pinped: error: bicycle-rider (seat_height 0.74): ") and r.stderr.count("\n") == 1
    r = _cli("model", "bicycle-rider", "--out", str(tmp_path / "default.urdf"))
    assert r.returncode == 0 and (tmp_path / "default.urdf").read_text() == SHIPPED.read_text()
