"""The team's nominal layout: where the bases stand and where the hands grasp the object.

`team.formation` picks the layout (`mmtrack.core.layout`): `ring` (the paper's), robot i on bearing
theta_i = formation_angle + 2 pi i / N in the object frame O, its base centre at `formation_radius`
from the object centre on that bearing and its hand grasping the object's top face at `grasp_radius`
on the same bearing, pointing down; `rows` (a beam for five or six), two rows along the object's
x-axis. This layout fixes the paper's inter-base target distances alpha_ij (eq_passage:opt, line cost).
"""
from __future__ import annotations

import math

import numpy as np

from mmtrack.config.scenario import Scenario, team_layout


def bearings(scenario: Scenario) -> np.ndarray:
    """Bearing theta_i (rad) of each robot in the object frame, from its anchor to its base, shape (N,)."""
    return team_layout(scenario.team).bearings


def R_WO_yaw(yaw: float) -> np.ndarray:
    """2x2 rotation of the object frame about world z."""
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s], [s, c]])


def nominal_base_offsets_O(scenario: Scenario) -> np.ndarray:
    """Base centres relative to the object centre in the object frame, (N, 2), m."""
    return team_layout(scenario.team).base_O


def nominal_base_positions(scenario: Scenario, p_WO_xy: np.ndarray, yaw_WO: float | None = None) -> np.ndarray:
    """World base centres (N, 2) of the nominal formation around object position `p_WO_xy`."""
    yaw = math.radians(scenario.object.yaw_deg) if yaw_WO is None else yaw_WO
    return np.asarray(p_WO_xy, float)[:2] + nominal_base_offsets_O(scenario) @ R_WO_yaw(yaw).T


def nominal_base_yaws(scenario: Scenario, yaw_WO: float | None = None) -> np.ndarray:
    """Base yaw (rad) of each robot so that its x-axis faces its anchor (the object centre in a ring), (N,)."""
    yaw = math.radians(scenario.object.yaw_deg) if yaw_WO is None else yaw_WO
    return np.array([(yaw + th + np.pi + np.pi) % (2 * np.pi) - np.pi for th in bearings(scenario)])


def anchor_offsets_O(scenario: Scenario) -> np.ndarray:
    """What each base faces, relative to the object centre in the object frame, (N, 2), m: zero in a ring."""
    return team_layout(scenario.team).anchor_O


def centroid_offset_W(scenario: Scenario) -> np.ndarray:
    """The nominal bases' centroid relative to the object centre in the world (2,), m: zero in a ring and
    in even rows; the target of the paper's centroid rows (12b), (12g) is p_WO,xy plus this."""
    return team_layout(scenario.team).centroid_O @ R_WO_yaw(math.radians(scenario.object.yaw_deg)).T


def team_radius(scenario: Scenario) -> float:
    """The largest nominal base-centre distance from the object centre, m (`formation_radius` in a ring)."""
    t = scenario.team
    return t.formation_radius if t.formation == "ring" else team_layout(t).extent


def pair_distances(scenario: Scenario) -> np.ndarray:
    """alpha_ij: nominal distance (m) between bases i and j, (N, N)."""
    b = nominal_base_offsets_O(scenario)
    return np.linalg.norm(b[:, None, :] - b[None, :, :], axis=-1)


def grasp_points_O(scenario: Scenario) -> np.ndarray:
    """Grasp points p_OG_i on the object's top face in the object frame, (N, 3), m."""
    g = team_layout(scenario.team).grasp_O
    return np.c_[g, np.full(len(g), 0.5 * scenario.object.size[2])]
