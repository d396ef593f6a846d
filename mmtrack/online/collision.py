"""Signed distances and the collision potential of the online IK (paper Sections 2.3, 3.3, 4.2).

The potential (Section 3.3, line_passage:ikcost) for one pair at signed distance d (m):

    phi(d) = w(d) exp(-alpha (d - d_safe)^2),    w(d) = k exp(-4 alpha d_safe (d - d_safe)).

The paper leaves w(d) open ("down-weights pairs that are already far from contact"). This
exponential w is decreasing in d and moves the Gaussian's peak from d_safe to -d_safe:
phi = k exp(4 alpha d_safe^2 - alpha (d + d_safe)^2). So phi(d_safe) = k, phi is strictly
decreasing for every d > -d_safe (its gradient always pushes a pair apart, hardest at
contact, and still for penetrations up to d_safe), and it decays super-exponentially for far
pairs. Without a decreasing w the plain Gaussian would pull pairs closer than d_safe inwards.
Pairs farther than `Potential.cutoff` c (phi < 1e-4 k there) are dropped by a screening, and
the IK sums phi less its tangent at c (`Potential.truncated`), which is zero with zero slope at c: a
pair crossing the cutoff changes neither the cost nor its gradient (the plain phi would jump by 1e-4 k at
every crossing, and SNOPT's line search stalls on such jumps near convergence). The change is at most
phi(c) (1 + 2 alpha (c + d_safe)^2) for d >= -d_safe (2.4e-3 k at the defaults,
where phi(0) = 7 k); the peak moves by microns.

Representation (Drake's AutoDiff signed distances exist only for pairs with a sphere): the
robot side is spheres, the obstacles are boxes.
  * arm links: the arm model's `collision='sphere'` (the Panda's: spheres covering the paper's link boxes);
  * each base: two spheres covering its cylinder (centres at 1/4 and 3/4 height);
  * the object: a grid of spheres covering the box (against obstacles), and its exact box
    (against the robots' links: sphere-box);
  * obstacles: a box obstacle's own Drake Box; another shape (a polygon's `Convex`, a `Cylinder`,
    which AutoDiff cannot query) by the boxes its shape gives (`ObstacleShape.ik_boxes`,
    `mmtrack.core.shapes`): a polygon prism by one box per side face lying just inside it and thin
    slabs under its top, exact beside it and over its top, never too large near its top edges; a
    cylinder by those of a polygon circumscribing it (distances short of the true ones by at most 5 mm).
Every sphere set covers its body, so d > 0 for the IK geometry implies no collision.

Pairs (the paper's d_{r,o} and eq:selfcollision's C_forbid):
  * obstacle pairs: (links, bases, object spheres) x obstacles;
  * self pairs: links and bases of different robots, links vs the object box (base vs base
    is a constraint on the base positions in `mmtrack.online.ik_problem`: the potential let the big base
    spheres tunnel through each other within one SNOPT step). Excluded, as
    C_allow: pairs inside one robot (the paper's adjacent links), and every pair inside the
    grasp-rigid group {link7, link8, hand, fingers of every robot, object}, whose distances
    the rigid grasp keeps constant; bases vs the object (the hands hold the object above the
    arms' reach of the bases with at most a few degrees of tilt).

Two routes give the same pairs and the same cost: `AutoDiffDistances` converts the diagram to
AutoDiffXd and differentiates Drake's query (the paper's way); `AnalyticDistances` uses
double-valued distances and the gradient n^T (J_Ca - J_Cb) from witness points and Jacobians.
Every pair is sphere-sphere or sphere-box, whose distances and normals have closed forms: the
analytic route evaluates them for all pairs in loops compiled by numba (the per-pair calls into
Drake, and numpy's per-call overhead on a few hundred pairs, cost more than the computation), and a
test checks them against Drake's double-valued `ComputeSignedDistancePairClosestPoints`. Its
gradient sums each pair's force phi'(d) n into one spatial force per body, so it needs one Jacobian
per body in contact range, not one per pair.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numba import njit
from pydrake.autodiffutils import InitializeAutoDiff
from pydrake.geometry import (
    Box,
    GeometryId,
    GeometryInstance,
    GeometrySet,
    ProximityProperties,
    Role,
    Shape,
    Sphere,
)
from pydrake.math import RigidTransform
from pydrake.multibody.tree import JacobianWrtVariable, JointIndex, PrismaticJoint, RevoluteJoint, RigidBody

from mmtrack.model.team import Team

# A planar grid of spheres covering the flat object, one per cell (radius its half-diagonal), for the object's
# distance to obstacles: conservative by a few cm on the paper's box; its own box serves against the links.
OBJECT_SPHERE_GRID = (4, 4)
# m: the screening skips obstacle boxes this far from the robots by a bounding-box test, so the
# smallest robot-obstacle distance it reports is exact below this distance (else a lower bound or inf).
OBSTACLE_REPORT_DISTANCE = 1.0


@dataclass(frozen=True)
class Potential:
    """phi(d) of the module docstring: shaping alpha (1/m^2), margin d_safe (m), weight k."""

    alpha: float
    d_safe: float
    weight: float

    def __call__(self, d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """phi(d) and dphi/dd for signed distances d (m)."""
        d = np.asarray(d, float)
        u = d + self.d_safe
        phi = self.weight * np.exp(self.alpha * (4.0 * self.d_safe**2 - u * u))
        return phi, -2.0 * self.alpha * u * phi

    def weight_of(self, d: np.ndarray) -> np.ndarray:
        """The distance weight w(d)."""
        return self.weight * np.exp(-4.0 * self.alpha * self.d_safe * (np.asarray(d, float) - self.d_safe))

    def truncated(self, d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """phi(d) - phi(c) - phi'(c) (d - c) below the cutoff c, 0 beyond, and its slope: the terms the IK
        sums (C^1 at c, so the screening does not change the cost)."""
        d = np.asarray(d, float)
        c, phi_c, dphi_c = self._at_cutoff
        phi, dphi = self(d)
        below = d < c
        return np.where(below, phi - phi_c - dphi_c * (d - c), 0.0), np.where(below, dphi - dphi_c, 0.0)

    @property
    def cutoff(self) -> float:
        """Distance (m) beyond which phi < 1e-4 k: the broad-phase bound."""
        return math.sqrt(4.0 * self.d_safe**2 + math.log(1e4) / self.alpha) - self.d_safe

    @cached_property
    def _at_cutoff(self) -> tuple[float, float, float]:
        """The cutoff c and phi(c), phi'(c)."""
        c = self.cutoff
        (phi_c,), (dphi_c,) = self(np.array([c]))
        return c, float(phi_c), float(dphi_c)


@dataclass
class IKGeometry:
    """The IK plant's proximity geometry used by the collision terms. Ids are SceneGraph GeometryIds.

    `spheres` lists every moving sphere (links, bases, object spheres) and, last, the object
    box; pairs are index pairs into it (self pairs) or (sphere, obstacle box) pairs.
    """

    gids: list  # moving geometries: spheres, then the object box
    bodies: list  # Body of each; F below is its body frame
    p_FC: np.ndarray  # (n, 3) centres C in the body frames F
    radius: np.ndarray  # (n,); the object box entry has 0
    self_a: np.ndarray  # self pairs (eq:selfcollision), indices into gids
    self_b: np.ndarray
    obstacle_a: np.ndarray  # indices of the spheres tested against every obstacle
    obstacle_gids: list  # obstacle boxes S
    R_WS: np.ndarray  # (m, 3, 3) obstacle box orientations
    p_WS: np.ndarray  # (m, 3) centres
    half_size: np.ndarray  # (m, 3); object box half size is `object_half_size`
    object_half_size: np.ndarray


def base_sphere_radius(scenario) -> float:
    """Radius (m) of the two spheres (at 1/4 and 3/4 height) that cover a base cylinder."""
    spec = scenario.team.base
    return math.hypot(spec.radius, spec.height / 4)


def _sphere_grid(size: tuple[float, float, float], grid: tuple[int, int]) -> tuple[np.ndarray, float]:
    """Centres (n, 3) in the box frame and the radius of a planar grid of spheres covering a flat box."""
    cx, cy = size[0] / grid[0], size[1] / grid[1]
    xs = (np.arange(grid[0]) + 0.5) * cx - 0.5 * size[0]
    ys = (np.arange(grid[1]) + 0.5) * cy - 0.5 * size[1]
    centres = np.array([[x, y, 0.0] for x in xs for y in ys])
    return centres, math.sqrt((cx / 2) ** 2 + (cy / 2) ** 2 + (size[2] / 2) ** 2)


def _register(team: Team, body: RigidBody | None, X: RigidTransform, shape: Shape, name: str) -> GeometryId:
    """Register a proximity geometry at X in `body`'s frame (anchored in W when `body` is None)."""
    plant, sg = team.plant, team.scene_graph
    src = plant.get_source_id()
    if body is None:
        gid = sg.RegisterAnchoredGeometry(src, GeometryInstance(X, shape, name))
    else:
        gid = sg.RegisterGeometry(src, plant.GetBodyFrameIdOrThrow(body.index()), GeometryInstance(X, shape, name))
    sg.AssignRole(src, gid, ProximityProperties())
    return gid


def _register_spheres(team: Team) -> tuple[list[GeometryId], list[GeometryId]]:
    """Register each base's two spheres (at 1/4 and 3/4 height) and the object's sphere grid."""
    s = team.scenario
    spec = s.team.base
    base_spheres = [
        _register(team, r.base_body, RigidTransform([0, 0, z]), Sphere(base_sphere_radius(s)),
                  f"robot{r.index}_base_sphere{k}")
        for r in team.robots
        for k, z in enumerate((0.25 * spec.height, 0.75 * spec.height))
    ]
    centres, radius = _sphere_grid(s.object.size, OBJECT_SPHERE_GRID)
    object_spheres = [
        _register(team, team.object_body, RigidTransform(c), Sphere(radius), f"object_sphere{k}")
        for k, c in enumerate(centres)
    ]
    return base_spheres, object_spheres


def _obstacle_boxes(team: Team) -> list[GeometryId]:
    """The obstacles as boxes S: a box obstacle's own geometry, another shape's `ik_boxes` registered
    anchored in W."""
    inspector = team.scene_graph.model_inspector()
    obstacles = []
    for obs, gid in zip(team.scenario.obstacles, team.obstacle_geometries):
        if isinstance(inspector.GetShape(gid), Box):  # the plant's own box: sphere-box pairs as it is
            obstacles.append(gid)
        else:
            for k, (X_WS, box) in enumerate(obs.shape.ik_boxes(obs.height)):
                obstacles.append(_register(team, None, X_WS, box, f"obstacle_{obs.name}_box{k}"))
    return obstacles


@dataclass
class _RobotGeometry:
    """The team's proximity geometries by role: arm links outside and inside the hand group, the object box,
    each geometry's body (None: anchored), and each robot's index by its model instance."""

    links: list[GeometryId]
    hand: list[GeometryId]
    object_box: GeometryId | None
    body_of: dict[GeometryId, RigidBody | None]
    robot_of: dict[int, int]


def _classify(team: Team, extra: list[GeometryId]) -> _RobotGeometry:
    """Sort the proximity geometries other than the anchored ones and the `extra` spheres into links, hand
    group and the object box."""
    plant, inspector = team.plant, team.scene_graph.model_inspector()
    g = _RobotGeometry([], [], None, {}, {int(r.model): r.index for r in team.robots})
    bases = {r.base_body.index() for r in team.robots}
    # In registration order: GetGeometryIds returns a set, whose order follows the ids' values, which
    # depend on how many geometries the process registered before (the pair order, and so the sums'
    # rounding, would differ between teams built in one process).
    proximity = inspector.GetGeometryIds(GeometrySet(inspector.GetAllGeometryIds()), Role.kProximity)
    for gid in sorted(proximity, key=lambda i: i.get_value()):
        frame = inspector.GetFrameId(gid)
        body = None if frame == inspector.world_frame_id() else plant.GetBodyFromFrameId(frame)
        g.body_of[gid] = body
        if body is None or gid in extra:
            continue
        if body.index() == team.object_body.index():
            g.object_box = gid
        elif int(body.model_instance()) in g.robot_of and body.index() not in bases:
            hand_group = team.robots[g.robot_of[int(body.model_instance())]].arm.hand_group
            (g.hand if body.name() in hand_group else g.links).append(gid)
    return g


def _self_pairs(g: _RobotGeometry, robot_geoms: list[GeometryId], base_spheres: list[GeometryId],
                object_index: int) -> tuple[np.ndarray, np.ndarray]:
    """Self pairs (eq:selfcollision's C_forbid) as indices into the moving geometries: links and bases
    of different robots, except hand-group pairs and base-base pairs (a constraint in the IK);
    non-hand links of every robot vs the object box (index `object_index`)."""
    robot_index = {gid: g.robot_of[int(g.body_of[gid].model_instance())] for gid in robot_geoms}
    a, b = [], []
    for i, ga in enumerate(robot_geoms):
        for j in range(i + 1, len(robot_geoms)):
            gb = robot_geoms[j]
            if robot_index[ga] != robot_index[gb] and not (ga in g.hand and gb in g.hand) and not (
                ga in base_spheres and gb in base_spheres
            ):
                a.append(i)
                b.append(j)
        if ga in g.links:
            a.append(i)
            b.append(object_index)
    return np.array(a), np.array(b)


def prepare_ik_geometry(team: Team) -> IKGeometry:
    """Register the IK's extra spheres and boxes in the team's SceneGraph and classify the geometry.

    Call after `add_team(..., collision='sphere')` and before building the diagram. The
    collision terms query Drake pair by pair (after the double-valued screening), so no filters are needed.
    """
    inspector = team.scene_graph.model_inspector()
    base_spheres, object_spheres = _register_spheres(team)
    obstacles = _obstacle_boxes(team)
    g = _classify(team, base_spheres + object_spheres)
    robot_geoms = g.links + g.hand + base_spheres
    gids = robot_geoms + object_spheres + [g.object_box]
    self_a, self_b = _self_pairs(g, robot_geoms, base_spheres, len(gids) - 1)
    boxes = [inspector.GetShape(gid) for gid in obstacles]
    X_WS = [inspector.GetPoseInFrame(gid) for gid in obstacles]  # anchored: the frame is W
    return IKGeometry(
        gids=gids,
        bodies=[g.body_of[gid] for gid in gids],
        p_FC=np.array([inspector.GetPoseInFrame(gid).translation() for gid in gids]),
        radius=np.array([inspector.GetShape(gid).radius() for gid in gids[:-1]] + [0.0]),
        self_a=self_a,
        self_b=self_b,
        obstacle_a=np.arange(len(gids) - 1),
        obstacle_gids=obstacles,
        R_WS=np.array([X.rotation().matrix() for X in X_WS]).reshape(-1, 3, 3),
        p_WS=np.array([X.translation() for X in X_WS]).reshape(-1, 3),
        half_size=np.array([0.5 * np.array([box.width(), box.depth(), box.height()]) for box in boxes]).reshape(-1, 3),
        object_half_size=0.5 * np.array(team.scenario.object.size),
    )


def box_signed_distance(p_S: np.ndarray, half_size: np.ndarray) -> np.ndarray:
    """Signed distance (m) from points p_S (..., 3) in a box's frame S to the box: negative inside."""
    p = np.ascontiguousarray(p_S, float)
    h = np.broadcast_to(np.asarray(half_size, float), p.shape).reshape(-1, 3)
    return _box_distances(p.reshape(-1, 3), np.ascontiguousarray(h)).reshape(p.shape[:-1])


@njit(cache=True)
def _box_distance(p0: float, p1: float, p2: float, h: np.ndarray) -> float:
    """Signed distance from the point (p0, p1, p2) in a box's frame to the box of half sizes h."""
    q0, q1, q2 = abs(p0) - h[0], abs(p1) - h[1], abs(p2) - h[2]
    m0, m1, m2 = max(q0, 0.0), max(q1, 0.0), max(q2, 0.0)
    return math.sqrt(m0 * m0 + m1 * m1 + m2 * m2) + min(max(max(q0, q1), q2), 0.0)


@njit(cache=True)
def _box_distances(p: np.ndarray, h: np.ndarray) -> np.ndarray:
    out = np.empty(len(p))
    for k in range(len(p)):
        out[k] = _box_distance(p[k, 0], p[k, 1], p[k, 2], h[k])
    return out


@njit(cache=True)
def _pair_distances(c, radius, oi, om, R_SW, p_WS_S, half, sa, sb, ob, X_WO, half_O):
    """Signed distances (m) of the given pairs at sphere centres c (n, 3) in W: spheres oi vs obstacle boxes
    om (box frames S: p_S = R_SW p_W - p_WS_S, half sizes `half`), spheres sa vs spheres sb, spheres ob vs
    the object box (pose X_WO (3, 4), half sizes half_O); with the centres in the boxes' frames. Each
    pair's value is computed alone, so it does not depend on which other pairs are given."""
    d_obs, p_S = np.empty(len(oi)), np.empty((len(oi), 3))
    for k in range(len(oi)):
        i, m = oi[k], om[k]
        for r in range(3):
            p_S[k, r] = R_SW[m, r, 0] * c[i, 0] + R_SW[m, r, 1] * c[i, 1] + R_SW[m, r, 2] * c[i, 2] - p_WS_S[m, r]
        d_obs[k] = _box_distance(p_S[k, 0], p_S[k, 1], p_S[k, 2], half[m]) - radius[i]
    d_ss = np.empty(len(sa))
    for k in range(len(sa)):
        a, b = sa[k], sb[k]
        v0, v1, v2 = c[a, 0] - c[b, 0], c[a, 1] - c[b, 1], c[a, 2] - c[b, 2]
        d_ss[k] = math.sqrt(v0 * v0 + v1 * v1 + v2 * v2) - (radius[a] + radius[b])
    d_sb, p_O = np.empty(len(ob)), np.empty((len(ob), 3))
    for k in range(len(ob)):
        i = ob[k]
        v0, v1, v2 = c[i, 0] - X_WO[0, 3], c[i, 1] - X_WO[1, 3], c[i, 2] - X_WO[2, 3]
        for r in range(3):  # R_OW v = R_WO^T v
            p_O[k, r] = X_WO[0, r] * v0 + X_WO[1, r] * v1 + X_WO[2, r] * v2
        d_sb[k] = _box_distance(p_O[k, 0], p_O[k, 1], p_O[k, 2], half_O) - radius[i]
    return d_obs, p_S, d_ss, d_sb, p_O


@njit(cache=True)
def _box_normal(p: np.ndarray, h: np.ndarray, out: np.ndarray) -> None:
    """Unit gradient of the box signed distance at the point p (3,) in the box frame (the outward normal of
    the nearest face, edge or corner; inside, of the nearest face), written to out (3,)."""
    inside = True
    for r in range(3):
        out[r] = p[r] - min(max(p[r], -h[r]), h[r])  # outside: from the nearest box point
        inside &= abs(p[r]) - h[r] <= 0.0
    if inside:
        axis = 0
        for r in (1, 2):
            if abs(p[r]) - h[r] > abs(p[axis]) - h[axis]:
                axis = r
        out[:] = 0.0
        out[axis] = 1.0 if p[axis] >= 0.0 else -1.0
    norm = math.sqrt(out[0] * out[0] + out[1] * out[1] + out[2] * out[2])
    for r in range(3):
        out[r] /= norm


@njit(cache=True)
def _pair_normals(c, om, p_S, R_WS, half, sa, sb, p_O, R_WO, half_O):
    """Unit normals (k, 3) in W from side B to side A (the sphere) of the pairs `_pair_distances` gave:
    obstacle pairs, sphere-sphere pairs, object-box pairs, in that order."""
    n_o, n_ss = len(om), len(sa)
    out = np.empty((n_o + n_ss + len(p_O), 3))
    n_S = np.empty(3)
    for k in range(n_o):
        _box_normal(p_S[k], half[om[k]], n_S)
        for r in range(3):
            out[k, r] = R_WS[om[k], r, 0] * n_S[0] + R_WS[om[k], r, 1] * n_S[1] + R_WS[om[k], r, 2] * n_S[2]
    for k in range(n_ss):
        v0, v1, v2 = c[sa[k], 0] - c[sb[k], 0], c[sa[k], 1] - c[sb[k], 1], c[sa[k], 2] - c[sb[k], 2]
        norm = max(math.sqrt(v0 * v0 + v1 * v1 + v2 * v2), 1e-12)
        out[n_o + k, 0], out[n_o + k, 1], out[n_o + k, 2] = v0 / norm, v1 / norm, v2 / norm
    for k in range(len(p_O)):
        _box_normal(p_O[k], half_O, n_S)
        for r in range(3):
            out[n_o + n_ss + k, r] = R_WO[r, 0] * n_S[0] + R_WO[r, 1] * n_S[1] + R_WO[r, 2] * n_S[2]
    return out


@njit(cache=True)
def _spatial_forces(n_obstacle, slot_a, slot_b, C, f, p_WF, n_bodies):
    """The pairs' forces f (k, 3) at their points C (k, 3), summed per body into spatial forces about the
    body origins p_WF (bodies, 3), [torque; force] (2, bodies, 6): obstacle pairs (the first n_obstacle,
    side B fixed) in [0], self pairs in [1], pushing side A (body slot_a) by +f and side B (slot_b, one
    per self pair) by -f."""
    out = np.zeros((2, n_bodies, 6))
    for k in range(len(f)):
        g = 0 if k < n_obstacle else 1
        sides = 1 if k < n_obstacle else 2
        for side in range(sides):
            body = slot_a[k] if side == 0 else slot_b[k - n_obstacle]
            sign = 1.0 if side == 0 else -1.0
            r0, r1, r2 = C[k, 0] - p_WF[body, 0], C[k, 1] - p_WF[body, 1], C[k, 2] - p_WF[body, 2]
            f0, f1, f2 = sign * f[k, 0], sign * f[k, 1], sign * f[k, 2]
            out[g, body, 0] += r1 * f2 - r2 * f1
            out[g, body, 1] += r2 * f0 - r0 * f2
            out[g, body, 2] += r0 * f1 - r1 * f0
            out[g, body, 3] += f0
            out[g, body, 4] += f1
            out[g, body, 5] += f2
    return out


@njit(cache=True)
def _joint_gradients(force, X, joint_q, revolute, axis_C, origin_C, child, affected, nq):
    """Generalized forces (2, nq) of the spatial forces `force` (2, bodies, 6; [torque about the body origin;
    force], in W) on the 1-dof joints: a revolute joint of axis a through o takes a . (t + (p_WF - o) x f)
    from every body F it moves, a prismatic one a . f (both J_F^T F, by the tree instead of Jacobians).
    Joint k: position index joint_q[k], axis axis_C[k] and origin origin_C[k] in its child body, whose pose
    is X[child[k]] (3, 4); affected[k, F]: body F moves with it.

    Drake's `MultibodyPlant.CalcGeneralizedForces` gives the same generalized forces (to 1e-15 relative)
    from a `MultibodyForces` of these spatial forces, but filled from Python (`RigidBody.AddInForceInWorld`
    per body) and mapped to q (N⁺ᵀ) it takes 198 µs a call against 23 µs for this and the object's
    Jacobian; its two calls alone take 26 µs (medians over 300 recorded IK evaluations,
    `benchmarks/drake_native.py`, paper.yaml, 2-core shared machine)."""
    out = np.zeros((2, nq))
    for k in range(len(joint_q)):
        X_WC = X[child[k]]
        a0 = X_WC[0, 0] * axis_C[k, 0] + X_WC[0, 1] * axis_C[k, 1] + X_WC[0, 2] * axis_C[k, 2]
        a1 = X_WC[1, 0] * axis_C[k, 0] + X_WC[1, 1] * axis_C[k, 1] + X_WC[1, 2] * axis_C[k, 2]
        a2 = X_WC[2, 0] * axis_C[k, 0] + X_WC[2, 1] * axis_C[k, 1] + X_WC[2, 2] * axis_C[k, 2]
        o0 = X_WC[0, 0] * origin_C[k, 0] + X_WC[0, 1] * origin_C[k, 1] + X_WC[0, 2] * origin_C[k, 2] + X_WC[0, 3]
        o1 = X_WC[1, 0] * origin_C[k, 0] + X_WC[1, 1] * origin_C[k, 1] + X_WC[1, 2] * origin_C[k, 2] + X_WC[1, 3]
        o2 = X_WC[2, 0] * origin_C[k, 0] + X_WC[2, 1] * origin_C[k, 1] + X_WC[2, 2] * origin_C[k, 2] + X_WC[2, 3]
        for body in range(force.shape[1]):
            if not affected[k, body]:
                continue
            r0, r1, r2 = X[body, 0, 3] - o0, X[body, 1, 3] - o1, X[body, 2, 3] - o2
            for g in range(2):
                t0, t1, t2 = force[g, body, 0], force[g, body, 1], force[g, body, 2]
                f0, f1, f2 = force[g, body, 3], force[g, body, 4], force[g, body, 5]
                if revolute[k]:
                    out[g, joint_q[k]] += (a0 * (t0 + r1 * f2 - r2 * f1) + a1 * (t1 + r2 * f0 - r0 * f2)
                                           + a2 * (t2 + r0 * f1 - r1 * f0))
                else:
                    out[g, joint_q[k]] += a0 * f0 + a1 * f1 + a2 * f2
    return out


@dataclass
class DistanceTerms:
    """The collision costs at one q and their gradients with respect to the IK decision vector x."""

    cost_obstacle: float
    grad_obstacle: np.ndarray
    cost_self: float
    grad_self: np.ndarray
    # m, over all robot-obstacle pairs, exact below OBSTACLE_REPORT_DISTANCE (else inf or a lower bound)
    min_obstacle: float
    min_self: float  # m, over all self pairs
    n_pairs: int  # pairs within the cutoffs (those in the sums)


@dataclass
class _Screen:
    """The pairs within the cutoffs at one q (indices into `IKGeometry.gids` / obstacle boxes) and
    their exact distances d (m), from the screening; obstacle pairs, then self pairs."""

    obstacle: tuple[np.ndarray, np.ndarray, np.ndarray]  # (sphere, obstacle box, d)
    spheres: tuple[np.ndarray, np.ndarray, np.ndarray]  # sphere-sphere self pairs (a, b, d)
    object_box: tuple[np.ndarray, np.ndarray]  # spheres vs the object box (a, d)
    min_obstacle: float  # m, over every obstacle pair, exact below OBSTACLE_REPORT_DISTANCE (else inf or a lower bound)
    min_self: float  # m, over every self pair
    obstacle_p_S: np.ndarray  # (k, 3) each obstacle pair's sphere centre in its box's frame S
    object_p_O: np.ndarray  # (k, 3) each object-box pair's sphere centre in the object frame

    def gid_pairs(self, g: IKGeometry) -> list:
        """The same pairs as GeometryId pairs, in the same order."""
        (i, m, _), (a, b, _), (s, _) = self.obstacle, self.spheres, self.object_box
        box = g.gids[-1]
        return (
            [(g.gids[k], g.obstacle_gids[j]) for k, j in zip(i, m)]
            + [(g.gids[k], g.gids[j]) for k, j in zip(a, b)]
            + [(g.gids[k], box) for k in s]
        )


# m: a solve's candidate pairs are those within the cutoffs plus this margin (see `PairCache`).
PAIR_MARGIN = 0.1


@dataclass
class PairCache:
    """One IK solve's candidate pairs: those within the potentials' cutoffs plus `margin` m where they
    were last screened. A pair's distance changes by at most the displacements of its two sides, so
    while no sphere centre and no corner of the object box has moved more than margin / 2 since, every
    pair within the cutoffs is a candidate and the terms are those of the full screening, to the bit;
    beyond that (or with other terms active) the next evaluation screens all pairs again."""

    margin: float = PAIR_MARGIN
    candidates: _Screen | None = None
    centres: np.ndarray | None = None  # (n, 3) sphere centres at the screening, m
    corners: np.ndarray | None = None  # (8, 3) object box corners, m
    terms: tuple[bool, bool] | None = None  # (obstacles, self_pairs) screened for
    screenings: int = 0

    def holds(self, centres: np.ndarray, corners: np.ndarray, terms: tuple[bool, bool]) -> bool:
        """Whether the candidates cover every pair within the cutoffs at these centres and corners."""
        if self.candidates is None or terms != self.terms:
            return False
        moved = max(_norm(centres - self.centres).max(), _norm(corners - self.corners).max())
        return bool(moved <= 0.5 * self.margin)

    def store(self, candidates: _Screen, centres: np.ndarray, corners: np.ndarray, terms: tuple[bool, bool]) -> None:
        self.candidates, self.centres, self.corners, self.terms = candidates, centres.copy(), corners, terms
        self.screenings += 1


class _Distances:
    """Common part of both routes: the screening on the double plant, and the sums of phi."""

    def __init__(self, plant, plant_context, scene_graph, sg_context, geometry: IKGeometry,
                 potential: Potential, self_potential: Potential):
        self.plant, self.ctx = plant, plant_context
        self.sg, self.sg_ctx = scene_graph, sg_context
        self.geometry = g = geometry
        self.potential, self.self_potential = potential, self_potential
        self._bodies = list({b.index(): b for b in g.bodies}.values())
        self._body_index = [int(b.index()) for b in self._bodies]
        self._poses = plant.get_body_poses_output_port()
        slot = {b.index(): k for k, b in enumerate(self._bodies)}
        self._slot = np.array([slot[b.index()] for b in g.bodies])  # moving geometry -> body
        self._object_slot = self._slot[-1]
        box = g.self_b == len(g.gids) - 1
        self._ss = g.self_a[~box], g.self_b[~box]  # sphere-sphere self pairs
        self._sb = g.self_a[box]  # spheres vs the object box
        # Obstacle boxes: world-aligned bounding boxes, and p_S = R_SW p_W - p_WS_S.
        e = np.einsum("mij,mj->mi", np.abs(g.R_WS), g.half_size)
        self._obs_lo, self._obs_hi = g.p_WS - e, g.p_WS + e
        self._R_SW = np.ascontiguousarray(g.R_WS.transpose(0, 2, 1))
        self._p_WS_S = np.einsum("mji,mj->mi", g.R_WS, g.p_WS)
        self._r_max = float(g.radius[g.obstacle_a].max())
        self._corners_O = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).reshape(3, -1).T * g.object_half_size
        self._X = np.zeros((len(self._bodies), 3, 4))  # body poses X_WF at the last screening
        self._c = np.zeros((len(g.gids), 3))  # sphere centres (and the object box's) in W, likewise
        # Compile (or load from numba's cache) the kernels now, not inside the first IK solve.
        self._pairs((np.zeros(0, int), np.zeros(0, int)), self._ss, self._sb, 0.0, 0.0)
        none = np.zeros(0, int)
        _pair_normals(self._c, none, np.zeros((0, 3)), g.R_WS, g.half_size, none, none, np.zeros((0, 3)), np.eye(3),
                      g.object_half_size)
        _spatial_forces(0, none, none, np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((len(self._bodies), 3)), 1)

    def _place(self, q: np.ndarray) -> None:
        """The body poses X_WF and the sphere centres in W at q."""
        g = self.geometry
        if not np.array_equal(self.plant.GetPositions(self.ctx), q):  # else Drake's cached kinematics hold
            self.plant.SetPositions(self.ctx, q)
        poses = self._poses.Eval(self.ctx)
        self._X = X = np.array([poses[k].GetAsMatrix34() for k in self._body_index])
        Xg = X[self._slot]
        self._c = (Xg[:, :, :3] @ g.p_FC[:, :, None])[:, :, 0] + Xg[:, :, 3]

    def _object_corners(self) -> np.ndarray:
        """The object box's 8 corners (8, 3) in W at the last placement."""
        X_WO = self._X[self._object_slot]
        return _rotate(X_WO[:, :3], self._corners_O) + X_WO[:, 3]

    def screen(self, q: np.ndarray, obstacle_distance: float, self_distance: float) -> _Screen:
        """Exact signed distances of every pair at q (sphere-sphere, sphere-box), keeping
        the obstacle pairs within `obstacle_distance` and the self pairs within `self_distance` (m).
        Obstacle boxes farther than both that and `OBSTACLE_REPORT_DISTANCE` from every sphere
        (a bounding-box test) are not evaluated."""
        self._place(q)
        return self._screen(obstacle_distance, self_distance)

    def _screen(self, obstacle_distance: float, self_distance: float) -> _Screen:
        """`_pairs` over every pair, at the last placement, but for the obstacle boxes the bounding-box
        test puts out of reach."""
        c = self._c[self.geometry.obstacle_a]
        gap = np.maximum(np.maximum(self._obs_lo - c.max(axis=0), c.min(axis=0) - self._obs_hi), 0.0)
        reach = max(obstacle_distance, OBSTACLE_REPORT_DISTANCE)
        near = np.nonzero(np.sqrt((gap * gap).sum(axis=1)) - self._r_max < reach)[0]
        return self._pairs((self.geometry.obstacle_a[:, None], near[None, :]), self._ss, self._sb,
                           obstacle_distance, self_distance)

    def _pairs(self, obstacle: tuple[np.ndarray, np.ndarray], spheres: tuple[np.ndarray, np.ndarray],
               object_box: np.ndarray, obstacle_distance: float, self_distance: float) -> _Screen:
        """The exact distances of the given pairs at the last placement ((sphere, obstacle box) index arrays
        that broadcast together, e.g. a column of spheres and a row of boxes; (sphere, sphere); spheres vs
        the object box), those within the distances kept; the minima are over the given pairs. Elementwise
        formulas, so a pair's value does not depend on which other pairs are given."""
        g = self.geometry
        (i, m), (a, b), s = obstacle, spheres, object_box
        i, m = (np.ascontiguousarray(v).ravel() for v in np.broadcast_arrays(i, m))  # a grid's pairs, listed
        d_obs, p_S, d_ss, d_sb, p_O = _pair_distances(self._c, g.radius, i, m, self._R_SW, self._p_WS_S, g.half_size,
                                                      a, b, s, self._X[self._object_slot], g.object_half_size)
        ko, kss, ksb = d_obs < obstacle_distance, d_ss < self_distance, d_sb < self_distance
        return _Screen(
            (i[ko], m[ko], d_obs[ko]),
            (a[kss], b[kss], d_ss[kss]),
            (s[ksb], d_sb[ksb]),
            float(d_obs.min(initial=math.inf)),
            float(min(d_ss.min(initial=math.inf), d_sb.min(initial=math.inf))),
            p_S[ko],
            p_O[ksb],
        )

    def _screen_for(self, q: np.ndarray, obstacles: bool, self_pairs: bool, cache: PairCache | None) -> _Screen:
        """The pairs within the potentials' cutoffs at q (obstacle pairs if `obstacles`, self pairs if
        `self_pairs`), from the cache's candidates while they hold."""
        o = self.potential.cutoff if obstacles else -math.inf
        d = self.self_potential.cutoff if self_pairs else -math.inf
        self._place(q)
        if cache is None:
            return self._screen(o, d)
        corners = self._object_corners()
        if not cache.holds(self._c, corners, (obstacles, self_pairs)):
            cache.store(self._screen(o + cache.margin, d + cache.margin), self._c, corners, (obstacles, self_pairs))
        c = cache.candidates
        return self._pairs(c.obstacle[:2], c.spheres[:2], c.object_box[0], o, d)

    def values(self, q: np.ndarray) -> tuple[float, float, float, float]:
        """The costs (obstacle, self) and the smallest distances (obstacle, self; m) at q, by a full
        screening and without gradients: for reports."""
        s = self.screen(q, self.potential.cutoff, self.self_potential.cutoff)
        n_o = len(s.obstacle[0])
        phi, _ = self._potentials(np.concatenate([s.obstacle[2], s.spheres[2], s.object_box[1]]), n_o)
        return float(phi[:n_o].sum()), float(phi[n_o:].sum()), s.min_obstacle, s.min_self

    def _potentials(self, d: np.ndarray, n_obstacle: int) -> tuple[np.ndarray, np.ndarray]:
        """The summed terms phi and their slopes dphi/dd of pair distances d (obstacle pairs first)."""
        phi_o, dphi_o = self.potential.truncated(d[:n_obstacle])
        phi_s, dphi_s = self.self_potential.truncated(d[n_obstacle:])
        return np.concatenate([phi_o, phi_s]), np.concatenate([dphi_o, dphi_s])

    def _sum(self, d: np.ndarray, n_obstacle: int, grads: np.ndarray, s: _Screen) -> DistanceTerms:
        """d: pair distances, obstacle pairs first; grads: (n_pairs, nx) gradients of each d."""
        phi, dphi = self._potentials(d, n_obstacle)
        o = slice(0, n_obstacle)
        return self._terms(phi, n_obstacle, dphi[o] @ grads[o], dphi[n_obstacle:] @ grads[n_obstacle:], s)

    @staticmethod
    def _terms(phi: np.ndarray, n_obstacle: int, grad_obstacle: np.ndarray, grad_self: np.ndarray,
               s: _Screen) -> DistanceTerms:
        return DistanceTerms(float(phi[:n_obstacle].sum()), grad_obstacle, float(phi[n_obstacle:].sum()), grad_self,
                             s.min_obstacle, s.min_self, len(phi))


class AnalyticDistances(_Distances):
    """Double-valued signed distances and their gradient n^T (J_v,A(C) - J_v,B(C)) from witness points
    and Jacobians (n: the unit normal from B to A, C: the sphere centre, on the line of the witness
    points, seen as a point of either body). Every pair is sphere-sphere or sphere-box, so the
    distances and normals have closed forms, evaluated in compiled loops (`_pair_distances`,
    `_pair_normals`); a test checks them against Drake's double-valued query
    (`ComputeSignedDistancePairClosestPoints`)."""

    def __init__(self, plant, plant_context, scene_graph, sg_context, geometry, potential, self_potential):
        super().__init__(plant, plant_context, scene_graph, sg_context, geometry, potential, self_potential)
        # The 1-dof joints (the robots'), for the gradient by the tree (`_joint_gradients`); their child
        # bodies' poses are placed after the sphere bodies'.
        joints = [plant.get_joint(JointIndex(k)) for k in range(plant.num_joints())]
        joints = [j for j in joints if isinstance(j, (RevoluteJoint, PrismaticJoint))]
        for j in joints:
            if int(j.child_body().index()) not in self._body_index:
                self._body_index.append(int(j.child_body().index()))
        slot = {b: k for k, b in enumerate(self._body_index)}
        X_CM = [j.frame_on_child().GetFixedPoseInBodyFrame() for j in joints]
        self._joint_q = np.array([j.position_start() for j in joints], int)
        self._joint_revolute = np.array([isinstance(j, RevoluteJoint) for j in joints])
        self._joint_axis_C = np.array([
            X.rotation().multiply(j.revolute_axis() if isinstance(j, RevoluteJoint) else j.translation_axis())
            for X, j in zip(X_CM, joints)
        ]).reshape(-1, 3)
        self._joint_origin_C = np.array([X.translation() for X in X_CM]).reshape(-1, 3)
        self._joint_child = np.array([slot[int(j.child_body().index())] for j in joints], int)
        self._affected = np.zeros((len(joints), len(self._bodies)), bool)
        for k, j in enumerate(joints):
            for b in plant.GetBodiesKinematicallyAffectedBy([j.index()]):
                if slot.get(int(b), len(self._bodies)) < len(self._bodies):
                    self._affected[k, slot[int(b)]] = True
        self._X = np.zeros((len(self._body_index), 3, 4))
        self._object_frame = self._bodies[self._object_slot].body_frame()  # its floating joint: its Jacobian
        _joint_gradients(np.zeros((2, len(self._bodies), 6)), self._X, self._joint_q, self._joint_revolute,
                         self._joint_axis_C, self._joint_origin_C, self._joint_child, self._affected,
                         plant.num_positions())

    def pairs(self, q: np.ndarray, obstacles: bool, self_pairs: bool,
              cache: PairCache | None = None) -> tuple[_Screen, np.ndarray]:
        """The screened pairs at q and their unit normals n (k, 3) in W, from side B to side A (the sphere)."""
        g = self.geometry
        s = self._screen_for(q, obstacles, self_pairs, cache)
        (_, m, _), (a, b, _) = s.obstacle, s.spheres
        return s, _pair_normals(self._c, m, s.obstacle_p_S, g.R_WS, g.half_size, a, b, s.object_p_O,
                                np.ascontiguousarray(self._X[self._object_slot][:, :3]), g.object_half_size)

    def evaluate(self, q: np.ndarray, dq_dx: np.ndarray, obstacles: bool, self_pairs: bool,
                 cache: PairCache | None = None) -> DistanceTerms:
        """The collision terms at q (dq_dx: the plant positions' Jacobian wrt x); `cache`: see `PairCache`.

        The gradient of sum_k phi(d_k) is sum_k phi'(d_k) n_k^T (J_v,A(C_k) - J_v,B(C_k)): each pair pushes
        its bodies with the force f_k = phi'(d_k) n_k at C_k, so the forces on one body sum to one spatial
        force about its origin, [sum (C_k - p_WF) x f_k; sum f_k], and the gradient is sum_F J_F^T of
        that force: on the robots' joints down the tree (`_joint_gradients`, no Jacobian formed), on the
        object's floating joint by its Jacobian."""
        s, n = self.pairs(q, obstacles, self_pairs, cache)
        (i, _, d_o), (a, b, d_ss), (k, d_sb) = s.obstacle, s.spheres, s.object_box
        n_o = len(i)
        phi, dphi = self._potentials(np.concatenate([d_o, d_ss, d_sb]), n_o)
        sphere = np.concatenate([i, a, k])  # side A of every pair: a sphere
        grads = np.zeros((2, dq_dx.shape[1]))
        if len(sphere):
            slot_b = np.concatenate([self._slot[b], np.full(len(k), self._object_slot)])  # side B of the self pairs
            force = _spatial_forces(n_o, self._slot[sphere], slot_b, self._c[sphere], dphi[:, None] * n,
                                    np.ascontiguousarray(self._X[:, :, 3]), len(self._bodies))
            g = _joint_gradients(force, self._X, self._joint_q, self._joint_revolute, self._joint_axis_C,
                                 self._joint_origin_C, self._joint_child, self._affected, dq_dx.shape[0])
            F_O = force[:, self._object_slot]
            if F_O.any():
                W = self.plant.world_frame()
                g += F_O @ self.plant.CalcJacobianSpatialVelocity(
                    self.ctx, JacobianWrtVariable.kQDot, self._object_frame, np.zeros(3), W, W)
            grads = g @ dq_dx
        return self._terms(phi, n_o, grads[0], grads[1], s)


class AutoDiffDistances(_Distances):
    """The same distances from the diagram converted to AutoDiffXd (the paper's Section 4.2)."""

    def __init__(self, diagram, plant, plant_context, scene_graph, sg_context, geometry, potential, self_potential):
        super().__init__(plant, plant_context, scene_graph, sg_context, geometry, potential, self_potential)
        self.diagram_ad = diagram.ToAutoDiffXd()
        self.plant_ad = self.diagram_ad.GetSubsystemByName(plant.get_name())
        self.sg_ad = self.diagram_ad.GetSubsystemByName(scene_graph.get_name())
        self._root = self.diagram_ad.CreateDefaultContext()
        self.ctx_ad = self.plant_ad.GetMyMutableContextFromRoot(self._root)
        self.sg_ctx_ad = self.sg_ad.GetMyContextFromRoot(self._root)

    def evaluate(self, q: np.ndarray, dq_dx: np.ndarray, obstacles: bool, self_pairs: bool,
                 cache: PairCache | None = None) -> DistanceTerms:
        nx = dq_dx.shape[1]
        s = self._screen_for(q, obstacles, self_pairs, cache)  # screened on the double plant
        self.plant_ad.SetPositions(self.ctx_ad, InitializeAutoDiff(q, dq_dx).ravel())
        query = self.sg_ad.get_query_output_port().Eval(self.sg_ctx_ad)
        dist = [query.ComputeSignedDistancePairClosestPoints(a, b).distance for a, b in s.gid_pairs(self.geometry)]
        grads = np.array([_derivatives(d, nx) for d in dist]).reshape(len(dist), nx)
        return self._sum(np.array([d.value() for d in dist]), len(s.obstacle[0]), grads, s)


def _rotate(R: np.ndarray, v: np.ndarray) -> np.ndarray:
    """R v for matrices R (..., 3, 3) and vectors v (..., 3), broadcast, in elementwise products: unlike
    a matrix product, each row's value does not depend on the other rows (a screening over candidate
    pairs gives the full screening's values to the bit)."""
    return R[..., 0] * v[..., 0, None] + R[..., 1] * v[..., 1, None] + R[..., 2] * v[..., 2, None]


def _norm(v: np.ndarray) -> np.ndarray:
    """Row norms of v (..., 3), elementwise (see `_rotate`)."""
    return np.sqrt(v[..., 0] * v[..., 0] + v[..., 1] * v[..., 1] + v[..., 2] * v[..., 2])


def _derivatives(a, nx: int) -> np.ndarray:
    g = a.derivatives()
    return g if len(g) else np.zeros(nx)
