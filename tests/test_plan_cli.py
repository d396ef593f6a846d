"""`mmtrack plan`: files, summary, refusal to overwrite, atomic output, seeds."""
from __future__ import annotations

import dataclasses
import json
import re
from pathlib import Path

import numpy as np
import pytest

from mmtrack.app.cli import main
from mmtrack.config.scenario import load_scenario
from mmtrack.planning.footprint.violations import TOL as FEASIBILITY_TOL
from mmtrack.planning.plan import plan_object, run_plan
from mmtrack.planning.smoothing import SmoothingError, sample_trajectory

DATA = Path(__file__).resolve().parent.parent / "data"
QUICK = str(DATA / "quick.yaml")


def test_plan_writes_the_files(tmp_path, capsys):
    out = tmp_path / "plan"
    assert main(["plan", QUICK, "--out", str(out)]) == 0
    assert "phi robustness" in capsys.readouterr().out
    assert sorted(p.name for p in out.iterdir()) == [
        "base_trajectories.csv", "maps2_samples.csv", "object_trajectory.csv", "plan_summary.json"]
    summary = json.loads((out / "plan_summary.json").read_text())
    for key in ("stl_robustness_plan", "maps2_time_s", "maps2_iterations", "seed", "footprint_time_s",
                "min_superellipse_margin", "min_base_distance_m", "max_base_step_m"):
        assert key in summary
    assert summary["min_superellipse_margin"] >= -FEASIBILITY_TOL and summary["min_base_distance_m"] >= 0.7 - 1e-6
    bases = np.genfromtxt(out / "base_trajectories.csv", delimiter=",", names=True)
    assert set(bases["robot"]) == {0, 1, 2} and np.all(np.isfinite(bases["yaw"]))
    assert summary["stl_robustness_plan"] > 0 and summary["seed"] == 0 and summary["min_clearance_m"] > 0.5
    traj = np.loadtxt(out / "object_trajectory.csv", delimiter=",", skiprows=1)
    np.testing.assert_allclose(traj[:, 0], np.arange(201) / 10)  # 10 Hz over the 20 s horizon
    np.testing.assert_allclose(traj[0, 1:], [-2.5, 0, 0.6], atol=1e-9)
    samples = np.loadtxt(out / "maps2_samples.csv", delimiter=",", skiprows=1)
    assert samples.shape[1] == 6 and samples[0, 0] == 0
    assert (out / "object_trajectory.csv").read_text().startswith("t,x,y,z\n")
    assert not list(tmp_path.glob(".plan.*"))  # no temporary directory left


def test_refuses_to_overwrite_without_force(tmp_path, capsys):
    out = tmp_path / "plan"
    out.mkdir()
    (out / "keep.txt").write_text("mine")
    assert main(["plan", QUICK, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("mmtrack: error: --out: ") and "--force" in err and err.count("\n") == 1
    assert (out / "keep.txt").exists()
    assert main(["plan", QUICK, "--out", str(out), "--force", "--seed", "3"]) == 0
    assert not (out / "keep.txt").exists()
    assert json.loads((out / "plan_summary.json").read_text())["seed"] == 3


def test_failure_leaves_nothing(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    text = Path(QUICK).read_text().replace("footprint: {n_steps: 40}",
                                           "footprint: {n_steps: 40}\nmaps2: {max_iterations: 1}")
    bad.write_text(text)
    out = tmp_path / "plan"
    assert main(["plan", str(bad), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "MAPS^2 found no trajectory" in err and "G[18, 20]" in err and err.count("\n") == 1
    assert not out.exists() and not list(tmp_path.glob(".plan*"))


def test_smoothing_failure_offers_a_sigma(tmp_path):
    s = load_scenario(QUICK)
    s = dataclasses.replace(s, smoothing=dataclasses.replace(s.smoothing, sigma=60.0))
    with pytest.raises(SmoothingError, match=r"smoothing.sigma: sigma = 60 .*largest sigma keeping phi satisfied is"):
        run_plan(s, tmp_path / "plan", force=False)
    assert not (tmp_path / "plan").exists()


def test_plan_result_for_the_footprint_stage():
    s = load_scenario(QUICK)
    result = plan_object(s, seed=1)
    traj = result.object_trajectory
    assert traj.rows() == 3 and traj.cols() == 1
    assert traj.start_time() == 0 and traj.end_time() == pytest.approx(s.task.horizon)
    np.testing.assert_allclose(sample_trajectory(traj, np.array([0.0]))[0], s.object.start, atol=1e-9)
    again = plan_object(s, seed=1)
    np.testing.assert_array_equal(sample_trajectory(again.object_trajectory, np.linspace(0, 20, 50)),
                                  sample_trajectory(traj, np.linspace(0, 20, 50)))


def narrow_wall_gap(tmp_path: Path, budget_s: float | None) -> Path:
    """data/wall_gap.yaml with its gap narrowed to 1.3 m (four bases cannot pass, nor can the object keep
    more clearance), `footprint.time_budget_s` = budget_s (None: the default), written to tmp_path."""
    text = (DATA / "wall_gap.yaml").read_text().replace("3.85]", "3.65]")
    if budget_s is not None:
        text = text.replace("footprint: {n_steps: 60}", f"footprint: {{n_steps: 60, time_budget_s: {budget_s}}}")
    path = tmp_path / "narrow.yaml"
    path.write_text(text)
    return path


def check_gave_up(err: str) -> None:
    """The one-line error of an unplannable world: the passage where the bases failed (or, where the time
    ran out first, the narrowest gap on the object's path: on a slower machine the planner is not as far),
    its width, the width the team needs there (the static bound, `mmtrack.planning.passages.narrowest_static`),
    the time, what was tried."""
    passage = "the passage between 'wall_north' and 'wall_south' (1.30 m wide; the team "
    assert f"the bases did not pass {passage}" in err or (
        f"before any formulation failed; the narrowest gap on the object's path is {passage}" in err)
    bound = re.search(r"needs at least ([\d.]+) m there to hold its object \(static bound(, \d of the narrowest "
                      r"section's positions in \d+ solves)?\)\) at t = ([\d.]+)-([\d.]+) s; ", err)
    assert 1.0 <= float(bound.group(1)) <= 1.6  # four bases, staggered: more than a base (0.7 m), less than two abreast
    t1, t2 = float(bound.group(3)), float(bound.group(4))
    assert 5.0 < t1 < t2 < 25.0  # the object within a formation radius of the gap (x = 0), not the whole run
    assert "tried formulations reach, paper on " in err and err.count("\n") == 1


def check_out_of_time(err: str, budget_s: float) -> None:
    """The error of a spent time budget names the field and the budget, then what `check_gave_up` asks."""
    field = "mmtrack: error: footprint.time_budget_s: "
    assert err.startswith(f"{field}no footprint plan within {budget_s:g} s of CPU time (")
    check_gave_up(err)


def test_spent_time_budget_exits_2_naming_the_passage(tmp_path, capsys):
    # how long past the budget it takes (checks between attempts, SNOPT windows, march steps; then the
    # message's static bound): benchmarks/time_budget.py
    assert main(["plan", str(narrow_wall_gap(tmp_path, 15)), "--out", str(tmp_path / "plan")]) == 2
    err = capsys.readouterr().err
    check_out_of_time(err, 15)
    assert int(re.search(r"\((\d+) s spent\)", err).group(1)) >= 15
    assert not (tmp_path / "plan").exists()


@pytest.mark.slow
def test_unplannable_world_with_the_default_budget_exits_2_naming_the_passage(tmp_path, capsys):
    assert main(["plan", str(narrow_wall_gap(tmp_path, None)), "--out", str(tmp_path / "plan")]) == 2
    err = capsys.readouterr().err  # the time budget, or the re-plans (max_replans), spent first
    if "(after 3 re-plans of the object)" not in err:
        check_out_of_time(err, load_scenario(DATA / "wall_gap.yaml").footprint.time_budget_s)
    check_gave_up(err)


def test_a_budget_spent_before_any_failure_names_the_narrowest_gap_ahead(tmp_path, capsys):
    """Past the budget before any formulation failed, the error says where the planner stopped and the
    narrowest gap the object's plan crosses, with the width the team needs there: not a passage "not passed"."""
    path = tmp_path / "q.yaml"
    path.write_text(Path(QUICK).read_text().replace("footprint: {n_steps: 40}",
                                                    "footprint: {n_steps: 40, time_budget_s: 0.01}"))
    assert main(["plan", str(path), "--out", str(tmp_path / "plan")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("mmtrack: error: footprint.time_budget_s: no footprint plan within 0.01 s of CPU time (")
    assert "it ran out solving the bases at t = 0.5 s" in err and "did not pass" not in err
    gap = re.search(r"before any formulation failed; the narrowest gap on the object's path is the passage between "
                    r"'block_north' and 'block_south' \(1\.60 m wide; the team needs at least ([\d.]+) m there", err)
    assert gap and 0.7 < float(gap.group(1)) < 1.6  # one base (0.7 m) .. the gap
    assert err.count("\n") == 1 and not (tmp_path / "plan").exists()
