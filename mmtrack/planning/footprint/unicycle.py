"""Nonholonomic bases (`holonomic: false`): each base a unicycle with heading theta_i[k] (rad, world frame).

The step k -> k+1 is a straight drive along the mid-step heading psi = (theta[k] + theta[k+1]) / 2,
  sin(psi) dx - cos(psi) dy = 0   (lateral displacement zero; driving backwards is allowed),
a smooth equality SNOPT handles well and second-order accurate for the first-order-hold
interpolation of positions and headings; |theta[k+1] - theta[k]| <= max_yaw_rate dt. theta[0] is
free (the bases may turn in place before the start). The nominal formation carried along p_WO is a
unicycle plan (every base translates with the object) with the headings of `motion_headings`, so
unicycles are solved in the holonomic bases' windows (`mmtrack.planning.footprint.windows`): the steps
near obstacles, each window's neighbouring positions and headings fixed.
"""
from __future__ import annotations

import math

import numpy as np
from pydrake.solvers import MathematicalProgram

from mmtrack.core.evaluators import drake_evaluator
from mmtrack.core.unicycle import lateral_step, lateral_unit
from mmtrack.planning.footprint.problem import Problem

# m per step below which a path counts as standing still: its heading is undefined there and the warm
# start keeps the last one (the holonomic plan's bases stand still to about SNOPT's tolerance).
_STANDING = 1e-4
# Of the yaw step: how far the warm start's exact-unicycle headings may stray from the path's step
# direction before they restart on it (`path_headings`).
_STRAY = 0.25


def path_headings(b: np.ndarray, yaw_step: float) -> np.ndarray:
    """Warm-start headings (K+1, N) rad for base paths b (K+1, N, 2) m that make them a unicycle plan where
    they turn slowly: each step's mid-step heading along the step's direction phi_k (unwrapped modulo pi:
    a base may drive backwards; a standing step keeps the last), theta[0] = phi_0,
    theta[k+1] = 2 phi_k - theta[k], unless that strays more than `_STRAY` of `yaw_step` from phi_k (after
    a sharp turn the recursion would zigzag ever after): then theta[k+1] = phi_k, the row left to SNOPT."""
    K, N = b.shape[0] - 1, b.shape[1]
    out = np.zeros((K + 1, N))
    for i in range(N):
        dp = np.diff(b[:, i], axis=0)
        moving = np.linalg.norm(dp, axis=1) > _STANDING
        last = math.atan2(*dp[moving][0][::-1]) if moving.any() else 0.0
        phi = np.zeros(K)
        for k in range(K):
            last = math.atan2(dp[k, 1], dp[k, 0]) if moving[k] else last
            phi[k] = last
        phi = np.unwrap(phi, period=np.pi)  # driving backwards is allowed: a reversal keeps the heading
        out[0, i] = phi[0]
        for k in range(K):
            out[k + 1, i] = 2 * phi[k] - out[k, i]
            if abs(out[k + 1, i] - phi[k]) > _STRAY * yaw_step:
                out[k + 1, i] = phi[k]
    return out


def motion_headings(pr: Problem) -> np.ndarray:
    """Warm-start headings (K+1, N) rad of the formation carried along p_WO (every base translates with the
    object, `path_headings` of the object's path)."""
    return np.tile(path_headings(pr.p[:, None, :2], pr.yaw_step), (1, pr.N))


def unicycle_residual(b: np.ndarray, th: np.ndarray) -> np.ndarray:
    """Lateral displacement (K, N) m of each step relative to the mid-step heading (`lateral_step`)."""
    return lateral_step(np.diff(b, axis=0), 0.5 * (th[1:] + th[:-1]))[0]


def _unicycle_rows(N: int):
    """Nonholonomic rows of step k over [b[k], b[k+1], theta[k], theta[k+1]] (4N + 2N,)."""

    def fun(z):
        b0, b1 = z[: 2 * N].reshape(N, 2), z[2 * N: 4 * N].reshape(N, 2)
        th0, th1 = z[4 * N: 5 * N], z[5 * N:]
        psi = 0.5 * (th0 + th1)
        e, de_dpsi = lateral_step(b1 - b0, psi)
        n = lateral_unit(psi)
        J = np.zeros((N, 6 * N))
        i = np.arange(N)
        J[i, 2 * i], J[i, 2 * i + 1] = -n[:, 0], -n[:, 1]
        J[i, 2 * N + 2 * i], J[i, 2 * N + 2 * i + 1] = n[:, 0], n[:, 1]
        J[i, 4 * N + i], J[i, 5 * N + i] = 0.5 * de_dpsi, 0.5 * de_dpsi
        return e, J

    return drake_evaluator(fun)


def _pinned(prog: MathematicalProgram, value: np.ndarray, name: str) -> np.ndarray:
    """New variables fixed at `value` (a window's neighbours)."""
    v = prog.NewContinuousVariables(len(value), name)
    prog.AddBoundingBoxConstraint(value, value, v)
    prog.SetInitialGuess(v, value)
    return v


def add_unicycle_rows(prog: MathematicalProgram, pr: Problem, ks: int, ke: int, b: np.ndarray, x: np.ndarray,
                      th: np.ndarray) -> tuple[int, np.ndarray]:
    """To `prog` over the window ks..ke (`x`, (ke - ks + 1) x 2N): headings theta[ks..ke] (and theta[0] if
    ks = 1: it is free) warm-started at `th` (K+1, N), the unicycle rows and yaw-rate bounds of every step
    into, within and out of the window, the neighbours b[ks - 1], theta[ks - 1] (and b[ke + 1],
    theta[ke + 1] if ke < K) fixed as given in b (K+1, N, 2), th. Returns (first step of the headings,
    the heading variables)."""
    N, K = pr.N, pr.K
    k0 = 0 if ks == 1 else ks
    th_var = prog.NewContinuousVariables(ke - k0 + 1, N, "theta")
    prog.SetInitialGuess(th_var, th[k0: ke + 1])
    rows_b = {k: x[k - ks] for k in range(ks, ke + 1)}
    rows_th = {k: th_var[k - k0] for k in range(k0, ke + 1)}
    for k in (ks - 1, ke + 1):  # the fixed neighbours, as pinned variables (an evaluator takes variables only)
        if k <= K:
            rows_b[k] = _pinned(prog, b[k].ravel(), f"b{k}")  # b[0] too (12f), its theta[0] free
            if k not in rows_th:
                rows_th[k] = _pinned(prog, th[k], f"theta{k}")
    dth = np.hstack([-np.eye(N), np.eye(N)])
    for k in range(ks, min(ke + 1, K) + 1):
        z = np.r_[rows_b[k - 1], rows_b[k], rows_th[k - 1], rows_th[k]]
        prog.AddConstraint(_unicycle_rows(N), np.zeros(N), np.zeros(N), z, f"unicycle {k}")
        prog.AddLinearConstraint(dth, np.full(N, -pr.yaw_step), np.full(N, pr.yaw_step), z[4 * N:])
    return k0, th_var
