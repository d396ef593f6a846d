"""The exercise checkers: a correct solution passes, the placeholder is 'not implemented yet',
and typical mistakes fail with a message that names the mistake."""
import functools
from pathlib import Path

import numpy as np
import pytest

from mmtrack.course import exercises as ex
from mmtrack.course.build import solution_path
from mmtrack.course.exercises.answers import hook_owner, hook_path, withheld
from mmtrack.course.exercises.registry import EXERCISES, exercise
from mmtrack.course.exercises.report import MAX_MESSAGES
from mmtrack.course.exercises.until_robustness import until_reference

ROOT = Path(__file__).resolve().parent.parent


def placeholder(*args):
    raise NotImplementedError("your code here")


# ------------------------------------------- the instructor's solutions (course/solutions) and mistakes


def solution(function):
    """The function that course/solutions/NN_<function>.py defines."""
    ex = exercise(function)
    namespace = {}
    exec(solution_path(ROOT, ex).read_text(), namespace)  # noqa: S102 - the instructor's solution file
    return namespace[ex.function]


formation_bases, until_robustness, hermite_basis, superellipse, collision_potential, payload_pd_law, held_target = (
    solution(f) for f in ("formation_bases", "until_robustness", "hermite_basis", "superellipse", "collision_potential",
                          "payload_pd_law", "held_target")
)


def open_window_until(t, r1, r2, a, b):
    """The window (t + a, t + b) taken open: phi2 ignored exactly at its ends."""
    ends = np.isclose(t, t[0] + a) | np.isclose(t, t[0] + b)
    return until_robustness(t, r1, np.where(ends, -np.inf, r2), a, b)


def until_from_a(t, r1, r2, a, b):
    """phi1 required only from t + a on."""
    return until_robustness(t, np.where(t < t[0] + a - 1e-12, np.inf, r1), r2, a, b)


CASES = {
    "formation": (ex.check_formation_bases, formation_bases),
    "until": (ex.check_until_robustness, until_robustness),
    "hermite": (ex.check_hermite_basis, hermite_basis),
    "superellipse": (ex.check_superellipse, superellipse),
    "potential": (ex.check_collision_potential, collision_potential),
    "pd": (ex.check_pd_law, payload_pd_law),
    "hold": (ex.check_zero_order_hold, held_target),
    "object cost": (ex.check_object_cost, solution("object_cost")),
}
object_cost = CASES["object cost"][1]
CASES["centroid"] = (ex.check_centroid_constraint, solution("add_centroid_constraint"))
CASES["maps2"] = (ex.check_maps2_descent_step, solution("maps2_descent_step"))
maps2_descent_step = CASES["maps2"][1]
CASES["damped"] = (ex.check_damped_pd_law, solution("damped_pd_law"))
damped_pd_law = CASES["damped"][1]


def centroid_offset(b, p):
    return b.sum(axis=0) / len(b) - p


def centroid_squared(b, p):
    return centroid_offset(b, p) @ centroid_offset(b, p)


def test_every_exercise_has_its_cases():
    """Each registered exercise (but the one graded by closed-loop physics) is tested here."""
    tested = {check for check, _ in CASES.values()}
    assert {e.check for e in EXERCISES if e.timeout_s is None} <= tested


@pytest.mark.parametrize("name", CASES)
def test_correct_solution_passes(name):
    check, solution = CASES[name]
    result = check(solution)
    assert result.passed, result
    assert result.checks >= 2 and result.messages == ()
    assert "PASSED" in str(result) and 'data-status="passed"' in result._repr_html_()


@pytest.mark.parametrize("name", CASES)
def test_placeholder_is_not_implemented_yet(name):
    result = CASES[name][0](placeholder)
    assert result.status == "not implemented" and not result.passed
    assert "NotImplementedError" in result.messages[0]


@pytest.mark.parametrize(
    "name, wrong, expected",
    [
        ("formation", lambda p, yaw, *a: formation_bases(p, 0.0, *a), "yaw is missing"),
        ("formation", lambda p, *a: formation_bases(np.zeros(2), *a), "centre p_WO_xy is missing"),
        ("formation", lambda *a: formation_bases(*a).T, "expected (3, 2) (transposed?)"),
        ("until", until_from_a, "phi1 must hold from t itself"),
        ("until", open_window_until, "the window [t + a, t + b] is closed"),
        ("hermite", lambda s: np.array(hermite_basis(s))[[0, 1, 3, 2]], "your h2 looks like the paper's h3"),
        ("hermite", lambda s: hermite_basis(s)[:3], "returned shape (3, 4); expected (4, 4)"),
        ("superellipse", lambda b, c, a: float(np.sum(((b - c) / a) ** 2)), "uses 4th powers"),
        ("potential", lambda d, al, ds, k: (k * np.exp(-al * (d - ds) ** 2), 0 * d), "the weight w(d) is missing"),
        ("potential", lambda *a: (collision_potential(*a)[0], collision_potential(*a)[1] / 2), "slope of your own phi"),
        ("pd", lambda *a: payload_pd_law(*a[:5], 0.0), "payload feed-forward J_E^T (0, 0, m g) is missing"),
        ("pd", lambda *a: payload_pd_law(*a[:5], -a[5]), "feed-forward J_E^T (0, 0, m g) has the wrong sign"),
        ("pd", lambda plant, ctx, *a: payload_pd_law(plant, ctx, *a) + plant.CalcGravityGeneralizedForces(ctx),
         "gravity compensation g(q) = -CalcGravityGeneralizedForces is missing"),
        ("hold", lambda t, tk, q: q[np.clip(np.searchsorted(tk, t, side="left") - 1, 0, None)],
         "the interval [t_k, t_k+1) is closed on the left"),
        ("hold", lambda t, tk, q: np.stack([np.interp(t, tk, c) for c in q.T], axis=1),
         "that interpolates between targets"),
        ("hold", lambda t, tk, q: q[np.clip(np.searchsorted(tk, t), None, len(tk) - 1)],
         "must not look into the future"),
        ("object cost", lambda *a: (object_cost(*a)[0], object_cost(*a)[1] / 2), "lacks the factor 2"),
        ("maps2", lambda x, s, P, m, step, b: maps2_descent_step(x, s, P, m, -step, b), "goes up the hinge's gradient"),
        ("damped", lambda *a: damped_pd_law(*a[:5], -a[5]), "the motion blew up"),
        ("damped", lambda *a: damped_pd_law(*a[:5], 0.0), "dissipates less than the extra damping"),
        ("damped", lambda plant, ctx, *a: damped_pd_law(plant, ctx, *a) + plant.CalcGravityGeneralizedForces(ctx),
         "gravity compensation g(q) = -CalcGravityGeneralizedForces is missing"),
        ("maps2", lambda x, s, P, m, step, b: maps2_descent_step(x, s, P, m, step, [(c, 1e9) for c, _ in b]),
         "not projected onto the speed-limit balls"),
        ("maps2", lambda x, s, P, m, step, b: maps2_descent_step(x, s, P, m, step, b[:1]),
         "project onto their intersection"),
        ("centroid", lambda prog, b, p, eps: prog.AddConstraint(centroid_squared(b, p) <= eps),
         "||c - p||^2 <= eps lets the centroid stray"),
        ("centroid", lambda prog, b, p, eps: prog.AddConstraint((b.sum(axis=0) - p) @ (b.sum(axis=0) - p) <= eps**2),
         "the mean of the bases (sum / N), not their sum"),
        ("centroid", lambda prog, b, p, eps: prog.AddConstraint(centroid_squared(b, p) >= eps**2),
         "the inequality is the wrong way round"),
        ("centroid", lambda prog, b, p, eps: prog.AddQuadraticCost(centroid_squared(b, p)),
         "it added a cost: (12b) is a constraint"),
        ("object cost", lambda *a: (object_cost(*a)[0], -object_cost(*a)[1]), "the gradient points the wrong way"),
        ("object cost", lambda x, c, J, w: object_cost(x, c, J, 1.0), "the weight w_o is missing"),
        ("object cost", lambda x, c, J, w: (w * np.linalg.norm(c - x, axis=1).sum(), object_cost(x, c, J, w)[1]),
         "not their squares"),
        ("object cost", lambda x, c, J, w: (object_cost(x, c, J, w)[0], 1.1 * object_cost(x, c, J, w)[1]),
         "slope of your own cost"),
    ],
)
def test_mistake_is_named(name, wrong, expected):
    result = CASES[name][0](wrong)
    assert result.status == "failed", result
    assert any(expected in m for m in result.messages), result


def test_wrong_value_says_what_it_should_be():
    result = ex.check_hermite_basis(lambda s: [1 - s, s, 0 * s, 0 * s])
    assert "h0(0.5) should be 0.5 but your function gives 0.5" not in str(result)
    assert any(m.startswith("h0(0.25) should be 0.8438 but your function gives 0.75") for m in result.messages), result


def test_pd_law_payload_sag_is_reported():
    result = ex.check_pd_law(lambda *a: payload_pd_law(*a[:5], 0.0))
    assert any("settles" in m and "from q_des" in m for m in result.messages), result


def test_exceptions_none_and_non_functions_become_feedback():
    crash = ex.check_superellipse(lambda b, c, a: b[2])
    assert crash.status == "failed" and "raised IndexError" in crash.messages[0] and "b=" in crash.messages[0]
    none = ex.check_superellipse(lambda b, c, a: None)
    assert "did you forget `return`?" in none.messages[0]
    assert "expected a function" in ex.check_superellipse(3.0).messages[0]


def test_messages_are_capped_and_deterministic():
    wrong = lambda *a: until_robustness(*a) + 0.1  # noqa: E731
    first, again = ex.check_until_robustness(wrong), ex.check_until_robustness(wrong)
    assert first == again
    assert len(first.messages) == MAX_MESSAGES + 1 and first.messages[-1].startswith("... and ")


def test_until_reference_is_the_library():
    rng = np.random.default_rng(3)
    t = np.sort(np.concatenate([[0.0, 0.5, 1.5, 2.0], rng.uniform(0, 2, 30)]))
    r1, r2 = rng.normal(size=len(t)), rng.normal(size=len(t))
    assert until_reference(t, r1, r2, 0.5, 1.5) == pytest.approx(until_robustness(t, r1, r2, 0.5, 1.5), abs=1e-12)


def test_partial_credit_is_the_share_of_checks_passed():
    wrong_at_centre = lambda b, c, a: 1.0 if np.allclose(b, c) else superellipse(b, c, a)  # noqa: E731
    result = ex.check_superellipse(wrong_at_centre)
    assert result.status == "failed" and (result.passed_checks, result.checks) == (24, 25)
    assert result.score == pytest.approx(0.96) and "(24 of 25 checks pass)" in str(result)
    assert ex.check_superellipse(superellipse).score == 1.0 and ex.check_superellipse(placeholder).score == 0.0


def test_the_library_answer_is_withheld_and_restored():
    import mmtrack.core.hold
    import mmtrack.online.collision

    held_values, potential_call = mmtrack.core.hold.held_values, mmtrack.online.collision.Potential.__call__
    namespace = {}  # a notebook that imported the answer in an earlier cell
    exec(  # noqa: S102 - a student's cell
        "from mmtrack.core.hold import held_values\ndef held_target(t, tk, q):\n    return held_values(t, tk, q)\n",
        namespace)
    result = ex.check_zero_order_hold(namespace["held_target"])
    assert result.passed_checks == 0
    assert "`mmtrack.core.hold.held_values`, the library's own answer" in result.messages[0]
    result = ex.check_collision_potential(
        lambda d, alpha, d_safe, k: mmtrack.online.collision.Potential(alpha, d_safe, k)(d))
    assert result.status == "failed"
    assert "`mmtrack.online.collision.Potential`, the library's own answer" in result.messages[0]
    assert mmtrack.core.hold.held_values is held_values and namespace["held_values"] is held_values
    assert mmtrack.online.collision.Potential.__call__ is potential_call


def test_a_library_method_and_functions_bound_by_import_are_withheld():
    namespace = {}
    exec(  # noqa: S102 - a student's cell that calls the planner's own hinge and step
        "from mmtrack.planning.maps2 import descent_step, hinge\n"
        "def maps2_descent_step(x, s, preds, margin, step_size, balls):\n"
        "    _, grad, _ = hinge(x, s, preds, margin, margin)\n"
        "    return x if grad is None else descent_step(x, grad, step_size, balls)\n", namespace)
    result = ex.check_maps2_descent_step(namespace["maps2_descent_step"])
    assert result.passed_checks == 0
    assert "`mmtrack.planning.maps2.hinge`, the library's own answer" in result.messages[0]
    from mmtrack.online.ik import OnlineIK

    kinematics = OnlineIK.kinematics
    result = ex.check_object_cost(lambda x_od, c, J, w_o: ex.object_cost._team_ik().kinematics(None, x_od))
    assert "`mmtrack.online.ik.OnlineIK.kinematics`, the library's own answer" in result.messages[0]
    assert OnlineIK.kinematics is kinematics
    # the same answer one level down, through the IK's program
    result = ex.check_object_cost(lambda x_od, c, J, w_o: ex.object_cost._team_ik().problem.kinematics(None, x_od))
    assert "`mmtrack.online.ik_problem.IKProblem.kinematics`, the library's own answer" in result.messages[0]


def is_public(part: str) -> bool:
    """No leading underscore, or a special method (`__call__`: a class's public protocol)."""
    return not part.startswith("_") or (part.startswith("__") and part.endswith("__"))


@pytest.mark.parametrize("e", EXERCISES, ids=lambda e: e.function)
def test_each_withheld_answer_is_a_public_documented_library_function(e):
    """What a checker withholds exists, under its own public name, with a docstring: a renamed or removed
    library function fails here (ImportError, AttributeError or ValueError), not when a student submits."""
    hooks = e.check.answers()
    assert hooks or e.function == "loop_tuning", "withholds nothing"  # loop_tuning: graded by the closed loop
    for hook in hooks:
        owner, name = hook_owner(hook)
        path = hook_path(hook)
        assert getattr(owner, name) is hook and path.startswith("mmtrack."), path
        assert all(is_public(part) for part in path.split(".")), f"{path}: a private name"
        assert (hook.__doc__ or "").strip(), f"{path}: no docstring"


def test_only_a_function_where_it_is_defined_can_be_withheld():
    from mmtrack.planning import maps2

    for not_there in (lambda x: x, functools.partial(maps2.project_balls)):
        with pytest.raises(ValueError, match="not defined under this name"), withheld([not_there]):
            pass


def test_a_slow_exercise_gets_its_own_timeout():
    from dataclasses import replace

    from mmtrack.course.grade import Limits, exercise_limits

    fast = exercise("superellipse")
    assert exercise_limits(fast, Limits(60.0)) == Limits(60.0)
    slow = replace(fast, timeout_s=300.0)
    assert exercise_limits(slow, Limits(60.0)).timeout_s == 300.0
    assert exercise_limits(slow, Limits(600.0)).timeout_s == 600.0


def test_several_exercises_per_notebook():
    from mmtrack.course.exercises.registry import exercises

    assert [e.function for e in exercises("04")] == ["collision_potential", "object_cost"]
    assert len({e.function for e in EXERCISES}) == len(EXERCISES)


# ------------------------------------------- notebook 06's loop_tuning: graded by one closed loop each


loop_tuning = solution("loop_tuning")


@pytest.mark.parametrize("values, expected", [
    (lambda m: {"controller": {"kp_arm": (-1.0,) * 7}}, "your values: controller.kp_arm: gains must be positive"),
    (lambda m: {"ik": {"collision_weight": -1.0}}, "your values: ik.collision_weight: "),
    (lambda m: {"ik": {"rate_hz": 100.0}}, "ik.rate_hz: not a field this exercise tunes (one of collision_weight"),
    (lambda m: {"controller": {"object_weight_feedforward": True}},  # the paper's law: the arms hold the weight
     "controller.object_weight_feedforward: not a field this exercise tunes"),
    (lambda m: {"gains": {}}, "'gains': not a part this exercise tunes"),
    (lambda m: None, "your function returned None: did you forget `return`?"),
    (lambda m: [1.0], "your function returned list, not a mapping"),
    (lambda: {}, "your function raised TypeError"),  # the argument object_mass_kg forgotten
])
def test_loop_tuning_bad_values_are_one_line_naming_the_field(values, expected):
    """Values that cannot be run are caught before the simulation: no credit, one line that names the field."""
    result = ex.check_loop_tuning(values)
    assert result.status == "failed" and (result.passed_checks, result.checks) == (0, 6), result
    (message,) = result.messages
    assert message.startswith(expected) and "\n" not in message, message


def test_loop_tuning_variants_are_drawn_from_the_seed():
    from mmtrack.course.exercises.loop_tuning import MASS_KG, _cases

    masses = [_cases(np.random.default_rng(seed))[0].loop.object_mass_kg for seed in range(20)]
    assert all(MASS_KG[0] <= m <= MASS_KG[1] for m in masses) and len(set(masses)) > 10
    assert masses[3] == _cases(np.random.default_rng(3))[0].loop.object_mass_kg  # same seed, same box


def test_loop_tuning_placeholder_is_not_implemented_yet():
    result = ex.check_loop_tuning(placeholder)
    assert result.status == "not implemented" and "NotImplementedError" in result.messages[0]


@pytest.mark.slow
def test_loop_tuning_solution_passes():
    result = ex.check_loop_tuning(loop_tuning)
    assert result.passed and (result.passed_checks, result.checks) == (6, 6), result


@pytest.mark.slow
def test_loop_tuning_detuned_loop_fails_all_but_contacts_and_effort():
    """Left as DETUNED (no collision term, soft arms): the bases run into block_north and the object gets
    stuck, sagging far below its plan; each failure says what the physics did."""
    result = ex.check_loop_tuning(lambda m: {})
    assert (result.passed_checks, result.checks) == (2, 6), result
    clearance, robustness, tracking, sag = result.messages
    assert "::base came within " in clearance and " of block_" in clearance and " at t = " in clearance
    assert "collision term" in clearance
    assert "the object missed the goal region by " in robustness and robustness.startswith("robustness -")
    assert "it got stuck on the way" in tracking
    assert sag.startswith("your 13.8 kg box hung ") and "stiffer the heavier the box" in sag


@pytest.mark.slow
def test_loop_tuning_quick_yamls_own_values_sag_with_the_heavier_box():
    """Undoing the detuning (quick.yaml's values, tuned for its 2 kg box) passes all but the sag check."""
    from mmtrack.course.exercises.loop_tuning import default_values

    result = ex.check_loop_tuning(lambda m: default_values())
    assert (result.passed_checks, result.checks) == (5, 6) and result.score == pytest.approx(5 / 6), result
    (message,) = result.messages
    assert message.startswith("your 13.8 kg box hung 3.") and "at most 2 mm" in message


@pytest.mark.slow
@pytest.mark.parametrize("student", ["s00", "s01", "s02"])
def test_loop_tuning_per_student_box_defaults_fail_the_solution_passes(student):
    """On a student's variant (the grader's seed for them, `--seed 2026`): quick.yaml's values fail on the
    sag alone, the solution, computed from the box's mass, passes (benchmarks/loop_tuning_variants.py: 20)."""
    from mmtrack.course.exercises.loop_tuning import MASS_KG, default_values
    from mmtrack.course.grade import student_seed

    seed = student_seed(2026, student)
    defaults = ex.check_loop_tuning(lambda m: default_values(), seed=seed)
    (message,) = defaults.messages
    mass = float(message.split(" kg box")[0].removeprefix("your "))
    assert MASS_KG[0] <= mass <= MASS_KG[1] and (defaults.passed_checks, defaults.checks) == (5, 6), defaults
    result = ex.check_loop_tuning(loop_tuning, seed=seed)
    assert result.passed and result.passed_checks == 6, result


@pytest.mark.slow
def test_loop_tuning_stiffening_every_joint_saturates_the_wrists_of_a_heavy_box():
    """A 20 kg box (the hidden variants' range) and the solution's stiffening on all seven joints, wrists
    included: the sag is met, but the wrists, which already hold much of the weight's torque, spend much of
    the run at their 12 N*m limit."""
    from mmtrack.course.exercises.loop_tuning import variant_checks

    def everywhere(m):
        kp, kv = (np.array(loop_tuning(m)["controller"][k]) for k in ("kp_arm", "kv_arm"))
        scale = kp[0] / 6000.0
        return {"ik": {"collision_weight": 1.0}, "controller": {
            "kp_arm": tuple(np.r_[kp[:4], kp[4:] * scale]), "kv_arm": tuple(np.r_[kv[:4], kv[4:] * np.sqrt(scale)])}}

    result = ex.check_loop_tuning.judge(everywhere, variant_checks(20.0))
    assert (result.passed_checks, result.checks) == (5, 6), result
    (message,) = result.messages
    assert message.startswith("joints 5-7 were at their effort limit (12 N*m) "), message


# ------------------------------------------- hidden cases (course/hidden): only in the autograder bundle


HIDDEN = [e for e in EXERCISES if e.hidden_checks]


def test_the_notebook_says_how_many_hidden_checks_grading_adds():
    result = ex.check_superellipse(superellipse)
    assert result.passed and result.hidden_checks == exercise("superellipse").hidden_checks == 10
    assert str(result) == "PASSED: super-ellipse F_l(b) (25 checks); grading adds 10 hidden checks"
    assert "grading adds 10 hidden checks" in ex.check_superellipse(placeholder).headline()
    assert ex.check_loop_tuning(placeholder).hidden_checks == exercise("loop_tuning").hidden_checks == 6
    assert "grading adds 6 hidden checks" in str(ex.check_loop_tuning(placeholder))


@pytest.mark.parametrize("e", [pytest.param(e, marks=[pytest.mark.slow] if e.function == "loop_tuning" else [])
                               for e in HIDDEN], ids=lambda e: e.function)  # loop_tuning: three closed loops
def test_hidden_cases_draw_what_the_exercise_declares_and_the_solution_passes_them(e):
    from mmtrack.course.hidden import hidden_cases, hidden_path

    path = hidden_path(ROOT / "course" / "hidden", e)
    cases = hidden_cases(path, 0)
    assert len(cases) == e.hidden_checks
    for seed in (1, 12345):  # a student's seed: the same count, and the solution passes those too
        other = hidden_cases(path, seed)
        with withheld(e.check.answers()):
            assert len(other) == e.hidden_checks and e.check.judge(solution(e.function), other).passed
    visible = e.check.cases(np.random.default_rng(0))
    assert not any(str(h) == str(v) for h in cases for v in visible)  # other inputs than the notebook's
    with withheld(e.check.answers()):
        result = e.check.judge(solution(e.function), cases)
    assert result.passed and result.checks == e.hidden_checks, result


@pytest.mark.parametrize("name, wrong, expected", [
    ("superellipse", lambda b, c, a: float(np.sum(((b - c) / a) ** 2)), "uses 4th powers"),
    ("held_target", lambda t, tk, q: np.stack([np.interp(t, tk, c) for c in q.T], axis=1),
     "that interpolates between targets"),
    ("until_robustness", until_from_a, "phi1 must hold from t itself"),
    ("hermite_basis", lambda s: np.array(hermite_basis(s))[[0, 1, 3, 2]], "your h2 looks like the paper's h3"),
    ("object_cost", lambda *a: (object_cost(*a)[0], object_cost(*a)[1] / 2), "lacks the factor 2"),
    ("maps2_descent_step", lambda x, s, P, m, step, b: maps2_descent_step(x, s, P, m, -step, b),
     "goes up the hinge's gradient"),
    ("add_centroid_constraint", lambda prog, b, p, eps: prog.AddConstraint(centroid_squared(b, p) <= eps),
     "||c - p||^2 <= eps lets the centroid stray"),
    ("payload_pd_law", lambda *a: payload_pd_law(*a[:5], 0.0), "payload feed-forward J_E^T (0, 0, m g) is missing"),
    ("damped_pd_law", lambda *a: damped_pd_law(*a[:5], 0.0), "dissipates less than the extra damping"),
    pytest.param("loop_tuning", lambda m: loop_tuning(10.0), "stiffer the heavier the box",  # tuned for one box
                 marks=pytest.mark.slow),
])
def test_a_named_mistake_fails_the_hidden_cases_too(name, wrong, expected):
    from mmtrack.course.hidden import hidden_cases, hidden_path

    e = exercise(name)
    result = e.check.judge(wrong, hidden_cases(hidden_path(ROOT / "course" / "hidden", e), 0))
    assert result.status == "failed" and result.passed_checks < result.checks, result
    assert any(expected in m for m in result.messages), result
