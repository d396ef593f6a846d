"""The object's trajectory adjusted where the bases failed (`mmtrack.planning.replan`): a pause, a slower
passage and a lateral offset on a real object plan, each checked against the scenario's own phi and the
speed bounds; and, in `plan_offline`, each adjustment recorded in `replans` (issue 27, item 3)."""
from __future__ import annotations

import json
import re
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import yaml

from mmtrack.app.cli import main
from mmtrack.config.scenario import scenario_from_dict
from mmtrack.planning.footprint import FootprintInfeasible
from mmtrack.planning.plan import passage_at, passage_pair, plan_object, plan_offline
from mmtrack.planning.replan import CATCH_UP_PACE, SLOW_PACE, adjust, strategy_order
from mmtrack.planning.smoothing import sample_trajectory
from mmtrack.studies.worlds import generate_world

DATA = Path(__file__).resolve().parent.parent / "data"


def gap(width: float = 1.6, horizon: int = 50, y0: float = 0.0, **footprint):
    """The scenario of `gap_data`."""
    return scenario_from_dict(gap_data(width, horizon, y0, **footprint))


def gap_data(width: float = 1.6, horizon: int = 50, y0: float = 0.0, **footprint) -> dict:
    """data/quick.yaml's two blocks `width` m apart, closing the workspace (no way round), the task over
    `horizon` s from (-2.5, y0) to (2.5, y0): the object crosses the gap (x = 0) about halfway."""
    data = yaml.safe_load((DATA / "quick.yaml").read_text())
    data["workspace"] = {"x": [-4, 4], "y": [-4, 4]}
    h = width / 2 + 1.5
    data["obstacles"] = [{"name": "block_north", "height": 1.2, "box": {"center": [0.0, h], "size": [1.0, 3.0]}},
                         {"name": "block_south", "height": 1.2, "box": {"center": [0.0, -h], "size": [1.0, 3.0]}}]
    data["object"]["start"] = [-2.5, y0, 0.6]
    data["task"]["horizon"] = horizon
    data["task"]["formula"] = (f"G[{horizon - 2},{horizon}](norm(p - [2.5, {y0}, 0.6]) <= eps) "
                               f"& G[0,{horizon}](clearance >= 0.5)")
    data["footprint"] = {"n_steps": 2 * horizon} | footprint
    return data


@pytest.fixture(scope="module")
def planned():
    s = gap()
    return s, plan_object(s)


def crossing(plan) -> float:
    """When the object crosses x = 0 (s)."""
    t = plan.smoothed.t
    return float(np.interp(0.0, sample_trajectory(plan.object_trajectory, t)[:, 0], t))


def failure(obstacles: tuple[str, ...], t1: float, t2: float, kind: str = "obstacle") -> FootprintInfeasible:
    return FootprintInfeasible("obstacles", "the bases overlap", obstacles, (t1, t2), kind=kind)


def test_the_order_follows_what_failed():
    e = failure(("block_north",), 10, 12)
    assert strategy_order(e, ("offset", "pause", "slower")) == ("offset", "pause", "slower")
    assert strategy_order(failure(("block_north",), 10, 12, "step"), ("offset", "pause", "slower")) == (
        "pause", "slower", "offset")
    assert strategy_order(e, ("slower",)) == ("slower",) and strategy_order(e, ()) == ()


def test_a_pause_holds_the_object_before_the_passage_and_keeps_the_rest(planned):
    s, plan = planned
    tc = crossing(plan)
    got = adjust("pause", s, plan.phi, plan.smoothed, plan.robustness.value, failure(("block_north",), tc, tc + 2))
    assert got is not None and got.robustness.value > 0
    t, traj = plan.smoothed.t, got.smoothed.p_WO
    speed = np.linalg.norm(np.asarray(traj.MakeDerivative().vector_values(t)), axis=0)
    at = float(got.change.split("at t = ")[1].split(" s")[0])  # where the object pauses, on the plan's clock
    still = (t > at - 3.0 + 0.5) & (t < at - 0.5)  # the pause, 3 s (2 formation radii at 0.5 m/s), ends at `at`
    assert still.sum() >= 15 and speed[still].max() < 1e-3
    assert np.allclose(sample_trajectory(traj, t[still]), sample_trajectory(plan.object_trajectory, [at]), atol=0.01)
    assert speed.max() <= s.task.max_object_speed
    after = t >= at + 0.5  # the timing after the pause unchanged (won back before it)
    assert np.allclose(sample_trajectory(traj, t[after]), sample_trajectory(plan.object_trajectory, t[after]),
                       atol=1e-3)
    assert f"won back at {CATCH_UP_PACE:g} x pace" in got.change


def test_a_slower_passage_takes_longer_through_the_gap(planned):
    s, plan = planned
    tc = crossing(plan)
    got = adjust("slower", s, plan.phi, plan.smoothed, plan.robustness.value, failure(("block_north",), tc, tc + 1))
    assert got is not None and got.robustness.value > 0 and got.change.startswith(f"{SLOW_PACE:g} x pace over its t = ")
    a, b = map(float, got.change.split("over its t = ")[1].split(" s")[0].split("-"))  # the plan's clock
    xa, xb = sample_trajectory(plan.object_trajectory, [a, b])[:, 0]
    t = np.linspace(0, s.task.horizon, 5001)

    def time_between(traj) -> float:  # s the object spends between x(a) and x(b)
        x = sample_trajectory(traj, t)[:, 0]
        return float(np.sum((x >= xa) & (x <= xb)) * (t[1] - t[0]))
    assert time_between(got.smoothed.p_WO) >= 1.8 * time_between(plan.object_trajectory)
    assert np.allclose(sample_trajectory(got.smoothed.p_WO, [s.task.horizon]),
                       sample_trajectory(plan.object_trajectory, [s.task.horizon]), atol=1e-3)


def test_an_offset_moves_the_object_away_from_the_named_side(planned):
    s, plan = planned
    tc = crossing(plan)
    got = adjust("offset", s, plan.phi, plan.smoothed, plan.robustness.value, failure(("block_north",), tc, tc + 1))
    assert got is not None and got.robustness.value >= 0.5 * plan.robustness.value
    y0 = sample_trajectory(plan.object_trajectory, [tc])[0, 1]
    y1 = sample_trajectory(got.smoothed.p_WO, [tc])[0, 1]
    d = float(got.change.split("offset ")[1].split(" m")[0])
    assert y1 < y0 - 0.02 and abs(y0 - y1 - d) < 0.01  # towards the south block, by the amount recorded
    assert np.allclose(sample_trajectory(got.smoothed.p_WO, [0.0, s.task.horizon]),
                       sample_trajectory(plan.object_trajectory, [0.0, s.task.horizon]))
    # both sides named: no side with room
    assert adjust("offset", s, plan.phi, plan.smoothed, plan.robustness.value,
                  failure(("block_north", "block_south"), tc, tc + 1)) is None


def test_an_adjustment_past_the_speed_bounds_is_refused(planned):
    s, plan = planned
    tc = crossing(plan)
    e = failure(("block_north",), tc, tc + 2)
    v = np.asarray(plan.object_trajectory.MakeDerivative().vector_values(plan.smoothed.t)).T
    for bound in ({"task": replace(s.task, max_object_speed=1.2 * np.linalg.norm(v, axis=1).max())},
                  {"footprint": replace(s.footprint, max_base_speed=1.2 * np.abs(v[:, :2]).max())}):
        assert adjust("pause", replace(s, **bound), plan.phi, plan.smoothed, plan.robustness.value, e) is None
    # a short task leaves no time to win a pause back within phi
    short = gap(horizon=20)
    p = plan_object(short)
    assert adjust("pause", short, p.phi, p.smoothed, p.robustness.value, failure(("block_north",), 9, 11)) is None


@pytest.mark.slow
def test_each_adjustment_is_recorded_printed_and_named_in_the_error(tmp_path, capsys):
    """Three bases in their reach bands do not fit the 1.2 m gap, and the blocks close the workspace: the
    adjustments are tried at the passage, each printed as it is made, then one clearance re-plan
    (`max_replans` 1), which finds no way round; `mmtrack plan` exits 2 with the passage, its width, the
    times and every re-plan. The time budget is raised so that a loaded machine does not end it first
    (tests/test_plan_cli.py checks the budget)."""
    path = tmp_path / "gap.yaml"
    path.write_text(yaml.safe_dump(gap_data(1.2, 30, max_replans=1, fallback_formulation="none", time_budget_s=600)))
    assert main(["plan", str(path), "--out", str(tmp_path / "plan")]) == 2
    out, err = capsys.readouterr()
    lines = [line for line in out.splitlines() if line.startswith("re-plan ")]
    strategies = [re.match(r"re-plan \d+ \((\w+)", line).group(1) for line in lines]
    assert strategies[-1] == "clearance" and len(strategies) >= 2
    assert set(strategies[:-1]) <= {"offset", "pause", "slower"} and len(set(strategies[:-1])) == len(strategies) - 1
    assert all("the passage between 'block_" in line and "(1.20 m wide; " in line for line in lines)
    assert "the bases did not pass the passage between 'block_" in err and err.count("\n") == 1
    assert err.startswith("mmtrack: error: obstacles: ")
    assert err.endswith(f"(after {len(lines)} re-plans of the object)\n")
    for line in lines:  # each change, as printed, among what was tried
        assert line.split("): ", 1)[1].split(": ")[0] in err.split("re-plans: ")[1]
    assert not (tmp_path / "plan").exists()


def test_an_offset_rescues_a_gap_the_reach_band_alone_does_not_pass():
    """A 1.4 m gap, the reach formulation alone (no fallback): along the first object plan the bases overlap
    block_north; the informed offset moves the object away from it across the passage and the bases pass,
    with no re-plan of the object by MAPS^2 (`max_replans` 0: an adjustment is not counted). Without the
    strategies the same world fails there."""
    s = gap(1.4, 20, fallback_formulation="none", max_replans=0)
    plan = plan_offline(s)
    (replan,) = plan.replans
    assert replan["strategy"] == "offset" and replan["obstacles"] == ["block_north"]
    assert "the bases still overlap the super-ellipse of 'block_north'" in replan["reason"]
    assert "along [0.00, -1.00]" in replan["change"][0]  # south, away from block_north
    assert plan.object.robustness.value > 0 and plan.footprint.formulation == "reach"
    with pytest.raises(FootprintInfeasible, match="overlap the super-ellipse of 'block_north'"):
        plan_offline(gap(1.4, 20, fallback_formulation="none", max_replans=0, replan_strategies=[]))


def test_the_passage_of_a_failure_is_never_two_touching_pieces_of_one_wall():
    """gen-s41-n2-k3-mixed: the bases failed at 'b3_wall_lower2', which touches 'b3_wall_lower1' (one wall in
    pieces); the passage named is across a gap (between touching pieces the words' static bound would have
    no direction: Drake stopped on a NaN yaw)."""
    s = scenario_from_dict(generate_world(41, 2, 3, "mixed"))
    plan = plan_object(s)
    pair = passage_pair(s, plan, failure(("b3_wall_lower2",), 90.0, 98.0))
    assert pair[0] == "b3_wall_lower2" and pair[1] != "b3_wall_lower1"
    assert "the passage between 'b3_" in passage_at(s, plan, failure(("b3_wall_lower2",), 90.0, 98.0))


def test_a_world_that_plans_first_time_has_no_replans():
    s = gap(1.6, 30)
    summary = json.loads(json.dumps(plan_offline(s).summary()))
    assert summary["replans"] == []
