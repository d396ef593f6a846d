"""`mmtrack sweep`: grid validation, a real sweep of short quick.yaml cells (one of them infeasible),
resume through an existing scheduler, a timed-out cell."""
from __future__ import annotations

import json
from pathlib import Path

import pandas as pd
import pytest
import yaml
from distributed import LocalCluster

from mmtrack.app.cli import main
from mmtrack.config.scenario import ScenarioError, load_scenario, scenario_from_dict
from mmtrack.studies.sweep import load_grid, run_sweep

QUICK = Path(__file__).resolve().parent.parent / "data" / "quick.yaml"
INFEASIBLE = {"maps2.max_iterations": 1}  # MAPS^2 cannot meet phi in one iteration: `mmtrack run` exits 2
GRID = {"run": {"until": 1.0}, "timeout_s": 600, "product": {"seed": [0, 1]}, "cells": [INFEASIBLE]}


def write_grid(folder: Path, grid: dict, name: str = "grid.yaml") -> Path:
    path = folder / name
    path.write_text(yaml.safe_dump(grid))
    return path


@pytest.fixture(scope="module")
def swept(tmp_path_factory):
    """GRID swept through the command line with two workers: (out dir, grid file, exit code, table)."""
    folder = tmp_path_factory.mktemp("sweep")
    grid, out = write_grid(folder, GRID), folder / "out"
    code = main(["sweep", str(QUICK), "--grid", str(grid), "--out", str(out), "--workers", "2", "--quiet"])
    return out, grid, code, pd.read_parquet(out / "results.parquet")


def test_two_cells_end_to_end(swept):
    out, _, code, table = swept
    assert code == 1  # a cell errored (the infeasible one)
    assert list(table["cell"][:2]) == ["seed=0-843f5ee4", "seed=1-fde21282"]  # the grid's order, stable names
    assert list(table.columns[:9]) == ["cell", "seed", "maps2.max_iterations", "status", "exit_code", "error",
                                       "cell_time_s", "run_dir", "stl_verdict"]
    csv = pd.read_csv(out / "results.csv")
    assert list(csv.columns) == list(table.columns) and len(csv) == len(table) == 3
    for _, row in table[:2].iterrows():
        run = out / row["run_dir"]
        summary = json.loads((run / "summary.json").read_text())
        assert set(summary) <= set(table.columns)
        assert row["sim_time_s"] == summary["sim_time_s"] == 1.0 and row["seed"] == summary["seed"]
        assert json.loads(row["stl_conjuncts_executed"]) == summary["stl_conjuncts_executed"]
        # exit 0: the short run completed with nothing wrong, and 1 s does not decide the 20 s task
        assert row["status"] == "ok" and row["exit_code"] == 0 and pd.isna(row["error"])
        assert row["stl_verdict"] == summary["stl_verdict"] == "undecided"
        assert json.loads(row["failure_reasons"]) == [] and pd.isna(row["stl_robustness_executed"])
        assert json.loads(row["stl_robustness_interval"]) == summary["stl_robustness_interval"]
        assert load_scenario(run.parent / "scenario.yaml").seed == row["seed"]
        assert (run / "log.csv").is_file() and not (run / "recording.html").exists()
    names = sorted(p.name for p in (out / "figures").iterdir())
    assert names == ["robustness_vs_maps2.max_iterations.png", "robustness_vs_seed.png",
                     "success_vs_maps2.max_iterations.png", "success_vs_seed.png"]
    assert not list(out.glob(".*")) and not list(out.glob("cells/*/.*"))  # no temporary file left


def test_failing_cell_is_recorded_and_the_others_finish(swept):
    out, _, _, table = swept
    bad = table.iloc[2]
    assert bad["status"] == "error" and bad["exit_code"] == 2 and bad["maps2.max_iterations"] == 1
    assert bad["error"].startswith("MAPS^2 found no trajectory") and pd.isna(bad["run_dir"])
    assert pd.isna(bad["sim_time_s"]) and pd.isna(bad["seed"])
    record = json.loads((out / "cells" / bad["cell"] / "cell.json").read_text())
    assert record["output_tail"][-1] == "mmtrack: error: " + bad["error"]
    assert list(table["status"][:2]) == ["ok", "ok"] and pd.isna(bad["stl_verdict"])


def test_resume_skips_finished_cells_through_a_scheduler(swept):
    out, grid, _, before = swept
    cells = out / "cells"
    stamps = {p: p.stat().st_mtime_ns for p in cells.glob("seed=*/*.json")}
    bad_record = cells / before["cell"][2] / "cell.json"
    bad_stamp = bad_record.stat().st_mtime_ns
    with LocalCluster(n_workers=1, threads_per_worker=1, host="127.0.0.1", dashboard_address=None) as cluster:
        after = run_sweep(QUICK, grid, out, scheduler=cluster.scheduler_address, progress=False)
    assert {p: p.stat().st_mtime_ns for p in stamps} == stamps  # the finished cells were not run again
    assert bad_record.stat().st_mtime_ns > bad_stamp  # the errored one was
    pd.testing.assert_frame_equal(after.drop(columns="cell_time_s"), before.drop(columns="cell_time_s"))


def test_resume_refuses_other_run_options(swept, capsys):
    out, grid, _, _ = swept
    other = write_grid(grid.parent, GRID | {"run": {"until": 2.0}}, "other.yaml")
    assert main(["sweep", str(QUICK), "--grid", str(other), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err == (f"mmtrack: error: --out: {out} holds a sweep of other run options; "
                   "resume with the same ones or choose another --out\n")


def test_timed_out_cell_is_killed_and_recorded(tmp_path):
    table = run_sweep(QUICK, {"timeout_s": 2, "cells": [{"seed": 3}]}, tmp_path / "out", progress=False)
    (row,) = table.to_dict("records")
    assert row["status"] == "timeout" and row["error"] == "timed out after 2 s" and pd.isna(row["run_dir"])
    assert row["cell_time_s"] < 60
    for cmdline in Path("/proc").glob("[0-9]*/cmdline"):  # the cell's process is gone
        try:
            assert str(tmp_path) not in cmdline.read_text()
        except (FileNotFoundError, ProcessLookupError, PermissionError):
            pass


@pytest.mark.parametrize("grid, message", [
    ({"product": {"team.n_robots": [2, 7]}}, "grid.product.team.n_robots[1]: Input should be less than or equal to 6"),
    ({"product": {"team.n_robot": [2]}}, "grid.product.team.n_robot: unknown key"),
    ({"product": {"teamx.n_robots": [2]}}, "grid.product.teamx.n_robots: teamx: unknown key"),
    ({"product": {"ik.max_iterations": [10, "ten"]}},
     "grid.product.ik.max_iterations[1]: Input should be a valid integer, unable to parse string as an integer"),
    ({"product": {"simulation.plant.time_step": [0.0012, -1]}},
     "grid.product.simulation.plant.time_step[1]: must be positive (the grasp needs a discrete plant)"),
    ({"product": {"simulation.plant.time_stepp": [0.0012]}},
     "grid.product.simulation.plant.time_stepp: unknown key (a MultibodyPlantConfig has time_step,"),
    ({"product": {"object.size": [[0.2, 0.2, 0.1]]}},
     "grid.product.object.size[0]: team.grasp_radius: grasp points lie outside the object's top face"),
    ({"product": {"obstacles[5].height": [1.0]}}, "grid.product.obstacles[5].height: obstacles has no entry [5]"),
    ({"product": {"seed.x": [1]}}, "grid.product.seed.x: seed is not a mapping (it holds int 0)"),
    ({"product": {"seed": []}}, "grid.product.seed: must be a non-empty list of values, got list []"),
    ({"product": {"seed": 3}}, "grid.product.seed: must be a non-empty list of values, got int 3"),
    ({"product": {"team..n": [1]}}, "grid.product.team..n: not a scenario path"),
    ({}, "grid: no cells: give `product` (lists of values) and/or `cells`"),
    ({"prodcut": {"seed": [1]}}, "grid.prodcut: unknown key (a grid has run, timeout_s, product, cells)"),
    ({"cells": [{"seed": 1}, {"team.n_robots": 9}]},
     "grid.cells[1].team.n_robots: Input should be less than or equal to 6"),
    ({"cells": [{"seed": 1}, {"seed": 1}]}, "grid.cells[1]: the same cell as grid.cells[0] (seed=1-fde21282)"),
    ({"cells": [{}]}, "grid.cells[0]: must be a non-empty mapping of scenario paths to values, got dict {}"),
    ({"product": {"seed": [0]}, "run": {"until": 0}}, "grid.run.until: must be a positive number of seconds, got 0"),
    ({"product": {"seed": [0]}, "run": {"meshcat": "yes"}}, "grid.run.meshcat: must be true or false, got 'yes'"),
    ({"product": {"seed": [0]}, "timeout_s": -5}, "grid.timeout_s: must be a positive number of seconds, got -5"),
])
def test_bad_grids_get_one_line_errors_before_anything_runs(tmp_path, capsys, grid, message):
    out = tmp_path / "out"
    assert main(["sweep", str(QUICK), "--grid", str(write_grid(tmp_path, grid)), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("mmtrack: error: " + message) and err.count("\n") == 1, err
    assert not out.exists()


def test_grid_and_folder_errors(tmp_path, capsys):
    (tmp_path / "bad.yaml").write_text("product: {seed: [0, 1]\n")
    not_a_sweep = tmp_path / "mine"
    not_a_sweep.mkdir()
    (not_a_sweep / "keep.txt").write_text("mine")
    ok_grid = write_grid(tmp_path, {"product": {"seed": [0]}})
    for args, message in [
        (["--grid", str(tmp_path / "bad.yaml"), "--out", str(tmp_path / "o")], "(yaml): malformed YAML at line 2"),
        (["--grid", str(tmp_path / "none.yaml"), "--out", str(tmp_path / "o")], f"(file): no grid file at {tmp_path}"),
        (["--grid", str(ok_grid), "--out", str(not_a_sweep)], f"--out: {not_a_sweep} exists and is not a sweep folder"),
        (["--grid", str(ok_grid), "--out", str(tmp_path / "o"), "--workers", "0"], "--workers: must be at least 1"),
        (["--grid", str(ok_grid), "--out", str(tmp_path / "o"), "--workers", "2", "--scheduler", "tcp://127.0.0.1:1"],
         "--workers: not used with --scheduler"),
        (["--grid", str(ok_grid), "--out", str(tmp_path / "o"), "--scheduler", "tcp://127.0.0.1:1"],
         "--scheduler: cannot connect to tcp://127.0.0.1:1"),
    ]:
        assert main(["sweep", str(QUICK), *args]) == 2
        err = capsys.readouterr().err
        assert err.startswith("mmtrack: error: " + message) and err.count("\n") == 1, err
    assert not (tmp_path / "o").exists() and sorted(p.name for p in not_a_sweep.iterdir()) == ["keep.txt"]


def test_cells_resolve_scenario_paths_including_drake_configs():
    grid = load_grid({"product": {"team.n_robots": [2, 3], "simulation.plant.time_step": [0.0012]},
                      "cells": [{"ik.max_iterations": 20, "controller.kp_arm": (1e3,) * 7}]}, QUICK)
    assert [c.params for c in grid.cells[:2]] == [{"team.n_robots": n, "simulation.plant.time_step": 0.0012}
                                                  for n in (2, 3)]
    assert grid.paths == ["team.n_robots", "simulation.plant.time_step", "ik.max_iterations", "controller.kp_arm"]
    s = scenario_from_dict(grid.cells[1].scenario)
    assert s.team.n_robots == 3 and s.simulation.plant.time_step == 0.0012
    assert s.simulation.plant.discrete_contact_approximation == "sap"  # Drake's loader kept the other defaults
    s = scenario_from_dict(grid.cells[2].scenario)
    assert s.ik.max_iterations == 20 and s.controller.kp_arm == (1e3,) * 7 and s.team.n_robots == 3
    assert load_grid({"cells": [{"seed": 1, "team.n_robots": 2}]}, QUICK).cells[0].name == \
        load_grid({"cells": [{"team.n_robots": 2, "seed": 1}]}, QUICK).cells[0].name
    with pytest.raises(ScenarioError, match=r"^grid: must be a mapping"):
        load_grid([1, 2], QUICK)
