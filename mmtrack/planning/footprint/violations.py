"""How far a plan (b, theta) breaks each row of eq. (12), recomputed from its arrays, the error that
names the obstacles and times (s) where the best iterate still breaks them, and the one for steps left
unsolved when the time budget is spent (`out_of_time`)."""
from __future__ import annotations

import time

import numpy as np

from mmtrack.planning.footprint.checks import time_span
from mmtrack.planning.footprint.errors import FootprintInfeasible, FootprintTimeout
from mmtrack.planning.footprint.problem import Problem, near_obstacles
from mmtrack.planning.footprint.superellipses import by_obstacle
from mmtrack.planning.footprint.unicycle import unicycle_residual

# Feasibility tolerance of every row (m, or the row's own unit; obstacle rows relative to rho_l) in the
# plan's report, the march's search and the windows' cuts: ten times SNOPT's default major feasibility
# tolerance (1e-6).
TOL = 1e-5
# F_l / rho_l - 1 below which a base counts as on obstacle l's super-ellipse (the error names l).
_ON_SUPERELLIPSE = 1e-3
# Kinds of rows between steps k-1 and k: a violation of move k is reported at step k.
_MOVE_KINDS = ("step", "unicycle", "yaw rate")


def violations(pr: Problem, b: np.ndarray, th: np.ndarray | None) -> dict[str, np.ndarray]:
    """Per constraint kind, the amount (>= 0) by which each row is violated at plan (b (K+1, N, 2) m,
    theta (K+1, N) rad or None)."""
    prm = pr.params
    F = np.stack([se.F(b) - se.rho for se in pr.ses], axis=-1) if pr.ses else np.zeros(b.shape[:2] + (0,))
    d = np.linalg.norm(b[:, pr.pairs[:, 0]] - b[:, pr.pairs[:, 1]], axis=-1)  # (K+1, P)
    z_obj = pr.z_ref - prm.kappa * d.mean(axis=1)
    cen = np.linalg.norm(b.mean(axis=1) - pr.c, axis=1)
    out = {
        "obstacle": np.maximum(-F / np.array([se.rho for se in pr.ses]), 0.0),  # relative to rho
        "base distance": np.maximum(prm.min_base_distance - d, 0.0),
        "step": np.maximum(np.abs(np.diff(b, axis=0)) - pr.eta, 0.0),
        "centroid": np.maximum(cen - prm.centroid_tolerance, 0.0) if prm.formulation == "paper" else np.zeros_like(cen),
        "object height": np.maximum(np.abs(z_obj - pr.p[:, 2]) - prm.height_tolerance, 0.0),
        "workspace": np.maximum(np.maximum(pr.lo - b, b - pr.hi), 0.0),
    }
    if prm.formulation == "reach":
        out["reach"] = np.maximum(np.linalg.norm(b - pr.g, axis=-1) - pr.reach_max, 0.0)
        out["reach object"] = np.maximum(
            pr.reach_object_distance - np.linalg.norm(b - pr.p[:, None, :2], axis=-1), 0.0)
    out["final centroid"] = np.atleast_1d(cen[-1])
    if th is not None:
        out["unicycle"] = np.abs(unicycle_residual(b, th))
        out["yaw rate"] = np.maximum(np.abs(np.diff(th, axis=0)) - pr.yaw_step, 0.0)
    return out


def diagnose(pr: Problem, b: np.ndarray, th: np.ndarray | None, status: str) -> FootprintInfeasible:
    """Name the obstacles and times where the best iterate still violates the constraints."""
    v = violations(pr, b, th)
    obst = v["obstacle"] > TOL  # (K+1, N, L)
    if obst.any():
        return _overlap(pr, obst, status)
    margin = np.stack([se.F(b) / se.rho - 1 for se in pr.ses], axis=-1) if pr.ses else np.ones(b.shape[:2] + (1,))
    for kind, amount in v.items():
        if amount.size and amount.max() > TOL:
            ks = np.unique(np.nonzero(amount > TOL)[0])
            ks = np.array([pr.K]) if kind == "final centroid" else np.minimum(ks + (kind in _MOVE_KINDS), pr.K)
            spans = _near_spans(pr, ks, margin)
            names = tuple(n for n, _, _ in spans)
            against = f", where the bases pass {', '.join(repr(n) for n in names)}" if names else ""
            return FootprintInfeasible(
                "obstacles" if names else "footprint",
                f"no feasible base trajectories ({status}): the {kind} constraint is violated by up to "
                f"{amount.max():.3g} at {time_span(pr.t[ks])}{against}", names,
                (float(pr.t[ks].min()), float(pr.t[ks].max())), spans, kind=kind)
    return FootprintInfeasible("footprint", f"SNOPT failed ({status}) although no constraint is violated")


def _near_spans(pr: Problem, ks: np.ndarray, margin: np.ndarray) -> tuple[tuple[str, float, float], ...]:
    """(obstacle, t_first, t_last) s over the violating steps `ks` where one of its super-ellipses is within
    reach or a base is on one (`margin` (K+1, N, L): F_l / rho_l - 1)."""
    spans = []
    for name, idx in by_obstacle(pr.ses).items():
        k = [k for k in ks if any(ell in near_obstacles(pr, k) or (margin[k, :, ell] < _ON_SUPERELLIPSE).any()
                                  for ell in idx)]
        if k:
            spans.append((name, float(pr.t[k].min()), float(pr.t[k].max())))
    return tuple(spans)


def _overlap(pr: Problem, obst: np.ndarray, status: str) -> FootprintInfeasible:
    """The error for bases still inside super-ellipses, `obst` (K+1, N, L) where they are, obstacles in
    order of their first overlap."""
    ks, ls = np.nonzero(obst.any(axis=1))
    names = np.array([se.name for se in pr.ses], dtype=object)[ls]  # each overlap's obstacle (its pieces one)
    order = list(dict.fromkeys(names[np.argsort(ks, kind="stable")]))
    spans = tuple((n, float(pr.t[ks[names == n]].min()), float(pr.t[ks[names == n]].max())) for n in order)
    parts = [f"{n!r} at {time_span(pr.t[ks[names == n]])}" for n in order]
    tk = pr.t[ks]
    return FootprintInfeasible(
        "obstacles", f"no collision-free base positions ({status}): the bases still overlap the super-ellipse of "
        + ", ".join(parts), tuple(n for n, _, _ in spans), (float(tk.min()), float(tk.max())), spans, kind="obstacle")


def out_of_time(pr: Problem, ks: int, ke: int, deadline: float | None) -> FootprintTimeout | None:
    """The error for steps ks..ke left unsolved if `deadline` (process CPU time, s) has passed, naming the
    obstacles within reach there; else None."""
    if deadline is None or time.process_time() <= deadline:
        return None
    names = tuple(dict.fromkeys(pr.ses[ell].name for k in range(ks, ke + 1) for ell in near_obstacles(pr, k)))
    near = f" near {', '.join(repr(n) for n in names)}" if names else ""
    budget = f"time budget of {pr.params.time_budget_s:g} s of CPU time spent"
    return FootprintTimeout("footprint.time_budget_s", f"{budget} before the bases were solved at "
                            f"{time_span(pr.t[ks: ke + 1])}{near}", names, (float(pr.t[ks]), float(pr.t[ke])))


def timed_out_after(failure: FootprintInfeasible, timeout: FootprintTimeout) -> FootprintTimeout:
    """`timeout` after an attempt that ended in `failure` (a fallback formulation, or a later round of
    windows): the time budget's error with the failure's reason, obstacles and times, which is where the
    bases did not pass."""
    return FootprintTimeout(timeout.field, f"{failure.reason}; then {timeout.reason}", failure.obstacles,
                            failure.times, failure.spans, kind=failure.kind, failed=True)
