"""mmtrack.studies.robustness: the study's cells on the sweep's grid, and its reduction (levels, margins)
on a real sweep of quick.yaml."""
from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import pandas as pd
import pytest

from mmtrack.studies.robustness import (
    AXES,
    LEVEL_COLUMNS,
    MARGIN_COLUMNS,
    SEED_PATH,
    Axis,
    fig_levels,
    level_table,
    margin_table,
    robustness_cells,
    robustness_grid,
    run_robustness,
)
from mmtrack.studies.sweep import load_grid

QUICK = Path(__file__).resolve().parent.parent / "data" / "quick.yaml"
# Dropping every IK update after the first holds the first target: the team never carries the object.
DROPS = Axis("IK drop probability", "", (0.5, 1.0), {"perturbations.timing.ik_drop_probability": 1.0})


def test_cells_share_one_unperturbed_run_and_validate_as_a_grid():
    seeds = (3, 4)
    cells = robustness_cells(AXES, seeds)
    assert cells[0] == ({SEED_PATH: 3}, None, 0.0)
    expected = sum(len([m for m in a.magnitudes if m != a.nominal]) * (len(seeds) if a.seeded else 1) for a in AXES)
    assert len(cells) == 1 + expected
    grid = load_grid(robustness_grid(AXES, seeds, until=2.0), QUICK)  # every cell a valid scenario
    assert grid.run.until == 2.0 and [c.params for c in grid.cells] == [p for p, _, _ in cells]
    push = next(a for a in AXES if a.name.startswith("object push"))
    params = next(p for p, name, m in cells if name == push.name and m == push.magnitudes[1])
    scenario = next(c.scenario for c in grid.cells if c.params == params)
    assert scenario["perturbations"]["object_push"]["force"] == [0.0, push.magnitudes[1], 0.0]
    assert scenario["perturbations"]["object_push"]["duration_s"] > 0 and scenario["perturbations"]["seed"] == 3
    mass = next(a for a in AXES if a.name == "object mass scale")
    assert mass.nominal == 1.0 and all(name != mass.name or m != 1.0 for _, name, m in cells)
    with pytest.raises(ValueError, match="seeds"):
        robustness_grid(AXES, ())


@pytest.fixture(scope="module")
def drops(tmp_path_factory):
    """quick.yaml swept over DROPS (seed 0), whole 20 s runs: (results, out dir)."""
    out = tmp_path_factory.mktemp("robustness") / "drops"
    return run_robustness(QUICK, out, [DROPS], seeds=(0,), workers=2, progress=False), out


@pytest.mark.slow
def test_levels_and_margin_on_a_real_sweep(drops):
    results, out = drops
    assert list(results["axis"]) == [None, DROPS.name, DROPS.name] and list(results["magnitude"]) == [0.0, 0.5, 1.0]
    levels = level_table(results, [DROPS])
    assert list(levels.columns) == list(LEVEL_COLUMNS) and list(levels["magnitude"]) == [0.0, 0.5, 1.0]
    assert (levels["runs"] == 1).all()
    for (_, level), (_, row) in zip(levels.iterrows(), results.iterrows()):
        assert level["success_rate"] == float(row["status"] == "ok") == float(row["success"])
        assert level["robustness_min"] == level["robustness_median"] == row["stl_robustness_executed"]
        assert level["min_obstacle_distance_m"] == row["min_obstacle_distance_m"]
    assert levels["success_rate"].iloc[0] == 1.0  # unperturbed, the quick task is met
    assert levels["success_rate"].iloc[-1] == 0.0 and levels["robustness_min"].iloc[-1] < 0  # the object stays
    margins = margin_table(results, [DROPS])
    assert list(margins.columns) == list(MARGIN_COLUMNS) and len(margins) == 1
    first = levels["magnitude"][levels["success_rate"] < 1].min()
    margin = margins.iloc[0]
    assert margin["first_failure"] == first
    assert margin["margin"] == levels["magnitude"][levels["magnitude"] < first].max()
    failing = results[results["magnitude"] == first].iloc[0]
    assert margin["why"] == json.loads(failing["failure_reasons"])[0] and "violated" in margin["why"]
    assert (out / "results.parquet").is_file() and (out / "sweep.json").is_file()  # the sweep's own folder
    fig = fig_levels(levels.assign(world="quick"), hue="world")
    assert len(fig.axes) == 3


@pytest.mark.slow
def test_same_seed_same_outcomes(drops, tmp_path):
    results, _ = drops
    again = run_robustness(QUICK, tmp_path / "again", [dataclasses.replace(DROPS, magnitudes=(0.5,))], seeds=(0,),
                           workers=1, progress=False)
    keys = ["status", "stl_robustness_executed", "min_obstacle_distance_m", "object_position_error_max_m"]
    pd.testing.assert_frame_equal(again[keys], results[keys][:2])
    dropped = [json.loads(r)["injected"]["timing"]["ik_updates_dropped"] for r in again["perturbations"][1:]]
    assert dropped[0] > 0


def test_margin_needs_every_smaller_magnitude_to_succeed():
    """The reduction alone, on a table shaped as the sweep's: a success above a failure is no margin."""
    axis = Axis("a", "N", (1.0, 2.0, 3.0), {"perturbations.object_force.force": (0.0, 1.0, 0.0)}, seeded=False)
    status = {None: "ok", 1.0: "ok", 2.0: "failed", 3.0: "ok"}
    results = pd.DataFrame({"axis": [None, "a", "a", "a"], "magnitude": [0.0, 1.0, 2.0, 3.0],
                            "status": [status[None], *(status[m] for m in axis.magnitudes)],
                            "failure_reasons": ["[]", "[]", json.dumps(["collision"]), "[]"]})
    margins = margin_table(results, [axis]).iloc[0]
    assert (margins["margin"], margins["first_failure"], margins["why"]) == (1.0, 2.0, "collision")
    none_fail = margin_table(results.assign(status="ok"), [axis]).iloc[0]
    assert none_fail["margin"] == 3.0 and pd.isna(none_fail["first_failure"]) and none_fail["why"] == ""
