"""SNOPT on every window of eq. (12), joined into one plan; obstacle rows left out as out of reach
(`mmtrack.planning.footprint.problem.REACH_SLACK`) that the plan breaks are added and the windows
solved again. Past a deadline (process CPU time, s) it stops between windows (`FootprintTimeout`)."""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from mmtrack.planning.footprint.errors import FootprintTimeout
from mmtrack.planning.footprint.problem import Problem, near_obstacles
from mmtrack.planning.footprint.program import solve_window
from mmtrack.planning.footprint.violations import TOL, diagnose, out_of_time, timed_out_after, violations
from mmtrack.planning.footprint.windows import windows

# Solves of all windows: the first, then up to two more, each after adding the obstacle rows the last
# one broke; a plan that still breaks one is infeasible (`mmtrack.planning.footprint.violations.diagnose`).
_ROUNDS = 3


@dataclass
class Solution:
    """The windows' SNOPT solutions joined into one plan, with its violations and solver figures."""

    b: np.ndarray  # (K+1, N, 2) m, world frame
    th: np.ndarray | None  # (K+1, N) rad, unicycle headings
    violations: dict[str, np.ndarray]
    windows: list[tuple[int, int]]
    failed: str | None  # the first window's SNOPT status that was not a success
    status: str  # the last window's
    solve_time: float  # s, SNOPT's time in the last round
    solves: int
    cost: float
    n_vars: int
    n_obstacle_rows: int

    @property
    def feasible(self) -> bool:
        return all(a.size == 0 or a.max() <= TOL for a in self.violations.values())


def _round(pr: Problem, active: list[set[int]], b_warm: np.ndarray, th: np.ndarray,
           deadline: float | None) -> Solution:
    """Every window from the warm start b_warm (K+1, N, 2), th (K+1, N), in order, each with the
    obstacle rows of `active`; a window sees the solutions of the ones before it as its fixed neighbours."""
    b, th_sol = b_warm.copy(), None if pr.params.holonomic else th.copy()
    solve_time, cost, statuses, failed, n_vars = 0.0, 0.0, [], None, 0
    cut = windows(pr, active, b_warm, th_sol)
    for ks, ke in cut:
        if (late := out_of_time(pr, ks, ke, deadline)) is not None:
            raise late
        w = solve_window(pr, ks, ke, active, b, th_sol, deadline)
        b[ks: ke + 1] = w.b
        th_sol = w.th
        solve_time += w.time_s
        cost += w.cost
        n_vars += w.n_variables
        statuses.append(w.status)
        if not w.success and failed is None:
            failed = w.status
    return Solution(b, th_sol, violations(pr, b, th_sol), cut, failed, statuses[-1] if statuses else "no window",
                    solve_time, len(cut), cost, n_vars, pr.N * sum(len(a) for a in active))


def solve(pr: Problem, b_warm: np.ndarray, th: np.ndarray, deadline: float | None = None) -> Solution:
    """SNOPT on every window from the warm start b_warm (K+1, N, 2), th (K+1, N); obstacle rows first
    left out as out of reach are added and the windows solved again (`_ROUNDS`); raises FootprintTimeout
    at a window that starts past `deadline` (process CPU time, s), in a later round naming where the last
    round's bases failed."""
    active = [set(near_obstacles(pr, k)) for k in range(pr.K + 1)]
    active[0] = set()
    solves = 0
    sol = None
    for _ in range(_ROUNDS):
        try:
            sol = _round(pr, active, b_warm, th, deadline)
        except FootprintTimeout as e:
            if sol is None:
                raise
            raise timed_out_after(diagnose(pr, sol.b, sol.th, sol.failed or sol.status), e) from None
        solves += sol.solves
        v = sol.violations
        missing = {(int(k), int(ell)) for k, _, ell in zip(*np.nonzero(v["obstacle"] > TOL)) if ell not in active[k]}
        if not missing:
            break
        for k, ell in missing:  # rows left out as out of reach: add them and solve again
            active[k].add(ell)
    return replace(sol, solves=solves, n_obstacle_rows=pr.N * sum(len(a) for a in active))
