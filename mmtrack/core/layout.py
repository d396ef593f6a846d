"""The team's nominal layout in the object frame O (xy, m): bearings, base offsets, grasp points, anchors.

`ring`: robot i on bearing theta_i = angle + 2 pi i / N, its base at `radius` and its grasp at
`grasp_radius` from the object centre on that bearing, facing the centre (the paper's three-robot
layout). `rows`: ceil(N/2) robots on the object's +y side and the rest on its -y side, `spacing` apart
along x and centred (the shorter row sits between the longer row's robots), base at `radius` and grasp at
`grasp_radius` from the x-axis, each facing its anchor: the point of the x-axis behind its grasp.
Pure numbers, so the scenario's checks (config layer) and the team model share them.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Layout:
    """One team's nominal layout; arrays (N,) or (N, 2) in the object frame O, m and rad."""

    bearings: np.ndarray  # direction from each robot's anchor to its base (rad)
    base_O: np.ndarray  # base centres
    grasp_O: np.ndarray  # grasp points (xy of the top-face points)
    anchor_O: np.ndarray  # what each base faces: the centre (ring) or its foot on the x-axis (rows)

    @property
    def centroid_O(self) -> np.ndarray:
        """The bases' centroid (2,): zero for the ring by symmetry (exactly), the rows' offset otherwise."""
        return self.base_O.mean(axis=0) if self.anchor_O.any() else np.zeros(2)

    @property
    def extent(self) -> float:
        """The largest base-centre distance (m) from the object centre."""
        return float(np.linalg.norm(self.base_O, axis=1).max())


def ring(n: int, radius: float, grasp_radius: float, angle_deg: float) -> Layout:
    """The ring layout (module docstring)."""
    th = math.radians(angle_deg) + 2.0 * np.pi * np.arange(n) / n
    u = np.stack([np.cos(th), np.sin(th)], axis=1)
    return Layout(th, radius * u, grasp_radius * u, np.zeros((n, 2)))


def rows(n: int, radius: float, grasp_radius: float, spacing: float) -> Layout:
    """The two-row layout (module docstring): robots 0..ceil(n/2)-1 on +y, left to right, then -y."""
    top = (n + 1) // 2
    x = np.r_[spacing * (np.arange(top) - 0.5 * (top - 1)), spacing * (np.arange(n - top) - 0.5 * (n - top - 1))]
    side = np.r_[np.ones(top), -np.ones(n - top)]
    anchor = np.stack([x, np.zeros(n)], axis=1)
    return Layout(side * 0.5 * np.pi, np.stack([x, side * radius], axis=1), np.stack([x, side * grasp_radius], axis=1),
                  anchor)
