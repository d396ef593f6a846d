"""A unicycle's sideways step, shared by the footprint planner's nonholonomic rows (eq. 12's equality
constraint), the IK's band on differential bases and the tyres: world frame, headings psi (rad) from +x."""
from __future__ import annotations

import numpy as np


def lateral_unit(psi: np.ndarray) -> np.ndarray:
    """n (..., 2) = (-sin psi, cos psi): the lateral unit vector at heading psi (...,) rad."""
    return np.stack([-np.sin(psi), np.cos(psi)], axis=-1)


def lateral_step(db: np.ndarray, psi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The sideways part e = n(psi) . db (...,) m of steps db (..., 2) m at headings psi (...,) rad, and
    de/dpsi (...,) m/rad; de/d(db) is n(psi) (`lateral_unit`). A unicycle's step along its mid-step heading
    has e = 0."""
    sn, cs = np.sin(psi), np.cos(psi)
    return -sn * db[..., 0] + cs * db[..., 1], -(cs * db[..., 0] + sn * db[..., 1])


def pursuit_turn(b: np.ndarray, b_des: np.ndarray, psi_des: np.ndarray, lookahead: float, max_turn: float,
                 direction: np.ndarray | float = 1.0) -> np.ndarray:
    """A pure-pursuit steer: the turn delta (...,) rad of a unicycle's heading psi_des (...,) rad that takes it from
    b (..., 2) m back onto b_des (..., 2) m while it moves on along psi_des (direction +1; -1 backwards),
    delta = atan(direction * n(psi_des) . (b_des - b) / lookahead), clipped to +-max_turn rad; lookahead m."""
    e_n = np.sum(lateral_unit(psi_des) * (b_des - b), axis=-1)
    return np.clip(np.arctan2(direction * e_n, lookahead), -max_turn, max_turn)
