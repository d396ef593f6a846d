"""The team in Drake: N Pandas on holonomic mobile bases rigidly grasping one box, in the world.

Frames (monogram notation): W world, O object, B_i base of robot i (on the floor, at the
base's centre), E_i the hand's TCP (`panda_hand_tcp`), G_i the grasp frame on the object.
The rigid grasp (the paper's Assumption 1) is a `LinearBushingRollPitchYaw` between E_i and
G_i (the paper's choice), or a SAP weld constraint. Robot i's generalised coordinates in the
paper's order are q_i = [b_x, b_y, yaw, theta_1..theta_7] (`Team.q_indices[i]`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from pydrake.geometry import (
    Box,
    Capsule,
    CollisionFilterDeclaration,
    Convex,
    Cylinder,
    GeometrySet,
    InMemoryMesh,
    Mesh,
    SceneGraph,
    Sphere,
)
from pydrake.common import MemoryFile
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.inverse_kinematics import InverseKinematics
from pydrake.multibody.plant import (
    AddMultibodyPlant,
    ApplyMultibodyPlantConfig,
    CoulombFriction,
    MultibodyPlant,
    MultibodyPlantConfig,
)
from pydrake.multibody.tree import (
    PdControllerGains,
    FixedOffsetFrame,
    LinearBushingRollPitchYaw,
    PrismaticJoint,
    RevoluteJoint,
    SpatialInertia,
    UnitInertia,
)
from pydrake.solvers import Solve
from pydrake.systems.framework import DiagramBuilder

from mmtrack import formation
from mmtrack.control import gains
from mmtrack.panda import ARM_JOINTS, Q_READY, Collision, Visual, add_panda
from mmtrack.scenario import (
    IMPLICIT_BUSHING_RINGS,
    BushingSpec,
    Obstacle,
    Scenario,
    ScenarioError,
    implicit_bushing_gains,
)

# The TCP orientation in the arm's base frame at Q_READY: x forward, z down (checked in tests).
R_BE_READY = RotationMatrix(np.diag([1.0, -1.0, -1.0]))
BASE_JOINTS = ("base_x", "base_y", "base_yaw")
BASE_EFFORT = (2000.0, 2000.0, 500.0)  # N, N, N*m
OBSTACLE_RGBA = (0.85, 0.2, 0.2, 1.0)
OBJECT_RGBA = (0.2, 0.45, 0.85, 1.0)


@dataclass
class Robot:
    """Handles of one mobile Panda in a finalised plant."""

    index: int
    model: object  # ModelInstanceIndex
    base_body: object
    hand_body: object
    E: object  # the TCP frame E_i
    joints: list  # paper order: base_x, base_y, base_yaw, panda_joint1..7
    q_indices: np.ndarray  # into the plant's q, paper order (10,)
    v_indices: np.ndarray  # into the plant's v, paper order (10,)
    actuator_indices: np.ndarray  # into the plant's actuation vector, paper order (10,)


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
    roles: dict | None = field(default=None, repr=False)  # `geometry_roles`, built on first use
    pair_index: PairIndex | None = field(default=None, repr=False)  # `pair_index`, built on first use

    @property
    def n(self) -> int:
        return len(self.robots)

    @property
    def q_indices(self) -> np.ndarray:
        """All robots' coordinates in the plant's q, robot-major paper order (10 N,)."""
        return np.concatenate([r.q_indices for r in self.robots])

    @property
    def v_indices(self) -> np.ndarray:
        return np.concatenate([r.v_indices for r in self.robots])

    @property
    def actuator_indices(self) -> np.ndarray:
        return np.concatenate([r.actuator_indices for r in self.robots])


def grasp_frames(scenario: Scenario) -> list[RigidTransform]:
    """X_OG_i: each hand's TCP pose relative to the object at the grasp, pointing down.

    The orientation is the TCP's at the ready posture with the base facing the object, so
    the consistent initial configuration is near Q_READY.
    """
    p_OG = formation.grasp_points_O(scenario)
    out = []
    for theta, p in zip(formation.bearings(scenario), p_OG):
        R_OB = RotationMatrix.MakeZRotation(theta + math.pi)  # base x-axis towards the object
        out.append(RigidTransform(R_OB @ R_BE_READY, p))
    return out


def _prism_mesh(obs: Obstacle) -> InMemoryMesh:
    """OBJ text of an obstacle prism, for Drake's Convex shape."""
    fp = obs.footprint
    m = len(fp)
    lines = [f"v {x:.9g} {y:.9g} 0" for x, y in fp] + [f"v {x:.9g} {y:.9g} {obs.height:.9g}" for x, y in fp]
    lines.append("f " + " ".join(str(i + 1) for i in reversed(range(m))))
    lines.append("f " + " ".join(str(m + i + 1) for i in range(m)))
    for i in range(m):
        j = (i + 1) % m
        lines.append(f"f {i + 1} {j + 1} {m + j + 1} {m + i + 1}")
    return InMemoryMesh(mesh_file=MemoryFile("\n".join(lines) + "\n", ".obj", f"{obs.name}.obj"))


def obstacle_shape(obs: Obstacle) -> tuple[object, RigidTransform]:
    """Drake shape and pose X_WS of an obstacle prism (a Box where possible, else a Convex)."""
    if obs.box is not None:
        shape = Box(obs.box.size[0], obs.box.size[1], obs.height)
        X_WS = RigidTransform(
            RotationMatrix.MakeZRotation(math.radians(obs.box.yaw_deg)),
            [obs.box.center[0], obs.box.center[1], 0.5 * obs.height],
        )
        return shape, X_WS
    return Convex(_prism_mesh(obs)), RigidTransform()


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


@dataclass(frozen=True)
class BushingLeg:
    """One compliant SAP distance constraint of `bushing_legs`: from P (hand frame E, m) to Q (grasp
    frame G, m), free length (m), stiffness (N/m), damping (N*s/m)."""

    p_EP: np.ndarray
    p_GQ: np.ndarray
    length: float
    stiffness: float
    damping: float


LEG_LENGTH = 0.05  # m


def bushing_legs(b: BushingSpec) -> list[BushingLeg]:
    """The bushing's gains as 12 compliant distance constraints, which SAP treats implicitly (the
    explicit `LinearBushingRollPitchYaw` bounds the plant step by its spring and damper rates).
    For each axis pair (j, m) of (x, y), (y, z), (z, x): two legs along e_j at +-a e_m, in two rings
    a_1, a_2 (`scenario.IMPLICIT_BUSHING_RINGS`). To first order in the deflection each pair gives
    translation along e_j and rotation about e_m x e_j, with no coupling by symmetry: stiffness
    diag(2 (k_1 + k_2) I, 2 (k_1 a_1^2 + k_2 a_2^2) I) (translation, rotation), the same for damping;
    the bushing's four gains fix (k_1, k_2) and (c_1, c_2) (`scenario.implicit_bushing_gains`)."""
    k, c = implicit_bushing_gains(b)
    L = LEG_LENGTH
    legs, I3 = [], np.eye(3)
    for j in range(3):
        u, e_m = I3[j], I3[(j + 1) % 3]
        for ring, a in enumerate(IMPLICIT_BUSHING_RINGS):
            for sign in (1.0, -1.0):
                d = sign * a * e_m
                legs.append(BushingLeg(d - 0.5 * L * u, d + 0.5 * L * u, L, float(k[ring]), float(c[ring])))
    return legs


def add_team(
    builder: DiagramBuilder,
    scenario: Scenario,
    q0: np.ndarray,
    *,
    collision: Collision = "mesh",
    visual: Visual = "none",
    plant_config: MultibodyPlantConfig | None = None,
) -> Team:
    """Add the team's plant (finalised) and its SceneGraph to `builder`; the caller builds the diagram.

    `q0` (10 N,): the robots' coordinates in the paper's order, usually `initial_configuration`;
    they and the object's start pose become the plant's default positions. `collision` picks the
    robots' collision geometry (obstacles, object, floor and bases always have theirs).
    `plant_config` None is a kinematic model (a continuous plant without the grasp or actuator
    gains) for kinematics and geometry; given, it is the physical team: that plant, the rigid
    grasp of `team.grasp_model`, and, with `controller.pd_implementation: implicit`, the PD gains
    as the actuators' controller gains (see `mmtrack.control`). `mmtrack.station` builds the
    physical team; use it for simulation.
    """
    team = _build(builder, scenario, collision, visual, plant_config)
    q = team.plant.GetDefaultPositions().copy()
    q[team.q_indices] = np.asarray(q0, float)
    team.plant.SetDefaultPositions(q)
    return team


def _build(builder: DiagramBuilder, scenario: Scenario, collision: Collision, visual: Visual,
           plant_config: MultibodyPlantConfig | None) -> Team:
    """The plant of `add_team`, its default positions the nominal formation with the arms at Q_READY."""
    physical = plant_config is not None
    plant, scene_graph = AddMultibodyPlant(plant_config if physical else MultibodyPlantConfig(time_step=0.0), builder)
    implicit_pd = physical and scenario.controller.pd_implementation == "implicit"
    pd_gains = gains(scenario.controller, scenario.team.n_robots) if implicit_pd else None
    robots_raw = []
    for i in range(scenario.team.n_robots):
        model = add_panda(plant, f"robot{i}", collision, visual)
        joints, base = add_mobile_base(plant, scenario, model, i)
        _register_base_geometry(plant, scenario, base, visual)
        plant.WeldFrames(
            base.body_frame(),
            plant.GetFrameByName("panda_link0", model),
            RigidTransform([0, 0, scenario.team.base.height]),
        )
        for j, effort in zip(joints, BASE_EFFORT):
            plant.AddJointActuator(f"{j.name()}_motor", j, effort)
        if pd_gains is not None:
            kp, kv = (g[10 * i : 10 * i + 10] for g in pd_gains)
            names = [j.name() for j in joints] + list(ARM_JOINTS)
            for name, p, d in zip(names, kp, kv):
                plant.GetJointActuatorByName(f"{name}_motor", model).set_controller_gains(PdControllerGains(p=p, d=d))
        robots_raw.append((model, joints, base))

    spec = scenario.object
    obj_model = plant.AddModelInstance("object")
    obj = plant.AddRigidBody("object", obj_model, SpatialInertia.SolidBoxWithMass(spec.mass, *spec.size))
    shape = Box(*spec.size)
    plant.RegisterCollisionGeometry(obj, RigidTransform(), shape, "object_collision", CoulombFriction(0.8, 0.6))
    if visual != "none":
        plant.RegisterVisualGeometry(obj, RigidTransform(), shape, "object_visual", list(OBJECT_RGBA))

    obstacle_ids = []
    world = plant.world_body()
    for obs in scenario.obstacles:
        shape, X_WS = obstacle_shape(obs)
        obstacle_ids.append(
            plant.RegisterCollisionGeometry(world, X_WS, shape, f"obstacle_{obs.name}", CoulombFriction(0.5, 0.5))
        )
        if visual != "none":
            plant.RegisterVisualGeometry(world, X_WS, shape, f"obstacle_{obs.name}_visual", list(OBSTACLE_RGBA))
    # The floor is a slab the size of the workspace (a half space would limit distance queries).
    (x0, x1), (y0, y1) = scenario.workspace.x, scenario.workspace.y
    X_WF = RigidTransform([(x0 + x1) / 2, (y0 + y1) / 2, -0.05])
    floor = Box(x1 - x0 + 2.0, y1 - y0 + 2.0, 0.1)
    floor_id = plant.RegisterCollisionGeometry(world, X_WF, floor, "floor", CoulombFriction(0.8, 0.6))
    if visual != "none":
        plant.RegisterVisualGeometry(world, X_WF, floor, "floor_visual", [0.85, 0.85, 0.8, 1.0])

    X_OG = grasp_frames(scenario)
    hands = [plant.GetBodyByName("panda_hand_tcp", model) for model, _, _ in robots_raw]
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

    plant.Finalize()
    plant.SetDefaultFloatingBaseBodyPose(obj, X_WO_start(scenario))

    robots = []
    for i, (model, joints, base) in enumerate(robots_raw):
        all_joints = joints + [plant.GetJointByName(n, model) for n in ARM_JOINTS]
        act = {plant.get_joint_actuator(a).joint().index(): a for a in plant.GetJointActuatorIndices(model)}
        robots.append(
            Robot(
                index=i,
                model=model,
                base_body=base,
                hand_body=plant.GetBodyByName("panda_hand", model),
                E=plant.GetFrameByName("panda_hand_tcp", model),
                joints=all_joints,
                q_indices=np.array([j.position_start() for j in all_joints]),
                v_indices=np.array([j.velocity_start() for j in all_joints]),
                actuator_indices=np.array([int(act[j.index()]) for j in all_joints]),
            )
        )
    team = Team(scenario, plant, scene_graph, robots, obj, X_OG, obstacle_ids)
    _filter_collisions(team, floor_id)
    q = plant.GetDefaultPositions().copy()
    yaw_O = math.radians(scenario.object.yaw_deg)
    b = formation.nominal_base_positions(scenario, np.array(scenario.object.start[:2]), yaw_O)
    psi = formation.nominal_base_yaws(scenario, yaw_O)
    for r in robots:
        q[r.q_indices] = np.concatenate([[b[r.index, 0], b[r.index, 1], psi[r.index]], Q_READY])
    plant.SetDefaultPositions(q)
    return team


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
            hand_side = [plant.GetBodyByName(n, r.model)
                         for n in ("panda_hand", "panda_leftfinger", "panda_rightfinger")]
            decl.ExcludeBetween(
                plant.CollectRegisteredGeometries(hand_side), plant.CollectRegisteredGeometries([team.object_body])
            )
    manager.Apply(decl)


def initial_configuration(scenario: Scenario) -> np.ndarray:
    """The consistent initial configuration q0 (10 N,): the robots' coordinates in the paper's
    order with the bases in the nominal formation around the object's start and every TCP on
    its grasp frame (exact to 1e-6 m, 1e-5 rad). Compute it once and pass it on (`add_team`,
    the station, the IK).

    Raises ScenarioError naming `team.formation_radius` when a robot cannot reach its grasp.
    """
    team = _build(DiagramBuilder(), scenario, "none", "none", None)
    plant = team.plant
    X_WO = X_WO_start(scenario)
    q = plant.GetDefaultPositions().copy()
    ik = InverseKinematics(plant, with_joint_limits=True)
    prog, qv = ik.prog(), ik.q()
    fixed = np.setdiff1d(np.arange(plant.num_positions()), np.concatenate([r.q_indices[3:] for r in team.robots]))
    prog.AddBoundingBoxConstraint(q[fixed], q[fixed], qv[fixed])
    for r in team.robots:
        X_WG = X_WO @ team.X_OG[r.index]
        ik.AddPositionConstraint(r.E, [0, 0, 0], plant.world_frame(), X_WG.translation(), X_WG.translation())
        ik.AddOrientationConstraint(r.E, RotationMatrix(), plant.world_frame(), X_WG.rotation(), 0.0)
        arm = r.q_indices[3:]
        prog.AddQuadraticErrorCost(np.eye(7) * 1e-2, Q_READY, qv[arm])
    prog.SetInitialGuess(qv, q)
    result = Solve(prog)
    q_sol = result.GetSolution(qv)
    ctx = plant.CreateDefaultContext()
    plant.SetPositions(ctx, q_sol)
    for r in team.robots:
        X_WE = r.E.CalcPoseInWorld(ctx)
        X_WG = X_WO @ team.X_OG[r.index]
        err_p = np.linalg.norm(X_WE.translation() - X_WG.translation())
        err_R = X_WE.rotation().inverse().multiply(X_WG.rotation()).ToAngleAxis().angle()
        if not result.is_success() or err_p > 1e-6 or err_R > 1e-5:
            raise ScenarioError(
                "team.formation_radius",
                f"robot {r.index} cannot reach its grasp point from the nominal formation "
                f"(TCP error {err_p * 1000:.1f} mm, {math.degrees(err_R):.1f} deg); "
                "change formation_radius, grasp_radius or base.height",
            )
    return q_sol[team.q_indices]


@dataclass(frozen=True)
class PairDistance:
    """Signed distance (m) between two named geometries; negative means penetration."""

    distance: float
    name_a: str
    name_b: str


@dataclass(frozen=True)
class GeometryRole:
    """What a collision geometry belongs to: `kind` obstacle, robot, object or floor; its model
    instance (None for obstacles and the floor); a label ("robot1::panda_link4", an obstacle's name)."""

    kind: str
    model: object
    label: str


def geometry_roles(team: Team) -> dict:
    """GeometryRole of every collision geometry of the team's plant, by GeometryId (built once per team)."""
    if team.roles is None:
        plant, inspector = team.plant, team.scene_graph.model_inspector()
        obstacles = set(team.obstacle_geometries)
        robots = {r.model for r in team.robots}
        roles = {}
        for g in inspector.GetAllGeometryIds():
            if g in obstacles:
                roles[g] = GeometryRole("obstacle", None, inspector.GetName(g))
                continue
            body = plant.GetBodyFromFrameId(inspector.GetFrameId(g))
            if body is None or body.model_instance() == plant.world_body().model_instance():
                roles[g] = GeometryRole("floor", None, inspector.GetName(g))
                continue
            model = body.model_instance()
            kind = "robot" if model in robots else "object"
            roles[g] = GeometryRole(kind, model, f"{plant.GetModelInstanceName(model)}::{body.name()}")
        team.roles = roles
    return team.roles


def forbidden_pair(a: GeometryRole, b: GeometryRole) -> str | None:
    """"obstacle" for robot or object geometry against an obstacle, "self" for a forbidden self pair
    (eq:selfcollision: two robots, or a robot and the object; the collision filters already drop
    each robot's own pairs and the hands' with the object), else None (the floor, obstacle pairs)."""
    kinds = (a.kind, b.kind)
    if "floor" in kinds:
        return None
    if "obstacle" in kinds:
        return "obstacle" if kinds != ("obstacle", "obstacle") else None
    return "self" if a.model != b.model else None


def bounding_sphere(shape) -> tuple[np.ndarray, float]:
    """A sphere (centre in the geometry's frame, radius; m) holding the shape (its convex hull for
    meshes); an infinite radius for shapes without a bound here (they are always queried)."""
    if isinstance(shape, Box):
        return np.zeros(3), 0.5 * float(np.linalg.norm(shape.size()))
    if isinstance(shape, Cylinder):
        return np.zeros(3), math.hypot(shape.radius(), 0.5 * shape.length())
    if isinstance(shape, Sphere):
        return np.zeros(3), shape.radius()
    if isinstance(shape, Capsule):
        return np.zeros(3), shape.radius() + 0.5 * shape.length()
    if isinstance(shape, (Convex, Mesh)):
        hull = shape.GetConvexHull()
        v = np.array([hull.vertex(i) for i in range(hull.num_vertices())])
        c = 0.5 * (v.min(axis=0) + v.max(axis=0))
        return c, float(np.linalg.norm(v - c, axis=1).max())
    return np.zeros(3), math.inf


@dataclass
class PairIndex:
    """The pairs `nearest_pairs` judges, with a bounding sphere per geometry: geometry ids, sphere
    centres (n, 3; geometry frames) and radii (n,), and the unfiltered forbidden pairs as index
    arrays `a`, `b` with `kind` 0 (robot or object vs obstacle) or 1 (self)."""

    ids: list
    centres: np.ndarray
    radii: np.ndarray
    a: np.ndarray
    b: np.ndarray
    kind: np.ndarray


def pair_index(team: Team) -> PairIndex:
    """The team's `PairIndex` (built once per team)."""
    if team.pair_index is None:
        inspector, roles = team.scene_graph.model_inspector(), geometry_roles(team)
        ids = sorted((g for g in roles if inspector.GetProximityProperties(g) is not None), key=lambda g: g.get_value())
        spheres = [bounding_sphere(inspector.GetShape(g)) for g in ids]
        a, b, kind = [], [], []
        for i, j in zip(*np.triu_indices(len(ids), 1)):
            k = forbidden_pair(roles[ids[i]], roles[ids[j]])
            if k is not None and not inspector.CollisionFiltered(ids[i], ids[j]):
                a.append(i)
                b.append(j)
                kind.append(0 if k == "obstacle" else 1)
        team.pair_index = PairIndex(ids, np.array([c for c, _ in spheres]), np.array([r for _, r in spheres]),
                                    np.array(a, int), np.array(b, int), np.array(kind, int))
    return team.pair_index


def nearest_pairs(team: Team, context, max_distance: float = np.inf) -> tuple[PairDistance, PairDistance]:
    """The nearest (robot or object geometry, obstacle) pair and the nearest forbidden self pair
    (`forbidden_pair`) at the plant `context`.

    Uses the plant's own collision geometry (the full meshes' convex hulls in a
    `collision='mesh'` team). Pairs farther than `max_distance` (m) do not count: with none
    nearer, the answer is `max_distance` with empty names. The floor is ignored. Exact, but only
    the pairs that can be nearest are computed: by increasing lower bound (the distance of their
    geometries' bounding spheres) until the bound passes the nearest distance found.
    """
    query = team.plant.get_geometry_query_input_port().Eval(context)
    roles, ix = geometry_roles(team), pair_index(team)
    X = np.array([query.GetPoseInWorld(g).GetAsMatrix34() for g in ix.ids])  # (n, 3, 4): X_WG
    centres = np.einsum("nij,nj->ni", X[:, :, :3], ix.centres) + X[:, :, 3]
    lower = np.linalg.norm(centres[ix.a] - centres[ix.b], axis=1) - ix.radii[ix.a] - ix.radii[ix.b]
    found = []
    for kind in (0, 1):
        best = (max_distance, "", "")
        rows = np.flatnonzero((ix.kind == kind) & (lower < max_distance))
        for r in rows[np.argsort(lower[rows], kind="stable")]:
            if lower[r] >= best[0]:
                break
            p = query.ComputeSignedDistancePairClosestPoints(ix.ids[ix.a[r]], ix.ids[ix.b[r]])
            if p.distance < best[0]:
                best = (p.distance, roles[p.id_A].label, roles[p.id_B].label)
        found.append(PairDistance(*best))
    return found[0], found[1]


def base_distances(team: Team, q: np.ndarray) -> np.ndarray:
    """Gap (m) between every pair of base cylinders at plant positions q: centre distance - 2 r."""
    b = np.array([q[r.q_indices[:2]] for r in team.robots])
    d = np.linalg.norm(b[:, None] - b[None], axis=-1) - 2 * team.scenario.team.base.radius
    return d[np.triu_indices(team.n, 1)]
