"""The ISS claim on the grasped team (mmtrack.evaluation.iss): data/quick.yaml's three robots holding
still in the real station for 3 s with w(t) on every coordinate, against the team's linearisation."""
from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg

from mmtrack.config.scenario import read_yaml, scenario_with
from mmtrack.evaluation.iss import GROUPS, iss_team_study, linear_limits, team_linear_model
from mmtrack.evaluation.lyapunov import linearise
from mmtrack.sim.arm import make_arm, paper_law


def _by(study, w_bar):
    return study[study.w_bar == w_bar].set_index("group")


def test_off_adds_nothing_and_a_small_bound_stays_under_the_prediction(quick):
    study = iss_team_study(quick, [0.0, 1.0, 2.0], "band_limited")
    off, one, two = (_by(study, w) for w in (0.0, 1.0, 2.0))
    assert (off.measured == 0).all() and (off.measured_edot == 0).all()  # two undisturbed runs: the same samples
    assert (off.e_undisturbed.arm > 1e-4)  # the run's own error (the object's sag) is there, and subtracted
    for row in (one, two):
        assert (row.saturated_share == 0).all()
        assert (row.ratio < 0.7).all() and (row.ratio > 0.1).all()  # under the bound, but not vacuously
        assert (row.measured_edot < row.predicted_edot).all()
    assert (two.measured > one.measured).all()
    np.testing.assert_allclose(two.measured / one.measured, 2.0, rtol=0.01)  # linear in w_bar


def test_a_constant_disturbance_settles_where_the_team_linearisation_says(quick):
    row = _by(iss_team_study(quick, [2.0], "constant"), 2.0)
    np.testing.assert_allclose(row.measured, row.expected, rtol=0.02)  # e = K^-1 w, the grasp in K
    assert (row.measured_edot < 1e-5).all()
    # The grasp passes the other robots' pushes on: one robot's own bound does not hold in the team.
    assert row.measured.base_yaw > 1.2 * row.predicted_robot.base_yaw


def test_a_sinusoid_follows_the_team_frequency_response(quick):
    row = _by(iss_team_study(quick, [2.0], "sinusoidal"), 2.0)
    np.testing.assert_allclose(row.measured, row.expected, rtol=0.03)
    np.testing.assert_allclose(row.measured_edot, row.expected_edot, rtol=0.03)
    assert (row.measured < row.predicted).all()


def test_the_effort_limits_break_the_linear_argument(quick):
    study = iss_team_study(quick, [10.0, 20.0], "constant")
    within, beyond = _by(study, 10.0), _by(study, 20.0)
    assert (within.saturated_share == 0).all() and (within.ratio < 1).all()
    assert beyond.saturated_share.arm > 0.5 and beyond.ratio.arm > 1  # the wrists' 12 N m cannot hold w
    assert linear_limits(study) == {"saturated": 20.0, "exceeded": 20.0}


def test_the_adaptive_l1_grid_matches_a_uniform_one(quick):
    lin = linearise(make_arm(quick, mobile=True), paper_law(make_arm(quick, mobile=True)))
    dt = min(1e-4, 0.05 / np.max(np.abs(np.linalg.eigvals(lin.A))))
    Phi, X = scipy.linalg.expm(lin.A * dt), lin.B
    total = 0.5 * np.abs(X)
    for _ in range(int(math.ceil(30.0 / lin.rate / dt))):
        X = Phi @ X
        total += np.abs(X)
    np.testing.assert_allclose(lin.impulse_l1_state(), dt * total, rtol=1e-4, atol=1e-9)


def test_the_team_model_bounds_its_own_steady_error_and_refuses_a_weld(quick):
    model = team_linear_model(quick)
    lin, idx = model.linear, model.robot_v
    assert lin.rate > 5.0  # stable: the object is held by the bushings only
    w = np.zeros(len(lin.M))
    w[idx] = 1.0
    assert np.all(np.abs(lin.steady_error(w)[idx]) <= lin.impulse_l1_state()[idx][:, idx].sum(axis=1) + 1e-12)
    assert set(GROUPS) == {"arm", "base_xy", "base_yaw"}
    with pytest.raises(ValueError, match="team.grasp_model"):
        team_linear_model(scenario_with(read_yaml("quick"), {"team.grasp_model": "weld"}))


def test_the_difference_of_two_runs_separates_w_from_the_reference_tracking_error(quick):
    """The formation translating 0.4 m: its own lag (cm at the bases) cancels, the response to w is the same."""
    hold, moving = (_by(iss_team_study(quick, [4.0], "band_limited", amplitude=a), 4.0) for a in (0.0, 0.4))
    assert moving.e_undisturbed.base_xy > 100 * moving.measured.base_xy
    np.testing.assert_allclose(moving.measured, hold.measured, rtol=0.01)
