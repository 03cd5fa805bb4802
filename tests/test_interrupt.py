"""Ctrl-C during a solve (SIGINT sent by the test) stops cleanly and leaves a readable checkpoint
that warm-starts a solve on the same or another grid."""
import json
import os
import re
import signal
import subprocess
import sys

import numpy as np
import pytest

from pinped.solution import Solution

NODES = 151  # slow enough that the signal lands while the solve still runs (~6 Newton iterations)
ENV = dict(os.environ, PYTHONUNBUFFERED="1", OPENBLAS_NUM_THREADS="1")


def pinped(*args):
    return subprocess.run([sys.executable, "-m", "pinped", *map(str, args)], capture_output=True, text=True,
                          env=ENV, timeout=300)


@pytest.fixture(scope="module")
def interrupted(tmp_path_factory):
    """A solve sent SIGINT once its first Newton iteration is reported: (folder, stdout, stderr, code)."""
    out = tmp_path_factory.mktemp("interrupted")
    proc = subprocess.Popen([sys.executable, "-m", "pinped", "solve", "simple-pedaling", "--nodes", str(NODES),
                             "--out", str(out)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ENV)
    seen = []
    for line in proc.stdout:
        seen.append(line)
        if re.match(r"\s*iter\s+1\s", line):
            proc.send_signal(signal.SIGINT)
            break
    rest, err = proc.communicate(timeout=300)
    return out, "".join(seen) + rest, err, proc.returncode


def test_interrupt_stops_cleanly_with_a_checkpoint(interrupted):
    out, stdout, err, code = interrupted
    assert code == 130, (stdout, err)
    assert "Traceback" not in err and "interrupt: stopping after this iteration" in err
    s = json.loads((out / "summary.json").read_text())
    m = re.match(r"interrupted at iteration (\d+) with \|E\|_inf = ", s["status"])
    assert s["converged"] is False and m, s["status"]
    k = int(m.group(1))
    assert k >= 1 and s["iterations"] == k and len(s["residual_history"]) == k + 1
    assert "NOT converged (interrupted" in stdout
    sol = Solution.load(out)
    assert sol.x.shape == (NODES * 20,) and np.all(np.isfinite(sol.x))
    assert "success=false" in (out / "states.sto").read_text().split("endheader")[0]


def test_warm_start_from_the_checkpoint_goes_on_from_it(interrupted, tmp_path):
    """The warm start begins at the checkpoint's iterate (its |E|), and takes no more iterations than
    a cold start to the same optimum."""
    out = interrupted[0]
    cold = pinped("solve", "simple-pedaling", "--nodes", NODES, "--out", tmp_path / "cold", "--quiet")
    warm = pinped("solve", "simple-pedaling", "--nodes", NODES, "--out", tmp_path / "warm", "--quiet",
                  "--warm-start", out)
    assert cold.returncode == 0 and warm.returncode == 0, (cold.stderr, warm.stderr)
    c = json.loads((tmp_path / "cold" / "summary.json").read_text())
    w = json.loads((tmp_path / "warm" / "summary.json").read_text())
    assert w["converged"] and c["converged"]
    saved = json.loads((out / "summary.json").read_text())
    assert w["residual_history"][0] == pytest.approx(saved["residual_history"][-1], rel=1e-9)
    assert w["iterations"] <= c["iterations"], (w["iterations"], c["iterations"])
    assert w["objective"] == pytest.approx(c["objective"], rel=1e-8)


def test_warm_start_on_another_grid(interrupted, tmp_path):
    r = pinped("solve", "simple-pedaling", "--nodes", 101, "--out", tmp_path / "coarse", "--quiet",
               "--warm-start", interrupted[0])
    assert r.returncode == 0, r.stderr
    s = json.loads((tmp_path / "coarse" / "summary.json").read_text())
    assert s["converged"] and s["nodes"] == 101


def test_ctrl_c_in_the_pedaling_continuation_saves_its_last_step_and_resume_goes_on(tmp_path):
    """SIGINT while the continuation solves its 26-node cycle (after the linear step): exit 130, the
    linear step's solution saved as a checkpoint; --warm-start from it resumes the continuation
    there and converges."""
    out = tmp_path / "interrupted"
    proc = subprocess.Popen([sys.executable, "-m", "pinped", "solve", "pedaling", "--nodes", "51",
                             "--out", str(out)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ENV)
    for line in proc.stderr:
        if "continuation periodic cycle, linear" in line:
            proc.send_signal(signal.SIGINT)
            break
    rest, err = proc.communicate(timeout=300)
    assert proc.returncode == 130, (rest, err)
    assert "Traceback" not in err and "its last finished step ('periodic cycle, linear') is saved" in err, err
    saved = json.loads((out / "summary.json").read_text())
    assert saved["continuation_checkpoint"] == "periodic cycle, linear" and saved["nodes"] == 26
    resumed = pinped("solve", "pedaling", "--nodes", 51, "--quiet", "--warm-start", out, "--out", tmp_path / "resumed")
    assert resumed.returncode == 0, resumed.stderr
    s = json.loads((tmp_path / "resumed" / "summary.json").read_text())
    assert s["converged"] and s["continuation"][0]["step"].startswith("periodic cycle, resumed from a checkpoint")
    assert [r["step"] for r in s["continuation"][1:]] == ["periodic cycle, 26 nodes"]
