"""A differential base's tyres: lateral motion resisted as a viscous slip (docs/physics.md, "The differential base").

Frames: W the world, B_i base i (x-axis its heading). With h = (cos yaw, sin yaw) the heading and
n = (-sin yaw, cos yaw) the lateral unit vector in W, the tyres push on the base with

    F_lat = -c (n . v_B) n        (N, world frame, through the base's centre)

v_B the base's planar velocity (the base x, y joints' rates, world axes) and c `team.base.lateral_damping`
(N*s/m): the linear, low-speed form of a tyre's side force. Along the heading they are free (the drive
pushes there, `mmtrack.sim.control.drive_forces`). The force is the plant's state at the step's start held
over the step (explicit), stable while c * time_step stays below the base's mass (`check_world`).
"""
from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, Context, LeafSystem

from mmtrack.core.unicycle import lateral_unit
from mmtrack.model.team import Team


def tyre_forces(v_B: np.ndarray, yaw: np.ndarray, c: float) -> np.ndarray:
    """F_lat = -c (n . v_B) n (N, 2) N for base velocities v_B (N, 2) m/s at headings yaw (N,) rad, c N*s/m."""
    n = lateral_unit(yaw)
    return -c * np.sum(n * v_B, axis=-1)[:, None] * n


class TyreForces(LeafSystem):
    """The team's tyres. Input `state`: the plant's [q; v]. Output `generalized_force` (nv,): `tyre_forces` on
    every base's x, y velocities (a world-axis prismatic joint's generalised force is the world force along
    it), 0 elsewhere."""

    def __init__(self, team: Team):
        super().__init__()
        plant = team.plant
        self._nq, self._nv = plant.num_positions(), plant.num_velocities()
        self._c = team.scenario.team.base.lateral_damping
        self._xy_v = np.array([r.v_indices[:2] for r in team.robots])  # (N, 2)
        self._yaw_q = np.array([r.q_indices[2] for r in team.robots])  # (N,)
        self.state_port = self.DeclareVectorInputPort("state", BasicVector(plant.num_multibody_states()))
        self.generalized_force_port = self.DeclareVectorOutputPort("generalized_force", BasicVector(self._nv),
                                                                   self._calc)

    def _calc(self, context: Context, output) -> None:
        x = self.state_port.Eval(context)
        tau = np.zeros(self._nv)
        tau[self._xy_v] = tyre_forces(x[self._nq + self._xy_v], x[self._yaw_q], self._c)
        output.SetFromVector(tau)
