"""Course exercises: one or more per stage notebook, each with a checker that tests behaviour.

A student writes a function in the notebook's exercise cell; `check_<name>(fn)` calls it on
seeded random inputs and edge cases, compares it with the library (or the paper's formula),
and returns a `CheckResult` that says in plain words what is wrong. A checker never raises on a
wrong answer: a placeholder that raises `NotImplementedError` gives "not implemented yet",
any other exception is reported with the input that caused it.

| notebook | the student writes          | checker                       | compared with                      |
|----------|-----------------------------|-------------------------------|------------------------------------|
| 00       | `formation_bases`           | `check_formation_bases`       | `mmtrack.formation`                |
| 01       | `until_robustness`          | `check_until_robustness`      | `mmtrack.stl` (Until)              |
| 02       | `hermite_basis`             | `check_hermite_basis`         | `mmtrack.smoothing.hermite` (Drake)|
| 02       | `maps2_descent_step`        | `check_maps2_descent_step`    | `mmtrack.maps2` (_hinge, balls)    |
| 03       | `superellipse`              | `check_superellipse`          | `mmtrack.footprint.SuperEllipse`   |
| 03       | `add_centroid_constraint`   | `check_centroid_constraint`   | `mmtrack.footprint` (12b), solved  |
| 04       | `collision_potential`       | `check_collision_potential`   | `mmtrack.collision.Potential`      |
| 04       | `object_cost`               | `check_object_cost`           | `mmtrack.ik.OnlineIK._kinematics`  |
| 05       | `payload_pd_law`            | `check_pd_law`                | `mmtrack.arm` (simulated)          |
| 05       | `damped_pd_law`             | `check_damped_pd_law`         | `mmtrack.lyapunov` (simulated)     |
| 06       | `held_target`               | `check_zero_order_hold`       | `mmtrack.hold.held_values`         |
| 06       | `loop_tuning`               | `check_loop_tuning`           | the closed loop (`mmtrack.analysis`)|

Each checker lives in the module named after the student's function (e.g.
`mmtrack.exercises.superellipse`), built with `mmtrack.exercises.report` (notebook 05's two laws share
`mmtrack.exercises.student_law`); `registry` lists them
with their points. A checker computes its expected values before it calls the student, and
withholds the library's own answer meanwhile (`answers`). Grading submissions, each in a process
of its own: `mmtrack grade` (`mmtrack.course`; `python -m mmtrack.exercises` is the same command).
"""
from mmtrack.exercises.centroid_constraint import check_centroid_constraint
from mmtrack.exercises.collision_potential import check_collision_potential
from mmtrack.exercises.damped_pd_law import check_damped_pd_law
from mmtrack.exercises.formation_bases import check_formation_bases
from mmtrack.exercises.held_target import check_zero_order_hold
from mmtrack.exercises.hermite_basis import check_hermite_basis
from mmtrack.exercises.loop_tuning import check_loop_tuning
from mmtrack.exercises.maps2_step import check_maps2_descent_step
from mmtrack.exercises.object_cost import check_object_cost
from mmtrack.exercises.payload_pd_law import check_pd_law, tcp_jacobian
from mmtrack.exercises.registry import EXERCISE_TAG, EXERCISES, Exercise
from mmtrack.exercises.report import Checker, CheckResult
from mmtrack.exercises.superellipse import check_superellipse
from mmtrack.exercises.until_robustness import check_until_robustness

__all__ = [
    "EXERCISES",
    "EXERCISE_TAG",
    "CheckResult",
    "Checker",
    "Exercise",
    "check_centroid_constraint",
    "check_collision_potential",
    "check_damped_pd_law",
    "check_formation_bases",
    "check_hermite_basis",
    "check_loop_tuning",
    "check_maps2_descent_step",
    "check_object_cost",
    "check_pd_law",
    "check_superellipse",
    "check_until_robustness",
    "check_zero_order_hold",
    "tcp_jacobian",
]
