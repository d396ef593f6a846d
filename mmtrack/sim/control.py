"""Joint PD + gravity compensation, the paper's eq_passage:control (Section 3.4).

    tau_i(t) = -K_p (q_i(t) - q_i,des[k]) - K_v qdot_i(t) + g_i(q_i(t)),   t in [t_k, t_k+1)

for every robot's base (x, y, yaw) and arm joints. q_des is an input held constant between
IK updates by whatever feeds it (a zero-order hold in the closed loop). g(q) is the
gravity term of M(q) qddot + C qdot + g(q) = tau, i.e. minus Drake's gravity generalised
forces, evaluated on the robots' own bodies only (the paper's law knows nothing of the
object's weight: see `ControllerParams.object_weight_feedforward`).

Implementation: by default (`pd_implementation: implicit`) the PD terms run inside the plant as
its joint-actuator PD controllers, which the discrete SAP solver integrates implicitly; the law
is the same, but a 1 ms step stays stable with stiff gains where the explicit form (the whole
law computed here and held over the step) is not. `explicit` keeps the textbook form.

The law is also a plain function (`ControlLaw`, `PdGravityLaw`) for the analysis of
`mmtrack.evaluation.lyapunov`, which swaps in other laws.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import JacobianWrtVariable
from pydrake.systems.controllers import InverseDynamics
from pydrake.systems.framework import BasicVector, Diagram, DiagramBuilder, LeafSystem
from pydrake.systems.primitives import Adder, MatrixGain, Multiplexer, PassThrough

from mmtrack.config.scenario import ControllerParams, ScenarioError, TeamSpec
from mmtrack.core.unicycle import pursuit_turn
from mmtrack.model.arm_model import ArmModel
from mmtrack.model.arms import arm_models
from mmtrack.model.team import Team


def arm_gains(params: ControllerParams, arm: ArmModel) -> tuple[np.ndarray, np.ndarray]:
    """The arm's K_p, K_v diagonals (n,): `controller.kp_arm`, `kv_arm` where given, else the model's.
    Raises ScenarioError when an override's length is not the arm's joint count."""
    out = []
    for name, default in (("kp_arm", arm.kp), ("kv_arm", arm.kv)):
        given = getattr(params, name)
        if given is not None and len(given) != arm.n_joints:
            raise ScenarioError(f"controller.{name}", f"{len(given)} gains for the {arm.name}'s {arm.n_joints} joints")
        out.append(np.array(default if given is None else given, float))
    return out[0], out[1]


def gains(params: ControllerParams, team: TeamSpec, n_robots: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Diagonals of K_p and K_v for the team's first `n_robots` robots (default all), paper order
    [base x, y, yaw, arm 1..n] per robot, each arm's from `arm_gains`."""
    arm = [arm_gains(params, a) for a in arm_models(team)[:n_robots]]
    kp = np.concatenate([np.concatenate([params.kp_base, kp]) for kp, _ in arm])
    kv = np.concatenate([np.concatenate([params.kv_base, kv]) for _, kv in arm])
    return kp, kv


def scaled_params(params: ControllerParams, arm: ArmModel, kp_scale: float = 1.0,
                  kv_scale: float | None = None) -> ControllerParams:
    """Gains for `arm` scaled: K_p by kp_scale, K_v by kv_scale (default sqrt(kp_scale): same damping ratio);
    the arm's gains become explicit overrides."""
    kv_scale = math.sqrt(kp_scale) if kv_scale is None else kv_scale
    kp_arm, kv_arm = arm_gains(params, arm)
    return dataclasses.replace(
        params,
        kp_base=tuple(kp_scale * np.asarray(params.kp_base)),
        kp_arm=tuple(kp_scale * kp_arm),
        kv_base=tuple(kv_scale * np.asarray(params.kv_base)),
        kv_arm=tuple(kv_scale * kv_arm),
    )


def gravity_torques(plant: MultibodyPlant, context, v_indices: np.ndarray) -> np.ndarray:
    """g(q) of the dynamics at `context` for the velocities `v_indices`, in that order."""
    return -plant.CalcGravityGeneralizedForces(context)[v_indices]


def pd_gravity_torques(
    plant, context, q_des: np.ndarray, kp: np.ndarray, kv: np.ndarray, q_indices: np.ndarray, v_indices: np.ndarray
) -> np.ndarray:
    """tau of eq_passage:control at the plant state in `context`, for the coordinates `q_indices`
    (velocities `v_indices`) in that order; K_p, K_v diagonals and q_des in the same order."""
    q, v = plant.GetPositions(context), plant.GetVelocities(context)
    return -kp * (q[q_indices] - q_des) - kv * v[v_indices] + gravity_torques(plant, context, v_indices)


def drive_forces(b: np.ndarray, v_b: np.ndarray, yaw: np.ndarray, b_des: np.ndarray, kp: np.ndarray,
                 kv: np.ndarray, limit: float = math.inf) -> np.ndarray:
    """A differential base's drive: eq_passage:control's PD force on the base's x, y, f = -K_p (b - b_des) - K_v v_b,
    projected on the heading h = (cos yaw, sin yaw) and clipped, F = clip(h . f, +-limit) h (N,) per base, world
    frame. b, v_b, b_des (N, 2) m, m/s; yaw (N,) rad; kp, kv (2,) the x, y gains; limit N; returns (N, 2) N."""
    f = -kp * (b - b_des) - kv * v_b
    h = np.stack([np.cos(yaw), np.sin(yaw)], axis=-1)
    return np.clip(np.sum(f * h, axis=-1), -limit, limit)[:, None] * h


_STEER_U0 = 0.03  # m/s: below -u0 along its heading a base counts as driving backwards (`steering`)


def steering(b: np.ndarray, v_b: np.ndarray, yaw: np.ndarray, b_des: np.ndarray, yaw_des: np.ndarray,
             lookahead: float, max_turn: float) -> np.ndarray:
    """A differential base's turn delta (N,) rad of its yaw set point toward its target b_des: the `pursuit_turn`
    from b along yaw_des, the way the base moves along its heading h(yaw) (forward when still:
    s = tanh((h . v_b + u0) / u0), u0 = 3 cm/s), so that the drive (`drive_forces`) takes a sideways error back
    in. b, v_b, b_des (N, 2) m, m/s; yaw, yaw_des (N,) rad; lookahead m; max_turn rad."""
    u = np.sum(np.stack([np.cos(yaw), np.sin(yaw)], axis=-1) * v_b, axis=-1)
    return pursuit_turn(b, b_des, yaw_des, lookahead, max_turn, np.tanh((u + _STEER_U0) / _STEER_U0))


class ControlLaw(Protocol):
    """A joint-space law tau = law(plant, context, q_des) (paper order) with diagonal gains.

    `kp` defines V_i = 1/2 edot' M edot + 1/2 e' K_p e and `kv` the bound -edot' K_v edot.
    """

    kp: np.ndarray
    kv: np.ndarray

    def __call__(self, plant: MultibodyPlant, context, q_des: np.ndarray) -> np.ndarray: ...


@dataclass
class PdGravityLaw:
    """The paper's eq_passage:control: tau = -K_p (q - q_des) - K_v qdot + g(q)."""

    kp: np.ndarray
    kv: np.ndarray
    q_indices: np.ndarray
    v_indices: np.ndarray

    def __call__(self, plant: MultibodyPlant, context, q_des: np.ndarray) -> np.ndarray:
        return pd_gravity_torques(plant, context, q_des, self.kp, self.kv, self.q_indices, self.v_indices)


@dataclass
class SaturatedLaw:
    """`law`'s torques clipped to the actuators' effort limits, |tau_k| <= limit_k (N*m or N), as
    the plant applies them (its PD actuators clamp to the URDF's limits). Saturation breaks the
    paper's bound: V_dot = -edot' K_v edot + edot' (tau_sat - tau), positive where a saturated
    joint brakes (see `mmtrack.evaluation.lyapunov.saturation_study`)."""

    law: ControlLaw
    limit: np.ndarray

    @property
    def kp(self) -> np.ndarray:
        return self.law.kp

    @property
    def kv(self) -> np.ndarray:
        return self.law.kv

    def __call__(self, plant: MultibodyPlant, context, q_des: np.ndarray) -> np.ndarray:
        return np.clip(self.law(plant, context, q_des), -self.limit, self.limit)


class PdGravityController(Diagram):
    """eq_passage:control for the whole team.

    Input `state`: the plant's full state [q; v]. Input `q_des`: the robots' desired
    coordinates (N n_q, robot-major, paper order). Output `actuation`: the plant's actuation
    vector. With `pd_implementation: implicit` the K_p, K_v terms are the plant's own
    joint-actuator PD controllers (the station gives `add_team` their gains, `gains`): `actuation` then
    carries only g(q), and one output `desired_state_i` per robot gives [q_des_i; 0] in that
    model's actuator order; all of it runs in Drake's C++ systems (`InverseDynamics` in gravity
    compensation mode, `MatrixGain`s), since it is evaluated at every plant step. `explicit` and
    the feed-forward run in Python (`_ActuationLeaf`). `mmtrack.sim.station` wires either form.
    With `object_weight_feedforward`, each hand also pushes up with 1/N of the object's
    weight (tau += J_i^T f_i), which removes the static sag the paper's law leaves.
    `torques` evaluates the whole law (for the judge's commanded torques).

    Differential bases (`team.base.drive`): the base's x and y actuators have no PD gains in the plant; the law's
    PD force on x, y is applied only along the heading (`drive_forces`, clipped to `team.base.drive_force_limit`
    in `actuation`, unclipped in `torques`), computed here in Python at every plant step and added to the
    actuation; the yaw keeps its PD.

    `measured`: the `state` input is a reading, not the truth (`mmtrack.sim.perturbations.MeasuredState`);
    g(q) and the explicit law use it as they are; the implicit form, whose PD terms the plant computes on
    its true state, takes the reading's error on input `measurement_error` and shifts the set points by it,
    which makes its PD terms the law on the reading, -K_p (q + e_q - q_des) - K_v (v + e_v), in the implicit
    form's own discretisation (`measurement_error_port`; None otherwise).
    Gravity compensation is computed on a context of the plant of its own, with the plant's default
    (nominal) masses, whatever masses the simulated context holds (`mmtrack.sim.perturbations`).
    """

    def __init__(self, team: Team, params: ControllerParams, measured: bool = False):
        super().__init__()
        self._plant = team.plant
        self._context = team.plant.CreateDefaultContext()
        self._team = team
        self._q_idx = team.q_indices
        self._v_idx = team.v_indices
        self._u_idx = team.actuator_indices
        self.kp, self.kv = gains(params, team.scenario.team)
        self.implicit = params.pd_implementation == "implicit"
        self._feedforward = params.object_weight_feedforward
        base = team.scenario.team.base
        self.differential = base.drive == "differential"
        self._drive_limit = base.drive_force_limit
        ik = team.scenario.ik
        self._steer = (ik.steer_lookahead, math.radians(ik.steer_max_deg))
        self._xy = np.array([s.start for s in team.slices])[:, None] + np.array([0, 1])  # (N, 2) base x, y
        plant, builder = team.plant, DiagramBuilder()
        q_des = builder.AddSystem(PassThrough(len(self._q_idx)))
        builder.ExportInput(q_des.get_input_port(), "q_des")
        targets = q_des.get_output_port()
        if self.implicit and not self._feedforward:
            g = builder.AddSystem(InverseDynamics(plant, InverseDynamics.InverseDynamicsMode.kGravityCompensation))
            select = np.zeros((plant.num_actuators(), plant.num_velocities()))
            select[self._u_idx, self._v_idx] = 1.0
            to_actuators = builder.AddSystem(MatrixGain(select))
            builder.Connect(g.get_output_port_generalized_force(), to_actuators.get_input_port())
            builder.ExportInput(g.get_input_port_estimated_state(), "state")
            actuation = to_actuators.get_output_port()
            if self.differential:
                steer = builder.AddSystem(_ActuationLeaf(self.steered, plant, len(self._q_idx), len(self._q_idx)))
                builder.Connect(targets, steer.q_des_port)
                builder.ConnectInput("state", steer.state_port)
                targets = steer.actuation_port
                drive = builder.AddSystem(_ActuationLeaf(self.drive_actuation, plant, len(self._q_idx)))
                builder.Connect(targets, drive.q_des_port)
                builder.ConnectInput("state", drive.state_port)
                total = builder.AddSystem(Adder(2, plant.num_actuators()))
                builder.Connect(actuation, total.get_input_port(0))
                builder.Connect(drive.actuation_port, total.get_input_port(1))
                actuation = total.get_output_port()
            builder.ExportOutput(actuation, "actuation")
        else:
            leaf = builder.AddSystem(_ActuationLeaf(self.actuation, plant, len(self._q_idx)))
            builder.Connect(q_des.get_output_port(), leaf.q_des_port)
            builder.ExportInput(leaf.state_port, "state")
            builder.ExportOutput(leaf.actuation_port, "actuation")
        if self.implicit:
            self._add_desired_states(builder, targets, measured)
        builder.BuildInto(self)
        self.measurement_error_port = self.GetInputPort("measurement_error") if self.implicit and measured else None
        self.state_port = self.GetInputPort("state")
        self.q_des_port = self.GetInputPort("q_des")
        self.actuation_port = self.GetOutputPort("actuation")
        self.desired_state_ports = [self.GetOutputPort(f"desired_state_{r.index}") for r in team.robots
                                    ] if self.implicit else []

    def _add_desired_states(self, builder: DiagramBuilder, source, measured: bool) -> None:
        """The outputs desired_state_i, [q_des_i; 0] in robot i's actuator order, q_des from the output port
        `source` (the targets, `steered` for differential bases); `measured`: minus the input
        `measurement_error` [e_q; e_v] (2 N n_q, paper order), [q_des_i - e_q,i; -e_v,i], so that the
        plant's PD terms -K_p (q - q_d) - K_v (v - v_d) act on the reading q + e_q, v + e_v."""
        n = len(self._q_idx)
        if measured:
            mux = builder.AddSystem(Multiplexer([n, 2 * n]))
            builder.Connect(source, mux.get_input_port(0))
            builder.ExportInput(mux.get_input_port(1), "measurement_error")
            source = mux.get_output_port(0)
        for r, rows in zip(self._team.robots, self._team.slices):
            order = np.argsort(r.actuator_indices)  # paper order -> the model's actuator order
            D = np.zeros((2 * r.n_q, n))
            D[np.arange(r.n_q), rows.start + order] = 1.0
            if measured:
                D_v = np.zeros((2 * r.n_q, n))
                D_v[r.n_q + np.arange(r.n_q), rows.start + order] = 1.0
                D = np.hstack([D, -D, -D_v])
            desired = builder.AddSystem(MatrixGain(D))
            builder.Connect(source, desired.get_input_port())
            builder.ExportOutput(desired.get_output_port(), f"desired_state_{r.index}")

    def torques(self, x: np.ndarray, q_des: np.ndarray, drive_limit: float = math.inf) -> np.ndarray:
        """tau (N n_q,) of eq_passage:control at plant state x, paper order (the whole law; a differential
        base's x, y: its drive along the heading, clipped to `drive_limit` N, toward the `steered` targets)."""
        if self.differential:
            q_des = self.steered(x, q_des)
        self._plant.SetPositionsAndVelocities(self._context, x)
        tau = pd_gravity_torques(self._plant, self._context, q_des, self.kp, self.kv, self._q_idx, self._v_idx)
        if self._feedforward:
            tau += self._object_weight_torques()[self._v_idx]
        if self.differential:
            tau[self._xy] = self._drive(x, q_des, drive_limit) + gravity_torques(self._plant, self._context,
                                                                                self._v_idx)[self._xy]
        return tau

    def _drive(self, x: np.ndarray, q_des: np.ndarray, limit: float) -> np.ndarray:
        """`drive_forces` of every base at plant state x and targets q_des (N n_q,): (N, 2) N."""
        q, v = x[self._q_idx], x[self._plant.num_positions() + self._v_idx]
        return drive_forces(q[self._xy], v[self._xy], q[self._xy[:, 0] + 2], q_des[self._xy], self.kp[:2],
                            self.kv[:2], limit)

    def steered(self, x: np.ndarray, q_des: np.ndarray) -> np.ndarray:
        """The targets q_des (N n_q,) with each differential base's yaw turned by its `steering` at plant state x
        and its arm's joint 1 turned back as much (the arm stands on the yaw axis: its pose stays)."""
        q, v = x[self._q_idx], x[self._plant.num_positions() + self._v_idx]
        yaw = self._xy[:, 0] + 2
        delta = steering(q[self._xy], v[self._xy], q[yaw], q_des[self._xy], q_des[yaw], *self._steer)
        out = q_des.copy()
        out[yaw] += delta
        out[yaw + 1] -= delta
        return out

    def drive_actuation(self, x: np.ndarray, q_des: np.ndarray) -> np.ndarray:
        """The differential bases' drive forces (`drive_forces`, clipped) by actuator index, 0 elsewhere."""
        u = np.zeros(self._plant.num_actuators())
        u[self._u_idx[self._xy]] = self._drive(x, q_des, self._drive_limit)
        return u

    def actuation(self, x: np.ndarray, q_des: np.ndarray) -> np.ndarray:
        """The `actuation` output at plant state x and targets q_des (N n_q,), by actuator index:
        g(q) (and the feed-forward, and a differential base's drive) in the implicit form, whose PD terms
        the plant adds; the whole law in the explicit form."""
        if self.implicit:
            self._plant.SetPositionsAndVelocities(self._context, x)
            tau = gravity_torques(self._plant, self._context, self._v_idx)
            if self._feedforward:
                tau += self._object_weight_torques()[self._v_idx]
        else:
            tau = self.torques(x, q_des, self._drive_limit)
        u = np.zeros(self._plant.num_actuators())
        u[self._u_idx] = tau
        if self.implicit and self.differential:
            u += self.drive_actuation(x, q_des)
        return u

    def _object_weight_torques(self) -> np.ndarray:
        plant, team = self._plant, self._team
        m_o = plant.CalcTotalMass(self._context, [team.object_body.model_instance()])
        f_W = -m_o * plant.gravity_field().gravity_vector() / team.n
        tau = np.zeros(plant.num_velocities())
        for r in team.robots:
            J = plant.CalcJacobianTranslationalVelocity(
                self._context, JacobianWrtVariable.kV, r.E, np.zeros(3), plant.world_frame(), plant.world_frame()
            )
            tau += J.T @ f_W
        return tau


class _ActuationLeaf(LeafSystem):
    """A Python part of `PdGravityController`: `fn(state, q_des)`, by actuator index
    (`PdGravityController.actuation`, or `drive_actuation` beside the implicit form), or of `n_out` entries
    (`steered`: the targets, paper order)."""

    def __init__(self, fn, plant: MultibodyPlant, n_q: int, n_out: int | None = None):
        super().__init__()
        self._fn = fn
        self.state_port = self.DeclareVectorInputPort("state", BasicVector(plant.num_multibody_states()))
        self.q_des_port = self.DeclareVectorInputPort("q_des", BasicVector(n_q))
        n_out = plant.num_actuators() if n_out is None else n_out
        self.actuation_port = self.DeclareVectorOutputPort("actuation", BasicVector(n_out), self._calc)

    def _calc(self, context, output) -> None:
        output.SetFromVector(self._fn(self.state_port.Eval(context), self.q_des_port.Eval(context)))
