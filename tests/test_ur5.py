"""The UR5 model (mmtrack.model.ur5) against independent implementations: forward kinematics from Universal
Robots' published DH parameters and from a numpy chain parsed from the URDF, gravity torques from the URDF's
inertials; its collision spheres cover its meshes; its reach band holds; a mixed team runs the closed loop."""
import dataclasses
import json
import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
import trimesh
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
from pydrake.systems.framework import DiagramBuilder

from mmtrack.app.cli import main
from mmtrack.config.notebook import scenario_path
from mmtrack.config.scenario import RobotSpec, ScenarioError, load_scenario, scenario_from_dict
from mmtrack.evaluation.lyapunov import simulate_team
from mmtrack.model import urdf_arm
from mmtrack.model.arms import arm_models
from mmtrack.model.reach import band_boundary, reach_models
from mmtrack.model.ur5 import SOURCE, TOOL_LENGTH, UR5
from mmtrack.sim.arm import make_arm, paper_law
from mmtrack.sim.control import gains

# Universal Robots' published DH parameters of the UR5 (standard DH): a_i, d_i, alpha_i.
DH = [(0.0, 0.089159, math.pi / 2), (-0.425, 0.0, 0.0), (-0.39225, 0.0, 0.0), (0.0, 0.10915, math.pi / 2),
      (0.0, 0.09465, -math.pi / 2), (0.0, 0.0823, 0.0)]
G = np.array([0.0, 0.0, -9.81])


def _plant():
    plant, _ = AddMultibodyPlantSceneGraph(DiagramBuilder(), 0.0)
    model = UR5.add(plant, "ur5", "none", "none")
    UR5.mount(plant, model, plant.world_frame())
    plant.Finalize()
    return plant, model


def _dh(q: np.ndarray) -> np.ndarray:
    """X (4 x 4) of UR's flange frame in UR's base frame (DH)."""
    X = np.eye(4)
    for (a, d, alpha), th in zip(DH, q):
        ct, st, ca, sa = math.cos(th), math.sin(th), math.cos(alpha), math.sin(alpha)
        X = X @ np.array([[ct, -st * ca, st * sa, a * ct], [st, ct * ca, -ct * sa, a * st], [0, sa, ca, d],
                          [0, 0, 0, 1]])
    return X


def _origin(el) -> np.ndarray:
    o = el.find("origin")
    X = np.eye(4)
    if o is not None:
        X[:3, :3] = urdf_arm.rpy_matrix([float(v) for v in o.get("rpy", "0 0 0").split()])
        X[:3, 3] = [float(v) for v in o.get("xyz", "0 0 0").split()]
    return X


def _rot(axis: np.ndarray, th: float) -> np.ndarray:
    """Rodrigues: rotation by th about the unit axis (4 x 4)."""
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    X = np.eye(4)
    X[:3, :3] = np.eye(3) + math.sin(th) * K + (1 - math.cos(th)) * K @ K
    return X


def _chain(q: np.ndarray) -> tuple[dict, list]:
    """The URDF the model loads, walked in numpy from base_link: each link's pose X_L0L (4 x 4), and each
    actuated joint's (world axis, origin)."""
    root = ET.fromstring(urdf_arm.urdf_text(SOURCE, "ur5", "none", "none"))
    by_parent = {}
    for j in root.findall("joint"):
        by_parent.setdefault(j.find("parent").get("link"), []).append(j)
    X = {"base_link": np.eye(4)}
    axes, todo, qs = [], ["base_link"], dict(zip(UR5.joints, q))
    while todo:
        parent = todo.pop()
        for j in by_parent.get(parent, []):
            X_J = X[parent] @ _origin(j)
            if j.get("type") == "revolute":
                a = np.array([float(v) for v in j.find("axis").get("xyz").split()])
                axes.append((j.get("name"), X_J[:3, :3] @ a, X_J[:3, 3]))
                X_J = X_J @ _rot(a, qs[j.get("name")])
            X[j.find("child").get("link")] = X_J
            todo.append(j.find("child").get("link"))
    return X, axes, root


def _samples(n: int = 6) -> np.ndarray:
    rng = np.random.default_rng(0)
    return np.vstack([UR5.ready(), rng.uniform(-math.pi, math.pi, (n, 6))])


def test_fk_matches_the_published_dh_and_a_numpy_chain():
    plant, model = _plant()
    ctx = plant.CreateDefaultContext()
    L0, tool0, E = (plant.GetFrameByName(n, model) for n in ("base_link", "tool0", UR5.tcp_frame))
    Rz_pi = np.diag([-1.0, -1.0, 1.0, 1.0])  # UR's base frame is base_link turned by pi about z (the URDF's `base`)
    for q in _samples():
        plant.SetPositions(ctx, q)
        X_flange = tool0.CalcPose(ctx, L0).GetAsMatrix4()
        np.testing.assert_allclose(X_flange, Rz_pi @ _dh(q), atol=1e-9)
        X, _, _ = _chain(q)
        np.testing.assert_allclose(E.CalcPose(ctx, L0).GetAsMatrix4(), X["ur5_tool"], atol=1e-12)
        np.testing.assert_allclose(X["ur5_tool"][:3, 3], (X_flange @ [0, 0, TOOL_LENGTH, 1])[:3], atol=1e-12)


def test_gravity_torques_match_the_urdf_inertials():
    """Drake's gravity generalised forces = sum_i m_i J_com_i^T g over the URDF's links (base welded), J's
    columns a_j x (c_i - o_j)."""
    plant, _ = _plant()
    ctx = plant.CreateDefaultContext()
    for q in _samples():
        plant.SetPositions(ctx, q)
        X, axes, root = _chain(q)
        tau = np.zeros(6)
        for link in root.findall("link"):
            inertial = link.find("inertial")
            if inertial is None:
                continue
            m = float(inertial.find("mass").get("value"))
            c = (X[link.get("name")] @ _origin(inertial))[:3, 3]
            for j, (name, a, o) in enumerate(axes):
                if _downstream(root, name, link.get("name")):
                    tau[UR5.joints.index(name)] += m * G @ np.cross(a, c - o)
        np.testing.assert_allclose(plant.CalcGravityGeneralizedForces(ctx), tau, atol=1e-9)
        assert np.abs(tau).max() > 1.0  # the arm is heavy enough for the check to mean something


def _downstream(root, joint: str, link: str) -> bool:
    """Whether `link` moves with `joint` (it is the joint's child or below it)."""
    parent_of = {j.find("child").get("link"): j for j in root.findall("joint")}
    while link in parent_of:
        j = parent_of[link]
        if j.get("name") == joint:
            return True
        link = j.find("parent").get("link")
    return False


def test_collision_spheres_cover_every_links_mesh():
    folder = urdf_arm.prepare(SOURCE)
    assert folder.name == urdf_arm.cache_key(SOURCE) and folder.name.startswith("ur5-erd")  # its own cache
    _, _, root = _chain(UR5.ready())
    boxes = urdf_arm.link_boxes(SOURCE)
    chain = ["base_link", "shoulder_link", "upper_arm_link", "forearm_link", "wrist_1_link", "wrist_2_link",
             "wrist_3_link", "ur5_tool"]
    assert set(chain) <= set(boxes)
    source = ET.parse(urdf_arm.source_dir(SOURCE) / SOURCE.urdf).getroot()
    for link in source.findall("link"):
        for col in link.findall("collision"):
            mesh = col.find("geometry/mesh")
            if mesh is None:
                continue
            pts = trimesh.load(folder / "collision" / f"{Path(mesh.get('filename')).stem}.obj", force="mesh").vertices
            spheres = urdf_arm.box_spheres(boxes[link.get("name")])
            d = np.min([np.linalg.norm(pts - c, axis=1) - r for c, r in spheres], axis=0)
            assert d.max() <= 1e-9, link.get("name")


def test_reach_band_boundary_holds_for_the_ur5():
    data = _quick_data()
    data["team"]["arm"] = "ur5"
    s = scenario_from_dict(data)
    models = reach_models(s)
    assert models[0] is models[1] is models[2] and models[0].arm is UR5
    for i in range(s.team.n_robots):
        pts = band_boundary(s, models[i], i, n=12)
        for b in pts:
            assert models[i].hold(i, b).ok, (i, b)


def _quick_data() -> dict:
    import yaml

    return yaml.safe_load(scenario_path("quick").read_text())


def _mixed():
    s = load_scenario(scenario_path("quick"))
    team = dataclasses.replace(s.team, robots=[RobotSpec("panda"), RobotSpec("panda"), RobotSpec("ur5")])
    return dataclasses.replace(s, team=team)


def test_team_robots_pick_each_arm_and_bad_input_names_the_field(tmp_path, capsys):
    s = _mixed()
    assert [a.name for a in arm_models(s.team)] == ["panda", "panda", "ur5"]
    kp, kv = gains(s.controller, s.team)
    assert len(kp) == 10 + 10 + 9 and tuple(kp[-6:]) == UR5.kp and tuple(kv[3:10]) == arm_models(s.team)[0].kv
    data = _quick_data()
    data["team"]["robots"] = [{"arm": "panda"}, {"arm": "panda"}, {"arm": "x"}]
    with pytest.raises(ScenarioError) as e:
        scenario_from_dict(data)
    assert str(e.value) == "team.robots[2].arm: unknown arm 'x'; known: panda, ur5"
    data["team"]["robots"] = [{"arm": "ur5"}]
    with pytest.raises(ScenarioError) as e:
        scenario_from_dict(data)
    assert str(e.value).startswith("team.robots: 1 entries for the team's 3 robots")
    data["team"]["robots"] = [{}, {}, {"arm": "ur5"}]
    data["controller"] = {"kp_arm": [1.0] * 7}
    path = tmp_path / "bad.yaml"
    path.write_text(json.dumps(data))
    assert main(["check", str(path)]) == 2
    assert capsys.readouterr().err.strip() == "mmtrack: error: controller.kp_arm: 7 gains for the ur5's 6 joints"


def test_control_analysis_takes_the_robots_arm():
    s = _mixed()
    arm = make_arm(s, robot=2)
    assert arm.model is UR5 and arm.n == 6
    law = paper_law(arm)
    np.testing.assert_array_equal(law.kp, UR5.kp)
    panda = make_arm(s, mobile=True, robot=0)
    assert panda.n == 10 and tuple(panda.effort_limits[3:]) == arm_models(s.team)[0].limits.effort


def test_ur5_gains_hold_the_object_still_with_a_small_sag():
    s = _mixed()
    run = simulate_team(s, duration=1.5)
    tail = run.t >= 1.0
    sag = run.p_O_ref[tail, 2] - run.p_O[tail, 2]
    assert np.all(np.isfinite(run.p_O)) and 0.0 < sag.mean() < 1e-3


def test_mixed_team_closed_loop_on_quick(tmp_path):
    path = tmp_path / "mixed_quick.yaml"
    data = _quick_data()
    data["team"]["robots"] = [{"arm": "panda"}, {"arm": "panda"}, {"arm": "ur5"}]
    path.write_text(json.dumps(data))
    out = tmp_path / "run"
    assert main(["run", str(path), "--out", str(out), "--quiet", "--no-meshcat"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["success"] is True and summary["contacts"]["count"] == 0
    assert summary["stl_robustness_executed"] > 0 and summary["grasp_stretch_max_m"] < 0.01
    assert summary["actuation"]["arm_joints_4_6"]["effort_limit"] == [28.0]  # the UR5's wrists
