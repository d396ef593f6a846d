"""Notebook 05's second exercise: a changed law, judged by the Lyapunov analysis. The paper's PD + gravity
law with an extra velocity-dependent damping, tau = -K_p e - (K_v + c ||qdot||^2 I) qdot + g(q), must
satisfy V_dot <= -edot'K_v edot - c ||edot||^4 along simulated motions (`mmtrack.arm.simulate_arm`,
`mmtrack.lyapunov.lyapunov_series` and `check_lyapunov`); its torques are compared at random states too."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

from mmtrack.exercises.report import Report, Stop, call_student, checker, describe_exception, fmt, student_array

TOLERANCE = 1e-6  # of the bound's scale: round-off


@dataclass
class StudentLaw:
    """The student's `fn(plant, context, q_des, kp, kv, c)` as a `mmtrack.control.ControlLaw`."""

    fn: Callable
    kp: np.ndarray
    kv: np.ndarray
    c: float

    def __call__(self, plant, context, q_des: np.ndarray) -> np.ndarray:
        return np.asarray(self.fn(plant, context, q_des, self.kp, self.kv, self.c), float)


@dataclass(frozen=True)
class _Torques:
    arm: Any
    kp: np.ndarray
    kv: np.ndarray
    c: float
    states: list[tuple[np.ndarray, np.ndarray, np.ndarray]]
    parts: dict[str, np.ndarray]
    want: np.ndarray


@dataclass(frozen=True)
class _Motion:
    """A simulated release from (q0, v0) towards q_des, 1 s."""

    arm: Any
    kp: np.ndarray
    kv: np.ndarray
    c: float
    q0: np.ndarray
    v0: np.ndarray
    q_des: np.ndarray


_TERMS = {
    "P": "the P term -K_p (q - q_des)",
    "D": "the D term -K_v qdot",
    "gravity": "the gravity compensation g(q) = -CalcGravityGeneralizedForces",
    "damping": "the extra damping -c ||qdot||^2 qdot",
}


def _cases(rng: np.random.Generator) -> list[_Torques | _Motion]:
    from mmtrack.arm import make_arm, paper_law
    from mmtrack.notebook import scenario_path
    from mmtrack.scenario import load_scenario

    arm = make_arm(load_scenario(scenario_path("quick")), mobile=False, time_step=0.0)
    plant, ctx = arm.plant, arm.context
    law = paper_law(arm)
    kp, kv, c = law.kp, law.kv, 5.0
    states, parts = [], {k: [] for k in _TERMS}
    for _ in range(10):
        q = arm.q_nominal + rng.uniform(-0.3, 0.3, arm.n)
        v, q_des = rng.uniform(-1.0, 1.0, arm.n), arm.q_nominal + rng.uniform(-0.2, 0.2, arm.n)
        arm.set_state(q, v)
        states.append((q, v, q_des))
        for name, value in {"P": -kp * (q - q_des), "D": -kv * v, "gravity": -plant.CalcGravityGeneralizedForces(ctx),
                            "damping": -c * (v @ v) * v}.items():
            parts[name].append(value)
    parts = {k: np.concatenate(v) for k, v in parts.items()}
    motions = [_Motion(arm, kp, kv, c, arm.q_nominal + rng.uniform(-0.3, 0.3, arm.n), v0, arm.q_nominal.copy())
               for v0 in (np.zeros(arm.n), rng.uniform(-1.5, 1.5, arm.n))]  # from rest (gravity shows), and moving
    return [_Torques(arm, kp, kv, c, states, parts, sum(parts.values())), *motions]


@checker("PD + gravity with velocity-dependent damping, checked by the Lyapunov analysis", _cases,
         answers=("mmtrack.control.pd_gravity_torques",))
def check_damped_pd_law(fn: Callable, case: _Torques | _Motion, report: Report) -> None:
    """`fn(plant, context, q_des, kp, kv, c) -> tau (7,)`: tau = -K_p (q - q_des) - (K_v + c ||qdot||^2) qdot
    + g(q), for which V = 1/2 qdot'M qdot + 1/2 e'K_p e decreases at least as fast as -qdot'K_v qdot - c ||qdot||^4."""
    if isinstance(case, _Motion):
        _lyapunov(fn, case, report)
        return
    arm, got = case.arm, []
    for q, v, q_des in case.states:
        arm.set_state(q, v)
        described = f"q={fmt(q)}, qdot={fmt(v)}, q_des={fmt(q_des)}, c={case.c:g}"
        args = (arm.plant, arm.context, q_des.copy(), case.kp.copy(), case.kv.copy(), case.c)
        got.append(student_array(call_student(fn, args, described), (arm.n,), described))
    got = np.concatenate(got)
    if not np.allclose(got, case.want, rtol=1e-6, atol=1e-6):
        terms = _explained(got - case.want, case.parts)
        if terms is None:
            terms = ()
            report.fail(f"your torques differ from the expected law by up to {np.max(np.abs(got - case.want)):.4g} N*m "
                        "in a way that is not just a missing or mis-scaled term (is your extra damping -c ||qdot||^2 "
                        "qdot, the squared norm of the whole velocity vector?)")
        for name, ci in zip(case.parts, terms):
            if abs(ci + 1) < 1e-6:
                report.fail(f"{_TERMS[name]} is missing")
            elif abs(ci + 2) < 1e-6:
                report.fail(f"{_TERMS[name]} has the wrong sign")
            elif abs(ci) > 1e-6:
                report.fail(f"{_TERMS[name]} is {1 + ci:.4g} times what it should be")


def _explained(error: np.ndarray, parts: dict[str, np.ndarray]) -> np.ndarray | None:
    A = np.stack(list(parts.values()), axis=1)
    coef, *_ = np.linalg.lstsq(A, error, rcond=None)
    return coef if np.linalg.norm(A @ coef - error) <= 1e-6 * max(1.0, np.linalg.norm(error)) else None


def _lyapunov(fn: Callable, case: _Motion, report: Report) -> None:
    """Simulate the law from (q0, v0) for 1 s; V_dot must stay below -edot'K_v edot - c ||edot||^4."""
    from mmtrack.arm import simulate_arm
    from mmtrack.lyapunov import check_lyapunov, lyapunov_series

    arm = case.arm
    law = StudentLaw(fn, case.kp, case.kv, case.c)
    try:
        traj = simulate_arm(arm, law, case.q0, case.v0, q_des=case.q_des, duration=1.0, sample_dt=5e-3)
        series = lyapunov_series(arm, law, traj)
    except (Exception, SystemExit) as e:  # noqa: BLE001 - the student's law inside the simulator
        blew_up = "step smaller than minimum" in str(e)
        raise Stop("simulating your law, the motion blew up (the integrator could not follow it): your law puts energy "
                   "into the arm; check the signs of its terms" if blew_up
                   else f"simulating your law failed: {describe_exception(e)}") from None
    speed = f"at qdot of norm {np.linalg.norm(case.v0):.3g} rad/s" if np.any(case.v0) else "at rest"
    start = f"released {speed}, {np.linalg.norm(case.q0 - case.q_des):.3g} rad from q_des"
    if not np.all(np.isfinite(series.V_dot)):
        report.fail(f"{start}: your law's motion blows up (V_dot is not finite)")
        return
    paper = check_lyapunov(series)
    stricter = series.bound - case.c * series.edot_norm**4
    excess = float(np.max(series.V_dot - stricter)) / paper.scale
    target = stricter if paper.model_violation <= TOLERANCE else series.bound
    worst = float(series.t[int(np.argmax(series.V_dot - target))])
    if paper.model_violation > TOLERANCE:
        report.fail(f"{start}: V_dot exceeds the paper's bound -edot'K_v edot by {paper.model_violation:.3g} of its "
                    f"scale (most at t = {worst:.3g} s): your law puts energy into the arm. Check the signs of the P, "
                    "D and damping terms, and that g(q) is compensated (added, as -CalcGravityGeneralizedForces)")
    elif excess > TOLERANCE:
        report.fail(f"{start}: V_dot stays below -edot'K_v edot but not below -edot'K_v edot - c ||edot||^4 (by "
                    f"{excess:.3g} of the scale, most at t = {worst:.3g} s): your law dissipates less than the extra "
                    "damping -c ||qdot||^2 qdot should; check that term (and the others)")
