"""The data of eq. (12) `eq_passage:opt` sampled on its time grid, and which obstacles each step sees.

Over b_i[k] (i = 1..N robots, k = 0..K, t_k = t_0 + k T / K on the clock of p_WO), world frame, m.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pydrake.trajectories import PiecewisePolynomial

from mmtrack.config.scenario import FootprintParams, Scenario
from mmtrack.core.shapes import SuperEllipse
from mmtrack.model.arms import reach_bands
from mmtrack.model.formation import (
    R_WO_yaw,
    anchor_offsets_O,
    centroid_offset_W,
    grasp_points_O,
    nominal_base_positions,
    pair_distances,
    team_radius,
)
from mmtrack.planning.footprint.superellipses import scenario_superellipses

# m beyond the nominal formation radius within which an obstacle's rows (12e) are written at a step, and
# the step is solved by SNOPT (`mmtrack.planning.footprint.windows`). It need not cover every obstacle a
# base may reach: rows left out that the solution breaks are added and solved again
# (`mmtrack.planning.footprint.solve`); a wider slack writes more rows and solves more steps at once.
REACH_SLACK = 1.0


@dataclass
class Problem:
    """Everything eq_passage:opt needs, sampled on the time grid (world frame, m, s, rad)."""

    scenario: Scenario
    params: FootprintParams
    ses: list[SuperEllipse]
    t: np.ndarray  # (K+1,) s
    p: np.ndarray  # (K+1, 3) p_WO(t_k)
    N: int
    pairs: np.ndarray  # (P, 2) i < j
    alpha: np.ndarray  # (P,) m, the nominal pair distances of (12a)
    eta: float  # m per step, the step bound of (12c)
    yaw_step: float  # rad per step (unicycles)
    z_ref: float  # m, z_ref of (12d)
    lo: np.ndarray  # (2,) workspace minus base radius
    hi: np.ndarray
    b0: np.ndarray  # (N, 2) nominal start formation, (12f)
    g: np.ndarray  # (K+1, N, 2) grasp points in the world, the object at p_WO(t_k) with its start yaw
    c: np.ndarray  # (K+1, 2) the centroid target of (12b), (12g): p_WO,xy(t_k) plus the formation's offset
    anchors: np.ndarray  # (K+1, N, 2) what each base faces: p_WO,xy(t_k) in a ring (`formation.anchor_offsets_O`)
    reach_max: np.ndarray  # (N,) m, each robot's reach band (`mmtrack.model.arms.reach_bands`)
    reach_object_distance: np.ndarray  # (N,) m

    @property
    def K(self) -> int:
        return len(self.t) - 1

    @property
    def crossing_steps(self) -> int:
        """Steps a base needs to cross the formation (its diameter at the step bound eta)."""
        return math.ceil(2 * team_radius(self.scenario) / self.eta)


def build_problem(scenario: Scenario, p_WO: PiecewisePolynomial, n_steps: int) -> Problem:
    """eq_passage:opt along p_WO (3x1, m, world frame) on `n_steps` steps K.

    z_ref = p_WO,z(t_0) + kappa spread_nominal: the nominal formation holds the object at its start height.
    """
    prm = scenario.footprint
    K, N = n_steps, scenario.team.n_robots
    t = np.linspace(p_WO.start_time(), p_WO.end_time(), K + 1)
    p = np.asarray(p_WO.vector_values(t)).T
    if p.shape[1] != 3:
        raise ValueError(f"p_WO must have 3x1 values, got {p_WO.rows()}x{p_WO.cols()}")
    dt = t[1] - t[0]
    iu = np.triu_indices(N, 1)
    alpha = pair_distances(scenario)[iu]
    r = scenario.team.base.radius
    ws = scenario.workspace
    R = R_WO_yaw(math.radians(scenario.object.yaw_deg))
    return Problem(
        scenario, prm, scenario_superellipses(scenario), t, p, N, np.stack(iu, 1), alpha,
        prm.max_base_speed * dt, math.radians(prm.max_yaw_rate_deg) * dt, p[0, 2] + prm.kappa * alpha.mean(),
        np.array([ws.x[0] + r, ws.y[0] + r]), np.array([ws.x[1] - r, ws.y[1] - r]),
        nominal_base_positions(scenario, p[0, :2]),
        p[:, None, :2] + grasp_points_O(scenario)[:, :2] @ R.T,
        p[:, :2] + centroid_offset_W(scenario),
        p[:, None, :2] + anchor_offsets_O(scenario) @ R.T,
        *reach_bands(scenario),
    )


def near_obstacles(pr: Problem, k: int) -> list[int]:
    """Obstacles whose super-ellipse is within reach of the bases at step k (`REACH_SLACK`)."""
    reach = team_radius(pr.scenario) + REACH_SLACK
    return [ell for ell, se in enumerate(pr.ses) if np.all(np.abs(pr.p[k, :2] - se.center) <= se.semi_axes + reach)]


def centroid_map(N: int) -> np.ndarray:
    """(2, 2N): one step's bases b[k] (2N,) to their centroid (2,)."""
    return np.kron(np.ones((1, N)), np.eye(2)) / N
