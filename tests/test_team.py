"""The team plant: builds for N = 2, 3, 4; consistent initial configuration; holds the object still."""
import dataclasses

import numpy as np
import pytest
from pydrake.systems.framework import DiagramBuilder

from mmtrack.simulation import simulate_hold
from mmtrack.team import X_WO_start, add_team, initial_configuration


def with_n(s, n):
    return dataclasses.replace(s, team=dataclasses.replace(s.team, n_robots=n))


@pytest.mark.parametrize("n", [2, 3, 4])
def test_team_builds_with_hands_on_grasps(quick, n):
    s = with_n(quick, n)
    team = add_team(DiagramBuilder(), s, initial_configuration(s), collision="box")
    plant = team.plant
    assert plant.num_positions() == 10 * n + 7 and plant.num_actuators() == 10 * n
    ctx = plant.CreateDefaultContext()
    X_WO = X_WO_start(s)
    np.testing.assert_allclose(plant.EvalBodyPoseInWorld(ctx, team.object_body).translation(), s.object.start)
    for r in team.robots:
        X_WE = r.E.CalcPoseInWorld(ctx)
        X_WG = X_WO @ team.X_OG[r.index]
        np.testing.assert_allclose(X_WE.GetAsMatrix4(), X_WG.GetAsMatrix4(), atol=1e-5)
        q = plant.GetPositions(ctx)[r.q_indices]
        lo = plant.GetPositionLowerLimits()[r.q_indices]
        hi = plant.GetPositionUpperLimits()[r.q_indices]
        assert np.all(q >= lo) and np.all(q <= hi)
    assert len(set(team.actuator_indices)) == 10 * n


@pytest.mark.slow
@pytest.mark.parametrize("n", [2, 3, 4])
def test_hold_still_two_seconds(quick, n):
    result = simulate_hold(with_n(quick, n), 2.0)
    assert result.finite
    assert result.object_drift_max_m < 1e-3


@pytest.mark.slow
def test_weld_grasp_alternative_holds(quick):
    s = dataclasses.replace(quick, team=dataclasses.replace(quick.team, grasp_model="weld"))
    result = simulate_hold(s, 1.0)
    assert result.finite and result.object_drift_max_m < 1e-3


def test_object_weight_feedforward_removes_sag(quick):
    plain = simulate_hold(quick, 0.5)
    controller = dataclasses.replace(quick.controller, object_weight_feedforward=True)
    ff = simulate_hold(dataclasses.replace(quick, controller=controller), 0.5)
    assert ff.object_drift_final_m < 0.3 * plain.object_drift_final_m
