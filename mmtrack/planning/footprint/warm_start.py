"""Warm starts of eq. (12): the nominal formation carried along p_WO, and for the reach band its march.

From the nominal formation carried through the obstacles SNOPT stopped at a local minimum of the
infeasibility in most passages, a base on the wrong side of another's keep-out. The march walks the
team into each passage step by step, each step the arrangement nearest a target that satisfies the
step's rows within the step bound (12c) of the one before; where a step has none, the targets before
it are blended towards what that step needs and the march resumed from further back. World frame, m.
"""
from __future__ import annotations

import math

import numpy as np
from scipy.optimize import minimize

from mmtrack.model.formation import nominal_base_positions, team_radius
from mmtrack.planning.footprint.problem import Problem, centroid_map, near_obstacles
from mmtrack.planning.footprint.rows import step_rows
from mmtrack.planning.footprint.violations import TOL, out_of_time

# A cap on the SLSQP iterations of each start of an arrangement's search (2N variables, a few dozen
# rows): a start that reaches it is judged by its last iterate's violation.
_SLSQP_ITERATIONS = 200
# m: random starts of the search for the arrangement a step needs are drawn uniformly in the square of
# this half-width (or the team's radius, if larger) around the object, which holds the nominal formation
# (formation_radius 0.75 m in the shipped ring scenarios and generated worlds).
_START_SPREAD = 1.0


def carried_formation(pr: Problem) -> np.ndarray:
    """The nominal formation (K+1, N, 2) carried along p_WO."""
    return np.array([nominal_base_positions(pr.scenario, p[:2]) for p in pr.p])


def _slsqp_rows(pr: Problem, k: int) -> list[dict]:
    """Step k's rows (with the obstacles within reach, and (12g) at K) as SLSQP constraints."""
    fun, lb, ub = step_rows(pr, k, [pr.ses[ell] for ell in near_obstacles(pr, k)])
    lo, hi = np.isfinite(lb), np.isfinite(ub)
    cons = [{"type": "ineq", "fun": lambda z: np.concatenate([(fun(z)[0] - lb)[lo], (ub - fun(z)[0])[hi]]),
             "jac": lambda z: np.vstack([fun(z)[1][lo], -fun(z)[1][hi]])}]
    if k == pr.K:  # line_passage:final
        avg = centroid_map(pr.N)
        cons.append({"type": "eq", "fun": lambda z: avg @ z - pr.c[pr.K], "jac": lambda z: avg})
    return cons


def arrangement(pr: Problem, k: int, prev: np.ndarray, target: np.ndarray,
                bounded: bool = True) -> tuple[float, np.ndarray]:
    """Bases (N, 2) nearest `target` that satisfy step k's rows, within the step bound of `prev` if
    `bounded` (SLSQP from three starts: `prev` moved with the object, `target`, `prev`); returns the
    worst row violation (0 if feasible) and the bases."""
    N = pr.N
    cons = _slsqp_rows(pr, k)
    box = np.tile(np.stack([pr.lo, pr.hi], 1), (N, 1))
    if bounded:
        box = np.stack([np.maximum(prev.ravel() - pr.eta, box[:, 0]), np.minimum(prev.ravel() + pr.eta, box[:, 1])], 1)
    t = target.ravel()
    best = (math.inf, prev)
    for z0 in (prev.ravel() + np.tile(pr.p[k, :2] - pr.p[k - 1, :2], N), t, prev.ravel()):
        res = minimize(lambda z: float((z - t) @ (z - t)), np.clip(z0, box[:, 0], box[:, 1]), jac=lambda z: 2 * (z - t),
                       bounds=box, constraints=cons, method="SLSQP", options={"maxiter": _SLSQP_ITERATIONS})
        worst = max(-min(c["fun"](res.x).min(initial=0.0), 0.0) if c["type"] == "ineq"
                    else np.abs(c["fun"](res.x)).max() for c in cons)
        if worst < best[0]:
            best = (worst, res.x.reshape(N, 2))
        if worst <= TOL:
            break
    return best


def needed_arrangement(pr: Problem, k: int, near: np.ndarray) -> np.ndarray | None:
    """Bases (N, 2) satisfying step k's rows regardless of the step bound: from `near`, then from
    `footprint.march_starts` random starts around the object (seeded by k); None if none is found."""
    rng = np.random.default_rng(k)
    spread = max(_START_SPREAD, team_radius(pr.scenario))
    starts = [pr.p[k, :2] + rng.uniform(-spread, spread, near.shape)
              for _ in range(pr.params.march_starts)]
    for start in [near] + starts:
        worst, bases = arrangement(pr, k, start, start, bounded=False)
        if worst <= TOL:
            return bases
    return None


def _blend(pr: Problem, b_nominal: np.ndarray, needed: np.ndarray, k0: int, k: int) -> np.ndarray:
    """Targets (k - k0 + 1, N, 2) of steps k0..k: relative to the object, from the nominal formation
    `b_nominal` (K+1, N, 2) linearly towards `needed` (N, 2), the arrangement step k needs, reached at k."""
    s = (np.arange(k0, k + 1) - k0 + 1)[:, None, None] / (k - k0 + 1)
    off, nominal = needed - pr.p[k, :2], b_nominal[k0: k + 1] - pr.p[k0: k + 1, None, :2]
    return pr.p[k0: k + 1, None, :2] + s * off + (1 - s) * nominal


def march(pr: Problem, b_nominal: np.ndarray, deadline: float | None = None) -> np.ndarray:
    """A warm start (K+1, N, 2) for the reach band: step by step from b[0], the arrangement nearest
    the target (at first the nominal formation `b_nominal`) that satisfies step k's rows within the
    step bound of step k - 1: the team walks into each passage rearranging as it must. Where a step
    has none, the targets of the steps before it are blended towards the arrangement that step
    needs on its own (`needed_arrangement`) and the march resumed from further back each time
    (`footprint.march_retries` times per step, `footprint.march_remarches` in all; then it goes on with
    the least violating). Raises FootprintTimeout at a step reached past `deadline` (process CPU time, s)."""
    prm = pr.params
    b, target = b_nominal.copy(), b_nominal.copy()
    tries: dict[int, int] = {}
    needs: dict[int, np.ndarray | None] = {}
    k = 1
    while k <= pr.K:
        if (late := out_of_time(pr, k, k, deadline)) is not None:
            raise late
        worst, b[k] = arrangement(pr, k, b[k - 1], target[k])
        if worst > TOL and tries.get(k, 0) < prm.march_retries and sum(tries.values()) < prm.march_remarches:
            if k not in needs:
                needs[k] = needed_arrangement(pr, k, b[k])
            if needs[k] is not None:
                tries[k] = tries.get(k, 0) + 1
                k0 = max(1, k - pr.crossing_steps * tries[k])
                target[k0: k + 1] = _blend(pr, b_nominal, needs[k], k0, k)
                k = k0
                continue
        k += 1
    return b
