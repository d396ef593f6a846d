"""The team's plant in Drake: N arms (`team.arm`, `mmtrack.model.arms`) on mobile bases (holonomic or
differential) rigidly grasping one box.

Frames (monogram notation): W world, O object, B_i base of robot i (on the floor, at the
base's centre), E_i the hand's TCP (`ArmModel.tcp_frame`), G_i the grasp frame on the object.
The rigid grasp (the paper's Assumption 1, `mmtrack.model.grasp`) is a compliant bushing between
E_i and G_i (the paper's choice), or a SAP weld constraint. Robot i's generalised coordinates in
the paper's order are q_i = [b_x, b_y, yaw, theta_1..theta_n] (`Robot.q_indices`, n_q = 3 + n). The initial
configuration is `mmtrack.model.initial`, distance queries `mmtrack.model.proximity`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from pydrake.geometry import Box, CollisionFilterDeclaration, Cylinder, GeometryId, GeometrySet, SceneGraph
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.plant import (
    AddMultibodyPlant,
    ApplyMultibodyPlantConfig,
    CoulombFriction,
    MultibodyPlant,
    MultibodyPlantConfig,
)
from pydrake.multibody.tree import (
    FixedOffsetFrame,
    Joint,
    LinearBushingRollPitchYaw,
    ModelInstanceIndex,
    PdControllerGains,
    PrismaticJoint,
    RevoluteJoint,
    RigidBody,
    SpatialInertia,
    UnitInertia,
)
from pydrake.systems.framework import DiagramBuilder

from mmtrack.config.scenario import Scenario
from mmtrack.model import formation
from mmtrack.model.arm_model import ArmModel, Collision, Visual
from mmtrack.model.arms import arm_models, robot_size, robot_slices
from mmtrack.model.grasp import bushing_legs, grasp_frames
from mmtrack.model.obstacles import OBSTACLE_RGBA, obstacle_shape

BASE_EFFORT = (2000.0, 2000.0, 500.0)  # N, N, N*m
DRIVEN_JOINTS = ("base_x", "base_y")  # a differential base's: driven only along its heading
OBJECT_RGBA = (0.2, 0.45, 0.85, 1.0)


@dataclass
class Robot:
    """Handles of one mobile manipulator in a finalised plant."""

    index: int
    arm: ArmModel
    model: object  # ModelInstanceIndex
    base_body: object
    hand_body: object
    E: object  # the TCP frame E_i
    joints: list  # paper order: base_x, base_y, base_yaw, the arm's joints
    q_indices: np.ndarray  # into the plant's q, paper order (n_q,)
    v_indices: np.ndarray  # into the plant's v, paper order (n_q,)
    actuator_indices: np.ndarray  # into the plant's actuation vector, paper order (n_q,)

    @property
    def n_q(self) -> int:
        """The robot's coordinates: its base's 3 and its arm's joints (`arms.robot_size`)."""
        return robot_size(self.arm)


@dataclass
class Team:
    """A finalised plant with N robots, the object and the obstacles, plus handles and grasp data."""

    scenario: Scenario
    plant: MultibodyPlant
    scene_graph: SceneGraph | None
    robots: list[Robot]
    object_body: object | None
    X_OG: list[RigidTransform]  # grasp frames on the object
    obstacle_geometries: list = field(default_factory=list)

    @property
    def n(self) -> int:
        return len(self.robots)

    @property
    def q_indices(self) -> np.ndarray:
        """All robots' coordinates in the plant's q, robot-major paper order (sum of n_q,)."""
        return np.concatenate([r.q_indices for r in self.robots])

    @property
    def v_indices(self) -> np.ndarray:
        return np.concatenate([r.v_indices for r in self.robots])

    @property
    def actuator_indices(self) -> np.ndarray:
        return np.concatenate([r.actuator_indices for r in self.robots])

    @property
    def slices(self) -> list[slice]:
        """Robot i's coordinates in the team's stacked vectors (robot-major paper order, `arms.robot_slices`)."""
        return robot_slices(self.scenario.team)


def new_plant(config: MultibodyPlantConfig) -> MultibodyPlant:
    """A standalone plant (no SceneGraph) configured by `config` as `AddMultibodyPlant` configures the team's."""
    plant = MultibodyPlant(config.time_step)
    ApplyMultibodyPlantConfig(config, plant)
    return plant


def add_mobile_base(plant: MultibodyPlant, scenario: Scenario, model, i: int):
    """Planar x, y, yaw joints from the world to a cylinder base body; returns (joints, base body)."""
    spec = scenario.team.base
    tiny = SpatialInertia(0.01, np.zeros(3), UnitInertia.SolidSphere(0.01))
    slider_x = plant.AddRigidBody("base_slider_x", model, tiny)
    slider_y = plant.AddRigidBody("base_slider_y", model, tiny)
    base = plant.AddRigidBody(
        "base",
        model,
        SpatialInertia.SolidCylinderWithMass(spec.mass, spec.radius, spec.height, [0, 0, 1]).Shift(
            [0, 0, -0.5 * spec.height]
        ),
    )
    jx = plant.AddJoint(PrismaticJoint("base_x", plant.world_frame(), slider_x.body_frame(), [1, 0, 0]))
    jy = plant.AddJoint(PrismaticJoint("base_y", slider_x.body_frame(), slider_y.body_frame(), [0, 1, 0]))
    jyaw = plant.AddJoint(RevoluteJoint("base_yaw", slider_y.body_frame(), base.body_frame(), [0, 0, 1]))
    return [jx, jy, jyaw], base


def _register_base_geometry(plant: MultibodyPlant, scenario: Scenario, base, visual: Visual) -> None:
    spec = scenario.team.base
    X_BG = RigidTransform([0, 0, 0.5 * spec.height])
    shape = Cylinder(spec.radius, spec.height)
    plant.RegisterCollisionGeometry(base, X_BG, shape, "base_collision", CoulombFriction(0.5, 0.5))
    if visual != "none":
        plant.RegisterVisualGeometry(base, X_BG, shape, "base_visual", [0.3, 0.3, 0.32, 1.0])


def add_team(
    builder: DiagramBuilder,
    scenario: Scenario,
    q0: np.ndarray,
    *,
    collision: Collision = "mesh",
    visual: Visual = "none",
    plant_config: MultibodyPlantConfig | None = None,
    pd_gains: tuple[np.ndarray, np.ndarray] | None = None,
) -> Team:
    """Add the team's plant (finalised) and its SceneGraph to `builder`; the caller builds the diagram.

    `q0` (sum of n_q,): the robots' coordinates in the paper's order, usually
    `mmtrack.model.initial.initial_configuration`; they and the object's start pose become the
    plant's default positions. `collision` picks the robots' collision geometry (obstacles, object,
    floor and bases always have theirs). `plant_config` None is a kinematic model (a continuous
    plant without the grasp) for kinematics and geometry; given, it is the physical team: that
    plant and the rigid grasp of `team.grasp_model`. `pd_gains` (K_p, K_v diagonals, n_q per robot,
    robot-major paper order) become the joint actuators' PD controller gains, which the plant then
    applies itself (the controller decides: `mmtrack.sim.station` passes them for
    `controller.pd_implementation: implicit`). Use the station for simulation.
    """
    team = build_team(builder, scenario, collision, visual, plant_config, pd_gains)
    q = team.plant.GetDefaultPositions().copy()
    q[team.q_indices] = np.asarray(q0, float)
    team.plant.SetDefaultPositions(q)
    return team


def build_team(builder: DiagramBuilder, scenario: Scenario, collision: Collision, visual: Visual,
               plant_config: MultibodyPlantConfig | None = None,
               pd_gains: tuple[np.ndarray, np.ndarray] | None = None) -> Team:
    """The plant of `add_team`, its default positions the nominal formation with the arms at q_ready."""
    physical = plant_config is not None
    plant, scene_graph = AddMultibodyPlant(plant_config if physical else MultibodyPlantConfig(time_step=0.0), builder)
    parts = [_add_robot(plant, scenario, i, collision, visual, pd_gains) for i in range(scenario.team.n_robots)]
    obj = _add_object(plant, scenario, visual)
    obstacle_ids = _add_obstacles(plant, scenario, visual)
    floor_id = _add_floor(plant, scenario, visual)
    X_OG = grasp_frames(scenario)
    arms = arm_models(scenario.team)
    hands = [plant.GetBodyByName(arm.tcp_frame, model) for arm, (model, _, _) in zip(arms, parts)]
    _add_grasp(plant, scenario, physical, hands, obj, X_OG)
    plant.Finalize()
    plant.SetDefaultFloatingBaseBodyPose(obj, X_WO_start(scenario))
    robots = [_robot_handles(plant, i, arms[i], model, joints, base) for i, (model, joints, base) in enumerate(parts)]
    team = Team(scenario, plant, scene_graph, robots, obj, X_OG, obstacle_ids)
    _filter_collisions(team, floor_id)
    _set_nominal_positions(team)
    return team


def _add_robot(plant: MultibodyPlant, scenario: Scenario, i: int, collision: Collision, visual: Visual,
               pd_gains: tuple[np.ndarray, np.ndarray] | None) -> tuple[ModelInstanceIndex, list[Joint], RigidBody]:
    """Robot i: its arm welded on top of its mobile base, the base's actuators and, given `pd_gains`
    (K_p, K_v of all the team's actuators, robot-major), its actuators' PD gains; returns (model instance,
    base joints, base body)."""
    arm = arm_models(scenario.team)[i]
    model = arm.add(plant, f"robot{i}", collision, visual)
    joints, base = add_mobile_base(plant, scenario, model, i)
    _register_base_geometry(plant, scenario, base, visual)
    mount_on_base(plant, scenario, arm, model, base)
    differential = scenario.team.base.drive == "differential"
    for j, effort in zip(joints, base_efforts(scenario)):
        plant.AddJointActuator(f"{j.name()}_motor", j, effort)
    if pd_gains is not None:
        kp, kv = (g[robot_slices(scenario.team)[i]] for g in pd_gains)
        names = [j.name() for j in joints] + list(arm.joints)
        for name, p, d in zip(names, kp, kv):
            if differential and name in DRIVEN_JOINTS:
                continue  # the drive force along the heading comes from the controller (mmtrack.sim.control)
            plant.GetJointActuatorByName(f"{name}_motor", model).set_controller_gains(PdControllerGains(p=p, d=d))
    return model, joints, base


def mount_on_base(plant: MultibodyPlant, scenario: Scenario, arm: ArmModel, model: ModelInstanceIndex,
                  base: RigidBody) -> None:
    """Weld the arm's base frame L0 to the base body B at the base's top, X_BL0 = [0, 0, team.base.height]."""
    arm.mount(plant, model, base.body_frame(), RigidTransform([0, 0, scenario.team.base.height]))


def base_efforts(scenario: Scenario) -> tuple[float, float, float]:
    """The base actuators' effort limits (N, N, N*m): a differential base's x and y carry its drive force
    along the heading, at most `team.base.drive_force_limit` on each axis."""
    if scenario.team.base.drive == "differential":
        f = scenario.team.base.drive_force_limit
        return (f, f, BASE_EFFORT[2])
    return BASE_EFFORT


def _add_object(plant: MultibodyPlant, scenario: Scenario, visual: Visual) -> RigidBody:
    """The object O: a free box body with its collision (and visual) geometry."""
    spec = scenario.object
    obj_model = plant.AddModelInstance("object")
    obj = plant.AddRigidBody("object", obj_model, SpatialInertia.SolidBoxWithMass(spec.mass, *spec.size))
    shape = Box(*spec.size)
    plant.RegisterCollisionGeometry(obj, RigidTransform(), shape, "object_collision", CoulombFriction(0.8, 0.6))
    if visual != "none":
        plant.RegisterVisualGeometry(obj, RigidTransform(), shape, "object_visual", list(OBJECT_RGBA))
    return obj


def _add_obstacles(plant: MultibodyPlant, scenario: Scenario, visual: Visual) -> list[GeometryId]:
    """The obstacles' geometry on the world body; returns their collision geometries' ids."""
    obstacle_ids = []
    world = plant.world_body()
    for obs in scenario.obstacles:
        shape, X_WS = obstacle_shape(obs)
        obstacle_ids.append(
            plant.RegisterCollisionGeometry(world, X_WS, shape, f"obstacle_{obs.name}", CoulombFriction(0.5, 0.5))
        )
        if visual != "none":
            plant.RegisterVisualGeometry(world, X_WS, shape, f"obstacle_{obs.name}_visual", list(OBSTACLE_RGBA))
    return obstacle_ids


def _add_floor(plant: MultibodyPlant, scenario: Scenario, visual: Visual) -> GeometryId:
    """The floor: a slab the size of the workspace plus 1 m each side, its top at z = 0 (a half space
    would limit distance queries); returns its collision geometry's id."""
    (x0, x1), (y0, y1) = scenario.workspace.x, scenario.workspace.y
    X_WF = RigidTransform([(x0 + x1) / 2, (y0 + y1) / 2, -0.05])
    floor = Box(x1 - x0 + 2.0, y1 - y0 + 2.0, 0.1)
    floor_id = plant.RegisterCollisionGeometry(plant.world_body(), X_WF, floor, "floor", CoulombFriction(0.8, 0.6))
    if visual != "none":
        plant.RegisterVisualGeometry(plant.world_body(), X_WF, floor, "floor_visual", [0.85, 0.85, 0.8, 1.0])
    return floor_id


def _add_grasp(plant: MultibodyPlant, scenario: Scenario, physical: bool, hands: list[RigidBody], obj: RigidBody,
               X_OG: list[RigidTransform]) -> None:
    """Each hand's TCP E_i held at G_i = X_OG[i] on the object: in a physical plant by
    `team.grasp_model` (weld, implicit bushing's legs, or Drake's bushing between E_i and the frame
    `grasp{i}`); a kinematic plant gets the frames `grasp{i}` only."""
    if physical and scenario.team.grasp_model == "weld":
        for i, hand in enumerate(hands):
            plant.AddWeldConstraint(hand, RigidTransform(), obj, X_OG[i])
    elif physical and scenario.team.grasp_model == "implicit_bushing":
        legs = bushing_legs(scenario.team.bushing)
        for i, hand in enumerate(hands):
            for leg in legs:
                plant.AddDistanceConstraint(hand, leg.p_EP, obj, X_OG[i] @ leg.p_GQ, leg.length, leg.stiffness,
                                            leg.damping)
    else:
        grasps = [plant.AddFrame(FixedOffsetFrame(f"grasp{i}", obj.body_frame(), X_OG[i])) for i in range(len(X_OG))]
        if physical:
            b = scenario.team.bushing
            for hand, G in zip(hands, grasps):
                plant.AddForceElement(
                    LinearBushingRollPitchYaw(
                        hand.body_frame(),
                        G,
                        [b.rotational_stiffness] * 3,
                        [b.rotational_damping] * 3,
                        [b.translational_stiffness] * 3,
                        [b.translational_damping] * 3,
                    )
                )


def _robot_handles(plant: MultibodyPlant, i: int, arm: ArmModel, model: ModelInstanceIndex, joints: list[Joint],
                   base: RigidBody) -> Robot:
    """Robot i's handles in the finalised plant, its coordinates in the paper's order."""
    all_joints = joints + arm.joints_of(plant, model)
    act = {plant.get_joint_actuator(a).joint().index(): a for a in plant.GetJointActuatorIndices(model)}
    return Robot(
        index=i,
        arm=arm,
        model=model,
        base_body=base,
        hand_body=plant.GetBodyByName(arm.hand_body, model),
        E=plant.GetFrameByName(arm.tcp_frame, model),
        joints=all_joints,
        q_indices=np.array([j.position_start() for j in all_joints]),
        v_indices=np.array([j.velocity_start() for j in all_joints]),
        actuator_indices=np.array([int(act[j.index()]) for j in all_joints]),
    )


def _set_nominal_positions(team: Team) -> None:
    """The plant's default positions: the bases at the nominal formation around the object's start,
    the arms at q_ready."""
    scenario, plant = team.scenario, team.plant
    q = plant.GetDefaultPositions().copy()
    yaw_O = math.radians(scenario.object.yaw_deg)
    b = formation.nominal_base_positions(scenario, np.array(scenario.object.start[:2]), yaw_O)
    psi = formation.nominal_base_yaws(scenario, yaw_O)
    for r in team.robots:
        q[r.q_indices] = np.concatenate([[b[r.index, 0], b[r.index, 1], psi[r.index]], r.arm.ready()])
    plant.SetDefaultPositions(q)


def X_WO_start(scenario: Scenario) -> RigidTransform:
    """The object's start pose in the world."""
    return RigidTransform(RotationMatrix.MakeZRotation(math.radians(scenario.object.yaw_deg)), scenario.object.start)


def _filter_collisions(team: Team, floor_id) -> None:
    """Physics ignores: each robot with itself, each hand with the object, the bases with the floor."""
    plant, sg = team.plant, team.scene_graph
    manager = sg.collision_filter_manager()
    decl = CollisionFilterDeclaration()
    for r in team.robots:
        bodies = [plant.get_body(b) for b in plant.GetBodyIndices(r.model)]
        decl.ExcludeWithin(plant.CollectRegisteredGeometries(bodies))
        decl.ExcludeBetween(plant.CollectRegisteredGeometries([r.base_body]), GeometrySet(floor_id))
        if team.object_body is not None:
            hand_side = [plant.GetBodyByName(n, r.model) for n in r.arm.grasp_contact]
            decl.ExcludeBetween(
                plant.CollectRegisteredGeometries(hand_side), plant.CollectRegisteredGeometries([team.object_body])
            )
    manager.Apply(decl)
