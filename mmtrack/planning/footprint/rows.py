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
SNOPT evaluates each step tens of thousands of times, so the rows are filled in loops compiled by numba
(`_fill_rows`, `_pair_terms`), which repeat numpy's operations in numpy's order: the plans are the bits they
were with numpy alone (its SIMD power stays numpy's, `_obstacle_powers`).
"""
from __future__ import annotations

import numpy as np
from numba import njit

from mmtrack.core.evaluators import drake_evaluator
from mmtrack.core.shapes import SuperEllipse
from mmtrack.planning.footprint.problem import Problem

# A floor under F_l, a distance or a squared distance: keeps the rows and their Jacobians finite
# where a base is on an obstacle's centre or two bases (or a base and its anchor) coincide.
_FLOOR = 1e-12


def _obstacle_powers(B: np.ndarray, centers: np.ndarray, semi_axes: np.ndarray, n: float):
    """(12e) of bases B (N, 2) for super-ellipses with `centers` and `semi_axes` (L, 2), m (semi-axes
    a_l rho_l^(1/n)): the scaled offsets d (N, L, 2), the root form R = (F_l / rho_l)^(1/n) (N, L) and the
    powers R^(1-n) (N, L), |d|^(n-1) (N, L, 2) of its Jacobian. These stay numpy's (its power is SIMD code on
    some CPUs, not the C library's): `_fill_rows` does the rest."""
    d = (B[:, None, :] - centers) / semi_axes
    ad = np.abs(d)
    F = ad**n
    R = np.maximum(F[..., 0] + F[..., 1], _FLOOR) ** (1 / n)
    return d, R, R[..., None] ** (1 - n), ad ** (n - 1)


@njit(cache=True)
def _pairwise_sum(a: np.ndarray) -> float:
    """sum(a) of a 1-D array of fewer than 128 values in numpy's order (its pairwise summation)."""
    n = len(a)
    if n < 8:
        res = 0.0
        for v in a:
            res += v
        return res
    r = a[:8].copy()
    i = 8
    while i < n - n % 8:
        r += a[i: i + 8]
        i += 8
    res = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]))
    for v in a[i:]:
        res += v
    return 0.0 + res


@njit(cache=True)
def _fill_rows(B, d, R, Rn, dn, semi_axes, pairs, kappa, z_ref, p_z, anchors, y, J):
    """The rows of `step_rows` but the centroid's into y (m,) and J (m, 2N), zero on entry, with numpy's
    operations in numpy's order (the plans do not change in the last bits): (12e) R - 1 from
    `_obstacle_powers`, the squared base distances of `pairs` (P, 2), the (12d) height error and, for
    each anchor set a (N, 2) in `anchors` (A, N, 2), ||b_i - a_i|| in the last A N rows."""
    N, L, P = d.shape[0], d.shape[1], pairs.shape[0]
    for i in range(N):
        for m in range(L):
            y[i * L + m] = R[i, m] - 1
            for c in range(2):
                J[i * L + m, 2 * i + c] = Rn[i, m, 0] * dn[i, m, c] * np.sign(d[i, m, c]) / semi_axes[m, c]
    r0 = N * L
    dist = np.empty(P)
    Jh = np.zeros(2 * N)  # sum_p (d dist_p^2 / db) / (2 dist_p), the pairs in order
    for p in range(P):
        i, j = pairs[p, 0], pairs[p, 1]
        dv0, dv1 = B[i, 0] - B[j, 0], B[i, 1] - B[j, 1]
        dist[p] = np.sqrt(dv0 * dv0 + dv1 * dv1)
        y[r0 + p] = dist[p] * dist[p]
        den = 2 * max(dist[p], _FLOOR)
        for c, dv in enumerate((dv0, dv1)):
            J[r0 + p, 2 * i + c], J[r0 + p, 2 * j + c] = 2 * dv, -2 * dv
            Jh[2 * i + c] += 2 * dv / den
            Jh[2 * j + c] += -2 * dv / den
    y[r0 + P] = z_ref - kappa * (_pairwise_sum(dist) / P) - p_z
    J[r0 + P] = -kappa / P * Jh
    r0 = len(y) - N * len(anchors)
    for m in range(len(anchors)):
        for i in range(N):
            e0, e1 = B[i, 0] - anchors[m, i, 0], B[i, 1] - anchors[m, i, 1]
            norm = np.sqrt(max(e0 * e0 + e1 * e1, _FLOOR))
            y[r0 + m * N + i] = norm
            J[r0 + m * N + i, 2 * i], J[r0 + m * N + i, 2 * i + 1] = e0 / norm, e1 / norm


def _centroid_row(B: np.ndarray, p_xy: np.ndarray, eps: float) -> tuple[np.ndarray, np.ndarray]:
    """(12b) scaled, ||(c - p_xy) / eps||^2 (<= 1) with c the centroid of bases B (N, 2); row (1,), Jacobian (1, 2N)."""
    N = len(B)
    e = (B.mean(axis=0) - p_xy) / eps
    return np.array([e @ e]), np.tile(2 * e / (N * eps), N)[None]


def step_rows(pr: Problem, k: int, ses: list[SuperEllipse]):
    """Nonlinear rows of step k over b[k] (2N,): obstacles, base distances, object height, and the
    anchor: centroid (formulation `paper`) or reach band (`reach`). Returns fun(z) -> (rows, Jacobian), lb, ub."""
    N, P, prm = pr.N, len(pr.alpha), pr.params
    c_l = np.array([se.center for se in ses], float).reshape(-1, 2)
    s_l = np.array([se.semi_axes for se in ses], float).reshape(-1, 2)
    n = prm.superellipse_exponent
    p_xy = pr.c[k]
    reach = prm.formulation == "reach"
    z_rows = 1 if k < pr.K and prm.formulation == "paper" else 0  # the centroid at K is the equality line_passage:final
    anchors = np.array([pr.g[k], np.tile(pr.p[k, :2], (N, 1))] if reach else np.zeros((0, N, 2)), float)
    pairs = np.ascontiguousarray(pr.pairs)
    r_centroid = N * len(ses) + P + 1
    m_rows = r_centroid + z_rows + len(anchors) * N
    kappa, z_ref, p_z = prm.kappa, pr.z_ref, pr.p[k, 2]

    def fun(z):
        B = z.reshape(N, 2)
        y, J = np.empty(m_rows), np.zeros((m_rows, 2 * N))
        d, R, Rn, dn = _obstacle_powers(B, c_l, s_l, n)
        _fill_rows(B, d, R, Rn, dn, s_l, pairs, kappa, z_ref, p_z, anchors, y, J)
        if z_rows:
            rc = slice(r_centroid, r_centroid + 1)
            y[rc], J[rc] = _centroid_row(B, p_xy, prm.centroid_tolerance)
        return y, J

    lb = [np.zeros(N * len(ses)), np.full(P, prm.min_base_distance**2), [-prm.height_tolerance], [-np.inf] * z_rows]
    ub = [np.full(N * len(ses), np.inf), np.full(P, np.inf), [prm.height_tolerance], [1.0] * z_rows]
    if reach:
        lb += [np.zeros(N), pr.reach_object_distance]
        ub += [pr.reach_max, np.full(N, np.inf)]
    return fun, np.concatenate(lb), np.concatenate(ub)


@njit(cache=True)
def _pair_terms(B, pairs, alpha2, w4):
    """(12a)'s errors e_p = ||b_i - b_j||^2 - alpha_ij^2 (P,) of bases B (N, 2) and the gradient (N, 2) of
    w sum_p e_p^2 (w4 = 4 w), with numpy's operations in numpy's order (`_fill_rows`)."""
    N, P = B.shape[0], pairs.shape[0]
    e = np.empty(P)
    grad = np.zeros((N, 2))
    for p in range(P):
        i, j = pairs[p, 0], pairs[p, 1]
        dv = B[i] - B[j]
        dist = np.sqrt(dv[0] * dv[0] + dv[1] * dv[1])
        e[p] = dist * dist - alpha2[p]
        grad[i] += w4 * e[p] * dv
        grad[j] += -w4 * e[p] * dv
    return e, grad


def pair_cost(pr: Problem):
    """(12a) `line_passage:cost` of one step over b[k] (2N,), as a Drake cost evaluator."""
    N, w = pr.N, pr.params.pair_weight
    pairs, alpha2 = np.ascontiguousarray(pr.pairs), pr.alpha**2

    def fun(z):
        e, grad = _pair_terms(z.reshape(N, 2), pairs, alpha2, 4 * w)
        return np.array([w * e @ e]), grad.reshape(1, 2 * N)

    return drake_evaluator(fun, scalar=True)
