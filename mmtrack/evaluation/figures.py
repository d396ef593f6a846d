"""Matplotlib figures shared by the notebooks and the run reports: top views in the world frame, the offline
stages' figures and the paper's figures of a judged run (Section 4.3, read from `judge.RunReport.log`)."""
from __future__ import annotations

import math

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from matplotlib.patches import Circle, Polygon

from mmtrack.config.scenario import Scenario
from mmtrack.model import formation
from mmtrack.model.team import Team
from mmtrack.planning.maps2 import Maps2Result


def plot_world(scenario: Scenario, ax: plt.Axes | None = None, labels: bool = True) -> plt.Axes:
    """Top view of the workspace and obstacles (red, as in the paper's figure), x-y in m."""
    if ax is None:
        _, ax = plt.subplots(figsize=(6, 6))
    (x0, x1), (y0, y1) = scenario.workspace.x, scenario.workspace.y
    ax.add_patch(Polygon([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], fill=False, ec="k", lw=1.5))
    for obs in scenario.obstacles:
        fp = obs.footprint
        ax.add_patch(Polygon(fp, fc=(0.85, 0.2, 0.2, 0.8), ec="darkred"))
        if labels:
            c = fp.mean(axis=0)
            ax.annotate(obs.name, c, ha="center", va="center", fontsize=6)
    ax.plot(*scenario.object.start[:2], "b*", ms=12, label="object start")
    ax.set_xlim(x0 - 0.5, x1 + 0.5)
    ax.set_ylim(y0 - 0.5, y1 + 0.5)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    return ax


def plot_formation(scenario: Scenario, ax: plt.Axes | None = None, p_WO_xy=None,
                   yaw_WO: float | None = None) -> plt.Axes:
    """Top view of the nominal formation: base discs, grasp points and target distances alpha_ij."""
    if ax is None:
        _, ax = plt.subplots(figsize=(4, 4))
    p = np.array(scenario.object.start[:2] if p_WO_xy is None else p_WO_xy, float)
    yaw = np.radians(scenario.object.yaw_deg) if yaw_WO is None else yaw_WO
    b = formation.nominal_base_positions(scenario, p, yaw)
    R = formation.R_WO_yaw(yaw)
    sx, sy = scenario.object.size[:2]
    corners = np.array([[-sx, -sy], [sx, -sy], [sx, sy], [-sx, sy]]) / 2 @ R.T + p
    ax.add_patch(Polygon(corners, fc=(0.2, 0.45, 0.85, 0.6), ec="navy", label="object"))
    g = formation.grasp_points_O(scenario)[:, :2] @ R.T + p
    alpha = formation.pair_distances(scenario)
    n = len(b)
    for i in range(n):
        ax.add_patch(Circle(b[i], scenario.team.base.radius, fc=(0.3, 0.3, 0.32, 0.5), ec="k"))
        ax.annotate(f"robot {i}", b[i], ha="center", va="center", fontsize=8, color="w")
        ax.plot([b[i, 0], g[i, 0]], [b[i, 1], g[i, 1]], "k:", lw=1)
        for j in range(i + 1, n):
            mid = (b[i] + b[j]) / 2
            ax.plot([b[i, 0], b[j, 0]], [b[i, 1], b[j, 1]], "g--", lw=0.8)
            ax.annotate(f"{alpha[i, j]:.2f}", mid, color="g", fontsize=7)
    ax.plot(g[:, 0], g[:, 1], "yo", ms=5, label="grasp points")
    r = scenario.team.formation_radius + scenario.team.base.radius + 0.2
    ax.set_xlim(p[0] - r, p[0] + r)
    ax.set_ylim(p[1] - r, p[1] + r)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    return ax


def fig_postprocessing(times: np.ndarray, positions: np.ndarray, smoothed,
                       max_speed: float | None = None) -> plt.Figure:
    """The paper's 'post-processing of trajectories from MAPS^2' figure: the samples (times (K,) s,
    positions (K, 3) m), cubic spline, Gaussian smoothing and cubic Hermite per coordinate, and the
    speed of the spline and of the Hermite trajectory (with the speed limit). `smoothed` is a
    `mmtrack.planning.smoothing.Smoothed`."""
    from mmtrack.planning.smoothing import sample_trajectory

    sm = smoothed
    x_ch = sample_trajectory(sm.p_WO, sm.t)
    fig, axes = plt.subplots(4, 1, figsize=(9, 9), sharex=True)
    for i, name in enumerate("xyz"):
        ax = axes[i]
        ax.plot(times, positions[:, i], "ko", ms=3, label="MAPS$^2$ samples")
        ax.plot(sm.t, sm.x_spline[:, i], "C1", lw=1, label="cubic spline")
        ax.plot(sm.t, sm.x_sm[:, i], "C2", lw=2, alpha=0.6, label=f"Gaussian (sigma {sm.sigma:g})")
        ax.plot(sm.t, x_ch[:, i], "C0--", lw=1, label="cubic Hermite")
        ax.set_ylabel(f"{name} [m]")
    axes[0].legend(fontsize=7, ncol=2)
    speed = np.linalg.norm(np.asarray(sm.p_WO.MakeDerivative().vector_values(sm.t)).T, axis=1)
    axes[3].plot(sm.t[1:], np.linalg.norm(np.diff(sm.x_spline, axis=0), axis=1) / np.diff(sm.t), "C1", lw=1,
                 label="spline")
    axes[3].plot(sm.t, speed, "C0", label="Hermite")
    if max_speed is not None:
        axes[3].axhline(max_speed, color="r", lw=0.5, label="max_object_speed")
    axes[3].set_ylabel("speed [m/s]")
    axes[3].set_xlabel("t [s]")
    axes[3].legend(fontsize=7)
    axes[0].set_title("Post-processing of trajectories from MAPS$^2$")
    fig.tight_layout()
    return fig


def plot_validity_domains(result: Maps2Result, ax: plt.Axes | None = None) -> plt.Axes:
    """The atomic tasks MAPS^2 planned for, one row each on a time axis (s): a G task's window
    (solid; a point task as a diamond), an F task's window (light) and a G F task's span
    [a + c, b + d] (hatched), with the samples that satisfy them (x); the choices in the title."""
    if ax is None:
        _, ax = plt.subplots(figsize=(9, 0.5 + 0.45 * len(result.tasks)))
    colours = {"G": "tab:green", "F": "tab:orange", "GF": "tab:purple"}
    for row, task in enumerate(result.tasks):
        colour = colours[task.kind]
        if task.kind == "G" and task.a == task.b:
            ax.plot(task.a, row, "D", color=colour, ms=8)
        elif task.kind == "G":
            ax.barh(row, task.b - task.a, left=task.a, height=0.5, color=colour)
        elif task.kind == "F":
            ax.barh(row, task.b - task.a, left=task.a, height=0.5, color=colour, alpha=0.35)
        else:
            ax.barh(row, task.b + task.d - task.a - task.c, left=task.a + task.c, height=0.5, color=colour,
                    alpha=0.35, hatch="//")
        ax.plot(task.witnesses, [row] * len(task.witnesses), "kx", ms=7)
    labels = [f"{t.kind}: {t.text if len(t.text) < 40 else t.text[:37] + '...'}" for t in result.tasks]
    ax.set_yticks(range(len(result.tasks)), labels, fontsize=8)
    ax.set_ylim(len(result.tasks) - 0.5, -0.5)
    ax.set_xlabel("t [s]")
    chosen = "; ".join(f"{c.formula[:47] + '...' if len(c.formula) > 50 else c.formula} -> {c.chosen}"
                       for c in result.choices)
    ax.set_title("validity domains" + (f"\n{chosen}" if chosen else ""), fontsize=8, loc="left")
    ax.grid(axis="x", lw=0.3)
    return ax


def fig_footprints(scenario: Scenario, footprint, p_WO: np.ndarray) -> plt.Figure:
    """The paper's footprint figure: obstacles with their super-ellipses {F_l = rho_l}, the
    object path p_WO (K, 3) and each base's planned trajectory. `footprint` is a FootprintPlan."""
    fig, ax = plt.subplots(figsize=(7, 7))
    plot_world(scenario, ax, labels=False)
    for se in footprint.superellipses:
        ax.plot(*se.boundary().T, "r--", lw=0.8)
    ax.plot(p_WO[:, 0], p_WO[:, 1], "b-", lw=1.5, label="object x_od")
    for i in range(footprint.b.shape[1]):
        ax.plot(footprint.b[:, i, 0], footprint.b[:, i, 1], lw=1, label=f"base {i}")
    ax.legend(fontsize=7, loc="lower left")
    ax.set_title("Footprint plan (eq_passage:opt) with super-ellipse obstacles")
    return fig


def fig_collision_cost(log: pd.DataFrame) -> plt.Figure:
    """The paper's 'collision cost over time' (c_collision of eq_passage:ik at each update)."""
    fig, ax = plt.subplots(figsize=(7, 3))
    ax.step(log.t, log.ik_cost_collision, where="post")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("c_collision")
    ax.set_title("Collision cost over time")
    return fig


def fig_object_error(log: pd.DataFrame) -> plt.Figure:
    """The paper's 'object position error during execution'."""
    fig, ax = plt.subplots(figsize=(7, 3))
    ax.plot(log.t, 100 * log.object_error_m)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("||x_o - x_od|| [cm]")
    ax.set_title("Object position error")
    return fig


def fig_object_tracking(log: pd.DataFrame) -> plt.Figure:
    """The paper's 'object trajectory tracking': desired vs executed x, y, z."""
    fig, axes = plt.subplots(3, 1, figsize=(7, 6), sharex=True)
    for ax, c in zip(axes, "xyz"):
        ax.plot(log.t, log[f"object_{c}_des"], "k--", label="desired x_od")
        ax.plot(log.t, log[f"object_{c}"], label="executed x_o")
        ax.set_ylabel(f"{c} [m]")
    axes[0].legend(fontsize=8)
    axes[0].set_title("Object trajectory tracking")
    axes[-1].set_xlabel("t [s]")
    return fig


def _per_robot(log: pd.DataFrame, n: int, column: str, scale: float, ylabel: str, title: str) -> plt.Figure:
    """One line per robot of log[column.format(i=i)] times `scale` against t."""
    fig, ax = plt.subplots(figsize=(7, 3))
    for i in range(n):
        ax.plot(log.t, scale * log[column.format(i=i)], label=f"robot {i}")
    ax.set_xlabel("t [s]")
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.legend(fontsize=8)
    return fig


def fig_base_tracking(log: pd.DataFrame, n: int) -> plt.Figure:
    """The paper's 'base footprint tracking': |b_i - b_i,des| per robot."""
    return _per_robot(log, n, "base{i}_error_m", 100, "||b_i - b_i,des|| [cm]", "Base footprint tracking")


def fig_lateral_slip(log: pd.DataFrame, n: int) -> plt.Figure:
    """Differential bases: each base's sideways speed n_i . v_Bi (the tyres' slip, `judge.lateral_speeds`)."""
    return _per_robot(log, n, "base{i}_lateral_speed_m_s", 1000, "n_i . v_i [mm/s]", "Differential bases: lateral slip")


def passage_times(scenario: Scenario, log: pd.DataFrame, near: float = 1.5, n_max: int = 6) -> list[float]:
    """One time per passage for the snapshots: for each stretch of the run in which the object's
    clearance is below `near` m, the moment of its closest approach (at most `n_max`, closest first)."""
    p = log[["object_x", "object_y", "object_z"]].to_numpy()
    c = scenario.clearance(p)
    inside = np.concatenate([[False], c < near, [False]])
    starts, ends = np.flatnonzero(np.diff(inside.astype(int)) == 1), np.flatnonzero(np.diff(inside.astype(int)) == -1)
    best = [a + int(np.argmin(c[a:b])) for a, b in zip(starts, ends)]
    best = sorted(best, key=lambda k: c[k])[:n_max]
    return sorted(float(log.t.iloc[k]) for k in best)


def fig_snapshots(scenario: Scenario, team: Team, t: np.ndarray, q: np.ndarray, times: list[float],
                  titles: list[str] | None = None) -> plt.Figure:
    """Top-view snapshots of the team (bases, arm links, object) at the given times (titled `titles`)."""
    n = max(1, len(times))
    cols = min(3, n)
    rows = math.ceil(n / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4 * cols, 4 * rows), squeeze=False)
    plant = team.plant
    ctx = plant.CreateDefaultContext()
    for ax, tk in zip(axes.flat, times):
        k = int(np.argmin(np.abs(t - tk)))
        plant.SetPositions(ctx, q[k])
        plot_world(scenario, ax, labels=False)
        X_WO = plant.EvalBodyPoseInWorld(ctx, team.object_body)
        sx, sy = scenario.object.size[:2]
        corners = np.array([[-sx, -sy, 0], [sx, -sy, 0], [sx, sy, 0], [-sx, sy, 0]]) / 2
        ax.add_patch(Polygon([(X_WO @ c)[:2] for c in corners], fc=(0.2, 0.45, 0.85, 0.9)))
        for r in team.robots:
            b = q[k][r.q_indices[:2]]
            ax.add_patch(Circle(b, scenario.team.base.radius, fc=(0.3, 0.3, 0.32, 0.6), ec="k"))
            links = [r.joints[3].parent_body()] + [j.child_body() for j in r.joints[3:]]  # the arm's chain
            pts = [body.EvalPoseInWorld(ctx).translation()[:2] for body in links]
            pts.append(r.E.CalcPoseInWorld(ctx).translation()[:2])
            ax.plot(*np.array(pts).T, "-o", color="0.15", ms=2, lw=1.5)
        p = X_WO.translation()
        ax.set_xlim(p[0] - 2.2, p[0] + 2.2)
        ax.set_ylim(p[1] - 2.2, p[1] + 2.2)
        ax.set_title(titles[times.index(tk)] if titles else f"t = {tk:.1f} s", fontsize=9)
    for ax in list(axes.flat)[len(times):]:
        ax.axis("off")
    fig.tight_layout()
    return fig
