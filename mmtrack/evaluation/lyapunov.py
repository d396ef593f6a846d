"""Lyapunov and ISS analysis of the PD + gravity-compensation law (paper Section 3.4).

The paper's eq_passage:control on the dynamics with an input disturbance w_i,

    M(q) qddot + C(q, qdot) qdot + g(q) = tau + w,      tau = -K_p e - K_v qdot + g(q),

with e = q - q_des[k] and edot = qdot (q_des is held between IK updates), and the
Lyapunov function V_i = 1/2 edot' M(q) edot + 1/2 e' K_p e. Along solutions

    V_dot = edot'(tau + w - C qdot - g - D qdot) + 1/2 edot' Mdot edot + e' K_p edot
          = -edot'(K_v + D) edot + edot' w        (paper's law; 1/2 qdot' Mdot qdot = qdot' C qdot)

where D is the Panda URDF's joint damping (0.003 N m s/rad), so V_dot <= -edot' K_v edot + edot' w.
This module evaluates V and V_dot from Drake's M, C qdot (bias term), g and Mdot (AutoDiff)
on simulated trajectories of one Panda (`mmtrack.sim.arm`, fixed or mobile base), compares them
with a finite difference of V, and runs the ISS, multi-rate (zero-order-held q_des) and
team-sag studies (the team on `mmtrack.sim.station`).

The law is pluggable (`mmtrack.sim.control.ControlLaw`): any object with diagonal gains `kp`, `kv`
(which define V_i and the bound) and `__call__(plant, context, q_des) -> tau`. Units: rad, m,
N*m, N; vectors are in the paper's coordinate order [base x, y, yaw, joints 1..n] (fixed base:
joints 1..n).
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Callable

import numpy as np
import pandas as pd
import scipy.linalg
from pydrake.multibody.tree import JacobianWrtVariable
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator
from pydrake.systems.framework import DiagramBuilder

from mmtrack.config.scenario import ControllerParams, Scenario
from mmtrack.core.disturbances import Disturbance, DisturbanceKind, SinusoidalDisturbance, make_disturbance
from mmtrack.core.hold import add_held_reference
from mmtrack.model.arms import arm_models
from mmtrack.model.initial import initial_configuration
from mmtrack.model.team import Team, add_team
from mmtrack.sim.arm import Arm, Trajectory, paper_law, sample_initial_states, simulate_arm
from mmtrack.sim.control import ControlLaw, SaturatedLaw, gains, scaled_params
from mmtrack.sim.station import make_station

# ---------------------------------------------------------------------------------------------
# Lyapunov function V_i and its derivative


def lyapunov_series(arm: Arm, law: ControlLaw, traj: Trajectory,
                    disturbance: Disturbance | None = None) -> pd.DataFrame:
    """V_i, V_dot and the bound along a trajectory, one row per sample.

    Columns: t; V = 1/2 edot'M edot + 1/2 e'K_p e; V_dot (model: Drake's M, C qdot, g, Mdot at
    the sample, the law's tau and w); bound = -edot'K_v edot + edot'w (the paper's inequality);
    skew_residual = qdot'C qdot - 1/2 qdot'Mdot qdot (zero for a correct C); V_dot_fd =
    (V[k+1] - V[k-1]) / (t[k+1] - t[k-1]) from the simulated samples, with V_dot_avg and bound_avg
    the Simpson means of V_dot and bound over the same window (NaN at the ends and where q_des
    changes); e_norm, edot_norm (2-norms).
    """
    kp, kv = law.kp, law.kv
    rows = []
    for t, q, v, qd in zip(traj.t, traj.q, traj.v, traj.q_des):
        M, c, g, Mdot = arm.dynamics(q, v)
        tau = law(arm.plant, arm.set_state(q, v), qd)
        w = np.zeros(arm.n) if disturbance is None else disturbance(t)
        e = q - qd
        V = 0.5 * v @ M @ v + 0.5 * e @ (kp * e)
        V_dot = v @ (tau + w - c - g - arm.damping * v) + 0.5 * v @ Mdot @ v + e @ (kp * v)
        rows.append((t, V, V_dot, -v @ (kv * v) + v @ w, v @ c - 0.5 * v @ Mdot @ v,
                     np.linalg.norm(e), np.linalg.norm(v)))
    df = pd.DataFrame(rows, columns=["t", "V", "V_dot", "bound", "skew_residual", "e_norm", "edot_norm"])
    # Centred difference of V over [t_k-1, t_k+1] against Simpson's mean of V_dot over the same
    # window: the comparison's own error is O(dt^4), so what remains is the simulator's.
    V, t = df.V.to_numpy(), df.t.to_numpy()
    simpson = lambda f: np.concatenate([[np.nan], (f[:-2] + 4 * f[1:-1] + f[2:]) / 6, [np.nan]])  # noqa: E731
    fd = np.concatenate([[np.nan], (V[2:] - V[:-2]) / (t[2:] - t[:-2]), [np.nan]])
    jump = np.any(np.diff(traj.q_des, axis=0) != 0, axis=1)
    fd[1:-1][jump[:-1] | jump[1:]] = np.nan
    df["V_dot_fd"] = fd
    df["V_dot_avg"] = simpson(df.V_dot.to_numpy())
    df["bound_avg"] = simpson(df.bound.to_numpy())
    return df


@dataclass(frozen=True)
class LyapunovCheck:
    """How well V_dot <= -edot'K_v edot + edot'w holds, relative to `scale` = max |bound|.

    model_violation: max (V_dot - bound) / scale from Drake's model (<= 0 up to round-off:
    the inequality itself); fd_violation: max (V_dot_fd - bound_avg) / scale, the simulated
    trajectory's (integration or time-stepping error included); fd_error: max |V_dot_fd -
    V_dot_avg| / scale, the simulator's deviation from the model; skew: max |skew| / scale;
    dissipation_ratio: median of V_dot_fd / bound_avg where |bound_avg| > 1e-3 scale (1 for an
    exact simulation; below 1 when the simulator dissipates less than the continuous law).
    """

    model_violation: float
    fd_violation: float
    fd_error: float
    skew: float
    dissipation_ratio: float
    scale: float


def check_lyapunov(series: pd.DataFrame) -> LyapunovCheck:
    s = series
    scale = float(np.max(np.abs(s.bound)))
    ok = s.V_dot_fd.notna()
    big = ok & (np.abs(s.bound_avg) > 1e-3 * scale)
    return LyapunovCheck(
        model_violation=float(np.max(s.V_dot - s.bound)) / scale,
        fd_violation=float(np.max(s.V_dot_fd[ok] - s.bound_avg[ok])) / scale,
        fd_error=float(np.max(np.abs(s.V_dot_fd[ok] - s.V_dot_avg[ok]))) / scale,
        skew=float(np.max(np.abs(s.skew_residual))) / scale,
        dissipation_ratio=float(np.median(s.V_dot_fd[big] / s.bound_avg[big])),
        scale=scale,
    )


def convergence_rate(series: pd.DataFrame, lo: float = 1e-12, hi: float = 1e-6) -> float:
    """Measured exponential rate sigma (1/s) of ||(e, edot)||: V ~ exp(-2 sigma t) fitted by least
    squares over the samples with lo < V / V(0) < hi."""
    r = series.V.to_numpy() / series.V.iloc[0]
    sel = (r > lo) & (r < hi)
    if sel.sum() < 3:
        return float("nan")
    slope = np.polyfit(series.t.to_numpy()[sel], np.log(r[sel]), 1)[0]
    return -0.5 * slope


def lyapunov_study(
    arm: Arm,
    law: ControlLaw,
    count: int = 10,
    duration: float = 2.0,
    sample_dt: float = 1e-3,
    seed: int = 0,
    **initial,
) -> pd.DataFrame:
    """Lyapunov check and convergence rate from `count` initial states (`sample_initial_states`
    with `initial`), w = 0, sampled every `sample_dt` s (a discrete plant: its time step).

    One row per run: the `LyapunovCheck` fields, V0, final ||e||, the measured rate (NaN when
    V does not fall below 1e-6 V0 within `duration`) and the linearisation's (`LinearModel.rate`).
    """
    predicted = linearise(arm, law).rate
    rows = []
    for i, (q0, v0) in enumerate(sample_initial_states(arm, count, seed=seed, **initial)):
        traj = simulate_arm(arm, law, q0, v0, duration=duration, sample_dt=max(arm.time_step, sample_dt))
        s = lyapunov_series(arm, law, traj)
        rows.append(
            dict(run=i, V0=s.V.iloc[0], e_final=s.e_norm.iloc[-1], rate=convergence_rate(s), rate_linear=predicted)
            | dataclasses.asdict(check_lyapunov(s))
        )
    return pd.DataFrame(rows)


def saturation_study(arm: Arm, law: ControlLaw, joint_errors: list[float] = (0.005, 0.02, 0.1, 0.3),
                     duration: float = 1.5, settle_tol: float = 1e-3) -> pd.DataFrame:
    """What the actuators' effort limits do to the Lyapunov argument: from rest at
    q_nominal + e0 on every joint, `law` with ideal actuators and clipped to `arm.effort_limits`
    (`SaturatedLaw`). One row per (e0, saturated): `at_limit_share` (samples with some joint at its
    limit), `max_ratio` (max |tau| / limit of the unclipped law along the run), `model_violation`
    (max (V_dot - bound) / scale, bound = -edot' K_v edot: > 0 once saturation brakes too little),
    `overshoot` (max over joints of the largest excursion past q_des, rad) and `settle_s` (first
    time ||e|| stays below `settle_tol`; NaN if it does not within `duration`)."""
    sat = SaturatedLaw(law, arm.effort_limits)
    rows = []
    for e0 in joint_errors:
        q0 = arm.q_nominal + e0
        for saturated, used in ((False, law), (True, sat)):
            traj = simulate_arm(arm, used, q0, duration=duration, sample_dt=max(arm.time_step, 1e-3))
            series = lyapunov_series(arm, used, traj)
            ideal = np.array([law(arm.plant, arm.set_state(q, v), qd) for q, v, qd in zip(traj.q, traj.v, traj.q_des)])
            e = traj.e
            settled = np.flatnonzero(np.linalg.norm(e, axis=1) >= settle_tol)
            settle = (traj.t[settled[-1] + 1] if len(settled) and settled[-1] + 1 < len(traj.t)
                      else (0.0 if not len(settled) else np.nan))
            rows.append(dict(
                e0=e0, saturated=saturated,
                at_limit_share=float((np.abs(ideal) >= arm.effort_limits).any(axis=1).mean()),
                max_ratio=float(np.max(np.abs(ideal) / arm.effort_limits)),
                model_violation=check_lyapunov(series).model_violation,
                overshoot=float(np.max(-e * np.sign(e0))) if e0 else 0.0,
                settle_s=float(settle),
            ))
    return pd.DataFrame(rows)


# ---------------------------------------------------------------------------------------------
# Linearisation at the target: M(q*) eddot + (K_v + D) edot + K_p e = w


@dataclass(frozen=True)
class LinearModel:
    """The closed loop linearised at q_des with qdot = 0 (gravity cancels exactly under the
    paper's law): x = (e, edot), M eddot + D edot + K e = w, xdot = A x + B w. Valid for small
    errors. `kp`, `kv` are the diagonals of K and D, or (for a coupled loop, e.g. the grasped
    team of `mmtrack.evaluation.iss`) the full matrices."""

    M: np.ndarray
    kp: np.ndarray
    kv: np.ndarray

    @property
    def K(self) -> np.ndarray:
        return np.diag(self.kp) if np.ndim(self.kp) == 1 else np.asarray(self.kp)

    @property
    def D(self) -> np.ndarray:
        return np.diag(self.kv) if np.ndim(self.kv) == 1 else np.asarray(self.kv)

    @property
    def A(self) -> np.ndarray:
        n = len(self.M)
        return np.block([[np.zeros((n, n)), np.eye(n)], [-np.linalg.solve(self.M, self.K),
                                                         -np.linalg.solve(self.M, self.D)]])

    @property
    def B(self) -> np.ndarray:
        return np.vstack([np.zeros_like(self.M), np.linalg.inv(self.M)])

    @property
    def rate(self) -> float:
        """Slowest exponential rate sigma = -max Re eig(A) (1/s)."""
        return float(-np.max(np.linalg.eigvals(self.A).real))

    def steady_error(self, w: np.ndarray) -> np.ndarray:
        """e for a constant w: K^-1 w (exact for the nonlinear single-arm loop too)."""
        return np.linalg.solve(self.K, np.asarray(w, float))

    def sinusoid_response(self, d: SinusoidalDisturbance) -> np.ndarray:
        """Complex amplitude z (n,) of the steady e(t) = Im(z e^{j omega t}) for w = a sin(2 pi f t + phi):
        z = H(j omega) a e^{j phi}, H = (K - omega^2 M + j omega D)^-1; edot's is j omega z."""
        om = 2 * np.pi * d.frequency_hz
        return np.linalg.solve(self.K - om**2 * self.M + 1j * om * self.D, d.amplitude * np.exp(1j * d.phase))

    def sinusoid_peak(self, d: SinusoidalDisturbance, phases: int = 360) -> float:
        """max_t ||e(t)||_2 in steady state for w = a sin(2 pi f t + phi): e = Im(H(j omega) a e^{j(omega t + phi)})."""
        return sinusoid_peak_norm(self.sinusoid_response(d), phases)

    def peak_to_peak_bound(self, amplitude: np.ndarray) -> float:
        """Bound on ultimate ||e||_2 for any w with |w_k(t)| <= a_k: ||(sum_k ||h_jk||_1 a_k)_j||_2,
        h the impulse response e(t) = integral h(t - s) w(s) ds (tight per joint for the worst w)."""
        return float(np.linalg.norm(self.impulse_l1() @ np.asarray(amplitude, float)))

    def impulse_l1(self) -> np.ndarray:
        """(n, n) matrix of integral_0^inf |h_jk(t)| dt (`impulse_l1_state`'s e rows)."""
        return self.impulse_l1_state()[: len(self.M)]

    def impulse_l1_state(self) -> np.ndarray:
        """(2n, n) matrix of integral_0^inf |h_jk(t)| dt for x = (e, edot), by exact discretisation of
        exp(A t) on a grid of steps 0.05 / |lambda| for the fastest modes not yet decayed (by e^-40)
        out to 30 / rate, trapezoidal."""
        A = self.A
        lam = np.linalg.eigvals(A)
        X, t, horizon = self.B, 0.0, 30.0 / self.rate
        total, last = np.zeros_like(X), np.abs(X)
        while t < horizon:
            dt = min(1e-4, 0.05 / np.max(np.abs(lam)[-lam.real * t < 40.0]))
            # dt may double once every mode that needs a step under 2 dt has decayed (never above 1e-4 s)
            fast = lam[np.abs(lam) > 0.025 / dt]
            t_end = float(np.max(40.0 / -fast.real)) if len(fast) else horizon
            t_end = horizon if t_end <= t or dt == 1e-4 else min(t_end, horizon)
            Phi = scipy.linalg.expm(A * dt)
            for _ in range(max(1, int(math.ceil((t_end - t) / dt)))):
                X = Phi @ X
                now = np.abs(X)
                total += 0.5 * dt * (last + now)
                last = now
                t += dt
        return total


def sinusoid_peak_norm(z: np.ndarray, phases: int = 360) -> float:
    """max over t of ||Im(z e^{j theta})||_2, theta over `phases` points of a period: the peak 2-norm of a
    steady sinusoidal response of complex amplitude z."""
    th = np.linspace(0, 2 * np.pi, phases, endpoint=False)
    return float(np.max(np.linalg.norm(np.imag(np.outer(np.exp(1j * th), z)), axis=1)))


def linearise(arm: Arm, law: ControlLaw, q_des: np.ndarray | None = None) -> LinearModel:
    """The paper's law's closed loop linearised at q_des (default `arm.q_nominal`); joint damping in K_v."""
    q = arm.q_nominal if q_des is None else q_des
    M = arm.dynamics(q, np.zeros(arm.n))[0]
    return LinearModel(M, np.asarray(law.kp, float), np.asarray(law.kv, float) + arm.damping)


# ---------------------------------------------------------------------------------------------
# ISS: ultimate bound of e against ||w||_inf


def iss_sweep(
    arm: Arm,
    law: ControlLaw,
    bounds: list[float],
    kinds: tuple[DisturbanceKind, ...] = ("constant", "sinusoidal", "random"),
    duration: float = 2.0,
    settle: float = 1.0,
    frequency_hz: float = 5.0,
    hold_s: float = 0.02,
    seed: int = 0,
) -> pd.DataFrame:
    """Ultimate bound of the tracking error under w with ||w||_inf swept, from rest at q_des.

    One row per (kind, w_inf): `ultimate` = max ||e(t)||_2 over t in [settle, duration];
    `e_final` = ||e(duration)||; `predicted` = the linearisation's value for that kind (constant:
    ||K_p^-1 w||, sinusoid: steady peak of the frequency response, random: the peak-to-peak
    bound); `bound_l1` = the peak-to-peak bound (valid for every kind); for a constant w also
    `steady_rel_error` = ||e(T) - K_p^-1 w|| / ||K_p^-1 w||.
    """
    lin = linearise(arm, law)
    rows = []
    for kind in kinds:
        for b in bounds:
            d = make_disturbance(kind, arm.n, b, frequency_hz, hold_s, seed)
            traj = simulate_arm(arm, law, arm.q_nominal, disturbance=d, duration=duration,
                                sample_dt=max(arm.time_step, 1e-3))
            e = np.linalg.norm(traj.e, axis=1)
            l1 = lin.peak_to_peak_bound(np.full(arm.n, b))
            row = dict(kind=kind, w_inf=b, ultimate=float(np.max(e[traj.t >= settle])), e_final=float(e[-1]),
                       bound_l1=l1)
            if kind == "constant":
                e_ss = lin.steady_error(d.w)
                row["predicted"] = float(np.linalg.norm(e_ss))
                row["steady_rel_error"] = float(np.linalg.norm(traj.e[-1] - e_ss) / np.linalg.norm(e_ss))
            elif kind == "sinusoidal":
                row["predicted"] = lin.sinusoid_peak(d)
            else:
                row["predicted"] = l1
            rows.append(row)
    return pd.DataFrame(rows)


# ---------------------------------------------------------------------------------------------
# Multi-rate: q_des from a moving reference, zero-order held at the IK rate


def smooth_reference(q0: np.ndarray, amplitude: np.ndarray, period: float) -> Callable[[float], np.ndarray]:
    """r(t) = q0 + amplitude (1 - cos(2 pi t / period)) / 2: smooth, starts at rest at q0,
    peak speed amplitude pi / period."""
    q0, amplitude = np.asarray(q0, float), np.asarray(amplitude, float)
    return lambda t: q0 + amplitude * 0.5 * (1.0 - math.cos(2 * math.pi * t / period))


def _reference_velocity(amplitude: np.ndarray, period: float, t: np.ndarray) -> np.ndarray:
    return np.outer(np.sin(2 * np.pi * t / period), amplitude * np.pi / period)


def multirate_study(
    arm: Arm,
    rates_hz: list[float | None],
    gain_scales: list[float] = (1.0,),
    joint_amplitude: float = 0.3,
    base_amplitude: float = 0.3,
    period: float = 2.0,
    duration: float | None = None,
) -> pd.DataFrame:
    """Tracking error of the paper's law against a moving reference r(t) held at each rate.

    Rows per (rate_hz, gain_scale) (rate None: q_des = r(t) continuously; gains from
    `scaled_params`): e_max, e_rms = max and RMS of ||q - r(t)||_2; hold_max = max ||q_des - r(t)||
    (the zero-order hold's staleness alone); lag_pd = max ||K_p^-1 K_v rdot|| (the continuous
    PD's velocity lag); tau_max = peak |tau| (N*m or N).
    """
    duration = period if duration is None else duration
    n_joints = arm.n - 3 if arm.mobile else arm.n
    amp = (np.concatenate([np.full(3, base_amplitude), np.full(n_joints, joint_amplitude)]) if arm.mobile
           else np.full(n_joints, joint_amplitude))
    ref = smooth_reference(arm.q_nominal, amp, period)
    rows = []
    for s in gain_scales:
        law = paper_law(arm, scaled_params(arm.scenario.controller, arm.model, s))
        for rate in rates_hz:
            traj = simulate_arm(arm, law, arm.q_nominal, q_des=ref, update_rate_hz=rate, duration=duration,
                                sample_dt=max(arm.time_step, 1e-3))
            r = np.array([ref(t) for t in traj.t])
            err = np.linalg.norm(traj.q - r, axis=1)
            lag = np.linalg.norm(_reference_velocity(amp, period, traj.t) * (law.kv / law.kp), axis=1)
            tau = [law(arm.plant, arm.set_state(q, v), qd) for q, v, qd in zip(traj.q, traj.v, traj.q_des)]
            rows.append(
                dict(
                    rate_hz=rate if rate is not None else np.inf,
                    gain_scale=s,
                    e_max=float(np.max(err)),
                    e_rms=float(np.sqrt(np.mean(err**2))),
                    hold_max=float(np.max(np.linalg.norm(traj.q_des - r, axis=1))),
                    lag_pd=float(np.max(lag)),
                    tau_max=float(np.max(np.abs(tau))),
                )
            )
    return pd.DataFrame(rows)


# ---------------------------------------------------------------------------------------------
# The grasp-coupled team: moving formation at the IK rate, and the object-weight sag


@dataclass
class TeamRun:
    """Samples of a team simulation: t (K,), joint error ||q - r(t)||_2 (K,), object position
    p_O and its reference (K, 3), world frame (m); the robots' q, its reference r(t) (`q_ref`), v and
    the actuation tau the plant applied over the step before (effort limits included), (K, sum of n_q) each,
    robot-major paper order."""

    t: np.ndarray
    joint_error: np.ndarray
    p_O: np.ndarray
    p_O_ref: np.ndarray
    q: np.ndarray
    q_ref: np.ndarray
    v: np.ndarray
    tau: np.ndarray


def simulate_team(
    scenario: Scenario,
    update_rate_hz: float | None = None,
    amplitude: float = 0.0,
    period: float = 4.0,
    duration: float = 2.0,
    params: ControllerParams | None = None,
    sample_dt: float = 0.01,
    q0: np.ndarray | None = None,
) -> TeamRun:
    """The station (gains `params`, default the scenario's) with every base translating by d(t)
    along world x, d(t) = amplitude (1 - cos(2 pi t / period)) / 2 (amplitude 0: hold), q_des
    zero-order held at `update_rate_hz`, from the initial configuration `q0` (default
    `initial_configuration`). The arms' joints stay at q0, so the reference keeps the grasp
    consistent and moves the object by d(t)."""
    scenario = scenario if params is None else dataclasses.replace(scenario, controller=params)
    q0 = initial_configuration(scenario) if q0 is None else q0
    builder = DiagramBuilder()
    station = builder.AddSystem(make_station(scenario, q0, collision="none"))
    team, plant = station.team, station.plant
    shift = np.zeros(len(q0))
    shift[[rows.start for rows in team.slices]] = amplitude  # base_x of every robot, paper order
    ref = smooth_reference(q0, shift, period)
    held = add_held_reference(builder, ref, len(q0), update_rate_hz)
    builder.Connect(held.output_port, station.GetInputPort("q_des"))
    sim = Simulator(builder.Build())
    ApplySimulatorConfig(scenario.simulation.simulator, sim)
    ctx = sim.get_mutable_context()
    held.initialize(ctx)
    pctx, sctx = plant.GetMyContextFromRoot(ctx), station.GetMyContextFromRoot(ctx)
    p0 = plant.EvalBodyPoseInWorld(pctx, team.object_body).translation().copy()
    t = np.arange(0.0, duration + 1e-9, sample_dt)
    qs, vs, us, ps = [], [], [], []
    for tk in t:
        sim.AdvanceTo(tk)
        qs.append(plant.GetPositions(pctx)[team.q_indices])
        vs.append(plant.GetVelocities(pctx)[team.v_indices])
        us.append(station.GetOutputPort("actuation").Eval(sctx)[team.actuator_indices])
        ps.append(plant.EvalBodyPoseInWorld(pctx, team.object_body).translation().copy())
    q, r = np.array(qs), np.array([ref(tk) for tk in t])
    p_ref = p0 + np.outer(0.5 * (1 - np.cos(2 * np.pi * t / period)), [amplitude, 0.0, 0.0])
    return TeamRun(t, np.linalg.norm(q - r, axis=1), np.array(ps), p_ref, q, r, np.array(vs), np.array(us))


def _with_feedforward(params: ControllerParams, on: bool) -> ControllerParams:
    return dataclasses.replace(params, object_weight_feedforward=on)


def team_multirate_study(
    scenario: Scenario,
    rates_hz: list[float | None],
    feedforward: tuple[bool, ...] = (False, True),
    amplitude: float = 0.4,
    period: float = 4.0,
    duration: float | None = None,
) -> pd.DataFrame:
    """Team tracking of a moving formation per (rate_hz, feedforward): joint_e_max (max ||q - r||),
    object_e_max / object_e_rms (||p_O - p_O,ref||, m) and the mean vertical object error sag_mean (m)."""
    duration = period / 2 if duration is None else duration
    q0 = initial_configuration(scenario)
    rows = []
    for ff in feedforward:
        for rate in rates_hz:
            params = _with_feedforward(scenario.controller, ff)
            run = simulate_team(scenario, rate, amplitude, period, duration, params, q0=q0)
            d = np.linalg.norm(run.p_O - run.p_O_ref, axis=1)
            rows.append(
                dict(
                    rate_hz=rate if rate is not None else np.inf,
                    feedforward=ff,
                    joint_e_max=float(np.max(run.joint_error)),
                    object_e_max=float(np.max(d)),
                    object_e_rms=float(np.sqrt(np.mean(d**2))),
                    sag_mean=float(np.mean(run.p_O_ref[:, 2] - run.p_O[:, 2])),
                )
            )
    return pd.DataFrame(rows)


def sag_team(scenario: Scenario) -> Team:
    """The team of `scenario` at its initial configuration, without collision geometry: what
    `predicted_sag` evaluates its compliance model on."""
    return add_team(DiagramBuilder(), scenario, initial_configuration(scenario), collision="none")


def predicted_sag(team: Team, params: ControllerParams) -> float:
    """Static drop (m) of the object under its weight, from a 6-D compliance model at the
    team's default configuration (small displacements, gravity exactly compensated), with the
    gains and the object-weight feed-forward of `params`.

    Hand i's compliance C_arm,i = J_i K_p^-1 J_i' (spatial Jacobian of E_i, world frame) is in
    series with the bushing's (1/k_rot, 1/k_b), C_i = C_arm,i + C_b. With G_i the grasp map of
    hand i and f_ff the feed-forward wrench (m g / N up, or 0), the object's twist-displacement
    is delta = K^-1 (sum_i G_i C_i^-1 C_arm,i f_ff - W), K = sum_i G_i C_i^-1 G_i', W = (0, m g e_z).
    """
    plant = team.plant
    ctx = plant.CreateDefaultContext()
    kp, _ = gains(params, team.scenario.team, 1)
    b = team.scenario.team.bushing
    C_b = np.diag([1 / b.rotational_stiffness] * 3 + [1 / b.translational_stiffness] * 3)
    W = np.concatenate([np.zeros(3), -team.scenario.object.mass * plant.gravity_field().gravity_vector()])
    f_ff = W / team.n if params.object_weight_feedforward else np.zeros(6)
    p_O = plant.EvalBodyPoseInWorld(ctx, team.object_body).translation()
    K, rhs = np.zeros((6, 6)), np.zeros(6)
    for r in team.robots:
        J = plant.CalcJacobianSpatialVelocity(
            ctx, JacobianWrtVariable.kV, r.E, np.zeros(3), plant.world_frame(), plant.world_frame()
        )[:, r.v_indices]
        C_arm = J @ np.diag(1.0 / kp) @ J.T
        C_inv = np.linalg.inv(C_arm + C_b)
        x, y, z = r.E.CalcPoseInWorld(ctx).translation() - p_O
        G = np.eye(6)
        G[:3, 3:] = [[0, -z, y], [z, 0, -x], [-y, x, 0]]  # a force at the grasp point: moment r x f about O
        K += G @ C_inv @ G.T
        rhs += G @ C_inv @ C_arm @ f_ff
    return float(-np.linalg.solve(K, rhs - W)[5])


def team_sag_study(
    scenario: Scenario, gain_scales: list[float] = (0.5, 1.0, 2.0), duration: float = 1.5
) -> pd.DataFrame:
    """Object sag (m) when the team holds still, per (gain_scale, feedforward): measured (mean
    object drop over the last 0.5 s) beside `predicted_sag`."""
    q0 = initial_configuration(scenario)
    team = sag_team(scenario)
    rows = []
    for s in gain_scales:
        for ff in (False, True):
            params = _with_feedforward(scaled_params(scenario.controller, arm_models(scenario.team)[0], s), ff)
            run = simulate_team(scenario, duration=duration, params=params, q0=q0)
            tail = run.t >= duration - 0.5
            rows.append(
                dict(
                    gain_scale=s,
                    feedforward=ff,
                    sag=float(np.mean(run.p_O_ref[tail, 2] - run.p_O[tail, 2])),
                    sag_predicted=predicted_sag(team, params),
                )
            )
    return pd.DataFrame(rows)
