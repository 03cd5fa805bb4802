"""pinped.describe: the problem summary and the node-layout table agree with the transcription."""
import numpy as np

from pinped import goals
from pinped.describe import describe, layout_rows, layout_table
from pinped.problem import Problem
from pinped.transcription import Transcription


def _problem(di_model):
    p = Problem(di_model, 2.0, 11, name="demo")
    p.add_torque("slider", -3.0, 4.0)
    p.bound("v:slider", lower=-1.5)
    p.initial("q:slider", 0.25)
    p.final("v:slider", 1.0)
    p.periodic(["q:slider"], {"q:slider": 0.5})
    p.add_goal(goals.Effort(), 0.1)
    return p


def test_layout_rows_follow_the_layout_and_conditions(di_model):
    p = _problem(di_model)
    rows = layout_rows(p)
    assert [r["name"] for r in rows] == p.layout.names == ["q:slider", "v:slider", "qdd:slider", "u:tau_slider"]
    assert [r["index"] for r in rows] == [0, 1, 2, 3]
    by = {r["name"]: r for r in rows}
    assert (by["u:tau_slider"]["lower"], by["u:tau_slider"]["upper"]) == (-3.0, 4.0)
    assert (by["v:slider"]["lower"], by["v:slider"]["upper"]) == (-1.5, np.inf)
    assert by["q:slider"]["initial"] == 0.25 and by["q:slider"]["periodic"] == 0.5 and by["q:slider"]["final"] is None
    assert by["v:slider"]["final"] == 1.0
    lines = layout_table(p).splitlines()
    assert len(lines) == 5 and lines[1].split() == ["0", "q:slider", "-inf", "inf", "0.25", "0.5"]


def test_describe_reports_the_transcription_sizes(di_model):
    p = _problem(di_model)
    nlp = Transcription(p)
    text = describe(p, nlp)
    assert f"unknowns: {nlp.n} = {nlp.nw} per node x 11 nodes" in text
    assert f"equality constraints: {nlp.m} = {nlp.nc} per node x 11 + {nlp.n_defects} defects + 3 conditions" in text
    assert f"bound inequalities: {len(nlp.bound_rows()[0])}" in text and f"Jacobian {len(nlp.jac_rows)}" in text
    assert "0.1        x effort (Effort)" in text
    assert text.endswith(layout_table(p))
