"""Result files: the OpenSim storage (.sto) writer and reader, and the files a solve writes."""
import csv
import json
import subprocess
import sys

import numpy as np
import pytest

from pinped.errors import InputError
from pinped.io.export import controls_table, header_text, states_table
from pinped.io.sto import StoTable, format_sto, read_sto, write_sto


@pytest.fixture(scope="module")
def solved(tmp_path_factory):
    """A small solve through the command line, as a user runs it."""
    out = tmp_path_factory.mktemp("io") / "sp21"
    r = subprocess.run([sys.executable, "-c", "from pinped.cli import entry; entry()", "solve",
                        "simple-pedaling", "--nodes", "21", "--out", str(out), "--quiet"],
                       capture_output=True, text=True)
    assert r.returncode in (0, 1), r.stderr  # 1 = did not converge; the files are written either way
    return out


def awkward_table():
    rng = np.random.default_rng(7)
    data = rng.standard_normal((6, 4)) * 10.0 ** rng.integers(-300, 300, (6, 4))
    data[0, 0], data[1, 1], data[2, 2], data[3, 3] = 1 / 3, -0.0, 5e-324, np.nan
    data[4, 0], data[5, 1] = np.inf, -np.inf
    return StoTable(time=np.linspace(0.0, 1.0, 6) + 1e-17, data=data,
                    labels=["/jointset/a/a/value", "/jointset/a/a/speed", "/forceset/m/activation", "x y"],
                    metadata={"num_states": 3, "objective": repr(0.1 + 0.2), "status": "Solve_Succeeded"})


def test_sto_round_trip_is_exact(tmp_path):
    t = awkward_table()
    write_sto(tmp_path / "t.sto", t)
    back = read_sto(tmp_path / "t.sto")
    assert np.array_equal(back.time, t.time)
    assert np.array_equal(back.data, t.data, equal_nan=True)
    assert np.array_equal(np.signbit(back.data), np.signbit(t.data))  # -0.0 stays -0.0
    assert back.labels == t.labels
    assert back.metadata == {k: str(v) for k, v in t.metadata.items()}
    assert float(back.metadata["objective"]) == 0.1 + 0.2


def test_sto_header_layout_as_moco_writes_it():
    lines = format_sto(awkward_table()).splitlines()
    end = lines.index("endheader")
    assert lines[:end] == ["num_states=3", "objective=0.30000000000000004", "status=Solve_Succeeded",
                           "DataType=double", "version=3"]
    assert lines[end + 1].split("\t")[0] == "time"
    assert len(lines) == end + 2 + 6


def test_sto_writer_refuses_what_opensim_cannot_read_back():
    t = awkward_table()
    t.metadata["status"] = "|E| = 1e-9"  # OpenSim splits a header line at its last '='
    with pytest.raises(ValueError, match="contains '='"):
        format_sto(t)
    assert header_text("converged: |E|_inf = 1e-13 <= tol 1e-09\nafter 5") == \
        "converged: |E|_inf is 1e-13 at most tol 1e-09 after 5"


@pytest.mark.parametrize("text, message", [
    ("a=1\ntime\tx\n0\t1\n", "no 'endheader'"),
    ("a=1\nendheader\nt\tx\n0\t1\n", "first column is 't'"),
    ("endheader\ntime\tx\n0\t1\t2\n", "line 3: 3 values, expected 2"),
    ("endheader\ntime\tx\n0\tabc\n", "line 3: a value is not a number"),
])
def test_sto_reader_errors_name_file_and_line(tmp_path, text, message):
    p = tmp_path / "bad.sto"
    p.write_text(text)
    with pytest.raises(InputError, match=message) as e:
        read_sto(p)
    assert str(p) in str(e.value) and "\n" not in str(e.value)


def test_solve_writes_states_and_controls_matching_the_solution(solved):
    from pinped.solution import Solution

    sol = Solution.load(solved)
    summary = json.loads((solved / "summary.json").read_text())
    n = len(sol.coordinate_names)
    st = read_sto(solved / "states.sto")
    assert st.labels[:n] == [f"/jointset/{c}/{c}/value" for c in sol.coordinate_names]
    assert st.labels[n:2 * n] == [f"/jointset/{c}/{c}/speed" for c in sol.coordinate_names]
    assert st.labels[2 * n:] == [f"/jointset/{c}/{c}/accel" for c in sol.coordinate_names]
    assert np.array_equal(st.time, sol.time)
    assert np.array_equal(st.data, np.hstack([sol.q, sol.v, sol.qdd]))
    m = st.metadata
    assert (m["num_states"], m["num_derivatives"], m["num_controls"], m["inDegrees"]) == (str(2 * n), str(n), "0", "no")
    # MocoTrajectory(file) requires the num_* counts to add up to the number of columns
    counts = ("num_states", "num_controls", "num_multipliers", "num_derivatives", "num_slacks", "num_parameters")
    assert sum(int(m[k]) for k in counts) == len(st.labels)
    assert m["success"] == ("true" if summary["converged"] else "false")
    assert float(m["objective"]) == summary["objective"]
    assert m["num_iterations"] == str(summary["iterations"])
    ct = read_sto(solved / "controls.sto")
    assert ct.labels == ["/forceset/tau_crank"]
    assert np.array_equal(ct.data, sol.controls)
    assert (ct.metadata["num_states"], ct.metadata["num_controls"]) == ("0", "1")
    for name, table in (("states", st), ("controls", ct)):
        rows = list(csv.reader((solved / f"{name}.csv").read_text().splitlines()))
        assert rows[0] == ["time", *table.labels]
        assert np.array_equal(np.array(rows[1:], float), np.column_stack([table.time, table.data]))


def test_states_include_muscle_activations():
    from test_figures import muscle_solution

    sol = muscle_solution()
    t = states_table(sol)
    n = len(sol.coordinate_names)
    labels = t.labels[2 * n:2 * n + 18]
    assert labels[0] == "/forceset/iliopsoas_r/activation" and labels[-1] == "/forceset/tib_ant_l/activation"
    assert np.array_equal(t.data[:, 2 * n:2 * n + 18], sol.activation)
    assert t.metadata["num_states"] == 2 * n + 18
    assert controls_table(sol).labels == [f"/forceset/{u}" for u in sol.control_names]
