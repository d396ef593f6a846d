"""Joint PD + gravity compensation, the paper's eq_passage:control (Section 4.4).

    tau_i(t) = -K_p (q_i(t) - q_i,des[k]) - K_v qdot_i(t) + g_i(q_i(t)),   t in [t_k, t_k+1)

for every robot's base (x, y, yaw) and arm joints. q_des is an input held constant between
IK updates by whatever feeds it (a zero-order hold in the closed loop). g(q) is the
gravity term of M(q) qddot + C qdot + g(q) = tau, i.e. minus Drake's gravity generalised
forces, evaluated on the robots' own bodies only (the paper's law knows nothing of the
object's weight: see `object_weight_feedforward`).

Implementation: by default (`pd_implementation: implicit`) the PD terms run inside the plant as
its joint-actuator PD controllers, which the discrete SAP solver integrates implicitly; the law
is the same, but a 1 ms step stays stable with stiff gains where the explicit form (the whole
law computed here and held over the step) is not. `explicit` keeps the textbook form.
"""
from __future__ import annotations

import numpy as np
from pydrake.multibody.tree import JacobianWrtVariable
from pydrake.systems.framework import BasicVector, LeafSystem

from mmtrack.scenario import ControllerParams, Scenario
from mmtrack.team import Team, add_team


def gains(params: ControllerParams, n_robots: int) -> tuple[np.ndarray, np.ndarray]:
    """Diagonals of K_p and K_v for all robots, paper order [base x, y, yaw, arm 1..7] per robot."""
    kp = np.concatenate([params.kp_base, params.kp_arm])
    kv = np.concatenate([params.kv_base, params.kv_arm])
    return np.tile(kp, n_robots), np.tile(kv, n_robots)


def pd_gravity_torques(
    plant, context, q_des: np.ndarray, kp: np.ndarray, kv: np.ndarray, q_indices: np.ndarray, v_indices: np.ndarray
) -> np.ndarray:
    """tau of eq_passage:control at the plant state in `context`, for the coordinates `q_indices`
    (velocities `v_indices`) in that order; K_p, K_v diagonals and q_des in the same order."""
    q, v = plant.GetPositions(context), plant.GetVelocities(context)
    g = -plant.CalcGravityGeneralizedForces(context)
    return -kp * (q[q_indices] - q_des) - kv * v[v_indices] + g[v_indices]


class PdGravityController(LeafSystem):
    """eq_passage:control for the whole team.

    Input `state`: the plant's full state [q; v]. Input `q_des`: the robots' desired
    coordinates (10 N, robot-major, paper order). Output `actuation`: the plant's actuation
    vector. With `pd_implementation: implicit` (ControllerParams) the K_p, K_v terms are the
    plant's own joint-actuator PD controllers (build the team with `pd_gains=gains(...)`):
    `actuation` then carries only g(q), and one output `desired_state_i` per robot gives
    [q_des_i; 0] in that model's actuator order. `add_controlled_team` builds and wires either form.
    With `object_weight_feedforward`, each hand also pushes up with 1/N of the object's
    weight (tau += J_i^T f_i), which removes the static sag the paper's law leaves.
    """

    def __init__(self, team: Team, params: ControllerParams, object_weight_feedforward: bool = False):
        super().__init__()
        self._plant = team.plant
        self._context = team.plant.CreateDefaultContext()
        self._team = team
        self._q_idx = team.q_indices
        self._v_idx = team.v_indices
        self._u_idx = team.actuator_indices
        self.kp, self.kv = gains(params, team.n)
        self.implicit = params.pd_implementation == "implicit"
        self._feedforward = object_weight_feedforward and team.object_body is not None
        nx = team.plant.num_multibody_states()
        self.DeclareVectorInputPort("state", BasicVector(nx))
        self.DeclareVectorInputPort("q_des", BasicVector(len(self._q_idx)))
        self.DeclareVectorOutputPort("actuation", BasicVector(team.plant.num_actuators()), self._calc)
        if self.implicit:
            for r in team.robots:
                order = np.argsort(r.actuator_indices)  # paper order -> the model's actuator order
                self.DeclareVectorOutputPort(
                    f"desired_state_{r.index}", BasicVector(20),
                    lambda context, output, i=r.index, order=order: output.SetFromVector(
                        np.concatenate([self.get_input_port(1).Eval(context)[10 * i : 10 * i + 10][order], np.zeros(10)])
                    ),
                )

    def torques(self, x: np.ndarray, q_des: np.ndarray) -> np.ndarray:
        """tau (10 N,) of eq_passage:control at plant state x, paper order (the whole law)."""
        self._plant.SetPositionsAndVelocities(self._context, x)
        tau = pd_gravity_torques(self._plant, self._context, q_des, self.kp, self.kv, self._q_idx, self._v_idx)
        if self._feedforward:
            tau += self._object_weight_torques()[self._v_idx]
        return tau

    def _object_weight_torques(self) -> np.ndarray:
        plant, team = self._plant, self._team
        m_o = plant.CalcTotalMass(self._context, [team.object_body.model_instance()])
        f_W = np.array([0.0, 0.0, m_o * 9.81 / team.n])
        tau = np.zeros(plant.num_velocities())
        for r in team.robots:
            J = plant.CalcJacobianTranslationalVelocity(
                self._context, JacobianWrtVariable.kV, r.E, np.zeros(3), plant.world_frame(), plant.world_frame()
            )
            tau += J.T @ f_W
        return tau

    def _calc(self, context, output) -> None:
        x = self.get_input_port(0).Eval(context)
        if self.implicit:
            self._plant.SetPositionsAndVelocities(self._context, x)
            tau = -self._plant.CalcGravityGeneralizedForces(self._context)[self._v_idx]
            if self._feedforward:
                tau += self._object_weight_torques()[self._v_idx]
        else:
            tau = self.torques(x, self.get_input_port(1).Eval(context))
        u = np.zeros(self._plant.num_actuators())
        u[self._u_idx] = tau
        output.SetFromVector(u)


def add_controlled_team(builder, scenario: Scenario, object_weight_feedforward: bool = False,
                        **team_kw) -> tuple[Team, PdGravityController]:
    """The team (`add_team(builder, scenario, **team_kw)`, with the plant's PD gains when the
    controller is implicit) and its `PdGravityController`, wired plant state -> controller ->
    actuation (and desired states). The caller connects q_des to the controller's input 1."""
    params = scenario.controller
    implicit = params.pd_implementation == "implicit"
    team = add_team(builder, scenario, pd_gains=gains(params, scenario.team.n_robots) if implicit else None, **team_kw)
    controller = builder.AddSystem(PdGravityController(team, params, object_weight_feedforward))
    plant = team.plant
    builder.Connect(plant.get_state_output_port(), controller.get_input_port(0))
    builder.Connect(controller.get_output_port(0), plant.get_actuation_input_port())
    if implicit:
        for r in team.robots:
            builder.Connect(controller.GetOutputPort(f"desired_state_{r.index}"), plant.get_desired_state_input_port(r.model))
    return team, controller
