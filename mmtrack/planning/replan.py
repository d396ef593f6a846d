"""Re-plans of the object informed by where the footprint planner failed (issue 27): its smoothed
trajectory p_WO(t) (3x1, m, world frame, s) adjusted at the passage, without MAPS^2.

  offset  the path shifted across the route, away from the obstacle(s) the failure names, over the
          passage (raised-cosine ramps over the approach), by the largest amount that keeps half of
          phi's robustness (bisected);
  pause   the object holds still `pause_s` before the passage while the bases reconfigure;
  slower  the approach and the failure's span at `SLOW_PACE` times the planned pace.

A pause or a slower passage takes time, won back at `CATCH_UP_PACE` times the pace just before it (the
timing after the passage unchanged), else just after it: a time warp p_WO(s(tau)), s' the pace, smooth
(`RAMP_S`), s(T) = T; the times in the changes' words are the original plan's (s). Each adjusted
trajectory is kept only where the scenario's own phi keeps a positive robustness on it and the object
stays within `task.max_object_speed` (and each axis within `footprint.max_base_speed`).
`strategy_order` is the order in which `plan_offline` tries them, by what failed.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.trajectories import PiecewisePolynomial

from mmtrack.config.scenario import Scenario
from mmtrack.planning.footprint import FootprintInfeasible
from mmtrack.planning.smoothing import Smoothed, hermite, sample_trajectory
from mmtrack.task.stl import DenseRobustness, Formula, dense_robustness

STRATEGIES = ("offset", "pause", "slower")
SLOW_PACE = 0.5  # the passage at half the planned pace
CATCH_UP_PACE = 1.5  # the time a pause or a slower passage takes, won back at 1.5 times the pace
RAMP_S = 1.0  # s, each change of pace a raised cosine this long
_MIN_OFFSET = 0.02  # m: a smaller shift is not worth a footprint plan
_BISECTIONS = 8  # of the offset, between 0 and the formation radius (3 mm at 0.75 m)
_KEPT_ROBUSTNESS = 0.5  # the offset keeps this fraction of phi's robustness on the failed path


@dataclass(frozen=True)
class Adjusted:
    """An adjusted object trajectory, phi's robustness on it and the change in words."""

    smoothed: Smoothed
    robustness: DenseRobustness
    change: str


def strategy_order(e: FootprintInfeasible, allowed: tuple[str, ...]) -> tuple[str, ...]:
    """The strategies for failure `e`, best first: bases inside an obstacle's super-ellipse need room
    (offset, then time to reconfigure); any other row (the step bound, the reach band) time first."""
    order = STRATEGIES if e.kind == "obstacle" else ("pause", "slower", "offset")
    return tuple(s for s in order if s in allowed)


def approach_pad(scenario: Scenario) -> float:
    """s: the time the object takes to travel the formation's diameter at `task.max_object_speed`."""
    return 2 * scenario.team.formation_radius / scenario.task.max_object_speed


def adjust(strategy: str, scenario: Scenario, phi: Formula, sm: Smoothed, rob: float,
           e: FootprintInfeasible) -> Adjusted | None:
    """`strategy` applied to the trajectory `sm` (phi's robustness `rob` on it) at the passage of `e`'s
    spans; None where it cannot keep phi or the speed bound (or, an offset, has no room)."""
    t1, t2 = min(s[1] for s in e.spans), max(s[2] for s in e.spans)
    t0, T = float(sm.t[0]), float(sm.t[-1])
    pad = approach_pad(scenario)
    a, b = max(t0, t1 - pad), min(T, t2 + pad)
    if strategy == "offset":  # the bases trail or lead the object by up to the pad: all of it shifted
        return _offset(scenario, phi, sm, rob, e, (max(t0, a - pad), a, t2, b))
    if strategy == "pause":
        pause = 2 * scenario.team.formation_radius / scenario.footprint.max_base_speed
        return _warp(scenario, phi, sm, (a, a), 0.0, pause, f"pause {pause:.1f} s where the object is at t = {a:.1f} s")
    return _warp(scenario, phi, sm, (a, t2), SLOW_PACE, (t2 - a) * (1 / SLOW_PACE - 1),  # the approach and the span
                 f"{SLOW_PACE:g} x pace over its t = {a:.1f}-{t2:.1f} s")


def _checked(scenario: Scenario, phi: Formula, sm: Smoothed, x: np.ndarray, v: np.ndarray) -> Adjusted | None:
    """The trajectory through x (K, 3) with velocities v (K, 3) on sm's grid, if phi holds on it, its
    speed stays within `task.max_object_speed` and along each axis within `footprint.max_base_speed` (the
    bases' centroid follows it; on the grid); else None."""
    if (np.linalg.norm(v, axis=1).max() > scenario.task.max_object_speed
            or np.abs(v[:, :2]).max() > scenario.footprint.max_base_speed):
        return None
    traj = hermite(sm.t, x, v)
    robustness = dense_robustness(phi, lambda t: sample_trajectory(traj, t), sm.t[0], sm.t[-1],
                                  scenario.smoothing.robustness_dt)
    if robustness.value <= 0.0:
        return None
    return Adjusted(Smoothed(sm.t, x, x, v, traj, sm.sigma, sm.dt), robustness, "")


def _box(t: np.ndarray, start: float, end: float) -> np.ndarray:
    """1 on [start, end], 0 outside, raised-cosine ramps `RAMP_S` long centred on its ends (its
    integral end - start)."""
    def up(u: np.ndarray) -> np.ndarray:
        return 0.5 - 0.5 * np.cos(np.pi * np.clip(u / RAMP_S + 0.5, 0.0, 1.0))
    return up(t - start) * up(end - t)


def _offset(scenario: Scenario, phi: Formula, sm: Smoothed, rob: float, e: FootprintInfeasible,
            window: tuple[float, float, float, float]) -> Adjusted | None:
    """The path shifted across the route away from `e`'s obstacles (their signed distance's gradient at the
    object over the failure, across its velocity there), fully over [t1, t2] and ramped over [a, t1] and
    [t2, b] (`window` = (a, t1, t2, b), s)."""
    a, t1, t2, b = window
    traj = sm.p_WO
    tm = 0.5 * (t1 + t2)
    p = sample_trajectory(traj, [tm])[0]
    away = np.zeros(2)
    for o in (o for o in scenario.obstacles if o.name in {s[0] for s in e.spans}):
        g = np.array([o.signed_distance(np.array([p + d]))[0] for d in np.diag([1e-3, 1e-3, 0])[:2]])
        g = (g - o.signed_distance(np.array([p]))[0]) / 1e-3
        away += g / max(np.linalg.norm(g), 1e-12)
    u = np.asarray(traj.MakeDerivative().value(tm)).ravel()[:2]
    u = u / max(np.linalg.norm(u), 1e-12)
    n = away - (away @ u) * u  # across the route
    if np.linalg.norm(n) < 0.5:  # named on both sides of the route: no side with room
        return None
    n /= np.linalg.norm(n)
    w = 0.5 - 0.5 * np.cos(np.pi * np.interp(sm.t, [a, t1, t2, b], [0.0, 1.0, 1.0, 0.0]))
    dw = np.gradient(w, sm.t)
    x0 = sample_trajectory(traj, sm.t)
    v0 = np.asarray(traj.MakeDerivative().vector_values(sm.t)).T
    lo, hi, best = 0.0, scenario.team.formation_radius, None
    for _ in range(_BISECTIONS):
        d = 0.5 * (lo + hi)
        shift = np.column_stack([n[0] * w, n[1] * w, 0 * w]) * d
        vshift = np.column_stack([n[0] * dw, n[1] * dw, 0 * dw]) * d
        got = _checked(scenario, phi, sm, x0 + shift, v0 + vshift)
        if got is not None and got.robustness.value >= _KEPT_ROBUSTNESS * rob:
            lo, best = d, got
        else:
            hi = d
    if best is None or lo < _MIN_OFFSET:
        return None
    side = f"[{n[0]:.2f}, {n[1]:.2f}]"
    return Adjusted(best.smoothed, best.robustness,
                    f"offset {lo:.2f} m along {side} over t = {t1:.1f}-{t2:.1f} s (ramps from {a:.1f} s to {b:.1f} s)")


def _warp(scenario: Scenario, phi: Formula, sm: Smoothed, span: tuple[float, float], pace: float, extra: float,
          change: str) -> Adjusted | None:
    """The object's times s in `span` (s, its original clock) passed at `pace` times the pace, taking `extra`
    s more (a pause: an empty span at pace 0), won back at `CATCH_UP_PACE` just before (the timing after the
    span unchanged), else just after it (the timing before it unchanged)."""
    a, b = span
    t0, T = float(sm.t[0]), float(sm.t[-1])
    catch_up = extra / (CATCH_UP_PACE - 1.0)
    variants = (("before", (a - extra, b), (a - extra - catch_up, a - extra)),
                ("after", (a, b + extra), (b + extra, b + extra + catch_up)))
    for _, slow, fast in variants:
        if fast[0] < t0 + RAMP_S / 2 or max(fast[1], slow[1]) > T - RAMP_S / 2 or slow[0] < t0 + RAMP_S / 2:
            continue
        got = _warped(scenario, phi, sm, [(slow, pace), (fast, CATCH_UP_PACE)])
        if got is not None:
            return Adjusted(got.smoothed, got.robustness,
                            f"{change}, won back at {CATCH_UP_PACE:g} x pace over t = {fast[0]:.1f}-{fast[1]:.1f} s")
    return None


def _warped(scenario: Scenario, phi: Formula, sm: Smoothed, paces: list[tuple[tuple[float, float], float]]
            ) -> Adjusted | None:
    """p_WO(s(tau)) on sm's grid: s' = 1 + sum (pace - 1) box(span) for (span, pace) in `paces`, s(t0) = t0."""
    traj: PiecewisePolynomial = sm.p_WO
    fine = np.linspace(sm.t[0], sm.t[-1], 20 * len(sm.t))
    rate = 1.0 + sum((pace - 1.0) * _box(fine, *span) for span, pace in paces)
    s = sm.t[0] + np.concatenate([[0.0], np.cumsum(0.5 * (rate[1:] + rate[:-1]) * np.diff(fine))])
    s_grid = np.clip(np.interp(sm.t, fine, s), sm.t[0], sm.t[-1])
    r_grid = np.interp(sm.t, fine, rate)
    x = sample_trajectory(traj, s_grid)
    v = np.asarray(traj.MakeDerivative().vector_values(s_grid)).T * r_grid[:, None]
    return _checked(scenario, phi, sm, x, v)
