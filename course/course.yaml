# The course: one assignment per notebook. `mmtrack course build` writes one Gradescope bundle per
# assignment and `mmtrack grade --course FILE --assignment NAME` grades exactly its exercises; without
# --course, `mmtrack grade` grades every exercise of this file (shipped as package data). Fields:
#   settings                   every assignment's, unless the assignment sets its own
#     timeout_s                wall-clock seconds per exercise of a file (an exercise may ask for more)
#     memory_mb                memory limit per exercise of a file, MB of address space
#     hidden_visibility        when Gradescope shows the hidden checks: hidden, after_due_date,
#                              after_published or visible
#   assignments.NAME           one Gradescope assignment
#     notebook                 the notebook the students submit
#     exercises.FUNCTION       the function a student writes (unique in the course), with
#       checker                its checker, `module:name` (a dotted import path) or `file.py:name` (a
#                              path relative to this file): no package edit to add an exercise
#       points                 what it is worth (partial credit: the share of its checks passed)
#       hidden_checks          how many hidden cases hidden/FUNCTION.py beside this file draws
#       timeout_s              (optional) its own wall-clock limit, when above the assignment's
#     written.ID               a written question, graded by hand (Gradescope's manual grading): the notebook's
#                              cells tagged `written-question:ID` (the question) and `written:ID` (the answer)
#       points                 what it is worth (default 5)
settings:
  timeout_s: 60
  memory_mb: 2048
  hidden_visibility: after_published
assignments:
  00_world_and_team:
    notebook: 00_world_and_team.ipynb
    exercises:
      formation_bases:
        checker: mmtrack.course.exercises.formation_bases:check_formation_bases
        points: 10
        hidden_checks: 8
  01_stl_specification:
    notebook: 01_stl_specification.ipynb
    exercises:
      until_robustness:
        checker: mmtrack.course.exercises.until_robustness:check_until_robustness
        points: 10
        hidden_checks: 8
  02_maps2_and_smoothing:
    notebook: 02_maps2_and_smoothing.ipynb
    exercises:
      hermite_basis:
        checker: mmtrack.course.exercises.hermite_basis:check_hermite_basis
        points: 10
        hidden_checks: 10
      maps2_descent_step:
        checker: mmtrack.course.exercises.maps2_step:check_maps2_descent_step
        points: 10
        hidden_checks: 6
  03_footprint_planner:
    notebook: 03_footprint_planner.ipynb
    exercises:
      superellipse:
        checker: mmtrack.course.exercises.superellipse:check_superellipse
        points: 10
        hidden_checks: 10
      add_centroid_constraint:
        checker: mmtrack.course.exercises.centroid_constraint:check_centroid_constraint
        points: 10
        hidden_checks: 5
    written:
      superellipse_level_sets:
        points: 5
  04_collision_cost_ik:
    notebook: 04_collision_cost_ik.ipynb
    exercises:
      collision_potential:
        checker: mmtrack.course.exercises.collision_potential:check_collision_potential
        points: 10
        hidden_checks: 6
      object_cost:
        checker: mmtrack.course.exercises.object_cost:check_object_cost
        points: 10
        hidden_checks: 6
  05_pd_lyapunov_iss:
    notebook: 05_pd_lyapunov_iss.ipynb
    exercises:
      payload_pd_law:
        checker: mmtrack.course.exercises.payload_pd_law:check_pd_law
        points: 10
        hidden_checks: 4
      damped_pd_law:
        checker: mmtrack.course.exercises.damped_pd_law:check_damped_pd_law
        points: 10
        hidden_checks: 3
  06_three_panda_simulation:
    notebook: 06_three_panda_simulation.ipynb
    exercises:
      held_target:
        checker: mmtrack.course.exercises.held_target:check_zero_order_hold
        points: 10
        hidden_checks: 6
      loop_tuning:
        checker: mmtrack.course.exercises.loop_tuning:check_loop_tuning
        points: 10
        # Two closed loops on data/quick.yaml (20 s simulated each), the student's box and the hidden heavier one
        # (benchmarks/loop_tuning_variants.py: the figures in docs/instructors.md).
        timeout_s: 300
        hidden_checks: 6
