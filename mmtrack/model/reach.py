"""Where a base can stand so that its arm (per arm model of the team) holds its grasp: the footprint
planner's reach band.

Measured on the team's kinematic model: one mobile arm (base x, y, yaw joints, the arm on
top at `team.base.height`) and the object at its start height and yaw, welded to the world.
A base position b (world, m) holds robot i's grasp when Drake's InverseKinematics finds a
configuration with the base at b (its yaw free, as in the online IK) and

  * the TCP on the grasp frame X_WG_i (position and orientation),
  * every arm joint at least `joint_margin` (rad) inside its limits,
  * the arm's links (the IK's sphere geometry; not its `hand_group`, which the grasp fixes to the
    object) at least `clearance` (m) from the object box,
  * and the TCP Jacobian's smallest singular value at least `sigma_min` (m or rad per rad):
    away from the stretched-arm singularity.

The footprint planner's reach band (`FootprintParams`, formulation `reach`) is an inner
approximation of that set: ||b_i - g_i|| <= reach_max (g_i the grasp point) and
||b_i - p_WO|| >= reach_object_distance (the arm does not reach over the object, the base is not
under it). `benchmarks/reach_band.py` prints the measured map and checks the band against it.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pydrake.geometry import Box, CollisionFilterDeclaration, GeometrySet
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.inverse_kinematics import InverseKinematics
from pydrake.multibody.plant import AddMultibodyPlant, CoulombFriction, MultibodyPlantConfig
from pydrake.multibody.tree import JacobianWrtVariable
from pydrake.solvers import Solve
from pydrake.systems.framework import DiagramBuilder

from mmtrack.config.scenario import Scenario
from mmtrack.model import formation
from mmtrack.model.arm_model import ArmModel
from mmtrack.model.arms import arm_models, distinct_arms, reach_bands
from mmtrack.model.grasp import grasp_frames
from mmtrack.model.team import add_mobile_base, mount_on_base

# A base position holds its grasp when the arm reaches it with every joint this far inside its limits (rad),
# its links this far from the base and the other arms (m: the IK's default self-collision d_safe), and the
# arm's Jacobian's smallest singular value at least SIGMA_MIN (away from singular postures, where the online
# IK's steps grow): the margins the online IK needs to track from there (benchmarks/reach_band.py).
JOINT_MARGIN = 0.1  # rad
CLEARANCE = 0.03  # m
SIGMA_MIN = 0.1  # m per rad
# Initial guesses: base yaw offset from facing the grasp (rad), joint 1 offset (rad).
_GUESSES = ((0.0, 0.0), (0.6, 0.4), (-0.6, -0.4))


@dataclass(frozen=True)
class Hold:
    """One base position tested: whether the arm holds the grasp there, and with what."""

    ok: bool
    q: np.ndarray | None  # [b_x, b_y, yaw, theta_1..n] of the solution
    sigma_min: float  # smallest singular value of the TCP Jacobian (arm joints)


class ReachModel:
    """One mobile arm (`arm`, default the first robot's) beside the object of `scenario` (object at the world
    origin, start height and yaw); `hold(i, ...)` is meaningful for the robots carrying that arm."""

    def __init__(self, scenario: Scenario, joint_margin: float = JOINT_MARGIN, clearance: float = CLEARANCE,
                 sigma_min: float = SIGMA_MIN, arm: ArmModel | None = None):
        self.scenario = s = scenario
        self.joint_margin, self.clearance, self.sigma_min = joint_margin, clearance, sigma_min
        builder = DiagramBuilder()
        plant, sg = AddMultibodyPlant(MultibodyPlantConfig(time_step=0.0), builder)
        self.arm = arm = arm_models(s.team)[0] if arm is None else arm
        model = arm.add(plant, "robot", collision="sphere", visual="none")
        _, base = add_mobile_base(plant, s, model, 0)
        mount_on_base(plant, s, arm, model, base)
        self.X_WO = RigidTransform(RotationMatrix.MakeZRotation(math.radians(s.object.yaw_deg)),
                                   [0, 0, s.object.start[2]])
        obj = plant.RegisterCollisionGeometry(plant.world_body(), self.X_WO, Box(*s.object.size), "object",
                                              CoulombFriction(0.5, 0.5))
        plant.Finalize()
        decl = CollisionFilterDeclaration()
        decl.ExcludeWithin(plant.CollectRegisteredGeometries([plant.get_body(b) for b in plant.GetBodyIndices(model)]))
        decl.ExcludeBetween(plant.CollectRegisteredGeometries([plant.GetBodyByName(n, model) for n in arm.hand_group]),
                            GeometrySet(obj))
        sg.collision_filter_manager().Apply(decl)
        self.diagram = builder.Build()
        self.plant = plant
        self.context = plant.GetMyMutableContextFromRoot(self.diagram.CreateDefaultContext())
        self.E = plant.GetFrameByName(arm.tcp_frame, model)
        self.lo, self.hi = (plant.GetPositionLowerLimits()[3:] + joint_margin,
                            plant.GetPositionUpperLimits()[3:] - joint_margin)
        self.X_WG = [self.X_WO @ X_OG for X_OG in grasp_frames(s)]

    def grasp_point(self, i: int) -> np.ndarray:
        """Robot i's grasp point g_i (2,) in the world, m."""
        return self.X_WG[i].translation()[:2]

    def outward(self, i: int) -> np.ndarray:
        """Unit vector (2,) of robot i's bearing in the world (from the object centre through g_i)."""
        th = formation.bearings(self.scenario)[i] + math.radians(self.scenario.object.yaw_deg)
        return np.array([math.cos(th), math.sin(th)])

    def hold(self, i: int, b_W: np.ndarray) -> Hold:
        """Whether robot i's arm holds its grasp with its base centre at b_W (2,) (world, m)."""
        plant, X_WG = self.plant, self.X_WG[i]
        g = X_WG.translation()
        face = math.atan2(g[1] - b_W[1], g[0] - b_W[0])
        for dyaw, dq1 in _GUESSES:
            ik = InverseKinematics(plant, self.context, with_joint_limits=False)
            q, prog = ik.q(), ik.prog()
            prog.AddBoundingBoxConstraint(np.r_[b_W, -np.inf, self.lo], np.r_[b_W, np.inf, self.hi], q)
            ik.AddPositionConstraint(self.E, [0, 0, 0], plant.world_frame(), g, g)
            ik.AddOrientationConstraint(self.E, RotationMatrix(), plant.world_frame(), X_WG.rotation(), 1e-4)
            ik.AddMinimumDistanceLowerBoundConstraint(self.clearance, 0.1)
            ready = self.arm.ready()
            prog.AddQuadraticErrorCost(np.eye(len(ready)), ready, q[3:])
            guess = np.clip(ready + np.r_[dq1, np.zeros(len(ready) - 1)], self.lo, self.hi)
            prog.SetInitialGuess(q, np.r_[b_W, face + dyaw, guess])
            result = Solve(prog)
            if result.is_success():
                qs = result.GetSolution(q)
                plant.SetPositions(self.context, qs)
                J = plant.CalcJacobianSpatialVelocity(self.context, JacobianWrtVariable.kQDot, self.E, np.zeros(3),
                                                      plant.world_frame(), plant.world_frame())[:, 3:]
                sigma = float(np.linalg.svd(J, compute_uv=False).min())
                return Hold(sigma >= self.sigma_min, qs, sigma)
        return Hold(False, None, 0.0)


def reach_models(scenario: Scenario, **margins) -> list[ReachModel]:
    """Each robot's ReachModel, robot order: one per arm model of the team, shared by the robots carrying it."""
    by_name = {arm.name: ReachModel(scenario, arm=arm, **margins) for arm in distinct_arms(scenario.team)}
    return [by_name[arm.name] for arm in arm_models(scenario.team)]


def in_band(scenario: Scenario, model: ReachModel, i: int, b_W: np.ndarray) -> bool:
    """Whether b_W (2,) lies in the footprint planner's reach band of robot i (object at the origin)."""
    reach_max, object_distance = (band[i] for band in reach_bands(scenario))
    return bool(np.linalg.norm(b_W - model.grasp_point(i)) <= reach_max and np.linalg.norm(b_W) >= object_distance)


def band_boundary(scenario: Scenario, model: ReachModel, i: int, n: int = 48) -> np.ndarray:
    """Points (m, 2) on the boundary of robot i's reach band: the arc ||b - g_i|| = reach_max outside
    the keep-out disc and the arc ||b|| = reach_object_distance inside reach, n points on each circle."""
    reach_max, object_distance = (band[i] for band in reach_bands(scenario))
    a = 2 * np.pi * np.arange(n) / n
    ring = np.stack([np.cos(a), np.sin(a)], 1)
    pts = np.vstack([model.grasp_point(i) + reach_max * ring, object_distance * ring])
    keep = [np.linalg.norm(b - model.grasp_point(i)) <= reach_max + 1e-9 and np.linalg.norm(b) >= object_distance - 1e-9
            for b in pts]
    return pts[np.array(keep)]


def reach_map(model: ReachModel, i: int, spacing: float = 0.05,
              extent: float = 0.9) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Robot i's measured map on a grid in its grasp frame (x along the outward bearing, y to its
    left, origin at g_i, m): xs (nx,), ys (ny,), holds (ny, nx) bool (False beyond `extent`)."""
    xs = np.arange(-extent, extent + 1e-9, spacing)
    u = model.outward(i)
    v = np.array([-u[1], u[0]])
    g = model.grasp_point(i)
    holds = np.zeros((len(xs), len(xs)), bool)
    for r, y in enumerate(xs):
        for c, x in enumerate(xs):
            if math.hypot(x, y) <= extent:
                holds[r, c] = model.hold(i, g + x * u + y * v).ok
    return xs, xs, holds
