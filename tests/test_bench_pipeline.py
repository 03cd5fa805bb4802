"""``pinped bench pipeline`` (pinped/bench/pipeline.py): the whole solve command, Newton against IPOPT,
as separate processes in turn."""
import csv

import pytest
from click.testing import CliRunner

from pinped.bench import pipeline as P
from pinped.cli import app
from pinped.errors import InputError


def test_ratio_is_taken_run_by_run_over_the_counted_runs():
    rows = [dict(solver=s, run=k, counted=k >= 1, wall_s=w, cpu_s=w, peak_mib=10.0 * w, converged=True,
                 total_iterations=it, objective=0.5)
            for k, (wn, wi) in enumerate([(9.0, 1.0), (1.0, 2.0), (3.0, 4.0), (2.0, 8.0)])
            for s, w, it in (("newton", wn, 5), ("ipopt", wi, 20))]
    s = P.summarize(rows)
    assert s["newton"]["runs"] == 3 and s["newton"]["wall_s"] == dict(median=2.0, min=1.0, max=3.0)
    assert s["ipopt"]["peak_mib"]["median"] == 40.0 and s["ipopt"]["iterations"] == [20]
    assert s["wall_ratio_newton_over_ipopt"] == dict(median=0.5, min=0.25, max=0.75)  # 1/2, 3/4, 2/8


def test_cli_runs_both_solvers_in_turn(tmp_path):
    pytest.importorskip("cyipopt")
    res = CliRunner().invoke(app(), ["bench", "pipeline", "--problem", "simple-pedaling", "--nodes", "21",
                                    "--repeat", "1", "--warmup", "0", "--out", str(tmp_path)])
    assert res.exit_code == 0, res.output
    with open(tmp_path / "pipeline.csv") as f:
        rows = list(csv.DictReader(f))
    assert [r["solver"] for r in rows] == ["newton", "ipopt"]
    assert all(r["converged"] == "True" and r["exit_code"] == "0" and float(r["wall_s"]) > 0 for r in rows)
    assert float(rows[0]["peak_mib"]) > 10 and (tmp_path / "newton_0" / "summary.json").exists()
    assert "wall(newton) / wall(ipopt), run by run:" in res.output
    bad = CliRunner().invoke(app(), ["bench", "pipeline", "--repeat", "0", "--out", str(tmp_path)])
    assert isinstance(bad.exception, InputError) and "--repeat 0" in str(bad.exception)
