"""`mmtrack plan`: the offline stages for the object (MAPS^2, then smoothing), written atomically.

`plan_object(scenario)` returns a `PlanResult` whose `object_trajectory` (a Drake
PiecewisePolynomial, 3x1 values p_WO in m, world frame, t from 0 to the task horizon in s) is what
the footprint planner consumes. `plan_offline(scenario)` runs both offline stages (object, then
footprints) into an `OfflinePlan`, whose `samples()` are what the online IK reads.

Footprint-aware re-planning (`plan_offline`): MAPS^2 chooses the object's path without the
team's footprint, so it may pass where the bases cannot (eq_passage:opt infeasible near obstacle
O over [t1, t2]). The object's trajectory is first adjusted there (`footprint.replan_strategies`,
`mmtrack.planning.replan`: shifted across the passage, a pause before it, the passage slower; phi checked
on each, each strategy once per passage, in the order the failure asks, recorded in `replans` with its
strategy, the passage and what failed). Then it is planned again for a stronger task,
phi & G[t1 - pad, t2 + pad](clearance_O >= c + `footprint.replan_clearance_step`), c the failed
path's least clearance from O over that window (pad: the time the object takes to travel the
formation's diameter), and the same for the obstacles it passes as closely there (the other side
of a gap), so that it passes farther away (through the middle of a passage, or round the other
side); at most `footprint.max_replans` times, each recorded in `replans`. Before it, the footprint
planner tries `footprint.fallback_formulation` on the same path, and a re-plan follows the fallback's
failure (so the default re-plans as the paper's formulation alone would). All of it within
`footprint.time_budget_s` (the process's CPU time, checked between attempts, MAPS^2 iterations of a re-plan, and the
footprint planner's march steps and windows, and SNOPT's time limit in a window): past it, the error
names the passage (the obstacle pair, its width), the times and what was tried. The robustness reported
is always the scenario's own phi's. A first plan whose smoothing violates phi is planned again with the
next seed (the same budget, recorded the same way).
`run_plan(scenario, out_dir, force)` writes into a temporary directory beside `out_dir` and renames
it into place only when everything succeeded, so an error never leaves a half-written result.
"""
from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Callable

import numpy as np
from pydrake.trajectories import PiecewisePolynomial

from mmtrack.config.scenario import Obstacle, Scenario
from mmtrack.core.atomic import atomic_dir, check_free
from mmtrack.core.geometry import closest_points, gap_crossings
from mmtrack.planning.footprint import (
    FootprintInfeasible,
    FootprintPlan,
    FootprintTimeout,
    footprint_summary,
    plan_footprints,
    write_base_trajectories_csv,
)
from mmtrack.planning.footprint.checks import time_span
from mmtrack.planning.maps2 import Maps2Error, Maps2Result, plan_maps2
from mmtrack.planning.passages import width_needed
from mmtrack.planning.references import PlanSamples
from mmtrack.planning.replan import STRATEGIES, adjust, approach_pad, strategy_order
from mmtrack.planning.smoothing import (
    Smoothed,
    SmoothingError,
    largest_safe_sigma,
    sample_trajectory,
    smooth_samples,
    smoothed_robustness,
)
from mmtrack.task.parser import parse_formula
from mmtrack.task.spec import task_formula
from mmtrack.task.stl import Always, And, DenseRobustness, Formula, dense_robustness

CSV_RATE_HZ = 10.0  # Hz, the rate of object_trajectory.csv (the IK rate of the paper)
_TOUCHING = 1e-6  # m: two footprints this close touch (the pieces of one wall), no passage between them


@dataclass(frozen=True)
class PlanResult:
    """The object's plan: MAPS^2 samples, every smoothing stage, phi's robustness on the result."""

    scenario: Scenario
    phi: Formula
    seed: int
    maps2: Maps2Result
    smoothed: Smoothed
    robustness: DenseRobustness  # phi on the smoothed (cubic Hermite) trajectory

    @property
    def object_trajectory(self) -> PiecewisePolynomial:
        """p_WO(t): 3x1, t in [0, task horizon] (s)."""
        return self.smoothed.p_WO

    def summary(self) -> dict:
        """The plan's key figures (what plan_summary.json holds)."""
        traj = self.object_trajectory
        t = np.arange(traj.start_time(), traj.end_time(), self.robustness.dt)
        speed = np.linalg.norm(np.asarray(traj.MakeDerivative().vector_values(t)), axis=0)
        return {
            "scenario": self.scenario.name,
            "seed": self.seed,
            "stl_robustness_plan": self.robustness.value,
            "stl_robustness_plan_dt_s": self.robustness.dt,
            "stl_robustness_conjuncts": dict(self.robustness.conjuncts),
            "stl_robustness_maps2": self.maps2.robustness.value,
            "maps2_time_s": self.maps2.time_s,
            "maps2_iterations": self.maps2.iterations,
            "maps2_samples": int(len(self.maps2.times)),
            "smoothing_sigma": self.smoothed.sigma,
            "smoothing_dt_s": self.smoothed.dt,
            "min_clearance_m": float(self.scenario.clearance(sample_trajectory(traj, t)).min()),
            "max_object_speed_m_s": float(speed.max()),
            "horizon_s": float(traj.end_time()),
        }


def plan_object(scenario: Scenario, seed: int | None = None, target: Formula | None = None,
                deadline: float | None = None) -> PlanResult:
    """MAPS^2 then smoothing for the scenario's task, or MAPS^2 for a stronger `target` (phi & ...);
    every robustness reported is phi's. Raises Maps2Error (also where MAPS^2 is still short of phi past
    `deadline`, process CPU time s) or SmoothingError (one line)."""
    seed = scenario.seed if seed is None else seed
    phi = task_formula(scenario)
    result = plan_maps2(phi if target is None else target, scenario, seed, deadline)
    if target is not None:
        result = replace(result, robustness=dense_robustness(phi, result.p_WO, 0.0, scenario.task.horizon,
                                                             scenario.maps2.robustness_dt))
    times, positions = maps2_samples_to_horizon(result, scenario.task.horizon)
    p = scenario.smoothing
    smoothed = smooth_samples(times, positions, p.dt, p.sigma, p.max_sample_gap)
    rob = smoothed_robustness(phi, smoothed, p.robustness_dt)
    if rob.value <= 0.0:
        safe = largest_safe_sigma(phi, times, positions, p.dt, p.sigma, p.max_sample_gap, p.robustness_dt)
        offer = (f"the largest sigma keeping phi satisfied is {safe:.3g}" if safe
                 else "no sigma >= 0.5 keeps phi satisfied")
        raise SmoothingError(
            f"smoothing.sigma: sigma = {p.sigma:g} makes the smoothed trajectory violate phi "
            f"({rob.describe_failing()}); {offer}"
        )
    return PlanResult(scenario, phi, seed, result, smoothed, rob)


def maps2_samples_to_horizon(result: Maps2Result, horizon: float) -> tuple[np.ndarray, np.ndarray]:
    """The samples with the final hold made explicit: a last sample at the horizon (s) if needed."""
    if result.times[-1] < horizon:
        return np.append(result.times, horizon), np.vstack([result.positions, result.positions[-1]])
    return result.times, result.positions


def write_plan_files(plan: OfflinePlan, directory: Path) -> None:
    """object_trajectory.csv (10 Hz), maps2_samples.csv, base_trajectories.csv and
    plan_summary.json into `directory`."""
    result = plan.object
    traj = result.object_trajectory
    t = np.arange(0, int(np.floor(traj.end_time() * CSV_RATE_HZ + 1e-9)) + 1) / CSV_RATE_HZ
    np.savetxt(directory / "object_trajectory.csv", np.column_stack([t, sample_trajectory(traj, t)]),
               delimiter=",", header="t,x,y,z", comments="", fmt="%.6f")
    m = result.maps2
    np.savetxt(directory / "maps2_samples.csv",
               np.column_stack([m.times, m.positions, m.inserted_at, m.forced.astype(int)]),
               delimiter=",", header="t,x,y,z,iteration,forced", comments="",
               fmt=["%.6f"] * 4 + ["%d", "%d"])
    write_base_trajectories_csv(plan.footprint, directory / "base_trajectories.csv")
    (directory / "plan_summary.json").write_text(json.dumps(plan.summary(), indent=2) + "\n")


def run_plan(scenario: Scenario, out_dir: Path, force: bool, seed: int | None = None,
             progress: Callable[[str], None] | None = None) -> dict:
    """Plan the object and the bases; write DIR/{object_trajectory.csv, maps2_samples.csv,
    base_trajectories.csv, plan_summary.json}; `progress` gets a line per re-plan of the object."""
    check_free(out_dir, force)
    plan = plan_offline(scenario, seed, progress)
    with atomic_dir(out_dir, "replace" if force else "error") as tmp:
        write_plan_files(plan, tmp)
    return plan.summary()


@dataclass(frozen=True)
class OfflinePlan:
    """Both offline stages: the object's plan (MAPS^2 + smoothing) and the footprint plan, and the
    re-plans of the object it took (see the module docstring)."""

    object: PlanResult
    footprint: FootprintPlan
    replans: tuple[dict, ...] = ()

    def summary(self) -> dict:
        return self.object.summary() | footprint_summary(self.footprint) | {"replans": list(self.replans)}

    def samples(self, dt: float = 0.1) -> PlanSamples:
        """x_od(t) and the bases' b_des(t), yaw_des(t) on a grid of `dt` s over the horizon. A unicycle plan's
        yaw_des is its mid-step headings (each step's direction of motion, at the step's middle) interpolated:
        its knots' headings may zig-zag about them (the unicycle row constrains only their mean)."""
        traj = self.object.object_trajectory
        n = int(np.floor((traj.end_time() - traj.start_time()) / dt + 1e-9))
        t = np.append(traj.start_time() + dt * np.arange(n + 1), traj.end_time())
        t = t[np.concatenate([[True], np.diff(t) > 1e-9])]
        fp = self.footprint
        N = fp.b.shape[1]
        b = np.stack([np.stack([np.interp(t, fp.times, fp.b[:, i, j]) for j in range(2)], -1) for i in range(N)], 1)
        yaw_u, times = np.unwrap(fp.yaw, axis=0), fp.times
        if not fp.holonomic:
            yaw_u, times = 0.5 * (yaw_u[1:] + yaw_u[:-1]), 0.5 * (times[1:] + times[:-1])
        yaw = np.stack([np.interp(t, times, yaw_u[:, i]) for i in range(N)], 1)
        return PlanSamples(t, sample_trajectory(traj, t), b, yaw)


def clearance_task(scenario: Scenario, obstacle: str, t0: float, t1: float, clearance: float) -> Formula:
    """G[t0, t1](clearance from `obstacle` >= clearance (m)): the object centre's signed distance to that
    obstacle alone (`Obstacle.signed_distance`)."""
    obs = next(o for o in scenario.obstacles if o.name == obstacle)
    mu = parse_formula(f"clearance >= {clearance:.6g}", clearance=obs.signed_distance)
    return Always(t0, t1, replace(mu, text=f"clearance({obstacle}) >= {clearance:.3g}"))


def _strengthened(scenario: Scenario, plan: PlanResult, target: Formula,
                  e: FootprintInfeasible) -> tuple[Formula, list[str]]:
    """`target` & clearance_tasks over each obstacle span of `e` (padded): for its obstacle and for
    every other one the failed path passes as closely there (the other side of a gap: more clearance
    from one side alone would only push the object to the other), each asking
    `replan_clearance_step` (m) more than the failed path's least clearance from it over the window."""
    pad = approach_pad(scenario)
    step = scenario.footprint.replan_clearance_step
    traj = plan.object_trajectory
    parts, changes = [target], []
    for name, t1, t2 in e.spans:
        a, b = max(0.0, t1 - pad), min(scenario.task.horizon, t2 + pad)
        p = sample_trajectory(traj, np.linspace(a, b, 101))
        c = {o.name: float(o.signed_distance(p).min()) for o in scenario.obstacles}
        for other in sorted(n for n in c if c[n] <= c[name] + step):
            task = clearance_task(scenario, other, round(a, 1), round(b, 1), c[other] + step)
            if str(task) not in changes:
                parts.append(task)
                changes.append(str(task))
    return And(tuple(parts)), changes


def plan_offline(scenario: Scenario, seed: int | None = None,
                 progress: Callable[[str], None] | None = None) -> OfflinePlan:
    """MAPS^2 and smoothing, then the footprint planner along the smoothed object trajectory; where
    that is infeasible near obstacles, the object's trajectory adjusted at the passage
    (`footprint.replan_strategies`, `mmtrack.planning.replan`), then re-planned (module docstring); where
    MAPS^2 finds no trajectory for the stronger task, or the smoothing of the first plan violates phi (a
    witness instant cut off at a sharp turn), it tries the next seed. Each object plan after the first
    but the adjustments counts against `footprint.max_replans`, and all of them against
    `footprint.time_budget_s` (checked between attempts and between the footprint planner's windows); then
    raises the last FootprintInfeasible (obstacle(s), times; past the budget, the passage and what was
    tried) or SmoothingError. `progress` gets a line per re-plan."""
    seed = scenario.seed if seed is None else seed
    started = time.process_time()
    deadline = started + scenario.footprint.time_budget_s
    replans: list[dict] = []
    result, seed = _first_object_plan(scenario, seed, replans)
    target: Formula = result.phi
    tried: set[tuple] = set()
    while True:
        try:
            return OfflinePlan(result, plan_footprints(scenario, result.object_trajectory, deadline), tuple(replans))
        except FootprintTimeout as e:
            raise _out_of_time(scenario, result, e, replans, started) from None
        except FootprintInfeasible as e:
            if not e.spans:
                raise _after(scenario, result, e, replans) from None
            adjusted = _informed(scenario, result, e, replans, tried, progress)
            if adjusted is not None:
                result = adjusted
                continue
            if _counted(replans) >= scenario.footprint.max_replans:
                raise _after(scenario, result, e, replans) from None
            result, seed, target = _replanned(scenario, result, e, _strengthened(scenario, result, target, e),
                                              seed, replans, (started, deadline), progress)


def _replanned(scenario: Scenario, result: PlanResult, failure: FootprintInfeasible, task: tuple[Formula, list[str]],
               seed: int, replans: list[dict], clock: tuple[float, float], progress: Callable[[str], None] | None
               ) -> tuple[PlanResult, int, Formula]:
    """The object planned again by MAPS^2 for `task` (the stronger formula, its changes in words) after
    `failure` on `result`; where MAPS^2 fails, with the next seed: the plan, its seed and the formula.
    Raises `_after` once `footprint.max_replans` is spent, `_out_of_time` past the deadline
    (`clock`: the start and the deadline, process CPU time s)."""
    target, change = task
    while True:
        if time.process_time() > clock[1]:
            raise _out_of_time(scenario, result, failure, replans, clock[0])
        replans.append({"strategy": "clearance", "passage": passage_at(scenario, result, failure),
                        "obstacles": list(failure.obstacles), "times_s": list(failure.times),
                        "reason": str(failure), "change": change, "seed": seed})
        try:
            plan = plan_object(scenario, seed, target, clock[1])
            replans[-1]["stl_robustness_plan"] = plan.robustness.value
            _report(progress, replans)
            return plan, seed, target
        except (Maps2Error, SmoothingError) as m:
            replans[-1]["object_plan"] = f"failed: {m}"
            _report(progress, replans)
            if _counted(replans) >= scenario.footprint.max_replans:
                raise _after(scenario, result, failure, replans) from None
            seed += 1
            change = [f"the same task with seed {seed}"]


def _informed(scenario: Scenario, result: PlanResult, e: FootprintInfeasible, replans: list[dict], tried: set[tuple],
              progress: Callable[[str], None] | None) -> PlanResult | None:
    """`result` adjusted at the passage where `e` failed by the first of `strategy_order` not yet tried
    there (`tried`: (passage, strategy), updated) that keeps phi; appended to `replans`. None where none is
    left (or `e` was found before solving: no adjustment opens a closed passage)."""
    if e.a_priori:
        return None
    key = tuple(sorted(passage_pair(scenario, result, e)))
    for strategy in strategy_order(e, scenario.footprint.replan_strategies):
        if (key, strategy) in tried:
            continue
        tried.add((key, strategy))
        adjusted = adjust(strategy, scenario, result.phi, result.smoothed, result.robustness.value, e)
        if adjusted is None:
            continue
        replans.append({"strategy": strategy, "passage": passage_at(scenario, result, e),
                        "obstacles": list(e.obstacles), "times_s": list(e.times), "reason": str(e),
                        "change": [adjusted.change], "seed": result.seed,
                        "stl_robustness_plan": adjusted.robustness.value})
        _report(progress, replans)
        return replace(result, smoothed=adjusted.smoothed, robustness=adjusted.robustness)
    return None


def _counted(replans: list[dict]) -> int:
    """The re-plans that count against `footprint.max_replans`: all but the adjustments (`STRATEGIES`)."""
    return sum(r["strategy"] not in STRATEGIES for r in replans)


def _report(progress: Callable[[str], None] | None, replans: list[dict]) -> None:
    """The last re-plan in a line, to `progress`."""
    if progress is not None:
        r = replans[-1]
        outcome = r.get("object_plan", f"phi robustness {r.get('stl_robustness_plan', float('nan')):.3f}")
        progress(f"re-plan {len(replans)} ({r['strategy']}"
                 + (f", {r['passage']}" if r.get("passage") else "") + f"): {' & '.join(r['change'])}: {outcome}")


def _first_object_plan(scenario: Scenario, seed: int, replans: list[dict]) -> tuple[PlanResult, int]:
    """The object's first plan and its seed: where its smoothing violates phi, the next seed, each
    appended to `replans` (at most `footprint.max_replans`; then raises the SmoothingError)."""
    while True:
        try:
            return plan_object(scenario, seed), seed
        except SmoothingError as m:
            if len(replans) >= scenario.footprint.max_replans:
                raise
            replans.append({"strategy": "seed", "obstacles": [], "times_s": [], "reason": str(m),
                            "change": [f"the same task with seed {seed + 1}"], "seed": seed})
            seed += 1


def _after(scenario: Scenario, plan: PlanResult, e: FootprintInfeasible, replans: list[dict]) -> FootprintInfeasible:
    """e once `footprint.max_replans` is spent, on the object plan `plan`: its reason with the passage, what
    was tried and how many re-plans of the object, which it carries."""
    if not replans:
        return e
    return FootprintInfeasible(e.field, f"{e.reason}; the bases did not pass {passage_at(scenario, plan, e)}; tried "
                               f"{_tried(scenario, replans)} (after {len(replans)} re-plans of the object)",
                               e.obstacles, e.times, e.spans, tuple(replans))


def passage_pair(scenario: Scenario, plan: PlanResult, e: FootprintInfeasible) -> tuple[str, ...]:
    """The obstacles of the passage where `e` failed: its first obstacle and the one the object on `plan`
    passes as closely over that span (the other side of the gap), if any; an obstacle touching the first
    (another piece of the same wall) leaves no gap between them and is not one."""
    name, t1, t2 = e.spans[0]
    failed = next(o for o in scenario.obstacles if o.name == name)
    others = [o for o in scenario.obstacles if o.name != name
              and np.linalg.norm(np.subtract(*closest_points(failed.footprint, o.footprint))) > _TOUCHING]
    if not others:
        return (name,)
    p = sample_trajectory(plan.object_trajectory, np.linspace(t1, t2, 101))
    return name, min(others, key=lambda o: float(o.signed_distance(p).min())).name


def passage_at(scenario: Scenario, plan: PlanResult, e: FootprintInfeasible) -> str:
    """Where `e` failed, in words: the passage of `passage_pair`, their footprints' distance (m), and the
    times (s) the object on `plan` is within the formation radius of the gap (else `e`'s span)."""
    if not e.spans:
        return f"at {time_span(np.array(e.times))}" if e.times else "before any obstacle"
    pair = passage_pair(scenario, plan, e)
    _, t1, t2 = e.spans[0]
    if len(pair) == 1:
        return f"beside {pair[0]!r} at {time_span(np.array([t1, t2]))}"
    obstacle, other = (next(o for o in scenario.obstacles if o.name == n) for n in sorted(pair))  # either side failing
    return _gap_words(scenario, plan, obstacle, other, (t1, t2))


def _gap_words(scenario: Scenario, plan: PlanResult, obstacle: Obstacle, other: Obstacle,
               span: tuple[float, float]) -> str:
    """The passage between two obstacles in words: their footprints' distance (m), the width the team needs
    there, and the times (s) the object on `plan` is within the formation radius of the gap (else `span`)."""
    qa, qb = closest_points(obstacle.footprint, other.footprint)
    traj = plan.object_trajectory
    t = np.arange(traj.start_time(), traj.end_time(), 0.1)
    xy = sample_trajectory(traj, t)[:, :2]
    s = np.clip((xy - qa) @ (qb - qa) / max(float((qb - qa) @ (qb - qa)), 1e-12), 0.0, 1.0)
    near = t[np.linalg.norm(xy - (qa + s[:, None] * (qb - qa)), axis=1) <= scenario.team.formation_radius]
    when = time_span(near if near.size else np.array(span))
    return (f"the passage between {obstacle.name!r} and {other.name!r} ({np.linalg.norm(qb - qa):.2f} m wide; "
            f"{width_needed(scenario, obstacle, other)}) at {when}")


def narrowest_gap(scenario: Scenario, plan: PlanResult) -> str | None:
    """The narrowest gap between two obstacles that the object on `plan` crosses, in words (`_gap_words`);
    None where it crosses none."""
    traj = plan.object_trajectory
    t = np.arange(traj.start_time(), traj.end_time(), 0.1)
    crossings = gap_crossings([o.footprint for o in scenario.obstacles], sample_trajectory(traj, t)[:, :2], t,
                              math.inf)
    if not crossings:
        return None
    c = min(crossings, key=lambda c: c.width)
    return _gap_words(scenario, plan, scenario.obstacles[c.i], scenario.obstacles[c.j], (c.time_s, c.time_s))


def _tried(scenario: Scenario, replans: list[dict]) -> str:
    """What was tried, in words: the formulations, on how many object plans, and each re-plan's change."""
    prm = scenario.footprint
    formulations = [prm.formulation] + ([prm.fallback_formulation]
                                        if prm.fallback_formulation not in ("none", prm.formulation) else [])
    planned = 1 + sum("stl_robustness_plan" in r for r in replans)
    changes = "; ".join(" & ".join(r["change"]) + (" (MAPS^2 failed)" if "object_plan" in r else "") for r in replans)
    return f"formulations {', '.join(formulations)} on {planned} object plan(s)" + (
        f", re-plans: {changes}" if changes else "")


def _out_of_time(scenario: Scenario, plan: PlanResult, e: FootprintInfeasible, replans: list[dict],
                 started: float) -> FootprintInfeasible:
    """The error once `footprint.time_budget_s` is spent: the passage of the last failure `e` on the object
    plan `plan`, the CPU time spent (process time `started`, s) and what was tried."""
    spent = time.process_time() - started
    if isinstance(e, FootprintTimeout) and not e.failed:
        near = f" near {', '.join(map(repr, e.obstacles))}" if e.obstacles else ""
        where = f"it ran out solving the bases at {time_span(np.array(e.times))}{near}, before any formulation failed"
        gap = narrowest_gap(scenario, plan)
        where += f"; the narrowest gap on the object's path is {gap}" if gap else ""
    else:
        where = f"the bases did not pass {passage_at(scenario, plan, e)}"
    return FootprintInfeasible(
        "footprint.time_budget_s", f"no footprint plan within {scenario.footprint.time_budget_s:g} s of CPU time "
        f"({spent:.0f} s spent): {where}; tried {_tried(scenario, replans)}",
        e.obstacles, e.times, e.spans, tuple(replans))
