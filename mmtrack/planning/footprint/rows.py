"""One step's nonlinear rows of eq. (12) `eq_passage:opt` over b[k] (2N,) with analytic Jacobians, and its cost.

  (12a) line_passage:cost      w sum_{i<j} (||b_i[k] - b_j[k]||^2 - alpha_ij^2)^2 (`pair_cost`; unordered
                               pairs: the paper's ordered sum is twice this; alpha_ij from the nominal
                               formation, `mmtrack.model.formation.pair_distances`)
  (12b) line_passage:centroid  ||(mean_i b_i[k] - p_WO,xy(t_k)) / eps||^2 <= 1 (eps a distance, m),
                               formulation `paper`; at k = K the equality (12g) takes its place
  reach band (not in the paper; formulation `reach`, the default, replaces (12b))
                               ||b_i[k] - g_i[k]|| <= reach_max and ||b_i[k] - p_WO,xy(t_k)|| >= reach_object_distance,
                               g_i[k] robot i's grasp point (the object at p_WO(t_k) with its start yaw):
                               the arm on base i holds its grasp from there (measured: `mmtrack.model.reach`).
                               With the centroid row the two cannot both hold where a passage lines the
                               bases up in a file (the middle one under the object), so the reach band
                               anchors the bases to the object instead; the team's centroid then strays
                               up to ~0.3 m from the object there.
  (12d) line_passage:object_height  |z_ref - kappa spread[k] - p_WO,z(t_k)| <= delta,
                               spread[k] = 2 / (N (N - 1)) sum_{i<j} ||b_i[k] - b_j[k]|| (the paper's
                               b_i - b_i is a typo)
  (12e) line_passage:obstacle  (F_l(b_i[k]) / rho_l)^(1/n) >= 1, the root form of F_l >= rho_l (length-like,
                               well scaled), for the obstacles the caller passes
  (not in the paper)           ||b_i[k] - b_j[k]||^2 >= min_base_distance^2, so the bases cannot collide

Drake evaluates a constraint with AutoDiff over its bound variables, so each step is one constraint
(one over all steps would carry dense (K+1) 2N derivatives per row); `drake_evaluator` wraps these.
"""
from __future__ import annotations

import numpy as np

from mmtrack.core.evaluators import drake_evaluator
from mmtrack.core.shapes import SuperEllipse
from mmtrack.planning.footprint.problem import Problem, pair_vectors

# A floor under F_l, a distance or a squared distance: keeps the rows and their Jacobians finite
# where a base is on an obstacle's centre or two bases (or a base and its anchor) coincide.
_FLOOR = 1e-12


def _obstacle_rows(B: np.ndarray, centers: np.ndarray, semi_axes: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """(12e) root form (F_l / rho_l)^(1/n) - 1 (>= 0) of bases B (N, 2) for super-ellipses with `centers`
    and `semi_axes` (L, 2), m (semi-axes a_l rho_l^(1/n)); rows (N L,) and Jacobian (N L, 2N)."""
    N = len(B)
    d = (B[:, None, :] - centers) / semi_axes  # (N, L, 2)
    R = np.maximum(np.sum(np.abs(d) ** n, axis=-1), _FLOOR) ** (1 / n)
    dR = (R[..., None] ** (1 - n)) * np.abs(d) ** (n - 1) * np.sign(d) / semi_axes  # (N, L, 2)
    J = np.zeros((N, len(centers), N, 2))
    J[np.arange(N), :, np.arange(N), :] = dR
    return (R - 1).ravel(), J.reshape(-1, 2 * N)


def _spread_rows(pr: Problem, k: int, B: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Squared base distances (P,) m^2 and the (12d) height error z_obj - p_WO,z(t_k) (1,) m of bases
    B (N, 2); rows (P + 1,) and Jacobian (P + 1, 2N)."""
    N, P, kappa = pr.N, len(pr.alpha), pr.params.kappa
    dv, dist = pair_vectors(B, pr.pairs)
    Jd = np.zeros((P, N, 2))
    Jd[np.arange(P), pr.pairs[:, 0]] = 2 * dv
    Jd[np.arange(P), pr.pairs[:, 1]] = -2 * dv
    Jh = -kappa / P * (Jd / (2 * np.maximum(dist, _FLOOR)[:, None, None])).sum(axis=0)
    height = pr.z_ref - kappa * dist.mean() - pr.p[k, 2]
    return np.concatenate([dist**2, [height]]), np.vstack([Jd.reshape(P, 2 * N), Jh.reshape(1, 2 * N)])


def _centroid_row(B: np.ndarray, p_xy: np.ndarray, eps: float) -> tuple[np.ndarray, np.ndarray]:
    """(12b) scaled, ||(c - p_xy) / eps||^2 (<= 1) with c the centroid of bases B (N, 2); row (1,), Jacobian (1, 2N)."""
    N = len(B)
    e = (B.mean(axis=0) - p_xy) / eps
    return np.array([e @ e]), np.tile(2 * e / (N * eps), N)[None]


def reach_rows(pr: Problem, k: int, B: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The reach band at step k for bases B (N, 2): ||b_i - g_i[k]|| (<= reach_max) and
    ||b_i - p_WO(t_k)|| (>= reach_object_distance), m; rows (2N,) and Jacobian (2N, 2N)."""
    N = pr.N
    J = np.zeros((2, N, N, 2))
    rows = []
    for m, c in enumerate((pr.g[k], pr.p[k, None, :2])):
        d = B - c
        n = np.sqrt(np.maximum(np.sum(d * d, axis=1), _FLOOR))
        J[m, np.arange(N), np.arange(N)] = d / n[:, None]
        rows.append(n)
    return np.concatenate(rows), J.reshape(2 * N, 2 * N)


def step_rows(pr: Problem, k: int, ses: list[SuperEllipse]):
    """Nonlinear rows of step k over b[k] (2N,): obstacles, base distances, object height, and the
    anchor: centroid (formulation `paper`) or reach band (`reach`). Returns fun(z) -> (rows, Jacobian), lb, ub."""
    N, P, prm = pr.N, len(pr.alpha), pr.params
    c_l = np.array([se.center for se in ses]).reshape(-1, 2)
    s_l = np.array([se.semi_axes for se in ses]).reshape(-1, 2)
    n = prm.superellipse_exponent
    p_xy = pr.c[k]
    reach = prm.formulation == "reach"
    z_rows = 1 if k < pr.K and prm.formulation == "paper" else 0  # the centroid at K is the equality line_passage:final

    def fun(z):
        B = z.reshape(N, 2)
        parts = [_obstacle_rows(B, c_l, s_l, n), _spread_rows(pr, k, B)]
        if z_rows:
            parts.append(_centroid_row(B, p_xy, prm.centroid_tolerance))
        if reach:
            parts.append(reach_rows(pr, k, B))
        return np.concatenate([r for r, _ in parts]), np.vstack([J for _, J in parts])

    lb = [np.zeros(N * len(ses)), np.full(P, prm.min_base_distance**2), [-prm.height_tolerance], [-np.inf] * z_rows]
    ub = [np.full(N * len(ses), np.inf), np.full(P, np.inf), [prm.height_tolerance], [1.0] * z_rows]
    if reach:
        lb += [np.zeros(N), pr.reach_object_distance]
        ub += [pr.reach_max, np.full(N, np.inf)]
    return fun, np.concatenate(lb), np.concatenate(ub)


def pair_cost(pr: Problem):
    """(12a) `line_passage:cost` of one step over b[k] (2N,), as a Drake cost evaluator."""
    N, P, w = pr.N, len(pr.alpha), pr.params.pair_weight

    def fun(z):
        dv, dist = pair_vectors(z.reshape(N, 2), pr.pairs)
        e = dist**2 - pr.alpha**2
        g = np.zeros((P, N, 2))
        g[np.arange(P), pr.pairs[:, 0]] = 4 * w * e[:, None] * dv
        g[np.arange(P), pr.pairs[:, 1]] = -4 * w * e[:, None] * dv
        return np.array([w * e @ e]), g.sum(axis=0).reshape(1, 2 * N)

    return drake_evaluator(fun, scalar=True)
