"""eq. (12) `eq_passage:opt` over one window of steps ks..ke as a Drake `MathematicalProgram`, solved by SNOPT.

The linear rows are Drake's own: the workspace shrunk by the base radius (bounding box, part of (12e)),
(12c) `line_passage:smooth` |b_i[k+1] - b_i[k]| <= eta per axis (eta = max_base_speed T / K), also to
the fixed steps on either side of the window, and (12g) `line_passage:final` mean_i b_i[K] = p_WO,xy(T)
exactly (the final shape is left to the cost). Per step, the nonlinear rows and the cost of
`mmtrack.planning.footprint.rows`; unicycles add theirs (`mmtrack.planning.footprint.unicycle`).
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from pydrake.solvers import MathematicalProgram, SnoptSolver, SolverOptions

from mmtrack.core.evaluators import drake_evaluator
from mmtrack.planning.footprint.problem import Problem, centroid_map
from mmtrack.planning.footprint.rows import pair_cost, step_rows
from mmtrack.planning.footprint.unicycle import add_unicycle_rows


@dataclass(frozen=True)
class WindowSolution:
    """SNOPT's answer on one window."""

    b: np.ndarray  # (ke - ks + 1, N, 2) m, world frame
    th: np.ndarray | None  # (K+1, N) rad, unicycle headings: the given ones with the window's solved
    success: bool
    status: str  # "SNOPT info <code>"
    cost: float
    time_s: float  # SNOPT's wall-clock time

    @property
    def n_variables(self) -> int:
        return self.b.size + (0 if self.th is None else self.th.size)


def _add_window_rows(prog: MathematicalProgram, pr: Problem, ks: int, ke: int, active: list[set[int]],
                     b: np.ndarray, x: np.ndarray) -> None:
    """To `prog` over the window's bases `x` (ke - ks + 1, 2N): workspace, (12g) if the window ends at K,
    (12c) within the window and to b[ks - 1] (and b[ke + 1] if ke < K), each step's rows with the
    obstacles in `active[k]`, and the cost."""
    N, K = pr.N, pr.K
    n = ke - ks + 1
    prog.AddBoundingBoxConstraint(np.tile(pr.lo, N * n), np.tile(pr.hi, N * n), x.ravel())  # workspace
    if ke == K:
        prog.AddLinearEqualityConstraint(centroid_map(N), pr.c[K], x[-1])  # line_passage:final
    step = np.hstack([-np.eye(2 * N), np.eye(2 * N)])
    eta = np.full(2 * N, pr.eta)
    cost = pair_cost(pr)
    for j, k in enumerate(range(ks, ke + 1)):
        if j == 0:  # line_passage:smooth from the fixed step before the window
            prog.AddLinearConstraint(x[0], b[k - 1].ravel() - eta, b[k - 1].ravel() + eta)
        else:
            prog.AddLinearConstraint(step, -eta, eta, np.r_[x[j - 1], x[j]])
        fun, lb, ub = step_rows(pr, k, [pr.ses[ell] for ell in sorted(active[k])])
        prog.AddConstraint(drake_evaluator(fun), lb, ub, x[j], f"step {k}")
        prog.AddCost(cost, x[j])
    if ke < K:
        prog.AddLinearConstraint(x[-1], b[ke + 1].ravel() - eta, b[ke + 1].ravel() + eta)


def solve_window(pr: Problem, ks: int, ke: int, active: list[set[int]], b: np.ndarray,
                 th: np.ndarray, deadline: float | None = None) -> WindowSolution:
    """SNOPT on eq_passage:opt over steps ks..ke from b (K+1, N, 2) (and headings th (K+1, N) for
    unicycles); b[ks - 1] (and b[ke + 1] if ke < K) stay as given. Past `deadline` (process CPU time, s)
    SNOPT stops (its "Time limit", CPU seconds: one window does not overrun a time budget by minutes)."""
    N = pr.N
    n = ke - ks + 1
    prog = MathematicalProgram()
    x = prog.NewContinuousVariables(n, 2 * N, "b")
    _add_window_rows(prog, pr, ks, ke, active, b, x)
    options = SolverOptions()
    if deadline is not None:
        options.SetOption(SnoptSolver.id(), "Time limit", max(deadline - time.process_time(), 1.0))
    if not pr.params.holonomic:
        k0, th_var = add_unicycle_rows(prog, pr, ks, ke, b, x, th)
        options.SetOption(SnoptSolver.id(), "Major optimality tolerance", pr.params.unicycle_optimality_tolerance)
    prog.SetInitialGuess(x, b[ks: ke + 1].reshape(n, 2 * N))
    t0 = time.perf_counter()
    res = SnoptSolver().Solve(prog, prog.initial_guess(), options)
    elapsed = time.perf_counter() - t0
    th_sol = None
    if not pr.params.holonomic:
        th_sol = th.copy()
        th_sol[k0: ke + 1] = res.GetSolution(th_var)
    return WindowSolution(res.GetSolution(x).reshape(n, N, 2), th_sol, res.is_success(),
                          f"SNOPT info {res.get_solver_details().info}", float(res.get_optimal_cost()), elapsed)
