"""The ISS claim of Section 3.4 measured on the grasped team: the ultimate bound of the tracking error
(e, edot) against the disturbance bound w_bar, beside the bound the linearised closed loop predicts.

Disturbance: `perturbations.input_disturbance` of the scenario (`mmtrack.sim.perturbations`) with the
same bound w_bar on every coordinate of every robot, |w_k(t)| <= w_bar (N*m per arm joint and base yaw,
N per base x / y), entering the real team's plant beside the actuation (the effort limits clamp tau, not w).

Groups, per robot (paper order): `arm` (its joints 1..n, rad), `base_xy` (m), `base_yaw` (rad). A group's
value is the largest over the robots of the 2-norm of its coordinates (rad/s, m/s for edot).

Prediction (`team_linear_model`, `predict`): notebook 05's linearised loop M eddot + D edot + K e = w,
for the whole team. Assumptions: linearised at the initial configuration q0 at rest (the object's
weight, which the law does not compensate, sags it by ~0.5 mm: ignored, as its geometric stiffness);
gravity compensation exact (the robots' gravity cancels at every q); M the team's mass matrix (robots
and the free object, so each base carries its arm and, through the grasp, a share of the object); K =
K_p and D = K_v + the joints' damping on the robots' coordinates, plus each grasp's bushing as a
linear spring-damper on the relative twist of E_i and G_i (Delta_i' K_b Delta_i, Delta_i = J_E_i - J_G_i,
spatial Jacobians in the world frame at the coincident origins; the implicit bushing's legs are that
bushing to first order); ideal actuators (no effort limits). The ISS bound for any w within w_bar is the
peak-to-peak bound |x_j| <= sum_k ||h_jk||_1 w_bar (`LinearModel.impulse_l1_state`); `expected` is the
linear loop's value for the very signal (constant: K^-1 w; sinusoid: the frequency response's peak;
band_limited: none). `predicted_robot` is the single-robot analysis of notebook 05 (robot i alone, its
own block of M, no grasp): the grasp passes other robots' disturbances on through the object, so
robot i's effective disturbance is w_i plus the grasp force, not bounded by w_bar, and that bound can
be exceeded (it is, for a constant w: the team's common rotation is resisted by K_p only).

Measurement (`measure`): the team's station holds still at q_des = q0 (the set point the law regulates
between IK updates; optionally the formation translating, `amplitude`) for `duration` s, once without
and once with w. The ultimate bound is max over t >= `settle` of |e_w(t) - e_0(t)| = |q_w(t) - q_0(t)|
(the same q_des in both runs): the undisturbed run's own error (the object's sag and its settling, or
the lag behind a moving reference) cancels, and in the linearised loop the difference is exactly the
response to w (superposition), which is what the ISS bound is about. `saturated_share` is the share of
samples at which some actuator of the group (any robot) is at its effort limit: there the linear
argument no longer holds (`mmtrack.evaluation.lyapunov.saturation_study` shows why).
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from pydrake.multibody.tree import JacobianWrtVariable, JointActuatorIndex
from pydrake.systems.framework import DiagramBuilder

from mmtrack.config.scenario import ControllerParams, InputDisturbanceParams, Scenario
from mmtrack.core.disturbances import SinusoidalDisturbance
from mmtrack.evaluation.lyapunov import LinearModel, TeamRun, simulate_team, sinusoid_peak_norm
from mmtrack.model.arms import robot_slices
from mmtrack.model.initial import initial_configuration
from mmtrack.model.team import Team, add_team
from mmtrack.sim.control import gains
from mmtrack.sim.perturbations import input_disturbance

GROUPS = ("arm", "base_xy", "base_yaw")
UNITS = {"arm": "rad", "base_xy": "m", "base_yaw": "rad"}
SATURATED = 1.0 - 1e-6  # |tau| at or above this share of its limit counts as at the limit


@dataclass(frozen=True)
class TeamModel:
    """The team's linearised closed loop on the plant's velocities (robots and object), `robot_v`
    the robots' coordinates in it, `kp` and `kv` (joint damping included) the law's gains on them
    (robot-major paper order, robot i's at `slices[i]`)."""

    linear: LinearModel
    robot_v: np.ndarray
    kp: np.ndarray
    kv: np.ndarray
    slices: list[slice]

    def robot(self, i: int) -> LinearModel:
        """Robot i alone (notebook 05's single-robot loop): its own block of M, its gains, no grasp."""
        r = self.slices[i]
        v = self.robot_v[r]
        return LinearModel(self.linear.M[np.ix_(v, v)], self.kp[r], self.kv[r])

    @property
    def n_robots(self) -> int:
        return len(self.slices)


def team_linear_model(scenario: Scenario, params: ControllerParams | None = None,
                      q0: np.ndarray | None = None) -> TeamModel:
    """The linearised team at q0 (default `initial_configuration`) with the gains of `params` (default
    the scenario's); see the module docstring for what it assumes."""
    if scenario.team.grasp_model == "weld":
        raise ValueError("team.grasp_model: a weld has no bushing gains to linearise (use implicit_bushing or bushing)")
    q0 = initial_configuration(scenario) if q0 is None else q0
    team = add_team(DiagramBuilder(), scenario, q0, collision="none")
    plant = team.plant
    ctx = plant.CreateDefaultContext()
    nv, idx = plant.num_velocities(), team.v_indices
    kp, kv = gains(params or scenario.controller, scenario.team)
    damping = np.concatenate([j.default_damping_vector() for r in team.robots for j in r.joints])
    K, D = np.zeros((nv, nv)), np.zeros((nv, nv))
    K[idx, idx], D[idx, idx] = kp, kv + damping
    b = scenario.team.bushing
    K_b = np.diag([b.rotational_stiffness] * 3 + [b.translational_stiffness] * 3)
    D_b = np.diag([b.rotational_damping] * 3 + [b.translational_damping] * 3)
    W = plant.world_frame()
    for r in team.robots:
        J_E, J_G = (plant.CalcJacobianSpatialVelocity(ctx, JacobianWrtVariable.kV, F, np.zeros(3), W, W)
                    for F in (r.E, plant.GetFrameByName(f"grasp{r.index}")))
        delta = J_E - J_G
        K += delta.T @ K_b @ delta
        D += delta.T @ D_b @ delta
    return TeamModel(LinearModel(plant.CalcMassMatrix(ctx), K, D), idx, kp, kv + damping, team.slices)


def _group_columns(rows: slice) -> dict[str, np.ndarray]:
    """Each group's coordinates of the robot at `rows` of the team's stacked vectors."""
    return {"arm": np.arange(rows.start + 3, rows.stop), "base_xy": rows.start + np.arange(0, 2),
            "base_yaw": np.array([rows.start + 2])}


def _group_norms(x: np.ndarray, slices: list[slice]) -> dict[str, float]:
    """Per group, the largest over robots (at `slices` of x) of the 2-norm of x's coordinates in it."""
    x = np.abs(x)
    columns = [_group_columns(r) for r in slices]
    return {g: float(max(np.linalg.norm(x[c[g]], axis=0) for c in columns)) for g in GROUPS}


def _group_peaks(z: np.ndarray, slices: list[slice]) -> dict[str, float]:
    """Per group, the largest over robots of the peak 2-norm of a sinusoidal response of complex amplitude z."""
    columns = [_group_columns(r) for r in slices]
    return {g: max(sinusoid_peak_norm(z[c[g]]) for c in columns) for g in GROUPS}


def disturbance_params(kind: str, w_bar: float, frequency_hz: float = 1.0,
                       bandwidth_hz: float = 2.0) -> InputDisturbanceParams:
    """`perturbations.input_disturbance` with bound w_bar on every coordinate (0: off)."""
    if w_bar == 0:
        return InputDisturbanceParams()
    return InputDisturbanceParams(kind=kind, joints=w_bar, base_xy=w_bar, base_yaw=w_bar,
                                  frequency_hz=frequency_hz, bandwidth_hz=bandwidth_hz)


def _with_disturbance(scenario: Scenario, params: InputDisturbanceParams) -> Scenario:
    return dataclasses.replace(scenario, perturbations=dataclasses.replace(scenario.perturbations,
                                                                          input_disturbance=params))


def predict(model: TeamModel, scenario: Scenario, kind: str, frequency_hz: float = 1.0,
            bandwidth_hz: float = 2.0) -> pd.DataFrame:
    """The linear prediction per unit bound (w_bar = 1; everything scales with w_bar), one row per
    group: `predicted`, `predicted_edot` (the peak-to-peak bounds of e and edot for any w), `expected`,
    `expected_edot` (the linear loop's value for this `kind`'s signal; NaN for band_limited) and
    `predicted_robot` (the single-robot bound of e, no grasp)."""
    lin, idx, slices = model.linear, model.robot_v, model.slices
    nv = len(lin.M)
    l1 = lin.impulse_l1_state()[:, idx].sum(axis=1)  # |w_k| <= 1 on every robot coordinate
    bound_e, bound_edot = _group_norms(l1[idx], slices), _group_norms(l1[nv + idx], slices)
    w = input_disturbance(_with_disturbance(scenario, disturbance_params(kind, 1.0, frequency_hz, bandwidth_hz)
                                            ).perturbations, scenario.team)
    full = np.zeros(nv)
    expected = expected_edot = dict.fromkeys(GROUPS, np.nan)
    if kind == "constant":
        full[idx] = w(0.0)
        expected, expected_edot = _group_norms(lin.steady_error(full)[idx], slices), dict.fromkeys(GROUPS, 0.0)
    elif kind == "sinusoidal":
        full[idx], phase = w.amplitude, np.zeros(nv)
        phase[idx] = w.phase
        z = lin.sinusoid_response(SinusoidalDisturbance(full, w.frequency_hz, phase))[idx]
        expected, expected_edot = _group_peaks(z, slices), _group_peaks(2j * np.pi * w.frequency_hz * z, slices)
    robot = [_group_norms(model.robot(i).impulse_l1().sum(axis=1), [slice(0, rows.stop - rows.start)])
             for i, rows in enumerate(slices)]
    return pd.DataFrame([dict(group=g, predicted=bound_e[g], predicted_edot=bound_edot[g], expected=expected[g],
                              expected_edot=expected_edot[g], predicted_robot=max(r[g] for r in robot))
                         for g in GROUPS])


def _effort_limits(team: Team) -> np.ndarray:
    """The actuators' effort limits (N*m or N), robot-major paper order."""
    plant = team.plant
    return np.array([plant.get_joint_actuator(JointActuatorIndex(int(i))).effort_limit()
                     for i in team.actuator_indices])


def _saturated_share(run: TeamRun, limits: np.ndarray, slices: list[slice]) -> dict[str, float]:
    """Per group, the share of samples (after t = 0) with some actuator of the group at its limit."""
    at = np.abs(run.tau[1:]) >= SATURATED * limits
    cols = {g: np.concatenate([_group_columns(r)[g] for r in slices]) for g in GROUPS}
    return {g: float(at[:, cols[g]].any(axis=1).mean()) for g in GROUPS}


def measure(scenario: Scenario, w_bars: list[float], kind: str, duration: float = 3.0, settle: float = 1.0,
            amplitude: float = 0.0, frequency_hz: float = 1.0, bandwidth_hz: float = 2.0,
            q0: np.ndarray | None = None) -> pd.DataFrame:
    """The measured ultimate bound (see the module docstring) per (w_bar, group): `measured`,
    `measured_edot` = max over t >= settle of the group norm of q_w - q_0 and v_w - v_0, `saturated_share`,
    and `e_undisturbed` (the undisturbed run's own error max |q_0 - r| over the same window). The team
    holds still (`amplitude` 0) or translates by `amplitude` m along x over 4 s (`simulate_team`)."""
    q0 = initial_configuration(scenario) if q0 is None else q0
    slices = robot_slices(scenario.team)

    def run(w_bar: float) -> TeamRun:
        params = disturbance_params(kind, w_bar, frequency_hz, bandwidth_hz)
        return simulate_team(_with_disturbance(scenario, params), amplitude=amplitude, duration=duration, q0=q0,
                             sample_dt=scenario.simulation.plant.time_step)

    base = run(0.0)
    limits = _effort_limits(add_team(DiagramBuilder(), scenario, q0, collision="none"))
    window = base.t >= settle - 1e-9
    own = [_group_norms(x, slices) for x in (base.q - base.q_ref)[window]]
    rows = []
    for w_bar in w_bars:
        r = run(w_bar)  # w_bar 0 too: a second undisturbed run, which must give the same samples
        e = [_group_norms(x, slices) for x in (r.q - base.q)[window]]
        edot = [_group_norms(x, slices) for x in (r.v - base.v)[window]]
        sat = _saturated_share(r, limits, slices)
        rows += [dict(w_bar=w_bar, group=g, measured=max(x[g] for x in e), measured_edot=max(x[g] for x in edot),
                      saturated_share=sat[g], e_undisturbed=max(x[g] for x in own)) for g in GROUPS]
    return pd.DataFrame(rows)


def iss_team_study(scenario: Scenario, w_bars: list[float], kind: str = "band_limited", duration: float = 3.0,
                   settle: float = 1.0, amplitude: float = 0.0, frequency_hz: float = 1.0,
                   bandwidth_hz: float = 2.0) -> pd.DataFrame:
    """Predicted against measured ultimate bound per (w_bar, group), the scenario's gains: `predict`
    scaled by w_bar beside `measure`, with `ratio` = measured / predicted and `unit` (of e; edot's per s)."""
    q0 = initial_configuration(scenario)
    per_unit = predict(team_linear_model(scenario, q0=q0), scenario, kind, frequency_hz, bandwidth_hz)
    measured = measure(scenario, w_bars, kind, duration, settle, amplitude, frequency_hz, bandwidth_hz, q0)
    df = measured.merge(per_unit, on="group")
    for col in ("predicted", "predicted_edot", "expected", "expected_edot", "predicted_robot"):
        df[col] *= df.w_bar
    df["ratio"] = df.measured / df.predicted
    df["unit"] = df.group.map(UNITS)
    return df[["w_bar", "group", "predicted", "measured", "ratio", "saturated_share", "predicted_edot",
               "measured_edot", "expected", "expected_edot", "predicted_robot", "e_undisturbed", "unit"]]


def linear_limits(study: pd.DataFrame) -> dict[str, float]:
    """Where the linear argument breaks in `study` (`iss_team_study`): the smallest w_bar at which some
    group has actuators at their limits (`saturated`) and at which some group measures above its
    predicted bound (`exceeded`); inf where none does."""
    def first(rows: pd.DataFrame) -> float:
        return float(rows.w_bar.min()) if len(rows) else float("inf")
    return {"saturated": first(study[study.saturated_share > 0]), "exceeded": first(study[study.ratio > 1])}


def plot_study(studies: dict[str, pd.DataFrame]) -> plt.Figure:
    """Measured against predicted ultimate bound of e per group (columns) for each kind's study
    (rows, `iss_team_study`), log-log against w_bar; the first w_bar with saturated actuators marked."""
    fig, axes = plt.subplots(len(studies), len(GROUPS), figsize=(4.2 * len(GROUPS), 3.2 * len(studies)),
                             squeeze=False)
    for row, (kind, study) in zip(axes, studies.items()):
        on = study[study.w_bar > 0]
        onset = linear_limits(on)["saturated"]
        for ax, group in zip(row, GROUPS):
            g = on[on.group == group]
            ax.loglog(g.w_bar, g.predicted, "k--", label="predicted (team, any w)")
            if g.expected.notna().any():
                ax.loglog(g.w_bar, g.expected, "x:", c="C1", label=f"linear, this {kind} w")
            ax.loglog(g.w_bar, g.predicted_robot, ":", c="0.6", label="one robot alone")
            ax.loglog(g.w_bar, g.measured, "o-", c="C0", label="measured")
            if math.isfinite(onset):
                ax.axvline(onset, c="C3", lw=0.8, label=f"actuators at limits ({onset:g})")
            ax.set(title=f"{kind}: {group}", xlabel="w_bar [N m, N]", ylabel=f"ultimate |e| [{UNITS[group]}]")
        row[0].legend(fontsize=7)
    fig.tight_layout()
    return fig
