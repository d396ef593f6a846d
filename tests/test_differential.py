"""Differential-drive bases (`team.base.drive: differential`): the drive along the heading, the tyres' lateral
damping, the scenario's unicycle footprint, the IK's lateral band and a closed loop judged on its lateral slip."""
import math
from pathlib import Path

import numpy as np
import pytest
import yaml
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, LogVectorOutput

from mmtrack.config.scenario import ScenarioError, scenario_with
from mmtrack.core.unicycle import lateral_unit, pursuit_turn
from mmtrack.evaluation import judge
from mmtrack.model.initial import initial_configuration
from mmtrack.online.ik import OnlineIK, run_references, straight_references
from mmtrack.planning.references import PlanSamples
from mmtrack.sim.control import drive_forces
from mmtrack.sim.station import make_station
from mmtrack.sim.tyres import TyreForces, tyre_forces

DATA = Path(__file__).resolve().parent.parent / "data"
STEP = 0.05  # m: the lateral step of a base's reference


@pytest.fixture(scope="module")
def data():
    return yaml.safe_load((DATA / "quick.yaml").read_text())


@pytest.fixture(scope="module")
def differential(data):
    return scenario_with(data, {"team.base.drive": "differential"})


def test_a_differential_team_plans_unicycles_and_refuses_a_holonomic_footprint(data, differential):
    assert differential.footprint.holonomic is False
    assert scenario_with(data, {"team.base.drive": "differential", "footprint.holonomic": False}) == differential
    with pytest.raises(ScenarioError, match=r"^footprint\.holonomic: .*differential"):
        scenario_with(data, {"team.base.drive": "differential", "footprint.holonomic": True})
    dt = differential.simulation.plant.time_step
    too_stiff = differential.team.base.mass / dt
    with pytest.raises(ScenarioError, match=r"^team\.base\.lateral_damping: "):
        scenario_with(data, {"team.base.drive": "differential", "team.base.lateral_damping": too_stiff})
    assert scenario_with(data, {}).team.base.drive == "holonomic"


def test_the_tyre_force_law():
    rng = np.random.default_rng(0)
    v, yaw, c = rng.normal(size=(5, 2)), rng.uniform(-math.pi, math.pi, 5), 1234.0
    F = tyre_forces(v, yaw, c)
    h, n = np.stack([np.cos(yaw), np.sin(yaw)], 1), lateral_unit(yaw)
    np.testing.assert_allclose(np.sum(F * h, 1), 0.0, atol=1e-9)  # free along the heading
    np.testing.assert_allclose(np.sum(F * n, 1), -c * np.sum(v * n, 1))  # viscous across it
    np.testing.assert_allclose(tyre_forces(3.0 * h, yaw, c), 0.0, atol=1e-9)


def test_the_tyres_push_on_the_bases_x_y_only(differential):
    station = make_station(differential, initial_configuration(differential), collision="sphere")
    team, plant = station.team, station.plant
    tyres = TyreForces(team)
    ctx = tyres.CreateDefaultContext()
    x = np.zeros(plant.num_multibody_states())
    r = team.robots[1]
    x[r.q_indices[2]] = 0.3
    x[plant.num_positions() + r.v_indices[:2]] = [0.1, -0.2]
    tyres.state_port.FixValue(ctx, x)
    tau = tyres.generalized_force_port.Eval(ctx)
    expected = np.zeros(plant.num_velocities())
    expected[r.v_indices[:2]] = tyre_forces(np.array([[0.1, -0.2]]), np.array([0.3]), 3000.0)[0]
    np.testing.assert_allclose(tau, expected)


def test_the_pursuit_turns_a_unicycle_towards_its_target_within_its_bound():
    """Moving along +x, 10 cm left of its target: it turns right (towards it) by atan(0.1 / lookahead); far off,
    the turn stops at its bound; on its line of motion it does not turn."""
    psi, lookahead, bound = np.zeros(2), 0.3, math.radians(45)
    b, b_des = np.zeros((2, 2)), np.array([[0.0, -0.1], [0.0, 0.1]])
    turn = math.atan(0.1 / lookahead)
    np.testing.assert_allclose(pursuit_turn(b, b_des, psi, lookahead, bound), [-turn, turn])
    np.testing.assert_allclose(pursuit_turn(b, 10 * b_des, psi, lookahead, bound), [-bound, bound])
    np.testing.assert_allclose(pursuit_turn(b, np.tile([0.5, 0.0], (2, 1)), psi, lookahead, bound), 0.0, atol=1e-12)


def test_the_drive_pushes_along_the_heading_within_its_limit():
    yaw = np.array([0.0, math.pi / 2])
    F = drive_forces(np.zeros((2, 2)), np.zeros((2, 2)), yaw, np.array([[1.0, 1.0], [1.0, 1.0]]),
                     np.array([100.0, 100.0]), np.array([10.0, 10.0]), limit=50.0)
    np.testing.assert_allclose(F, [[50.0, 0.0], [0.0, 50.0]], atol=1e-12)


def lateral_step_run(scenario, until=2.0):
    """The team holding its initial configuration, robot 0's base reference stepped STEP m sideways: robot 0's
    sideways and forward displacement (m) after `until` s and the run's `judge.lateral_slip`."""
    q0 = initial_configuration(scenario)
    builder = DiagramBuilder()
    station = builder.AddSystem(make_station(scenario, q0, collision="sphere"))
    n, h = lateral_unit(q0[2]), np.array([math.cos(q0[2]), math.sin(q0[2])])
    q_des = q0.copy()
    q_des[:2] += STEP * n
    source = builder.AddSystem(ConstantVectorSource(q_des))
    builder.Connect(source.get_output_port(), station.GetInputPort("q_des"))
    logger = LogVectorOutput(station.GetOutputPort("state"), builder, 0.02)
    diagram = builder.Build()
    sim = Simulator(diagram)
    sim.AdvanceTo(until)
    log = logger.FindLog(sim.get_context())
    x = log.data().T
    db = x[-1, station.team.robots[0].q_indices[:2]] - q0[:2]
    return n @ db, h @ db, judge.lateral_slip(scenario, station.team, log.sample_times(), x)


def test_a_differential_base_does_not_follow_a_sideways_step_a_holonomic_one_does(data, differential):
    """Without the controller's steer (ik.steer_max_deg 0) the tyres hold it; with it, it turns towards the
    step and slips only millimetres while it turns (the arm's joint 1 turning back against it)."""
    holonomic = scenario_with(data, {})
    side, _, slip = lateral_step_run(holonomic)
    assert side > 0.5 * STEP and slip is None
    side, forward, slip = lateral_step_run(scenario_with(data, {"team.base.drive": "differential",
                                                                "ik.steer_max_deg": 0.0}))
    assert abs(side) < 1e-4 and abs(forward) < 1e-3
    assert slip["max_drift_m"] < 1e-4 < differential.team.base.lateral_slip_bound
    assert slip["max_speed_m_s"] < 1e-3
    side, forward, slip = lateral_step_run(differential)
    assert abs(side) < 0.1 * STEP and abs(forward) < 0.2 * STEP
    assert slip["max_drift_m"] < 0.1 * differential.team.base.lateral_slip_bound


def test_the_ik_keeps_differential_bases_on_their_headings(differential):
    refs = straight_references(differential, x_end=-1.5)
    heading = np.zeros_like(refs.yaw)  # the line of motion, +x: each base drives forwards or backwards along it
    refs = PlanSamples(refs.t[:12], refs.p_WO[:12], refs.b[:12], heading[:12])
    q0 = initial_configuration(differential, heading[0])
    ik = OnlineIK(differential, q0)
    records = run_references(ik, refs, q_start=q0)
    assert all(r.success for r in records), [r.reason for r in records]
    q = np.array([q0] + [r.q_des for r in records])
    b, yaw = q[:, ik.layout.base_xy], q[:, ik.layout.yaw]
    mid = 0.5 * (yaw[1:] + yaw[:-1])
    side = np.sum(lateral_unit(mid) * np.diff(b, axis=0), axis=-1)
    assert np.abs(side).max() <= differential.ik.lateral_band + 1e-3 * differential.ik.lateral_band
    assert np.abs(np.diff(b, axis=0)).max() <= ik.problem.differential.base_reach + 1e-9  # no jump
    off = (yaw + math.pi / 2) % math.pi - math.pi / 2  # from the heading's line, either way along it
    assert np.abs(off).max() <= math.radians(differential.ik.yaw_band_deg) + 1e-6
    assert np.linalg.norm(b[-1] - b[0], axis=1).min() > 0.3  # and the bases did drive


def test_the_ik_turns_a_differential_base_the_other_way_round_before_its_arm_winds_up(differential):
    """The plan turns every base round in place by 360 deg, more than an arm's joint 1 (turned back against its
    base's turn, so that the arm keeps its bearing) can take: each base turns the other way round (it drives
    backwards too) before its joint 1 reaches its limit, and no update is refused."""
    refs = straight_references(differential, x_end=-1.5)
    n_turn, n_hold, rate = 40, 15, math.radians(9.0)  # rad per update (90 deg/s), within the IK's yaw reach
    spin = -rate * np.minimum(np.arange(n_turn + n_hold), n_turn)[:, None]
    n = len(spin)
    refs = PlanSamples(0.1 * np.arange(n), np.repeat(refs.p_WO[:1], n, 0), np.repeat(refs.b[:1], n, 0),
                       refs.yaw[0] + spin)
    q0 = initial_configuration(differential, refs.yaw[0])
    ik = OnlineIK(differential, q0)
    L, lower, upper = ik.layout, ik.limits.lower, ik.limits.upper
    assert np.all(q0[L.joint1] + n_turn * rate > upper[L.joint1])  # joint 1 turned back all the way: past its limit
    records = run_references(ik, refs, q_start=q0)
    assert all(r.success for r in records), [r.reason for r in records]
    assert max(r.object_error for r in records) < 0.01
    q = np.array([r.q_des for r in records])
    band = math.radians(differential.ik.yaw_band_deg)
    assert np.all(q[:, L.joint1] <= upper[L.joint1] - band + 1e-6)
    assert np.all(q[:, L.joint1] >= lower[L.joint1] + band - 1e-6)
    off = (q[-1, L.yaw] - refs.yaw[-1] + math.pi / 2) % math.pi - math.pi / 2  # the heading's line, either way
    assert np.abs(off).max() <= band
    assert np.all(np.ptp(q[:, L.yaw], axis=0) < n_turn * rate - math.pi / 2)  # a base turned back on the way


@pytest.mark.slow
def test_a_closed_loop_on_quick_with_differential_bases_succeeds_within_its_slip(data, tmp_path):
    """The IK keeps the bases 10 cm from the obstacles (collision_d_safe, 5 cm by default), as
    data/paper_differential.yaml does: a base that slips sideways (up to lateral_slip_bound) cannot sidestep back."""
    from mmtrack.app.run import run_job

    differential = scenario_with(data, {"team.base.drive": "differential", "ik.collision_d_safe": 0.1})
    outcome = run_job(differential, tmp_path / "run", use_meshcat=False, show_progress=False)
    summary = outcome.summary.as_dict()
    assert summary["success"], summary["failure_reasons"]
    slip = summary["lateral_slip"]
    assert slip["max_drift_m"] <= differential.team.base.lateral_slip_bound
    assert (tmp_path / "run" / "figures" / "lateral_slip.png").is_file()
