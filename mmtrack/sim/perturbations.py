"""Perturbations of the team's closed loop: the scenario's `perturbations` section (all off by
default), as Drake systems and functions of time. `mmtrack.sim.station` wires the physical ones,
`mmtrack.sim.closed_loop.IKUpdate` the IK's timing.

Frames (monogram notation): W the world, O the object's body frame, its origin Oo the object's
centre of mass.

- Input disturbances w(t) of Section 3.4, M qddot + C qdot + g = tau + w (N*m per arm joint, N per
  base x / y, N*m per base yaw): `InputDisturbance`, into the plant's applied generalised force input,
  beside the actuation (the actuators' effort limits clamp tau, not w).
- The object's push and persistent wrench F_Oo_W (torque N*m, force N, at Oo, expressed in W):
  `ObjectWrench`, into the plant's applied spatial force input (Drake's `ExternallyAppliedSpatialForce`).
- Measurement noise and quantisation of the robots' coordinates (rad or m, rad/s or m/s):
  `MeasuredState`, between the plant's state and the controller; the judge reads the true state.
- Model error: `Perturbations.apply_model_error` scales the object's and the robots' mass parameters
  in a plant context; the controller's gravity term is computed on its own context of the plant with
  the default, nominal parameters (`mmtrack.sim.control`), so it keeps the nominal model.
- IK timing: `Perturbations.latency_s` and `Perturbations.dropped` (an update lost, the previous
  target held).

Every random signal is a function of (seed, its stream, the plant step n or the IK update k) only:
a run's perturbations are the same from any fresh context, the same seed gives the same run.
`Perturbations.report` states what a run was given and what it got.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.plant import ExternallyAppliedSpatialForce
from pydrake.multibody.tree import SpatialInertia
from pydrake.systems.framework import BasicVector, Context, LeafSystem

from mmtrack.config.scenario import PerturbationsParams, TeamSpec
from mmtrack.core.disturbances import Disturbance, make_disturbance
from mmtrack.model.arms import BASE_JOINTS, robot_sizes
from mmtrack.model.team import Team

# Random streams of one `perturbations.seed`, one per kind.
_DISTURBANCE, _MEASUREMENT, _DROPS = 1, 2, 3


def _stream_seed(seed: int, stream: int) -> int:
    """An integer seed of `stream` under `seed` (independent streams)."""
    return int(np.random.SeedSequence((seed, stream)).generate_state(1)[0])


def input_disturbance(params: PerturbationsParams, team: TeamSpec) -> Disturbance | None:
    """The section's w(t) on the robots' coordinates (robot-major paper order), None when it is off."""
    d = params.input_disturbance
    bounds = np.concatenate([[d.base_xy, d.base_xy, d.base_yaw] + [d.joints] * (n_q - len(BASE_JOINTS))
                             for n_q in robot_sizes(team)])
    if d.kind == "none" or not bounds.any():
        return None
    return make_disturbance(d.kind, len(bounds), bounds, frequency_hz=d.frequency_hz,
                            seed=_stream_seed(params.seed, _DISTURBANCE), bandwidth_hz=d.bandwidth_hz)


class Perturbations:
    """The `perturbations` section for one team at the plant step `time_step` (s): which kinds are on,
    their signals, and the report of a run."""

    def __init__(self, params: PerturbationsParams, team: Team, time_step: float):
        self.params, self.team, self.time_step = params, team, time_step
        self.disturbance = input_disturbance(params, team.scenario.team)
        push, steady = params.object_push, params.object_force
        self.pushes = push.duration_s > 0 and any(push.force + push.torque)
        self.wrench_on = self.pushes or any(steady.force + steady.torque)
        m = params.measurement
        self.measuring = any((m.position_std, m.velocity_std, m.position_step, m.velocity_step))
        e = params.model_error
        self.model_error = (e.object_mass_scale, e.object_inertia_scale, e.link_mass_scale) != (1.0, 1.0, 1.0)
        self.latency_s = params.timing.ik_latency_ms / 1000.0

    def dropped(self, k: int) -> bool:
        """Whether IK update k (>= 1) is lost (probability `timing.ik_drop_probability`, seeded)."""
        p = self.params.timing.ik_drop_probability
        return k >= 1 and p > 0 and np.random.default_rng((self.params.seed, _DROPS, k)).random() < p

    def wrench(self, t: float) -> np.ndarray:
        """F_Oo_W at t (s): [torque (N*m); force (N)], the persistent wrench plus the push over
        [start_s, start_s + duration_s) (the plant steps in it: `report`'s impulse)."""
        push, steady = self.params.object_push, self.params.object_force
        F = np.concatenate([steady.torque, steady.force])
        if self.pushes and push.start_s <= t < push.start_s + push.duration_s:
            F = F + np.concatenate([push.torque, push.force])
        return F

    def noise(self, n: int) -> np.ndarray:
        """The measurement noise of plant step n: [n_q; n_v] (2 N n_q,), paper order, rad or m, rad/s or m/s."""
        m = self.params.measurement
        std = np.repeat([m.position_std, m.velocity_std], len(self.team.q_indices))
        return std * np.random.default_rng((self.params.seed, _MEASUREMENT, n)).standard_normal(len(std))

    def measure(self, t: float, qv: np.ndarray) -> np.ndarray:
        """The reading of the robots' [q; v] (2 N n_q, paper order) at t (s): noise of t's plant step, then
        quantisation (rounded to multiples of `position_step`, `velocity_step`)."""
        m, nq = self.params.measurement, len(self.team.q_indices)
        out = qv + self.noise(int(round(t / self.time_step)))
        for part, step in ((slice(0, nq), m.position_step), (slice(nq, None), m.velocity_step)):
            if step > 0:
                out[part] = step * np.round(out[part] / step)
        return out

    def apply_model_error(self, plant_context: Context) -> None:
        """Set the plant's mass parameters in `plant_context` to the factors' values (the defaults, nominal,
        scaled: idempotent). The object: mass by `object_mass_scale`, rotational inertia about its centre of
        mass by `object_inertia_scale`; every robot body: mass (and with it inertia) by `link_mass_scale`."""
        e, body = self.params.model_error, self.team.object_body
        M = body.default_spatial_inertia()
        p_OoOcm_O = M.get_com()
        I_Ocm_O = M.Shift(p_OoOcm_O).CalcRotationalInertia()
        body.SetSpatialInertiaInBodyFrame(plant_context, SpatialInertia.MakeFromCentralInertia(
            e.object_mass_scale * M.get_mass(), p_OoOcm_O, I_Ocm_O * e.object_inertia_scale))
        for b in self._robot_bodies():
            b.SetMass(plant_context, e.link_mass_scale * b.default_mass())

    def _robot_bodies(self) -> list:
        plant = self.team.plant
        return [plant.get_body(i) for r in self.team.robots for i in plant.GetBodyIndices(r.model)]

    def _steps(self, t_end: float) -> np.ndarray:
        """The plant steps' times t_n = n * time_step (s) before t_end."""
        return self.time_step * np.arange(int(math.ceil(t_end / self.time_step - 1e-9)))

    def report(self, t_end: float, dropped: list[int], ik_updates: int) -> dict:
        """summary.json's `perturbations`: the section as applied, and per kind that is on what a run up
        to t_end (s) got over its plant steps: the largest |w| per group, the wrench's impulse, the largest
        noise, the masses, the IK updates solved (`ik_updates`, k >= 1) and those lost (`dropped`)."""
        p, t = self.params, self._steps(t_end)
        injected: dict[str, dict] = {}
        if self.disturbance is not None:
            w = np.abs(np.array([self.disturbance(tn) for tn in t]).reshape(len(t), -1))
            starts = np.array([rows.start for rows in self.team.slices])
            joints = np.concatenate([np.arange(rows.start + len(BASE_JOINTS), rows.stop) for rows in self.team.slices])
            injected["input_disturbance"] = {
                "plant_steps": len(t), "max_abs_base_xy_N": float(w[:, np.r_[starts, starts + 1]].max(initial=0.0)),
                "max_abs_base_yaw_Nm": float(w[:, starts + 2].max(initial=0.0)),
                "max_abs_joints_Nm": float(w[:, joints].max(initial=0.0))}
        if self.wrench_on:
            F = np.array([self.wrench(tn) for tn in t]).reshape(len(t), 6)
            injected["object_wrench"] = {
                "plant_steps_on": int(np.any(F != 0, axis=1).sum()),
                "max_force_N": float(np.linalg.norm(F[:, 3:], axis=1).max(initial=0.0)),
                "impulse_Ns": (self.time_step * F[:, 3:].sum(axis=0)).tolist(),
                "angular_impulse_Nms": (self.time_step * F[:, :3].sum(axis=0)).tolist()}
        if self.measuring:
            nq = len(self.team.q_indices)
            n = np.array([self.noise(k) for k in range(len(t))]).reshape(len(t), 2, nq)
            m = p.measurement
            injected["measurement"] = {
                "plant_steps": len(t), "max_abs_position_noise": float(np.abs(n[:, 0]).max(initial=0.0)),
                "max_abs_velocity_noise": float(np.abs(n[:, 1]).max(initial=0.0)),
                "position_quantisation_error_bound": m.position_step / 2,
                "velocity_quantisation_error_bound": m.velocity_step / 2}
        if self.model_error:
            e = p.model_error
            m_o = self.team.object_body.default_mass()
            m_r = sum(b.default_mass() for b in self._robot_bodies())
            injected["model_error"] = {"object_mass_kg": {"nominal": m_o, "plant": e.object_mass_scale * m_o},
                                       "robots_mass_kg": {"nominal": m_r, "plant": e.link_mass_scale * m_r},
                                       "gravity_compensation": "nominal"}
        if self.latency_s > 0 or p.timing.ik_drop_probability > 0:
            injected["timing"] = {"ik_latency_ms": p.timing.ik_latency_ms, "ik_updates": ik_updates,
                                  "ik_updates_dropped": len(dropped), "dropped_updates": dropped}
        return {"applied": dataclasses.asdict(p), "injected": injected}


class InputDisturbance(LeafSystem):
    """w(t) as the plant's applied generalised forces. Output `generalized_force` (nv,): the disturbance
    (N*m per arm joint and base yaw, N per base x / y) on the robots' velocities, 0 on the object's."""

    def __init__(self, perturbations: Perturbations):
        super().__init__()
        plant = perturbations.team.plant
        self._w, self._v_idx, self._nv = perturbations.disturbance, perturbations.team.v_indices, plant.num_velocities()
        self.generalized_force_port = self.DeclareVectorOutputPort(
            "generalized_force", BasicVector(self._nv), self._calc, prerequisites_of_calc={self.time_ticket()})

    def _calc(self, context: Context, output) -> None:
        tau = np.zeros(self._nv)
        tau[self._v_idx] = self._w(context.get_time())
        output.SetFromVector(tau)


class ObjectWrench(LeafSystem):
    """The object's push and persistent wrench. Output `spatial_forces`: one `ExternallyAppliedSpatialForce`,
    F_Oo_W (`Perturbations.wrench`) at the object's origin Oo, expressed in W."""

    def __init__(self, perturbations: Perturbations):
        super().__init__()
        self._perturbations = perturbations
        self._body = perturbations.team.object_body.index()
        self.spatial_forces_port = self.DeclareAbstractOutputPort(
            "spatial_forces", lambda: AbstractValue.Make([ExternallyAppliedSpatialForce()]), self._calc,
            prerequisites_of_calc={self.time_ticket()})

    def _calc(self, context: Context, output) -> None:
        F = self._perturbations.wrench(context.get_time())
        f = ExternallyAppliedSpatialForce()
        f.body_index, f.p_BoBq_B, f.F_Bq_W = self._body, np.zeros(3), SpatialForce(F[:3], F[3:])
        output.set_value([f])


class MeasuredState(LeafSystem):
    """What the controller reads. Input `true_state`: the plant's [q; v]. Outputs `state`: the same with the
    robots' coordinates replaced by their reading (`Perturbations.measure`: rad or m, rad/s or m/s);
    `error`: the reading minus the truth, [e_q; e_v] (2 N n_q, paper order)."""

    def __init__(self, perturbations: Perturbations):
        super().__init__()
        self._perturbations = perturbations
        team = perturbations.team
        self._nq = team.plant.num_positions()
        self._idx = np.concatenate([team.q_indices, self._nq + team.v_indices])
        self.true_state_port = self.DeclareVectorInputPort("true_state", BasicVector(team.plant.num_multibody_states()))
        self.state_port = self.DeclareVectorOutputPort("state", BasicVector(team.plant.num_multibody_states()),
                                                       self._calc_state)
        self.error_port = self.DeclareVectorOutputPort("error", BasicVector(len(self._idx)), self._calc_error)

    def _reading(self, context: Context) -> tuple[np.ndarray, np.ndarray]:
        x = self.true_state_port.Eval(context)
        return x, self._perturbations.measure(context.get_time(), x[self._idx])

    def _calc_state(self, context: Context, output) -> None:
        x, reading = self._reading(context)
        x = x.copy()
        x[self._idx] = reading
        output.SetFromVector(x)

    def _calc_error(self, context: Context, output) -> None:
        x, reading = self._reading(context)
        output.SetFromVector(reading - x[self._idx])
