"""One robot's arm for the control analysis: a standalone plant on a fixed or a mobile base, its
dynamics terms, and its simulation under a joint-space law (`mmtrack.sim.control.ControlLaw`).

Torques and disturbances enter through the plant's applied generalised force port: ideal
actuators without effort limits, as the analysis of `mmtrack.evaluation.lyapunov` assumes. Vectors are in
the paper's coordinate order [base x, y, yaw, joints 1..n] (fixed base: joints 1..n).
"""
from __future__ import annotations

import copy
from dataclasses import dataclass, field
from typing import Callable

import numpy as np
from pydrake.autodiffutils import AutoDiffXd, ExtractGradient
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator, SimulatorConfig
from pydrake.systems.framework import BasicVector, DiagramBuilder, LeafSystem
from pydrake.systems.primitives import ConstantVectorSource, LogVectorOutput

from mmtrack.config.scenario import ControllerParams, Scenario
from mmtrack.core.disturbances import Disturbance
from mmtrack.core.hold import add_held_reference
from mmtrack.model.arm_model import ArmModel
from mmtrack.model.arms import arm_models
from mmtrack.model.team import BASE_EFFORT, add_mobile_base, mount_on_base, new_plant
from mmtrack.sim.control import ControlLaw, PdGravityLaw, arm_gains


def _arm_plant(scenario: Scenario, arm: ArmModel, mobile: bool, time_step: float) -> tuple[MultibodyPlant, list]:
    """A standalone finalised plant with one `arm` (no geometry), configured like the team's
    (`scenario.simulation.plant`) but with `time_step`; returns it and its joints in paper order."""
    config = copy.deepcopy(scenario.simulation.plant)
    config.time_step = time_step
    plant = new_plant(config)
    model = arm.add(plant, arm.name, collision="none", visual="none")
    if mobile:
        joints, base = add_mobile_base(plant, scenario, model, 0)
        mount_on_base(plant, scenario, arm, model, base)
    else:
        joints = []
        arm.mount(plant, model, plant.world_frame())
    plant.Finalize()
    return plant, joints + arm.joints_of(plant, model)


@dataclass
class Arm:
    """Robot `robot`'s arm on a fixed base (n coordinates, its joints) or a mobile base (3 + n: x, y, yaw,
    joints 1..n).

    `plant` is a standalone plant for the analysis (its own `context`); simulations build
    identical copies (`new_plant`). `time_step` 0 is a continuous plant, else discrete (SAP).
    """

    scenario: Scenario
    mobile: bool = False
    time_step: float = 0.0
    robot: int = 0
    plant: MultibodyPlant = field(init=False, repr=False)
    q_indices: np.ndarray = field(init=False, repr=False)
    v_indices: np.ndarray = field(init=False, repr=False)
    damping: np.ndarray = field(init=False, repr=False)

    def __post_init__(self):
        self.plant, joints = _arm_plant(self.scenario, self.model, self.mobile, self.time_step)
        self.q_indices = np.array([j.position_start() for j in joints])
        self.v_indices = np.array([j.velocity_start() for j in joints])
        self.damping = np.concatenate([j.default_damping_vector() for j in joints])
        self.context = self.plant.CreateDefaultContext()
        self._plant_ad = self.plant.ToAutoDiffXd()
        self._context_ad = self._plant_ad.CreateDefaultContext()

    @property
    def model(self) -> ArmModel:
        """The robot's arm model."""
        return arm_models(self.scenario.team)[self.robot]

    @property
    def n(self) -> int:
        return len(self.q_indices)

    @property
    def q_nominal(self) -> np.ndarray:
        """The ready posture (base at the origin for the mobile arm), paper order."""
        ready = self.model.ready()
        return np.concatenate([np.zeros(3), ready]) if self.mobile else ready

    @property
    def effort_limits(self) -> np.ndarray:
        """The actuators' effort limits (N*m; the base's N, N, N*m as the team's), paper order."""
        arm = np.array(self.model.limits.effort)
        return np.concatenate([BASE_EFFORT, arm]) if self.mobile else arm

    @property
    def q_limits(self) -> tuple[np.ndarray, np.ndarray]:
        """Position limits (lower, upper), paper order (the base's are infinite)."""
        return self.plant.GetPositionLowerLimits()[self.q_indices], self.plant.GetPositionUpperLimits()[self.q_indices]

    def new_plant(self) -> MultibodyPlant:
        return _arm_plant(self.scenario, self.model, self.mobile, self.time_step)[0]

    def set_state(self, q: np.ndarray, v: np.ndarray):
        """Set `context` to (q, v) given in paper order; returns it."""
        x = np.zeros(2 * self.n)
        x[self.q_indices], x[self.n + self.v_indices] = q, v
        self.plant.SetPositionsAndVelocities(self.context, x)
        return self.context

    def dynamics(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """M(q), C(q, v) v, g(q) and Mdot = dM/dt along v, paper order (Mdot by AutoDiff)."""
        plant, ctx = self.plant, self.set_state(q, v)
        iv = self.v_indices
        M = plant.CalcMassMatrix(ctx)[np.ix_(iv, iv)]
        c = plant.CalcBiasTerm(ctx)[iv]
        g = -plant.CalcGravityGeneralizedForces(ctx)[iv]
        q_full, v_full = np.zeros(self.n), np.zeros(self.n)
        q_full[self.q_indices], v_full[self.v_indices] = q, v  # qdot = v: every joint has one dof
        self._plant_ad.SetPositions(self._context_ad, [AutoDiffXd(a, [b]) for a, b in zip(q_full, v_full)])
        M_ad = self._plant_ad.CalcMassMatrix(self._context_ad)
        Mdot = ExtractGradient(M_ad.reshape(-1)).reshape(self.n, self.n)[np.ix_(iv, iv)]
        return M, c, g, Mdot


def make_arm(scenario: Scenario, mobile: bool = False, time_step: float = 0.0, robot: int = 0) -> Arm:
    """Robot `robot`'s arm for the analysis; the mobile base takes `scenario.team.base`."""
    return Arm(scenario, mobile, time_step, robot)



def paper_law(arm: Arm, params: ControllerParams | None = None) -> PdGravityLaw:
    """eq_passage:control with the scenario's gains (or `params`) for this arm."""
    params = params or arm.scenario.controller
    kp, kv = arm_gains(params, arm.model)
    if arm.mobile:
        kp, kv = np.r_[params.kp_base, kp], np.r_[params.kv_base, kv]
    return PdGravityLaw(kp, kv, arm.q_indices, arm.v_indices)


class _ClosedLoop(LeafSystem):
    """Generalised forces tau(x, q_des) + w(t) on the arm's plant (ideal actuators)."""

    def __init__(self, arm: Arm, law: ControlLaw, disturbance: Disturbance | None):
        super().__init__()
        self._arm, self._law, self._w = arm, law, disturbance
        self.state_port = self.DeclareVectorInputPort("state", BasicVector(2 * arm.n))
        self.q_des_port = self.DeclareVectorInputPort("q_des", BasicVector(arm.n))
        self.force_port = self.DeclareVectorOutputPort("generalized_force", BasicVector(arm.n), self._calc)

    def _calc(self, context, output) -> None:
        arm = self._arm
        x = self.state_port.Eval(context)
        arm.plant.SetPositionsAndVelocities(arm.context, x)
        f = self._law(arm.plant, arm.context, self.q_des_port.Eval(context))
        if self._w is not None:
            f = f + self._w(context.get_time())
        out = np.zeros(arm.n)
        out[arm.v_indices] = f
        output.SetFromVector(out)



@dataclass
class Trajectory:
    """Samples of a simulation: time t (K,), q, v, q_des (K, n) in paper order."""

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    q_des: np.ndarray

    @property
    def e(self) -> np.ndarray:
        """e = q - q_des[k] (paper Section 3.4)."""
        return self.q - self.q_des


Reference = np.ndarray | Callable[[float], np.ndarray]


def simulator(diagram, time_step: float, accuracy: float) -> Simulator:
    """A Simulator of `diagram`: error-controlled RK3 at `accuracy` for a continuous plant
    (time_step 0), Drake's default otherwise (a discrete plant needs no integrator)."""
    sim = Simulator(diagram)
    if time_step == 0:
        ApplySimulatorConfig(SimulatorConfig(integration_scheme="runge_kutta3", accuracy=accuracy), sim)
    return sim


def simulate_arm(
    arm: Arm,
    law: ControlLaw,
    q0: np.ndarray,
    v0: np.ndarray | None = None,
    q_des: Reference | None = None,
    update_rate_hz: float | None = None,
    disturbance: Disturbance | None = None,
    duration: float = 2.0,
    sample_dt: float = 1e-3,
    accuracy: float = 1e-8,
) -> Trajectory:
    """Simulate one arm under `law` from (q0, v0), sampled every `sample_dt` s.

    `q_des` is a fixed target (default `arm.q_nominal`) or a reference r(t), zero-order held
    at `update_rate_hz` (None: followed continuously). A continuous plant is integrated with
    error-controlled RK3 at `accuracy`; a discrete one steps at its time step.
    """
    builder = DiagramBuilder()
    plant = builder.AddSystem(arm.new_plant())
    loop = builder.AddSystem(_ClosedLoop(arm, law, disturbance))
    q_des = arm.q_nominal if q_des is None else q_des
    held = None
    if callable(q_des):
        held = add_held_reference(builder, q_des, arm.n, update_rate_hz)
        target = held.output_port
    else:
        target = builder.AddSystem(ConstantVectorSource(np.asarray(q_des, float))).get_output_port()
    builder.Connect(plant.get_state_output_port(), loop.state_port)
    builder.Connect(target, loop.q_des_port)
    builder.Connect(loop.force_port, plant.get_applied_generalized_force_input_port())
    x_log = LogVectorOutput(plant.get_state_output_port(), builder, sample_dt)
    r_log = LogVectorOutput(target, builder, sample_dt)
    diagram = builder.Build()
    sim = simulator(diagram, arm.time_step, accuracy)
    ctx = sim.get_mutable_context()
    if held is not None:
        held.initialize(ctx)
    x0 = np.zeros(2 * arm.n)
    x0[arm.q_indices] = q0
    x0[arm.n + arm.v_indices] = np.zeros(arm.n) if v0 is None else v0
    plant.SetPositionsAndVelocities(plant.GetMyMutableContextFromRoot(ctx), x0)
    sim.AdvanceTo(duration)
    xs = x_log.FindLog(ctx)
    rs = r_log.FindLog(ctx)
    x = xs.data().T
    return Trajectory(xs.sample_times(), x[:, arm.q_indices], x[:, arm.n + arm.v_indices], rs.data().T)


def sample_initial_states(
    arm: Arm,
    count: int,
    joint_error: float = 0.3,
    base_error: tuple[float, float, float] = (0.2, 0.2, 0.3),
    speed: float = 0.5,
    margin: float = 0.1,
    seed: int = 0,
) -> list[tuple[np.ndarray, np.ndarray]]:
    """(q0, v0) pairs: uniform errors around `arm.q_nominal` (rad; base m, m, rad) kept `margin`
    inside the joint limits, and uniform initial velocities up to `speed` (rad/s or m/s)."""
    rng = np.random.default_rng(seed)
    joints = np.full(arm.n - 3 if arm.mobile else arm.n, joint_error)
    scale = np.concatenate([base_error, joints]) if arm.mobile else joints
    lo, hi = arm.q_limits
    out = []
    for _ in range(count):
        q0 = np.clip(arm.q_nominal + rng.uniform(-1, 1, arm.n) * scale, lo + margin, hi - margin)
        out.append((q0, rng.uniform(-speed, speed, arm.n)))
    return out
