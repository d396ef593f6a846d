"""The anytime loop of MAPS^2, its restarts, and `plan_maps2`.

Each iteration samples one time: the next queued one (a segment's worst violation, a violated point
task), else one drawn uniformly in [0, T]. After each insertion that leaves nothing queued, the loop
evaluates the robustness of the linear trajectory (on a grid of `robustness_dt` s), keeps the best
trajectory so far, and stops once that robustness exceeds `robustness_margin`, which phi may reach
by other instants than the chosen ones. A run that has not improved for `restart_after` iterations
starts again from the start alone (`Planner.restart`), the best trajectory kept.

The result records the instantiation re-fitted to its samples (a choice whose option fails there
takes the option most robust there), and the robustness of phi itself (not of the padded target).
"""
from __future__ import annotations

import time
from collections import deque
from dataclasses import replace

import numpy as np

from mmtrack.config.scenario import Scenario
from mmtrack.planning.maps2.planner import Planner
from mmtrack.planning.maps2.results import Maps2Error, Maps2Result
from mmtrack.task.stl import Formula, dense_robustness


def plan_maps2(phi: Formula, scenario: Scenario, seed: int | None = None,
               deadline: float | None = None) -> Maps2Result:
    """Run MAPS^2 for the object on phi in `scenario` (params `scenario.maps2`, speed limit
    `scenario.task.max_object_speed`, horizon `scenario.task.horizon`); seeded, deterministic.

    Returns the best trajectory once its robustness exceeds the margin; if the budget (the
    iterations, or the process's CPU time past `deadline`, s) ends with phi still violated,
    raises Maps2Error naming the failing conjuncts (`.best` holds the result).
    """
    planner = Planner(phi, scenario, scenario.seed if seed is None else seed)
    start = time.perf_counter()
    best, history, iterations = _search(planner, deadline)
    return _result(planner, best, history, iterations, start)


def _search(planner: Planner, deadline: float | None) -> tuple[Maps2Result, list[tuple[int, float]], int]:
    """The anytime loop: (the best snapshot, the (iteration, robustness) evaluations, iterations run);
    it stops early past `deadline` (process CPU time, s)."""
    params = planner.params
    queue: deque[float] = deque()
    best = planner.snapshot(planner.robustness())
    history = [(0, best.robustness.value)]
    it = 0
    run_best, run_best_at = best.robustness.value, 0
    for it in range(1, params.max_iterations + 1):
        if deadline is not None and time.process_time() > deadline:
            break
        if it - run_best_at > params.restart_after:
            # Stalled (an early sample in a bad place, or a bad choice, can block the rest).
            planner.restart()
            queue.clear()
            run_best, run_best_at = -np.inf, it
        if not queue:
            queue.extend(planner.point_times())
        forced = bool(queue)
        s = queue.popleft() if forced else float(planner.rng.uniform(0.0, planner.T))
        if not planner.sample(s, it, forced) or not planner.kept(s):
            continue
        queue.extend(planner.segment_violations(s))
        if queue:
            continue
        rob = planner.robustness()
        history.append((it, rob.value))
        if rob.value > run_best:
            run_best, run_best_at = rob.value, it
        if rob.value > best.robustness.value:
            best = planner.snapshot(rob)
        if rob.value > params.robustness_margin:
            break
    return best, history, it


def _result(planner: Planner, best: Maps2Result, history: list[tuple[int, float]], iterations: int,
            start: float) -> Maps2Result:
    """`best` with phi's robustness, the instantiation fitted to its samples and the loop's record
    (`start`: `time.perf_counter()` at the loop's start); Maps2Error if it violates phi."""
    planner.samples.adopt(best)
    tasks, made = planner.instantiate(fit=True)
    result = replace(
        best, robustness=dense_robustness(planner.phi, best.p_WO, 0.0, planner.T, planner.params.robustness_dt),
        iterations=iterations, time_s=time.perf_counter() - start, history=tuple(history),
        tasks=tuple(tasks), choices=tuple(made),
    )
    if result.robustness.value <= 0.0:
        raise Maps2Error(
            f"MAPS^2 found no trajectory satisfying phi in {iterations} iterations (seed {planner.seed}); "
            f"still failing: {result.robustness.describe_failing()}",
            result,
        )
    return result
