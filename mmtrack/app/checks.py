"""`mmtrack check`: validate a scenario's task, world and team beyond what the file format checks."""
from __future__ import annotations

import math

import numpy as np
from pydrake.systems.framework import DiagramBuilder

from mmtrack.config.scenario import Scenario, ScenarioError
from mmtrack.model.initial import initial_configuration
from mmtrack.model.proximity import Proximity, base_distances
from mmtrack.model.team import add_team
from mmtrack.planning.maps2 import plannability
from mmtrack.sim.control import gains
from mmtrack.task.spec import task_formula
from mmtrack.task.stl import Formula, Waypoint, format_number, predicates, reach_predicates, waypoints


def check_scenario(scenario: Scenario) -> list[str]:
    """Check the task (it parses; its waypoints are free and reachable in time) and the team's
    initial configuration (reachable grasps, no collision, inside the workspace); return short
    summary lines. Raises ScenarioError naming the field."""
    s = scenario
    gains(s.controller, s.team)  # an arm gain override has one gain per joint of every robot's arm
    task_lines = check_task(s)
    builder = DiagramBuilder()
    team = add_team(builder, s, initial_configuration(s))  # raises for unreachable grasps
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    plant_context = team.plant.GetMyContextFromRoot(context)
    q = team.plant.GetPositions(plant_context)
    r_base = s.team.base.radius
    (x0, x1), (y0, y1) = s.workspace.x, s.workspace.y
    for robot in team.robots:
        bx, by = q[robot.q_indices[:2]]
        if not (x0 + r_base <= bx <= x1 - r_base and y0 + r_base <= by <= y1 - r_base):
            raise ScenarioError("object.start", f"robot {robot.index}'s base starts outside the workspace")
    gaps = base_distances(team, q)
    if len(gaps) and gaps.min() <= 0:
        raise ScenarioError("team.formation_radius", f"bases overlap in the initial formation (gap {gaps.min():.3f} m)")
    nearest, _ = Proximity(team).nearest_pairs(plant_context)
    if nearest.distance <= 0:
        raise ScenarioError(
            "object.start",
            f"the initial configuration collides: {nearest.name_a} penetrates {nearest.name_b} "
            f"by {-nearest.distance * 1000:.0f} mm",
        )
    lines = [
        f"scenario {s.name!r}: workspace x {list(s.workspace.x)}, y {list(s.workspace.y)} m, "
        f"{len(s.obstacles)} obstacles",
        f"team: {team.n} mobile {_arm_list(s.team.arm_names())} arms, formation radius {s.team.formation_radius} m, "
        f"grasp {s.team.grasp_model}; "
        f"object {list(s.object.size)} m, {s.object.mass} kg at {list(s.object.start)}",
        f"initial configuration: grasps reached, min base gap {gaps.min():.2f} m"
        + (f", nearest obstacle {nearest.distance:.2f} m ({nearest.name_a} to {nearest.name_b})"
           if nearest.name_a else ""),
    ]
    return lines + task_lines


def check_task(scenario: Scenario) -> list[str]:
    """Parse the task, check that MAPS^2 can plan it and check its waypoints (centres of reach
    predicates under any operator); summary lines.

    Rejects (ScenarioError) a formula MAPS^2 cannot plan (naming the subformula and the reason), a
    waypoint outside the workspace or inside an obstacle, and a required waypoint that the object
    cannot reach in its time window at `task.max_object_speed` along a straight line (a necessary
    condition) from the start or from another required waypoint.
    """
    phi = task_formula(scenario)
    task = scenario.task
    if phi.horizon > task.horizon + 1e-9:
        raise ScenarioError("task.horizon",
                            f"the formula looks {format_number(phi.horizon)} s ahead, "
                            f"beyond the horizon {format_number(task.horizon)} s")
    problem = plannability(phi)
    if problem:
        raise ScenarioError("task.formula", f"MAPS^2 {problem}")
    every = reach_predicates(phi)
    wps = waypoints(phi)
    (x0, x1), (y0, y1) = scenario.workspace.x, scenario.workspace.y
    for w in every:
        c = np.array(w.center)
        if not (x0 <= c[0] <= x1 and y0 <= c[1] <= y1):
            raise ScenarioError("task.formula", f"waypoint {list(w.center)} of {w.text} is outside the workspace")
        if scenario.clearance(c[None])[0] < 0:
            raise ScenarioError("task.formula", f"waypoint {list(w.center)} of {w.text} is inside an obstacle")
    start = Waypoint(tuple(scenario.object.start), 0.0, 0.0, 0.0, True, "the object start")
    tightest = (0.0, "")
    points = [start] + wps
    for i, wi in enumerate(points):
        for wj in points[i + 1 :]:
            gap = float(np.linalg.norm(np.subtract(wi.center, wj.center))) - wi.radius - wj.radius
            if gap <= 0:
                continue
            slack = wi.time_slack(wj)
            speed = math.inf if slack <= 0 else gap / slack
            if speed > task.max_object_speed:
                raise ScenarioError(
                    "task.formula",
                    f"waypoint {list(wj.center)} of {wj.text} is unreachable from {wi.text}: "
                    f"needs {speed:.3g} m/s > max_object_speed {task.max_object_speed:g} m/s",
                )
            if speed > tightest[0]:
                tightest = (speed, f"{wi.text} -> {wj.text}")
    optional = len(every) - len(wps)
    lines = [f"task: {len(every)} waypoint{'s' if len(every) != 1 else ''} ({len(wps)} required"
             + (f", {optional} under '|'" if optional else "") + f"), formula horizon {format_number(phi.horizon)} s "
             f"(task horizon {format_number(task.horizon)} s)"]
    if tightest[1]:
        lines.append(f"task: tightest straight-line speed {tightest[0]:.3g} m/s of {task.max_object_speed:g} "
                     f"({tightest[1]})")
    return lines + check_margins(scenario, phi)


def check_margins(scenario: Scenario, phi: Formula) -> list[str]:
    """MAPS^2's margins against the reach predicates' radii r (robustness at most r, at the centre).

    A `robustness_margin` >= r can never be met: ScenarioError. A `descent_margin` >= r is
    allowed and explained: the descent's hinge max(0, m - p) never reaches zero there, so each
    sample descends towards the waypoint's centre for all `descent_steps` (slack for tracking).
    """
    m = scenario.maps2
    reach = [p for p in predicates(phi) if p.radius is not None]
    for p in reach:
        if m.robustness_margin >= p.radius:
            raise ScenarioError("maps2.robustness_margin", f"{m.robustness_margin:g} m is not below the radius "
                                f"{p.radius:g} m of {p.text}: no trajectory can reach that robustness")
    deep = sorted({p.radius for p in reach if m.descent_margin >= p.radius})
    if not deep:
        return []
    return [f"maps2: descent_margin {m.descent_margin:g} m >= reach radius {', '.join(f'{r:g}' for r in deep)} m: "
            "samples descend towards those waypoints' centres (the hinge never reaches zero)"]


def _arm_list(names: list[str]) -> str:
    """'panda' for a team of one arm model, else each robot's ('panda, panda, ur5')."""
    return names[0] if len(set(names)) == 1 else "(" + ", ".join(names) + ")"
