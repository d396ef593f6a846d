"""The footprint planner: eq. (12) `eq_passage:opt` along p_WO, from the checks to the report.

`plan_footprints` checks what needs no solver (`checks`), warm-starts (`warm_start`: the nominal
formation carried along p_WO, marched for the reach band), solves the windows (`solve`), names the
obstacles and times where it fails (`violations.diagnose`) and reports the plan's constraint
satisfaction from its arrays; where a base segment between two knots cuts an obstacle it plans again
on more knots; where the formulation has no solution it tries `footprint.fallback_formulation`.
"""
from __future__ import annotations

import math
import time
from dataclasses import replace

import numpy as np
from pydrake.trajectories import PiecewisePolynomial

from mmtrack.config.scenario import Scenario
from mmtrack.core.geometry import signed_distance_polygon
from mmtrack.planning.footprint.checks import check_a_priori
from mmtrack.planning.footprint.errors import FootprintInfeasible, FootprintTimeout
from mmtrack.planning.footprint.problem import Problem, build_problem
from mmtrack.planning.footprint.result import FootprintPlan, FootprintReport
from mmtrack.planning.footprint.solve import Solution, solve
from mmtrack.planning.footprint.unicycle import motion_headings, path_headings, unicycle_residual
from mmtrack.planning.footprint.violations import diagnose, timed_out_after
from mmtrack.planning.footprint.warm_start import carried_formation, march

# Knots of the second plan where the first one's segments cut an obstacle, as a multiple of the first's
# (its report says 'knots doubled'): halving the steps cuts the chords' depth about four times.
_KNOT_FACTOR = 2
# Points per segment (first-order hold between two knots) at which the true clearance is measured.
_CHORD_SAMPLES = 8


def plan_footprints(scenario: Scenario, p_WO: PiecewisePolynomial, deadline: float | None = None) -> FootprintPlan:
    """Solve eq_passage:opt along p_WO (3x1, m, world frame); raises FootprintInfeasible with obstacle and times.

    Free-space steps (no obstacle within reach, warm start feasible) keep the nominal formation,
    which is optimal there (zero cost, no active constraint); every other run of steps is solved
    by SNOPT with the neighbouring steps fixed. Unicycle bases are solved as one problem.
    The `reach` formulation (holonomic bases) is warm-started by the march
    (`mmtrack.planning.footprint.warm_start.march`). Where `footprint.formulation` has no solution
    (unless found before solving, which holds for every formulation), `footprint.fallback_formulation`
    is tried on the same p_WO; the plan names the one that produced it (`formulation`, `fallback_reason`).
    Past `deadline` (process CPU time, s) it stops between SNOPT windows (FootprintTimeout; spent in the
    fallback, it names where the first formulation failed).
    """
    t_start = time.perf_counter()
    fallback = scenario.footprint.fallback_formulation
    try:
        plan = _plan_refined(scenario, p_WO, deadline)
    except FootprintTimeout:
        raise
    except FootprintInfeasible as e:
        if e.a_priori or fallback in ("none", scenario.footprint.formulation):
            raise
        other = replace(scenario, footprint=replace(scenario.footprint, formulation=fallback))
        try:
            plan = replace(_plan_refined(other, p_WO, deadline), fallback_reason=str(e))
        except FootprintTimeout as f:
            raise timed_out_after(e, f) from None
        except FootprintInfeasible as f:  # the fallback's obstacles and times, for the object's re-plan
            raise FootprintInfeasible(f.field, f"{e.reason}; formulation {fallback}: {f.reason}", f.obstacles,
                                      f.times, f.spans, kind=f.kind) from None
    return replace(plan, report=replace(plan.report, total_time_s=time.perf_counter() - t_start))


def _plan_refined(scenario: Scenario, p_WO: PiecewisePolynomial, deadline: float | None) -> FootprintPlan:
    """`plan_on_knots` on `footprint.n_steps`, and once more on `_KNOT_FACTOR` times the knots where a base
    segment between two knots cuts an obstacle's polygon deeper than `obstacle_margin` (halving the steps
    cuts the chords' depth about four times; the report says so)."""
    plan = plan_on_knots(scenario, p_WO, scenario.footprint.n_steps, deadline)
    cut = plan.report.min_true_clearance_m
    if cut < -scenario.footprint.obstacle_margin:
        plan = plan_on_knots(scenario, p_WO, _KNOT_FACTOR * scenario.footprint.n_steps, deadline)
        status = f"knots doubled (segments cut an obstacle by {-cut:.3f} m): {plan.report.solver_status}"
        plan = replace(plan, report=replace(plan.report, solver_status=status))
    return plan


def plan_on_knots(scenario: Scenario, p_WO: PiecewisePolynomial, n_steps: int,
                  deadline: float | None = None) -> FootprintPlan:
    """`plan_footprints` on `n_steps` steps K in `footprint.formulation` alone, without the second plan on
    more knots."""
    t_start = time.perf_counter()
    pr = build_problem(scenario, p_WO, n_steps)
    check_a_priori(pr)
    b_warm, th = carried_formation(pr), motion_headings(pr)
    if pr.params.formulation == "reach" and pr.params.holonomic:
        b_warm = march(pr, b_warm, deadline)
    if not pr.params.holonomic:
        b_warm, th = unicycle_warm_start(scenario, p_WO, pr, deadline)
    sol = solve(pr, b_warm, th, deadline)
    if not sol.feasible:
        raise diagnose(pr, sol.b, sol.th, sol.failed or sol.status)
    yaw = facing_yaw(pr, sol.b) if sol.th is None else sol.th
    return FootprintPlan(pr.t, sol.b, yaw, sol.th is None, pr.ses, _report(pr, sol, t_start), pr.params.formulation)


def unicycle_warm_start(scenario: Scenario, p_WO: PiecewisePolynomial, pr: Problem,
                        deadline: float | None) -> tuple[np.ndarray, np.ndarray]:
    """Unicycles' warm start (b (K+1, N, 2) m, theta (K+1, N) rad): the holonomic plan of the same problem
    with the headings of its paths (`unicycle.path_headings`), which SNOPT finishes in a fraction of the
    time it takes from the carried formation (quick.yaml: 0.6 s against 1.6 s; benchmarks/footprint_scaling.py);
    the carried formation with the object's headings where the holonomic problem has no plan."""
    team = replace(scenario.team, base=replace(scenario.team.base, drive="holonomic"))
    holo = replace(scenario, team=team, footprint=replace(scenario.footprint, holonomic=True))
    pr_h = build_problem(holo, p_WO, pr.K)
    b = carried_formation(pr_h)
    if pr_h.params.formulation == "reach":
        b = march(pr_h, b, deadline)
    sol = solve(pr_h, b, motion_headings(pr_h), deadline)
    if not sol.feasible:
        return carried_formation(pr), motion_headings(pr)
    return sol.b, path_headings(sol.b, pr.yaw_step)


def _report(pr: Problem, sol: Solution, t_start: float) -> FootprintReport:
    """The plan's constraint satisfaction from its arrays; `t_start` the planner's start (perf_counter, s)."""
    b, th = sol.b, sol.th
    F = np.stack([se.F(b) - se.rho for se in pr.ses], axis=-1) if pr.ses else np.full(b.shape[:2] + (1,), np.inf)
    d = np.linalg.norm(b[:, pr.pairs[:, 0]] - b[:, pr.pairs[:, 1]], axis=-1)
    return FootprintReport(
        min_superellipse_margin=float(F.min()),
        worst_obstacle=pr.ses[int(np.unravel_index(F.argmin(), F.shape)[2])].name if pr.ses else "",
        min_true_clearance_m=true_clearance(pr, b),
        min_base_distance_m=float(d.min()),
        max_base_step_m=float(np.abs(np.diff(b, axis=0)).max()),
        step_bound_m=pr.eta,
        max_centroid_error_m=float(np.linalg.norm(b.mean(axis=1) - pr.c, axis=1).max()),
        max_grasp_distance_m=float(np.linalg.norm(b - pr.g, axis=-1).max()),
        min_object_distance_m=float(np.linalg.norm(b - pr.p[:, None, :2], axis=-1).min()),
        max_height_error_m=float(np.abs(pr.z_ref - pr.params.kappa * d.mean(axis=1) - pr.p[:, 2]).max()),
        max_unicycle_residual_m=None if th is None else float(np.abs(unicycle_residual(b, th)).max()),
        max_yaw_step_rad=None if th is None else float(np.abs(np.diff(th, axis=0)).max()),
        cost=sol.cost,
        solver_status=f"{len(sol.windows)} windows, "
        + ("all optimal" if sol.failed is None else f"{sol.failed}, iterate feasible"),
        solve_time_s=sol.solve_time, total_time_s=time.perf_counter() - t_start,
        solves=sol.solves, n_variables=sol.n_vars, n_obstacle_rows=sol.n_obstacle_rows,
        windows=tuple(sol.windows),
    )


def facing_yaw(pr: Problem, b: np.ndarray) -> np.ndarray:
    """Holonomic yaw (K+1, N) rad: each base's x-axis towards its anchor, the object centre in a ring (the
    arm's mounting convention of `mmtrack.model.formation.nominal_base_yaws`), unwrapped in time."""
    to_obj = pr.anchors - b
    return np.unwrap(np.arctan2(to_obj[..., 1], to_obj[..., 0]), axis=0)


def true_clearance(pr: Problem, b: np.ndarray, per_step: int = _CHORD_SAMPLES) -> float:
    """min over the first-order-hold trajectories b (K+1, N, 2) of (distance base centre to polygon) - base
    radius, m (`per_step` points per segment)."""
    if not pr.ses:
        return math.inf
    s = np.linspace(0, 1, per_step, endpoint=False)
    dense = (b[:-1, None] + s[None, :, None, None] * np.diff(b, axis=0)[:, None]).reshape(-1, 2)
    dense = np.vstack([dense, b[-1]])
    return float(min(signed_distance_polygon(dense, se.polygon).min() for se in pr.ses) - pr.scenario.team.base.radius)
