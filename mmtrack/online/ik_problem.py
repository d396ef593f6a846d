"""The program of the online IK, eq_passage:ik (Section 3.3): decision vector, kinematics, costs, constraints.

Decision vector x = [q_1 .. q_N, p_WO, rpy_WO]: every robot's q_i = [b_x, b_y, yaw, theta_1..n]
(paper order), and the object pose (position p_WO, roll-pitch-yaw rpy_WO) as a free body.
`DecisionLayout` names its parts and maps x to the IK plant's positions.

    min_x   w_q ||[q, rpy_WO] - [q0, rpy0]||^2                             (13a) line_passage:ikcost, 1st
          + w_o sum_i ||R_WEi p_EiO + p_WEi - x_od(t_k)||^2                 (13a) line_passage:ikcost, 2nd
          + c_collision(q) + c_self(q)                                      (13a) line_passage:ikcost, 3rd
    s.t.    X_WO X_OGi P = X_WEi(q_i) X_GiE P  for 3 points P of each hand  (13b), (13c) rigidp, rigidr
            ||b_i - b_j|| >= 2 r_base + self_d_safe                         (eq:selfcollision, bases)
            b_ref - nu <= b_i <= b_ref + nu, holding the previous b_i       (13d) line_passage:blim
            |n(psi_i) . (b_i - b_i,prev)| <= lateral_band, |yaw_i - yaw_ref| <= band  (differential bases)
            joint limits
            |roll|, |pitch| <= object_tilt
    with the hand poses X_WEi = f(q_i) from the plant's kinematics            (13e) line_passage:fk

The object's orientation stays close to its start: roll and pitch are bounded by `object_tilt_deg`,
and all three angles are regularised towards rpy0 with the posture weight. The paper's cost has unit
weights; w_q and w_o (`IKParams`) make metres of object error and radians of posture commensurate.

Rigid grasp (13b) and (13c) together: three non-collinear points of each hand frame E_i (the object
centre and two points `GRASP_LEVER` m away along the object's x and y axes, expressed in E_i)
coincide with the same points of the object. An OrientationConstraint would do the same for (13c)
but wrecks fixed-iteration SNOPT (DRAKE-FACTS.md); points need no quaternion.

Costs and constraints are single evaluators that compute the kinematics once per x (the grasp rows
in a loop compiled by numba, `_grasp_rows`), on SNOPT's v = x - origin. Each solve builds its own
MathematicalProgram (`IKProblem.program`) bound to that solve's `SolveData`. The collision terms
come from `mmtrack.online.collision` by either route.

Differential bases (`team.base.drive`): each base moves between consecutive targets along its heading, the
unicycle footprint's row in the IK: |n(psi_i) . (b_i - b_i,prev)| <= `lateral_band` (m per update, n the
lateral unit vector at the mid-step heading psi_i = (yaw_i,prev + yaw_i) / 2), and the yaw bounded to
`yaw_band_deg` around the plan's heading, or around the opposite heading where the turn would wind the arm's joint 1
up to its limit (`DifferentialBases`); the reference posture q0 turns each arm's joint 1 against its base's turn
(`OnlineIK.q0`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import partial
from typing import Literal

import numpy as np
from numba import njit
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.tree import JacobianWrtVariable
from pydrake.solvers import MathematicalProgram, QuadraticCost
from pydrake.systems.framework import DiagramBuilder

from mmtrack.config.scenario import IKParams, Scenario
from mmtrack.core.evaluators import drake_evaluator
from mmtrack.core.unicycle import lateral_step, lateral_unit, pursuit_turn
from mmtrack.model.team import Team, add_team
from mmtrack.online.collision import (
    AnalyticDistances,
    AutoDiffDistances,
    IKGeometry,
    PairCache,
    Potential,
    base_sphere_radius,
    prepare_ik_geometry,
)

# m, spacing of the three points per hand that fix the grasp (13b, 13c): long enough that an orientation
# error shows as a distance of the same order as a position error.
GRASP_LEVER = 0.2
BAND_TOLERANCE = 1e-6  # m (rad for joints): an accepted solve meets its bounds to this (`ik._refusal`)
Route = Literal["analytic", "autodiff"]


@dataclass
class IKTeam:
    """The IK's own plant (sphere collision geometry, no visuals, object free) and its contexts."""

    team: Team
    diagram: object
    context: object  # diagram context
    plant_context: object
    sg_context: object
    geometry: IKGeometry


def make_ik_team(scenario: Scenario, q0: np.ndarray) -> IKTeam:
    """Build the IK plant: the kinematic team with sphere collision geometry and no visuals."""
    builder = DiagramBuilder()
    team = add_team(builder, scenario, q0, collision="sphere", visual="none")
    geometry = prepare_ik_geometry(team)
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    return IKTeam(
        team,
        diagram,
        context,
        team.plant.GetMyMutableContextFromRoot(context),
        team.scene_graph.GetMyContextFromRoot(context),
        geometry,
    )


def _quaternion_rpy(rpy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Quaternion [w, x, y, z] of R = Rz(y) Ry(p) Rx(r) and its derivative (4, 3) wrt (r, p, y)."""
    cr, sr = math.cos(rpy[0] / 2), math.sin(rpy[0] / 2)
    cp, sp = math.cos(rpy[1] / 2), math.sin(rpy[1] / 2)
    cy, sy = math.cos(rpy[2] / 2), math.sin(rpy[2] / 2)

    def quat(cr, sr, cp, sp, cy, sy):
        return np.array([
            cy * cp * cr + sy * sp * sr,
            cy * cp * sr - sy * sp * cr,
            cy * sp * cr + sy * cp * sr,
            sy * cp * cr - cy * sp * sr,
        ])

    # d/dangle of (cos, sin)(angle/2) is (-sin, cos)/2: differentiate one factor at a time.
    d = np.stack([
        quat(-sr, cr, cp, sp, cy, sy),
        quat(cr, sr, -sp, cp, cy, sy),
        quat(cr, sr, cp, sp, -sy, cy),
    ], axis=1)
    return quat(cr, sr, cp, sp, cy, sy), 0.5 * d


class DecisionLayout:
    """Where each part of the decision vector x = [q_1 .. q_N, p_WO (m), rpy_WO (rad)] lives in x,
    and x's map to the IK plant's positions q (robots and object position copied, the object's
    quaternion from rpy_WO; the fingers stay at their defaults)."""

    def __init__(self, team: Team):
        self.n = team.n
        self.nr = nr = sum(r.n_q for r in team.robots)  # q_i = [b_x, b_y, yaw, theta_1..n], n_q each
        starts = np.array([s.start for s in team.slices])
        self.nx = nr + 6
        self.robots = slice(0, nr)  # q_1 .. q_N
        self.p_WO = slice(nr, nr + 3)
        self.rpy_WO = slice(nr + 3, nr + 6)
        self.base_xy = starts[:, None] + np.array([0, 1])  # (N, 2): robot i's b_x, b_y
        self.yaw = starts + 2  # (N,)
        self.joint1 = starts + 3  # (N,) each arm's first joint
        self.posture = np.r_[self.robots, self.rpy_WO]  # the posture term's entries: robots and rpy_WO
        # Plant side.
        start = team.object_body.floating_positions_start()
        self.q_robots = team.q_indices  # (nr,) plant indices of x's robot coordinates
        self.q_quaternion = np.arange(start, start + 4)  # the object's [w, x, y, z]
        self.q_position = np.arange(start + 4, start + 7)  # the object's p_WO
        self.q_default = team.plant.GetDefaultPositions().copy()
        cols = np.arange(self.nx)
        self._dq_dx = np.zeros((len(self.q_default), self.nx))
        self._dq_dx[self.q_robots, cols[self.robots]] = 1.0
        self._dq_dx[self.q_position, cols[self.p_WO]] = 1.0

    def join(self, q_robots: np.ndarray, p_WO: np.ndarray, rpy_WO: np.ndarray) -> np.ndarray:
        """x from its parts: robot coordinates (nr,), p_WO (3,) m, rpy_WO (3,) rad."""
        return np.concatenate([q_robots, p_WO, rpy_WO])

    def plant_positions(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The plant's positions q at x and their Jacobian dq/dx (fresh arrays)."""
        q = self.q_default.copy()
        dq_dx = self._dq_dx.copy()
        q[self.q_robots] = x[self.robots]
        q[self.q_position] = x[self.p_WO]
        q[self.q_quaternion], dq_dx[self.q_quaternion, self.rpy_WO] = _quaternion_rpy(x[self.rpy_WO])
        return q, dq_dx


@dataclass(frozen=True)
class GraspPoints:
    """The rigid grasp's three points (13b, 13c): P_O (3, 3 columns) m in the object frame O,
    P_E (N, 3, 3 columns) the same points in each hand frame E_i, and X_EO the object in each E_i."""

    X_EO: list[RigidTransform]
    P_O: np.ndarray
    P_E: np.ndarray

    @classmethod
    def of(cls, team: Team) -> GraspPoints:
        P_O = np.array([[0, 0, 0], [GRASP_LEVER, 0, 0], [0, GRASP_LEVER, 0]], float).T
        X_EO = [X_OG.inverse() for X_OG in team.X_OG]
        return cls(X_EO, P_O, np.array([X.multiply(P_O) for X in X_EO]))


@dataclass(frozen=True)
class IKLimits:
    """What bounds x in every solve: joint limits and the object's tilt (lower, upper (nx,)), and the
    base pairs (i < j) kept `base_clearance` m apart (centre to centre)."""

    lower: np.ndarray
    upper: np.ndarray
    pair_i: np.ndarray
    pair_j: np.ndarray
    base_clearance: float

    @classmethod
    def of(cls, scenario: Scenario, team: Team, L: DecisionLayout) -> IKLimits:
        p, plant = scenario.ik, team.plant
        tilt = math.radians(p.object_tilt_deg)
        pair_i, pair_j = np.array([(i, j) for i in range(L.n) for j in range(i + 1, L.n)], int).reshape(-1, 2).T
        return cls(
            lower=L.join(plant.GetPositionLowerLimits()[L.q_robots], [-np.inf] * 3, [-tilt, -tilt, -np.inf]),
            upper=L.join(plant.GetPositionUpperLimits()[L.q_robots], [np.inf] * 3, [tilt, tilt, np.inf]),
            pair_i=pair_i,
            pair_j=pair_j,
            base_clearance=2 * base_sphere_radius(scenario) + p.self_d_safe,
        )


@dataclass
class SolveData:
    """One solve's data, read by its evaluators: target, SNOPT's origin, bounds, route, active terms,
    and the kinematics at the last x evaluated (SNOPT asks for the costs and the constraints at the same x)."""

    x_od: np.ndarray  # (3,) m, the object target, world frame
    origin: np.ndarray  # (nx,) SNOPT's decision vector is x - origin
    lower: np.ndarray  # (nx,) bounds on x
    upper: np.ndarray
    route: Route
    obstacles: bool  # robot-obstacle term active (selective activation)
    self_pairs: bool  # self-collision term active
    # differential bases: the previous target's bases (N, 2) m, yaws (N,) rad (`DifferentialBases.lateral`); else None
    lateral: tuple[np.ndarray, np.ndarray] | None = None
    evaluations: int = 0  # kinematics evaluations
    pairs: PairCache = field(default_factory=PairCache)  # the collision pairs screened once, not per evaluation
    x: np.ndarray | None = None  # where `kinematics` was evaluated
    kinematics: dict | None = None


def _distance_routes(p: IKParams, it: IKTeam) -> dict[Route, AnalyticDistances | AutoDiffDistances]:
    """Both routes to the collision terms (13a, 3rd) with the scenario's potentials."""
    potentials = (
        Potential(p.collision_alpha, p.collision_d_safe, p.collision_weight),
        Potential(p.self_alpha, p.self_d_safe, p.collision_weight),
    )
    team = it.team
    common = (it.plant_context, team.scene_graph, it.sg_context, it.geometry, *potentials)
    return {
        "analytic": AnalyticDistances(team.plant, *common),
        "autodiff": AutoDiffDistances(it.diagram, team.plant, *common),
    }


# The projection's target for a sideways step beyond the band: just inside it, so that the step's nonlinearity (the
# mid-step heading) does not leave it microns outside, which the acceptance refuses.
LATERAL_PROJECTION_MARGIN = 0.99
DIFFERENTIAL_CATCH_UP = 4.0  # a differential base's IK step bound over the plan's (`DifferentialBases.base_reach`)


@dataclass(frozen=True)
class DifferentialBases:
    """The rows of differential bases (`team.base.drive`) in eq_passage:ik: the yaw band and the sideways steps
    (see the module docstring)."""

    layout: DecisionLayout
    params: IKParams
    # m per update and axis a base may move, rad its yaw may turn: DIFFERENTIAL_CATCH_UP times the plan's bounds
    # (footprint.max_base_speed, max_yaw_rate_deg), so that the drive can follow (a longer jump, after updates
    # refused in a row, cuts straight past obstacles) and a yaw far off its band turns into it over several updates
    base_reach: float
    yaw_reach: float
    # rad, each arm's joint-1 range less the yaw band on either side: where the arm's joint 1, turned back against
    # its base's turn, has to stay (`unwound`)
    joint1_lower: np.ndarray
    joint1_upper: np.ndarray

    @classmethod
    def of(cls, scenario: Scenario, layout: DecisionLayout, limits: IKLimits) -> DifferentialBases:
        p, fp = scenario.ik, scenario.footprint
        catch_up = DIFFERENTIAL_CATCH_UP / p.rate_hz
        band = math.radians(p.yaw_band_deg)
        return cls(layout, p, min(p.max_joint_step, catch_up * fp.max_base_speed),
                   min(p.max_joint_step, catch_up * math.radians(fp.max_yaw_rate_deg)),
                   limits.lower[layout.joint1] + band, limits.upper[layout.joint1] - band)

    def unwound(self, yaw_ref: np.ndarray, q_prev: np.ndarray) -> np.ndarray:
        """The headings yaw_ref (N,) rad (each within pi/2 of the previous target's yaw, q_prev (nr,)) where the turn to
        them keeps the arm's joint 1, turned back against it, within [`joint1_lower`, `joint1_upper`]; elsewhere the
        one of yaw_ref + k pi (k = +-1, +-2) nearest the previous yaw that keeps it a yaw band further inside (the
        margin holds the choice while the base turns to it), if any: a base drives backwards too, and an arm whose
        joint 1 sits at its limit cannot keep its bearing while its base turns on (the grasp twists, the IK is
        refused in a row)."""
        L = self.layout
        yaw_prev, j1_prev = q_prev[L.yaw], q_prev[L.joint1]
        band = math.radians(self.params.yaw_band_deg)

        def inside(yaw: np.ndarray, margin: float) -> np.ndarray:
            j1 = j1_prev - (yaw - yaw_prev)
            return (j1 >= self.joint1_lower + margin) & (j1 <= self.joint1_upper - margin)

        other = yaw_ref + np.pi * np.array([-1.0, 1.0, -2.0, 2.0])[:, None]  # (4, N)
        turn = np.where(inside(other, band), np.abs(other - yaw_prev), np.inf)
        best = other[np.argmin(turn, axis=0), np.arange(L.n)]
        return np.where(inside(yaw_ref, 0.0) | np.isinf(turn.min(axis=0)), yaw_ref, best)

    def steered(self, yaw_ref: np.ndarray, q_prev: np.ndarray, b_ref: np.ndarray) -> np.ndarray:
        """The plan's headings yaw_ref (N,) rad (its directions of motion) turned to take the previous target's bases
        (q_prev (nr,)) back onto the plan's b_ref (N, 2) m: the `pursuit_turn` of `steer_lookahead`, `steer_max_deg`."""
        p = self.params
        return yaw_ref + pursuit_turn(q_prev[self.layout.base_xy], b_ref, yaw_ref, p.steer_lookahead,
                                      math.radians(p.steer_max_deg))

    def within_reach(self, step: np.ndarray) -> np.ndarray:
        """The warm start's common step (2,) m shortened to `base_reach`, so that the bounds do not clip the grasp
        apart."""
        return step * min(1.0, self.base_reach / max(np.abs(step).max(), 1e-12))

    def joint1_turned_back(self, s: SolveData, x: np.ndarray, x_prev: np.ndarray) -> np.ndarray:
        """x (nx,) with each arm's joint 1 turned back against its base's yaw change from x_prev (the arm stands on
        the yaw axis: its pose stays), within the bounds of s."""
        L = self.layout
        x = x.copy()
        x[L.joint1] = np.clip(x[L.joint1] - (x[L.yaw] - x_prev[L.yaw]), s.lower[L.joint1], s.upper[L.joint1])
        return x

    def bounds(self, lower: np.ndarray, upper: np.ndarray, yaw_ref: np.ndarray,
               q_prev: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Each yaw in [yaw_ref - band, yaw_ref + band] (rad, `yaw_band_deg`; yaw_ref (N,) on the branch nearest the
        previous yaw), clipped to what one update can reach from the previous target q_prev (nr,), set in
        `lower`, `upper` (nx,); returns `SolveData.lateral`."""
        L, band, reach = self.layout, math.radians(self.params.yaw_band_deg), self.yaw_reach
        yaw_prev = q_prev[L.yaw]
        lower[L.yaw] = np.clip(yaw_ref - band, yaw_prev - reach, yaw_prev + reach)
        upper[L.yaw] = np.clip(yaw_ref + band, yaw_prev - reach, yaw_prev + reach)
        return q_prev[L.base_xy], yaw_prev

    def with_lateral_rows(self, s: SolveData, x: np.ndarray, J: np.ndarray,
                          res: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Rows J (m, nx) and residuals res (m,) of a projection step at x with the sideways steps' rows appended
        (residual: their excess over `lateral_band`, so that the step keeps them in it)."""
        band = LATERAL_PROJECTION_MARGIN * self.params.lateral_band
        e, J_lat = self.lateral(s, x)
        return np.vstack([J, J_lat]), np.concatenate([res, e - np.clip(e, -band, band)])

    def lateral(self, s: SolveData, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Each base's sideways step e_i = n(psi_i) . (b_i - b_i,prev) (N,) m from the previous
        target (s.lateral), n(psi) = (-sin psi, cos psi) at the mid-step heading psi_i = (yaw_i,prev + yaw_i) / 2
        (the footprint's unicycle row), and its Jacobian (N, nx); |e_i| <= `lateral_band`."""
        L = self.layout
        b_prev, yaw_prev = s.lateral
        psi = 0.5 * (yaw_prev + x[L.yaw])
        e, de_dpsi = lateral_step(x[L.base_xy] - b_prev, psi)
        n = lateral_unit(psi)
        J = np.zeros((L.n, L.nx))
        rows = np.arange(L.n)
        J[rows, L.base_xy[:, 0]], J[rows, L.base_xy[:, 1]] = n[:, 0], n[:, 1]
        J[rows, np.arange(L.nx)[L.yaw]] = 0.5 * de_dpsi
        return e, J

    def lateral_excess(self, s: SolveData, x: np.ndarray) -> float:
        """How far (m) the sideways steps at x exceed `lateral_band` (0 inside it)."""
        e = self.lateral(s, x)[0]
        return float(np.max(np.abs(e) - self.params.lateral_band, initial=0.0))


@dataclass(frozen=True)
class IKProblem:
    """eq_passage:ik on the IK plant: its layout, grasp points and limits, a solve's bounds (13d), the distance
    routes, the posture term (13a, 1st: w_q ||v[posture]||^2 on v = x - origin), the evaluators of the other
    terms and the grasp and object errors the IK reports."""

    ik_team: IKTeam
    layout: DecisionLayout
    grasp: GraspPoints
    routes: dict[Route, AnalyticDistances | AutoDiffDistances]
    limits: IKLimits
    posture: QuadraticCost
    params: IKParams
    differential: DifferentialBases | None = None  # differential bases only (team.base.drive)

    @classmethod
    def of(cls, scenario: Scenario, ik_team: IKTeam) -> IKProblem:
        """The problem of the scenario's `IKParams` on the IK plant `ik_team`."""
        p, team = scenario.ik, ik_team.team
        L = DecisionLayout(team)
        grasp = GraspPoints.of(team)
        routes = _distance_routes(p, ik_team)
        limits = IKLimits.of(scenario, team, L)
        n_reg = len(L.posture)
        posture = QuadraticCost(2 * p.posture_weight * np.eye(n_reg), np.zeros(n_reg), 0.0, is_convex=True)
        differential = DifferentialBases.of(scenario, L, limits) if scenario.team.base.drive == "differential" else None
        return cls(ik_team, L, grasp, routes, limits, posture, p, differential)

    def bounds(self, b_ref: np.ndarray, b_prev: np.ndarray,
               b_ref_prev: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """One solve's bounds on x (nx,) for the footprint reference b_ref and the previous bases b_prev (N, 2) m
        (`b_ref_prev`, the previous update's reference, None: not known).

        (13d) line_passage:blim, b_ref - nu <= b <= b_ref + nu (the paper's soft use of the footprint
        plan), widened to hold the previous target's bases up to `base_hold` beyond it (`recovery_hold` for
        a base outside the previous update's band: the update before was refused), and clipped to
        what one update can reach: a team behind its plan, or kept off it where the plan asks what the
        arms cannot do, is led back over several updates. Without the previous bases in the band the
        warm start breaks the grasp, the fixed budget ends off the grasp, and the next updates are
        refused in a row. A differential base is held wherever it is (its lateral row would make a band it must
        move sideways to enter infeasible): it drives back into its band along its heading."""
        p, L = self.params, self.layout
        lower, upper = self.limits.lower.copy(), self.limits.upper.copy()
        diff = self.differential
        reach, hold = (p.max_joint_step, p.base_hold) if diff is None else (diff.base_reach, math.inf)
        if b_ref_prev is not None and p.recovery_hold > hold:
            behind = np.abs(b_prev - b_ref_prev) > p.base_tolerance + BAND_TOLERANCE
            hold = np.where(behind.any(axis=-1, keepdims=True), p.recovery_hold, hold)
        lo, hi = b_ref - p.base_tolerance, b_ref + p.base_tolerance
        lower[L.base_xy] = np.clip(np.minimum(lo, np.maximum(b_prev, lo - hold)), b_prev - reach, b_prev + reach)
        upper[L.base_xy] = np.clip(np.maximum(hi, np.minimum(b_prev, hi + hold)), b_prev - reach, b_prev + reach)
        return lower, upper

    def program(self, s: SolveData) -> tuple[MathematicalProgram, np.ndarray]:
        """This solve's program on SNOPT's v = x - s.origin, and its variables v."""
        L = self.layout
        prog = MathematicalProgram()
        v = prog.NewContinuousVariables(L.nx, "x")
        prog.AddCost(self.posture, v[L.posture])
        prog.AddCost(drake_evaluator(partial(self._cost, s), scalar=True), v)
        # Rows: the grasp points (= 0), then the base pairs' ||b_i - b_j||^2 - (2 r + margin)^2 (>= 0).
        n_pairs = len(self.limits.pair_i)
        lb = np.concatenate([np.zeros(9 * L.n), np.zeros(n_pairs)])
        ub = np.concatenate([np.zeros(9 * L.n), np.full(n_pairs, np.inf)])
        prog.AddConstraint(drake_evaluator(partial(self._constraints, s)), lb, ub, v)
        prog.AddBoundingBoxConstraint(s.lower - s.origin, s.upper - s.origin, v)
        if s.lateral is not None:
            band = np.full(L.n, self.params.lateral_band)
            rows = self.differential.lateral
            prog.AddConstraint(drake_evaluator(lambda v: rows(s, v + s.origin)), -band, band, v)
        return prog, v

    def evaluate(self, s: SolveData, x: np.ndarray, collision: bool = True) -> dict:
        """Everything at x, once per x: `kinematics` and (unless `collision` is False) the collision
        terms `terms` (None when neither is active), cached in s."""
        if s.x is None or not np.array_equal(x, s.x):
            s.kinematics = self.kinematics(x, s.x_od)
            s.x = x.copy()
            s.evaluations += 1
        e = s.kinematics
        if collision and "terms" not in e:
            route, on = self.routes[s.route], s.obstacles or s.self_pairs
            e["terms"] = route.evaluate(e["q"], e["dq_dx"], s.obstacles, s.self_pairs, s.pairs) if on else None
        return e

    def grasp_residual(self, s: SolveData, x: np.ndarray) -> float:
        """max |rows| of the grasp (13b, 13c) at x, m; inf at a non-finite x."""
        return float(np.abs(self.evaluate(s, x, collision=False)["res"]).max()) if np.all(np.isfinite(x)) else math.inf

    def kinematics(self, x: np.ndarray, x_od: np.ndarray) -> dict:
        """The terms of eq_passage:ik at the decision vector x (nx,) other than the collision ones, with
        their gradients wrt x: the plant positions `q` and `dq_dx`; the grasp residual (13b, 13c) `res`
        (9 N,) m, world frame, and `J_res`; the base pairs' ||b_i - b_j||^2 - clearance^2 `base` (m^2) and
        `J_base`; the object cost (13a, 2nd) `c_obj` = w_o sum_i ||c_i - x_od||^2 (x_od (3,) m, world
        frame) and `g_obj` (nx,). The hand poses (13e) from the IK plant, whose positions it sets to q."""
        L = self.layout
        q, dq_dx = L.plant_positions(x)
        R_WE, p_WE, J = self._hands(q, dq_dx)
        p_obj, J_obj = self._object_points(x)
        w_o = self.params.object_weight
        res, J_res, c_obj, g_obj = _grasp_rows(R_WE, p_WE, J, self.grasp.P_E, p_obj, J_obj, x_od, w_o)
        base, J_base = self._base_rows(x)
        return dict(q=q, dq_dx=dq_dx, res=res, J_res=J_res, base=base, J_base=J_base, c_obj=c_obj, g_obj=g_obj)

    def _hands(self, q: np.ndarray, dq_dx: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The hand poses X_WEi = f(q_i) (13e) at plant positions q: R_WE (N, 3, 3), p_WE (N, 3) m, and
        their Jacobians J (N, 6, nx) ([w; v] of E_i in W wrt x)."""
        team, ctx = self.ik_team.team, self.ik_team.plant_context
        plant, W = team.plant, team.plant.world_frame()
        plant.SetPositions(ctx, q)
        X_WE = [r.E.CalcPoseInWorld(ctx) for r in team.robots]
        J = np.array([
            plant.CalcJacobianSpatialVelocity(ctx, JacobianWrtVariable.kQDot, r.E, np.zeros(3), W, W)
            for r in team.robots
        ]) @ dq_dx
        return np.array([X.rotation().matrix() for X in X_WE]), np.array([X.translation() for X in X_WE]), J

    def _object_points(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The object's three grasp points in W at x, stacked (9,) m, and their Jacobian (9, nx): the same
        for every robot, d/dp_WO = I, d/drpy = dR/drpy P_O."""
        L, P_O = self.layout, self.grasp.P_O
        R = RollPitchYaw(x[L.rpy_WO])
        R_WO = R.ToRotationMatrix().matrix()
        p_obj = (R_WO @ P_O + x[L.p_WO][:, None]).T.ravel()
        J_obj = np.zeros((9, L.nx))
        J_obj[:, L.p_WO] = np.tile(np.eye(3), (3, 1))
        J_obj[:, L.rpy_WO] = np.stack([(R.CalcRotationMatrixDt(e) @ P_O).T.ravel() for e in np.eye(3)], axis=1)
        return p_obj, J_obj

    def _base_rows(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """eq:selfcollision for the bases, a constraint (the penalty lets big spheres tunnel): per pair
        ||b_i - b_j||^2 - clearance^2 (m^2) and its Jacobian (pairs, nx)."""
        L, lim = self.layout, self.limits
        b = x[L.base_xy]
        diff = b[lim.pair_i] - b[lim.pair_j]
        base = (diff * diff).sum(axis=1) - lim.base_clearance**2
        J_base = np.zeros((len(diff), L.nx))
        rows = np.arange(len(diff))[:, None]
        J_base[rows, L.base_xy[lim.pair_i]] = 2 * diff
        J_base[rows, L.base_xy[lim.pair_j]] = -2 * diff
        return base, J_base

    def pose_errors(self, q: np.ndarray, x: np.ndarray, x_od: np.ndarray) -> tuple[float, float, float]:
        """At plant positions q of x: max_i ||p_WEi - p_WGi|| (m) and angle(R_WEi, R_WGi) (rad), G_i the grasp
        frame on x's object pose, and max_i ||c_i - x_od|| (m) over the hands' object centres c_i (world frame)."""
        L = self.layout
        team, ctx = self.ik_team.team, self.ik_team.plant_context
        team.plant.SetPositions(ctx, q)
        X_WO = RigidTransform(RollPitchYaw(x[L.rpy_WO]), x[L.p_WO])
        err_p, err_R, err_o = 0.0, 0.0, 0.0
        for r, X_OG, X_EO in zip(team.robots, team.X_OG, self.grasp.X_EO):
            X_WE = r.E.CalcPoseInWorld(ctx)
            X_WG = X_WO.multiply(X_OG)
            err_p = max(err_p, float(np.linalg.norm(X_WE.translation() - X_WG.translation())))
            err_R = max(err_R, float(X_WE.rotation().inverse().multiply(X_WG.rotation()).ToAngleAxis().angle()))
            err_o = max(err_o, float(np.linalg.norm(X_WE.multiply(X_EO).translation() - x_od)))
        return err_p, err_R, err_o

    def _cost(self, s: SolveData, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The object and collision costs (13a, 2nd and 3rd) (1,) and their gradient (1, nx) at v = x - s.origin."""
        e = self.evaluate(s, v + s.origin)
        c, g = e["c_obj"], e["g_obj"].copy()
        if e["terms"] is not None:
            c += e["terms"].cost_obstacle + e["terms"].cost_self
            g += e["terms"].grad_obstacle + e["terms"].grad_self
        return np.array([c]), g[None]

    def _constraints(self, s: SolveData, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The grasp (13b, 13c) and base-pair rows and their Jacobian at v = x - s.origin."""
        e = self.evaluate(s, v + s.origin)
        return np.concatenate([e["res"], e["base"]]), np.vstack([e["J_res"], e["J_base"]])


@njit(cache=True)
def _grasp_rows(R_WE, p_WE, J, P_E, p_obj, J_obj, x_od, w_o):
    """The grasp rows (13b, 13c) and the object term (13a, 2nd) at the hand poses X_WE (R_WE (N, 3, 3), p_WE (N, 3))
    with their Jacobians J (N, 6, nx) ([w; v] of E wrt x): each hand's three grasp points P_E (N, 3, 3 columns) less
    the object's p_obj (9,) (Jacobian J_obj (9, nx)), res (9 N,) and J_res (9 N, nx); and
    w_o sum_i ||p_i - x_od||^2 over the hands' object centres p_i (the first point) with its gradient (nx,).
    A point P of hand E moves with v_P = v_E + w x (R_WE p_EP)."""
    n, nx = J.shape[0], J.shape[2]
    res, J_res, g_obj = np.empty(9 * n), np.empty((9 * n, nx)), np.zeros(nx)
    c_obj = 0.0
    rel, e = np.empty(3), np.empty(3)
    for i in range(n):
        for p in range(3):
            for r in range(3):
                rel[r] = R_WE[i, r, 0] * P_E[i, 0, p] + R_WE[i, r, 1] * P_E[i, 1, p] + R_WE[i, r, 2] * P_E[i, 2, p]
            row = 9 * i + 3 * p
            for r in range(3):
                res[row + r] = rel[r] + p_WE[i, r] - p_obj[3 * p + r]
                e[r] = rel[r] + p_WE[i, r] - x_od[r]
            for j in range(nx):
                w0, w1, w2 = J[i, 0, j], J[i, 1, j], J[i, 2, j]
                v0 = J[i, 3, j] + w1 * rel[2] - w2 * rel[1]
                v1 = J[i, 4, j] + w2 * rel[0] - w0 * rel[2]
                v2 = J[i, 5, j] + w0 * rel[1] - w1 * rel[0]
                J_res[row, j] = v0 - J_obj[3 * p, j]
                J_res[row + 1, j] = v1 - J_obj[3 * p + 1, j]
                J_res[row + 2, j] = v2 - J_obj[3 * p + 2, j]
                if p == 0:
                    g_obj[j] += 2.0 * w_o * (e[0] * v0 + e[1] * v1 + e[2] * v2)
            if p == 0:
                c_obj += w_o * (e[0] * e[0] + e[1] * e[1] + e[2] * e[2])
    return res, J_res, c_obj, g_obj
