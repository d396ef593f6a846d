"""Judging a closed-loop run (Section 4.3); its figures are in `mmtrack.evaluation.figures`.

Everything here reads the simulation's log: the executed object trajectory (not the plan) for
the STL robustness (on a run shorter than the formula's horizon, its bounds over every completion
of the run and the verdict they give: `mmtrack.task.stl.robustness_bounds`), and the full
collision geometry (the meshes' convex hulls, not the planning boxes) for the distances to
obstacles and between forbidden pairs (eq:selfcollision: links of different robots, links and the
object except at the grasping hands, bases with each other). Differential bases: their sideways slip
(`lateral_slip`), judged against `team.base.lateral_slip_bound`.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
import pandas as pd

from mmtrack.config.scenario import Scenario
from mmtrack.core.geometry import gap_crossings
from mmtrack.core.hold import held_values
from mmtrack.core.unicycle import lateral_unit
from mmtrack.model.arm_model import ArmModel
from mmtrack.model.arms import BASE_JOINTS
from mmtrack.model.formation import team_radius
from mmtrack.model.proximity import Proximity
from mmtrack.model.team import Team
from mmtrack.planning.references import PlanSamples
from mmtrack.sim.closed_loop import ClosedLoopResult, Fault
from mmtrack.sim.station import Station
from mmtrack.task import stl
from mmtrack.task.spec import task_formula

DISTANCE_HORIZON = 1.0  # m: pairs farther apart than this are reported as ">= 1 m"
SLIP_WINDOW = 1.0  # s: lateral_slip.max_drift_m is the largest sideways displacement of a base over this long


def object_positions(team: Team, x: np.ndarray) -> np.ndarray:
    """p_WO (T, 3) from logged plant states (T, nq + nv)."""
    start = team.object_body.floating_positions_start()
    return x[:, start + 4 : start + 7]


def base_positions(team: Team, x: np.ndarray) -> np.ndarray:
    """b_i (T, N, 2) from logged plant states."""
    return np.stack([x[:, r.q_indices[:2]] for r in team.robots], axis=1)


def lateral_speeds(team: Team, x: np.ndarray) -> np.ndarray:
    """n_i . v_Bi (T, N) m/s: each base's sideways speed (n_i its lateral unit vector, world frame) in logged
    plant states x (T, nq + nv)."""
    nq = team.plant.num_positions()
    v = np.stack([x[:, nq + r.v_indices[:2]] for r in team.robots], axis=1)
    yaw = np.stack([x[:, r.q_indices[2]] for r in team.robots], axis=1)
    return np.sum(lateral_unit(yaw) * v, axis=-1)


def lateral_slip(scenario: Scenario, team: Team, t: np.ndarray, x: np.ndarray) -> dict | None:
    """summary.json's `lateral_slip` of differential bases (None for holonomic ones) from the logged states x
    (T, nq + nv) at times t (T,) s: the largest and the RMS sideways speed (m/s) over bases and samples, and
    the largest sideways drift |integral of n . v dt| (m, trapezoids) of a base over any SLIP_WINDOW s (the whole
    run when shorter), with the bound the run is judged against and the tyres' damping."""
    base = scenario.team.base
    if base.drive != "differential" or len(t) == 0:
        return None
    v = lateral_speeds(team, x)
    swept = np.concatenate([np.zeros((1, team.n)), np.cumsum(0.5 * (v[1:] + v[:-1]) * np.diff(t)[:, None], axis=0)])
    end = np.searchsorted(t, t + SLIP_WINDOW, side="right") - 1
    return {"max_speed_m_s": float(np.abs(v).max()), "rms_speed_m_s": float(np.sqrt(np.mean(v**2))),
            "max_drift_m": float(np.abs(swept[end] - swept).max()), "window_s": SLIP_WINDOW,
            "bound_m": base.lateral_slip_bound, "lateral_damping_N_s_per_m": base.lateral_damping}


@dataclass
class DistanceSeries:
    """Minimum signed distances (m) over time, capped at DISTANCE_HORIZON, and the nearest pairs."""

    t: np.ndarray
    obstacle: np.ndarray
    self_pairs: np.ndarray
    obstacle_pair: list[str]
    self_pair: list[str]


def distance_series(station: Station, t: np.ndarray, q: np.ndarray) -> DistanceSeries:
    """Distances of all robot and object geometry to the obstacles and of forbidden self pairs,
    at positions q (T, nq) of the station's plant, with its collision geometry (the full meshes'
    convex hulls in a default station; `mmtrack.model.proximity.Proximity`)."""
    team = station.team
    proximity = Proximity(team)
    pc = station.GetMutableSubsystemContext(station.plant, station.CreateDefaultContext())
    pairs = []
    for qk in q:
        team.plant.SetPositions(pc, qk)
        pairs.append(proximity.nearest_pairs(pc, DISTANCE_HORIZON))
    obstacle, self_pair = zip(*pairs) if pairs else ((), ())
    return DistanceSeries(
        np.asarray(t),
        np.array([p.distance for p in obstacle]),
        np.array([p.distance for p in self_pair]),
        [f"{p.name_a} | {p.name_b}" if p.name_a else "" for p in obstacle],
        [f"{p.name_a} | {p.name_b}" if p.name_a else "" for p in self_pair],
    )


def grasp_stretch(team: Team, q: np.ndarray) -> np.ndarray:
    """|p_WE_i - p_WG_i| (T, N): each bushing's translational deflection (m)."""
    plant = team.plant
    ctx = plant.CreateDefaultContext()
    out = np.zeros((len(q), team.n))
    for k, qk in enumerate(q):
        plant.SetPositions(ctx, qk)
        X_WO = plant.EvalBodyPoseInWorld(ctx, team.object_body)
        for r in team.robots:
            out[k, r.index] = np.linalg.norm(
                r.E.CalcPoseInWorld(ctx).translation() - (X_WO @ team.X_OG[r.index]).translation()
            )
    return out


def joint_groups(arm: ArmModel) -> dict[str, tuple[int, ...]]:
    """Joint groups of the actuation report, as offsets into a robot's paper-order coordinates: the base's
    x, y and its yaw, then the arm's joints in runs of equal effort limit, `arm_joints_{first}_{last}` (the
    Panda's: joints 1-4 at 87 N*m, 5-7 at 12 N*m; the UR5's: 1-3 at 150 N*m, 4-6 at 28 N*m)."""
    groups, effort, first = {"base_xy": (0, 1), "base_yaw": (2,)}, arm.limits.effort, 0
    for j in range(1, arm.n_joints + 1):
        if j == arm.n_joints or effort[j] != effort[first]:
            groups[f"arm_joints_{first + 1}_{j}"] = tuple(range(len(BASE_JOINTS) + first, len(BASE_JOINTS) + j))
            first = j
    return groups


@dataclass
class Actuation:
    """Torques at the IK rate, (A, sum of n_q) robot-major paper order, N or N*m: `commanded` is the
    law eq_passage:control asks at each sample (with the target held over the step before),
    `applied` what the plant applied (its actuators' effort limits `limit` included); robot i's
    columns are `slices[i]`, its arm `arms[i]`."""

    t: np.ndarray
    commanded: np.ndarray
    applied: np.ndarray
    limit: np.ndarray
    slices: list[slice]
    arms: list[ArmModel]

    def summary(self) -> dict:
        """Per joint group: its effort limits, the share of samples at which some joint of the group
        is at its limit, and the largest commanded / limit ratio."""
        at_limit = np.abs(self.applied) >= self.limit * (1 - 1e-9)
        ratio = np.abs(self.commanded) / self.limit
        columns: dict[str, list[int]] = {}
        for rows, arm in zip(self.slices, self.arms):
            for name, offsets in joint_groups(arm).items():
                columns.setdefault(name, []).extend(rows.start + o for o in offsets)
        out = {}
        for name, cols in columns.items():
            out[name] = {
                "effort_limit": sorted({float(v) for v in self.limit[cols]}),
                "at_limit_share": float(at_limit[:, cols].any(axis=1).mean()) if len(self.t) else 0.0,
                "max_commanded_ratio": float(ratio[:, cols].max()) if len(self.t) else 0.0,
            }
        return out

    def frame(self) -> pd.DataFrame:
        """actuation.csv: t, then robot{i}_{joint}_commanded and _applied."""
        cols = {"t": self.t}
        for i, (rows, arm) in enumerate(zip(self.slices, self.arms)):
            names = BASE_JOINTS + tuple(f"joint{j}" for j in range(1, arm.n_joints + 1))
            for j, name in enumerate(names):
                cols[f"robot{i}_{name}_commanded"] = self.commanded[:, rows.start + j]
                cols[f"robot{i}_{name}_applied"] = self.applied[:, rows.start + j]
        return pd.DataFrame(cols)


def actuation(result: ClosedLoopResult) -> Actuation:
    """The run's commanded and applied torques at the IK rate (see `Actuation`)."""
    team, controller = result.team, result.station.controller
    u_idx = team.actuator_indices
    # The targets the hold took: never a dropped update, the others a latency after t_k (perturbations.timing).
    applied, latency = [s for s in result.ik_steps if not s.dropped], result.station.perturbations.latency_s
    ik_t = np.array([s.t + (latency if s.k else 0.0) for s in applied])
    ik_q = np.array([s.q_des for s in applied])
    t = result.actuation_t
    x = result.x[np.clip(np.searchsorted(result.t, t - 1e-9), 0, len(result.t) - 1)]
    q_des = held_values(np.maximum(t - 1e-9, 0.0), ik_t, ik_q)  # the update at t_k follows the step ending at t_k
    commanded = np.array([controller.torques(xk, qk) for xk, qk in zip(x, q_des)]).reshape(len(t), len(u_idx))
    return Actuation(t, commanded, result.actuation[:, u_idx], team.plant.GetEffortUpperLimits()[u_idx], team.slices,
                     [r.arm for r in team.robots])


@dataclass(frozen=True)
class Passage:
    """One crossing of a narrow passage (a gap between two obstacles narrower than the nominal
    formation): when the executed object crossed the gap's narrowest segment, and the nearest any
    robot or object geometry came to an obstacle while the team was there (10 Hz series, m)."""

    between: str  # "a | b", the two obstacles
    width_m: float
    time_s: float
    min_distance_m: float
    nearest_pair: str


def passages(scenario: Scenario, log: pd.DataFrame, distances: DistanceSeries) -> list[Passage]:
    """Every crossing of a gap narrower than the nominal formation's diameter by the executed
    object path, in time order; "there" is while the object is within the formation's reach
    (team radius + base radius + 0.5 m, `formation.team_radius`) of the gap's middle."""
    team = scenario.team
    narrow = 2 * (team_radius(scenario) + team.base.radius)
    reach = team_radius(scenario) + team.base.radius + 0.5
    p, t = log[["object_x", "object_y"]].to_numpy(), log.t.to_numpy()
    obstacles = scenario.obstacles
    out = []
    for c in gap_crossings([o.footprint for o in obstacles], p, t, narrow):
        near = np.linalg.norm(p - c.middle, axis=1) < reach
        near &= np.abs(t - c.time_s) < 60.0  # this visit, not a later one
        k = int(np.flatnonzero(near)[np.argmin(distances.obstacle[near])])
        out.append(Passage(f"{obstacles[c.i].name} | {obstacles[c.j].name}", c.width, c.time_s,
                           float(distances.obstacle[k]), distances.obstacle_pair[k]))
    return sorted(out, key=lambda q: q.time_s)


@dataclass
class Execution:
    """The judged closed-loop run: what summary.json reports after the plan's keys (same names).

    Lengths m, times s, robustness in the predicates' units; distances from the full collision
    geometry, capped at DISTANCE_HORIZON; `*_pair` names the nearest pair ("" when none is near).
    The robustness of a run that covers the formula's horizon is exact (`stl_robustness_executed`);
    a shorter run is judged on its span: `stl_verdict` and the bounds `[lower, upper]` over every
    completion (None: unbounded), for phi and for each top-level conjunct.
    """

    n_robots: int
    sim_time_s: float
    wall_time_s: float
    real_time_factor: float | None
    interrupted: bool
    stl_robustness_executed: float | None  # None when not computable (`stl_note` says why)
    stl_conjuncts_executed: dict[str, float]
    stl_note: str | None
    stl_verdict: stl.Verdict | None  # None when not computable
    stl_robustness_interval: list[float | None]  # [lower, upper]; [rho, rho] when exact; [] when not computable
    stl_conjuncts_interval: dict[str, list[float | None]]
    min_obstacle_distance_m: float
    min_obstacle_pair: str
    min_self_distance_m: float
    min_self_pair: str
    object_position_error_max_m: float
    object_position_error_rms_m: float
    base_tracking_error_max_m: float
    base_within_nu_fraction: float  # share of samples with every base inside the band b_des +- nu per axis (13d)
    grasp_stretch_max_m: float
    ik_solves: int
    ik_failures: int  # flagged updates (IKRecord.success False)
    ik_solve_ms_p50: float | None
    ik_solve_ms_p99: float | None
    ik_wait_s: float  # time the simulation waited for the IK
    contacts: dict  # forbidden contacts at every physics step (`mmtrack.sim.contacts.ContactRecord.summary`)
    actuation: dict  # per joint group (`Actuation.summary`)
    passages: list[dict]  # `Passage` fields, one per crossing in time order
    faults: list[dict]  # `Fault` fields, one per fault the run survived, in time order
    lateral_slip: dict | None = None  # differential bases only (`lateral_slip`); absent from as_dict otherwise

    def as_dict(self) -> dict:
        d = dataclasses.asdict(self)
        if d["lateral_slip"] is None:
            del d["lateral_slip"]
        return d


@dataclass
class RunReport:
    """The judged run: its figures, a 10 Hz time-series log and the torques at the IK rate."""

    execution: Execution
    log: pd.DataFrame
    distances: DistanceSeries
    actuation: Actuation


def _interval(b: stl.RobustnessBounds) -> list[float | None]:
    return [None if np.isinf(v) else v for v in (b.lower, b.upper)]


@dataclass(frozen=True)
class _Samples:
    """The run at the log's sample times: the plant's positions, the object and the bases against the plan."""

    t: np.ndarray  # (T,) s
    q: np.ndarray  # (T, nq) the plant's positions
    p_WO: np.ndarray  # (T, 3) m, executed
    p_WO_des: np.ndarray  # (T, 3) m, the plan's
    b: np.ndarray  # (T, N, 2) m, executed
    b_des: np.ndarray  # (T, N, 2) m, the plan's
    object_error: np.ndarray  # (T,) m, |p_WO - p_WO_des|
    base_error: np.ndarray  # (T, N) m, |b_i - b_i_des|
    stretch: np.ndarray  # (T, N) m, `grasp_stretch`
    lateral_speed: np.ndarray | None  # (T, N) m/s, `lateral_speeds` of differential bases; None otherwise


def _sample(plan: PlanSamples, result: ClosedLoopResult, p_WO: np.ndarray, sample_period: float) -> _Samples:
    """The run every `sample_period` s (in whole steps of its log); `p_WO` (T, 3) m at its logged times `result.t`."""
    team = result.team
    t, x = result.t, result.x
    every = max(1, int(round(sample_period / np.median(np.diff(t))))) if len(t) > 1 else 1
    idx = np.arange(0, len(t), every)
    ts, qs = t[idx], x[idx, :team.plant.num_positions()]
    desired = np.array([plan.at(tk)[0] for tk in ts])
    b_des = np.array([plan.at(tk)[1] for tk in ts])
    b = base_positions(team, x[idx])
    lateral = lateral_speeds(team, x[idx]) if team.scenario.team.base.drive == "differential" else None
    return _Samples(ts, qs, p_WO[idx], desired, b, b_des, np.linalg.norm(p_WO[idx] - desired, axis=1),
                    np.linalg.norm(b - b_des, axis=2), grasp_stretch(team, qs), lateral)


def _stl_fields(scenario: Scenario, t: np.ndarray, p_WO: np.ndarray) -> dict:
    """Execution's stl_* fields from the executed p_WO (T, 3) m at the logged times t (T,) s: exact
    when the run covers the formula's horizon, bounds over every completion otherwise."""
    phi = task_formula(scenario)
    executed_rho, executed_parts, rho_note = None, [], ""
    verdict, interval, parts_interval = None, [], {}
    try:
        if stl.n_valid(phi, t):
            executed_parts = stl.conjunct_robustness(phi, t, p_WO)
            executed_rho = min(r for _, r in executed_parts)
            bounds = [(text, stl.RobustnessBounds(r, r)) for text, r in executed_parts]
        else:
            bounds = stl.conjunct_bounds(phi, t, p_WO)
            rho_note = (f"the run spans {t[-1] - t[0]:.6g} s of the formula's {stl.format_number(phi.horizon)} s: "
                        "judged on that prefix (stl_verdict)")
        whole = stl.RobustnessBounds(min(b.lower for _, b in bounds), min(b.upper for _, b in bounds))
        verdict, interval = whole.verdict, _interval(whole)
        parts_interval = {text: _interval(b) for text, b in bounds}
    except stl.STLError as e:
        rho_note = str(e)
    return {
        "stl_robustness_executed": executed_rho,
        "stl_conjuncts_executed": {text: rho for text, rho in executed_parts},
        "stl_note": rho_note or None,
        "stl_verdict": verdict,
        "stl_robustness_interval": interval,
        "stl_conjuncts_interval": parts_interval,
    }


def _execution(scenario: Scenario, result: ClosedLoopResult, s: _Samples, dist: DistanceSeries, stl_fields: dict,
               torques: Actuation, faults: tuple[Fault, ...]) -> Execution:
    """The summary's numbers, `passages` still empty (they are found in the log)."""
    ik = [step for step in result.ik_steps if step.k > 0]
    solve_ms = 1000.0 * np.array([step.record.wall_time for step in ik], float)
    return Execution(
        n_robots=result.team.n,
        sim_time_s=round(result.sim_time_s, 4),
        wall_time_s=round(result.wall_time_s, 3),
        real_time_factor=round(result.sim_time_s / result.wall_time_s, 3) if result.wall_time_s > 0 else None,
        interrupted=result.interrupted,
        **stl_fields,
        min_obstacle_distance_m=float(dist.obstacle.min()),
        min_obstacle_pair=dist.obstacle_pair[int(dist.obstacle.argmin())],
        min_self_distance_m=float(dist.self_pairs.min()),
        min_self_pair=dist.self_pair[int(dist.self_pairs.argmin())],
        object_position_error_max_m=float(s.object_error.max()),
        object_position_error_rms_m=float(np.sqrt(np.mean(s.object_error**2))),
        base_tracking_error_max_m=float(s.base_error.max()),
        base_within_nu_fraction=float(np.mean(np.all(np.abs(s.b - s.b_des) <= scenario.ik.base_tolerance + 1e-9,
                                                      axis=(1, 2)))),
        grasp_stretch_max_m=float(s.stretch.max()),
        ik_solves=len(ik),
        ik_failures=int(sum(not step.record.success for step in ik)),
        ik_solve_ms_p50=float(np.nanpercentile(solve_ms, 50)) if len(ik) else None,
        ik_solve_ms_p99=float(np.nanpercentile(solve_ms, 99)) if len(ik) else None,
        ik_wait_s=round(result.ik_wait_s, 3),
        contacts=result.contacts.summary(),
        actuation=torques.summary(),
        passages=[],
        faults=[dataclasses.asdict(f) for f in (*faults, *result.faults)],
        lateral_slip=lateral_slip(scenario, result.team, result.t, result.x),
    )


def _log(result: ClosedLoopResult, s: _Samples, dist: DistanceSeries) -> pd.DataFrame:
    """log.csv: the samples, the distances and the IK's figures of the update in force at each time."""
    log = pd.DataFrame({"t": s.t})
    for j, c in enumerate("xyz"):
        log[f"object_{c}"] = s.p_WO[:, j]
        log[f"object_{c}_des"] = s.p_WO_des[:, j]
    log["object_error_m"] = s.object_error
    for i in range(result.team.n):
        log[f"base{i}_x"], log[f"base{i}_y"] = s.b[:, i, 0], s.b[:, i, 1]
        log[f"base{i}_x_des"], log[f"base{i}_y_des"] = s.b_des[:, i, 0], s.b_des[:, i, 1]
        log[f"base{i}_error_m"] = s.base_error[:, i]
        log[f"grasp{i}_stretch_m"] = s.stretch[:, i]
        if s.lateral_speed is not None:
            log[f"base{i}_lateral_speed_m_s"] = s.lateral_speed[:, i]
    log["min_obstacle_distance_m"] = dist.obstacle
    log["min_self_distance_m"] = dist.self_pairs
    ik_t = np.array([step.t for step in result.ik_steps])
    for key in ("cost_collision", "wall_time", "success"):
        vals = np.array([np.nan if step.record is None else float(getattr(step.record, key))
                         for step in result.ik_steps])
        log[f"ik_{key}"] = vals[np.clip(np.searchsorted(ik_t, s.t, side="right") - 1, 0, len(ik_t) - 1)]
    return log


def judge(scenario: Scenario, plan: PlanSamples, result: ClosedLoopResult, sample_period: float = 0.1,
          faults: tuple[Fault, ...] = ()) -> RunReport:
    """Every number of the run's summary, from the simulated log (see the module docstring);
    `faults`: those the run survived outside the closed loop (e.g. Meshcat's), listed first."""
    p_WO = object_positions(result.team, result.x)
    s = _sample(plan, result, p_WO, sample_period)
    dist = distance_series(result.station, s.t, s.q)
    stl_fields = _stl_fields(scenario, result.t, p_WO)
    torques = actuation(result)
    execution = _execution(scenario, result, s, dist, stl_fields, torques, faults)
    log = _log(result, s, dist)
    execution.passages = [dataclasses.asdict(q) for q in passages(scenario, log, dist)]
    return RunReport(execution, log, dist, torques)


def is_success(e: Execution) -> tuple[bool, list[str]]:
    """Did the run satisfy the task with no collision? (and, if not, why). A run shorter than the
    task's horizon succeeds on its span when nothing failed and its verdict is not `violated`
    (`undecided`: the task is neither met nor missed yet)."""
    why = []
    if e.interrupted:
        why.append("the run was interrupted")
    why += [f"the physics diverged at t = {f['t_s']:g} s ({f['what']})" for f in e.faults
            if f["kind"] == "physics_diverged"]
    rho = e.stl_robustness_executed
    if rho is not None:
        if rho <= 0:
            failing = [t for t, r in e.stl_conjuncts_executed.items() if r <= 0]
            why.append(f"the task is violated (robustness {rho:.3g}): " + "; ".join(failing))
    elif e.stl_verdict is None:
        why.append(f"executed robustness not computable: {e.stl_note}")
    elif e.stl_verdict == "violated":
        failing = [t for t, (_, upper) in e.stl_conjuncts_interval.items() if upper is not None and upper <= 0]
        why.append(f"the task is violated by the run's first {e.sim_time_s:g} s, whatever follows "
                   f"(robustness at most {e.stl_robustness_interval[1]:.3g}): " + "; ".join(failing))
    if e.min_obstacle_distance_m <= 0:
        why.append(f"collision with an obstacle: {e.min_obstacle_pair} ({e.min_obstacle_distance_m:.3f} m)")
    if e.min_self_distance_m <= 0:
        why.append(f"self collision: {e.min_self_pair} ({e.min_self_distance_m:.3f} m)")
    slip = e.lateral_slip
    if slip is not None and slip["max_drift_m"] > slip["bound_m"]:
        why.append(f"a differential base slipped {100 * slip['max_drift_m']:.1f} cm sideways within "
                   f"{slip['window_s']:g} s (team.base.lateral_slip_bound {100 * slip['bound_m']:.1f} cm)")
    c = e.contacts
    if c["count"]:
        why.append(f"{c['count']} contact samples at the physics steps, first at t = {c['first_time_s']:.3f} s, "
                   f"deepest {1000 * c['deepest_penetration_m']:.1f} mm ({c['deepest_pair']})")
    return not why, why
