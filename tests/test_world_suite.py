"""benchmarks/world_suite.py: its worlds cover every task kind, N and K; its closed-loop subset
takes N in turn and balances the kinds; a planned world gets its row and its plan's files."""
from __future__ import annotations

import importlib.util
import itertools
import sys
from pathlib import Path

from mmtrack.studies.worlds import TASK_KINDS

PATH = Path(__file__).resolve().parent.parent / "benchmarks" / "world_suite.py"
spec = importlib.util.spec_from_file_location("world_suite", PATH)
suite = sys.modules["world_suite"] = importlib.util.module_from_spec(spec)  # dataclasses look it up
spec.loader.exec_module(suite)


def test_worlds_cover_every_kind_n_and_k():
    specs = suite.world_specs(36, first_seed=5)
    assert sorted((kind, n, k) for _, n, k, kind in specs) == sorted(
        itertools.product(TASK_KINDS, (2, 3, 4), (1, 2)))
    assert [s[0] for s in specs] == list(range(5, 41))
    for start in (0, 7, 18):  # any 18 consecutive: every (kind, N)
        window = suite.world_specs(start + 18)[start:]
        assert {(kind, n) for _, n, _, kind in window} == set(itertools.product(TASK_KINDS, (2, 3, 4)))
    deeper = suite.world_specs(54, passages=(3, 4, 6))  # --passages 3 4 6: 18 worlds each, in turn
    assert [k for _, _, k, _ in deeper] == [3] * 18 + [4] * 18 + [6] * 18
    assert sorted((kind, n) for _, n, k, kind in deeper if k == 6) == sorted(itertools.product(TASK_KINDS, (2, 3, 4)))
    teams = suite.world_specs(24, passages=(1, 4), teams=(3, 4))  # --n-robots 3 4: 6 worlds each, in turn
    assert [(n, k) for _, n, k, _ in teams] == [(3, 1)] * 6 + [(4, 1)] * 6 + [(3, 4)] * 6 + [(4, 4)] * 6


def test_closed_loop_subset_takes_n_in_turn_and_balances_kinds():
    rows = [{"scenario": f"w{i}", "plan": "ok", "n_robots": 2 + i % 3, "kind": TASK_KINDS[i % 6],
             "horizon_s": 40.0 + i} for i in range(36)]
    rows[0]["plan"] = "failed"
    rows[1]["horizon_s"] = 300.0
    chosen = suite.closed_loop_subset(rows, 6, max_horizon=100.0)
    picked = [next(r for r in rows if r["scenario"] == name) for name in chosen]
    assert [r["n_robots"] for r in picked] == [2, 3, 4, 2, 3, 4]
    assert len({r["kind"] for r in picked}) == 6 and "w0" not in chosen and "w1" not in chosen


def test_a_world_plans_into_its_row_and_folder(tmp_path):
    (entry,) = suite.suite_entries(1, first_seed=0, data=False)
    row, plan = suite.plan_row(entry, tmp_path / entry.name)
    assert plan is not None and row["plan"] == "ok" and row["robustness_plan"] > 0
    assert (tmp_path / entry.name / "plan" / "base_trajectories.csv").exists()
    assert (tmp_path / entry.name / "scenario.yaml").read_text() == entry.yaml_text
