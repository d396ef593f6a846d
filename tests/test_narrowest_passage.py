"""benchmarks/narrowest_passage.py, its smallest case in short mode: two robots, the slot, the default
formulation at 1.15 x the traversal bound, planned and run in closed loop."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

SCRIPT = Path(__file__).resolve().parent.parent / "benchmarks" / "narrowest_passage.py"


@pytest.mark.slow
def test_short_mode_plans_and_runs_the_slot_for_two_robots_at_the_target(tmp_path):
    out = subprocess.run([sys.executable, str(SCRIPT), "--short", "--out", str(tmp_path)], capture_output=True,
                         text=True, timeout=900)
    assert out.returncode == 0, out.stderr[-2000:]
    trials = pd.read_csv(tmp_path / "trials.csv")
    assert len(trials) == 1 and trials.n_robots[0] == 2 and trials["shape"][0] == "square"
    bound = trials.bound_m[0]
    assert abs(bound - 0.70) <= 0.01  # 2 (base radius + margin), as tests/test_passages.py computes by hand
    assert trials.static_m[0] <= bound + 1e-9  # in a slot the static bound is already a base's
    assert trials.width_m[0] == pytest.approx(1.15 * bound, abs=1e-3)
    assert trials.passed[0], trials.reason[0]
    assert "| 2 | square | default | 0.706 | 0.706 |" in out.stdout  # the row: N, shape, formulation, both bounds
