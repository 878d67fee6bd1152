"""The run metrics as numbers (flowpost.run_metrics): the deposit rows of run files that Fig. 10
draws (the analysis' table, report_metrics, is tested with the report and the validation)."""

from __future__ import annotations

import math

from flowpost import run_metrics
from flowpost.data import make_run_file


def test_compare_table_reads_runs(tmp_path):
    a = make_run_file(tmp_path / "a.h5", n_frames=2, n_particles=80, seed=1)
    rows = run_metrics.compare_table([a, a])
    assert [r["case"] for r in rows] == ["synthetic", "synthetic"]
    assert rows[0]["slope_angle_deg"] == 45.0
    assert rows[0]["path"] == str(a) and math.isfinite(rows[0]["runout"])
