"""The robot model interface (mmtrack.model.arms): the registry, `team.arm`, and each model against the plant
built from it (sizes, limits, ready posture, grasp orientation, collision groups)."""
import dataclasses
from pathlib import Path

import numpy as np
import pytest
import yaml
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
from pydrake.systems.framework import DiagramBuilder

from mmtrack.app.cli import main
from mmtrack.config.notebook import scenario_path
from mmtrack.config.scenario import ARM_NAMES, ScenarioError, load_scenario, scenario_from_dict
from mmtrack.model.arm_model import ArmModel
from mmtrack.model.arms import ARMS, arm_models, robot_sizes, robot_slices
from mmtrack.model.arms import main as arms_main
from mmtrack.model.initial import initial_configuration
from mmtrack.model.team import add_team
from mmtrack.sim.control import gains

ARM_LIST = sorted(ARMS)


def fixed_arm(arm: ArmModel, collision="sphere"):
    """One arm welded to the world at L0, finalised."""
    plant, _ = AddMultibodyPlantSceneGraph(DiagramBuilder(), 0.0)
    model = arm.add(plant, arm.name, collision, "none")
    arm.mount(plant, model, plant.world_frame())
    plant.Finalize()
    return plant, model


def test_registry_matches_the_scenario_names():
    assert tuple(sorted(ARMS)) == tuple(sorted(ARM_NAMES))
    assert all(name == arm.name for name, arm in ARMS.items())
    assert load_scenario(scenario_path("quick")).team.arm == "panda"


def test_prepare_command_covers_every_arm(capsys):
    """`python -m mmtrack.model.arms --prepare` (make venv): each arm's cache folder, with its manifest."""
    assert arms_main(["--prepare"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert [line.split()[0] for line in lines] == list(ARMS)
    assert all((Path(line.split(": ", 1)[1]) / "manifest.json").is_file() for line in lines)


def test_unknown_arm_is_one_line_naming_the_field(tmp_path, capsys):
    data = yaml.safe_load(scenario_path("quick").read_text())
    data["team"]["arm"] = "x"
    with pytest.raises(ScenarioError) as e:
        scenario_from_dict(data)
    assert str(e.value) == "team.arm: unknown arm 'x'; known: panda, ur5"
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(data))
    assert main(["check", str(path)]) == 2
    assert capsys.readouterr().err.strip() == "mmtrack: error: team.arm: unknown arm 'x'; known: panda, ur5"


@pytest.mark.parametrize("name", ARM_LIST)
def test_sizes_and_limits_match_the_plant(name):
    arm = ARMS[name]
    plant, model = fixed_arm(arm, collision="none")
    assert plant.num_positions() == plant.num_velocities() == plant.num_actuators() == arm.n_joints
    joints = arm.joints_of(plant, model)
    assert [j.position_start() for j in joints] == list(range(arm.n_joints))  # the model's order is the paper's
    lim = arm.limits
    np.testing.assert_array_equal(plant.GetPositionLowerLimits(), lim.lower)
    np.testing.assert_array_equal(plant.GetPositionUpperLimits(), lim.upper)
    np.testing.assert_array_equal(plant.GetVelocityUpperLimits(), lim.velocity)
    np.testing.assert_array_equal(plant.GetEffortUpperLimits(), lim.effort)
    assert len(arm.q_ready) == arm.n_joints
    assert np.all(np.array(lim.lower) < arm.ready()) and np.all(arm.ready() < np.array(lim.upper))


@pytest.mark.parametrize("name", ARM_LIST)
def test_ready_posture_gives_the_grasp_orientation(name):
    arm = ARMS[name]
    plant, model = fixed_arm(arm, collision="none")
    ctx = plant.CreateDefaultContext()
    plant.SetPositions(ctx, arm.ready())
    X_L0E = plant.GetFrameByName(arm.tcp_frame, model).CalcPose(ctx, plant.GetFrameByName(arm.base_frame, model))
    np.testing.assert_allclose(X_L0E.rotation().matrix(), arm.R_L0E.matrix(), atol=1e-9)
    assert plant.GetBodyByName(arm.hand_body, model).index() in {
        plant.GetBodyByName(n, model).index() for n in arm.hand_group}


@pytest.mark.parametrize("name", ARM_LIST)
def test_collision_groups_name_bodies_that_cover_the_arm(name):
    """The IK's sphere geometry: the hand group and the grasp-contact bodies exist, the grasp-contact ones are
    in the hand group, and every link of the arm's chain has collision geometry (in the hand group or the
    links group, which is the rest)."""
    arm = ARMS[name]
    plant, model = fixed_arm(arm)
    bodies = {plant.get_body(b).name() for b in plant.GetBodyIndices(model)}
    assert set(arm.hand_group) <= bodies and set(arm.grasp_contact) <= set(arm.hand_group)
    chain = [arm.joints_of(plant, model)[0].parent_body()] + [j.child_body() for j in arm.joints_of(plant, model)]
    for body in chain:
        assert plant.GetCollisionGeometriesForBody(body), body.name()
    assert any(plant.GetCollisionGeometriesForBody(plant.GetBodyByName(n, model)) for n in arm.hand_group)


def test_team_sizes_come_from_the_arm(quick):
    s = dataclasses.replace(quick, team=dataclasses.replace(quick.team, n_robots=3))
    arm = arm_models(s.team)[0]
    team = add_team(DiagramBuilder(), s, initial_configuration(s), collision="none")
    n_q = 3 + arm.n_joints
    assert [r.n_q for r in team.robots] == robot_sizes(s.team) == [n_q] * 3
    assert team.slices == robot_slices(s.team) == [slice(i * n_q, (i + 1) * n_q) for i in range(3)]
    assert all(len(r.q_indices) == r.n_q and r.arm is arm for r in team.robots)
    kp, kv = gains(s.controller, s.team)
    assert len(kp) == len(kv) == len(team.q_indices)


def test_arm_gains_of_the_wrong_length_name_the_field(quick):
    short = dataclasses.replace(quick.controller, kp_arm=ARMS["panda"].kp[:-1])
    with pytest.raises(ScenarioError) as e:
        gains(short, quick.team)
    assert e.value.field == "controller.kp_arm" and "joints" in e.value.reason


def test_cli_check_refuses_arm_gains_of_the_wrong_length(tmp_path, capsys):
    data = yaml.safe_load(scenario_path("quick").read_text())
    data.setdefault("controller", {})["kv_arm"] = [1.0] * 6
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(data))
    assert main(["check", str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert err == "mmtrack: error: controller.kv_arm: 6 gains for the panda's 7 joints"
