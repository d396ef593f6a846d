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
    other and the arms (hands excepted) from the object (or `margin`, if smaller). The hands' distances
    to the object and to each other are left out: the grasp fixes them, no configuration changes them.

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
`InverseKinematics` with the conditions above and no cost, solved by SNOPT (at most `MAJOR_ITERATIONS`)
from a start, and where that fails once more with the arms at q_ready. From each start (`_guesses`: the
nominal formation, the team in single file with bases fore or aft of their grasps), the width is
lowered in `STEP`s, each solve warm-started from the last configuration, until SNOPT fails, then
bisected between the last success and the failure to `tolerance`. The bound is the largest over the
stations (the object crosses all of them), the middle first; a later station is first reached by
carrying the binding configuration there at the bound so far, and only where that fails searched
from the starts above the bound. The result depends on the starts (measured: to about 0.1 m for four
robots), and it is not bit-for-bit reproducible: SNOPT, from the same start at the same width, near the
edge of feasibility, does not always end at the same point, in one process or in another (measured: one
such solve of three robots in the slot, repeated 20 times in a process with the machine loaded, ended
at three different points, one of them feasible; not from threads (OMP_NUM_THREADS=1,
OPENBLAS_NUM_THREADS=1), nor address randomisation (`setarch -R`), and the distance constraint's
values and gradients repeat bit for bit; so the bound of three robots in the slot is 0.906-0.924 m).
The planner's error (`width_needed`) is limited by solves, not time, so it does not depend on the load.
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
from pydrake.solvers import SnoptSolver, SolverOptions
from pydrake.systems.framework import DiagramBuilder
from scipy.spatial import ConvexHull

from mmtrack.config.scenario import Obstacle, Scenario
from mmtrack.core.geometry import closest_points, counter_clockwise
from mmtrack.core.shapes.polygon import prism_mesh
from mmtrack.model import formation
from mmtrack.model.arm_model import ArmModel
from mmtrack.model.arms import BASE_JOINTS, arm_models
from mmtrack.model.grasp import grasp_frames
from mmtrack.model.reach import CLEARANCE, JOINT_MARGIN
from mmtrack.model.team import _register_base_geometry, add_mobile_base, mount_on_base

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
        if gap <= 0.0:
            raise ValueError(f"{name}: the footprints touch or overlap, no passage between them")
        e_y = (qb - qa) / gap
        e_x = np.array([e_y[1], -e_y[0]])
        R_PW = np.stack([e_x, e_y])
        lower = (np.asarray(footprint_a, float) - qa) @ R_PW.T
        upper = (np.asarray(footprint_b, float) - qb) @ R_PW.T
        return Passage(counter_clockwise(lower), counter_clockwise(upper), height, math.atan2(e_x[1], e_x[0]), name)

    def stations(self) -> np.ndarray:
        """x (m, frame P) of the narrowest section's middle and ends (where the pieces touch y = 0): the
        middle first, where a slot binds most teams."""
        xs = np.r_[self.lower[self.lower[:, 1] > -_SECTION_TOLERANCE, 0],
                   self.upper[self.upper[:, 1] < _SECTION_TOLERANCE, 0]]
        lo, hi = float(xs.min()), float(xs.max())
        return np.array([lo]) if hi - lo < 0.01 else np.array([0.5 * (lo + hi), lo, hi])


@dataclass(frozen=True)
class StaticBound:
    """The result of `narrowest_static`: the bound (m) and how it was found."""

    width: float  # m, narrowest width with a static configuration found (the bound)
    infeasible: float  # m, the widest width tried without one (the bisection's lower end)
    station: float  # m, x in P of the object's centre where the bound binds
    # The binding configuration (N n_q,): robot-major [b_x, b_y, yaw, theta_1..n], in P moved to the object's centre
    q: np.ndarray | None = field(repr=False)
    offset: float = 0.0  # m, the object's centre above the lower piece at that width
    passage: Passage | None = field(default=None, repr=False)
    solves: int = 0  # SNOPT solves
    seconds: float = 0.0  # wall time
    complete: bool = True  # every station done (False: `max_solves` ran out)
    stations: int = 0  # stations done
    base: int | None = None  # the robot whose base centre was held on the narrowest section (None: the object's)


    def walls(self) -> tuple[np.ndarray, np.ndarray]:
        """The lower and upper pieces' footprints (M, 2) at the bound, in the frame of `q` (m)."""
        shift = np.array([-self.station, -self.offset])
        return self.passage.lower + shift, self.passage.upper + shift + [0.0, self.width]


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
        self.arms = arms = arm_models(scenario.team)
        models = [arm.add(plant, f"robot{i}", collision="sphere", visual="none") for i, arm in enumerate(arms)]
        self.bases = []
        for i, model in enumerate(models):
            _, base = add_mobile_base(plant, scenario, model, i)
            _register_base_geometry(plant, scenario, base, "none")
            mount_on_base(plant, scenario, arms[i], model, base)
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
        self.E = [plant.GetFrameByName(arm.tcp_frame, m) for arm, m in zip(arms, models)]
        self.X_PG = [self.X_PO @ X_OG for X_OG in grasp_frames(scenario)]
        self.robot_q = [np.array([j.position_start() for j in self._robot_joints(arm, m)])
                        for arm, m in zip(arms, models)]
        self.lo, self.hi = plant.GetPositionLowerLimits(), plant.GetPositionUpperLimits()
        for q in self.robot_q:
            self.lo[q[len(BASE_JOINTS):]] += JOINT_MARGIN
            self.hi[q[len(BASE_JOINTS):]] -= JOINT_MARGIN

    def arms_ready(self, q: np.ndarray) -> np.ndarray:
        """q (plant) with every arm at q_ready."""
        q = q.copy()
        for arm, rq in zip(self.arms, self.robot_q):
            q[rq[len(BASE_JOINTS):]] = arm.ready()
        return q

    def _robot_joints(self, arm: ArmModel, model) -> list:
        return [self.plant.GetJointByName(n, model) for n in BASE_JOINTS] + arm.joints_of(self.plant, model)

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
        """No distance within a robot, between a hand and the object or another hand (the grasp fixes
        them all to the object: no configuration changes those distances), or between the pieces."""
        plant = self.plant
        decl = CollisionFilterDeclaration()
        for m in models:
            decl.ExcludeWithin(plant.CollectRegisteredGeometries([plant.get_body(b) for b in plant.GetBodyIndices(m)]))
        hands = plant.CollectRegisteredGeometries([plant.GetBodyByName(n, m) for arm, m in zip(self.arms, models)
                                                   for n in arm.hand_group])
        decl.ExcludeWithin(hands)
        decl.ExcludeBetween(hands, GeometrySet(obj))
        decl.ExcludeWithin(plant.CollectRegisteredGeometries(list(self.piece_bodies)))
        sg.collision_filter_manager().Apply(decl)


W_MAX = 6.0  # m, the widest gap considered
STEP = 0.1  # m, the continuation's step down in width before the bisection
GUESS_ROOM = 0.2  # m, each side, between a guess's widest base and the walls
BASE_GAP = 0.1  # m, between bases side by side in a guess (footprint.min_base_distance's default less a base)
FILE_REACH = 0.595  # m, a base's centre fore or aft of its grasp point in the single-file guess
MAJOR_ITERATIONS = 200  # SNOPT's limit: a solve still infeasible after it counts as failed
NEEDED_TOLERANCE = 0.05  # m, the bound in the planner's errors (`width_needed`)
NEEDED_SOLVES = 150  # its SNOPT solves at most (about 40 s for four robots): the same message on any machine and load
_CACHE: dict[tuple, StaticBound] = {}
_SNOPT = SolverOptions()
_SNOPT.SetOption(SnoptSolver.id(), "Major iterations limit", MAJOR_ITERATIONS)
_SNOPT.SetOption(SnoptSolver.id(), "Major feasibility tolerance", 0.1 * FEASIBILITY_TOLERANCE)


def narrowest_static(scenario: Scenario, passage: Passage | str, *, margin: float | None = None,
                     tolerance: float = 0.01, max_solves: int | None = None,
                     base: int | None = None) -> StaticBound:
    """The narrowest width (m) of `passage` (a `Passage`, or a `PASSAGE_SHAPES` name for
    `Passage.canonical`) through which the team of `scenario` can hold its object in a static
    configuration (see the module's docstring: conditions, assumptions, method), to `tolerance` (m),
    with the object's centre on the narrowest section, or (`base`, a robot's index) that robot's base centre.
    `margin` (m): every collision geometry's clearance, default `scenario.footprint.obstacle_margin`.
    `max_solves`: past that many SNOPT solves, the bound of the stations done so far
    (`StaticBound.complete` False; its width inf if none is). Computed once per team, object, passage,
    margin and tolerance in a process (cached, complete results only). Raises RuntimeError where the
    team has no static configuration even `W_MAX` wide."""
    p = Passage.canonical(passage) if isinstance(passage, str) else passage
    m = scenario.footprint.obstacle_margin if margin is None else float(margin)
    key = (repr(scenario.team), repr(scenario.object), p.lower.tobytes(), p.upper.tobytes(), p.height, p.yaw_WP,
           m, tolerance, base)
    if key in _CACHE:
        return _CACHE[key]
    clearance = min(m, CLEARANCE)
    bound = _narrowest(_Solves(_BoundPlant(scenario, p, m - clearance), clearance, max_solves, base), tolerance)
    if bound.complete:
        _CACHE[key] = bound
    return bound


def narrowest_traversal(scenario: Scenario, passage: Passage | str, *, margin: float | None = None,
                        tolerance: float = 0.01) -> StaticBound:
    """The narrowest width (m) at which the team can carry its object across `passage`, as far as statics
    tell: where the object and every robot's base must each cross the narrowest section (the pieces span
    the workspace: nothing goes round them), the largest of `narrowest_static` with the object's centre
    and with each base centre on it (arguments as there). A tighter lower bound for any motion than
    `narrowest_static` alone (which lets the bases stand before and after a thin tip: a base's disc
    must pass it too); the result's `base` names the binding robot (None: the object)."""
    return max((narrowest_static(scenario, passage, margin=margin, tolerance=tolerance, base=b)
                for b in (None, *range(scenario.team.n_robots))), key=lambda bound: bound.width)


def width_needed(scenario: Scenario, a: Obstacle, b: Obstacle) -> str:
    """The width the team of `scenario` needs between obstacles `a` and `b`, in words (`narrowest_static`
    of `Passage.between` their footprints, as high as the lower one, to `NEEDED_TOLERANCE` within
    `NEEDED_SOLVES`; cached)."""
    a, b = sorted((a, b), key=lambda o: o.name)  # the same bound whichever side the planner failed at
    passage = Passage.between(a.footprint, b.footprint, min(a.height, b.height), f"{a.name}-{b.name}")
    try:
        bound = narrowest_static(scenario, passage, tolerance=NEEDED_TOLERANCE, max_solves=NEEDED_SOLVES)
    except RuntimeError as e:
        return str(e)
    if not math.isfinite(bound.width):
        return f"the static bound of the width the team needs there took more than {NEEDED_SOLVES} solves"
    part = "" if bound.complete else f", {bound.stations} of the narrowest section's positions in {bound.solves} solves"
    return f"the team needs at least {bound.width:.2f} m there to hold its object (static bound{part})"


class _OutOfSolves(Exception):
    pass


class _Solves:
    """The feasibility program of `bp` with `clearance` (and `base`'s centre at the station, if not None),
    counted and timed: raises _OutOfSolves past `max_solves`."""

    def __init__(self, bp: _BoundPlant, clearance: float, max_solves: int | None, base: int | None = None):
        self.bp, self.clearance, self.count, self.base = bp, clearance, 0, base
        self.started = time.perf_counter()
        self.max_solves = math.inf if max_solves is None else max_solves

    def __call__(self, station: float, width: float, q: np.ndarray) -> tuple[bool, np.ndarray]:
        """The program from q, and where that fails, from q with the arms at q_ready (a second start)."""
        for start in (q, self.bp.arms_ready(q)):
            if self.count >= self.max_solves:
                raise _OutOfSolves
            self.count += 1
            ok, q_w = _solve(self.bp, station, width, self.clearance, start, self.base)
            if ok:
                return ok, q_w
        return False, q


def _narrowest(solve: _Solves, tolerance: float) -> StaticBound:
    """The bound over the passage's stations: the first station's narrowest width; each next station only
    where it needs more: the last binding configuration carried there at the bound so far (the walls
    moved along the passage in `STEP`s), else from the guesses (`_narrowest_at`) above the bound."""
    best: tuple = (math.inf, math.inf, None, math.nan)
    stations = [float(x) for x in solve.bp.passage.stations()]
    done = 0
    try:
        for station in stations:
            if done and _carry(solve, best[2], best[3], station, best[0]) is not None:
                done += 1
                continue
            found = _narrowest_at(solve, station, tolerance, best[0] if done else 0.0)
            if not done or found[0] > best[0]:
                best = (*found, station)
            done += 1
    except _OutOfSolves:
        pass
    width, infeasible, q, station = best
    bp = solve.bp
    offset, q_team = (math.nan, None) if q is None else (float(-q[bp.joints[1]]), q[np.concatenate(bp.robot_q)])
    if q is not None:
        station = float(-q[bp.joints[0]])  # the object's centre (where a base was pinned, where it came to)
    return StaticBound(width, infeasible, station, q_team, offset, bp.passage, solve.count,
                       time.perf_counter() - solve.started, done == len(stations), done, solve.base)


def _carry(solve: _Solves, q: np.ndarray, start: float, station: float, width: float) -> np.ndarray | None:
    """Configuration `q` at `start` carried to `station` at `width` in steps of at most `STEP` (m), each
    solve warm-started from the last; None where one fails."""
    n = max(1, math.ceil(abs(station - start) / STEP))
    for x in np.linspace(start, station, n + 1)[1:]:
        ok, q = solve(float(x), width, q)
        if not ok:
            return None
    return q


def _narrowest_at(solve: _Solves, station: float, tolerance: float,
                  floor: float) -> tuple[float, float, np.ndarray]:
    """(narrowest feasible width, widest infeasible width, its configuration) at one station, from every
    guess: continuation down in `STEP`s to `floor` (feasible there: done), then bisection (`_OutOfSolves`
    passes through)."""
    bp = solve.bp
    best = (math.inf, math.inf, None)
    for guess in _guesses(bp, station, solve.clearance + bp.growth, solve.base):
        w_ok, w_fail, q = math.inf, 0.0, guess
        w = max(float(guess[bp.joints[2]]), floor)
        while w >= floor:
            ok, q_w = solve(station, w, q)
            if not ok:
                w_fail = w
                break
            w_ok, q = w, q_w
            if w == floor:
                return w_ok, w_fail, q
            w = max(w - STEP, floor)
        if not math.isfinite(w_ok) or w_fail >= best[0]:
            continue  # no start from here, or no better than the best guess's
        while w_ok - w_fail > tolerance:
            mid = 0.5 * (w_ok + w_fail)
            ok, q_w = solve(station, mid, q)
            w_ok, w_fail, q = (mid, w_fail, q_w) if ok else (w_ok, mid, q)
        if w_ok < best[0]:
            best = (w_ok, w_fail, q)
    if best[2] is None:
        raise RuntimeError(f"no static configuration of the team at station x = {station:.2f} m of "
                           f"{bp.passage.name!r}, even {W_MAX} m wide")
    return best


def _solve(bp: _BoundPlant, station: float, width: float, clearance: float,
           guess: np.ndarray, base: int | None = None) -> tuple[bool, np.ndarray]:
    """The feasibility program at `station` (x in P of the object's centre, or of robot `base`'s base
    centre with the object anywhere along P's x) and `width` (m), from `guess` (plant q): (every
    constraint met, q)."""
    plant = bp.plant
    ik = InverseKinematics(plant, bp.context, with_joint_limits=False)
    q, prog = ik.q(), ik.prog()
    js, jo, jw = bp.joints
    lo, hi = bp.lo.copy(), bp.hi.copy()
    lo[js], hi[js] = (-station, -station) if base is None else (-W_MAX, W_MAX)
    lo[jo], hi[jo] = -width, 0.0  # the object's centre inside the gap
    lo[jw] = hi[jw] = width
    prog.AddBoundingBoxConstraint(lo, hi, q)
    if base is not None:  # the base's x in P: its world x less the pieces' (the object is at the origin)
        prog.AddLinearEqualityConstraint(np.array([[1.0, -1.0]]), np.array([station]),
                                         [q[bp.robot_q[base][0]], q[js]])
    for E, X_PG in zip(bp.E, bp.X_PG):
        p = X_PG.translation()
        ik.AddPositionConstraint(E, [0, 0, 0], plant.world_frame(), p, p)
        ik.AddOrientationConstraint(E, RotationMatrix(), plant.world_frame(), X_PG.rotation(), ORIENTATION_TOLERANCE)
    ik.AddMinimumDistanceLowerBoundConstraint(clearance, INFLUENCE)
    prog.SetInitialGuess(q, np.clip(guess, lo, hi))
    result = SnoptSolver().Solve(prog, None, _SNOPT)
    # SNOPT often ends on "cannot be improved" (info 41) at a point that meets every constraint.
    return not result.GetInfeasibleConstraintNames(prog, FEASIBILITY_TOLERANCE), result.GetSolution(q)


def _single_file(g: np.ndarray, fore: np.ndarray, radius: float) -> np.ndarray:
    """Base centres (N, 2) for grasp points g (N, 2): `FILE_REACH` fore of its grasp for robots `fore`,
    aft for the others, those on one side side by side `BASE_GAP` apart (bases of `radius`, m)."""
    b = np.zeros_like(g)
    is_fore = np.isin(np.arange(len(g)), fore)
    for side, sign in ((is_fore, 1.0), (~is_fore, -1.0)):
        idx = np.flatnonzero(side)[np.argsort(g[side, 1])]
        ys = (2 * radius + BASE_GAP) * (np.arange(len(idx)) - 0.5 * (len(idx) - 1))
        b[idx] = np.column_stack([g[idx, 0] + sign * FILE_REACH, ys])
    return b


def _guesses(bp: _BoundPlant, station: float, margin: float, base: int | None = None) -> list[np.ndarray]:
    """Initial configurations (plant q): the nominal formation, then the team in single file along P's x
    (`_single_file`: the foremost grasp's robot fore, the others aft; and the N // 2 foremost fore), the
    object's centre at `station` in P (or robot `base`'s base centre); the gap leaves every base
    `GUESS_ROOM` beyond its margin."""
    s = bp.scenario
    yaw_O = math.radians(s.object.yaw_deg) - bp.passage.yaw_WP
    g = np.array([X.translation()[:2] for X in bp.X_PG])
    nominal = formation.nominal_base_positions(s, np.zeros(2), yaw_O)
    order = np.lexsort((g[:, 1], -g[:, 0]))  # foremost grasp first
    files = [_single_file(g, order[:k], s.team.base.radius) for k in sorted({1, len(g) // 2})]
    out = []
    for b in (nominal, *files):
        q = bp.plant.GetDefaultPositions().copy()
        for i, rq in enumerate(bp.robot_q):
            face = math.atan2(g[i, 1] - b[i, 1], g[i, 0] - b[i, 0])
            q[rq] = np.r_[b[i], face, bp.arms[i].ready()]
        js, jo, jw = bp.joints
        half = float(np.abs(b[:, 1]).max()) + s.team.base.radius + margin + GUESS_ROOM
        q[js], q[jo], q[jw] = -(station if base is None else station - b[base, 0]), -half, 2 * half
        out.append(q)
    return out
