"""The narrowest passage a team can hold its object through: a geometric lower bound.

`narrowest_static(scenario, passage)` is the smallest width w (m) of `passage` at which the team of
`scenario` has a *static configuration* with the object's centre on the passage's narrowest section:
the object at its start height and yaw (the planners do not turn it), its lateral place in the
passage, every base position and yaw and every arm joint chosen freely, such that

  * every hand's TCP E_i is on its grasp frame G_i (the rigid grasp, position and orientation),
  * every arm joint is `reach.JOINT_MARGIN` inside its limits,
  * every collision geometry (the bases' cylinders, the arms' spheres as the online IK sees them,
    the object's box) is at least `margin` (m, default `footprint.obstacle_margin`) from the walls,
    and the robots at least `reach.CLEARANCE` (0.03 m, the IK's self-collision distance) from each
    other and the arms (hands excepted) from the object (or `margin`, if smaller).

Assumptions. Quasi-static: a moving team needs such a configuration at the instant its object crosses
the narrowest section, so w is a lower bound for the pipeline, not a guarantee that it passes (the
bases must also get there, and the footprint planner's reach band and super-ellipses are stricter
than the IK). The object's centre is tried at the narrowest section's ends and middle
(`Passage.stations`): a base fore or aft of a thin tip may stand beside it, in a slot it may not. The
walls are prisms of `passage.height`; the floor is not modelled (the bases stand on it); the walls'
margin is their Minkowski growth (`grown`), the prism raised by it above and below. "Infeasible"
means SNOPT found no configuration from its starts, so the bound is an upper estimate of the exact
geometric one (to `tolerance`) where the solver misses a configuration.

Method: optimisation and bisection on the width. The two walls ride on joints of a plant of their
own (the lower one's place along and across the passage, the upper one's height above it: the width),
so one plant serves every width and station. At a fixed width, the feasibility program is Drake's
`InverseKinematics` with the conditions above, solved by SNOPT from a start. From each start (the
nominal formation, the team in single file with each base fore or aft of its grasp), the width is
lowered in `STEP`s, each solve warm-started from the last configuration, until SNOPT fails, then
bisected between the last success and the failure to `tolerance`. The bound is the largest over the
stations (the object crosses all of them); a station after the first is only checked at the bound so
far, and bisected above it where it fails there.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
from pydrake.geometry import Box, CollisionFilterDeclaration, Convex, GeometrySet
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.inverse_kinematics import InverseKinematics
from pydrake.multibody.plant import AddMultibodyPlant, CoulombFriction, MultibodyPlantConfig
from pydrake.multibody.tree import PrismaticJoint, SpatialInertia, UnitInertia
from pydrake.solvers import SnoptSolver
from pydrake.systems.framework import DiagramBuilder
from scipy.spatial import ConvexHull

from mmtrack.config.scenario import Scenario
from mmtrack.core.geometry import closest_points, counter_clockwise
from mmtrack.core.shapes.polygon import prism_mesh
from mmtrack.model import formation
from mmtrack.model.grasp import grasp_frames
from mmtrack.model.panda import HAND_GROUP, Q_READY, add_panda
from mmtrack.model.reach import CLEARANCE, JOINT_MARGIN
from mmtrack.model.team import _register_base_geometry, add_mobile_base

PASSAGE_SHAPES = ("square", "triangle", "trapezoid", "pentagon", "hexagon")
ORIENTATION_TOLERANCE = 1e-3  # rad, the grasp's orientation
FEASIBILITY_TOLERANCE = 1e-4  # each constraint's violation (m, rad) accepted as met
GROWTH_SIDES = 48  # the walls grown by a margin: each corner's arc as this many sides (circumscribed)
INFLUENCE = 0.1  # m, beyond the margin: pairs farther apart do not enter the distance constraint
_SECTION_TOLERANCE = 1e-6  # m: points this close to the passage's centre plane belong to its narrowest section


def piece_vertices(shape: str, form: float, xc: float, depth: float, y_near: float,
                   y_far: float) -> list[list[float]]:
    """Vertices (m, rounded to the mm) of a barrier piece bordering a gap: full depth (along x, centred
    on `xc`) at `y_far`, its `shape` (`PASSAGE_SHAPES`) facing the gap, whose nearest point(s) lie on
    y = y_near (the narrowest width). `form` in [0, 1] sets the shape's free proportion (trapezoid inset,
    pentagon shoulder, hexagon chamfer). A slot between two walls of thickness `depth` is `square`."""
    d = math.copysign(1.0, y_far - y_near)
    half, length = 0.5 * depth, abs(y_far - y_near)
    far = [(xc - half, y_far), (xc + half, y_far)]
    if shape == "square":
        near = [(xc + half, y_near), (xc - half, y_near)]
    elif shape == "triangle":
        near = [(xc, y_near)]
    elif shape == "trapezoid":
        inset = (0.25 + 0.15 * form) * depth
        near = [(xc + half - inset, y_near), (xc - half + inset, y_near)]
    elif shape == "pentagon":
        shoulder = (0.4 + 0.3 * form) * length
        near = [(xc + half, y_near + d * shoulder), (xc, y_near), (xc - half, y_near + d * shoulder)]
    else:  # hexagon: a box with chamfered corners on the gap side
        chamfer = (0.25 + 0.15 * form) * min(depth, length)
        near = [(xc + half, y_near + d * chamfer), (xc + half - chamfer, y_near),
                (xc - half + chamfer, y_near), (xc - half, y_near + d * chamfer)]
    return [[round(float(x), 3) + 0.0, round(float(y), 3) + 0.0] for x, y in far + near]


@dataclass(frozen=True)
class Passage:
    """A passage between two convex prisms, in its own frame P: the object travels along +x, y across.

    `lower` (M, 2) lies in y <= 0 and touches y = 0, `upper` (K, 2) lies in y >= 0 and touches y = 0
    (both CCW, m): at width w the upper piece stands w above the lower. `yaw_WP` (rad) turns P into
    the world; `name` names it in messages.
    """

    lower: np.ndarray
    upper: np.ndarray
    height: float = 1.2
    yaw_WP: float = 0.0
    name: str = "passage"

    @staticmethod
    def canonical(shape: str, depth: float = 1.0, length: float = 3.0, form: float = 0.5,
                  height: float = 1.2) -> Passage:
        """Two pieces of `shape` (`PASSAGE_SHAPES`; `square` is a slot between walls `depth` thick),
        `length` (m) across, mirrored about y = 0."""
        if shape not in PASSAGE_SHAPES:
            raise ValueError(f"shape: one of {', '.join(PASSAGE_SHAPES)}, got {shape!r}")
        lower = counter_clockwise(np.array(piece_vertices(shape, form, 0.0, depth, 0.0, -length)))
        upper = counter_clockwise(np.array(piece_vertices(shape, form, 0.0, depth, 0.0, length)))
        return Passage(lower, upper, height, 0.0, shape)

    @staticmethod
    def between(footprint_a: np.ndarray, footprint_b: np.ndarray, height: float, name: str = "passage") -> Passage:
        """The passage between two disjoint convex footprints (M, 2) in the world (m), P's y from a to b."""
        qa, qb = closest_points(footprint_a, footprint_b)
        gap = float(np.linalg.norm(qb - qa))
        e_y = (qb - qa) / gap
        e_x = np.array([e_y[1], -e_y[0]])
        R_PW = np.stack([e_x, e_y])
        lower = (np.asarray(footprint_a, float) - qa) @ R_PW.T
        upper = (np.asarray(footprint_b, float) - qb) @ R_PW.T
        return Passage(counter_clockwise(lower), counter_clockwise(upper), height, math.atan2(e_x[1], e_x[0]), name)

    def stations(self) -> np.ndarray:
        """x (m, frame P) of the narrowest section's ends and middle: where the pieces touch y = 0."""
        xs = np.r_[self.lower[self.lower[:, 1] > -_SECTION_TOLERANCE, 0],
                   self.upper[self.upper[:, 1] < _SECTION_TOLERANCE, 0]]
        lo, hi = float(xs.min()), float(xs.max())
        return np.array([lo]) if hi - lo < 0.01 else np.array([lo, 0.5 * (lo + hi), hi])


@dataclass(frozen=True)
class StaticBound:
    """The result of `narrowest_static`: the bound (m) and how it was found."""

    width: float  # m, narrowest width with a static configuration found (the bound)
    infeasible: float  # m, the widest width tried without one (the bisection's lower end)
    station: float  # m, x in P of the object's centre where the bound binds
    q: np.ndarray = field(repr=False)  # the binding configuration: per robot [b_x, b_y, yaw, theta_1..7], P frame
    offset: float = 0.0  # m, y in P of the object's centre above the lower piece at that width
    solves: int = 0  # SNOPT solves
    seconds: float = 0.0  # wall time


def grown(footprint: np.ndarray, growth: float) -> np.ndarray:
    """The convex footprint (M, 2) grown by `growth` (m): its Minkowski sum with a disc, each corner's
    arc by `GROWTH_SIDES` circumscribed sides (outside the exact sum by at most 0.2 % of `growth`), CCW."""
    if growth <= 0:
        return footprint
    a = 2 * np.pi * (np.arange(GROWTH_SIDES) + 0.5) / GROWTH_SIDES
    ring = growth / math.cos(math.pi / GROWTH_SIDES) * np.stack([np.cos(a), np.sin(a)], 1)
    pts = (footprint[:, None, :] + ring[None]).reshape(-1, 2)
    return pts[ConvexHull(pts).vertices]


class _BoundPlant:
    """The team (sphere arms, cylinder bases), the object welded at P's origin (start height and yaw in P),
    and the two pieces: the lower on prismatic x, y joints (station, lateral offset), the upper on a
    prismatic y joint from the lower (the width), each grown by `growth` (m)."""

    def __init__(self, scenario: Scenario, passage: Passage, growth: float):
        builder = DiagramBuilder()
        plant, sg = AddMultibodyPlant(MultibodyPlantConfig(time_step=0.0), builder)
        self.scenario, self.passage, self.plant, self.growth = scenario, passage, plant, growth
        models = [add_panda(plant, f"robot{i}", collision="sphere", visual="none")
                  for i in range(scenario.team.n_robots)]
        self.bases = []
        for i, model in enumerate(models):
            _, base = add_mobile_base(plant, scenario, model, i)
            _register_base_geometry(plant, scenario, base, "none")
            plant.WeldFrames(base.body_frame(), plant.GetFrameByName("panda_link0", model),
                             RigidTransform([0, 0, scenario.team.base.height]))
            self.bases.append(base)
        yaw = math.radians(scenario.object.yaw_deg) - passage.yaw_WP
        self.X_PO = RigidTransform(RotationMatrix.MakeZRotation(yaw), [0, 0, scenario.object.start[2]])
        obj = plant.RegisterCollisionGeometry(plant.world_body(), self.X_PO, Box(*scenario.object.size), "object",
                                              CoulombFriction(0.5, 0.5))
        piece_joints = self._add_pieces(growth)
        plant.Finalize()
        self.joints = [j.position_start() for j in piece_joints]
        self._filter(sg, models, obj)
        self.diagram = builder.Build()
        self.context = plant.GetMyMutableContextFromRoot(self.diagram.CreateDefaultContext())
        self.E = [plant.GetFrameByName("panda_hand_tcp", m) for m in models]
        self.X_PG = [self.X_PO @ X_OG for X_OG in grasp_frames(scenario)]
        self.robot_q = [np.array([j.position_start() for j in self._robot_joints(m)]) for m in models]
        self.lo, self.hi = plant.GetPositionLowerLimits(), plant.GetPositionUpperLimits()
        for q in self.robot_q:
            self.lo[q[3:]] += JOINT_MARGIN
            self.hi[q[3:]] -= JOINT_MARGIN

    def _robot_joints(self, model) -> list:
        names = ("base_x", "base_y", "base_yaw") + tuple(f"panda_joint{k}" for k in range(1, 8))
        return [self.plant.GetJointByName(n, model) for n in names]

    def _add_pieces(self, growth: float) -> list:
        plant, p = self.plant, self.passage
        tiny = SpatialInertia(1.0, np.zeros(3), UnitInertia.SolidSphere(0.1))
        model = plant.AddModelInstance("passage")
        slider = plant.AddRigidBody("piece_slider", model, tiny)
        lower = plant.AddRigidBody("piece_lower", model, tiny)
        upper = plant.AddRigidBody("piece_upper", model, tiny)
        joints = [plant.AddJoint(PrismaticJoint("station", plant.world_frame(), slider.body_frame(), [1, 0, 0])),
                  plant.AddJoint(PrismaticJoint("offset", slider.body_frame(), lower.body_frame(), [0, 1, 0])),
                  plant.AddJoint(PrismaticJoint("width", lower.body_frame(), upper.body_frame(), [0, 1, 0]))]
        for body, piece in ((lower, p.lower), (upper, p.upper)):
            shape = Convex(prism_mesh(body.name(), grown(piece, growth), p.height + 2 * growth))
            plant.RegisterCollisionGeometry(body, RigidTransform([0, 0, -growth]), shape, body.name(),
                                            CoulombFriction(0.5, 0.5))
        self.piece_bodies = (lower, upper)
        return joints

    def _filter(self, sg, models, obj) -> None:
        """No distance within a robot, between a hand and the object, or between the pieces."""
        plant = self.plant
        decl = CollisionFilterDeclaration()
        for m in models:
            decl.ExcludeWithin(plant.CollectRegisteredGeometries([plant.get_body(b) for b in plant.GetBodyIndices(m)]))
            hand = plant.CollectRegisteredGeometries([plant.GetBodyByName(n, m) for n in HAND_GROUP])
            decl.ExcludeBetween(hand, GeometrySet(obj))
        decl.ExcludeWithin(plant.CollectRegisteredGeometries(list(self.piece_bodies)))
        sg.collision_filter_manager().Apply(decl)


W_MAX = 6.0  # m, the widest gap considered
STEP = 0.1  # m, the continuation's step down in width before the bisection
GUESS_ROOM = 0.2  # m, each side, between a guess's widest base and the walls
_CACHE: dict[tuple, StaticBound] = {}


def narrowest_static(scenario: Scenario, passage: Passage | str, *, margin: float | None = None,
                     tolerance: float = 0.01) -> StaticBound:
    """The narrowest width (m) of `passage` (a `Passage`, or a `PASSAGE_SHAPES` name for
    `Passage.canonical`) through which the team of `scenario` can hold its object in a static
    configuration (see the module's docstring: conditions, assumptions, method), to `tolerance` (m).
    `margin` (m): every collision geometry's clearance, default `scenario.footprint.obstacle_margin`.
    Computed once per team, object, passage and margin in a process (cached)."""
    p = Passage.canonical(passage) if isinstance(passage, str) else passage
    m = scenario.footprint.obstacle_margin if margin is None else float(margin)
    key = (repr(scenario.team), repr(scenario.object), repr(scenario.footprint), p.lower.tobytes(),
           p.upper.tobytes(), p.height, p.yaw_WP, m, tolerance)
    if key not in _CACHE:
        clearance = min(m, CLEARANCE)
        _CACHE[key] = _narrowest(_BoundPlant(scenario, p, m - clearance), clearance, tolerance)
    return _CACHE[key]


def _narrowest(bp: _BoundPlant, clearance: float, tolerance: float) -> StaticBound:
    """The bound over `bp.passage`'s stations: the first station's narrowest width, then each other
    station only where it needs more (feasibility at the bound so far suffices)."""
    started, solves = time.perf_counter(), [0]
    best: tuple | None = None
    for station in bp.passage.stations():
        floor = best[0] if best else 0.0
        found = _narrowest_at(bp, float(station), clearance, tolerance, floor, solves)
        if best is None or found[0] > best[0]:
            best = (*found, float(station))
    width, infeasible, q, station = best
    return StaticBound(width, infeasible, station, q, float(-q[bp.joints[1]]), solves[0],
                       time.perf_counter() - started)


def _narrowest_at(bp: _BoundPlant, station: float, clearance: float, tolerance: float, floor: float,
                  solves: list[int]) -> tuple[float, float, np.ndarray]:
    """(narrowest feasible width, widest infeasible width, its configuration) at one station, from every
    guess: continuation down in `STEP`s to `floor` (feasible there: done), then bisection."""
    best = (math.inf, math.inf, None)
    for guess in _guesses(bp, station, clearance + bp.growth):
        w_ok, w_fail, q = math.inf, 0.0, guess
        w = float(guess[bp.joints[2]])
        while w >= floor:
            solves[0] += 1
            ok, q_w = _solve(bp, station, w, clearance, q)
            if not ok:
                w_fail = w
                break
            w_ok, q = w, q_w
            if w == floor:
                return w_ok, w_fail, q
            w = max(w - STEP, floor)
        if not math.isfinite(w_ok):
            continue
        while w_ok - w_fail > tolerance:
            mid = 0.5 * (w_ok + w_fail)
            solves[0] += 1
            ok, q_w = _solve(bp, station, mid, clearance, q)
            w_ok, w_fail, q = (mid, w_fail, q_w) if ok else (w_ok, mid, q)
        if w_ok < best[0]:
            best = (w_ok, w_fail, q)
    if best[2] is None:
        raise RuntimeError(f"no static configuration of the team at station x = {station:.2f} m of "
                           f"{bp.passage.name!r}, even {W_MAX} m wide")
    return best


def _solve(bp: _BoundPlant, station: float, width: float, clearance: float,
           guess: np.ndarray) -> tuple[bool, np.ndarray]:
    """The feasibility program at `station` (x in P of the object's centre) and `width` (m), from `guess`
    (plant q): (every constraint met, q)."""
    plant = bp.plant
    ik = InverseKinematics(plant, bp.context, with_joint_limits=False)
    q, prog = ik.q(), ik.prog()
    js, jo, jw = bp.joints
    lo, hi = bp.lo.copy(), bp.hi.copy()
    lo[js] = hi[js] = -station
    lo[jo], hi[jo] = -width, 0.0  # the object's centre inside the gap
    lo[jw] = hi[jw] = width
    prog.AddBoundingBoxConstraint(lo, hi, q)
    for E, X_PG in zip(bp.E, bp.X_PG):
        p = X_PG.translation()
        ik.AddPositionConstraint(E, [0, 0, 0], plant.world_frame(), p, p)
        ik.AddOrientationConstraint(E, RotationMatrix(), plant.world_frame(), X_PG.rotation(), ORIENTATION_TOLERANCE)
    ik.AddMinimumDistanceLowerBoundConstraint(clearance, INFLUENCE)
    for rq in bp.robot_q:
        prog.AddQuadraticErrorCost(1e-4 * np.eye(7), Q_READY, q[rq[3:]])
    prog.SetInitialGuess(q, np.clip(guess, lo, hi))
    result = SnoptSolver().Solve(prog)
    # SNOPT often ends on "cannot be improved" (info 41) at a point that meets every constraint.
    return not result.GetInfeasibleConstraintNames(prog, FEASIBILITY_TOLERANCE), result.GetSolution(q)


def _guesses(bp: _BoundPlant, station: float, margin: float) -> list[np.ndarray]:
    """Initial configurations (plant q): the nominal formation, then the team in single file along P's x
    (each base beyond its grasp point fore or aft, those on one side side by side); the gap leaves every
    base `GUESS_ROOM` beyond its margin."""
    s = bp.scenario
    yaw_O = math.radians(s.object.yaw_deg) - bp.passage.yaw_WP
    g = np.array([X.translation()[:2] for X in bp.X_PG])
    nominal = formation.nominal_base_positions(s, np.zeros(2), yaw_O)
    fore = g[:, 0] > 1e-9 if np.any(g[:, 0] > 1e-9) else np.arange(len(g)) % 2 == 0
    file = np.zeros_like(g)
    for side, sign in ((fore, 1.0), (~fore, -1.0)):
        idx = np.flatnonzero(side)[np.argsort(g[side, 1])]
        ys = s.footprint.min_base_distance * (np.arange(len(idx)) - 0.5 * (len(idx) - 1))
        file[idx] = np.column_stack([g[idx, 0] + sign * s.footprint.reach_max * 0.85, ys])
    out = []
    for b in (nominal, file):
        q = bp.plant.GetDefaultPositions().copy()
        for i, rq in enumerate(bp.robot_q):
            face = math.atan2(g[i, 1] - b[i, 1], g[i, 0] - b[i, 0])
            q[rq] = np.r_[b[i] + [station, 0.0], face, Q_READY]
        js, jo, jw = bp.joints
        half = float(np.abs(b[:, 1]).max()) + s.team.base.radius + margin + GUESS_ROOM
        q[js], q[jo], q[jw] = -station, -half, 2 * half
        out.append(q)
    return out
