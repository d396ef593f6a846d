"""Notebook 05's exercise: PD + gravity compensation with a payload feed-forward, checked on
torques at random states and in a simulated payload hold (`mmtrack.arm`)."""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

from mmtrack.exercises.report import Report, Stop, call_student, checker, describe_exception, fmt, student_array


def tcp_jacobian(plant, context) -> np.ndarray:
    """J_E (3, nv): translational Jacobian of the Panda's TCP (0.1034 m along the hand's z) in the
    world frame, for the single-arm plant of `mmtrack.arm` (given to the student)."""
    from pydrake.multibody.tree import JacobianWrtVariable

    from mmtrack.panda import HAND_BODY, p_HE

    W = plant.world_frame()
    return plant.CalcJacobianTranslationalVelocity(context, JacobianWrtVariable.kV, plant.GetFrameByName(HAND_BODY),
                                                   p_HE, W, W)


@dataclass
class _StudentLaw:
    """The student's `fn(plant, context, q_des, kp, kv, payload_kg)` as a `mmtrack.control.ControlLaw`."""

    fn: Callable
    kp: np.ndarray
    kv: np.ndarray
    payload_kg: float

    def __call__(self, plant, context, q_des: np.ndarray) -> np.ndarray:
        return np.asarray(self.fn(plant, context, q_des, self.kp, self.kv, self.payload_kg), float)


@dataclass(frozen=True)
class _Torques:
    """The law at random states (q, qdot, q_des): one check of all of them."""

    arm: Any  # mmtrack.arm.Arm, shared by the cases
    kp: np.ndarray
    kv: np.ndarray
    payload_kg: float
    states: list[tuple[np.ndarray, np.ndarray, np.ndarray]]
    parts: dict[str, np.ndarray]  # the law's four terms, concatenated over the states
    want: np.ndarray


@dataclass(frozen=True)
class _Hold:
    """Hold the payload (its weight as the constant disturbance w) for 1 s at the nominal q."""

    arm: Any
    kp: np.ndarray
    kv: np.ndarray
    payload_kg: float
    w: np.ndarray
    paper_offset: float  # rad: where the paper's law settles, ||K_p^-1 w||


def _cases(rng: np.random.Generator) -> list[_Torques | _Hold]:
    from mmtrack.arm import make_arm, paper_law
    from mmtrack.notebook import scenario_path
    from mmtrack.scenario import load_scenario

    arm = make_arm(load_scenario(scenario_path("quick")), mobile=False, time_step=1e-3)
    plant, ctx = arm.plant, arm.context
    law = paper_law(arm)
    kp, kv, m = law.kp, law.kv, 2.0
    f = -m * plant.gravity_field().gravity_vector()
    states, parts = [], {"P": [], "D": [], "gravity": [], "feed-forward": []}
    for _ in range(12):
        q = arm.q_nominal + rng.uniform(-0.3, 0.3, arm.n)
        v, q_des = rng.uniform(-0.5, 0.5, arm.n), arm.q_nominal + rng.uniform(-0.2, 0.2, arm.n)
        arm.set_state(q, v)
        states.append((q, v, q_des))
        for name, value in {"P": -kp * (q - q_des), "D": -kv * v, "gravity": -plant.CalcGravityGeneralizedForces(ctx),
                            "feed-forward": tcp_jacobian(plant, ctx).T @ f}.items():
            parts[name].append(value)
    parts = {k: np.concatenate(v) for k, v in parts.items()}
    arm.set_state(arm.q_nominal, np.zeros(arm.n))
    w = -tcp_jacobian(plant, ctx).T @ f
    return [_Torques(arm, kp, kv, m, states, parts, sum(parts.values())),
            _Hold(arm, kp, kv, m, w, float(np.linalg.norm(w / kp)))]


@checker("PD + gravity law with a payload feed-forward", _cases, answers=("mmtrack.control.pd_gravity_torques",))
def check_pd_law(fn: Callable, case: _Torques | _Hold, report: Report) -> None:
    """`fn(plant, context, q_des, kp, kv, payload_kg) -> tau (7,)` for the fixed-base Panda of
    `mmtrack.arm`: tau = -K_p (q - q_des) - K_v qdot + g(q) + J_E(q)^T (0, 0, m g), which
    holds a payload of m kg at the TCP with no static error."""
    if isinstance(case, _Hold):
        _payload_settles(fn, report, case)
        return
    arm, m = case.arm, case.payload_kg
    got = []
    for q, v, q_des in case.states:
        arm.set_state(q, v)
        described = f"q={fmt(q)}, qdot={fmt(v)}, q_des={fmt(q_des)}, payload_kg={m}"
        args = (arm.plant, arm.context, q_des.copy(), case.kp.copy(), case.kv.copy(), m)
        got.append(student_array(call_student(fn, args, described), (arm.n,), described))
    got = np.concatenate(got)
    if not np.allclose(got, case.want, rtol=1e-6, atol=1e-6):
        _explain_torques(report, got - case.want, case.parts)


_TERMS = {
    "P": "the P term -K_p (q - q_des)",
    "D": "the D term -K_v qdot",
    "gravity": "the gravity compensation g(q) = -CalcGravityGeneralizedForces",
    "feed-forward": "the payload feed-forward J_E^T (0, 0, m g)",
}


def _explain_torques(report: Report, error: np.ndarray, parts: dict[str, np.ndarray]) -> None:
    """Explain tau_student - tau_expected as multiples of the law's four terms, or say by how much it is off."""
    A = np.stack(list(parts.values()), axis=1)
    c, *_ = np.linalg.lstsq(A, error, rcond=None)
    if np.linalg.norm(A @ c - error) > 1e-6 * max(1.0, np.linalg.norm(error)):
        report.fail(f"your torques differ from the expected law by up to {np.max(np.abs(error)):.4g} N*m in a way "
                    "that is not just a missing or mis-scaled term: compare each term with the formula")
        return
    for (name, ci) in zip(parts, c):
        if abs(ci) < 1e-6:
            continue
        if abs(ci + 1) < 1e-6:
            report.fail(f"{_TERMS[name]} is missing")
        elif abs(ci + 2) < 1e-6:
            report.fail(f"{_TERMS[name]} has the wrong sign")
        else:
            report.fail(f"{_TERMS[name]} is {1 + ci:.4g} times what it should be")


def _payload_settles(fn: Callable, report: Report, case: _Hold) -> None:
    """Simulate the arm holding the payload (its weight as the constant disturbance w): the law
    must settle on q_des; the paper's law would settle at K_p^-1 w."""
    from mmtrack.arm import simulate_arm
    from mmtrack.disturbances import ConstantDisturbance

    arm = case.arm
    arm.set_state(arm.q_nominal, np.zeros(arm.n))
    student = _StudentLaw(fn, case.kp, case.kv, case.payload_kg)
    try:
        tr = simulate_arm(arm, student, arm.q_nominal, disturbance=ConstantDisturbance(case.w), duration=1.0)
    except Exception as e:  # noqa: BLE001 - the student's law inside the simulator
        raise Stop(f"simulating your law failed: {describe_exception(e)}") from None
    e_final = float(np.linalg.norm(tr.e[-1]))
    if not math.isfinite(e_final) or e_final > 1e-6:
        report.fail(f"holding a {case.payload_kg:g} kg payload for 1 s, your law settles {e_final:.3g} rad from q_des; "
                    f"it should settle on q_des (< 1e-6 rad). Without the feed-forward the paper's law settles "
                    f"{case.paper_offset:.3g} rad away")
