"""`mmtrack check`: validate a scenario's world and team beyond what the file format checks."""
from __future__ import annotations

from pydrake.systems.framework import DiagramBuilder

from mmtrack.scenario import Scenario, ScenarioError
from mmtrack.task import check_task
from mmtrack.team import add_team, base_distances, initial_configuration, nearest_pairs


def check_scenario(scenario: Scenario) -> list[str]:
    """Check the task (it parses; its waypoints are free and reachable in time) and the team's
    initial configuration (reachable grasps, no collision, inside the workspace); return short
    summary lines. Raises ScenarioError naming the field."""
    s = scenario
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
    nearest, _ = nearest_pairs(team, plant_context)
    if nearest.distance <= 0:
        raise ScenarioError(
            "object.start",
            f"the initial configuration collides: {nearest.name_a} penetrates {nearest.name_b} "
            f"by {-nearest.distance * 1000:.0f} mm",
        )
    lines = [
        f"scenario {s.name!r}: workspace x {list(s.workspace.x)}, y {list(s.workspace.y)} m, "
        f"{len(s.obstacles)} obstacles",
        f"team: {team.n} mobile Pandas, formation radius {s.team.formation_radius} m, grasp {s.team.grasp_model}; "
        f"object {list(s.object.size)} m, {s.object.mass} kg at {list(s.object.start)}",
        f"initial configuration: grasps reached, min base gap {gaps.min():.2f} m"
        + (f", nearest obstacle {nearest.distance:.2f} m ({nearest.name_a} to {nearest.name_b})"
           if nearest.name_a else ""),
    ]
    return lines + task_lines
