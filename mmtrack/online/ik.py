"""Online inverse kinematics, the paper's problem eq_passage:ik (Section 3.3), for all N robots at once.

The program (decision vector x, the costs (13a), the grasp (13b), (13c), the base band (13d), the
kinematics (13e)) is `mmtrack.online.ik_problem`; `OnlineIK.solve` solves it once per IK update.

q0 (the well-conditioned reference posture): the bases at the footprint reference (b_ref,
yaw_ref) and each arm at its joint angles of the initial grasp (`team.initial_configuration`,
each arm's ready posture adjusted to reach the grasp). rpy0 = (0, 0, object start yaw).

Solved by SNOPT for a fixed number of major iterations (the paper's Remark), warm-started from
the previous target. SNOPT works on x - x_origin, x_origin = (q0, x_od, rpy0), so its relative
"Major step limit" (`IKParams.snopt_step_limit`, ||dx|| <= r (1 + ||x - x_origin||)) bounds the
steps the same way anywhere in the world: short steps keep the steep collision potential from
sending the line search back and forth. Each solve builds its own MathematicalProgram (0.1-0.4 ms)
bound to that solve's `SolveData`, so no solve's data stays on the `OnlineIK`. The budget's last
iterate is projected back onto the grasp (`GRASP_PROJECTION_STEPS`) before the acceptance checks.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
from pydrake.math import RollPitchYaw
from pydrake.solvers import SnoptSolver, SolverOptions

from mmtrack.config.scenario import Scenario
from mmtrack.model import formation
from mmtrack.model.initial import initial_configuration
from mmtrack.online.collision import base_sphere_radius
from mmtrack.online.ik_problem import (
    BAND_TOLERANCE,
    GRASP_LEVER,
    DecisionLayout,
    DifferentialBases,
    GraspPoints,
    IKLimits,
    IKProblem,
    IKTeam,
    Route,
    SolveData,
    make_ik_team,
)
from mmtrack.planning.references import PlanSamples

# Gauss-Newton steps at most: 3 left a budget's last iterate 18-150 mm off the grasp refused, and a team
# falling behind its moving target never caught up (23 updates in a row on gen-s502-n4-k3); a step costs
# one kinematics evaluation and only such iterates take more than two.
GRASP_PROJECTION_STEPS = 8
SNOPT_INFO_ITERATION_LIMIT = 32  # SNOPT's INFO code: the major iteration limit (the fixed budget) was reached


@dataclass
class IKRecord:
    """One IK update at t_k. Lengths m, angles rad; q_des in the team's paper order (sum of n_q,)."""

    t: float
    q_des: np.ndarray
    p_WO: np.ndarray  # the object position of the solution (3,)
    rpy_WO: np.ndarray  # its roll, pitch, yaw (3,)
    cost_posture: float
    cost_object: float
    cost_collision: float  # robot-obstacle sum of phi (the paper's "collision cost" figure)
    cost_self: float  # the same potential over the self-collision pairs
    collision_active: bool  # selective activation: object near an obstacle
    # smallest robot-obstacle signed distance (IK geometry), exact below collision.OBSTACLE_REPORT_DISTANCE
    # (else inf or a lower bound)
    min_distance: float
    min_self_distance: float
    object_error: float  # max_i ||R_WEi p_EiO + p_WEi - x_od||
    grasp_error_p: float  # max_i ||p_WEi - p_WGi||, G_i the grasp frame on the solution's object pose
    grasp_error_R: float  # max_i angle(R_WEi, R_WGi)
    solver_info: int  # SNOPT's INFO (1 optimal, 32 major iteration limit, ...)
    # major iterations: the budget when SNOPT hit it (INFO 32), else -1 (stopped earlier; SNOPT does not
    # report the count through Drake)
    iterations: int
    evaluations: int  # cost/constraint evaluations
    wall_time: float  # s, the whole solve() call
    success: bool  # False: the previous target was returned
    reason: str = ""  # why it failed (empty when success)
    grasp_residual_snopt: float = 0.0  # m, max grasp-point residual of SNOPT's last iterate, before the projection

    @property
    def cost_total(self) -> float:
        return self.cost_posture + self.cost_object + self.cost_collision + self.cost_self


def _snopt_options(iterations: int, step_limit: float) -> SolverOptions:
    """SNOPT's options for a budget of `iterations` major iterations and a relative step limit."""
    o = SolverOptions()
    sid = SnoptSolver.id()
    o.SetOption(sid, "Major iterations limit", int(iterations))
    o.SetOption(sid, "Iterations limit", 100000)
    o.SetOption(sid, "Major optimality tolerance", 1e-5)
    o.SetOption(sid, "Major feasibility tolerance", 1e-7)
    o.SetOption(sid, "Major step limit", step_limit)
    # No gradient check at the first point: one evaluation (kinematics and distances) less per
    # solve, the same iterates (the gradients are checked against finite differences in tests/test_ik.py).
    o.SetOption(sid, "Verify level", -1)
    return o


def _refusal(problem: IKProblem, s: SolveData, rec: IKRecord, x: np.ndarray, q_prev: np.ndarray) -> str:
    """Why the solution x (its record `rec`) is not usable as a target at all, or '' when it is."""
    p, tol = problem.params, BAND_TOLERANCE
    if not np.all(np.isfinite(x)):
        return "non-finite solution"
    if np.any(x < s.lower - tol) or np.any(x > s.upper + tol):
        return "bounds violated"
    excess = 0.0 if s.lateral is None else problem.differential.lateral_excess(s, x)
    if excess > tol:
        return f"a differential base moved sideways {excess * 1e3:.2f} mm beyond ik.lateral_band"
    if rec.grasp_error_p > p.grasp_tolerance or rec.grasp_error_R > p.grasp_tolerance / GRASP_LEVER:
        return f"grasp violated ({rec.grasp_error_p * 1e3:.1f} mm, {math.degrees(rec.grasp_error_R):.2f} deg)"
    if rec.min_distance <= 0.0 or rec.min_self_distance <= 0.0:
        return f"collision (d = {min(rec.min_distance, rec.min_self_distance):.3f} m)"
    step = np.max(np.abs(rec.q_des - q_prev))
    if step > p.max_joint_step:
        return f"jump of {step:.2f} rad/m from the previous target"
    return ""


class OnlineIK:
    """eq_passage:ik for the whole team, one `solve` per IK update (no simulation code here)."""

    def __init__(self, scenario: Scenario, q0: np.ndarray | None = None, ik_team: IKTeam | None = None,
                 route: Route | None = None):
        """`q0`: the initial robot coordinates (default `team.initial_configuration(scenario)`)."""
        self.scenario = scenario
        self.params = scenario.ik
        self.ik_team = ik_team or make_ik_team(scenario, initial_configuration(scenario) if q0 is None else q0)
        self.problem = IKProblem.of(scenario, self.ik_team)
        self.layout: DecisionLayout = self.problem.layout
        self.grasp: GraspPoints = self.problem.grasp
        self.limits: IKLimits = self.problem.limits
        self.routes = self.problem.routes
        self.route: Route = route or self.params.distance_route  # the route of a solve not told otherwise
        self.q_initial = self.layout.q_default[self.layout.q_robots]  # the initial grasp (sum of n_q,)
        # numba compiles (or loads) its kernels here, not inside the first solve
        self.kinematics(self.x_of(self.q_initial), np.zeros(3))

    # ------------------------------------------------------------------ API
    def kinematics(self, x: np.ndarray, x_od: np.ndarray) -> dict:
        """The terms of eq_passage:ik at x (nx,) but the collision ones, with their gradients wrt x, for the
        object target x_od (3,) m, world frame: `IKProblem.kinematics`."""
        return self.problem.kinematics(x, x_od)

    def object_pose_of(self, q_robots: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Object pose implied by the hands at robot coordinates q (sum of n_q,): mean position, hand 0's rpy."""
        L, team, ctx = self.layout, self.ik_team.team, self.ik_team.plant_context
        q = L.q_default.copy()
        q[L.q_robots] = q_robots
        team.plant.SetPositions(ctx, q)
        X = [r.E.CalcPoseInWorld(ctx).multiply(X_EO) for r, X_EO in zip(team.robots, self.grasp.X_EO)]
        return np.mean([X_WO.translation() for X_WO in X], axis=0), RollPitchYaw(X[0].rotation()).vector()

    def q0(self, b_ref: np.ndarray, yaw_ref: np.ndarray) -> np.ndarray:
        """The reference posture q0 (sum of n_q,): bases at the footprint reference, arms at the initial grasp. A
        differential base turns with its heading away from its start, its arm's joint 1 the other way (the arm
        keeps its bearing in the world: the posture term does not hold the base's yaw back)."""
        L = self.layout
        q = self.q_initial.copy()
        q[L.base_xy] = b_ref
        q[L.yaw] = yaw_ref
        if self.problem.differential is not None:
            q[L.joint1] -= yaw_ref - self.q_initial[L.yaw]
        return q

    def collision_active(self, x_od: np.ndarray) -> bool:
        """Selective activation (Section 4.2): the object's target within `activation_distance` of an obstacle."""
        return bool(self.scenario.clearance(np.asarray(x_od, float)) < self.params.activation_distance)

    def solve(self, t_k: float, x_od: np.ndarray, b_ref: np.ndarray, yaw_ref: np.ndarray, q_prev: np.ndarray,
              max_iterations: int | None = None, collision: bool = True, route: Route | None = None,
              yaw_o_ref: float | None = None, b_ref_prev: np.ndarray | None = None) -> IKRecord:
        """One IK update at t_k (s): targets x_od (3,) m, b_ref (N, 2) m, yaw_ref (N,) rad; warm start q_prev;
        `b_ref_prev` (N, 2) m the previous update's b_ref, which `ik.recovery_hold` needs (None: no such hold).

        `collision=False` drops both collision terms (no distance queries); `route` applies to this
        solve only (default `self.route`). A failed solve returns q_prev with `success=False` and the reason.
        """
        t0 = time.perf_counter()
        q_prev = np.asarray(q_prev, float)
        s = self._solve_data(x_od, b_ref, yaw_ref, q_prev, collision, route, yaw_o_ref, b_ref_prev)
        p_prev, rpy_prev = self.object_pose_of(q_prev)
        x_prev = self.layout.join(q_prev, p_prev, rpy_prev)
        budget = self.params.max_iterations if max_iterations is None else max_iterations
        info, x_snopt = self._run_snopt(s, self._warm_start(s, x_prev, p_prev), budget)
        raw = self.problem.grasp_residual(s, x_snopt)
        x_sol = self._restore_grasp(s, x_snopt)
        record = self._accepted(s, t_k, x_sol, x_prev, q_prev, p_prev, info, budget)
        record.grasp_residual_snopt = raw
        record.wall_time = time.perf_counter() - t0
        return record

    def _solve_data(self, x_od: np.ndarray, b_ref: np.ndarray, yaw_ref: np.ndarray, q_prev: np.ndarray,
                    collision: bool, route: Route | None, yaw_o_ref: float | None,
                    b_ref_prev: np.ndarray | None = None) -> SolveData:
        """This solve's targets, origin x_origin = (q0, x_od, rpy0), bounds and active terms."""
        p, L = self.params, self.layout
        b_ref = np.asarray(b_ref, float).reshape(L.n, 2)
        diff = self.problem.differential
        yaw_ref = _yaw_reference(diff, np.asarray(yaw_ref, float).reshape(L.n), q_prev[L.yaw], q_prev, b_ref)
        x_od = np.asarray(x_od, float).copy()
        rpy0 = [0.0, 0.0, math.radians(self.scenario.object.yaw_deg) if yaw_o_ref is None else yaw_o_ref]
        b_ref_prev = None if b_ref_prev is None else np.asarray(b_ref_prev, float).reshape(L.n, 2)
        lower, upper = self.problem.bounds(b_ref, q_prev[L.base_xy], b_ref_prev)
        lateral = None if diff is None else diff.bounds(lower, upper, yaw_ref, q_prev)
        # a differential base's reference posture at the yaw it can reach in this update: its arm's joint 1 turned
        # back as far as the base turns, not towards a heading the yaw bounds keep it from (`DifferentialBases.unwound`)
        yaw0 = yaw_ref if diff is None else np.clip(yaw_ref, lower[L.yaw], upper[L.yaw])
        return SolveData(
            x_od=x_od,
            origin=L.join(self.q0(b_ref, yaw0), x_od, rpy0),
            lower=lower,
            upper=upper,
            route=route or self.route,
            obstacles=collision and self.collision_active(x_od),
            self_pairs=collision and p.self_collision,
            lateral=lateral,
        )

    def _warm_start(self, s: SolveData, x_prev: np.ndarray, p_prev: np.ndarray) -> np.ndarray:
        """The previous target x_prev moved rigidly (bases and object) with the object target's horizontal
        step from p_prev (3,) m, which keeps the grasp exact; clipped to the bounds."""
        L = self.layout
        x_init = x_prev.copy()
        diff, step = self.problem.differential, s.x_od[:2] - p_prev[:2]
        step = step if diff is None else diff.within_reach(step)
        x_init[L.base_xy] += step
        x_init[L.p_WO][:2] += step
        x_init = np.clip(x_init, s.lower, s.upper)
        return x_init if diff is None else diff.joint1_turned_back(s, x_init, x_prev)

    def _run_snopt(self, s: SolveData, x_init: np.ndarray, budget: int) -> tuple[int, np.ndarray]:
        """SNOPT from x_init for `budget` major iterations: its INFO and its last iterate x (nx,)."""
        prog, v = self.problem.program(s)
        result = SnoptSolver().Solve(prog, x_init - s.origin, _snopt_options(budget, self.params.snopt_step_limit))
        return int(result.get_solver_details().info), result.GetSolution(v) + s.origin

    def _restore_grasp(self, s: SolveData, x: np.ndarray) -> np.ndarray:
        """Up to `GRASP_PROJECTION_STEPS` minimum-norm Gauss-Newton steps onto the grasp constraints (13b, 13c)
        and differential bases' lateral bands from the budget's last iterate: it may stop before feasibility."""
        for _ in range(GRASP_PROJECTION_STEPS):
            if not np.all(np.isfinite(x)):
                break
            e = self.problem.evaluate(s, x, collision=False)
            J, res = e["J_res"], e["res"]
            if s.lateral is not None:
                J, res = self.problem.differential.with_lateral_rows(s, x, J, res)
            if np.abs(res).max() < 1e-6:
                break
            x = np.clip(x - J.T @ np.linalg.solve(J @ J.T + 1e-9 * np.eye(len(J)), res), s.lower, s.upper)
        return x

    def _accepted(self, s: SolveData, t_k: float, x_sol: np.ndarray, x_prev: np.ndarray, q_prev: np.ndarray,
                  p_prev: np.ndarray, info: int, budget: int) -> IKRecord:
        """The record of x_sol, or of x_prev with `success=False` and the reason when x_sol is refused."""
        evaluations = s.evaluations
        record = self._record(s, t_k, x_sol, info, budget, evaluations)
        reason = _refusal(self.problem, s, record, x_sol, q_prev)
        prev_error = float(np.linalg.norm(p_prev - s.x_od))
        if not reason and record.object_error > self.params.object_error_tolerance:
            if record.object_error < prev_error:
                # The best feasible iterate, flagged: behind a moving target, a fixed budget
                # catches up over several updates instead of holding still for ever.
                record.success = False
                record.reason = f"object target not reached ({record.object_error:.3f} m); nearer than before, kept"
            else:
                reason = f"object target not reached ({record.object_error:.3f} m)"
        if reason:
            record = self._record(s, t_k, x_prev, info, budget, evaluations)
            record.success, record.reason = False, reason
        return record

    def _record(self, s: SolveData, t_k: float, x: np.ndarray, info: int, budget: int, evaluations: int) -> IKRecord:
        """Evaluate every reported quantity at x (double values)."""
        L = self.layout
        x = np.where(np.isfinite(x), x, 0.0)
        e = self.problem.evaluate(s, x, collision=False)
        q = e["q"]
        err_p, err_R, err_o = self.problem.pose_errors(q, x, s.x_od)
        c_posture = float(self.problem.posture.Eval((x - s.origin)[L.posture])[0])
        cost_obstacle, cost_self, min_obstacle, min_self = self.routes["analytic"].values(q)
        return IKRecord(
            t=float(t_k),
            q_des=x[L.robots].copy(),
            p_WO=x[L.p_WO].copy(),
            rpy_WO=x[L.rpy_WO].copy(),
            cost_posture=c_posture,
            cost_object=float(e["c_obj"]),
            cost_collision=cost_obstacle if s.obstacles else 0.0,
            cost_self=cost_self if s.self_pairs else 0.0,
            collision_active=s.obstacles,
            min_distance=min_obstacle,
            min_self_distance=min_self,
            object_error=err_o,
            grasp_error_p=err_p,
            grasp_error_R=err_R,
            solver_info=info,
            iterations=budget if info == SNOPT_INFO_ITERATION_LIMIT else -1,
            evaluations=evaluations,
            wall_time=0.0,
            success=True,
        )

    def collision_terms(self, x: np.ndarray, route: Route, obstacles: bool = True, self_pairs: bool = True):
        """The collision terms (`DistanceTerms`) at decision vector x by one route: for comparisons."""
        q, dq_dx = self.layout.plant_positions(np.asarray(x, float))
        return self.routes[route].evaluate(q, dq_dx, obstacles, self_pairs)

    def plant_positions(self, record: IKRecord) -> np.ndarray:
        """Positions of a team plant built from the same scenario (robots and object) for a record."""
        return self.layout.plant_positions(self.layout.join(record.q_des, record.p_WO, record.rpy_WO))[0]

    def x_of(self, q_robots: np.ndarray) -> np.ndarray:
        """Decision vector for robot coordinates q (sum of n_q,), the object pose implied by the hands."""
        return self.layout.join(q_robots, *self.object_pose_of(q_robots))


def _yaw_reference(diff: DifferentialBases | None, yaw_ref: np.ndarray, yaw_prev: np.ndarray, q_prev: np.ndarray,
                   b_ref: np.ndarray) -> np.ndarray:
    """Any footprint source's yaw reference (N,) rad on the branch nearest the previous yaw yaw_prev (a differential
    base's heading either way along it: it drives backwards too), a differential base's `DifferentialBases.steered`
    back onto the plan's b_ref (N, 2) m from the previous target q_prev, and `DifferentialBases.unwound` where the
    turn would wind its arm's joint 1 up to its limit."""
    if diff is None:
        return yaw_prev + _wrap(yaw_ref - yaw_prev)
    return diff.unwound(yaw_prev + _wrap_half(diff.steered(yaw_ref, q_prev, b_ref) - yaw_prev), q_prev)


def _wrap(a: np.ndarray) -> np.ndarray:
    return (a + np.pi) % (2 * np.pi) - np.pi


def _wrap_half(a: np.ndarray) -> np.ndarray:
    """a (rad) modulo pi, in [-pi/2, pi/2): the nearest branch of a heading's line."""
    return (a + np.pi / 2) % np.pi - np.pi / 2


# ----------------------------------------------------------------- references
def straight_references(
    scenario: Scenario,
    x_end: float,
    speed: float | None = None,
    passage_x: tuple[float, float] = (-0.5, 0.5),
    passage_half_width: float = 0.8,
    clearance: float = 0.12,
    ramp: float = 0.8,
) -> PlanSamples:
    """A hand-made stand-in for stages 2-3 at the IK update times: the nominal formation carried along
    a straight line y = const from the object's start to x_end, squeezed in y while any base is near
    the passage [passage_x] x [-w, w] (quick.yaml's defaults).

    The bases' |y| offsets are limited to w - r - clearance (r: the IK's base sphere radius);
    each base faces the object.
    """
    s = scenario
    speed = speed or s.task.max_object_speed
    dt = 1.0 / s.ik.rate_hz
    p0 = np.array(s.object.start, float)
    n_steps = int(math.ceil(abs(x_end - p0[0]) / (speed * dt)))
    xs = np.linspace(p0[0], x_end, n_steps + 1)
    off = formation.nominal_base_offsets_O(s) @ formation.R_WO_yaw(math.radians(s.object.yaw_deg)).T
    y_lim = passage_half_width - base_sphere_radius(s) - clearance
    scale_min = min(1.0, y_lim / max(np.abs(off[:, 1]).max(), 1e-9))
    reach = s.team.formation_radius + s.team.base.radius
    t = np.arange(n_steps + 1) * dt
    x_od = np.stack([xs, np.full_like(xs, p0[1]), np.full_like(xs, p0[2])], axis=1)
    b_ref = np.zeros((len(xs), s.team.n_robots, 2))
    yaw_ref = np.zeros((len(xs), s.team.n_robots))
    for k, x in enumerate(xs):
        gap = max(passage_x[0] - reach - x, x - passage_x[1] - reach, 0.0)
        blend = 0.5 * (1 + math.cos(math.pi * min(gap / ramp, 1.0)))  # 1 at the passage, 0 beyond the ramp
        o = off.copy()
        o[:, 1] *= 1.0 - blend * (1.0 - scale_min)
        b_ref[k] = x_od[k, :2] + o
        yaw_ref[k] = np.arctan2(-o[:, 1], -o[:, 0])
    return PlanSamples(t, x_od, b_ref, yaw_ref)


def run_references(ik: OnlineIK, refs: PlanSamples, q_start: np.ndarray | None = None, **solve_kw) -> list[IKRecord]:
    """Solve at every sample of a plan (x_od, b_ref, yaw_ref), each solve warm-started from the previous target."""
    q = ik.q_initial.copy() if q_start is None else q_start
    records = []
    for k in range(len(refs.t)):
        rec = ik.solve(refs.t[k], refs.p_WO[k], refs.b[k], refs.yaw[k], q, b_ref_prev=refs.b[max(k - 1, 0)],
                       **solve_kw)
        records.append(rec)
        q = rec.q_des
    return records
