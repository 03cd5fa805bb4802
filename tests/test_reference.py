"""Reference trajectories from CSV files (pinped.reference) tracked by goals."""
import numpy as np
import pytest
import scipy.interpolate as si
import scipy.sparse as sp
from fd import assert_matches_fd

from pinped import goals
from pinped.api import solve
from pinped.errors import InputError
from pinped.problem import Problem
from pinped.reference import from_csv
from pinped.solvers.newton import NewtonOptions
from pinped.transcription import Transcription
from pinped.transcription.collocation import quadrature_weights


def _write(path, header, rows):
    path.write_text(",".join(header) + "\n" + "".join(",".join(f"{v:.17g}" for v in r) + "\n" for r in rows))
    return path


@pytest.fixture
def csv_file(tmp_path):
    t = np.linspace(0.0, 1.0, 11)
    return _write(tmp_path / "ref.csv", ["time", "angle", "speed"], np.c_[t, np.sin(3 * t), t ** 2 / 2])


def test_bspline_is_the_not_a_knot_cubic_spline_and_linear_is_np_interp(csv_file):
    data = np.loadtxt(csv_file, delimiter=",", skiprows=1)
    s = np.linspace(0.0, 1.0, 57)
    spline = si.make_interp_spline(data[:, 0], data[:, 1], k=3)
    np.testing.assert_allclose(np.asarray(from_csv(csv_file, "angle")(s)).ravel(), spline(s), atol=1e-14)
    lin = from_csv(csv_file, "angle", kind="linear")
    np.testing.assert_allclose(np.asarray(lin(s)).ravel(), np.interp(s, data[:, 0], data[:, 1]), atol=1e-15)
    of = from_csv(csv_file, "angle", of="speed")  # a function of another column
    np.testing.assert_allclose(np.asarray(of(data[:, 2])).ravel(), data[:, 1], atol=1e-14)


def test_tracking_a_csv_reference_value_and_exact_derivatives(di_model, csv_file):
    p = Problem(di_model, 1.0, 7)
    p.add_torque("slider")
    p.add_goal(goals.Track("q:slider", from_csv(csv_file, "angle"), name="track_time"), 2.0)
    p.add_goal(goals.Track("v:slider", from_csv(csv_file, "angle", of="speed"), of="q:slider", name="track_of"))
    nlp = Transcription(p)
    x = np.random.default_rng(2).uniform(0.0, 0.5, nlp.n)
    W = nlp.W(x)
    q, v = W[p.layout.index("q:slider")], W[p.layout.index("v:slider")]
    data = np.loadtxt(csv_file, delimiter=",", skiprows=1)
    w = quadrature_weights("trapezoid", 7, 1.0 / 6)
    by_time = si.make_interp_spline(data[:, 0], data[:, 1], k=3)
    by_speed = si.make_interp_spline(data[:, 2], data[:, 1], k=3)
    vals = nlp.goal_values(x)
    assert vals["track_time"] == pytest.approx(2.0 * np.sum(w * (q - by_time(p.times)) ** 2), rel=1e-12)
    assert vals["track_of"] == pytest.approx(np.sum(w * (v - by_speed(q)) ** 2), rel=1e-12)
    assert_matches_fd(nlp.gradient(x), nlp.objective, x, what="gradient of CSV tracking")
    L = sp.coo_matrix((nlp.hessian(x, np.zeros(nlp.m)), (nlp.hess_rows, nlp.hess_cols)), shape=(nlp.n, nlp.n)).toarray()
    assert_matches_fd(L + np.tril(L, -1).T, nlp.gradient, x, what="Hessian of CSV tracking")


def test_a_reachable_csv_reference_is_tracked_exactly(di_model, csv_file):
    """The 'speed' column holds t^2/2, which the spline reproduces and the trapezoidal grid can follow
    (with u = 1): J* = 0."""
    p = Problem(di_model, 1.0, 21)
    p.add_torque("slider")
    p.initial("q:slider", 0.0)
    p.initial("v:slider", 0.0)
    p.add_goal(goals.Track("q:slider", from_csv(csv_file, "speed")))
    p.add_goal(goals.Track("u:tau_slider", 1.0))
    sol = solve(p, options=NewtonOptions(verbose=False))
    assert sol.converged
    assert sol.objective == pytest.approx(0.0, abs=1e-20)
    np.testing.assert_allclose(sol.q[:, 0], sol.time ** 2 / 2, atol=1e-12)


@pytest.mark.parametrize("text, kwargs, message", [
    (None, {}, "cannot read"),
    ("time,angle\n", {}, "at least one row"),
    ("time,angle\n0,1\n1,x\n", {}, "not a number"),
    ("time,angle\n0,1\n1\n", {}, "every row must have 2 values"),
    ("time,angle\n0,1\n1,2\n", {"column": "knee"}, "no column 'knee'"),
    ("time,angle\n0,1\n0,2\n1,3\n2,4\n", {}, "strictly increasing"),
    ("time,angle\n0,1\n1,nan\n2,3\n3,4\n", {}, "finite"),
    ("time,angle\n0,1\n1,2\n2,3\n", {}, "at least 4 rows"),
    ("time,angle\n0,1\n1,2\n", {"kind": "cubic"}, "interpolation kind"),
])
def test_unusable_reference_files_raise_input_error(tmp_path, text, kwargs, message):
    path = tmp_path / "ref.csv"
    if text is not None:
        path.write_text(text)
    args = {"column": "angle", **kwargs}
    with pytest.raises(InputError, match=message) as err:
        from_csv(path, **args)
    if "kind" not in kwargs:
        assert str(path) in str(err.value)
