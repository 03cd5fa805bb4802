"""Property: a hand-edited model file either loads as a valid model or raises pinped's own error.

Random mutations of the shipped models (deleted elements, numbers replaced by garbage, negative,
NaN or huge values, renamed or unknown links, dropped attributes, duplicated elements, truncated
text) are fed to ``load_model``. Deterministic (``derandomize``) so CI sees the same cases every run.
"""
import copy
import math
import os
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pinped.errors import PinpedError
from pinped.model import load_model
from pinped.model.kinematics import solve_closure

MODELS = sorted((Path(__file__).resolve().parent.parent / "models").glob("*.urdf"))
ET.register_namespace("pinped", "urn:pinped")
EXAMPLES = int(os.environ.get("PINPED_FUZZ_EXAMPLES", "60"))

NUMBERS = st.one_of(
    st.sampled_from(["", "x", "nan", "NaN", "inf", "-inf", "0", "-0", "-1", "1e308", "-1e308", "1e-320",
                     "1 2", "0 0 0 0", "1,2,3", "--1", "0x10"]),
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.floats(-1e3, 1e3).map(lambda x: f"{x:.6g}"),
)
NAME_ATTRS = ("link", "to_link", "name", "coordinate", "joints")


def _names(root):
    return sorted({e.get(a) for e in root.iter() for a in ("name", "link") if e.get(a)})


@st.composite
def mutated(draw, text):
    """The model text after one to three random edits."""
    root = ET.fromstring(text)
    for _ in range(draw(st.integers(1, 3))):
        elements = list(root.iter())
        op = draw(st.sampled_from(["delete", "number", "rename", "drop", "duplicate"]))
        if op == "delete":
            parent = {c: p for p in root.iter() for c in p}
            e = elements[draw(st.integers(1, len(elements) - 1))]
            parent[e].remove(e)
        elif op == "duplicate":
            parent = {c: p for p in root.iter() for c in p}
            e = elements[draw(st.integers(1, len(elements) - 1))]
            parent[e].append(copy.deepcopy(e))
        else:
            pairs = [(e, a) for e in elements for a in sorted(e.attrib)
                     if op != "rename" or a in NAME_ATTRS]
            if not pairs:
                continue
            e, a = pairs[draw(st.integers(0, len(pairs) - 1))]
            if op == "drop":
                del e.attrib[a]
            elif op == "rename":
                e.set(a, draw(st.sampled_from(["nolink", "", e.get(a) + "_x"] + _names(root))))
            else:
                toks = e.get(a).split()
                if toks and draw(st.booleans()):
                    toks[draw(st.integers(0, len(toks) - 1))] = draw(NUMBERS)
                    e.set(a, " ".join(toks))
                else:
                    e.set(a, draw(NUMBERS))
    out = ET.tostring(root, encoding="unicode")
    if draw(st.integers(0, 9)) == 0:  # now and then, a file cut short
        out = out[: draw(st.integers(0, len(out) - 1))]
    return out


def assert_valid(model):
    """What the rest of pinped relies on in a loaded model."""
    pm = model.pin
    assert pm.nq == pm.nv == len(model.coordinate_names) > 0
    for i in range(pm.njoints):
        I = pm.inertias[i]
        assert math.isfinite(I.mass) and I.mass >= 0
        assert np.all(np.isfinite(I.lever)) and np.all(np.isfinite(I.inertia))
        assert np.all(np.isfinite(pm.jointPlacements[i].homogeneous))
    assert np.all(np.isfinite(pm.gravity.linear))
    assert np.all(np.isfinite(model.reference_pose))
    assert len(set(model.independent)) == len(model.independent) == model.dof > 0
    if model.loops:
        _, res = solve_closure(model, model.reference_pose)
        assert res <= 1e-8
    for m in model.muscles:
        for a in ("f_max", "l_opt", "l_slack", "v_max", "tau_rise", "tau_fall"):
            assert math.isfinite(getattr(m, a)) and getattr(m, a) > 0
        assert 0 <= m.pennation < math.pi / 2 and len(m.points) >= 2


@pytest.mark.filterwarnings("error")  # a warning would print a second line in the CLI
@pytest.mark.parametrize("path", MODELS, ids=lambda p: p.stem)
def test_mutated_models_load_or_raise_pinped_error(path, capfd):
    text = path.read_text()

    @settings(max_examples=EXAMPLES, deadline=None, derandomize=True, database=None,
              suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
    @given(mutated(text))
    def check(edited):
        try:
            model = load_model(None, text=edited)
        except PinpedError as e:
            msg = str(e)
            assert msg.startswith("<model>:") and "\n" not in msg, msg
        else:
            assert_valid(model)
        out, err = capfd.readouterr()
        assert out == "" and err == "", err  # nothing printed (urdfdom's messages are in the error)

    check()
