"""Notebook 06's second exercise: tune the closed loop for your own payload, graded by physics.

Each student's team carries a heavier box than quick.yaml's 2 kg: `object_mass_kg`, drawn from the
student's seed (`MASS_KG`). The loop of data/quick.yaml with that box starts detuned (`DETUNED`: values of
the IK of eq. (13) `eq_passage:ik` and of the PD + gravity law of eq. (14) `eq_passage:control` that make it
fail). The student's `loop_tuning(object_mass_kg)` returns the values to change, `{"ik": {field: value},
"controller": {field: value}}` (fields of `mmtrack.config.scenario.IKParams` and `ControllerParams` listed in
`TUNABLE`); the checker runs the whole closed loop once with them, on the offline plan computed before the
student's code runs, and judges that one run (`mmtrack.evaluation.judge.judge`) in six checks: no contact,
clearance from the obstacles, the task's executed robustness, tracking, sag and effort. The paper's law
leaves the box's weight to the arms' PD springs, so their stiffness must grow with the mass (notebook 05's
compliance model, `mmtrack.evaluation.lyapunov.predicted_sag`), on the joints that carry the weight: wrists
stiffer than their 12 N*m allow turn every IK step into a torque past the limit. quick.yaml's own values
(`default_values`) sag too much for every mass drawn; the hidden checks (course/hidden/loop_tuning.py) judge
another, heavier box.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

from mmtrack.course.exercises.report import Report, Stop, call_student, checker, describe_exception

# What the student may change: weights of eq. (13)'s terms and the gains of eq. (14) (the IK's rate
# and budget stay as they are: they set the grading time; the law is the paper's, without a feed-forward
# of the box's weight).
TUNABLE = {
    "ik": ("collision_weight", "collision_alpha", "collision_d_safe", "activation_distance", "posture_weight",
           "object_weight"),
    "controller": ("kp_base", "kv_base", "kp_arm", "kv_arm"),
}
# The loop the student starts from: no collision term in the IK (the bases run into the blocks and the
# object gets stuck before the passage), and the arm's K_p 300 times, its K_v 150 to 200 times softer than
# quick.yaml's (alone, the object lags its plan by 14 cm).
DETUNED = {
    "ik": {"collision_weight": 0.0},
    "controller": {"kp_arm": (20.0, 20.0, 20.0, 20.0, 5.0, 5.0, 0.7),
                   "kv_arm": (1.0, 1.0, 1.0, 1.0, 0.1, 0.1, 0.02)},
}
MASS_KG = (10.0, 16.0)  # the box of a student's variant, drawn uniformly, to 0.1 kg (quick.yaml's: 2 kg)
CHECKS = ("contacts", "clearance", "robustness", "tracking", "sag", "effort")
MIN_CLEARANCE_M = 0.05  # robots and object from the obstacles: the IK's collision_d_safe, 5 cm
MAX_OBJECT_ERROR_M = 0.10  # the object from its plan
MAX_GRASP_STRETCH_M = 0.01  # bushing deflection at a hand: the grasp stays rigid
STUCK_M = 0.5  # an object this far behind its plan is not lagging: it is stuck
# The box's median drop below its plan after SETTLE_S: quick.yaml's gains hold 2 kg at 0.5 mm, 10 kg at 2.5 mm.
MAX_SAG_M = 0.002
SETTLE_S = 1.0
MAX_SATURATED = 0.10  # share of the run an arm joint group may spend at its effort limit
ARM_GROUPS = {"arm_joints_1_4": "joints 1-4", "arm_joints_5_7": "joints 5-7"}  # Execution.actuation's keys


@dataclass
class _Loop:
    """The one closed-loop run that every check judges: the world and plan (before the student's
    code runs), then the run with the student's values (at the first check)."""

    object_mass_kg: float
    scenario_data: dict[str, Any]  # data/quick.yaml as parsed YAML, with the variant's box
    plan: Any  # mmtrack.planning.references.PlanSamples
    execution: Any = None  # mmtrack.evaluation.judge.Execution of the run
    min_clearance_time_s: float = float("nan")
    sag_m: float = float("nan")  # the box's median drop below its plan after SETTLE_S


@dataclass(frozen=True)
class _Check:
    what: str  # one of CHECKS
    loop: _Loop


def variant_data(object_mass_kg: float) -> dict[str, Any]:
    """data/quick.yaml as parsed YAML, with a box of `object_mass_kg` (kg)."""
    from mmtrack.config.notebook import scenario_path
    from mmtrack.config.scenario import read_yaml

    data = read_yaml(scenario_path("quick"))
    data["object"] = {**data["object"], "mass": float(object_mass_kg)}
    return data


def variant_checks(object_mass_kg: float) -> list[_Check]:
    """The checks of one variant (a box of `object_mass_kg` kg), its plan computed now: one per CHECKS, all
    judging the same closed-loop run."""
    from mmtrack.config.scenario import scenario_from_dict
    from mmtrack.planning.plan import plan_offline

    data = variant_data(object_mass_kg)
    loop = _Loop(float(object_mass_kg), data, plan_offline(scenario_from_dict(data)).samples())
    return [_Check(what, loop) for what in CHECKS]


def draw_mass(rng: np.random.Generator, low_high: tuple[float, float] = MASS_KG) -> float:
    """A variant's box mass (kg), uniform in `low_high`, to 0.1 kg."""
    return round(float(rng.uniform(*low_high)), 1)


def _cases(rng: np.random.Generator) -> list[_Check]:
    return variant_checks(draw_mass(rng))


def default_values() -> dict[str, dict[str, Any]]:
    """quick.yaml's own values of the fields `DETUNED` changes: what undoing the detuning gives (sags
    too much with every box of MASS_KG)."""
    from mmtrack.config.scenario import scenario_from_dict

    scenario = scenario_from_dict(variant_data(MASS_KG[0]))
    return {section: {name: getattr(getattr(scenario, section), name) for name in fields}
            for section, fields in DETUNED.items()}


def tuned_scenario(data: dict[str, Any], values: Any) -> Any:
    """`data`'s scenario (`variant_data`) with `DETUNED`, then the student's `values` on top; a `Stop` naming the
    field if the values are not a mapping of the `TUNABLE` fields or are out of range."""
    from mmtrack.config.scenario import ScenarioError, scenario_from_dict

    if values is None:
        raise Stop("your function returned None: did you forget `return`? It returns a mapping "
                   '{"ik": {...}, "controller": {...}} of the values you change')
    if not isinstance(values, dict):
        raise Stop(f'your function returned {type(values).__name__}, not a mapping {{"ik": {{...}}, '
                   '"controller": {...}} of the values you change')
    merged = {**data}
    for section, fields in values.items():
        if section not in TUNABLE:
            raise Stop(f"{section!r}: not a part this exercise tunes (give \"ik\" and/or \"controller\")")
        if not isinstance(fields, dict):
            raise Stop(f"{section}: must be a mapping of field names to values, got {type(fields).__name__}")
        for name in fields:
            if name not in TUNABLE[section]:
                raise Stop(f"{section}.{name}: not a field this exercise tunes (one of {', '.join(TUNABLE[section])})")
    for section in TUNABLE:
        merged[section] = {**data.get(section, {}), **DETUNED.get(section, {}), **values.get(section, {})}
    try:
        return scenario_from_dict(merged)
    except ScenarioError as e:
        raise Stop(f"your values: {e}") from None


def _run(fn: Callable, loop: _Loop) -> None:
    """Call the student's function and run the closed loop with its values, once for all checks."""
    from mmtrack.evaluation import judge
    from mmtrack.sim.closed_loop import simulate_closed_loop

    scenario = tuned_scenario(loop.scenario_data, call_student(fn, (loop.object_mass_kg,),
                                                               f"object_mass_kg={loop.object_mass_kg}"))
    try:
        result = simulate_closed_loop(scenario, loop.plan, workers=0)
        report = judge.judge(scenario, loop.plan, result)
    except Exception as e:  # noqa: BLE001 - the student's gains inside the simulator
        raise Stop(f"the closed loop with your values failed ({describe_exception(e)}): gains far too large can make "
                   "the 1 ms plant step unstable") from None
    if not np.all(np.isfinite(result.x)):
        raise Stop("the closed loop with your values blew up (the simulated state became NaN): gains far too "
                   "large can make the 1 ms plant step unstable")
    loop.execution = report.execution
    log = report.log
    loop.min_clearance_time_s = float(log.t[log.min_obstacle_distance_m.idxmin()])
    settled = log[log.t >= SETTLE_S]
    loop.sag_m = float(np.median(settled.object_z_des - settled.object_z))


def _pair(pair: str) -> tuple[str, str]:
    """A geometry pair 'robot2::base | obstacle_block_south' as ('robot2::base', 'block_south'), the
    obstacle (if any) second."""
    a, _, b = pair.partition(" | ")
    if a.startswith("obstacle_"):
        a, b = b, a
    return a, b.removeprefix("obstacle_")


def _length(m: float) -> str:
    """A length in m as people say it: cm below 1 m."""
    return f"{100 * m:.1f} cm" if abs(m) < 1.0 else f"{m:.2f} m"


def _conjunct(text: str, rho: float) -> str:
    """A violated conjunct of the task in plain words (robustness in m)."""
    gap = _length(-rho)
    if "norm(p" in text:
        return f"robustness {rho:.3g} of `{text}`: the object missed the goal region by {gap}"
    if "clearance" in text:
        return f"robustness {rho:.3g} of `{text}`: the object came {gap} closer to an obstacle than the task allows"
    return f"robustness {rho:.3g} of `{text}`: it is violated by {gap}"


def _judge_effort(loop: _Loop, report: Report) -> None:
    for group, joints in ARM_GROUPS.items():
        a = loop.execution.actuation[group]
        if a["at_limit_share"] > MAX_SATURATED:
            limit, share = max(a["effort_limit"]), a["at_limit_share"]
            report.fail(f"{joints} were at their effort limit ({limit:g} N*m) {share:.0%} of the run (at most "
                        f"{MAX_SATURATED:.0%}): gains stiffer than a joint's limit allows turn "
                        "every IK step into a torque past it, and the saturated law overshoots (notebook 05, "
                        "Saturation)")


def _judge_tracking(loop: _Loop, report: Report) -> None:
    e = loop.execution
    if e.object_position_error_max_m > MAX_OBJECT_ERROR_M:
        stuck = e.object_position_error_max_m > STUCK_M
        why = "it got stuck on the way" if stuck else "soft arm gains let it sag and lag"
        report.fail(f"the object strayed up to {_length(e.object_position_error_max_m)} from its plan (at most "
                    f"{_length(MAX_OBJECT_ERROR_M)}): {why}")
    elif e.grasp_stretch_max_m > MAX_GRASP_STRETCH_M:
        report.fail(f"a grasp stretched {1000 * e.grasp_stretch_max_m:.1f} mm (at most "
                    f"{1000 * MAX_GRASP_STRETCH_M:.0f} mm): the hands pull the object apart")


@checker("the closed loop tuned for your box: robustness, clearance, contacts, tracking, sag, effort", _cases)
def check_loop_tuning(fn: Callable, case: _Check, report: Report) -> None:
    """`fn(object_mass_kg) -> {"ik": {field: value}, "controller": {field: value}}`: the values of eq. (13)'s
    weights and eq. (14)'s gains that change the detuned loop (`DETUNED`) on data/quick.yaml with a box of
    `object_mass_kg` kg. The whole closed loop runs once with them and must: touch nothing it should not (no
    contact), keep robots and object MIN_CLEARANCE_M from the obstacles, satisfy the task (executed
    robustness > 0), track the plan, hold the box within MAX_SAG_M of its plan's height, and keep each arm
    joint group off its effort limits but for MAX_SATURATED of the run."""
    loop = case.loop
    if loop.execution is None:
        _run(fn, loop)
    e = loop.execution
    if case.what == "contacts":
        c = e.contacts
        if c["count"]:
            a, b = _pair(c["deepest_pair"])
            report.fail(f"{a} touched {b} ({c['count']} contact samples, first at t = "
                        f"{c['first_time_s']:.2f} s, {1000 * c['deepest_penetration_m']:.1f} mm deep)")
        elif e.min_self_distance_m <= 0:
            report.fail(f"self collision: {e.min_self_pair} ({100 * e.min_self_distance_m:.1f} cm)")
    elif case.what == "clearance":
        if e.min_obstacle_distance_m < MIN_CLEARANCE_M:
            a, b = _pair(e.min_obstacle_pair)
            report.fail(f"{a} came within {_length(e.min_obstacle_distance_m)} of {b} at t = "
                        f"{loop.min_clearance_time_s:.1f} s; it should keep at least {_length(MIN_CLEARANCE_M)} "
                        "(is the IK's collision term on?)")
    elif case.what == "robustness":
        rho = e.stl_robustness_executed
        if rho is None or rho <= 0:
            failing = [_conjunct(t, r) for t, r in e.stl_conjuncts_executed.items() if r <= 0]
            report.fail("; ".join(failing) or f"the task's executed robustness is not positive ({e.stl_note})")
    elif case.what == "tracking":
        _judge_tracking(loop, report)
    elif case.what == "sag":
        if not loop.sag_m <= MAX_SAG_M:
            report.fail(f"your {loop.object_mass_kg:g} kg box hung {1000 * loop.sag_m:.1f} mm below its plan (the "
                        f"median after {SETTLE_S:g} s; at most {1000 * MAX_SAG_M:.0f} mm): the paper's law leaves its "
                        "weight to the arms' PD springs, which must be stiffer the heavier the box (notebook 05, "
                        "The object-weight sag)")
    else:
        _judge_effort(loop, report)
