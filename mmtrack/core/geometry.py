"""Planar and prism geometry of the world: convex polygons, vertical prisms, signed distances.

All coordinates are world-frame metres. A polygon is an (M, 2) array of vertices in
counter-clockwise order; a prism is such a polygon extruded from z = 0 to z = height.
These are plain numpy (no Drake) so the planners can call them cheaply; the obstacle shapes
(`mmtrack.core.shapes`) build on them.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np


def polygon_area(vertices: np.ndarray) -> float:
    """Signed area (m^2): positive for counter-clockwise vertices."""
    x, y = np.asarray(vertices, float).T
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y))


def segments_cross(a: np.ndarray, b: np.ndarray, c: np.ndarray, d: np.ndarray, proper: bool = False) -> bool:
    """Whether the segments ab and cd (2D) intersect; `proper`: only by crossing (touching excluded)."""
    def orient(p, q, r):
        return np.sign((q[0] - p[0]) * (r[1] - p[1]) - (q[1] - p[1]) * (r[0] - p[0]))

    o1, o2 = orient(a, b, c) * orient(a, b, d), orient(c, d, a) * orient(c, d, b)
    return (o1 < 0 and o2 < 0) if proper else (o1 <= 0 and o2 <= 0)


def closest_points(A: np.ndarray, B: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Closest points (on A, on B) between two disjoint convex polygons (M, 2): the best vertex-edge pair."""
    best, pair = np.inf, (A[0], B[0])
    for P, Q, flip in ((A, B, False), (B, A, True)):
        e = np.roll(Q, -1, 0) - Q
        for v in P:
            s = np.clip(np.einsum("mk,mk->m", v - Q, e) / np.einsum("mk,mk->m", e, e), 0, 1)
            c = Q + s[:, None] * e
            j = int(np.argmin(np.linalg.norm(c - v, axis=1)))
            if np.linalg.norm(c[j] - v) < best:
                best, pair = float(np.linalg.norm(c[j] - v)), ((c[j], v) if flip else (v, c[j]))
    return pair


class GapCrossing(NamedTuple):
    """A path's crossing of the gap between polygons i < j: the gap's width (m) and middle (2,) m, the time
    (s, interpolated along the crossing step)."""

    i: int
    j: int
    width: float
    middle: np.ndarray
    time_s: float


def gap_crossings(footprints: list[np.ndarray], p_xy: np.ndarray, t: np.ndarray,
                  max_width: float) -> list[GapCrossing]:
    """Each crossing by the path `p_xy` (T, 2; m) at times `t` (T,; s) of the segment between two polygons'
    closest points, where they are less than `max_width` (m) apart but do not touch; i, j index `footprints`."""
    out = []
    for i, a in enumerate(footprints):
        for j in range(i + 1, len(footprints)):
            qa, qb = closest_points(a, footprints[j])
            width = float(np.linalg.norm(qb - qa))
            if not 1e-9 < width < max_width:
                continue
            for k in range(len(p_xy) - 1):
                if not segments_cross(p_xy[k], p_xy[k + 1], qa, qb):
                    continue
                u, r = qb - qa, p_xy[k:k + 2] - qa
                d = np.abs(u[0] * r[:, 1] - u[1] * r[:, 0]) / width  # the two samples' distances to the gap's line
                out.append(GapCrossing(i, j, width, 0.5 * (qa + qb),
                                       float(t[k] + (t[k + 1] - t[k]) * d[0] / max(d.sum(), 1e-12))))
    return out


def polygon_problem(vertices: np.ndarray) -> str | None:
    """Why `vertices` is not a simple convex polygon, or None when it is one (either orientation)."""
    v = np.asarray(vertices, float)
    if v.ndim != 2 or v.shape[1] != 2 or len(v) < 3:
        return "needs at least 3 vertices [x, y]"
    m = len(v)
    edges = np.roll(v, -1, axis=0) - v
    if np.any(np.linalg.norm(edges, axis=1) < 1e-9):
        return "has repeated consecutive vertices"
    for i in range(m):
        for j in range(i + 2, m):
            if i == 0 and j == m - 1:
                continue
            if segments_cross(v[i], v[(i + 1) % m], v[j], v[(j + 1) % m], proper=True):
                return f"is self-intersecting (edges {i} and {j} cross)"
    cross = edges[:, 0] * np.roll(edges, -1, axis=0)[:, 1] - edges[:, 1] * np.roll(edges, -1, axis=0)[:, 0]
    if not (np.all(cross > 1e-12) or np.all(cross < -1e-12)):
        return "is not convex"
    return None


def counter_clockwise(vertices: np.ndarray) -> np.ndarray:
    """The same polygon with counter-clockwise vertex order."""
    v = np.asarray(vertices, float)
    return v if polygon_area(v) > 0 else v[::-1].copy()


def signed_distance_polygon(points: np.ndarray, vertices: np.ndarray) -> np.ndarray:
    """Signed distance (m) from 2D points (..., 2) to a convex CCW polygon: negative inside."""
    p = np.asarray(points, float)
    v = np.asarray(vertices, float)
    a = v
    b = np.roll(v, -1, axis=0)
    ab = b - a
    rel = p[..., None, :] - a  # (..., M, 2)
    t = np.clip(np.einsum("...mk,mk->...m", rel, ab) / np.einsum("mk,mk->m", ab, ab), 0.0, 1.0)
    closest = a + t[..., None] * ab
    dist = np.linalg.norm(p[..., None, :] - closest, axis=-1).min(axis=-1)
    normals = np.stack([ab[:, 1], -ab[:, 0]], axis=1) / np.linalg.norm(ab, axis=1)[:, None]
    inside = np.all(np.einsum("...mk,mk->...m", rel, normals) <= 0.0, axis=-1)
    return np.where(inside, -dist, dist)


def prism_distance(d_xy: np.ndarray, d_z: np.ndarray) -> np.ndarray:
    """Signed distance (m) to a vertical extrusion (prism, cylinder) from the planar one d_xy to its floor
    section and d_z = max(z - height, -z): exact for any convex section."""
    outside = np.hypot(np.maximum(d_xy, 0.0), np.maximum(d_z, 0.0))
    return outside + np.minimum(np.maximum(d_xy, d_z), 0.0)


def signed_distance_prism(points: np.ndarray, vertices: np.ndarray, height: float) -> np.ndarray:
    """Signed distance (m) from 3D points (..., 3) to the prism `vertices` x [0, height]: negative inside."""
    p = np.asarray(points, float)
    d_xy = signed_distance_polygon(p[..., :2], vertices)
    return prism_distance(d_xy, np.maximum(p[..., 2] - height, -p[..., 2]))
